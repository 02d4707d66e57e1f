//! Malformed URDF never panics: mutations of the bundled URDFs either load (and then give
//! finite kinematics) or fail with an error that names the file.

use proptest::prelude::*;
use spin_model::{forward_kinematics, link_pose, Robot, RobotData};
use std::path::Path;

fn sources() -> Vec<String> {
    [
        "robots/panda.urdf",
        "tests/urdf/chain_features.urdf",
        "tests/urdf/two_arms.urdf",
    ]
    .iter()
    .map(|p| {
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p))
            .unwrap()
    })
    .collect()
}

/// One edit of the text: delete a span, duplicate a span, replace a number by a hostile
/// token, or swap an attribute value for another.
#[derive(Clone, Debug)]
enum Edit {
    Delete { at: usize, len: usize },
    Duplicate { at: usize, len: usize },
    Number { nth: usize, token: &'static str },
    Truncate { at: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    let token = prop::sample::select(vec![
        "nan", "inf", "-inf", "-1", "0", "1e308", "", "x", "1 2", "-0",
    ]);
    prop_oneof![
        (any::<usize>(), 1..40usize).prop_map(|(at, len)| Edit::Delete { at, len }),
        (any::<usize>(), 1..200usize).prop_map(|(at, len)| Edit::Duplicate { at, len }),
        (any::<usize>(), token).prop_map(|(nth, token)| Edit::Number { nth, token }),
        any::<usize>().prop_map(|at| Edit::Truncate { at }),
    ]
}

fn floor_char(s: &str, i: usize) -> usize {
    let mut i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, e: &Edit) -> String {
    if text.is_empty() {
        return String::new();
    }
    match *e {
        Edit::Delete { at, len } => {
            let a = floor_char(text, at % text.len());
            let b = floor_char(text, a + len);
            format!("{}{}", &text[..a], &text[b..])
        }
        Edit::Duplicate { at, len } => {
            let a = floor_char(text, at % text.len());
            let b = floor_char(text, a + len);
            format!("{}{}{}", &text[..b], &text[a..b], &text[b..])
        }
        Edit::Number { nth, token } => {
            let spans: Vec<(usize, usize)> = number_spans(text);
            if spans.is_empty() {
                return text.to_string();
            }
            let (a, b) = spans[nth % spans.len()];
            format!("{}{}{}", &text[..a], token, &text[b..])
        }
        Edit::Truncate { at } => text[..floor_char(text, at % text.len())].to_string(),
    }
}

fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let start = if i > 0 && bytes[i - 1] == b'-' {
                i - 1
            } else {
                i
            };
            while i < bytes.len()
                && (bytes[i].is_ascii_digit()
                    || bytes[i] == b'.'
                    || bytes[i] == b'e'
                    || bytes[i] == b'-')
            {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdf_loads_or_fails_cleanly(which in 0..3usize, edits in prop::collection::vec(edit(), 1..4)) {
        let sources = sources();
        let mut text = sources[which].clone();
        for e in &edits {
            text = apply(&text, e);
        }
        match Robot::from_urdf_str_at(&text, Path::new("fuzz.urdf")) {
            Ok(robot) => {
                let mut data = RobotData::new(&robot);
                let q = vec![0.1; robot.dof()];
                forward_kinematics(&robot, &mut data, &q);
                for l in 0..robot.links().len() {
                    let x = link_pose(&robot, &data, l);
                    prop_assert!(x.trans.iter().chain(x.rot.iter()).all(|v| v.is_finite()));
                }
            }
            Err(e) => prop_assert!(e.to_string().starts_with("fuzz.urdf"), "{e}"),
        }
    }
}
