//! What the dataset exports ([`crate::lerobot`], [`crate::robomimic`]) share: the episodes
//! (one replay each) and their frames at a fixed rate.
//!
//! Frames: the replay's trace sampled at `fps` by zero-order hold (frame *i* at `i / fps` is
//! the last sample that arrived by then), since learning datasets have one fixed rate and a
//! SpaceMouse's samples do not. Per frame:
//!
//! - q and q̇ when the sample arrived, the tool position and its orientation as a unit
//!   quaternion `(x, y, z, w)`, in the robot base frame;
//! - **the action: the joint position target**, q at the next frame (the last frame's own
//!   q): what the arm was driven to from this frame's state. A position target is what
//!   learned policies (ACT, diffusion, BC-RNN) predict and what real arms accept; SPIN's
//!   commanded joint acceleration depends on its RMP metrics and on the simulated plant, so a
//!   policy learned on it would not transfer to another arm controller;
//! - the twist `[v; ω]` the mapping made of the device sample (after the deadband), what the
//!   controller saw; the raw device sample (axes in [−1, 1], HID frame) and its buttons;
//! - the belief and the leaf weights (the operator leaf's, then one per goal).

use spin_session::outcome::Trace;

/// One episode: a replay's trace and what it is of.
pub struct Episode<'a> {
    /// The replay's whole trace.
    pub trace: &'a Trace,
    /// The task text (a language instruction).
    pub task: String,
    /// Whether the replay ended in success.
    pub success: bool,
    /// The robot's movable joint names, in q order.
    pub joints: Vec<String>,
    /// The scene's target names, in belief order.
    pub targets: Vec<String>,
    /// Where the episode came from, for errors.
    pub source: String,
}

impl Episode<'_> {
    /// The number of belief entries and of leaf weights a frame has.
    fn widths(&self) -> (usize, usize) {
        self.trace
            .states
            .first()
            .map_or((0, 0), |s| (s.belief.len(), s.weights.len()))
    }

    /// The belief entries' names: `user` first when the method models the operator (B-SPIN,
    /// A-SPIN), then the targets.
    pub fn belief_names(&self) -> Vec<String> {
        let user = self.widths().0 > self.targets.len();
        user.then(|| "user".to_string())
            .into_iter()
            .chain(self.targets.iter().cloned())
            .collect()
    }
}

/// The highest frame rate an export takes (frames a second).
const MAX_FPS: f64 = 10_000.0;

/// The episodes can go in one dataset at `fps`: a rate in (0, 10000], at least one episode,
/// and one robot, one number of targets and one belief (methods with and without the `user`
/// hypothesis do not mix) throughout.
pub fn check(episodes: &[Episode], fps: f64) -> Result<(), String> {
    if !(fps.is_finite() && fps > 0.0 && fps <= MAX_FPS) {
        return Err(format!(
            "--fps {fps}: give a rate in (0, {MAX_FPS}] frames a second"
        ));
    }
    let first = episodes.first().ok_or("no episodes to write")?;
    for e in episodes {
        if e.joints != first.joints || e.targets.len() != first.targets.len() {
            return Err(format!(
                "{} has {} joints and {} targets, {} has {} and {}: one dataset holds one robot \
                 and one number of targets",
                e.source,
                e.joints.len(),
                e.targets.len(),
                first.source,
                first.joints.len(),
                first.targets.len()
            ));
        }
        if e.widths() != first.widths() {
            return Err(format!(
                "{} has {} belief entries, {} has {}: one dataset holds the replays of methods \
                 with one belief (B-SPIN and A-SPIN model the operator; the others do not)",
                e.source,
                e.widths().0,
                first.source,
                first.widths().0
            ));
        }
    }
    Ok(())
}

/// An episode's frames: each feature row-major, `len` rows (see the module docs).
pub struct Frames {
    /// Frames.
    pub len: usize,
    /// Joint positions when the sample arrived (dof a row).
    pub q: Vec<f64>,
    /// Joint velocities then (dof a row).
    pub qd: Vec<f64>,
    /// Tool position (3 a row, base frame).
    pub tool_position: Vec<f64>,
    /// Tool orientation, a unit quaternion `(x, y, z, w)` (4 a row).
    pub tool_orientation: Vec<f64>,
    /// The joint position target: q at the next frame (dof a row).
    pub action: Vec<f64>,
    /// The operator's twist `[v; ω]` (6 a row).
    pub operator: Vec<f64>,
    /// The raw device sample (6 a row).
    pub device: Vec<f64>,
    /// The belief (its width a row).
    pub belief: Vec<f64>,
    /// The leaf weights (the operator's, then one per goal).
    pub weights: Vec<f64>,
    /// The device's buttons, a bit field.
    pub buttons: Vec<i64>,
}

