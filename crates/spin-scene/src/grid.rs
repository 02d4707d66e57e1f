//! A voxel grid over a scene's workspace holding each voxel centre's clearance to the
//! obstacles, for planners that reason about free space at the scale of the tool: the
//! controller's geodesic cost-to-go field and the synthetic operators' own route planner use it
//! with their own resolutions and margins.
//!
//! The grid covers the start tool position and every target, widened by `margin` on each side
//! and upwards to `headroom` above the highest of them (room to pass over what stands between);
//! a scene whose start and targets share one height (the planar robots) gets a single layer.
//! The targets' own objects are not obstacles here: the tool must reach them.

use crate::geometry::Part;
use crate::World;
use nalgebra::Vector3;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Voxel grid with clamped clearances.
#[derive(Clone, Debug)]
pub struct VoxelGrid {
    origin: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    /// Distance from each voxel centre to the nearest obstacle part, clamped to `max_clearance`
    /// (negative inside an obstacle).
    clearance: Vec<f64>,
}

/// How far the grid reaches round the start and the targets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridBounds {
    /// Added on every side (m).
    pub margin: f64,
    /// The grid reaches this far above the highest of the start and the targets (m).
    pub headroom: f64,
}

impl VoxelGrid {
    /// The grid of `scene` around `tool` (start tool position, base frame) with voxels of
    /// `cell` metres; clearances are computed up to `max_clearance`.
    pub fn new(
        scene: &World,
        tool: &Vector3<f64>,
        cell: f64,
        bounds: GridBounds,
        max_clearance: f64,
    ) -> VoxelGrid {
        let (lo, hi) = Self::task_box(scene, tool, bounds);
        Self::over_box(scene, lo, hi, cell, max_clearance)
    }

    /// The box `(lo, hi)` that [`VoxelGrid::new`] covers: the start tool position and every
    /// target, widened by `bounds` (a single layer at the tool's height when they all share it).
    pub fn task_box(
        scene: &World,
        tool: &Vector3<f64>,
        bounds: GridBounds,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = *tool;
        let mut hi = *tool;
        for t in &scene.targets {
            lo = lo.inf(&t.pose.trans);
            hi = hi.sup(&t.pose.trans);
        }
        let planar = (hi.z - lo.z).abs() < 1e-9;
        lo -= Vector3::repeat(bounds.margin);
        hi += Vector3::repeat(bounds.margin);
        if planar {
            lo.z = tool.z;
            hi.z = tool.z;
        } else {
            hi.z += (bounds.headroom - bounds.margin).max(0.0);
        }
        (lo, hi)
    }

    /// The grid over the box `lo..=hi` (base frame; `lo.z = hi.z` gives one layer) with
    /// voxels of `cell` metres, clearances computed up to `max_clearance`.
    pub fn over_box(
        scene: &World,
        lo: Vector3<f64>,
        hi: Vector3<f64>,
        cell: f64,
        max_clearance: f64,
    ) -> VoxelGrid {
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell).ceil() as usize + 1).max(1));
        let parts: Vec<&Part> = scene
            .obstacles
            .iter()
            .flat_map(|o| o.parts.iter())
            .collect();
        let mut grid = VoxelGrid {
            origin: lo,
            cell,
            dims,
            clearance: Vec::new(),
        };
        grid.clearance = (0..dims[0] * dims[1] * dims[2])
            .map(|v| {
                let c = grid.centre(v);
                parts
                    .iter()
                    .filter_map(|p| p.sphere_proximity(&c, 0.0, max_clearance))
                    .map(|prox| prox.distance)
                    .fold(max_clearance, f64::min)
            })
            .collect();
        grid
    }

    /// Whether the grid is a single layer (a planar robot's scene).
    pub fn planar(&self) -> bool {
        self.dims[2] == 1
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.clearance.len()
    }

    /// Whether the grid has no voxels (never, by construction).
    pub fn is_empty(&self) -> bool {
        self.clearance.is_empty()
    }

    /// Voxel size (m).
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Clearance of voxel `v`'s centre (m, clamped).
    pub fn clearance(&self, v: usize) -> f64 {
        self.clearance[v]
    }

    fn index(&self, i: [usize; 3]) -> usize {
        (i[2] * self.dims[1] + i[1]) * self.dims[0] + i[0]
    }

    fn coords(&self, v: usize) -> [usize; 3] {
        [
            v % self.dims[0],
            (v / self.dims[0]) % self.dims[1],
            v / (self.dims[0] * self.dims[1]),
        ]
    }

    /// The centre of voxel `v` (base frame).
    pub fn centre(&self, v: usize) -> Vector3<f64> {
        let i = self.coords(v);
        self.origin + Vector3::new(i[0] as f64, i[1] as f64, i[2] as f64) * self.cell
    }

    /// The voxel containing `p`, if inside the grid.
    pub fn voxel(&self, p: &Vector3<f64>) -> Option<usize> {
        let mut i = [0usize; 3];
        for k in 0..3 {
            let x = ((p[k] - self.origin[k]) / self.cell).round();
            if x < 0.0 || x as usize >= self.dims[k] {
                return None;
            }
            i[k] = x as usize;
        }
        Some(self.index(i))
    }

    /// The voxels of the cube of `rings` voxels round `v` on each side (`v` included).
    pub fn cube(&self, v: usize, rings: usize) -> impl Iterator<Item = usize> + '_ {
        let c = self.coords(v);
        let r = rings as i64;
        let side = 2 * rings + 1;
        (0..side * side * side).filter_map(move |k| {
            let o = [k % side, (k / side) % side, k / (side * side)];
            let mut n = [0usize; 3];
            for a in 0..3 {
                let x = c[a] as i64 + o[a] as i64 - r;
                if x < 0 || x >= self.dims[a] as i64 {
                    return None;
                }
                n[a] = x as usize;
            }
            Some(self.index(n))
        })
    }

    /// The 26-connected neighbours of `v` with the Euclidean step length to each (m).
    pub fn neighbours(&self, v: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let c = self.coords(v);
        let d = self.dims;
        (0..27).filter_map(move |k| {
            let o = [k % 3, (k / 3) % 3, k / 9];
            if o == [1, 1, 1] {
                return None;
            }
            let mut n = [0usize; 3];
            let mut len2 = 0.0;
            for a in 0..3 {
                let x = c[a] as i64 + o[a] as i64 - 1;
                if x < 0 || x >= d[a] as i64 {
                    return None;
                }
                n[a] = x as usize;
                len2 += ((o[a] as i64 - 1) as f64).powi(2);
            }
            Some((self.index(n), len2.sqrt() * self.cell))
        })
    }
}

