//! Random variants of a scene (`name~k`), for evaluations over more than the scenes' own
//! layouts: obstacles, targets and the start perturbed, reproducibly from `k`, and each draw
//! checked as a loaded scene is (start free, targets outside the obstacles and reachable).

use crate::geometry::Shape;
use crate::scene::{obstacle_around, reach_target, Scene};
use nalgebra::Vector3;
use spin_model::spatial::Se3;

impl Scene {
    /// A random variant of the scene (`name~k`): every obstacle but half-spaces moved by up
    /// to `shift` metres in the horizontal plane, every target (with its object and route
    /// hints) likewise, the start joints perturbed by up to `joint_noise` rad (inside their
    /// limits; the hand's fingers are left open), then the arm's posture solved (IK from the
    /// perturbed one) to bring the tool back to the start's orientation where the perturbation
    /// put it. Variants whose start collides or whose targets IK cannot reach are drawn again,
    /// up to 50 times; `None` if none was valid.
    pub fn randomized(&self, k: u64, shift: f64, joint_noise: f64) -> Option<Scene> {
        let mut rng =
            spin_model::sample::SplitMix64::new(0x5eed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let rm = &self.robot;
        let solver = crate::reach::ReachSolver::new(&rm.robot, rm.tcp);
        let start_tool = self.start_tool_pose();
        for _ in 0..50 {
            let mut draw =
                || Vector3::new(rng.uniform(-shift, shift), rng.uniform(-shift, shift), 0.0);
            let mut s = self.clone();
            s.name = format!("{}~{k}", self.name);
            for o in &mut s.obstacles {
                if o.parts
                    .iter()
                    .any(|p| matches!(p.shape, Shape::HalfSpace(_)))
                {
                    continue;
                }
                let d = draw();
                o.parts = o.parts.iter().map(|p| p.translated(&d)).collect();
            }
            for t in &mut s.targets {
                let d = draw();
                t.pose.trans += d;
                t.object = t.object.iter().map(|p| p.translated(&d)).collect();
            }
            let hand = rm.hand.as_ref().map_or(&[][..], |h| &h.joints[..]);
            for (i, (q, j)) in s.start.iter_mut().zip(rm.robot.joints()).enumerate() {
                let noise = rng.uniform(-joint_noise, joint_noise);
                if !hand.contains(&i) {
                    *q = (*q + noise).clamp(j.limits.lower, j.limits.upper);
                }
            }
            // The tool turned back to the start's orientation, where the perturbed posture
            // put it: an operator in `translation` cannot turn it, and a tilted hand grasps
            // nothing.
            let upright = Se3::new(start_tool.rot, s.tool_pose(&s.start).trans);
            match solver.reach(&upright, &s.start, 0, &mut rng, &rm.robot).q {
                Some(q) => s.world.start = q,
                None => continue,
            }
            if s.nearest_contact(&s.start)
                .is_some_and(|c| c.distance <= 0.0)
            {
                continue;
            }
            if s.targets.iter().all(|t| {
                obstacle_around(&s.obstacles, &t.pose.trans).is_none()
                    && reach_target(&solver, t, rm, &mut rng).is_some()
            }) {
                return Some(s);
            }
        }
        None
    }
}
