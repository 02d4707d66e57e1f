//! The evaluation harness: the same grid and seeds give a byte-identical CSV.

use spin_assist::{Likelihood, Method};
use spin_eval::eval::{run, Grid};
use spin_eval::figures::write_all;
use spin_eval::report::{csv, summary};
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::EpisodeConfig;
use spin_session::operators::profile;
use spin_session::spec::fnv1a;
use spin_session::Params;
use spin_sim::BackendKind;

/// A kinematic grid in translation, myopic likelihood, one seed, 20 s timeout.
fn kinematic_grid<'a>(
    scenes: &'a [Scene],
    methods: &'a [Method],
    operators: &'a [spin_session::operators::Profile],
    params: &'a Params,
) -> Grid<'a> {
    Grid {
        scenes,
        methods,
        operators,
        action_spaces: &[Some(ActionSpace::Translation)],
        likelihoods: &[Likelihood::Myopic],
        seeds: 1,
        backend: BackendKind::Kinematic,
        episode: EpisodeConfig {
            timeout: 20.0,
            ..EpisodeConfig::default()
        },
        params,
        mapping: spin_session::spec::default_mapping(),
        setting: "",
        belief_traces: true,
    }
}

#[test]
fn same_seeds_same_csv_and_a_summary_per_method() {
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/toy.toml"
    )))
    .unwrap();
    let scenes = [scene];
    let methods = [Method::BSpin, Method::Pt, Method::Oracle];
    let operators = [profile("direct").unwrap(), profile("novice").unwrap()];
    let params = Params::load(None).unwrap();
    let grid = Grid {
        likelihoods: &[Likelihood::Myopic, Likelihood::Geodesic],
        seeds: 2,
        ..kinematic_grid(&scenes, &methods, &operators, &params)
    };
    let a = csv(&run(&grid, &|| {}));
    let rows = run(&grid, &|| {});
    assert_eq!(a, csv(&rows), "the CSV must not depend on scheduling");
    // B-SPIN under both likelihoods, PT and ORACLE (no inference) once: 4 × 2 operators × 2 seeds.
    assert_eq!(a.lines().count(), 1 + 4 * 2 * 2);
    assert!(a
        .lines()
        .skip(1)
        .all(|l| l.starts_with(",toy,") && l.ends_with(&format!(",{}", fnv1a(&params.text)))));
    // A scene name with a comma, a quote and a line break stays one field.
    let mut odd = scenes[0].clone();
    odd.world.name = "toy, \"odd\"\nname".into();
    let odd_scenes = [odd];
    let one = Grid {
        scenes: &odd_scenes,
        methods: &[Method::Pt],
        operators: &operators[..1],
        seeds: 1,
        ..grid
    };
    let text = csv(&run(&one, &|| {}));
    assert!(text.contains("\n,\"toy, \"\"odd\"\"\nname\",PT,"), "{text}");
    let md = summary(&rows);
    for label in ["B-SPIN (myopic)", "B-SPIN (geodesic)", "PT", "ORACLE"] {
        assert!(md.contains(&format!("| {label} | 4 |")), "{md}");
    }
    // Against PT: ORACLE's time over PT's on the episodes both solve, recomputed here.
    let (mut tct, mut tct_pt, mut pairs) = (0.0, 0.0, 0);
    for r in rows.iter().filter(|r| r.method == Method::Oracle) {
        let pt = rows
            .iter()
            .find(|p| p.method == Method::Pt && p.operator == r.operator && p.seed == r.seed)
            .unwrap();
        if let (Some(a), Some(b)) = (r.result.metrics.tct, pt.result.metrics.tct) {
            (tct, tct_pt, pairs) = (tct + a, tct_pt + b, pairs + 1);
        }
    }
    assert!(pairs > 0);
    let line = md
        .lines()
        .find(|l| l.starts_with("| pooled | ORACLE | 4 |"))
        .unwrap_or_else(|| panic!("{md}"));
    assert!(
        line.contains(&format!("| {pairs} | {:.2} |", tct / tct_pt)),
        "{line}"
    );
    // The figures: SVG and PNG of TSR, TCT, TS, AL, OE and the belief over time.
    let dir = std::env::temp_dir().join(format!("spin-figures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let names = |_: &str, user: bool| {
        if user {
            vec![
                "user".into(),
                "left".into(),
                "middle".into(),
                "right".into(),
            ]
        } else {
            vec!["left".into(), "middle".into(), "right".into()]
        }
    };
    let files = write_all(&rows, &names, &dir).unwrap();
    assert_eq!(files.len(), 12);
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        if f.extension().is_some_and(|e| e == "png") {
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", f.display());
        } else {
            assert!(
                String::from_utf8_lossy(&bytes).contains("<svg")
                    && String::from_utf8_lossy(&bytes).contains("B-SPIN"),
                "{}",
                f.display()
            );
        }
    }
}

#[test]
fn an_episode_depends_on_its_own_key_not_on_the_other_scenes_of_the_grid() {
    let load = |n: &str| {
        Scene::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("../../scenes/{n}.toml")),
        )
        .unwrap()
    };
    let (toy, l_toy) = (load("toy"), load("l-toy"));
    let params = Params::load(None).unwrap();
    let operators = [profile("novice").unwrap()];
    let rows_of = |scenes: &[Scene]| {
        let grid = kinematic_grid(scenes, &[Method::Pt], &operators, &params);
        csv(&run(&grid, &|| {}))
    };
    let alone = rows_of(std::slice::from_ref(&toy));
    let after = rows_of(&[l_toy, toy]);
    let toy_row = |text: &str| {
        text.lines()
            .find(|l| l.starts_with(",toy,"))
            .unwrap()
            .to_string()
    };
    // Was 8.099 s alone and 8.065 s after l-toy.
    assert_eq!(toy_row(&alone), toy_row(&after));
}
