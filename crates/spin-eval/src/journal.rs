//! The evaluation journal: every finished episode's row, appended the moment it finishes, so
//! an evaluation stopped by a kill, a crash, a full disk or Ctrl-C loses at most the episodes
//! that were running, and `spin-sa eval --resume` runs only what is missing.
//!
//! The file is a first line `# spin-sa eval journal 1, grid <fingerprint>` (the fingerprint names
//! the grid, the parameters and the build; a journal of another grid is refused), then one CSV
//! record per row (the `csv` crate) with every number in Rust's shortest round-trip form
//! (`NaN` and `inf` included): rows read back are bit-identical to the rows written, so a
//! resumed evaluation writes the same `results.csv`, `summary.md` and figures, byte for byte,
//! as one that never stopped. A record cut short by a kill (the last line, without its line
//! end) is dropped on resume; a malformed record anywhere else is an error naming its line.

use crate::eval::Row;
use spin_assist::{Likelihood, Method};
use spin_rmp::ActionSpace;
use spin_session::episode::{EpisodeMetrics, EpisodeResult, Outcome};
use spin_session::operators::profile;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The journal format's version, in its first line.
const VERSION: u32 = 1;

/// The largest journal read back (10⁶ rows of a few hundred bytes, with room).
const MAX_BYTES: u64 = 2 << 30;

/// The columns of a journal record.
const COLUMNS: usize = 21;

/// Why a journal could not be used; every case names the journal's file.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// It could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The journal.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// It is not a regular file, or a worker thread died holding it.
    #[error("{}: {reason}", path.display())]
    Unusable {
        /// The journal.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// It is another evaluation's (its first line names another grid).
    #[error(
        "{}: line 1: this journal is of another evaluation (it starts '{found}', this grid's \
         would start '{want}'): another grid, shard, parameter file or build; run without --resume \
         into another folder, or remove the journal to start again",
        path.display()
    )]
    Foreign {
        /// The journal.
        path: PathBuf,
        /// Its first line (cut).
        found: String,
        /// This grid's.
        want: String,
    },
    /// A record before the last is malformed.
    #[error("{}: line {line}: {reason}", path.display())]
    Record {
        /// The journal.
        path: PathBuf,
        /// The record's line.
        line: u64,
        /// What is wrong with it.
        reason: String,
    },
}

impl From<JournalError> for String {
    fn from(e: JournalError) -> String {
        e.to_string()
    }
}

/// An open journal, appended to from the evaluation's worker threads.
pub struct Journal {
    path: PathBuf,
    writer: Mutex<csv::Writer<std::fs::File>>,
}

fn head(fingerprint: &str) -> String {
    format!("# spin-sa eval journal {VERSION}, grid {fingerprint}\n")
}

