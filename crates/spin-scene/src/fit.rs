//! Collision spheres fitted to a triangle mesh, with a bounded overshoot: voxel-based sphere
//! packing, the approach of cuRobo's and Lula's sphere generators.
//!
//! 1. **Voxelize** the mesh at size `h` (parry's voxelizer, flood-filled): a voxel is *solid*
//!    if its box meets a triangle or lies inside the closed surface. An open mesh leaks the
//!    flood, and only its surface voxels are solid: the spheres then cover a shell.
//! 2. **Distance transform**: `d(v)` is the distance from a solid voxel's centre to the
//!    nearest empty voxel's centre (exact squared Euclidean transform, separable:
//!    Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled Functions", 2012).
//! 3. **Greedy cover**: every solid voxel is a candidate centre of reach `ρ = d − h/2 + τ`
//!    (`d − h/2` is about its inscribed radius; τ, the *slack*, trades sphere count for
//!    overshoot); the candidate covering the most uncovered solid centres is taken (lazy
//!    greedy maximum coverage), until every solid centre is covered.
//! 4. Each sphere shrinks to the farthest centre it was the first to cover, then grows by
//!    `h√3/2`, half a voxel's diagonal: every solid voxel, and so every point of the mesh's
//!    surface, lies inside a sphere (tested: [`Fit::report`]'s coverage).
//!
//! **Overshoot bound** `τ + (2√3 − ½)·h`: a point `p` of the sphere about `c` is within
//! `d − h/2 + τ + h√3/2` of `c`; the point `p'` on `c→p` at `d − h√3/2` from `c` has a voxel
//! centre within `h√3/2`, so within `d` of `c`: solid. Hence `p` is within
//! `τ + (3√3/2 − ½)·h` of a solid centre, and a solid centre is inside the mesh or within
//! `h√3/2` of its surface (its box meets a triangle). [`Fit::report`] measures the overshoot
//! on the spheres' union boundary.

use crate::convert::to_parry;
use nalgebra::Vector3;
use parry3d_f64::query::PointQuery;
use parry3d_f64::transformation::voxelization::{FillMode, VoxelValue, VoxelizedVolume};

/// How fine a fit is: the voxel size `h` and the slack `τ` (both m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Voxel size `h`; `None`: the mesh's longest side / 24, within 2 mm … 1 cm.
    pub voxel: Option<f64>,
    /// Slack `τ`: how far past its inscribed radius a sphere may reach; raised by factors
    /// of 1.5 while the fit needs more than `max_spheres`.
    pub slack: f64,
    /// The most spheres per fit (per link): each costs the controller a distance per
    /// obstacle and self-collision pairs.
    pub max_spheres: usize,
}

impl Default for FitOptions {
    /// Automatic voxel size, 5 mm slack, at most 16 spheres per link (the bundled Panda's
    /// hand-placed primitives make 61 spheres on 11 links).
    fn default() -> Self {
        FitOptions {
            voxel: None,
            slack: 0.005,
            max_spheres: 16,
        }
    }
}

impl FitOptions {
    /// The voxel size for a mesh whose bounding box's longest side is `longest` (m).
    pub fn voxel_for(&self, longest: f64) -> f64 {
        self.voxel.unwrap_or((longest / 24.0).clamp(0.002, 0.01))
    }
}

/// A solid voxel grid, padded by one empty layer on every side.
struct Grid {
    /// Centre of voxel (1, 1, 1) (the first unpadded one).
    origin: Vector3<f64>,
    h: f64,
    dims: [usize; 3],
    solid: Vec<bool>,
    /// Interior (not meeting the surface) voxels.
    interior: Vec<bool>,
}

impl Grid {
    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    fn ijk(&self, v: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [v % nx, (v / nx) % ny, v / (nx * ny)]
    }

