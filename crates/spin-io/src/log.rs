//! Input logs: the device samples of a session (and optionally the state after each), as CSV
//! or JSON Lines, read strictly.
//!
//! **CSV**: optional metadata lines `# key: value` first, then a header naming the columns,
//! then one sample per line. Required columns `t,x,y,z,roll,pitch,yaw` (time in s; axes in
//! [−1, 1], HID frame, `roll, pitch, yaw` = rotation about x, y, z; or raw counts with a raw
//! scale), optional `buttons` (bit field, default 0); columns are found by name, so another
//! order or extra columns are fine. SPIN's own logs add the state after each sample: `q.0 …`
//! and `belief.0 …`.
//!
//! ```text
//! # scene: shelf-l
//! # method: B-SPIN
//! t,x,y,z,roll,pitch,yaw,buttons
//! 0,0,-0.5,0,0,0,0,0
//! 0.01,0,-0.52,0.01,0,0,0,1
//! ```
//!
//! **JSON Lines**: an optional first line `{"meta": {"key": "value", …}}`, then one object per
//! sample with the same field names (`q` and `belief` as arrays).
//!
//! Parsing is strict: a malformed line, a non-finite value, an axis out of range, a time that
//! goes backwards, a missing column or an empty file is an error naming the file and line.
//! With `lenient`, bad sample lines are skipped and counted instead (header errors and an
//! empty result stay errors). Numbers are written in Rust's shortest round-trip form, so a log
//! read back is bit-identical to what was recorded.

use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The axis columns, in device order.
pub const AXES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// One device sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time (s) from the start of the session.
    pub t: f64,
    /// Normalised deflections `x, y, z, roll, pitch, yaw` in [−1, 1] (HID frame).
    pub axes: [f64; 6],
    /// Buttons held, bit *i* = button *i*.
    pub buttons: u32,
}

/// The simulation state recorded after a sample.
#[derive(Clone, Debug, PartialEq)]
pub struct StepState {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Belief (`user` first, then one per target).
    pub belief: Vec<f64>,
}

/// A log read from a file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct InputLog {
    /// `key → value` metadata (empty for logs of other tools).
    pub metadata: BTreeMap<String, String>,
    /// The samples, time non-decreasing.
    pub samples: Vec<Sample>,
    /// The state after each sample, when recorded (same length as `samples`, or empty).
    pub states: Vec<StepState>,
}

impl InputLog {
    /// Duration from the first to the last sample (s).
    pub fn duration(&self) -> f64 {
        match (self.samples.first(), self.samples.last()) {
            (Some(a), Some(b)) => b.t - a.t,
            _ => 0.0,
        }
    }
}

/// File format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Comma-separated values.
    Csv,
    /// JSON Lines.
    JsonLines,
}

impl Format {
    /// From a file name: `.csv`, or `.jsonl` / `.ndjson`.
    pub fn from_path(path: &Path) -> Result<Format, LogError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Ok(Format::Csv),
            Some("jsonl") | Some("ndjson") => Ok(Format::JsonLines),
            _ => Err(LogError {
                path: path.to_path_buf(),
                line: None,
                message: "unknown log format: expected a .csv, .jsonl or .ndjson file".into(),
            }),
        }
    }
}

/// How to read.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ReadOptions {
    /// Skip (and count) bad sample lines instead of failing.
    pub lenient: bool,
    /// The axes are raw device counts: divide by this and clip to [−1, 1].
    pub raw_scale: Option<f64>,
}

