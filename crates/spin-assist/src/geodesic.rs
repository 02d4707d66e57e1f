//! The *geodesic* likelihood's field (beyond the paper; DESIGN §6): for each goal, the
//! cost-to-go of the tool through free space, computed once per scene on a voxel grid by
//! Dijkstra's algorithm with 26-connected Euclidean steps. Its descent direction "knows the
//! way round" an obstacle, where the myopic prediction (one resolve of the goal's attractor)
//! points into it.
//!
//! A voxel is free when its centre is at least `clearance` from every obstacle part (the
//! targets' own objects do not block: the tool must reach them). The grid covers the robot's
//! reach around its base (`reach` from the start tool pose's horizontal distance and height,
//! plus a margin) and every target; a scene whose targets and start share one height (the
//! planar robots) gets a single layer.

use nalgebra::Vector3;
use spin_scene::Scene;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Per-goal cost-to-go on a voxel grid.
#[derive(Clone, Debug)]
pub struct GeodesicField {
    origin: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    free: Vec<bool>,
    /// `cost[goal][voxel]`: path length to the goal (m), ∞ where unreachable.
    cost: Vec<Vec<f64>>,
}

#[derive(PartialEq)]
struct Entry(f64, usize);

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0) // min-heap
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl GeodesicField {
    /// The field of `scene` with voxels of `cell` metres, keeping `clearance` from obstacles;
    /// `tool` is the tool position at the start (base frame).
    pub fn new(scene: &Scene, tool: &Vector3<f64>, cell: f64, clearance: f64) -> GeodesicField {
        let margin = 0.15;
        let mut lo = *tool;
        let mut hi = *tool;
        for t in &scene.targets {
            lo = lo.inf(&t.pose.trans);
            hi = hi.sup(&t.pose.trans);
        }
        let planar = (hi.z - lo.z).abs() < 1e-9;
        lo -= Vector3::repeat(margin);
        hi += Vector3::repeat(margin);
        if planar {
            lo.z = tool.z;
            hi.z = tool.z;
        } else {
            // Room to pass over what stands between: up to the reach of the start pose.
            hi.z = hi.z.max(tool.z + margin);
        }
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell).ceil() as usize + 1).max(1));
        let n = dims[0] * dims[1] * dims[2];
        let mut field = GeodesicField {
            origin: lo,
            cell,
            dims,
            free: vec![true; n],
            cost: Vec::new(),
        };
        let parts: Vec<&spin_scene::geometry::Part> = scene
            .obstacles
            .iter()
            .flat_map(|o| o.parts.iter())
            .collect();
        for v in 0..n {
            let c = field.centre(v);
            field.free[v] = parts.iter().all(|p| {
                p.sphere_proximity(&c, 0.0, clearance)
                    .is_none_or(|prox| prox.distance >= clearance)
            });
        }
        field.cost = scene
            .targets
            .iter()
            .map(|t| field.dijkstra(&t.pose.trans))
            .collect();
        field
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

    fn centre(&self, v: usize) -> Vector3<f64> {
        let i = self.coords(v);
        self.origin + Vector3::new(i[0] as f64, i[1] as f64, i[2] as f64) * self.cell
    }

    /// The voxel containing `p`, if inside the grid.
    fn voxel(&self, p: &Vector3<f64>) -> Option<usize> {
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

    fn neighbours(&self, v: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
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

    fn dijkstra(&self, goal: &Vector3<f64>) -> Vec<f64> {
        let mut cost = vec![f64::INFINITY; self.free.len()];
        let Some(start) = self.voxel(goal) else {
            return cost;
        };
        let mut heap = BinaryHeap::new();
        cost[start] = 0.0;
        heap.push(Entry(0.0, start));
        while let Some(Entry(c, v)) = heap.pop() {
            if c > cost[v] {
                continue;
            }
            for (n, step) in self.neighbours(v) {
                if !self.free[n] {
                    continue;
                }
                let nc = c + step;
                if nc < cost[n] {
                    cost[n] = nc;
                    heap.push(Entry(nc, n));
                }
            }
        }
        cost
    }

    /// The unit direction of steepest descent of goal `g`'s cost-to-go at `p` (towards the
    /// lowest-cost neighbouring voxel); the straight direction to `goal` where the field has
    /// none (outside the grid, in an obstacle, unreachable, or at the goal's voxel).
    pub fn direction(&self, g: usize, p: &Vector3<f64>, goal: &Vector3<f64>) -> Vector3<f64> {
        let straight = (goal - p)
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::zeros);
        let Some(v) = self.voxel(p) else {
            return straight;
        };
        let cost = &self.cost[g];
        if !cost[v].is_finite() || cost[v] == 0.0 {
            return straight;
        }
        let best = self
            .neighbours(v)
            .filter(|(n, _)| cost[*n].is_finite())
            .min_by(|a, b| cost[a.0].total_cmp(&cost[b.0]));
        match best {
            Some((n, _)) if cost[n] < cost[v] => (self.centre(n) - self.centre(v)).normalize(),
            _ => straight,
        }
    }

    /// The cost-to-go of goal `g` at `p` (m), ∞ outside the grid or unreachable.
    pub fn cost_to_go(&self, g: usize, p: &Vector3<f64>) -> f64 {
        self.voxel(p).map_or(f64::INFINITY, |v| self.cost[g][v])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_field_goes_round_the_l() {
        let scene = Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/l-toy.toml"
        )))
        .unwrap();
        let start = Vector3::new(0.0, -0.6, 0.0);
        let field = GeodesicField::new(&scene, &start, 0.02, 0.05);
        let goal = scene.targets[0].pose.trans; // "behind", straight above the start
                                                // Straight up is blocked by the L's long bar: the descent direction turns sideways,
                                                // and the path is longer than the straight line.
        let below_bar = Vector3::new(0.0, -0.05, 0.0); // 11 cm under the bar
        let d = field.direction(0, &below_bar, &goal);
        assert!(
            d.y < 0.9,
            "{d:?}: the field should not point straight through the bar"
        );
        assert!(field.cost_to_go(0, &start) > (goal - start).norm() + 0.1);
        // In the open, towards an unobstructed target, it points (nearly) straight at it.
        let open = scene.targets[1].pose.trans;
        let from = Vector3::new(-0.3, -0.5, 0.0);
        let d = field.direction(1, &from, &open);
        assert!(d.dot(&(open - from).normalize()) > 0.9, "{d:?}");
    }
}
