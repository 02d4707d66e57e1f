use super::*;

fn p(name: &str) -> PathBuf {
    PathBuf::from(name)
}

fn csv(text: &str) -> Result<(InputLog, Vec<Skipped>), LogError> {
    parse(text, Format::Csv, &p("s.csv"), ReadOptions::default())
}

#[test]
fn a_byte_order_mark_is_skipped() {
    let (log, _) = csv("\u{feff}# scene: toy\nt,x,y,z,roll,pitch,yaw\n0,0.5,0,0,0,0,0\n").unwrap();
    assert_eq!(log.metadata.get("scene").map(String::as_str), Some("toy"));
    assert_eq!(log.samples[0].axes[0], 0.5);
}

#[test]
fn csv_by_header_names_with_metadata() {
    let (log, skipped) = csv(
        "# scene: shelf-l\n# method: B-SPIN\nyaw,t,x,y,z,roll,pitch,extra\n0.5,0,0.1,0,0,0,0,zz\n0,0.01,-1,1,0,0,0,\n",
    )
    .unwrap();
    assert!(skipped.is_empty());
    assert_eq!(log.metadata["scene"], "shelf-l");
    assert_eq!(log.samples.len(), 2);
    assert_eq!(log.samples[0].axes, [0.1, 0.0, 0.0, 0.0, 0.0, 0.5]);
    assert_eq!(log.samples[1].buttons, 0);
    assert!((log.duration() - 0.01).abs() < 1e-15);
}

#[test]
fn strict_errors_name_the_line() {
    let head = "t,x,y,z,roll,pitch,yaw,buttons\n";
    let cases = [
        (format!("{head}0,0,0,0,0,0,0,0\n0.1,0,x,0,0,0,0,0\n"), "s.csv:3: y = 'x': not a number"),
        (format!("{head}0,NaN,0,0,0,0,0,0\n"), "s.csv:2: x = NaN: not finite"),
        (format!("{head}0,0,0,1.5,0,0,0,0\n"), "s.csv:2: z = 1.5: out of [-1, 1]"),
        (format!("{head}0.2,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0\n"), "s.csv:3: time goes backwards"),
        (format!("{head}0,0,0,0,0,0,0,0\n0.1,0,0"), "s.csv:3: expected 8 fields as in the header, found 3 (the file ends mid-line: truncated?)"),
        (format!("{head}0,0,0,0,0,0,0,-1\n"), "s.csv:2: buttons = '-1'"),
        ("t,x,y,z,pitch\n0,0,0,0,0\n".to_string(), "s.csv:1: missing required column(s) roll, yaw"),
        (String::new(), "s.csv: empty log: no header line"),
        (head.to_string(), "s.csv: empty log: no samples"),
        ("# only: metadata\n".to_string(), "no header line"),
    ];
    for (text, expect) in cases {
        let e = csv(&text).unwrap_err().to_string();
        assert!(
            e.starts_with(expect) || e.contains(expect),
            "{e:?} ≠ {expect:?}"
        );
    }
}

#[test]
fn lenient_skips_and_counts_but_never_returns_an_empty_log() {
    let text = "t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n0.1,bad,0,0,0,0,0\n0.05,0,0,0,0,0,0\n0.2,0,0,0,0,0,0\n";
    let lenient = ReadOptions {
        lenient: true,
        ..ReadOptions::default()
    };
    let (log, skipped) = parse(text, Format::Csv, &p("s.csv"), lenient.clone()).unwrap();
    assert_eq!(log.samples.len(), 3);
    assert_eq!(skipped.len(), 1);
    assert_eq!(skipped[0].line, 3);
    let all_bad = "t,x,y,z,roll,pitch,yaw\n0,x,0,0,0,0,0\n";
    let e = parse(all_bad, Format::Csv, &p("s.csv"), lenient).unwrap_err();
    assert!(
        e.message.contains("no valid samples (1 lines skipped)"),
        "{e}"
    );
}

#[test]
fn raw_counts_are_scaled_and_clipped() {
    let opts = ReadOptions {
        raw_scale: Some(350.0),
        ..ReadOptions::default()
    };
    let (log, _) = parse(
        "t,x,y,z,roll,pitch,yaw\n0,175,-350,400,0,0,0\n",
        Format::Csv,
        &p("s.csv"),
        opts,
    )
    .unwrap();
    assert_eq!(log.samples[0].axes[..3], [0.5, -1.0, 1.0]);
}

