//! Writing logs: as they are recorded ([`LogWriter`], to a `.partial` file renamed when
//! whole) or at once ([`write`]); CSV records through the `csv` crate, numbers in Rust's
//! shortest round-trip form.

use super::{parse, Format, InputLog, LogError, ReadOptions, Sample, StepState, AXES};

/// What a log records after each sample: its [`StepState`]'s lengths (the columns of a CSV
/// log).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateShape {
    /// Joint positions.
    pub joints: usize,
    /// Belief entries (`user`, then one per target).
    pub hypotheses: usize,
    /// Whether the operator's twist is recorded (six values).
    pub twist: bool,
    /// Leaf weights (the operator's, then one per goal; 0: not recorded).
    pub weights: usize,
}

impl StateShape {
    /// The shape of `state`.
    pub fn of(state: &StepState) -> StateShape {
        StateShape {
            joints: state.q.len(),
            hypotheses: state.belief.len(),
            twist: !state.twist.is_empty(),
            weights: state.weights.len(),
        }
    }

    /// Whether `state` has this shape.
    fn fits(&self, state: &StepState) -> bool {
        StateShape::of(state) == *self && (state.twist.is_empty() || state.twist.len() == 6)
    }

    /// The number of values (CSV columns) of a state of this shape.
    fn values(&self) -> usize {
        self.joints + self.hypotheses + if self.twist { 6 } else { 0 } + self.weights
    }
}
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Writes a log as it is recorded: to `<path>.partial`, renamed to `path` by
/// [`LogWriter::finish`] — a session that dies leaves a `.partial` file, never a log that
/// looks whole.
pub struct LogWriter {
    path: PathBuf,
    partial: PathBuf,
    sink: Sink,
    state: Option<StateShape>,
    /// The sample the recorded state stopped at (see [`LogWriter::push`]).
    state_stopped: Option<usize>,
    samples: usize,
    field: String,
}

/// Where a [`LogWriter`]'s records go: CSV records through the `csv` crate (after the
/// metadata comments, written raw), JSON lines through a buffer, MCAP messages through the
/// `mcap` crate.
enum Sink {
    Csv(Box<csv::Writer<std::fs::File>>),
    JsonLines(std::io::BufWriter<std::fs::File>),
    Mcap(Box<super::mcap::McapSink>),
    /// An MCAP sink once completed.
    Closed,
}

