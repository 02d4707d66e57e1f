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
//! - mesh (OBJ, STL or COLLADA): spheres fitted to it by voxel-based packing
//!   ([`crate::fit`]): they enclose its surface, overshooting it by at most `τ + 2√3·h`
//!   (slack τ, voxel h; `spin-sa robot spheres` reports each link's measured fit). A mesh
//!   file that cannot be found or read, or that has no triangles, is an error naming the
//!   link and the file, unless the robot file allows it (`allow_missing_collision = true`:
//!   then a warning, and the link has no spheres — a hole in the collision model, said so).
//!
//! Mesh names resolve as ROS does ([`MeshPaths`]).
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

/// Where a URDF's mesh names are looked for: relative names against the URDF's folder;
/// `package://PKG/REST` under each package directory (a directory named PKG is the package
/// itself, any other holds packages: `DIR/PKG/REST`), the robot file's `package_dirs`
/// first, then `ROS_PACKAGE_PATH`'s entries, then the URDF's folder and its ancestors (as a
/// package root or the package itself).
#[derive(Clone, Debug, Default)]
pub struct MeshPaths {
    /// The URDF's folder.
    pub urdf_dir: std::path::PathBuf,
    /// Package directories, searched in order.
    pub package_dirs: Vec<std::path::PathBuf>,
}

impl MeshPaths {
    /// For a URDF in `urdf_dir`, with the robot file's `package_dirs` and then the entries
    /// of `ROS_PACKAGE_PATH` (colon-separated) if it is set.
    pub fn new(urdf_dir: &Path, package_dirs: Vec<std::path::PathBuf>) -> MeshPaths {
        let mut dirs = package_dirs;
        if let Some(ros) = std::env::var_os("ROS_PACKAGE_PATH") {
            dirs.extend(std::env::split_paths(&ros).filter(|p| !p.as_os_str().is_empty()));
        }
        MeshPaths {
            urdf_dir: urdf_dir.to_path_buf(),
            package_dirs: dirs,
        }
    }

    /// The file a URDF mesh name refers to, if it is there.
    pub fn resolve(&self, filename: &str) -> Option<std::path::PathBuf> {
        let rest = filename.strip_prefix("file://").unwrap_or(filename);
        let Some(pkg_path) = rest.strip_prefix("package://") else {
            let p = self.urdf_dir.join(rest);
            return p.is_file().then_some(p);
        };
        let (pkg, inner) = pkg_path.split_once('/').unwrap_or((pkg_path, ""));
        let ancestors = self.urdf_dir.ancestors().map(Path::to_path_buf);
        self.package_dirs
            .iter()
            .cloned()
            .chain(ancestors)
            .flat_map(|d| {
                let own = d.file_name().is_some_and(|n| n == pkg);
                [
                    own.then(|| d.join(inner)),
                    Some(d.join(pkg).join(inner)),
                    Some(d.join(inner)),
                ]
            })
            .flatten()
            .find(|c| c.is_file())
    }
}

/// A convex piece of a link's collision mesh, in the collision element's frame: what the
/// rapier backend collides with. A mesh is one piece, its convex hull, or on the gripper's
/// links its approximate convex decomposition (V-HACD), so the gap between two jaws of one
/// part is not filled. (Its spheres are fitted to the mesh itself.)
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionHull {
    /// The link.
    pub link: usize,
    /// The collision element's origin in the link frame.
    pub origin: spin_model::spatial::Se3,
    /// The piece's vertices (m).
    pub points: Vec<Vector3<f64>>,
}

impl CollisionHull {
    /// The piece as a parry polyhedron in the collision element's frame; `None` if its
    /// vertices span no volume.
    pub fn polyhedron(&self) -> Option<parry3d_f64::shape::ConvexPolyhedron> {
        let parry: Vec<_> = self.points.iter().map(crate::convert::to_parry).collect();
        parry3d_f64::shape::ConvexPolyhedron::from_convex_hull(&parry)
    }
}

