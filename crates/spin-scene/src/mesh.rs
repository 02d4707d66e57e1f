//! Triangle meshes from OBJ, STL (ASCII or binary) and COLLADA (`.dae`) files: the vertices
//! (all a convex hull needs) and the triangles (what sphere fitting voxelizes).
//!
//! COLLADA is read by `mesh-loader` (node transforms applied, every mesh of the file taken),
//! in the document's `<unit>`; a file it would read wrong is refused ([`check_collada`]). OBJ and STL are read here, OBJ's text at f64 precision: `mesh-loader`
//! stores f32, which would move a 0.1 m vertex by 1.5 nm (binary STL is f32 by format).

use nalgebra::Vector3;
use std::path::Path;

/// A triangle mesh: vertices and triangles as indices into them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// The vertices (in the file's unit: metres for COLLADA, as written for OBJ and STL).
    pub points: Vec<Vector3<f64>>,
    /// Triangles, three vertex indices each (every index is in range).
    pub triangles: Vec<[u32; 3]>,
}

/// The mesh of a file, by its extension (`.obj`, `.stl`, `.dae`). Errors name the line
/// (OBJ, ASCII STL), the byte count (binary STL) or the XML problem (COLLADA).
pub fn read(bytes: &[u8], path: &Path) -> Result<Mesh, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "obj" => obj(bytes),
        "stl"
            if bytes.starts_with(b"solid")
                && std::str::from_utf8(bytes).is_ok_and(|t| t.contains("vertex")) =>
        {
            let points = text_vertices(bytes, "vertex")?;
            Ok(Mesh {
                triangles: consecutive_triangles(points.len()),
                points,
            })
        }
        "stl" => binary_stl(bytes),
        "dae" => collada(bytes, path),
        other => Err(format!(
            "unsupported mesh format '.{other}' (OBJ, STL and COLLADA .dae are read)"
        )),
    }
}

fn text_vertices(bytes: &[u8], keyword: &str) -> Result<Vec<Vector3<f64>>, String> {
    let text = std::str::from_utf8(bytes).map_err(|e| format!("not UTF-8 text: {e}"))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() != Some(keyword) {
            continue;
        }
        let xyz: Vec<f64> = words
            .take(3)
            .map(|w| w.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("line {}: {e}", i + 1))?;
        if xyz.len() != 3 || xyz.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "line {}: a vertex needs three finite coordinates",
                i + 1
            ));
        }
        out.push(Vector3::new(xyz[0], xyz[1], xyz[2]));
    }
    Ok(out)
}

/// Triangles `(0,1,2), (3,4,5), …` of a triangle soup (STL's layout).
fn consecutive_triangles(vertices: usize) -> Vec<[u32; 3]> {
    (0..vertices as u32 / 3)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect()
}

/// OBJ: `v x y z` vertices and `f a b c …` faces (indices 1-based or negative = relative
/// to the end, each `v/vt/vn`), polygons split into fans.
fn obj(bytes: &[u8]) -> Result<Mesh, String> {
    let points = text_vertices(bytes, "v")?;
    let text = std::str::from_utf8(bytes).map_err(|e| format!("not UTF-8 text: {e}"))?;
    let mut triangles = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() != Some("f") {
            continue;
        }
        let at = |w: &str| -> Result<u32, String> {
            let first = w.split('/').next().unwrap_or("");
            let n: i64 = first
                .parse()
                .map_err(|e| format!("line {}: face index '{first}': {e}", i + 1))?;
            let index = if n < 0 {
                points.len() as i64 + n
            } else {
                n - 1
            };
            if index < 0 || index >= points.len() as i64 {
                return Err(format!(
                    "line {}: face index {n} refers to no vertex ({} so far)",
                    i + 1,
                    points.len()
                ));
            }
            Ok(index as u32)
        };
        let corners: Vec<u32> = words.map(at).collect::<Result<_, _>>()?;
        if corners.len() < 3 {
            return Err(format!("line {}: a face needs three vertices", i + 1));
        }
        triangles.extend((1..corners.len() - 1).map(|k| [corners[0], corners[k], corners[k + 1]]));
    }
    Ok(Mesh { points, triangles })
}

fn collada(bytes: &[u8], path: &Path) -> Result<Mesh, String> {
    let scene = mesh_loader::Loader::default()
        .load_collada_from_slice(bytes, path)
        .map_err(|e| format!("COLLADA: {e}"))?;
    check_collada(bytes)?;
    let mut out = Mesh::default();
    for mesh in &scene.meshes {
        let base = out.points.len() as u32;
        let count = mesh.vertices.len() as u32;
        if let Some(face) = mesh.faces.iter().find(|f| f.iter().any(|&v| v >= count)) {
            return Err(format!(
                "COLLADA: mesh '{}' has a face {face:?} beyond its {count} vertices",
                mesh.name
            ));
        }
        out.triangles
            .extend(mesh.faces.iter().map(|f| f.map(|v| base + v)));
        out.points.extend(
            mesh.vertices
                .iter()
                .map(|v| Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64)),
        );
    }
    if out.points.iter().any(|p| p.iter().any(|x| !x.is_finite())) {
        return Err("COLLADA: a non-finite vertex".into());
    }
    Ok(out)
}

