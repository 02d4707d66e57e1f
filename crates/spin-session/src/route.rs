//! The synthetic operators' own route planning: a person looks at the scene and picks a way
//! round the obstacles for the tool, keeping a comfortable distance from them. This is the
//! operator's side of the experiment; the controller never sees it (its geodesic likelihood
//! builds its own field, at another resolution and clearance, and never a route).
//!
//! A* over a [`VoxelGrid`] of [`ROUTE_CELL`] with 26-connected Euclidean steps and the
//! straight-line heuristic (admissible, so the path is shortest on the grid), then shortened by
//! line of sight (string pulling: from each kept point, jump to the farthest later point the
//! straight segment to which stays free), so the route is a few straight legs as a person
//! would describe it, not a staircase of voxels.
//!
//! A voxel is passable when its clearance is at least the operator's margin, relaxed to its
//! distance from the start or the goal near them (down to [`MIN_CLEARANCE`]): targets sit on
//! tables and in shelves, closer to a surface than the margin.
//!
//! The lengths here are the Panda's; the map of a scene whose robot has a `length_scale` `s`
//! has every one of them (voxel, bounds, clearances) times `s`: the same voxels round a scene
//! scaled by `s`, as the operators' own lengths ([`crate::operators`]).

use nalgebra::Vector3;
use spin_scene::grid::{GridBounds, VoxelGrid};
use spin_scene::Scene;

/// Voxel size of the operators' map (m, on the Panda).
pub const ROUTE_CELL: f64 = 0.03;
/// The least clearance a route keeps anywhere, at the start and the goal included (m).
pub const MIN_CLEARANCE: f64 = 0.01;
/// Largest margin an operator may ask for (m): clearances are computed up to this.
pub const MAX_MARGIN: f64 = 0.15;

/// How far the map reaches round the start and the targets: far enough to pass over a shelf.
const BOUNDS: GridBounds = GridBounds {
    margin: 0.2,
    headroom: 0.3,
};

/// An operator's map of a scene: free space at [`ROUTE_CELL`], computed once per scene and
/// shared by every operator in it.
#[derive(Clone, Debug)]
pub struct RouteMap {
    grid: VoxelGrid,
    /// [`MIN_CLEARANCE`] and [`MAX_MARGIN`] times the robot's `length_scale`.
    min_clearance: f64,
    max_margin: f64,
}

impl RouteMap {
    /// The map of `scene`, round its start tool position and its targets, its lengths times
    /// the robot's `length_scale`.
    pub fn new(scene: &Scene) -> RouteMap {
        let tool = scene.start_tool_pose().trans;
        let s = scene.robot.length_scale;
        let bounds = GridBounds {
            margin: BOUNDS.margin * s,
            headroom: BOUNDS.headroom * s,
        };
        RouteMap {
            grid: VoxelGrid::new(scene, &tool, ROUTE_CELL * s, bounds, MAX_MARGIN * s),
            min_clearance: MIN_CLEARANCE * s,
            max_margin: MAX_MARGIN * s,
        }
    }

    /// The clearance a route point at `p` needs, going from `from` to `to` with `margin`.
    fn required(
        &self,
        p: &Vector3<f64>,
        from: &Vector3<f64>,
        to: &Vector3<f64>,
        margin: f64,
    ) -> f64 {
        let near = (p - from).norm().min((p - to).norm());
        near.clamp(self.min_clearance, margin.min(self.max_margin))
    }

    fn passable(&self, v: usize, from: &Vector3<f64>, to: &Vector3<f64>, margin: f64) -> bool {
        let c = self.grid.centre(v);
        self.grid.clearance(v) >= self.required(&c, from, to, margin)
    }

