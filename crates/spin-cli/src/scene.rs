//! `spin-sa scene check`: validate a scene and report what a user needs to know about it.

use crate::emit;
use serde_json::json;
use spin_model::sample::SplitMix64;
use spin_model::spatial::{rpy_from_rotation, Se3};

use spin_scene::reach::ReachSolver;
use spin_scene::{Contact, Scene};
use spin_session::episode::Outcome;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Subcommand)]
pub enum Command {
    /// Validate a scene file: report its targets with their inverse-kinematics reachability
    /// and the open hand's clearance round each object at its grasp pose (the grasp test's:
    /// a tool off the approach axis by more than that touches the object), the clearance at
    /// the start configuration and the nearest link–obstacle pair.
    ///
    /// Exits non-zero with file:line:column and the reason when the scene is invalid.
    Check {
        /// The scene: a bundled scene's name or a scene file (TOML; see the spin-scene crate
        /// docs for the format).
        scene: String,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Make a scene for a robot from a bundled template (a Panda scene): obstacles, targets
    /// and objects scaled about the base by the ratio of the arms' reaches (made 5 % smaller
    /// at a time, up to 8 times, where a target is out of the arm's reach at it), grasps
    /// tool down with yaws matched to the robot's tool at home, the start put by IK where the
    /// template's tool starts. Then it runs ORACLE (the controller told the true target;
    /// kinematic, the direct operator) on it: while ORACLE cannot do the task, the
    /// obstacles' tops are lowered 1 cm (the template's, scaled) at a time, up to 12 cm and
    /// never below the objects' tops (an arm whose collision model is wider than the
    /// Panda's cannot reach over the template's wall), then the template is tried mirrored
    /// left to right, lowered the same way, and it says so. Last, it checks the scene as
    /// `scene check` does.
    ///
    /// Example: spin-sa scene init --robot robots/so101/so101.toml --template l-shelf --out scenes/so101-l-shelf.toml
    Init {
        /// The robot file (`spin-sa robot init` drafts one).
        #[arg(long)]
        robot: PathBuf,
        /// The template: shelf (five objects on a table), clutter (12 obstacles), l-shelf
        /// (an L-shaped wall hides the true target).
        #[arg(long, value_parser = ["shelf", "clutter", "l-shelf"])]
        template: String,
        /// Where to write the scene (default: beside the robot file, ROBOT-TEMPLATE.toml).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Overwrite an existing file.
        #[arg(long)]
        force: bool,
    },
}

/// The bundled scenes `scene init` scales, by template name, in this checkout.
pub fn template_path(name: &str) -> PathBuf {
    crate::scene_path(match name {
        "shelf" => "shelf-toy",
        "clutter" => "clutter",
        _ => "shelf-l",
    })
}

fn init(robot: &Path, template: &str, out: Option<PathBuf>, force: bool) -> Result<(), String> {
    let stem = robot
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("robot");
    let out = out.unwrap_or_else(|| robot.with_file_name(format!("{stem}-{template}.toml")));
    if out.exists() && !force {
        return Err(format!(
            "{} exists; pass --force to overwrite it or --out to write elsewhere",
            out.display()
        ));
    }
    let template_file = template_path(template);
    let text = std::fs::read_to_string(&template_file)
        .map_err(|e| format!("{}: {e}", template_file.display()))?;
    let template_scene = Scene::load(&template_file).map_err(|e| e.to_string())?;
    let model = spin_scene::RobotModel::load(robot).map_err(|e| e.to_string())?;
    let out_dir = out.parent().filter(|d| !d.as_os_str().is_empty());
    let robot_name = spin_scene::init::relative(robot, out_dir.unwrap_or(Path::new(".")));
    let keep_above = template_scene
        .targets
        .iter()
        .flat_map(|t| t.object.iter().map(|p| p.aabb.1.z))
        .fold(0.0, f64::max);
    let params = spin_session::Params::load(None)?;
    // The template as it is, then, while ORACLE cannot do the task, its obstacles' tops
    // lowered 1 cm (the template's) at a time; failing that, the same mirrored left to right
    // (an arm whose forearm runs beside its tool, over the template's side wall).
    let mut first: Option<Draft> = None;
    let mut lowering_error = None;
    'sides: for mirrored in [false, true] {
        let mut side_first: Option<String> = None;
        for step in 0..=WALL_STEPS {
            let lowering = spin_scene::init::WallLowering {
                by: step as f64 * WALL_STEP,
                keep_above,
                mirrored,
            };
            let drafted = draft_loaded(&text, &template_scene, &model, &robot_name, &out, lowering);
            let mut draft = match (drafted, &first) {
                (Ok(d), _) => d,
                // A changed draft that does not load: the template's own is kept (below).
                (Err(e), Some(_)) => {
                    lowering_error = Some(e);
                    break 'sides;
                }
                (Err(e), None) => return Err(e),
            };
            if side_first.as_ref().is_some_and(|f| *f == draft.text) {
                break; // nothing left to lower on this side
            }
            let oracle = oracle_outcome(&out, &draft.scene, &params);
            draft.notes.push(oracle_note(&oracle, step));
            if matches!(oracle, Outcome::Success { .. }) {
                return finish_init(&out, &model, draft);
            }
            side_first.get_or_insert_with(|| draft.text.clone());
            first.get_or_insert(draft);
        }
    }
    // ORACLE failed however low the obstacles: the template's own are kept.
    let mut draft = first.expect("the template's own draft is kept");
    draft.notes.push(match lowering_error {
        Some(e) => format!(
            "warning: a draft with lower obstacles did not load ({e}): the template's are kept"
        ),
        None => format!(
            "warning: lowering the obstacles (up to {:.0} cm, the template's), on the \
             template's side or mirrored, did not help: the template's are kept",
            WALL_STEPS as f64 * WALL_STEP * 100.0
        ),
    });
    spin_model::files::write_atomic(&out, draft.text.as_bytes())
        .map_err(|e| format!("{}: {e}", out.display()))?;
    finish_init(&out, &model, draft)
}

