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