    /// The solid voxels whose centres lie within `reach` voxels of voxel `v`'s centre.
    fn within(&self, v: usize, reach: f64) -> impl Iterator<Item = usize> + '_ {
        let c = self.ijk(v);
        let r = reach.max(0.0).floor() as usize;
        let range = move |a: usize| c[a].saturating_sub(r)..(c[a] + r + 1).min(self.dims[a]);
        range(2).flat_map(move |k| {
            range(1).flat_map(move |j| {
                range(0).filter_map(move |i| {
                    let d = [i, j, k]
                        .iter()
                        .zip(c)
                        .map(|(&x, y)| (x as f64 - y as f64).powi(2))
                        .sum::<f64>();
                    let at = self.index(i, j, k);
                    (d <= reach * reach && self.solid[at]).then_some(at)
                })
            })
        })
    }

    /// How many solid voxels within `reach` of `v` are not yet `covered`.
    fn count_within(&self, v: usize, reach: f64, covered: &[bool]) -> usize {
        self.within(v, reach).filter(|&u| !covered[u]).count()
    }

    fn centre(&self, i: usize, j: usize, k: usize) -> Vector3<f64> {
        self.origin + Vector3::new(i as f64 - 1.0, j as f64 - 1.0, k as f64 - 1.0) * self.h
    }

    /// The voxel holding `p`, if inside the grid.
    fn voxel_of(&self, p: &Vector3<f64>) -> Option<usize> {
        let ijk: Vec<usize> = (0..3)
            .map(|a| ((p[a] - self.origin[a]) / self.h + 1.5).floor())
            .map(|x| if x >= 0.0 { x as usize } else { usize::MAX })
            .collect();
        (0..3)
            .all(|a| ijk[a] < self.dims[a])
            .then(|| self.index(ijk[0], ijk[1], ijk[2]))
    }

    fn voxelize(points: &[Vector3<f64>], triangles: &[[u32; 3]], h: f64) -> Grid {
        let parry: Vec<_> = points.iter().map(to_parry).collect();
        let fill = FillMode::FloodFill {
            detect_cavities: false,
        };
        let volume = VoxelizedVolume::with_voxel_size(&parry, triangles, h, fill, false);
        let res = volume.resolution().map(|r| r as usize);
        let dims = [res[0] + 2, res[1] + 2, res[2] + 2];
        let (lo, _) = bounds(points.iter().map(|p| (*p, 0.0)));
        let mut grid = Grid {
            origin: lo,
            h,
            dims,
            solid: vec![false; dims[0] * dims[1] * dims[2]],
            interior: vec![false; dims[0] * dims[1] * dims[2]],
        };
        for k in 0..res[2] {
            for j in 0..res[1] {
                for i in 0..res[0] {
                    let value = volume.voxel(i as u32, j as u32, k as u32);
                    let at = grid.index(i + 1, j + 1, k + 1);
                    grid.interior[at] = value == VoxelValue::PrimitiveInsideSurface;
                    grid.solid[at] = grid.interior[at] || value == VoxelValue::PrimitiveOnSurface;
                }
            }
        }
        grid
    }

    /// Squared distance (in voxels²) from every voxel's centre to the nearest empty centre.
    fn distance_transform(&self) -> Vec<f64> {
        let mut f: Vec<f64> = self
            .solid
            .iter()
            .map(|&s| if s { f64::INFINITY } else { 0.0 })
            .collect();
        for axis in 0..3 {
            let n = self.dims[axis];
            let (mut line, mut out) = (vec![0.0; n], vec![0.0; n]);
            let others: Vec<usize> = (0..3).filter(|&a| a != axis).collect();
            for b in 0..self.dims[others[1]] {
                for a in 0..self.dims[others[0]] {
                    let at = |x: usize| {
                        let mut ijk = [0; 3];
                        ijk[axis] = x;
                        ijk[others[0]] = a;
                        ijk[others[1]] = b;
                        self.index(ijk[0], ijk[1], ijk[2])
                    };
                    for (x, v) in line.iter_mut().enumerate() {
                        *v = f[at(x)];
                    }
                    squared_edt_1d(&line, &mut out);
                    for (x, v) in out.iter().enumerate() {
                        f[at(x)] = *v;
                    }
                }
            }
        }
        f
    }
}

/// The lower envelope of parabolas `(x − q)² + f(q)` (Felzenszwalb & Huttenlocher's
/// algorithm 1): `out[x] = min_q (x − q)² + f[q]`. Infinite `f` is "no site"; a line with a
/// finite entry gives finite output.
fn squared_edt_1d(f: &[f64], out: &mut [f64]) {
    let n = f.len();
    let sites: Vec<usize> = (0..n).filter(|&q| f[q].is_finite()).collect();
    if sites.is_empty() {
        out.iter_mut().for_each(|o| *o = f64::INFINITY);
        return;
    }
    let (mut v, mut z) = (Vec::with_capacity(n), Vec::with_capacity(n + 1));
    let cross = |q: usize, p: usize| {
        ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * q as f64 - 2.0 * p as f64)
    };
    v.push(sites[0]);
    z.push(f64::NEG_INFINITY);
    z.push(f64::INFINITY);
    for &q in &sites[1..] {
        let mut s = cross(q, v[v.len() - 1]);
        while s <= z[z.len() - 2] {
            v.pop();
            z.pop();
            s = cross(q, v[v.len() - 1]);
        }
        let last = z.len() - 1;
        z[last] = s;
        v.push(q);
        z.push(f64::INFINITY);
    }
    let mut k = 0;
    for (x, o) in out.iter_mut().enumerate() {
        while z[k + 1] < x as f64 {
            k += 1;
        }
        let d = x as f64 - v[k] as f64;
        *o = d * d + f[v[k]];
    }
}