/// A log that could not be read (or written).
#[derive(Clone, Debug, PartialEq)]
pub struct LogError {
    /// The file.
    pub path: PathBuf,
    /// The 1-based line, if the problem is on one.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: {}", self.path.display(), self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for LogError {}

/// A line skipped in lenient mode.
#[derive(Clone, Debug, PartialEq)]
pub struct Skipped {
    /// 1-based line.
    pub line: usize,
    /// Why.
    pub reason: String,
}

/// Reads the log at `path` (format from its extension); also returns the lines skipped in
/// lenient mode.
pub fn read(path: &Path, options: ReadOptions) -> Result<(InputLog, Vec<Skipped>), LogError> {
    let format = Format::from_path(path)?;
    let bytes = spin_model::files::read_bounded(path, spin_model::files::LOG_LIMIT, "log")
        .map_err(|e| LogError {
            path: path.to_path_buf(),
            line: None,
            message: e.to_string(),
        })?;
    let text = String::from_utf8(bytes).map_err(|e| LogError {
        path: path.to_path_buf(),
        line: None,
        message: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
    })?;
    parse(&text, format, path, options)
}

/// Parses log `text` in `format`; `path` names it in errors. A UTF-8 byte-order mark at the
/// start (spreadsheet programs write one) is skipped.
pub fn parse(
    text: &str,
    format: Format,
    path: &Path,
    options: ReadOptions,
) -> Result<(InputLog, Vec<Skipped>), LogError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let err = |line: Option<usize>, message: String| LogError {
        path: path.to_path_buf(),
        line,
        message,
    };
    if let Some(s) = options.raw_scale {
        if !(s.is_finite() && s > 0.0) {
            return Err(err(
                None,
                format!("raw scale {s} must be a positive number"),
            ));
        }
    }
    let mut log = InputLog::default();
    let mut skipped = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    let lines: Vec<&str> = text.lines().collect();
    let truncated_last = !text.is_empty() && !text.ends_with('\n');
    let mut accept = |line: usize,
                      row: Result<(Sample, Option<StepState>), String>,
                      log: &mut InputLog,
                      skipped: &mut Vec<Skipped>|
     -> Result<(), LogError> {
        let checked = row.and_then(|(s, state)| {
            let s = finish_sample(s, options.raw_scale)?;
            if s.t < last_t {
                return Err(format!("time goes backwards ({} after {last_t})", s.t));
            }
            Ok((s, state))
        });
        match checked {
            Ok((s, state)) => {
                if let Some(st) = state {
                    if log.states.len() != log.samples.len() {
                        return Err(err(Some(line), "state recorded on some lines only".into()));
                    }
                    log.states.push(st);
                } else if !log.states.is_empty() {
                    return Err(err(Some(line), "state recorded on some lines only".into()));
                }
                last_t = s.t;
                log.samples.push(s);
                Ok(())
            }
            Err(reason) => {
                let reason = if truncated_last && line == lines.len() {
                    format!("{reason} (the file ends mid-line: truncated?)")
                } else {
                    reason
                };
                if options.lenient {
                    skipped.push(Skipped { line, reason });
                    Ok(())
                } else {
                    Err(err(Some(line), reason))
                }
            }
        }
    };
    match format {
        Format::Csv => {
            let mut header: Option<(usize, Columns)> = None;
            for (i, raw) in lines.iter().enumerate() {
                let n = i + 1;
                let line = raw.trim_end_matches('\r');
                if header.is_none() {
                    if let Some(meta) = line.strip_prefix('#') {
                        if let Some((k, v)) = meta.split_once(':') {
                            log.metadata
                                .insert(k.trim().to_string(), v.trim().to_string());
                        }
                        continue;
                    }
                    if line.trim().is_empty() {
                        continue;
                    }
                    header = Some((n, Columns::from_header(line).map_err(|m| err(Some(n), m))?));
                    continue;
                }
                if line.trim().is_empty() {
                    continue;
                }
                let (_, cols) = header.as_ref().expect("set above");
                accept(n, cols.row(line), &mut log, &mut skipped)?;
            }
            if header.is_none() {
                return Err(err(None, "empty log: no header line".into()));
            }
        }
        Format::JsonLines => {
            for (i, line) in lines.iter().enumerate() {
                let n = i + 1;
                if line.trim().is_empty() {
                    continue;
                }
                let value: Result<Value, String> =
                    serde_json::from_str(line).map_err(|e| format!("not JSON: {e}"));
                if let Ok(Value::Object(o)) = &value {
                    if let Some(meta) = o.get("meta") {
                        if !log.samples.is_empty() || !skipped.is_empty() {
                            return Err(err(Some(n), "metadata after the first sample".into()));
                        }
                        let Value::Object(m) = meta else {
                            return Err(err(Some(n), "\"meta\" must be an object".into()));
                        };
                        for (k, v) in m {
                            let v = match v {
                                Value::String(s) => s.clone(),
                                other => other.to_string(),
                            };
                            log.metadata.insert(k.clone(), v);
                        }
                        continue;
                    }
                }
                accept(n, value.and_then(|v| json_row(&v)), &mut log, &mut skipped)?;
            }
        }
    }
    if log.samples.is_empty() {
        return Err(err(
            None,
            if skipped.is_empty() {
                "empty log: no samples".into()
            } else {
                format!("no valid samples ({} lines skipped)", skipped.len())
            },
        ));
    }
    Ok((log, skipped))
}