impl LogWriter {
    /// Starts a log at `path` (format from the extension) with `metadata`; `state` is the
    /// shape of the state recorded after each sample, if one is.
    pub fn create(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        state: Option<StateShape>,
    ) -> Result<LogWriter, LogError> {
        let format = Format::from_path(path)?;
        if matches!(format, Format::Sqlite3 | Format::BagDirectory) {
            return Err(LogError {
                path: path.to_path_buf(),
                line: None,
                message: "SPIN writes its sessions as .csv, .jsonl or .mcap (rosbag2 storage \
                          is read, not written)"
                    .into(),
                io_kind: None,
            });
        }
        let io = |e: std::io::Error| LogError::io(path, &e);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        // Created exclusively: never through a link planted at the name, and never over the
        // partial log a crashed session left (it may be the only copy of that session).
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&partial)
            .map_err(|e| LogError {
                path: partial.clone(),
                line: None,
                io_kind: Some(e.kind()),
                message: if e.kind() == std::io::ErrorKind::AlreadyExists {
                    "exists: another session is writing it, or one stopped without finishing \
                     it; move it away (it may be a session's only record) and start again"
                        .into()
                } else {
                    e.to_string()
                },
            })?;
        let mut file = file;
        let sink = match format {
            Format::Csv => {
                let mut head = String::new();
                for (k, v) in metadata {
                    let _ = writeln!(head, "# {k}: {}", v.replace('\n', " "));
                }
                file.write_all(head.as_bytes()).map_err(io)?;
                let mut columns: Vec<String> = std::iter::once("t")
                    .chain(AXES)
                    .chain(["buttons"])
                    .map(String::from)
                    .collect();
                if let Some(shape) = state {
                    let twist = if shape.twist { 6 } else { 0 };
                    for (name, n) in [
                        ("q", shape.joints),
                        ("belief", shape.hypotheses),
                        ("twist", twist),
                        ("weights", shape.weights),
                    ] {
                        columns.extend((0..n).map(|k| format!("{name}.{k}")));
                    }
                }
                let mut w = csv::Writer::from_writer(file);
                w.write_record(&columns).map_err(|e| io(e.into()))?;
                Sink::Csv(Box::new(w))
            }
            Format::JsonLines => {
                let mut w = std::io::BufWriter::new(file);
                if !metadata.is_empty() {
                    let meta: serde_json::Map<String, Value> = metadata
                        .iter()
                        .map(|(k, v)| (k.clone(), Value::String(v.clone())))
                        .collect();
                    writeln!(w, "{}", serde_json::json!({ "meta": meta })).map_err(io)?;
                }
                Sink::JsonLines(w)
            }
            Format::Mcap => Sink::Mcap(Box::new(
                super::mcap::McapSink::create(file, metadata, state.is_some())
                    .map_err(|e| io(std::io::Error::other(e)))?,
            )),
            Format::Sqlite3 | Format::BagDirectory => unreachable!("refused above"),
        };
        Ok(LogWriter {
            path: path.to_path_buf(),
            partial,
            sink,
            state,
            state_stopped: None,
            samples: 0,
            field: String::new(),
        })
    }

    /// Appends one sample, with the state after it if this log records state (of the shape
    /// the log was created with, else an error). A log that records state may stop: a
    /// sample pushed without one ends the recorded state there (a session whose method
    /// changed to one with another belief), and a state after that is an error. In CSV the
    /// state's columns are then left empty; JSON Lines and MCAP leave the state out.
    pub fn push(&mut self, s: &Sample, state: Option<&StepState>) -> Result<(), LogError> {
        let refuse = |message: String| LogError {
            path: self.partial.clone(),
            line: None,
            message,
            io_kind: None,
        };
        let state = match (self.state, state) {
            (Some(shape), Some(st)) if !shape.fits(st) => {
                return Err(refuse(format!(
                    "a state of shape {:?} in a log of shape {shape:?}",
                    StateShape::of(st)
                )))
            }
            (Some(_), Some(_)) if self.state_stopped.is_some() => {
                return Err(refuse(format!(
                    "a state at sample {} after the recorded state stopped at sample {}",
                    self.samples,
                    self.state_stopped.unwrap_or_default()
                )))
            }
            (Some(_), None) => {
                self.state_stopped.get_or_insert(self.samples);
                None
            }
            (Some(_), st) => st,
            (None, _) => None,
        };
        self.samples += 1;
        let empty_state_columns = match (self.state, state) {
            (Some(shape), None) => shape.values(),
            _ => 0,
        };
        let values = || {
            state.into_iter().flat_map(|st| {
                st.q.iter()
                    .chain(&st.belief)
                    .chain(&st.twist)
                    .chain(&st.weights)
            })
        };
        let f = &mut self.field;
        let written = match &mut self.sink {
            Sink::Csv(w) => {
                // Every value through the one reused field buffer: no allocation per sample.
                let mut put = |w: &mut csv::Writer<std::fs::File>, v: &dyn std::fmt::Display| {
                    f.clear();
                    let _ = write!(f, "{v}");
                    w.write_field(f.as_bytes())
                };
                let mut r = put(w, &s.t);
                for a in s.axes {
                    r = r.and_then(|()| put(w, &a));
                }
                r = r.and_then(|()| put(w, &s.buttons));
                for v in values() {
                    r = r.and_then(|()| put(w, v));
                }
                for _ in 0..empty_state_columns {
                    r = r.and_then(|()| w.write_field([]));
                }
                r.and_then(|()| w.write_record(std::iter::empty::<&[u8]>()))
                    .map_err(std::io::Error::from)
            }
            Sink::JsonLines(w) => {
                f.clear();
                f.push('{');
                json_sample_fields(f, s);
                if let Some(st) = state {
                    f.push(',');
                    json_state_fields(f, st);
                }
                f.push_str("}\n");
                w.write_all(f.as_bytes())
            }
            Sink::Mcap(w) => w.push(s, state).map_err(std::io::Error::other),
            Sink::Closed => Err(std::io::Error::other("the log is finished")),
        };
        written.map_err(|e| LogError::io(&self.partial, &e))
    }

    /// The number of samples the recorded state covers, once it stopped (see
    /// [`LogWriter::push`]); `None` while it goes on, or when the log records none.
    pub fn state_stopped_at(&self) -> Option<usize> {
        self.state_stopped
    }

    /// Flushes what is buffered to the partial file (an MCAP file is completed: its summary
    /// and footer written).
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.sink {
            Sink::Csv(w) => w.flush(),
            Sink::JsonLines(w) => w.flush(),
            Sink::Mcap(_) => {
                let Sink::Mcap(w) = std::mem::replace(&mut self.sink, Sink::Closed) else {
                    unreachable!()
                };
                w.finish()
            }
            Sink::Closed => Ok(()),
        }
    }

    fn format(&self) -> Format {
        match self.sink {
            Sink::Csv(_) => Format::Csv,
            Sink::JsonLines(_) => Format::JsonLines,
            Sink::Mcap(_) | Sink::Closed => Format::Mcap,
        }
    }

    /// Flushes and moves the log to its name, with `extra` metadata added to what it started
    /// with (things known only at the end, such as method switches during a session).
    pub fn finish_with(mut self, extra: &BTreeMap<String, String>) -> Result<PathBuf, LogError> {
        if extra.is_empty() {
            return self.finish();
        }
        let io = |e: std::io::Error, p: &Path| LogError::io(p, &e);
        if let Sink::Mcap(w) = &mut self.sink {
            // MCAP keeps metadata in records of its own: one more, merged on reading.
            w.metadata(extra)
                .map_err(|e| io(std::io::Error::other(e), &self.partial))?;
            return self.finish();
        }
        self.flush().map_err(|e| io(e, &self.partial))?;
        let text = std::fs::read_to_string(&self.partial).map_err(|e| io(e, &self.partial))?;
        let (log, _) = parse(&text, self.format(), &self.partial, ReadOptions::default())?;
        let mut metadata = log.metadata.clone();
        metadata.extend(extra.iter().map(|(k, v)| (k.clone(), v.clone())));
        std::fs::remove_file(&self.partial).map_err(|e| io(e, &self.partial))?;
        write(&self.path, &InputLog { metadata, ..log })
    }

    /// Flushes and moves the log to its name.
    pub fn finish(mut self) -> Result<PathBuf, LogError> {
        let io = |e: std::io::Error, p: &Path| LogError::io(p, &e);
        self.flush().map_err(|e| io(e, &self.partial))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| io(e, &self.path))?;
        Ok(self.path)
    }
}