/// Spheres fitted to one mesh, with what a report needs.
pub struct Fit {
    /// Centres and radii, in the mesh's frame (m).
    pub spheres: Vec<(Vector3<f64>, f64)>,
    /// The voxel size `h` used (m).
    pub voxel: f64,
    /// The slack `τ` used (m).
    pub slack: f64,
    grid: Grid,
}

/// How well a link's spheres fit its mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitReport {
    /// Number of spheres.
    pub spheres: usize,
    /// Voxel size `h` (m).
    pub voxel: f64,
    /// Slack `τ` (m).
    pub slack: f64,
    /// The proved overshoot bound `τ + (2√3 − ½)·h` (m).
    pub bound: f64,
    /// Largest measured overshoot: over points of the spheres' union boundary, the distance
    /// to the mesh (0 inside its interior voxels) (m).
    pub overshoot_max: f64,
    /// Mean of the same (m).
    pub overshoot_mean: f64,
    /// Fraction of the mesh's surface samples (vertices, edge midpoints, triangle centroids)
    /// inside some sphere: 1 by construction.
    pub coverage: f64,
    /// Volume of the spheres' union over the solid voxels' volume (≥ 1).
    pub volume_ratio: f64,
}

/// Fits spheres to the mesh `points`/`triangles` (see the module documentation); no
/// spheres if there are no triangles (nothing to voxelize).
pub fn fit(points: &[Vector3<f64>], triangles: &[[u32; 3]], options: &FitOptions) -> Fit {
    let (lo, hi) = bounds(points.iter().map(|p| (*p, 0.0)));
    let h = options.voxel_for((hi - lo).max());
    let grid = Grid::voxelize(points, triangles, h);
    let d2 = grid.distance_transform();
    let solid: Vec<usize> = (0..grid.solid.len()).filter(|&v| grid.solid[v]).collect();
    let mut slack = options.slack;
    loop {
        let spheres = cover(&grid, &d2, &solid, slack);
        if spheres.len() <= options.max_spheres || slack > 1.0 {
            return Fit {
                spheres,
                voxel: h,
                slack,
                grid,
            };
        }
        slack *= 1.5;
    }
}

/// The greedy cover of `solid` (see the module documentation) with slack `slack` (m).
fn cover(grid: &Grid, d2: &[f64], solid: &[usize], slack: f64) -> Vec<(Vector3<f64>, f64)> {
    use std::cmp::Reverse;
    let h = grid.h;
    let reach: Vec<f64> = solid
        .iter()
        .map(|&v| d2[v].sqrt() - 0.5 + slack / h)
        .collect();
    // Lazy greedy maximum coverage: a candidate's gain only falls as others are chosen
    // (coverage is submodular), so any stale gain is an upper bound; the first bound is the
    // lattice points of the cube around the reach.
    let mut covered = vec![false; grid.solid.len()];
    let mut heap: std::collections::BinaryHeap<(usize, Reverse<usize>)> = reach
        .iter()
        .enumerate()
        .map(|(n, r)| ((2 * r.floor() as usize + 1).pow(3), Reverse(n)))
        .collect();
    let mut left = solid.len();
    let grow = h * 3f64.sqrt() / 2.0;
    let mut spheres = Vec::new();
    while left > 0 {
        let Some((_, Reverse(n))) = heap.pop() else {
            break;
        };
        let gain = grid.count_within(solid[n], reach[n], &covered);
        if heap.peek().is_some_and(|&(next, _)| gain < next) {
            heap.push((gain, Reverse(n)));
            continue;
        }
        // The sphere needs to reach only the voxels it is the first to cover.
        let c = grid.ijk(solid[n]);
        let mut needed = 0.0f64;
        for u in grid.within(solid[n], reach[n]) {
            if !covered[u] {
                covered[u] = true;
                left -= 1;
                let at = grid.ijk(u);
                let d2: f64 = (0..3).map(|a| (at[a] as f64 - c[a] as f64).powi(2)).sum();
                needed = needed.max(d2.sqrt());
            }
        }
        spheres.push((grid.centre(c[0], c[1], c[2]), needed * h + grow));
    }
    spheres
}

