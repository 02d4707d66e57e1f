//! Scene files with a byte changed, or made of random text: loaded, or an error that names the
//! file; never a panic.

use proptest::prelude::*;
use spin_scene::Scene;
use std::path::PathBuf;

fn scratch() -> PathBuf {
    let d = std::env::temp_dir().join(format!("spin-scene-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(text: &[u8], k: u32) -> Result<(), (PathBuf, String)> {
    let path = scratch().join(format!("s{k}.toml"));
    std::fs::write(&path, text).unwrap();
    Scene::load(&path)
        .map(|_| ())
        .map_err(|e| (path, e.to_string()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn a_scene_with_one_byte_changed_loads_or_names_the_file(pos in 0usize..4000, byte in proptest::num::u8::ANY, k in 0u32..1_000_000) {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/toy.toml");
        let text = std::fs::read_to_string(dir).unwrap().replace(
            "\"../robots/",
            &format!("\"{}/../../robots/", env!("CARGO_MANIFEST_DIR")),
        );
        let mut bytes = text.into_bytes();
        let i = pos % bytes.len();
        bytes[i] = byte;
        if let Err((path, e)) = load(&bytes, k) {
            prop_assert!(e.starts_with(&path.display().to_string()), "{e}");
        }
    }

    #[test]
    fn random_text_as_a_scene_is_an_error_that_names_the_file(text in "[-=\\[\\]a-z0-9.,\" \\n]{0,300}", k in 0u32..1_000_000) {
        let r = load(text.as_bytes(), k);
        prop_assert!(r.is_err());
        let (path, e) = r.unwrap_err();
        prop_assert!(e.starts_with(&path.display().to_string()), "{e}");
    }
}
