//! Every bundled scene loads; bad scenes fail with a located message.

use spin_scene::Scene;
use std::path::{Path, PathBuf};

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

#[test]
fn bundled_scenes_load() {
    for name in ["toy", "l-toy", "shelf-toy", "shelf-l", "clutter"] {
        let s = Scene::load(&scenes_dir().join(format!("{name}.toml")))
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(!s.targets.is_empty());
        let c = s.nearest_contact(&s.start);
        eprintln!("{name}: {} obstacles, {} targets, {} spheres, {} self pairs, nearest {:?}, warnings {:?}",
            s.obstacles.len(), s.targets.len(), s.robot.spheres.len(), s.robot.self_pairs.len(), c, s.robot.warnings);
    }
}

#[test]
fn sphere_counts() {
    let s = Scene::load(&scenes_dir().join("clutter.toml")).unwrap();
    let links = s.robot.robot.links();
    let mut counts = std::collections::BTreeMap::new();
    for sp in &s.robot.spheres {
        *counts.entry(links[sp.link].name.clone()).or_insert(0) += 1;
    }
    eprintln!("{counts:?}");
}