#[test]
fn json_lines_read_and_errors() {
    let text = "{\"meta\": {\"scene\": \"toy\", \"seed\": 3}}\n{\"t\":0,\"x\":0.5,\"y\":0,\"z\":0,\"roll\":0,\"pitch\":0,\"yaw\":0,\"buttons\":2}\n";
    let (log, _) = parse(
        text,
        Format::JsonLines,
        &p("s.jsonl"),
        ReadOptions::default(),
    )
    .unwrap();
    assert_eq!(log.metadata["seed"], "3");
    assert_eq!(log.samples[0].buttons, 2);
    for (text, expect) in [
        (
            "{\"t\":0,\"x\":0}\n",
            "s.jsonl:1: missing field(s) y, z, roll, pitch, yaw",
        ),
        (
            "{\"t\":0,\"x\":0,\"y\":0,\"z\":0,\"roll\":0,\"pitch\":0,\"yaw\":\"a\"}\n",
            "yaw = \"a\": not a number",
        ),
        ("{\"t\":0,\n", "s.jsonl:1: not JSON"),
        ("\n\n", "empty log: no samples"),
    ] {
        let e = parse(
            text,
            Format::JsonLines,
            &p("s.jsonl"),
            ReadOptions::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(expect), "{e:?} ≠ {expect:?}");
    }
}

/// A log of an earlier version (state without the twist and weights) still reads, and a
/// replay of it is compared on what it holds; a twist that is not six values, or a state
/// whose shape changes, is refused at its line.
#[test]
fn the_twist_and_weights_columns_are_optional_and_checked() {
    let old = "t,x,y,z,roll,pitch,yaw,q.0,belief.0,belief.1\n0,0.5,0,0,0,0,0,0.1,0.5,0.5\n";
    let (log, _) = parse(old, Format::Csv, &p("old.csv"), ReadOptions::default()).unwrap();
    let recorded = &log.states[0];
    assert!(recorded.twist.is_empty() && recorded.weights.is_empty());
    let replayed = StepState {
        twist: vec![0.1; 6],
        weights: vec![1.0],
        ..recorded.clone()
    };
    assert_eq!(recorded.difference(&replayed), None);
    assert_eq!(replayed.difference(recorded), Some("twist"));
    let five = "t,x,y,z,roll,pitch,yaw,q.0,belief.0,twist.0,twist.1,twist.2,twist.3,twist.4\n";
    let e = parse(five, Format::Csv, &p("f.csv"), ReadOptions::default()).unwrap_err();
    assert_eq!(e.line, Some(1));
    assert!(e.message.contains("5 twist columns"), "{e}");
    let short = "{\"t\":0,\"x\":0,\"y\":0,\"z\":0,\"roll\":0,\"pitch\":0,\"yaw\":0,\"q\":[0],\"belief\":[1],\"twist\":[0,0]}\n";
    let e = parse(
        short,
        Format::JsonLines,
        &p("f.jsonl"),
        ReadOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string().starts_with("f.jsonl:1: twist has 2 values"),
        "{e}"
    );
    let changes = "{\"t\":0,\"x\":0,\"y\":0,\"z\":0,\"roll\":0,\"pitch\":0,\"yaw\":0,\"q\":[0],\"belief\":[1]}\n\
                   {\"t\":1,\"x\":0,\"y\":0,\"z\":0,\"roll\":0,\"pitch\":0,\"yaw\":0,\"q\":[0],\"belief\":[1],\"weights\":[1]}\n";
    let e = parse(
        changes,
        Format::JsonLines,
        &p("f.jsonl"),
        ReadOptions::default(),
    )
    .unwrap_err();
    assert_eq!(e.line, Some(2), "{e}");
}