    /// Whether the straight segment `a → b` stays passable (sampled every half voxel).
    fn visible(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        from: &Vector3<f64>,
        to: &Vector3<f64>,
        margin: f64,
    ) -> bool {
        let n = ((b - a).norm() / (0.5 * self.grid.cell())).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            self.grid
                .voxel(&p)
                .is_some_and(|v| self.passable(v, from, to, margin))
        })
    }

    /// A route from `from` to `to` keeping `margin` from the obstacles: the waypoints after
    /// `from`, ending at `to`; `None` when the map has no such way (or either end is off it).
    pub fn plan(
        &self,
        from: &Vector3<f64>,
        to: &Vector3<f64>,
        margin: f64,
    ) -> Option<Vec<Vector3<f64>>> {
        let g = &self.grid;
        let (start, goal) = (g.voxel(from)?, g.voxel(to)?);
        let goal_centre = g.centre(goal);
        let search = g.best_first(
            [(start, 0.0)],
            |n| self.passable(n, from, to, margin),
            |v| (g.centre(v) - goal_centre).norm(),
            Some(goal),
        );
        let (cost, parent) = (search.cost, search.parent);
        if !cost[goal].is_finite() {
            return None;
        }
        let mut path = vec![*to];
        let mut v = parent[goal];
        while v != start && v != usize::MAX {
            path.push(g.centre(v));
            v = parent[v];
        }
        path.push(*from);
        path.reverse();
        // String pulling.
        let mut route = Vec::new();
        let mut i = 0;
        while i + 1 < path.len() {
            let j = (i + 1..path.len())
                .rev()
                .find(|&j| self.visible(&path[i], &path[j], from, to, margin))
                .unwrap_or(i + 1);
            route.push(path[j]);
            i = j;
        }
        Some(route)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(name: &str) -> Scene {
        Scene::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("../../scenes/{name}.toml")),
        )
        .unwrap()
    }

    #[test]
    fn the_route_goes_round_the_l_in_a_few_straight_legs() {
        let s = scene("l-toy");
        let start = Vector3::new(0.0, -0.6, 0.0);
        let map = RouteMap::new(&s);
        let goal = s.targets[0].pose.trans; // "behind", straight past the long bar
        let route = map.plan(&start, &goal, 0.08).expect("a way round");
        assert_eq!(*route.last().unwrap(), goal);
        assert!(route.len() >= 2 && route.len() <= 5, "{route:?}");
        // Every leg keeps the margin (but near the ends), checked on the geometry itself.
        let parts: Vec<_> = s.obstacles.iter().flat_map(|o| o.parts.iter()).collect();
        let mut prev = start;
        let mut length = 0.0;
        for w in &route {
            for k in 0..=50 {
                let p = prev + (w - prev) * (k as f64 / 50.0);
                let need = map.required(&p, &start, &goal, 0.08);
                for part in &parts {
                    if let Some(prox) = part.sphere_proximity(&p, 0.0, 0.2) {
                        // Half a voxel diagonal of slack: passability is judged at centres.
                        let slack = 0.5 * ROUTE_CELL * 3f64.sqrt();
                        assert!(prox.distance >= need - slack, "{p:?}: {}", prox.distance);
                    }
                }
            }
            length += (w - prev).norm();
            prev = *w;
        }
        // Longer than straight (blocked), shorter than a wide loop.
        let straight = (goal - start).norm();
        assert!(
            length > straight + 0.2 && length < 2.5 * straight,
            "{length}"
        );
    }

    #[test]
    fn an_open_target_is_one_straight_leg() {
        let s = scene("toy");
        let start = Vector3::new(0.0, -0.6, 0.0);
        let map = RouteMap::new(&s);
        let goal = s.targets[2].pose.trans;
        assert_eq!(map.plan(&start, &goal, 0.08), Some(vec![goal]));
    }

    #[test]
    fn the_route_over_the_shelf_keeps_clear_of_its_boards() {
        let s = scene("shelf-l");
        let tool = s.start_tool_pose().trans;
        let map = RouteMap::new(&s);
        let goal = s.targets[0].pose.trans;
        let route = map.plan(&tool, &goal, 0.08).expect("a way in");
        assert!(route.len() >= 2, "{route:?}");
    }
}