/// Refuses what `mesh-loader` 0.1.13 reads wrong (measured): in a document whose
/// `<asset><unit meter>` is not 1 it scales the vertex positions but not the nodes'
/// translations, so a translated node would land in the wrong place. Rotations and scales
/// are unit-free and read right.
fn check_collada(bytes: &[u8]) -> Result<(), String> {
    let text = std::str::from_utf8(bytes).map_err(|e| format!("COLLADA: not UTF-8: {e}"))?;
    let doc = roxmltree::Document::parse(text).map_err(|e| format!("COLLADA: {e}"))?;
    let unit = doc
        .descendants()
        .find(|n| n.has_tag_name("unit"))
        .and_then(|u| u.attribute("meter"))
        .and_then(|m| m.trim().parse::<f64>().ok())
        .unwrap_or(1.0);
    if unit == 1.0 {
        return Ok(());
    }
    let numbers = |n: roxmltree::Node| -> Vec<f64> {
        n.text()
            .unwrap_or("")
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    for node in doc.descendants().filter(|n| n.has_tag_name("node")) {
        let moved = node.children().any(|t| match t.tag_name().name() {
            "translate" => numbers(t).iter().any(|x| *x != 0.0),
            "matrix" => {
                let m = numbers(t);
                m.len() == 16 && [m[3], m[7], m[11]].iter().any(|x| *x != 0.0)
            }
            _ => false,
        });
        if moved {
            return Err(format!(
                "COLLADA: node '{}' is translated in a file whose unit is {unit} m, which \
                 the COLLADA reader would leave unscaled; convert the mesh to metres or to STL",
                node.attribute("id").unwrap_or("?")
            ));
        }
    }
    Ok(())
}

fn binary_stl(bytes: &[u8]) -> Result<Mesh, String> {
    if bytes.len() < 84 {
        return Err(format!(
            "binary STL is {} bytes, shorter than its 84-byte header",
            bytes.len()
        ));
    }
    let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    let need = 84 + 50 * count;
    if bytes.len() < need {
        return Err(format!(
            "binary STL declares {count} triangles ({need} bytes) but has {} bytes",
            bytes.len()
        ));
    }
    let f =
        |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64;
    let mut out = Vec::with_capacity(3 * count);
    for t in 0..count {
        let base = 84 + 50 * t + 12;
        for v in 0..3 {
            let o = base + 12 * v;
            let p = Vector3::new(f(o), f(o + 4), f(o + 8));
            if p.iter().any(|x| !x.is_finite()) {
                return Err(format!("triangle {t}: non-finite vertex"));
            }
            out.push(p);
        }
    }
    Ok(Mesh {
        triangles: consecutive_triangles(out.len()),
        points: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_obj_and_both_stl_flavours() {
        let obj =
            b"# a quad\nv 0 0 0\nv 1 0 0\nvn 0 0 1\nv 1 2 0\nv 0 2 0\nf 1//1 2//1 3//1 -1//1\n";
        let quad = read(obj, Path::new("a.obj")).unwrap();
        assert_eq!(quad.points.len(), 4);
        assert_eq!(quad.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        for bad in ["f 1 2\n", "f 1 2 9\n", "f 1 2 x\n"] {
            let text = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\n{bad}");
            let e = read(text.as_bytes(), Path::new("a.obj")).unwrap_err();
            assert!(e.starts_with("line 4: "), "{e}");
        }
        let ascii = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let tri = read(ascii, Path::new("a.STL")).unwrap();
        assert_eq!((tri.points.len(), tri.triangles), (3, vec![[0, 1, 2]]));
        let mut bin = vec![0u8; 80];
        bin.extend(1u32.to_le_bytes());
        bin.extend([0u8; 12]);
        for v in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]] {
            for x in v {
                bin.extend(x.to_le_bytes());
            }
        }
        bin.extend([0u8; 2]);
        let tri = read(&bin, Path::new("b.stl")).unwrap();
        assert_eq!(tri.points[2], Vector3::new(0.0, 1.0, 0.5));
        assert_eq!(tri.triangles, vec![[0, 1, 2]]);
        assert!(read(&bin[..100], Path::new("b.stl"))
            .unwrap_err()
            .contains("declares 1 triangles"));
        assert!(read(b"v 1 2 x\n", Path::new("a.obj"))
            .unwrap_err()
            .starts_with("line 1"));
    }

    /// A COLLADA triangle in centimetres under a node turned a quarter about z: read in
    /// metres, turned; the same node translated is refused (the reader would not scale the
    /// translation).
    #[test]
    fn reads_collada_in_its_unit_and_refuses_what_it_would_misplace() {
        let dae = |transform: &str| {
            format!(
                r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimeter" meter="0.01"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries><geometry id="tri" name="tri"><mesh>
    <source id="pos"><float_array id="pos-a" count="9">0 0 0 10 0 0 0 20 0</float_array>
      <technique_common><accessor source="#pos-a" count="3" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="v"><input semantic="POSITION" source="#pos"/></vertices>
    <triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n">{transform}
    <instance_geometry url="#tri"/></node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>"##
            )
        };
        let turned = dae(r#"<rotate>0 0 1 90</rotate>"#);
        let mesh = read(turned.as_bytes(), Path::new("tri.DAE")).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
        let pts = mesh.points;
        let want = [[0.0, 0.0, 0.0], [0.0, 0.1, 0.0], [-0.2, 0.0, 0.0]];
        assert_eq!(pts.len(), 3);
        for (p, w) in pts.iter().zip(want) {
            // f32 storage and cos 90° in f32: within 1e-7 m.
            assert!((p - Vector3::from(w)).norm() < 1e-7, "{p} vs {w:?}");
        }
        let moved = dae("<translate>1 0 0</translate>");
        let e = read(moved.as_bytes(), Path::new("tri.dae")).unwrap_err();
        assert!(e.contains("node 'n' is translated"), "{e}");
        assert!(read(b"<COLLADA", Path::new("x.dae"))
            .unwrap_err()
            .starts_with("COLLADA"));
    }
}
