//! The robot's collision model: spheres on its links (as Lula's and RMP2's control points).
//!
//! Generated from each link's URDF `<collision>` elements, every sphere set *encloses* its
//! primitive, so a positive sphere clearance implies a positive primitive clearance:
//!
//! - sphere: itself;
//! - capsule / cylinder of radius r and length L: `k = min(⌈L/r⌉, 15) + 1` centres evenly on
//!   the axis over `[−L/2, L/2]` (spacing `s = L/(k−1)`, ≤ r unless capped), radius
//!   `√(r² + (s/2)²)`: every point of the solid is within that radius of the nearest centre;
//! - box: a grid on the mid-plane normal to the thinnest side `m`, `min(⌈len/m⌉, 16)` cells
//!   along each of the two others (spacing `s ≤ m` unless capped), radius
//!   `√((m/2)² + (s_a/2)² + (s_b/2)²)` (the half-diagonal of a grid cell);
//! - mesh (OBJ or STL): its bounding box in the link frame, then as a box. A mesh file that
//!   cannot be found or read is a warning and the link gets no spheres.
//!
//! A robot-side file (see [`RobotModel`](crate::RobotModel)) may replace the spheres of any
//! link, list the gripper links and the link pairs excluded from self-collision.

use nalgebra::Vector3;
use spin_model::{Geometry, Robot};
use std::path::Path;

/// One collision sphere, fixed to a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkSphere {
    /// The link.
    pub link: usize,
    /// Centre in link coordinates (m).
    pub center: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
}

/// Centres (link frame) and radii that enclose one collision element.
pub fn spheres_for(
    geometry: &Geometry,
    origin: &spin_model::spatial::Se3,
    base_dir: &Path,
    warnings: &mut Vec<String>,
    link_name: &str,
) -> Vec<(Vector3<f64>, f64)> {
    let local: Vec<(Vector3<f64>, f64)> = match geometry {
        Geometry::Sphere { radius } => vec![(Vector3::zeros(), *radius)],
        Geometry::Capsule { radius, length } | Geometry::Cylinder { radius, length } => {
            axis_chain(*radius, *length)
        }
        Geometry::Box { size } => box_grid(size),
        Geometry::Mesh { filename, scale } => match mesh_bounds(filename, base_dir) {
            Ok((lo, hi)) => {
                let lo = lo.component_mul(scale);
                let hi = hi.component_mul(scale);
                let (lo, hi) = (lo.inf(&hi), lo.sup(&hi));
                let centre = (lo + hi) / 2.0;
                box_grid(&(hi - lo))
                    .into_iter()
                    .map(|(c, r)| (c + centre, r))
                    .collect()
            }
            Err(why) => {
                warnings.push(format!(
                    "link '{link_name}': mesh '{filename}' gives no collision spheres: {why}"
                ));
                Vec::new()
            }
        },
    };
    local
        .into_iter()
        .map(|(c, r)| (origin.transform_point(&c), r))
        .collect()
}

/// The most sphere centres along one axis of a primitive: a very long or very flat one gets
/// fewer, bigger spheres (the radius follows the spacing, so they still enclose it) instead of
/// millions.
pub const MAX_ALONG: usize = 16;

fn axis_chain(radius: f64, length: f64) -> Vec<(Vector3<f64>, f64)> {
    if radius <= 0.0 {
        return Vec::new();
    }
    let k = (length / radius).ceil().clamp(0.0, (MAX_ALONG - 1) as f64) as usize + 1;
    if k == 1 || length <= 0.0 {
        return vec![(Vector3::zeros(), radius)];
    }
    let s = length / (k - 1) as f64;
    let r = (radius * radius + s * s / 4.0).sqrt();
    (0..k)
        .map(|i| (Vector3::new(0.0, 0.0, -length / 2.0 + s * i as f64), r))
        .collect()
}

fn box_grid(size: &Vector3<f64>) -> Vec<(Vector3<f64>, f64)> {
    let thin = (0..3)
        .min_by(|&i, &j| size[i].total_cmp(&size[j]))
        .unwrap_or(0);
    let (a, b) = ((thin + 1) % 3, (thin + 2) % 3);
    let m = size[thin].max(1e-3);
    let count = |len: f64| (len / m).ceil().clamp(1.0, MAX_ALONG as f64) as usize;
    let (na, nb) = (count(size[a]), count(size[b]));
    let (sa, sb) = (size[a] / na as f64, size[b] / nb as f64);
    let r = (m * m / 4.0 + sa * sa / 4.0 + sb * sb / 4.0).sqrt();
    let mut out = Vec::with_capacity(na * nb);
    for i in 0..na {
        for j in 0..nb {
            let mut c = Vector3::zeros();
            c[a] = -size[a] / 2.0 + sa * (i as f64 + 0.5);
            c[b] = -size[b] / 2.0 + sb * (j as f64 + 0.5);
            out.push((c, r));
        }
    }
    out
}