impl Journal {
    /// Starts a journal at `path`, created exclusively: an existing file (a stopped run's
    /// journal, or a planted link) is never overwritten.
    pub fn create(path: &Path, fingerprint: &str) -> Result<Journal, JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(io)?;
        file.write_all(head(fingerprint).as_bytes())
            .and_then(|()| file.sync_data())
            .map_err(io)?;
        Ok(Journal::over(path, file))
    }

    fn over(path: &Path, file: std::fs::File) -> Journal {
        Journal {
            path: path.to_path_buf(),
            writer: Mutex::new(
                csv::WriterBuilder::new()
                    .has_headers(false)
                    .from_writer(file),
            ),
        }
    }

    /// Opens the journal a stopped run left at `path` to go on with it: its rows, and the
    /// journal to append the rest to. Refused when it is of another grid (`fingerprint`),
    /// not a regular file, or malformed; a last record cut short is dropped from the file.
    pub fn resume(path: &Path, fingerprint: &str) -> Result<(Journal, Vec<Row>), JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let kind = std::fs::symlink_metadata(path).map_err(io)?;
        if !kind.file_type().is_file() {
            return Err(JournalError::Unusable {
                path: path.to_path_buf(),
                reason: "not a regular file".into(),
            });
        }
        let bytes = spin_model::files::read_bounded(path, MAX_BYTES, "an evaluation journal")
            .map_err(io)?;
        let want = head(fingerprint);
        let first_end = bytes.iter().position(|&b| b == b'\n').map_or(0, |i| i + 1);
        if bytes[..first_end] != *want.as_bytes() {
            let found = String::from_utf8_lossy(&bytes[..first_end.min(200)]);
            return Err(JournalError::Foreign {
                path: path.to_path_buf(),
                found: found.trim_end().to_string(),
                want: want.trim_end().to_string(),
            });
        }
        // Whole records only: what follows the last line end was being written when the run
        // died.
        let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let rows =
            parse(&bytes[first_end..whole]).map_err(|(line, reason)| JournalError::Record {
                path: path.to_path_buf(),
                line: line + 1,
                reason,
            })?;
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io)?;
        file.set_len(whole as u64).map_err(io)?;
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0)).map_err(io)?;
        Ok((Journal::over(path, file), rows))
    }

    /// Reads a finished journal (a shard's rows) without changing it: its grid's
    /// fingerprint and its rows. Unlike [`Journal::resume`], a last record without its line
    /// end is an error: a finished journal has none.
    pub fn read(path: &Path) -> Result<(String, Vec<Row>), JournalError> {
        let bytes = spin_model::files::read_bounded(path, MAX_BYTES, "an evaluation journal")
            .map_err(|source| JournalError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let first_end = bytes.iter().position(|&b| b == b'\n').map_or(0, |i| i + 1);
        let first = String::from_utf8_lossy(&bytes[..first_end]);
        let prefix = head("");
        let fingerprint = first
            .strip_prefix(prefix.trim_end_matches('\n'))
            .map(str::trim_end)
            .filter(|f| !f.is_empty() && !f.contains(' '))
            .ok_or_else(|| JournalError::Record {
                path: path.to_path_buf(),
                line: 1,
                reason: format!(
                    "not an evaluation journal (it starts '{}', a journal '{}…')",
                    first.chars().take(80).collect::<String>().trim_end(),
                    prefix.trim_end()
                ),
            })?
            .to_string();
        if bytes.last() != Some(&b'\n') {
            return Err(JournalError::Unusable {
                path: path.to_path_buf(),
                reason: "its last record is cut short (the run that wrote it did not finish)"
                    .into(),
            });
        }
        let rows = parse(&bytes[first_end..]).map_err(|(line, reason)| JournalError::Record {
            path: path.to_path_buf(),
            line: line + 1,
            reason,
        })?;
        Ok((fingerprint, rows))
    }

    /// Appends a row and hands it to the operating system (one `write` per record), so a
    /// kill of the process loses none of the rows appended before it.
    pub fn append(&self, row: &Row) -> Result<(), JournalError> {
        let mut w = self.writer.lock().map_err(|_| JournalError::Unusable {
            path: self.path.clone(),
            reason: "a writer thread panicked".into(),
        })?;
        w.write_record(record(row))
            .and_then(|()| w.flush().map_err(csv::Error::from))
            .map_err(|e| JournalError::Io {
                path: self.path.clone(),
                source: e.into(),
            })
    }

    /// The journal's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// A row as one journal record (a CSV line with its line end, every number in Rust's
/// shortest round-trip form): [`row_of_record`] gives the row back bit for bit, so a row can
/// cross a process boundary (a Ray task's return) as text.
pub fn record_text(row: &Row) -> String {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.write_record(record(row))
        .expect("a record of fixed length into memory");
    String::from_utf8(w.into_inner().expect("an in-memory writer flushes"))
        .expect("the fields are UTF-8 text")
}

/// The row of one record [`record_text`] wrote; an error says what is wrong with it.
pub fn row_of_record(text: &str) -> Result<Row, String> {
    let mut rows = parse(text.as_bytes()).map_err(|(_, e)| e)?;
    match (rows.pop(), rows.is_empty()) {
        (Some(row), true) => Ok(row),
        (None, _) => Err("an empty record".into()),
        (Some(_), false) => Err("more than one record".into()),
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// A row as a journal record.
fn record(r: &Row) -> [String; COLUMNS] {
    let (time, depth, text) = match &r.result.outcome {
        Outcome::Success { time } | Outcome::InputEnded { time } => (Some(*time), None, ""),
        Outcome::Collision { time, depth } => (Some(*time), Some(*depth), ""),
        Outcome::Fault { time, cause } => (Some(*time), None, cause.as_str()),
        Outcome::TouchedObject { time, target } | Outcome::WrongObject { time, target } => {
            (Some(*time), None, target.as_str())
        }
        Outcome::Timeout => (None, None, ""),
    };
    let mut belief = String::new();
    for (k, (t, b)) in r.result.belief.iter().enumerate() {
        let _ = write!(belief, "{}{t}", if k > 0 { ";" } else { "" });
        for p in b {
            let _ = write!(belief, " {p}");
        }
    }
    let m = &r.result.metrics;
    [
        r.setting.clone(),
        r.scene.clone(),
        r.method.name().to_string(),
        r.likelihood.name().to_string(),
        r.operator.to_string(),
        r.action_space.name().to_string(),
        r.seed.to_string(),
        r.params_hash.clone(),
        r.result.outcome.label().to_string(),
        opt(time),
        opt(depth),
        text.to_string(),
        r.result.duration.to_string(),
        opt(m.tct),
        m.ts.to_string(),
        m.sparc.to_string(),
        opt(m.alignment_linear),
        opt(m.alignment_angular),
        m.effort.to_string(),
        m.min_clearance.to_string(),
        belief,
    ]
}

/// The rows of journal records; an error gives the record's line (from 1, after the first).
fn parse(bytes: &[u8]) -> Result<Vec<Row>, (u64, String)> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes);
    let mut rows = Vec::new();
    for rec in reader.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            (line, e.to_string())
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        rows.push(row(&rec).map_err(|e| (line, e))?);
    }
    Ok(rows)
}

