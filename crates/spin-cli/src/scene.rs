//! `spin-sa scene check`: validate a scene and report what a user needs to know about it.

use crate::emit;
use serde_json::json;
use spin_model::sample::SplitMix64;
use spin_model::spatial::{rpy_from_rotation, Se3};

use spin_scene::reach::ReachSolver;
use spin_scene::{Contact, Scene};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Subcommand)]
pub enum Command {
    /// Validate a scene file: report its targets with their inverse-kinematics reachability,
    /// the clearance at the start configuration and the nearest link–obstacle pair.
    ///
    /// Exits non-zero with file:line:column and the reason when the scene is invalid.
    Check {
        /// The scene (TOML; see the spin-scene crate docs for the format).
        scene: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

struct TargetReport {
    name: String,
    pose: Se3,
    attempts: Option<usize>,
    true_target: bool,
}

/// What `scene check` reports about a valid scene.
struct Check<'a> {
    /// The scene file as given.
    file: &'a Path,
    scene: &'a Scene,
    tcp_name: String,
    targets: Vec<TargetReport>,
    /// The nearest link–obstacle pair at the start configuration.
    nearest: Option<Contact>,
}

pub fn run(command: Command) -> Result<(), String> {
    let Command::Check { scene, json } = command;
    let s = Scene::load(&scene).map_err(|e| e.to_string())?;
    let rm = &s.robot;
    let tcp_name = rm.robot.links()[rm.tcp].name.clone();
    let targets = target_reports(&s);
    let nearest = s.nearest_contact(&s.start);
    let check = Check {
        file: &scene,
        scene: &s,
        tcp_name,
        targets,
        nearest,
    };
    if json {
        return emit(&json_form(&check)?);
    }
    emit(&text_form(&check))
}

/// Each target with its reachability: the IK attempts it took (seeded), or `None`.
fn target_reports(s: &Scene) -> Vec<TargetReport> {
    let rm = &s.robot;
    let solver = ReachSolver::new(&rm.robot, rm.tcp);
    let mut rng = SplitMix64::new(1);
    s.targets
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let attempts = spin_scene::reach_target(&solver, t, rm, &mut rng);
            TargetReport {
                name: t.name.clone(),
                pose: t.pose,
                attempts,
                true_target: s.true_target == Some(i),
            }
        })
        .collect()
}

/// The JSON form (pretty-printed, with a final newline).
fn json_form(c: &Check) -> Result<String, String> {
    let (s, rm, tcp_name, targets) = (c.scene, &c.scene.robot, &c.tcp_name, &c.targets);
    let out = json!({
        "scene": s.name, "file": c.file.display().to_string(), "robot": rm.robot.name(),
        "urdf": rm.urdf.display().to_string(), "tcp": tcp_name, "dof": rm.robot.dof(),
        "obstacles": s.obstacles.iter().map(|o| json!({"name": o.name, "parts": o.parts.len()})).collect::<Vec<_>>(),
        "targets": targets.iter().map(|t| json!({
            "name": t.name, "xyz": t.pose.trans.as_slice(), "rpy": rpy_from_rotation(&t.pose.rot),
            "reachable": t.attempts.is_some(), "ik_attempts": t.attempts, "true_target": t.true_target,
        })).collect::<Vec<_>>(),
        "start": s.start,
        "nearest_contact": c.nearest.as_ref().map(|c| json!({"distance": c.distance, "link": c.link_name, "obstacle": c.obstacle_name})),
        "collision_spheres": rm.spheres.len(), "self_collision_pairs": rm.self_pairs.len(),
        "warnings": rm.warnings,
    });
    Ok(format!(
        "{}\n",
        serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
    ))
}

/// The text form: the scene, its robot and obstacles, the targets, the start's clearance, and
/// the warnings.
fn text_form(c: &Check) -> String {
    let (s, rm) = (c.scene, &c.scene.robot);
    let mut o = String::new();
    let _ = writeln!(o, "scene '{}' ({}): valid", s.name, c.file.display());
    if !s.description.is_empty() {
        let _ = writeln!(o, "  {}", s.description);
    }
    let _ = writeln!(
        o,
        "robot '{}' ({}), tool '{}', {} collision spheres, {} self-collision sphere pairs",
        rm.robot.name(),
        rm.urdf.display(),
        c.tcp_name,
        rm.spheres.len(),
        rm.self_pairs.len()
    );
    let _ = writeln!(
        o,
        "obstacles ({}): {}",
        s.obstacles.len(),
        s.obstacles
            .iter()
            .map(|ob| ob.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    target_lines(&mut o, &c.targets);
    match &c.nearest {
        Some(c) => {
            let _ = writeln!(
                o,
                "start: clearance {:.1} mm, nearest pair {} ↔ {}",
                c.distance * 1e3,
                c.link_name,
                c.obstacle_name
            );
        }
        None => {
            let _ = writeln!(o, "start: nothing to collide with");
        }
    }
    for w in &rm.warnings {
        let _ = writeln!(o, "warning: {w}");
    }
    o
}

/// The targets' lines: pose and reachability, the true target marked.
fn target_lines(o: &mut String, targets: &[TargetReport]) {
    let _ = writeln!(
        o,
        "targets (base frame; reachability by IK on the model's Jacobian from home, then random starts):"
    );
    for t in targets {
        let rpy = rpy_from_rotation(&t.pose.rot);
        let reach = match t.attempts {
            Some(1) => "reachable (from home)".to_string(),
            Some(n) => format!("reachable (after {n} starts)"),
            None => "NOT reachable".to_string(),
        };
        let _ = writeln!(
            o,
            "  {:<12} xyz ({:+.3}, {:+.3}, {:+.3})  rpy ({:+.3}, {:+.3}, {:+.3})  {reach}{}",
            t.name,
            t.pose.trans.x,
            t.pose.trans.y,
            t.pose.trans.z,
            rpy[0],
            rpy[1],
            rpy[2],
            if t.true_target { "  [true target]" } else { "" }
        );
    }
}