/// What a [`VoxelGrid::best_first`] search found.
#[derive(Clone, Debug)]
pub struct Search {
    /// Path cost to every voxel from the cheapest seed (∞ where not reached).
    pub cost: Vec<f64>,
    /// The voxel each was reached from (`usize::MAX` for the seeds and unreached voxels).
    pub parent: Vec<usize>,
}

impl VoxelGrid {
    /// Best-first search over [`VoxelGrid::neighbours`] from `seeds` (voxel, starting cost)
    /// through the voxels `passable` accepts (seeds are not tested): an entry of the open
    /// set is ranked by `f = cost + heuristic`. With `heuristic = 0` and no goal it is
    /// Dijkstra's algorithm (every voxel's cost); with an admissible heuristic towards `goal`
    /// it is A*, which stops once the goal is taken from the open set (its cost is then
    /// final). Hart, Nilsson & Raphael (1968); the geodesic field and the operators' route
    /// planner both use it.
    pub fn best_first(
        &self,
        seeds: impl IntoIterator<Item = (usize, f64)>,
        passable: impl Fn(usize) -> bool,
        heuristic: impl Fn(usize) -> f64,
        goal: Option<usize>,
    ) -> Search {
        let mut cost = vec![f64::INFINITY; self.len()];
        let mut parent = vec![usize::MAX; self.len()];
        let mut open = BinaryHeap::new();
        for (v, c) in seeds {
            if c < cost[v] {
                cost[v] = c;
                open.push(Open(c + heuristic(v), v));
            }
        }
        while let Some(Open(f, v)) = open.pop() {
            if Some(v) == goal {
                break;
            }
            if f > cost[v] + heuristic(v) + 1e-12 {
                continue; // a stale entry: v was reached more cheaply since
            }
            for (n, step) in self.neighbours(v) {
                let c = cost[v] + step;
                if c < cost[n] && passable(n) {
                    cost[n] = c;
                    parent[n] = v;
                    open.push(Open(c + heuristic(n), n));
                }
            }
        }
        Search { cost, parent }
    }
}

/// A min-heap entry `(f, voxel)` of [`VoxelGrid::best_first`]'s open set.
#[derive(PartialEq)]
struct Open(f64, usize);

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0) // min-heap
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clearances_match_the_geometry_and_voxels_round_trip() {
        let scene = crate::Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/l-toy.toml"
        )))
        .unwrap();
        let start = Vector3::new(0.0, -0.6, 0.0);
        let bounds = GridBounds {
            margin: 0.15,
            headroom: 0.15,
        };
        let grid = VoxelGrid::new(&scene, &start, 0.02, bounds, 0.2);
        // Planar: one layer.
        assert_eq!(grid.dims[2], 1);
        for v in [0, grid.len() / 3, grid.len() - 1] {
            assert_eq!(grid.voxel(&grid.centre(v)), Some(v));
        }
        // The long bar's centre is inside (negative), the start is 0.7 m below the bar
        // (clamped to 0.2).
        let bar = grid.voxel(&Vector3::new(-0.05, 0.1, 0.0)).unwrap();
        assert!(grid.clearance(bar) < 0.0);
        assert_eq!(grid.clearance(grid.voxel(&start).unwrap()), 0.2);
        // A point 0.1 m below the bar's lower face (y = 0.06): clearance 0.1 within a voxel.
        let below = grid.voxel(&Vector3::new(-0.05, -0.04, 0.0)).unwrap();
        let expect = 0.06 - grid.centre(below).y;
        assert!((grid.clearance(below) - expect).abs() < 1e-9);
        assert_eq!(grid.neighbours(below).count(), 8);
    }
}
