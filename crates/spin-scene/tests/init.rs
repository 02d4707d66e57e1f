//! `scene init`'s draft (`spin_scene::init::draft_scene`) on the bundled arms.

use spin_scene::init::{draft_scene, WallLowering};
use spin_scene::{RobotModel, Scene};
use std::path::{Path, PathBuf};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// The start is placed clear of the drafted scene, not only of the arm itself: on shelf-l
/// the bundled UR5e's wrist hangs 14 cm out over its tool, into the board wherever the tool
/// starts below the board's top (the first self-clear start, the template's scaled, sank
/// wrist_2 55 mm into it, and the eight the caller then skipped too: the scene did not
/// load). Now every lower, nearer and farther posture is tried, then higher ones: the
/// draft loads, its start clear of the shelf.
#[test]
fn the_drafted_start_is_clear_of_the_scene_on_the_ur5es_l_shelf() {
    let template_path = repo("scenes/shelf-l.toml");
    let template = Scene::load(&template_path).unwrap_or_else(|e| panic!("{e}"));
    let template_text = std::fs::read_to_string(&template_path).unwrap();
    let robot = RobotModel::load(&repo("robots/ur5e.toml")).unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("spin-init-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("ur5e-l-shelf.toml");
    let robot_file = repo("robots/ur5e.toml");
    let (text, notes) = draft_scene(
        &template_text,
        &template.robot,
        &robot,
        robot_file.to_str().unwrap(),
        &out,
        WallLowering::default(),
    )
    .unwrap();
    let start = notes.iter().find(|n| n.starts_with("start: ")).unwrap();
    assert!(
        start.contains("raised by") && start.contains("postures before it were in collision"),
        "{start}"
    );
    std::fs::write(&out, text).unwrap();
    let scene = Scene::load(&out).unwrap_or_else(|e| panic!("{e}"));
    let nearest = scene.nearest_contact(&scene.start).unwrap();
    assert!(nearest.distance >= 0.0, "{nearest:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Where a target is out of the arm's reach at the reach ratio, the scale is made 5 %
/// smaller at a time until every target is reachable (the Unitree Z1's l-shelf mug, out of
/// its tool-down reach at 0.765, is reached at 0.690); where none of the 8 steps helps, the
/// error names the target. The Panda drafting its own shelf-l (ratio 1) with the mug moved
/// out to x = 0.84 m, past its tool-down reach at the mug's height, and to 3 m.
#[test]
fn a_target_out_of_reach_at_the_reach_ratio_makes_the_scale_smaller() {
    use spin_scene::init::{SCALE_STEP, SCALE_STEPS};
    let template_path = repo("scenes/shelf-l.toml");
    let template = Scene::load(&template_path).unwrap_or_else(|e| panic!("{e}"));
    let text = std::fs::read_to_string(&template_path).unwrap();
    let mug = "xyz = [0.70, 0.12, 0.07]";
    assert!(text.contains(mug));
    let dir = std::env::temp_dir().join(format!("spin-init-far-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("far.toml");
    let robot_file = repo("robots/panda.toml");
    let draft = |x: f64| {
        draft_scene(
            &text.replace(mug, &format!("xyz = [{x}, 0.12, 0.07]")),
            &template.robot,
            &template.robot,
            robot_file.to_str().unwrap(),
            &out,
            WallLowering::default(),
        )
    };
    // As the template is, the scale is the reach ratio.
    let (_, notes) = draft(0.70).unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n.starts_with("scale 1.000: this arm's reach")),
        "{notes:?}"
    );
    let (drafted, notes) = draft(0.84).unwrap();
    let scale = notes.iter().find(|n| n.starts_with("scale ")).unwrap();
    eprintln!("{scale}");
    // Out of reach at 1 (x = 0.84 m, z = 0.07 m), reached at 0.95 (0.798 m, 0.0665 m).
    assert_eq!(
        scale,
        &format!(
            "scale 0.950: this arm's reach over the template robot's (panda), 1.000, times \
             {SCALE_STEP}^1: target 'mug' is out of this arm's reach at 1.000"
        )
    );
    assert!(
        drafted.contains(
            "# The scale is 0.95^1 of the arms' reach ratio, 1.000: at 1.000 target\n# 'mug' \
             was out of this arm's reach.\n"
        ),
        "{drafted}"
    );
    assert!(SCALE_STEPS == 8 && SCALE_STEP.powi(8) > 0.66);
    let s = SCALE_STEP;
    std::fs::write(&out, drafted).unwrap();
    let scene = Scene::load(&out).unwrap_or_else(|e| panic!("{e}"));
    let at = scene
        .targets
        .iter()
        .find(|t| t.name == "mug")
        .unwrap()
        .pose
        .trans;
    // Written to 6 decimals (m).
    assert!(
        (at.x - 0.84 * s).abs() <= 5e-7 && (at.z - 0.07 * s).abs() <= 5e-7,
        "{at:?}"
    );
    let e = draft(3.0).unwrap_err();
    assert!(
        e.contains("target 'mug' is out of this arm's reach at 0.663, the smallest scale tried"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