/// Scales raw counts and checks ranges.
fn finish_sample(mut s: Sample, raw_scale: Option<f64>) -> Result<Sample, String> {
    if !s.t.is_finite() {
        return Err(format!("t = {}: not finite", s.t));
    }
    for (k, a) in s.axes.iter_mut().enumerate() {
        if !a.is_finite() {
            return Err(format!("{} = {a}: not finite", AXES[k]));
        }
        match raw_scale {
            Some(scale) => {
                if a.abs() > 32768.0 {
                    return Err(format!("{} = {a}: beyond the int16 range of raw counts", AXES[k]));
                }
                *a = (*a / scale).clamp(-1.0, 1.0);
            }
            None if a.abs() > 1.0 => {
                return Err(format!(
                    "{} = {a}: out of [-1, 1] (raw device counts? give their full scale, e.g. --raw-scale 350)",
                    AXES[k]
                ))
            }
            None => {}
        }
    }
    Ok(s)
}

/// The most columns a CSV log may have (time, six axes, buttons, then a joint state and a
/// belief: far below this for any robot; a 100 000-column header took 10 s).
pub const MAX_COLUMNS: usize = 1024;

/// Column positions of a CSV header.
struct Columns {
    count: usize,
    t: usize,
    axes: [usize; 6],
    buttons: Option<usize>,
    q: Vec<usize>,
    belief: Vec<usize>,
}

impl Columns {
    fn from_header(line: &str) -> Result<Columns, String> {
        let names: Vec<&str> = line.split(',').map(str::trim).collect();
        if names.len() > MAX_COLUMNS {
            return Err(format!(
                "the header has {} columns; a log has at most {MAX_COLUMNS}",
                names.len()
            ));
        }
        let find = |n: &str| names.iter().position(|c| *c == n);
        let mut seen = std::collections::HashSet::new();
        for n in &names {
            if !seen.insert(*n) {
                return Err(format!("column '{n}' appears twice"));
            }
        }
        let missing: Vec<&str> = std::iter::once("t")
            .chain(AXES)
            .filter(|n| find(n).is_none())
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "missing required column(s) {} (the header is '{line}'; required: t,x,y,z,roll,pitch,yaw; optional: buttons)",
                missing.join(", ")
            ));
        }
        let indexed = |prefix: &str| -> Vec<usize> {
            (0..)
                .map_while(|k| find(&format!("{prefix}.{k}")))
                .collect()
        };
        Ok(Columns {
            count: names.len(),
            t: find("t").expect("checked"),
            axes: AXES.map(|a| find(a).expect("checked")),
            buttons: find("buttons"),
            q: indexed("q"),
            belief: indexed("belief"),
        })
    }

    fn row(&self, line: &str) -> Result<(Sample, Option<StepState>), String> {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != self.count {
            return Err(format!(
                "expected {} fields as in the header, found {}",
                self.count,
                fields.len()
            ));
        }
        let num = |i: usize, name: &str| -> Result<f64, String> {
            fields[i]
                .parse::<f64>()
                .map_err(|_| format!("{name} = '{}': not a number", fields[i]))
        };
        let t = num(self.t, "t")?;
        let mut axes = [0.0; 6];
        for (k, &i) in self.axes.iter().enumerate() {
            axes[k] = num(i, AXES[k])?;
        }
        let buttons = match self.buttons {
            Some(i) => fields[i]
                .parse::<u32>()
                .map_err(|_| format!("buttons = '{}': not a bit field (0 … 2³²−1)", fields[i]))?,
            None => 0,
        };
        let state = if self.q.is_empty() && self.belief.is_empty() {
            None
        } else {
            let vals = |idx: &[usize], name: &str| -> Result<Vec<f64>, String> {
                idx.iter()
                    .enumerate()
                    .map(|(k, &i)| {
                        let v = num(i, &format!("{name}.{k}"))?;
                        if v.is_finite() {
                            Ok(v)
                        } else {
                            Err(format!("{name}.{k} = {v}: not finite"))
                        }
                    })
                    .collect()
            };
            Some(StepState {
                q: vals(&self.q, "q")?,
                belief: vals(&self.belief, "belief")?,
            })
        };
        Ok((Sample { t, axes, buttons }, state))
    }
}