/// Appends a sample's JSON fields `"t":…,"x":…,…,"buttons":…` (JSON Lines' and the MCAP
/// input channel's), numbers in Rust's shortest round-trip form.
pub(super) fn json_sample_fields(b: &mut String, s: &Sample) {
    let _ = write!(b, "\"t\":{}", s.t);
    for (k, a) in AXES.iter().zip(s.axes) {
        let _ = write!(b, ",\"{k}\":{a}");
    }
    let _ = write!(b, ",\"buttons\":{}", s.buttons);
}

/// Appends a state's JSON fields `"q":[…],"belief":[…]`, then `"twist"` and `"weights"` when
/// recorded (JSON Lines' and the MCAP state channel's).
pub(super) fn json_state_fields(b: &mut String, st: &StepState) {
    b.push_str("\"q\":");
    json_list(b, &st.q);
    b.push_str(",\"belief\":");
    json_list(b, &st.belief);
    for (name, v) in [("twist", &st.twist), ("weights", &st.weights)] {
        if !v.is_empty() {
            let _ = write!(b, ",\"{name}\":");
            json_list(b, v);
        }
    }
}

/// Appends `v` as a JSON array.
fn json_list(b: &mut String, v: &[f64]) {
    b.push('[');
    for (k, x) in v.iter().enumerate() {
        if k > 0 {
            b.push(',');
        }
        let _ = write!(b, "{x}");
    }
    b.push(']');
}

/// Writes a whole log at once (see [`LogWriter`]).
pub fn write(path: &Path, log: &InputLog) -> Result<PathBuf, LogError> {
    let state = log.states.first().map(StateShape::of);
    let mut w = LogWriter::create(path, &log.metadata, state)?;
    for (k, s) in log.samples.iter().enumerate() {
        w.push(s, log.states.get(k))?;
    }
    w.finish()
}