/// Resolves `package://pkg/rest` and relative names against the URDF's folder.
fn resolve_mesh(filename: &str, base_dir: &Path) -> Option<std::path::PathBuf> {
    let rest = filename.strip_prefix("file://").unwrap_or(filename);
    if let Some(pkg_path) = rest.strip_prefix("package://") {
        // Try the URDF folder and its ancestors as package roots.
        let mut parts = pkg_path.splitn(2, '/');
        let pkg = parts.next()?;
        let inner = parts.next().unwrap_or("");
        let mut dir = Some(base_dir);
        while let Some(d) = dir {
            for candidate in [d.join(pkg).join(inner), d.join(inner)] {
                if candidate.is_file() {
                    return Some(candidate);
                }
            }
            dir = d.parent();
        }
        return None;
    }
    let p = base_dir.join(rest);
    p.is_file().then_some(p)
}

/// Bounding box of the vertices of an OBJ or STL (ASCII or binary) file.
fn mesh_bounds(filename: &str, base_dir: &Path) -> Result<(Vector3<f64>, Vector3<f64>), String> {
    let path = resolve_mesh(filename, base_dir).ok_or("file not found")?;
    let bytes = spin_model::files::read_bounded(&path, spin_model::files::MESH_LIMIT, "mesh")
        .map_err(|e| e.to_string())?;
    let points = crate::mesh::vertices(&bytes, &path)?;
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in &points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    if points.is_empty() {
        return Err("no vertices".into());
    }
    Ok((lo, hi))
}

/// Generates the spheres of every link from its collision elements.
pub fn generate(robot: &Robot, urdf_dir: &Path, warnings: &mut Vec<String>) -> Vec<LinkSphere> {
    let mut out = Vec::new();
    for (li, link) in robot.links().iter().enumerate() {
        for col in &link.collisions {
            for (center, radius) in
                spheres_for(&col.geometry, &col.origin, urdf_dir, warnings, &link.name)
            {
                out.push(LinkSphere {
                    link: li,
                    center,
                    radius,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every sampled point of the solid is inside some sphere.
    fn encloses(
        spheres: &[(Vector3<f64>, f64)],
        inside: impl Fn(&Vector3<f64>) -> bool,
        half: Vector3<f64>,
    ) {
        let n = 12;
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    let p = Vector3::new(
                        half.x * (2.0 * i as f64 / n as f64 - 1.0),
                        half.y * (2.0 * j as f64 / n as f64 - 1.0),
                        half.z * (2.0 * k as f64 / n as f64 - 1.0),
                    );
                    if inside(&p) {
                        assert!(
                            spheres.iter().any(|(c, r)| (p - c).norm() <= r + 1e-12),
                            "{p:?} uncovered"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn cylinder_chain_encloses_the_cylinder() {
        let s = axis_chain(0.06, 0.24);
        assert_eq!(s.len(), 5);
        encloses(
            &s,
            |p| (p.x * p.x + p.y * p.y).sqrt() <= 0.06 && p.z.abs() <= 0.12,
            Vector3::new(0.06, 0.06, 0.12),
        );
    }

    #[test]
    fn box_grid_encloses_the_box() {
        let size = Vector3::new(0.05, 0.2, 0.08);
        let s = box_grid(&size);
        assert_eq!(s.len(), 4 * 2);
        encloses(&s, |_| true, size / 2.0);
    }

    #[test]
    fn very_long_or_flat_primitives_get_few_bigger_spheres_that_still_enclose() {
        // A 1 µm thin cylinder 100 m long wanted 10⁸ spheres (a hang, or an abort).
        let s = axis_chain(1e-6, 100.0);
        assert_eq!(s.len(), MAX_ALONG);
        encloses(
            &s,
            |p| (p.x * p.x + p.y * p.y).sqrt() <= 1e-6 && p.z.abs() <= 50.0,
            Vector3::new(1e-6, 1e-6, 50.0),
        );
        let size = Vector3::new(1e-9, 10.0, 10.0);
        let s = box_grid(&size);
        assert_eq!(s.len(), MAX_ALONG * MAX_ALONG);
        encloses(&s, |_| true, size / 2.0);
        assert_eq!(axis_chain(f64::MIN_POSITIVE, 1e6).len(), MAX_ALONG);
    }
}