fn json_row(v: &Value) -> Result<(Sample, Option<StepState>), String> {
    let Value::Object(o) = v else {
        return Err("a sample must be a JSON object".into());
    };
    let missing: Vec<&str> = std::iter::once("t")
        .chain(AXES)
        .filter(|n| !o.contains_key(*n))
        .collect();
    if !missing.is_empty() {
        return Err(format!("missing field(s) {}", missing.join(", ")));
    }
    let num = |name: &str| -> Result<f64, String> {
        o[name]
            .as_f64()
            .ok_or_else(|| format!("{name} = {}: not a number", o[name]))
    };
    let t = num("t")?;
    let mut axes = [0.0; 6];
    for (k, a) in AXES.iter().enumerate() {
        axes[k] = num(a)?;
    }
    let buttons = match o.get("buttons") {
        None => 0,
        Some(b) => b
            .as_u64()
            .and_then(|b| u32::try_from(b).ok())
            .ok_or_else(|| format!("buttons = {b}: not a bit field (0 … 2³²−1)"))?,
    };
    let array = |name: &str| -> Result<Option<Vec<f64>>, String> {
        match o.get(name) {
            None => Ok(None),
            Some(Value::Array(a)) => a
                .iter()
                .enumerate()
                .map(|(k, x)| {
                    x.as_f64()
                        .ok_or_else(|| format!("{name}[{k}] = {x}: not a number"))
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some),
            Some(other) => Err(format!("{name} = {other}: expected an array of numbers")),
        }
    };
    let (q, belief) = (array("q")?, array("belief")?);
    let state = if q.is_none() && belief.is_none() {
        None
    } else {
        Some(StepState {
            q: q.unwrap_or_default(),
            belief: belief.unwrap_or_default(),
        })
    };
    Ok((Sample { t, axes, buttons }, state))
}

/// Writes a log as it is recorded: to `<path>.partial`, renamed to `path` by
/// [`LogWriter::finish`] — a session that dies leaves a `.partial` file, never a log that
/// looks whole.
pub struct LogWriter {
    path: PathBuf,
    partial: PathBuf,
    sink: Sink,
    with_state: bool,
    field: String,
}

/// Where a [`LogWriter`]'s records go: CSV records through the `csv` crate (after the
/// metadata comments, written raw), JSON lines through a buffer.
enum Sink {
    Csv(Box<csv::Writer<std::fs::File>>),
    JsonLines(std::io::BufWriter<std::fs::File>),
}

impl LogWriter {
    /// Starts a log at `path` (format from the extension) with `metadata`; `state` gives the
    /// number of joints and belief entries when the state is recorded after each sample.
    pub fn create(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        state: Option<(usize, usize)>,
    ) -> Result<LogWriter, LogError> {
        let format = Format::from_path(path)?;
        let io = |e: std::io::Error| LogError {
            path: path.to_path_buf(),
            line: None,
            message: e.to_string(),
        };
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
                if let Some((nq, nb)) = state {
                    columns.extend((0..nq).map(|k| format!("q.{k}")));
                    columns.extend((0..nb).map(|k| format!("belief.{k}")));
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
        };
        Ok(LogWriter {
            path: path.to_path_buf(),
            partial,
            sink,
            with_state: state.is_some(),
            field: String::new(),
        })
    }

    /// Appends one sample (with the state after it, if this log records state).
    pub fn push(&mut self, s: &Sample, state: Option<&StepState>) -> Result<(), LogError> {
        let state = state.filter(|_| self.with_state);
        let values = || {
            state
                .into_iter()
                .flat_map(|st| st.q.iter().chain(&st.belief))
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
                r.and_then(|()| w.write_record(std::iter::empty::<&[u8]>()))
                    .map_err(std::io::Error::from)
            }
            Sink::JsonLines(w) => {
                f.clear();
                let _ = write!(f, "{{\"t\":{}", s.t);
                for (k, a) in AXES.iter().zip(s.axes) {
                    let _ = write!(f, ",\"{k}\":{a}");
                }
                let _ = write!(f, ",\"buttons\":{}", s.buttons);
                if let Some(st) = state {
                    let list = |v: &[f64]| {
                        v.iter()
                            .map(|x| x.to_string())
                            .collect::<Vec<_>>()
                            .join(",")
                    };
                    let _ = write!(
                        f,
                        ",\"q\":[{}],\"belief\":[{}]",
                        list(&st.q),
                        list(&st.belief)
                    );
                }
                f.push_str("}\n");
                w.write_all(f.as_bytes())
            }
        };
        written.map_err(|e| LogError {
            path: self.partial.clone(),
            line: None,
            message: e.to_string(),
        })
    }

    /// Flushes what is buffered to the partial file.
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.sink {
            Sink::Csv(w) => w.flush(),
            Sink::JsonLines(w) => w.flush(),
        }
    }

    fn format(&self) -> Format {
        match self.sink {
            Sink::Csv(_) => Format::Csv,
            Sink::JsonLines(_) => Format::JsonLines,
        }
    }

    /// Flushes and moves the log to its name, with `extra` metadata added to what it started
    /// with (things known only at the end, such as method switches during a session).
    pub fn finish_with(mut self, extra: &BTreeMap<String, String>) -> Result<PathBuf, LogError> {
        if extra.is_empty() {
            return self.finish();
        }
        let io = |e: std::io::Error, p: &Path| LogError {
            path: p.to_path_buf(),
            line: None,
            message: e.to_string(),
        };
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
        let io = |e: std::io::Error, p: &Path| LogError {
            path: p.to_path_buf(),
            line: None,
            message: e.to_string(),
        };
        self.flush().map_err(|e| io(e, &self.partial))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| io(e, &self.path))?;
        Ok(self.path)
    }
}

