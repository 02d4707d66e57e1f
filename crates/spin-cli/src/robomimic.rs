//! Replays as a robomimic dataset: one HDF5 file in the layout of robomimic's datasets
//! (robomimic.github.io, "Dataset Structure"), written by `hdf5-pure` (pure Rust, no
//! libhdf5), one demonstration per replay, frames as [`crate::dataset`] makes them.
//!
//! ```text
//! data                       attributes total (frames, all demos) and env_args (JSON)
//! data/demo_N                attributes num_samples; SPIN's source, task and success
//!   actions      (n, dof)    the joint position target (q at the next frame)
//!   states       (n, 2 dof)  [q, q̇]: the simulator state robomimic resets to
//!   rewards      (n)         sparse: 1 at the last frame of a successful episode, else 0
//!   dones        (n)         1 at the last frame, else 0
//!   obs/…        (n, k)      robot0_joint_pos, robot0_joint_vel, robot0_eef_pos,
//!                            robot0_eef_quat (x, y, z, w, as robosuite), operator_twist,
//!                            device, buttons (n), belief, weights
//!   next_obs/…               the same one frame on (the last frame repeated)
//! mask/train                 every demo's name (robomimic's filter key)
//! ```
//!
//! Numbers are float64 (buttons int64). `env_args` names the scene and how the replay ran;
//! its `type` is null, as SPIN's simulator is not one of robomimic's environment wrappers:
//! train with `experiment.rollout.enabled = false`. The file is written to `FILE.partial`
//! and renamed when whole.

use crate::dataset::{self, row, Episode, Frames};
use hdf5_pure::{AttrValue, FileBuilder, GroupBuilder};
use std::path::Path;

/// How the replays ran, for `env_args`.
pub struct Run<'a> {
    /// The scene's name.
    pub scene: &'a str,
    /// The robot's name.
    pub robot: &'a str,
}

/// Writes `episodes` as a robomimic HDF5 file at `out`, frames at `fps`.
pub fn write(out: &Path, episodes: &[Episode], fps: f64, run: &Run) -> Result<(), String> {
    dataset::check(episodes, fps)?;
    let mut frames = Vec::with_capacity(episodes.len());
    for e in episodes {
        frames.push(Frames::of(e, fps)?);
    }
    let dof = episodes[0].joints.len();
    let mut file = FileBuilder::new();
    let mut data = file.create_group("data");
    let total: usize = frames.iter().map(|f| f.len).sum();
    data.set_attr("total", AttrValue::I64(total as i64));
    let env_args = serde_json::json!({
        "env_name": run.scene,
        "type": null,
        "env_kwargs": {
            "simulator": "spin-sa",
            "version": env!("CARGO_PKG_VERSION"),
            "robot": run.robot,
            "joints": episodes[0].joints,
            "targets": episodes[0].targets,
            "fps": fps,
            "action": "joint position target (q at the next frame)",
        },
    });
    data.set_attr("env_args", AttrValue::String(env_args.to_string()));
    let mut names = Vec::new();
    for (k, (episode, f)) in episodes.iter().zip(&frames).enumerate() {
        let name = format!("demo_{k}");
        let mut demo = data.create_group(&name);
        demo.set_attr("num_samples", AttrValue::I64(f.len as i64));
        demo.set_attr("source", AttrValue::String(episode.source.clone()));
        demo.set_attr("task", AttrValue::String(episode.task.clone()));
        demo.set_attr("success", AttrValue::I64(i64::from(episode.success)));
        let n = f.len as u64;
        matrix(&mut demo, "actions", &f.action, n);
        let states: Vec<f64> = (0..f.len)
            .flat_map(|i| row(&f.q, dof, i).iter().chain(row(&f.qd, dof, i)).copied())
            .collect();
        matrix(&mut demo, "states", &states, n);
        let last = |i: usize| i + 1 == f.len;
        let rewards: Vec<f64> = (0..f.len)
            .map(|i| f64::from(u8::from(last(i) && episode.success)))
            .collect();
        demo.create_dataset("rewards").with_f64_data(&rewards);
        let dones: Vec<i64> = (0..f.len).map(|i| i64::from(last(i))).collect();
        demo.create_dataset("dones").with_i64_data(&dones);
        for (group, shift) in [("obs", 0), ("next_obs", 1)] {
            let mut obs = demo.create_group(group);
            observations(&mut obs, f, dof, shift);
            demo.add_group(obs.finish());
        }
        data.add_group(demo.finish());
        names.push(name);
    }
    file.add_group(data.finish());
    let mut mask = file.create_group("mask");
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    mask.create_dataset("train")
        .with_strings(&refs)
        .map_err(|e| format!("{}: mask/train: {e}", out.display()))?;
    file.add_group(mask.finish());
    let bytes = file
        .finish()
        .map_err(|e| format!("{}: HDF5: {e}", out.display()))?;
    dataset::write_whole(out, |partial| {
        std::fs::write(partial, &bytes).map_err(|e| format!("{}: {e}", partial.display()))
    })
}

/// A `(n, len / n)` float64 dataset.
fn matrix(group: &mut GroupBuilder, name: &str, values: &[f64], n: u64) {
    let width = values.len() as u64 / n.max(1);
    group
        .create_dataset(name)
        .with_f64_data(values)
        .with_shape(&[n, width]);
}

/// The observations of every frame, `shift` frames on (held at the last).
fn observations(obs: &mut GroupBuilder, f: &Frames, dof: usize, shift: usize) {
    let at = |i: usize| (i + shift).min(f.len - 1);
    let n = f.len as u64;
    for (name, values, width) in [
        ("robot0_joint_pos", &f.q, dof),
        ("robot0_joint_vel", &f.qd, dof),
        ("robot0_eef_pos", &f.tool_position, 3),
        ("robot0_eef_quat", &f.tool_orientation, 4),
        ("operator_twist", &f.operator, 6),
        ("device", &f.device, 6),
        ("belief", &f.belief, f.belief.len() / f.len),
        ("weights", &f.weights, f.weights.len() / f.len),
    ] {
        let shifted: Vec<f64> = (0..f.len)
            .flat_map(|i| row(values, width, at(i)).iter().copied())
            .collect();
        matrix(obs, name, &shifted, n);
    }
    let buttons: Vec<i64> = (0..f.len).map(|i| f.buttons[at(i)]).collect();
    obs.create_dataset("buttons").with_i64_data(&buttons);
}
