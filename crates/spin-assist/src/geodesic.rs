//! The *geodesic* likelihood's field (beyond the paper; DESIGN §6): for each goal, the
//! cost-to-go of the tool through free space, computed once per scene on a voxel grid by
//! Dijkstra's algorithm with 26-connected Euclidean steps. Its descent direction "knows the
//! way round" an obstacle, where the myopic prediction (one resolve of the goal's attractor)
//! points into it.
//!
//! A voxel is free when its centre is at least `clearance` from every obstacle part
//! ([`VoxelGrid`]: the targets' own objects do not block, the tool must reach them). The grid
//! covers the start tool position and every target with a 0.15 m margin, and as far above
//! them; the planar robots' scenes get a single layer.

use nalgebra::Vector3;
use spin_scene::grid::{GridBounds, Open, VoxelGrid};
use spin_scene::Scene;
use std::collections::BinaryHeap;

/// How far the field's grid reaches round the start and the targets.
const BOUNDS: GridBounds = GridBounds {
    margin: 0.15,
    headroom: 0.15,
};

/// Per-goal cost-to-go on a voxel grid.
#[derive(Clone, Debug)]
pub struct GeodesicField {
    grid: VoxelGrid,
    clearance: f64,
    /// `cost[goal][voxel]`: path length to the goal (m), ∞ where unreachable.
    cost: Vec<Vec<f64>>,
}

impl GeodesicField {
    /// The field of `scene` with voxels of `cell` metres, keeping `clearance` from obstacles;
    /// `tool` is the tool position at the start (base frame).
    pub fn new(scene: &Scene, tool: &Vector3<f64>, cell: f64, clearance: f64) -> GeodesicField {
        let grid = VoxelGrid::new(scene, tool, cell, BOUNDS, clearance);
        let mut field = GeodesicField {
            grid,
            clearance,
            cost: Vec::new(),
        };
        field.cost = scene
            .targets
            .iter()
            .map(|t| field.dijkstra(&t.pose.trans))
            .collect();
        field
    }

    fn free(&self, v: usize) -> bool {
        self.grid.clearance(v) >= self.clearance
    }

    fn dijkstra(&self, goal: &Vector3<f64>) -> Vec<f64> {
        let mut cost = vec![f64::INFINITY; self.grid.len()];
        let Some(start) = self.grid.voxel(goal) else {
            return cost;
        };
        let mut heap = BinaryHeap::new();
        cost[start] = 0.0;
        heap.push(Open(0.0, start));
        while let Some(Open(c, v)) = heap.pop() {
            if c > cost[v] {
                continue;
            }
            for (n, step) in self.grid.neighbours(v) {
                if !self.free(n) {
                    continue;
                }
                let nc = c + step;
                if nc < cost[n] {
                    cost[n] = nc;
                    heap.push(Open(nc, n));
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
        let Some(v) = self.grid.voxel(p) else {
            return straight;
        };
        let cost = &self.cost[g];
        if !cost[v].is_finite() || cost[v] == 0.0 {
            return straight;
        }
        let best = self
            .grid
            .neighbours(v)
            .filter(|(n, _)| cost[*n].is_finite())
            .min_by(|a, b| cost[a.0].total_cmp(&cost[b.0]));
        match best {
            Some((n, _)) if cost[n] < cost[v] => {
                (self.grid.centre(n) - self.grid.centre(v)).normalize()
            }
            _ => straight,
        }
    }

    /// The cost-to-go of goal `g` at `p` (m), ∞ outside the grid or unreachable.
    pub fn cost_to_go(&self, g: usize, p: &Vector3<f64>) -> f64 {
        self.grid
            .voxel(p)
            .map_or(f64::INFINITY, |v| self.cost[g][v])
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