/// Writes a whole log at once (see [`LogWriter`]).
pub fn write(path: &Path, log: &InputLog) -> Result<PathBuf, LogError> {
    let state = log.states.first().map(|s| (s.q.len(), s.belief.len()));
    let mut w = LogWriter::create(path, &log.metadata, state)?;
    for (k, s) in log.samples.iter().enumerate() {
        w.push(s, log.states.get(k))?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(name: &str) -> PathBuf {
        PathBuf::from(name)
    }

    fn csv(text: &str) -> Result<(InputLog, Vec<Skipped>), LogError> {
        parse(text, Format::Csv, &p("s.csv"), ReadOptions::default())
    }

    #[test]
    fn a_byte_order_mark_is_skipped() {
        let (log, _) =
            csv("\u{feff}# scene: toy\nt,x,y,z,roll,pitch,yaw\n0,0.5,0,0,0,0,0\n").unwrap();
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
            raw_scale: None,
        };
        let (log, skipped) = parse(text, Format::Csv, &p("s.csv"), lenient).unwrap();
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
            lenient: false,
            raw_scale: Some(350.0),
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

    #[test]
    fn write_then_read_is_bit_identical_in_both_formats() {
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
                })
                .collect(),
        };
        for name in ["a.csv", "a.jsonl"] {
            let path = dir.join(name);
            let written = write(&path, &log).unwrap();
            assert_eq!(written, path);
            assert!(!dir.join(format!("{name}.partial")).exists());
            let (back, skipped) = read(&path, ReadOptions::default()).unwrap();
            assert!(skipped.is_empty());
            assert!(back == log, "{name}: read back differs");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        #[test]
        fn corrupt_text_never_panics(text in "[-#:,.0-9a-z\\n{}\\[\\]\" ]{0,300}") {
            // An error, if any, names the file and says what (and, past the header, the line).
            if let Err(e) = parse(&text, Format::Csv, &p("f.csv"), ReadOptions::default()) {
                proptest::prop_assert!(e.to_string().starts_with("f.csv") && !e.message.is_empty());
            }
            if let Err(e) = parse(&text, Format::JsonLines, &p("f.jsonl"), ReadOptions::default()) {
                proptest::prop_assert!(e.to_string().starts_with("f.jsonl") && !e.message.is_empty());
            }
            let _ = parse(&text, Format::JsonLines, &p("f.jsonl"), ReadOptions { lenient: true, raw_scale: None });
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
}