impl Fit {
    /// Measures the fit against its mesh (see [`FitReport`]): 64 directions on each sphere
    /// (a Fibonacci lattice), those not inside another sphere being the union's boundary.
    pub fn report(&self, points: &[Vector3<f64>], triangles: &[[u32; 3]]) -> FitReport {
        let inside_any = |p: &Vector3<f64>, skip: usize| {
            self.spheres
                .iter()
                .enumerate()
                .any(|(s, (c, r))| s != skip && (p - c).norm() < *r)
        };
        let mesh = parry3d_f64::shape::TriMesh::new(
            points.iter().map(to_parry).collect(),
            triangles.to_vec(),
        )
        .ok();
        let distance = |p: &Vector3<f64>| match &mesh {
            Some(m) => m.distance_to_local_point(to_parry(p), false),
            None => points
                .iter()
                .map(|q| (p - q).norm())
                .fold(f64::INFINITY, f64::min),
        };
        let (mut worst, mut sum, mut count) = (0.0f64, 0.0, 0usize);
        for (s, (c, r)) in self.spheres.iter().enumerate() {
            for dir in fibonacci_directions(64) {
                let p = c + dir * *r;
                if inside_any(&p, s) {
                    continue;
                }
                let interior = self
                    .grid
                    .voxel_of(&p)
                    .is_some_and(|v| self.grid.interior[v]);
                let over = if interior { 0.0 } else { distance(&p) };
                worst = worst.max(over);
                sum += over;
                count += 1;
            }
        }
        let mut samples: Vec<Vector3<f64>> = points.to_vec();
        for t in triangles {
            let [a, b, c] = t.map(|i| points[i as usize]);
            samples.extend([
                (a + b) / 2.0,
                (b + c) / 2.0,
                (c + a) / 2.0,
                (a + b + c) / 3.0,
            ]);
        }
        let inside = samples.iter().filter(|p| inside_any(p, usize::MAX)).count();
        FitReport {
            spheres: self.spheres.len(),
            voxel: self.voxel,
            slack: self.slack,
            bound: self.slack + (2.0 * 3f64.sqrt() - 0.5) * self.voxel,
            overshoot_max: worst,
            overshoot_mean: if count > 0 { sum / count as f64 } else { 0.0 },
            coverage: inside as f64 / samples.len().max(1) as f64,
            volume_ratio: self.volume_ratio(),
        }
    }

    /// The spheres' union volume (counted on a half-voxel lattice) over the solid voxels'
    /// volume.
    fn volume_ratio(&self) -> f64 {
        let solid = self.grid.solid.iter().filter(|&&s| s).count() as f64 * self.voxel.powi(3);
        let (lo, hi) = bounds(self.spheres.iter().copied());
        if solid == 0.0 || self.spheres.is_empty() {
            return 1.0;
        }
        let step = self.voxel / 2.0;
        let n = ((hi - lo) / step).map(|x| x.ceil() as usize);
        let mut inside = 0usize;
        for k in 0..n.z {
            for j in 0..n.y {
                for i in 0..n.x {
                    let p =
                        lo + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * step;
                    if self
                        .spheres
                        .iter()
                        .any(|(c, r)| (p - c).norm_squared() < r * r)
                    {
                        inside += 1;
                    }
                }
            }
        }
        inside as f64 * step.powi(3) / solid
    }
}

/// The axis-aligned bounds of balls (centre, radius); points are balls of radius 0.
fn bounds(balls: impl Iterator<Item = (Vector3<f64>, f64)>) -> (Vector3<f64>, Vector3<f64>) {
    balls.fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), (c, r)| (lo.inf(&c.add_scalar(-r)), hi.sup(&c.add_scalar(r))),
    )
}