impl Frames {
    /// The frames of `episode` at `fps` (a rate [`check`] accepted).
    pub fn of(episode: &Episode, fps: f64) -> Result<Frames, String> {
        let trace = episode.trace;
        let picks = frame_picks(trace, fps);
        if picks.is_empty() {
            return Err(format!("{}: the replay has no samples", episode.source));
        }
        let mut f = Frames {
            len: picks.len(),
            q: Vec::new(),
            qd: Vec::new(),
            tool_position: Vec::new(),
            tool_orientation: Vec::new(),
            action: Vec::new(),
            operator: Vec::new(),
            device: Vec::new(),
            belief: Vec::new(),
            weights: Vec::new(),
            buttons: Vec::new(),
        };
        for (i, &k) in picks.iter().enumerate() {
            let st = &trace.states[k];
            f.q.extend(&st.q);
            f.qd.extend(&trace.qd[k]);
            f.tool_position.extend(trace.tool[k]);
            f.tool_orientation.extend(trace.tool_orientation[k]);
            let next = picks.get(i + 1).copied().unwrap_or(k);
            f.action.extend(&trace.states[next].q);
            f.operator.extend(&st.twist);
            f.device.extend(trace.samples[k].axes);
            f.belief.extend(&st.belief);
            f.weights.extend(&st.weights);
            f.buttons.push(i64::from(trace.samples[k].buttons));
        }
        Ok(f)
    }
}

/// The row `i` of a feature `width` values wide.
pub fn row(values: &[f64], width: usize, i: usize) -> &[f64] {
    &values[i * width..(i + 1) * width]
}

/// The trace index of each frame: frame *i* at `i / fps` takes the last sample that arrived
/// by then (the first sample for frames before it), up to the last sample's time.
fn frame_picks(trace: &Trace, fps: f64) -> Vec<usize> {
    let (Some(first), Some(last)) = (trace.samples.first(), trace.samples.last()) else {
        return Vec::new();
    };
    let frames = ((last.t - first.t) * fps + 1e-9).floor() as usize + 1;
    (0..frames)
        .map(|i| {
            let t = first.t + i as f64 / fps + 1e-9;
            trace
                .samples
                .partition_point(|s| s.t <= t)
                .saturating_sub(1)
        })
        .collect()
}

/// A dataset is written to a new name: an existing `out` is an error (checked before the
/// replays as well as at the end).
pub fn refuse_existing(out: &std::path::Path) -> Result<(), String> {
    if out.exists() {
        return Err(format!(
            "{}: exists; give a new name for the dataset",
            out.display()
        ));
    }
    Ok(())
}

/// Writes a dataset through `write` into `out.partial` (a folder or a file, whichever `write`
/// makes), renamed to `out` only when whole; `out` must not exist.
pub fn write_whole(
    out: &std::path::Path,
    write: impl FnOnce(&std::path::Path) -> Result<(), String>,
) -> Result<(), String> {
    let at = |p: &std::path::Path, e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    refuse_existing(out)?;
    let partial = std::path::PathBuf::from(format!("{}.partial", out.display()));
    if partial.is_dir() {
        std::fs::remove_dir_all(&partial).map_err(|e| at(&partial, &e))?;
    } else if partial.exists() {
        std::fs::remove_file(&partial).map_err(|e| at(&partial, &e))?;
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| at(dir, &e))?;
    }
    write(&partial)?;
    std::fs::rename(&partial, out).map_err(|e| at(out, &e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_hold_the_last_sample_that_arrived() {
        let mut trace = Trace::default();
        for t in [0.0, 0.01, 0.05, 0.051, 0.2] {
            trace.samples.push(spin_io::log::Sample {
                t,
                axes: [0.0; 6],
                buttons: 0,
            });
        }
        // Frames at 0, 0.05, 0.10, 0.15, 0.20 s (20 fps).
        assert_eq!(frame_picks(&trace, 20.0), vec![0, 2, 3, 3, 4]);
        assert!(frame_picks(&Trace::default(), 20.0).is_empty());
    }
}