/// The convex pieces of a mesh by V-HACD (Mamou & Ghorbel 2009, parry's implementation) at
/// voxel resolution 32 and concavity 0.01 (m): about 0.1 s for a 30 000-triangle jaw.
fn convex_pieces(mesh: &crate::mesh::Mesh) -> Vec<Vec<Vector3<f64>>> {
    use parry3d_f64::transformation::vhacd::{VHACDParameters, VHACD};
    let points: Vec<_> = mesh.points.iter().map(crate::convert::to_parry).collect();
    let params = VHACDParameters {
        resolution: 32,
        concavity: 0.01,
        ..Default::default()
    };
    VHACD::decompose(&params, &points, &mesh.triangles, false)
        .compute_convex_hulls(4)
        .into_iter()
        .filter_map(|(vertices, _)| {
            let p: Vec<Vector3<f64>> = vertices
                .into_iter()
                .map(crate::convert::from_parry)
                .collect();
            convex_hull(&p)
        })
        .collect()
}

/// How the spheres fitted to one link's collision meshes fit them.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshFit {
    /// The link.
    pub link: usize,
    /// Its meshes, as the URDF names them.
    pub meshes: Vec<String>,
    /// The measured fit.
    pub report: crate::fit::FitReport,
}

/// Centres and radii (element frame) that enclose a primitive collision element (a mesh has
/// none of its own: [`generate`] reads it).
fn primitive_spheres(geometry: &Geometry) -> Vec<(Vector3<f64>, f64)> {
    match geometry {
        Geometry::Sphere { radius } => vec![(Vector3::zeros(), *radius)],
        Geometry::Capsule { radius, length } | Geometry::Cylinder { radius, length } => {
            axis_chain(*radius, *length)
        }
        Geometry::Box { size } => box_grid(size),
        Geometry::Mesh { .. } => Vec::new(),
    }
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

/// The mesh of a URDF mesh name ([`crate::mesh::read`]), scaled per axis (with vertices and
/// triangles).
pub fn read_mesh(
    filename: &str,
    scale: &Vector3<f64>,
    paths: &MeshPaths,
) -> Result<crate::mesh::Mesh, String> {
    let path = paths.resolve(filename).ok_or_else(|| {
        "file not found (package:// is looked for under the robot file's package_dirs, \
         ROS_PACKAGE_PATH and the URDF's folder and its ancestors)"
            .to_string()
    })?;
    let bytes = spin_model::files::read_bounded(&path, spin_model::files::MESH_LIMIT, "mesh")
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut mesh =
        crate::mesh::read(&bytes, &path).map_err(|e| format!("{}: {e}", path.display()))?;
    mesh.points
        .iter_mut()
        .for_each(|p| *p = p.component_mul(scale));
    if mesh.triangles.is_empty() {
        return Err(format!("{}: no triangles", path.display()));
    }
    Ok(mesh)
}

/// The vertices of the convex hull of `points` (parry's quickhull); `None` if they span no
/// volume (a flat mesh).
fn convex_hull(points: &[Vector3<f64>]) -> Option<Vec<Vector3<f64>>> {
    let parry: Vec<_> = points.iter().map(crate::convert::to_parry).collect();
    parry3d_f64::shape::ConvexPolyhedron::from_convex_hull(&parry).map(|h| {
        h.points()
            .iter()
            .map(|p| crate::convert::from_parry(*p))
            .collect()
    })
}

/// The spheres of every link from its collision elements, and the convex hulls of its
/// meshes. A link's meshes are fitted together, in the link frame ([`crate::fit`]: parts
/// that overlap, a servo in its bracket, share spheres; without `reports`, through the
/// process's fit cache, [`crate::fit_cache`]). A mesh that cannot be read is an
/// error naming the link and the mesh, or with `allow_missing` a warning (the link gets
/// nothing from it); a flat mesh gets spheres but no hull, with a warning. The meshes of the
/// links marked in `decompose` (the gripper's) are split into convex pieces
/// ([`CollisionHull`]).
///
/// With `reports`, each link's mesh fit is measured ([`crate::fit::Fit::report`]) there.
#[allow(clippy::too_many_arguments)]
pub fn generate(
    robot: &Robot,
    paths: &MeshPaths,
    allow_missing: bool,
    decompose: &[bool],
    fit: &crate::fit::FitOptions,
    warnings: &mut Vec<String>,
    mut reports: Option<&mut Vec<MeshFit>>,
) -> Result<(Vec<LinkSphere>, Vec<CollisionHull>), String> {
    let (mut spheres, mut hulls) = (Vec::new(), Vec::new());
    for (li, link) in robot.links().iter().enumerate() {
        let (mut merged, mut names) = (crate::mesh::Mesh::default(), Vec::new());
        for col in &link.collisions {
            let Geometry::Mesh { filename, scale } = &col.geometry else {
                spheres.extend(
                    primitive_spheres(&col.geometry)
                        .into_iter()
                        .map(|(c, radius)| LinkSphere {
                            link: li,
                            center: col.origin.transform_point(&c),
                            radius,
                        }),
                );
                continue;
            };
            let mesh = match read_mesh(filename, scale, paths) {
                Ok(mesh) => mesh,
                Err(why) => {
                    let what = format!(
                        "link '{}': collision mesh '{filename}' cannot be read: {why}",
                        link.name
                    );
                    if !allow_missing {
                        return Err(format!(
                            "{what} (a link without its collision geometry could pass through \
                             obstacles unseen; set allow_missing_collision = true in the robot \
                             file to load it without)"
                        ));
                    }
                    warnings.push(format!("{what}: the link has no collision spheres from it"));
                    continue;
                }
            };
            let pieces = if decompose.get(li).copied().unwrap_or(false) {
                convex_pieces(&mesh)
            } else {
                convex_hull(&mesh.points).into_iter().collect()
            };
            if pieces.is_empty() {
                warnings.push(format!(
                    "link '{}': collision mesh '{filename}' is flat (no convex hull): the \
                     rapier backend does not collide with it",
                    link.name
                ));
            }
            hulls.extend(pieces.into_iter().map(|points| CollisionHull {
                link: li,
                origin: col.origin,
                points,
            }));
            let base = merged.points.len() as u32;
            merged
                .points
                .extend(mesh.points.iter().map(|p| col.origin.transform_point(p)));
            merged
                .triangles
                .extend(mesh.triangles.iter().map(|t| t.map(|v| base + v)));
            names.push(filename.clone());
        }
        if names.is_empty() {
            continue;
        }
        // A report needs the fit's voxels; a load needs only its spheres, from the cache.
        let fitted = match reports.as_deref_mut() {
            Some(out) => {
                let fitted = crate::fit::fit(&merged.points, &merged.triangles, fit);
                out.push(MeshFit {
                    link: li,
                    meshes: names,
                    report: fitted.report(&merged.points, &merged.triangles),
                });
                fitted.spheres
            }
            None => {
                crate::fit_cache::FitCache::global().spheres(&merged.points, &merged.triangles, fit)
            }
        };
        spheres.extend(fitted.into_iter().map(|(center, radius)| LinkSphere {
            link: li,
            center,
            radius,
        }));
    }
    Ok((spheres, hulls))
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

    /// A concave mesh (an L) on a gripper link is split into convex pieces whose vertices
    /// all lie on the mesh's bounds; its single hull would fill the L's missing corner.
    #[test]
    fn a_concave_gripper_mesh_is_split_into_convex_pieces() {
        let (points, triangles) = crate::fit::tests::ell();
        let pieces = convex_pieces(&crate::mesh::Mesh { points, triangles });
        assert!(pieces.len() >= 2, "{} pieces", pieces.len());
        // No piece reaches into the missing 8 × 8 cm corner beyond the voxel resolution
        // (12 cm / 32 = 3.75 mm).
        for p in pieces.iter().flatten() {
            assert!(p.x < 0.04 + 0.004 || p.y < 0.04 + 0.004, "{p}");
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