/// How many times, and by how much (m, in the template's units), `scene init` lowers the
/// obstacles while ORACLE cannot do the task: up to 12 cm, 8 of the l-shelf's 30 cm wall
/// left above its objects' 10 cm.
const WALL_STEPS: usize = 12;
const WALL_STEP: f64 = 0.01;

/// One drafted scene, written to its file and loaded.
struct Draft {
    text: String,
    scene: Scene,
    notes: Vec<String>,
}

/// Drafts the scene with `lowering` and writes it to `out`. A draft that does not load is
/// removed, and the error gives its cause, then what the draft did.
fn draft_loaded(
    text: &str,
    template: &Scene,
    model: &spin_scene::RobotModel,
    robot_name: &str,
    out: &Path,
    lowering: spin_scene::init::WallLowering,
) -> Result<Draft, String> {
    let (scene_text, notes) =
        spin_scene::init::draft_scene(text, &template.robot, model, robot_name, out, lowering)?;
    spin_model::files::write_atomic(out, scene_text.as_bytes())
        .map_err(|e| format!("{}: {e}", out.display()))?;
    match Scene::load(out) {
        Ok(scene) => Ok(Draft {
            text: scene_text,
            scene,
            notes,
        }),
        Err(e) => {
            let _ = std::fs::remove_file(out);
            // The cause first, then what the draft did, so the error reads as one.
            Err(format!(
                "the scene made does not load (removed): {e}\nwhat scene init did:{}",
                notes.iter().map(|n| format!("\n  {n}")).collect::<String>()
            ))
        }
    }
}

/// ORACLE (told the true target) on the scene: the kinematic backend, the direct operator,
/// seed 1 — whether the task can be done with this arm's collision model.
fn oracle_outcome(path: &Path, scene: &Scene, params: &spin_session::Params) -> Outcome {
    let session = spin_session::SessionSpec::new(
        path,
        scene,
        spin_assist::Method::Oracle,
        params,
        spin_sim::BackendKind::Kinematic,
    );
    let operator = spin_session::Synthetic {
        profile: spin_session::operators::profile("direct").expect("a bundled profile"),
        seed: 1,
    };
    let route = std::sync::Arc::new(spin_session::route::RouteMap::new(scene));
    session
        .run_synthetic(operator, &session.episode_config(), route, None)
        .outcome
}

