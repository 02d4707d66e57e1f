//! The geodesic field (beyond the paper; DESIGN §6): for each goal, the cost-to-go of the
//! tool through free space to the goal's **approach segment** (from the pre-grasp point,
//! `pregrasp` back along the approach axis, to the grasp point; each voxel on it seeded at
//! its distance to the grasp point), computed once per scene on a voxel grid by Dijkstra's
//! algorithm with 26-connected Euclidean steps. Its descent "knows the way round"
//! — and over — an obstacle, where a straight attractor points into it.
//!
//! Two uses: the *geodesic* likelihood takes the descent direction as a goal's predicted
//! motion ([`GeodesicField::direction`]), and the guided goal attractor pulls towards a
//! look-ahead point on the descent path, then down the approach axis
//! ([`GeodesicField::lookahead`]).
//!
//! A voxel is free when its centre is at least `clearance` from every obstacle part
//! ([`VoxelGrid`]: the targets' own objects do not block, the tool must reach them). The grid
//! covers the start tool position and every target with a [`MARGIN`] on each side, and
//! reaches [`HEADROOM`] above the highest obstacle top within that footprint, so the way
//! over a shelf is in it (the first field stopped 4 cm above a 30 cm board, so no voxel
//! above the board was free and the cost-to-go ran round the end of the L, 0.85 m; over the
//! board it is 0.61 m, against 0.29 m in a straight line). The planar robots' scenes get a single layer, and no pre-grasp
//! offset (their approach axis leaves the plane).

use nalgebra::Vector3;
use spin_scene::grid::{GridBounds, VoxelGrid};
use spin_scene::World;

/// Added round the start and the targets on every side (m).
pub const MARGIN: f64 = 0.15;
/// The grid reaches this far above the highest obstacle top (and the start and targets) (m).
pub const HEADROOM: f64 = 0.15;
/// How far (in voxels) [`GeodesicField::lookahead`] looks for a free voxel with a way to the
/// goal when the tool's own voxel has none (it is nearer an obstacle than the clearance).
const SEARCH_RINGS: usize = 2;

/// Per-goal cost-to-go on a voxel grid.
#[derive(Clone, Debug)]
pub struct GeodesicField {
    grid: VoxelGrid,
    clearance: f64,
    /// `cost[goal][voxel]`: path length to the goal's grasp point (m) through its approach
    /// segment, ∞ where unreachable.
    cost: Vec<Vec<f64>>,
    /// Each goal's grasp point and pre-grasp point.
    grasp: Vec<Vector3<f64>>,
    pregrasp: Vec<Vector3<f64>>,
}

impl GeodesicField {
    /// The field of `scene` with voxels of `cell` metres, keeping `clearance` from obstacles,
    /// with pre-grasp points `pregrasp` metres back along each approach axis; `tool` is the
    /// tool position at the start (base frame).
    pub fn new(
        scene: &World,
        tool: &Vector3<f64>,
        cell: f64,
        clearance: f64,
        pregrasp: f64,
    ) -> GeodesicField {
        let bounds = GridBounds {
            margin: MARGIN,
            headroom: HEADROOM,
        };
        let (lo, mut hi) = VoxelGrid::task_box(scene, tool, bounds);
        if hi.z > lo.z {
            // Over every obstacle part standing in the footprint: its top plus the clearance
            // and the headroom (half-spaces and parts outside the footprint do not count).
            for part in scene.obstacles.iter().flat_map(|o| o.parts.iter()) {
                let (a, b) = part.aabb;
                let overlaps = (0..2).all(|k| a[k] <= hi[k] && b[k] >= lo[k]);
                if overlaps && b.z.is_finite() {
                    hi.z = hi.z.max(b.z + clearance + HEADROOM);
                }
            }
        }
        let grid = VoxelGrid::over_box(scene, lo, hi, cell, clearance);
        let back = if grid.planar() { 0.0 } else { pregrasp };
        let grasp: Vec<Vector3<f64>> = scene.targets.iter().map(|t| t.pose.trans).collect();
        let pregrasp: Vec<Vector3<f64>> = scene
            .targets
            .iter()
            .map(|t| t.pose.trans - t.pose.rot.column(2) * back)
            .collect();
        let mut field = GeodesicField {
            grid,
            clearance,
            cost: Vec::new(),
            grasp,
            pregrasp,
        };
        field.cost = (0..field.grasp.len()).map(|g| field.dijkstra(g)).collect();
        field
    }