/// `n` unit vectors spread evenly over the sphere (the Fibonacci lattice).
fn fibonacci_directions(n: usize) -> impl Iterator<Item = Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n).map(move |i| {
        let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
        let r = (1.0 - z * z).sqrt();
        let phi = golden * i as f64;
        Vector3::new(r * phi.cos(), r * phi.sin(), z)
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A closed prism: the polygon `outline` (counter-clockwise in xy, star-shaped about its
    /// first vertex) extruded over z ∈ [0, height].
    fn prism(outline: &[[f64; 2]], height: f64) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let n = outline.len() as u32;
        let mut points: Vec<Vector3<f64>> = outline
            .iter()
            .map(|p| Vector3::new(p[0], p[1], 0.0))
            .collect();
        points.extend(outline.iter().map(|p| Vector3::new(p[0], p[1], height)));
        let mut triangles = Vec::new();
        for i in 0..n {
            let j = (i + 1) % n;
            triangles.extend([[i, j, n + j], [i, n + j, n + i]]);
        }
        for k in 1..n - 1 {
            triangles.extend([[0, k + 1, k], [n, n + k, n + k + 1]]);
        }
        (points, triangles)
    }

    /// An L, 12 × 12 cm with 4 cm arms, 3 cm thick: a bounding-box fit fills its missing
    /// 8 × 8 cm corner (overshoot ≈ 5.7 cm at the inner corner).
    pub(crate) fn ell() -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let outline = [
            [0.04, 0.04],
            [0.04, 0.12],
            [0.0, 0.12],
            [0.0, 0.0],
            [0.12, 0.0],
            [0.12, 0.04],
        ];
        prism(&outline, 0.03)
    }

    #[test]
    fn spheres_cover_a_concave_mesh_and_overshoot_it_within_the_bound() {
        let (points, triangles) = ell();
        let options = FitOptions::default();
        let fit = fit(&points, &triangles, &options);
        let report = fit.report(&points, &triangles);
        assert_eq!(fit.voxel, 0.005, "longest side 12 cm / 24");
        assert_eq!(report.coverage, 1.0);
        // 16 spheres need the slack raised twice: 5 mm × 1.5² = 11.25 mm.
        assert!(report.spheres <= 16 && (report.slack - 0.01125).abs() < 1e-12);
        assert!(report.overshoot_max <= report.bound, "{report:?}");
        // The measured overshoot (17.8 mm): inside the bound (11.25 + (2√3 − ½)·5 = 26.1 mm)
        // and well short of a bounding box's 5.7 cm.
        assert!(report.overshoot_max < 0.02, "{report:?}");
        assert!(report.volume_ratio < 2.5, "{report:?}");
        // No sphere centre in the L's missing corner (x, y > 4 cm).
        assert!(fit.spheres.iter().all(|(c, _)| c.x < 0.045 || c.y < 0.045));
    }

    #[test]
    fn a_finer_voxel_and_less_slack_fit_tighter_with_more_spheres() {
        let (points, triangles) = ell();
        let coarse = fit(&points, &triangles, &FitOptions::default());
        let fine_options = FitOptions {
            voxel: Some(0.0025),
            slack: 0.002,
            max_spheres: 1000,
        };
        let fine = fit(&points, &triangles, &fine_options);
        let (rc, rf) = (
            coarse.report(&points, &triangles),
            fine.report(&points, &triangles),
        );
        assert_eq!(rf.coverage, 1.0);
        assert!(rf.overshoot_max <= rf.bound && rf.bound < rc.bound);
        assert!(rf.overshoot_max < rc.overshoot_max, "{rf:?} vs {rc:?}");
        assert!(rf.spheres > rc.spheres);
    }

    #[test]
    fn an_open_mesh_gets_a_shell_of_spheres_that_still_covers_its_surface() {
        // The L without its caps: the flood fill leaks in, only surface voxels are solid.
        let (points, mut triangles) = ell();
        triangles.truncate(12);
        let fit = fit(&points, &triangles, &FitOptions::default());
        let report = fit.report(&points, &triangles);
        assert_eq!(report.coverage, 1.0);
        assert!(report.overshoot_max <= report.bound, "{report:?}");
    }

    #[test]
    fn the_one_dimensional_transform_is_the_brute_force_minimum() {
        let inf = f64::INFINITY;
        let f = [inf, 0.0, inf, inf, inf, 2.0, inf, 0.0, inf, inf];
        let mut out = [0.0; 10];
        squared_edt_1d(&f, &mut out);
        for (x, o) in out.iter().enumerate() {
            let want = (0..f.len())
                .map(|q| (x as f64 - q as f64).powi(2) + f[q])
                .fold(inf, f64::min);
            assert_eq!(*o, want, "x = {x}");
        }
        squared_edt_1d(&[inf; 4], &mut out[..4]);
        assert!(out[..4].iter().all(|o| o.is_infinite()));
    }
}
