//! Vertices of OBJ and STL (ASCII or binary) files: all a convex hull or a bounding box needs.

use nalgebra::Vector3;
use std::path::Path;

/// The vertices of a mesh file, by its extension (`.obj`, `.stl`). Errors name the line
/// (OBJ, ASCII STL) or the byte count (binary STL).
pub fn vertices(bytes: &[u8], path: &Path) -> Result<Vec<Vector3<f64>>, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "obj" => text_vertices(bytes, "v"),
        "stl"
            if bytes.starts_with(b"solid")
                && std::str::from_utf8(bytes).is_ok_and(|t| t.contains("vertex")) =>
        {
            text_vertices(bytes, "vertex")
        }
        "stl" => binary_stl(bytes),
        other => Err(format!(
            "unsupported mesh format '.{other}' (OBJ and STL are read)"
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

fn binary_stl(bytes: &[u8]) -> Result<Vec<Vector3<f64>>, String> {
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
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_obj_and_both_stl_flavours() {
        let obj = b"# cube corner\nv 0 0 0\nv 1 0 0\nvn 0 0 1\nv 0 2 0\nf 1 2 3\n";
        assert_eq!(vertices(obj, Path::new("a.obj")).unwrap().len(), 3);
        let ascii = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        assert_eq!(vertices(ascii, Path::new("a.STL")).unwrap().len(), 3);
        let mut bin = vec![0u8; 80];
        bin.extend(1u32.to_le_bytes());
        bin.extend([0u8; 12]);
        for v in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]] {
            for x in v {
                bin.extend(x.to_le_bytes());
            }
        }
        bin.extend([0u8; 2]);
        let pts = vertices(&bin, Path::new("b.stl")).unwrap();
        assert_eq!(pts[2], Vector3::new(0.0, 1.0, 0.5));
        assert!(vertices(&bin[..100], Path::new("b.stl"))
            .unwrap_err()
            .contains("declares 1 triangles"));
        assert!(vertices(b"v 1 2 x\n", Path::new("a.obj"))
            .unwrap_err()
            .starts_with("line 1"));
    }
}