/// What ORACLE did on the draft whose obstacles were lowered `step` times.
fn oracle_note(outcome: &Outcome, step: usize) -> String {
    let walls = if step == 0 {
        "on the template's obstacles".to_string()
    } else {
        format!(
            "with the obstacles up to {:.0} cm (the template's) lower",
            step as f64 * WALL_STEP * 100.0
        )
    };
    match outcome {
        Outcome::Success { time } => format!(
            "ORACLE (told the true target; kinematic, the direct operator) succeeds {walls} \
             in {time:.2} s"
        ),
        other => format!(
            "warning: ORACLE (told the true target; kinematic, the direct operator) fails \
             {walls}: {} — the scene may be beyond this arm's collision model (its spheres' \
             overshoot: `spin-sa robot spheres`)",
            other.label()
        ),
    }
}

/// Reports the drafted scene as `scene check` does, after what the draft did.
fn finish_init(out: &Path, model: &spin_scene::RobotModel, draft: Draft) -> Result<(), String> {
    let Draft { scene, notes, .. } = draft;
    let mut report = String::new();
    for n in &notes {
        let _ = writeln!(report, "{n}");
    }
    let _ = writeln!(report, "wrote {}", out.display());
    let targets = target_reports(&scene);
    let check = Check {
        file: out,
        scene: &scene,
        tcp_name: model.robot.links()[model.tcp].name.clone(),
        nearest: scene.nearest_contact(&scene.start),
        targets,
    };
    report.push_str(&text_form(&check));
    emit(&report)
}

struct TargetReport {
    name: String,
    pose: Se3,
    attempts: Option<usize>,
    true_target: bool,
    /// The open hand's clearance round the object at the grasp pose (m); `None` without an
    /// object or gripper geometry.
    hand_clearance: Option<f64>,
}

/// The open-hand clearance (m) below which `scene check` warns, for a robot of
/// `length_scale` `s`: the synthetic operators' line-up tolerance
/// ([`spin_session::operators::LINE_UP`], 7 mm on the Panda, times `s`). They come down onto
/// the object while off its axis by up to that, slowing as it grows; a tighter hand than
/// that touches the object on the way in, theirs and, likely, a person's.
fn tight_clearance(s: f64) -> f64 {
    spin_session::operators::LINE_UP * s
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
    let (scene, json) = match command {
        Command::Check { scene, json } => (crate::scene_path(&scene), json),
        Command::Init {
            robot,
            template,
            out,
            force,
        } => return init(&robot, &template, out, force),
    };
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
            // Depth and angle tolerances do not enter the clearance.
            let hand_clearance = spin_scene::GraspTest::new(rm, t, 0.0, 0.0, false)
                .ok()
                .and_then(|g| g.clearance());
            TargetReport {
                name: t.name.clone(),
                pose: t.pose,
                attempts,
                true_target: s.true_target == Some(i),
                hand_clearance,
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
            "open_hand_clearance": t.hand_clearance,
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
    target_lines(&mut o, &c.targets, rm.length_scale);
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

/// The targets' lines: pose, reachability and the open hand's clearance, the true target
/// marked; a warning for each clearance tighter than the operators line up (`length_scale`:
/// the robot's).
fn target_lines(o: &mut String, targets: &[TargetReport], length_scale: f64) {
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
        let clearance = t
            .hand_clearance
            .map(|c| format!("  open hand clears it by {:.1} mm", c * 1e3))
            .unwrap_or_default();
        let _ = writeln!(
            o,
            "  {:<12} xyz ({:+.3}, {:+.3}, {:+.3})  rpy ({:+.3}, {:+.3}, {:+.3})  {reach}{clearance}{}",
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
    let tight = tight_clearance(length_scale);
    for t in targets {
        if let Some(c) = t.hand_clearance.filter(|&c| c < tight) {
            let _ = writeln!(
                o,
                "warning: target '{}': the open hand clears its object by only {:.1} mm at the grasp pose (under the operators' {:.1} mm line-up): a tool off the approach axis by more than that touches it",
                t.name,
                c * 1e3,
                tight * 1e3
            );
        }
    }
}