/// A state of another shape than the log's is an error, not a row with a different number
/// of columns.
#[test]
fn a_writer_refuses_a_state_of_another_shape() {
    let dir = std::env::temp_dir().join(format!("spin-log-shape-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let state = StepState {
        q: vec![0.0; 2],
        belief: vec![0.5; 2],
        twist: vec![0.0; 6],
        weights: vec![1.0, 0.0],
    };
    let mut w = LogWriter::create(
        &dir.join("a.csv"),
        &BTreeMap::new(),
        Some(StateShape::of(&state)),
    )
    .unwrap();
    let s = Sample {
        t: 0.0,
        axes: [0.0; 6],
        buttons: 0,
    };
    w.push(&s, Some(&state)).unwrap();
    let e = w
        .push(
            &s,
            Some(&StepState {
                weights: vec![1.0],
                ..state.clone()
            }),
        )
        .unwrap_err();
    assert!(e.message.contains("shape"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn write_then_read_is_bit_identical_in_every_format() {
    let dir = std::env::temp_dir().join(format!("spin-log-{}", std::process::id()));
    let mut meta = BTreeMap::new();
    meta.insert("scene".to_string(), "toy".to_string());
    let log = InputLog {
        metadata: meta,
        samples: (0..50)
            .map(|k| Sample {
                t: k as f64 * 0.01,
                axes: [0.1 * (k as f64).sin(), 1.0 / 3.0, -0.7, 0.0, 1e-17, -1.0],
                buttons: k % 3,
            })
            .collect(),
        states: (0..50)
            .map(|k| StepState {
                q: vec![0.1 + k as f64 * 1e-9, std::f64::consts::PI],
                belief: vec![0.25, 0.75],
                twist: vec![0.05 * k as f64, -1e-300, 0.0, 1.0 / 7.0, 0.0, -0.3],
                weights: vec![1.0 - k as f64 / 64.0, k as f64 / 64.0, 0.0],
            })
            .collect(),
    };
    // And a session whose recorded state stopped after 30 samples (its method changed to
    // one with another belief).
    let stopped = InputLog {
        states: log.states[..30].to_vec(),
        ..log.clone()
    };
    for log in [&log, &stopped] {
        for name in ["a.csv", "a.jsonl", "a.mcap"] {
            let path = dir.join(name);
            let _ = std::fs::remove_file(&path);
            let written = write(&path, log).unwrap();
            assert_eq!(written, path);
            assert!(!dir.join(format!("{name}.partial")).exists());
            let (back, skipped) = read(&path, ReadOptions::default()).unwrap();
            assert!(skipped.is_empty());
            assert!(back == *log, "{name}: read back differs");
        }
    }
    // A state cannot come back once it stopped, in the writer or the reader.
    let path = dir.join("b.csv");
    let mut w = LogWriter::create(
        &path,
        &BTreeMap::new(),
        Some(StateShape::of(&log.states[0])),
    )
    .unwrap();
    w.push(&log.samples[0], Some(&log.states[0])).unwrap();
    w.push(&log.samples[1], None).unwrap();
    let e = w.push(&log.samples[2], Some(&log.states[2])).unwrap_err();
    assert!(
        e.message
            .contains("after the recorded state stopped at sample 1"),
        "{e}"
    );
    let text = "t,x,y,z,roll,pitch,yaw,q.0,belief.0\n0,0,0,0,0,0,0,,\n0.1,0,0,0,0,0,0,0.5,1\n";
    let e = parse(text, Format::Csv, &p("late.csv"), ReadOptions::default()).unwrap_err();
    assert_eq!(
        (e.line, e.message.as_str()),
        (Some(3), "a state after lines without one")
    );
    let text = "t,x,y,z,roll,pitch,yaw,q.0,belief.0\n0,0,0,0,0,0,0,0.5,1\n0.1,0,0,0,0,0,0,,\n0.2,0,0,0,0,0,0,0.5,1\n";
    let e = parse(text, Format::Csv, &p("back.csv"), ReadOptions::default()).unwrap_err();
    assert_eq!(e.line, Some(4), "{e}");
    let text = "t,x,y,z,roll,pitch,yaw,q.0,belief.0\n0,0,0,0,0,0,0,0.5,\n";
    let e = parse(text, Format::Csv, &p("half.csv"), ReadOptions::default()).unwrap_err();
    assert!(e.message.contains("belief.0 = '': not a number"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A short SPIN session as MCAP bytes (written through [`LogWriter`], with metadata added at
/// the end as a session does).
fn mcap_session(dir: &Path) -> (PathBuf, Vec<u8>) {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("s.mcap");
    let _ = std::fs::remove_file(&path);
    let mut meta = BTreeMap::new();
    meta.insert("scene".to_string(), "toy".to_string());
    let shape = StateShape {
        joints: 1,
        hypotheses: 2,
        twist: true,
        weights: 2,
    };
    let mut w = LogWriter::create(&path, &meta, Some(shape)).unwrap();
    for k in 0..20 {
        let s = Sample {
            t: k as f64 * 0.01,
            axes: [0.5, 0.0, -0.25, 0.0, 0.0, 0.1],
            buttons: 1,
        };
        let st = StepState {
            q: vec![k as f64 * 0.1],
            belief: vec![0.5, 0.5],
            twist: vec![0.1, 0.0, -0.05, 0.0, 0.0, 0.2],
            weights: vec![0.75, 0.25],
        };
        w.push(&s, Some(&st)).unwrap();
    }
    let mut extra = BTreeMap::new();
    extra.insert("switches".to_string(), "none".to_string());
    w.finish_with(&extra).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

#[test]
fn an_mcap_session_keeps_metadata_added_at_the_end_and_a_truncated_one_is_refused() {
    let dir = std::env::temp_dir().join(format!("spin-mcap-{}", std::process::id()));
    let (path, bytes) = mcap_session(&dir);
    let (log, _) = read(&path, ReadOptions::default()).unwrap();
    assert_eq!(log.metadata["scene"], "toy");
    assert_eq!(log.metadata["switches"], "none");
    assert_eq!((log.samples.len(), log.states.len()), (20, 20));
    assert_eq!(log.states[3].twist, [0.1, 0.0, -0.05, 0.0, 0.0, 0.2]);
    assert_eq!(log.states[3].weights, [0.75, 0.25]);
    for cut in [bytes.len() - 1, bytes.len() / 2, 9] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let e = read(&path, ReadOptions::default()).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: ", path.display())) && e.contains("MCAP"),
            "{e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

    #[test]
    fn an_mcap_session_with_one_byte_changed_reads_or_is_an_error_with_the_file(pos in 0usize..100_000, byte in proptest::num::u8::ANY) {
        let dir = std::env::temp_dir().join(format!("spin-mcap-flip-{}", std::process::id()));
        let (path, mut bytes) = mcap_session(&dir);
        let k = pos % bytes.len();
        bytes[k] = byte;
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = read(&path, ReadOptions::default()) {
            proptest::prop_assert!(e.to_string().starts_with(&path.display().to_string()), "{e}");
        }
    }

    #[test]
    fn corrupt_text_never_panics(text in "[-#:,.0-9a-z\\n{}\\[\\]\" ]{0,300}") {
        // An error, if any, names the file and says what (and, past the header, the line).
        if let Err(e) = parse(&text, Format::Csv, &p("f.csv"), ReadOptions::default()) {
            proptest::prop_assert!(e.to_string().starts_with("f.csv") && !e.message.is_empty());
        }
        if let Err(e) = parse(&text, Format::JsonLines, &p("f.jsonl"), ReadOptions::default()) {
            proptest::prop_assert!(e.to_string().starts_with("f.jsonl") && !e.message.is_empty());
        }
        let _ = parse(&text, Format::JsonLines, &p("f.jsonl"), ReadOptions { lenient: true, ..ReadOptions::default() });
    }

    #[test]
    fn random_bytes_as_a_log_are_an_error_with_the_file(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        for (format, name) in [(Format::Csv, "r.csv"), (Format::JsonLines, "r.jsonl")] {
            if let Err(e) = parse(&text, format, &p(name), ReadOptions::default()) {
                proptest::prop_assert!(e.to_string().starts_with(name), "{e}");
            }
        }
    }

    #[test]
    fn a_valid_log_with_one_byte_flipped_never_panics(pos in 0usize..200, byte in proptest::num::u8::ANY) {
        let text = "t,x,y,z,roll,pitch,yaw,buttons\n0,0.1,0,0,0,0,0,0\n0.01,0.2,0,0,0,0,0,1\n0.02,0.3,0,0,0,0,0,0\n";
        let mut bytes = text.as_bytes().to_vec();
        let k = pos % bytes.len();
        bytes[k] = byte;
        if let Ok(t) = String::from_utf8(bytes) {
            let _ = parse(&t, Format::Csv, &p("f.csv"), ReadOptions::default());
        }
    }
}