fn row(rec: &csv::StringRecord) -> Result<Row, String> {
    if rec.len() != COLUMNS {
        return Err(format!(
            "{} fields, a journal record has {COLUMNS}",
            rec.len()
        ));
    }
    let f = |i: usize| &rec[i];
    let num = |i: usize| -> Result<f64, String> {
        f(i).parse::<f64>()
            .map_err(|_| format!("field {}: '{}' is not a number", i + 1, f(i)))
    };
    let opt_num = |i: usize| -> Result<Option<f64>, String> {
        if f(i).is_empty() {
            Ok(None)
        } else {
            num(i).map(Some)
        }
    };
    let time = || opt_num(9)?.ok_or_else(|| format!("a '{}' needs its time", f(8)));
    let outcome = match f(8) {
        "success" => Outcome::Success { time: time()? },
        "input-ended" => Outcome::InputEnded { time: time()? },
        "collision" => Outcome::Collision {
            time: time()?,
            depth: opt_num(10)?.ok_or("a collision needs its depth")?,
        },
        "fault" => Outcome::Fault {
            time: time()?,
            cause: f(11).to_string(),
        },
        "touched-object" => Outcome::TouchedObject {
            time: time()?,
            target: f(11).to_string(),
        },
        "wrong-object" => Outcome::WrongObject {
            time: time()?,
            target: f(11).to_string(),
        },
        "timeout" => Outcome::Timeout,
        other => return Err(format!("unknown outcome '{other}'")),
    };
    let mut belief = Vec::new();
    for (k, step) in f(20).split(';').filter(|s| !s.is_empty()).enumerate() {
        let mut values = step.split(' ').map(|v| {
            v.parse::<f64>()
                .map_err(|_| format!("belief step {k}: '{v}' is not a number"))
        });
        let t = values.next().ok_or("an empty belief step")??;
        belief.push((t, values.collect::<Result<Vec<f64>, String>>()?));
    }
    let action_space = ActionSpace::parse(f(5)).map_err(|e| e.to_string())?;
    Ok(Row {
        setting: f(0).to_string(),
        scene: f(1).to_string(),
        method: Method::parse(f(2)).map_err(|e| e.to_string())?,
        likelihood: Likelihood::parse(f(3)).map_err(|e| e.to_string())?,
        operator: profile(f(4))?.name,
        action_space,
        seed: f(6)
            .parse()
            .map_err(|_| format!("field 7: '{}' is not a seed", f(6)))?,
        params_hash: f(7).to_string(),
        result: EpisodeResult {
            outcome,
            duration: num(12)?,
            metrics: EpisodeMetrics {
                tct: opt_num(13)?,
                ts: num(14)?,
                sparc: num(15)?,
                alignment_linear: opt_num(16)?,
                alignment_angular: opt_num(17)?,
                effort: num(18)?,
                min_clearance: num(19)?,
            },
            belief,
            trace: None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn row(outcome: Outcome, belief: Vec<(f64, Vec<f64>)>) -> Row {
        Row {
            setting: "belief.floor=0.01; x=\"q\"".into(),
            scene: "a, \"odd\"\nscene".into(),
            method: Method::BSpin,
            likelihood: Likelihood::Geodesic,
            operator: profile("novice").unwrap().name,
            action_space: ActionSpace::Se3,
            seed: 7,
            params_hash: "0123456789abcdef".into(),
            result: EpisodeResult {
                outcome,
                duration: 0.1 + 0.2,
                metrics: EpisodeMetrics {
                    tct: Some(1.0 / 3.0),
                    ts: f64::NAN,
                    sparc: f64::NEG_INFINITY,
                    alignment_linear: None,
                    alignment_angular: Some(-0.0),
                    effort: 5e-324,
                    min_clearance: f64::INFINITY,
                },
                belief,
                trace: None,
            },
        }
    }

    fn same(a: &Row, b: &Row) -> bool {
        let bits = |r: &Row| format!("{:?}", record(r));
        bits(a) == bits(b) && a.result.outcome == b.result.outcome && a.key() == b.key()
    }

    #[test]
    fn rows_come_back_bit_for_bit_and_a_torn_last_record_is_dropped() {
        let dir = std::env::temp_dir().join(format!("spin-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("episodes.journal");
        let _ = std::fs::remove_file(&path);
        let rows = [
            row(
                Outcome::Success {
                    time: 6.459000000000492,
                },
                vec![(0.0, vec![0.5, 0.5]), (0.01, vec![1.0 / 3.0, 2.0 / 3.0])],
            ),
            row(
                Outcome::Collision {
                    time: 2.0,
                    depth: 1e-3,
                },
                vec![],
            ),
            row(
                Outcome::Fault {
                    time: 0.007,
                    cause: "a, \"cause\"\nover lines".into(),
                },
                vec![],
            ),
            row(Outcome::Timeout, vec![]),
            row(Outcome::InputEnded { time: 9.5 }, vec![]),
            row(
                Outcome::TouchedObject {
                    time: 3.0,
                    target: "mug".into(),
                },
                vec![],
            ),
            row(
                Outcome::WrongObject {
                    time: 4.0,
                    target: "box".into(),
                },
                vec![],
            ),
        ];
        let j = Journal::create(&path, "fp").unwrap();
        for r in &rows {
            j.append(r).unwrap();
            // One record as text, and back: the same row.
            assert!(same(r, &row_of_record(&record_text(r)).unwrap()));
        }
        assert!(row_of_record("").is_err());
        assert!(row_of_record(&record_text(&rows[0]).repeat(2)).is_err());
        drop(j);
        assert!(
            Journal::create(&path, "fp").is_err(),
            "never over an existing journal"
        );
        let mut text = std::fs::read(&path).unwrap();
        let whole = text.len();
        text.extend_from_slice(b",toy,PT,myop");
        std::fs::write(&path, &text).unwrap();
        let (j, back) = Journal::resume(&path, "fp").unwrap();
        assert_eq!(back.len(), rows.len());
        for (a, b) in rows.iter().zip(&back) {
            assert!(same(a, b), "{:?}\n{:?}", record(a), record(b));
        }
        assert_eq!(std::fs::metadata(&path).unwrap().len() as usize, whole);
        j.append(&rows[0]).unwrap();
        drop(j);
        let (_, again) = Journal::resume(&path, "fp").unwrap();
        assert_eq!(again.len(), rows.len() + 1);
        // Another grid's journal, and a bad record before the end, are errors with a place.
        let foreign = Journal::resume(&path, "other").err().unwrap();
        assert!(matches!(foreign, JournalError::Foreign { .. }), "{foreign}");
        let e = foreign.to_string();
        assert!(
            e.contains("line 1") && e.contains("another evaluation"),
            "{e}"
        );
        let mut bad = std::fs::read_to_string(&path).unwrap();
        bad = bad.replacen(",success,", ",succeeded,", 1);
        std::fs::write(&path, bad).unwrap();
        let record = Journal::resume(&path, "fp").err().unwrap();
        assert!(
            matches!(record, JournalError::Record { line: 2, .. }),
            "{record}"
        );
        let e = record.to_string();
        assert!(e.contains("unknown outcome 'succeeded'"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    proptest! {
        /// Random bytes as records: an error with a line, or rows — never a panic.
        #[test]
        fn random_records_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            match parse(&bytes) {
                Ok(_) => {}
                Err((line, e)) => prop_assert!(line >= 1 && !e.is_empty(), "{line}: {e}"),
            }
        }

        /// Fields of a real record replaced by random text: the same.
        #[test]
        fn random_fields_never_panic(k in 0..COLUMNS, text in ".{0,20}") {
            let mut rec = record(&row(Outcome::Timeout, vec![(0.0, vec![1.0])]));
            rec[k] = text;
            let mut w = csv::Writer::from_writer(Vec::new());
            w.write_record(&rec).unwrap();
            let bytes = w.into_inner().unwrap();
            if let Err((line, e)) = parse(&bytes) {
                prop_assert!(line >= 1 && !e.is_empty());
            }
        }
    }
}