    fn free(&self, v: usize) -> bool {
        self.grid.clearance(v) >= self.clearance
    }

    /// Dijkstra from the approach segment of goal `g` (pre-grasp → grasp): every voxel on it
    /// is a seed at its distance from the grasp point along the segment.
    fn dijkstra(&self, g: usize) -> Vec<f64> {
        let (pre, grasp) = (self.pregrasp[g], self.grasp[g]);
        let length = (pre - grasp).norm();
        let samples = (length / (0.25 * self.grid.cell())).ceil() as usize;
        let seeds = (0..=samples).filter_map(|k| {
            let along = length * k as f64 / samples.max(1) as f64;
            let p = grasp + (pre - grasp) * (along / length.max(1e-12));
            self.grid.voxel(&p).map(|v| (v, along))
        });
        self.grid
            .best_first(seeds, |n| self.free(n), |_| 0.0, None)
            .cost
    }

    /// The point of goal `g`'s approach segment nearest `p`, if `p` is within a voxel of it.
    fn on_segment(&self, g: usize, p: &Vector3<f64>) -> Option<Vector3<f64>> {
        let (pre, grasp) = (self.pregrasp[g], self.grasp[g]);
        let axis = pre - grasp;
        let t = if axis.norm_squared() > 0.0 {
            ((p - grasp).dot(&axis) / axis.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let foot = grasp + axis * t;
        ((foot - p).norm() <= self.grid.cell()).then_some(foot)
    }

    /// The neighbour of `v` with the lowest finite cost of goal `g`, if lower than `v`'s.
    fn descent(&self, g: usize, v: usize) -> Option<usize> {
        let cost = &self.cost[g];
        self.grid
            .neighbours(v)
            .map(|(n, _)| n)
            .filter(|&n| cost[n] < cost[v])
            .min_by(|&a, &b| cost[a].total_cmp(&cost[b]))
    }

    /// The unit direction of steepest descent of goal `g`'s cost-to-go at `p` (towards the
    /// lowest-cost neighbouring voxel); the straight direction to `goal` where the field has
    /// none (outside the grid, in an obstacle, unreachable, or at the grasp point's voxel).
    pub fn direction(&self, g: usize, p: &Vector3<f64>, goal: &Vector3<f64>) -> Vector3<f64> {
        let straight = (goal - p)
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::zeros);
        let Some(v) = self.grid.voxel(p) else {
            return straight;
        };
        if !self.cost[g][v].is_finite() {
            return straight;
        }
        match self.descent(g, v) {
            Some(n) => (self.grid.centre(n) - self.grid.centre(v)).normalize(),
            None => straight,
        }
    }

    /// The cost-to-go of goal `g` at `p` (m): to the approach segment, then down it to the
    /// grasp point; ∞ outside the grid or unreachable.
    pub fn cost_to_go(&self, g: usize, p: &Vector3<f64>) -> f64 {
        self.grid
            .voxel(p)
            .map_or(f64::INFINITY, |v| self.cost[g][v])
    }

    /// The voxel the descent of goal `g` starts from at `p`: `p`'s own if it has a way to the
    /// goal, else the nearest (then cheapest) such voxel within [`SEARCH_RINGS`] voxels — the
    /// tool may be nearer an obstacle than the clearance, as when it comes down onto an
    /// object beside a wall. `None`: the field has no way from here. Allocation-free.
    fn entry(&self, g: usize, p: &Vector3<f64>) -> Option<usize> {
        let v = self.grid.voxel(p)?;
        let cost = &self.cost[g];
        if cost[v].is_finite() {
            return Some(v);
        }
        self.grid
            .cube(v, SEARCH_RINGS)
            .filter(|&n| cost[n].is_finite())
            .map(|n| ((self.grid.centre(n) - p).norm(), cost[n], n))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)))
            .map(|best| best.2)
    }

    /// The point `distance` metres ahead of `p` along goal `g`'s way in: from `p` through the
    /// voxel centres of the cost-to-go's descent until a voxel on the approach segment, then
    /// along the segment (pre-grasp → grasp) to the grasp point — where the way ends, the grasp
    /// point itself. `None` where the field has no way from `p` (the guided attractor then
    /// fades out). Allocation-free.
    pub fn lookahead(&self, g: usize, p: &Vector3<f64>, distance: f64) -> Option<Vector3<f64>> {
        let step_to = |at: &mut Vector3<f64>, next: Vector3<f64>, left: &mut f64| -> bool {
            let leg = (next - *at).norm();
            if leg >= *left {
                *at += (next - *at) * (*left / leg);
                return true;
            }
            *left -= leg;
            *at = next;
            false
        };
        let mut at = *p;
        let mut left = distance;
        let mut foot = self.on_segment(g, p);
        if foot.is_none() {
            let mut v = self.entry(g, p)?;
            // At most one step per voxel of the grid (the descent strictly lowers the cost).
            for _ in 0..self.grid.len() {
                foot = self.on_segment(g, &self.grid.centre(v));
                if foot.is_some() {
                    break;
                }
                if step_to(&mut at, self.grid.centre(v), &mut left) {
                    return Some(at);
                }
                match self.descent(g, v) {
                    Some(n) => v = n,
                    None => break,
                }
            }
        }
        if let Some(foot) = foot {
            if step_to(&mut at, foot, &mut left) {
                return Some(at);
            }
        }
        step_to(&mut at, self.grasp[g], &mut left);
        Some(at)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(name: &str) -> spin_scene::Scene {
        spin_scene::Scene::load(std::path::Path::new(&format!(
            "{}/../../scenes/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        )))
        .unwrap()
    }

    #[test]
    fn the_field_goes_round_the_l() {
        let scene = scene("l-toy");
        let start = Vector3::new(0.0, -0.6, 0.0);
        let field = GeodesicField::new(&scene, &start, 0.02, 0.05, 0.1);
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

    /// On shelf-l the way to the mug goes over the front board (0.30 m high), not round the
    /// end of the L, and the look-ahead point climbs first, then comes down the approach axis.
    #[test]
    fn the_way_to_the_mug_goes_over_the_shelf() {
        let scene = scene("shelf-l");
        let mug = scene.true_target.unwrap();
        let tool = scene.start_tool_pose().trans;
        let field = GeodesicField::new(&scene, &tool, 0.02, 0.05, 0.1);
        let grasp = scene.targets[mug].pose.trans;
        let way = field.cost_to_go(mug, &tool);
        // Over the board: up from 0.19 to at least 0.35 (top 0.30 + clearance), across, and
        // down to the pre-grasp point 0.17 and the grasp 0.07: about 0.16 + 0.24 + 0.18 + 0.1.
        // Round the end of the L it is over 0.8 m.
        eprintln!(
            "shelf-l: cost-to-go of the mug {way:.3} m (straight {:.3} m)",
            (grasp - tool).norm()
        );
        assert!(way < 0.75, "{way}");
        let ahead = field.lookahead(mug, &tool, 0.1).unwrap();
        assert!(
            ahead.z > tool.z + 0.05,
            "{ahead:?} should climb from {tool:?}"
        );
        // Above the mug, on its axis: the look-ahead point is on the axis, below the tool.
        let above = grasp + Vector3::new(0.0, 0.0, 0.12);
        let ahead = field.lookahead(mug, &above, 0.1).unwrap();
        assert!(
            (ahead.xy() - grasp.xy()).norm() < 0.015 && ahead.z < above.z - 0.05,
            "{ahead:?}"
        );
        // Inside the board there is no way.
        assert!(field
            .lookahead(mug, &Vector3::new(0.5, 0.12, 0.15), 0.1)
            .is_none());
    }
}
