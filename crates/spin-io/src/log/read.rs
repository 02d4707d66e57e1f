//! Reading logs: the CSV and JSON Lines parsers, strict by default (an error names the file
//! and the line), lenient on request (bad sample lines skipped and counted).

use super::{
    Format, InputLog, LogError, ReadOptions, Sample, Skipped, StateShape, StepState, AXES,
};
use serde_json::Value;
use std::path::Path;

/// Parses log `text` in `format`; `path` names it in errors. A UTF-8 byte-order mark at the
/// start (spreadsheet programs write one) is skipped.
pub fn parse(
    text: &str,
    format: Format,
    path: &Path,
    options: ReadOptions,
) -> Result<(InputLog, Vec<Skipped>), LogError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    check_raw_scale(path, &options)?;
    let lines: Vec<&str> = text.lines().collect();
    let mut reader = Reader::new(path, options);
    reader.line_count = lines.len();
    reader.truncated_last = !text.is_empty() && !text.ends_with('\n');
    match format {
        Format::Csv => reader.csv(&lines)?,
        Format::JsonLines => reader.json_lines(&lines)?,
        binary => {
            return Err(error(
                path,
                None,
                format!("{binary:?} is not a text format: read it with log::read"),
            ))
        }
    }
    reader.finish()
}

/// A raw scale, when given, is a positive number.
pub(super) fn check_raw_scale(path: &Path, options: &ReadOptions) -> Result<(), LogError> {
    match options.raw_scale {
        Some(s) if !(s.is_finite() && s > 0.0) => Err(error(
            path,
            None,
            format!("raw scale {s} must be a positive number"),
        )),
        _ => Ok(()),
    }
}

pub(super) fn error(path: &Path, line: Option<usize>, message: String) -> LogError {
    LogError {
        path: path.to_path_buf(),
        line,
        message,
        io_kind: None,
    }
}

/// A log being read: what it has so far. Text formats feed it lines, bags and MCAP
/// sessions messages (numbered as lines are).
pub(super) struct Reader<'a> {
    path: &'a Path,
    options: ReadOptions,
    line_count: usize,
    truncated_last: bool,
    log: InputLog,
    skipped: Vec<Skipped>,
    last_t: f64,
}

impl<'a> Reader<'a> {
    pub(super) fn new(path: &'a Path, options: ReadOptions) -> Reader<'a> {
        Reader {
            path,
            options,
            line_count: 0,
            truncated_last: false,
            log: InputLog::default(),
            skipped: Vec::new(),
            last_t: f64::NEG_INFINITY,
        }
    }

    /// Sets the log's metadata (a format that keeps it apart from the samples).
    pub(super) fn set_metadata(&mut self, metadata: std::collections::BTreeMap<String, String>) {
        self.log.metadata = metadata;
    }

    /// The log read, and the lines skipped; no sample is an error.
    pub(super) fn finish(self) -> Result<(InputLog, Vec<Skipped>), LogError> {
        let Reader {
            log, skipped, path, ..
        } = self;
        if log.samples.is_empty() {
            return Err(error(
                path,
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

    fn err(&self, line: Option<usize>, message: String) -> LogError {
        error(self.path, line, message)
    }

    /// Takes the sample (and state) of line `line`, or its error: checked, scaled, in time
    /// order; in lenient mode a bad line is skipped and counted.
    pub(super) fn accept(
        &mut self,
        line: usize,
        row: Result<(Sample, Option<StepState>), String>,
    ) -> Result<(), LogError> {
        let last_t = self.last_t;
        let checked = row.and_then(|(s, state)| {
            let s = finish_sample(s, self.options.raw_scale)?;
            if s.t < last_t {
                return Err(format!("time goes backwards ({} after {last_t})", s.t));
            }
            Ok((s, state))
        });
        match checked {
            Ok((s, state)) => {
                let log = &self.log;
                // The state may stop (a session whose method changed), not start late or
                // come back.
                if let Some(st) = state {
                    if log.states.len() != log.samples.len() {
                        return Err(self.err(
                            Some(line),
                            if log.states.is_empty() {
                                "a state after lines without one".into()
                            } else {
                                format!(
                                    "a state after the recorded state stopped (it covers \
                                     the first {} samples)",
                                    log.states.len()
                                )
                            },
                        ));
                    }
                    if let Some(first) = log.states.first() {
                        let (a, b) = (StateShape::of(first), StateShape::of(&st));
                        if a != b {
                            return Err(self.err(
                                Some(line),
                                format!("a state of shape {b:?} after states of shape {a:?}"),
                            ));
                        }
                    }
                    self.log.states.push(st);
                }
                self.last_t = s.t;
                self.log.samples.push(s);
                Ok(())
            }
            Err(reason) => {
                let reason = if self.truncated_last && line == self.line_count {
                    format!("{reason} (the file ends mid-line: truncated?)")
                } else {
                    reason
                };
                if self.options.lenient {
                    self.skipped.push(Skipped { line, reason });
                    Ok(())
                } else {
                    Err(self.err(Some(line), reason))
                }
            }
        }
    }

    /// CSV: metadata comments, then the header, then a sample per line.
    fn csv(&mut self, lines: &[&str]) -> Result<(), LogError> {
        let mut header: Option<Columns> = None;
        for (i, raw) in lines.iter().enumerate() {
            let n = i + 1;
            let line = raw.trim_end_matches('\r');
            let Some(cols) = &header else {
                if let Some(meta) = line.strip_prefix('#') {
                    if let Some((k, v)) = meta.split_once(':') {
                        self.log
                            .metadata
                            .insert(k.trim().to_string(), v.trim().to_string());
                    }
                } else if !line.trim().is_empty() {
                    header = Some(Columns::from_header(line).map_err(|m| self.err(Some(n), m))?);
                }
                continue;
            };
            if line.trim().is_empty() {
                continue;
            }
            let row = cols.row(line);
            self.accept(n, row)?;
        }
        if header.is_none() {
            return Err(self.err(None, "empty log: no header line".into()));
        }
        Ok(())
    }

    /// JSON Lines: an optional metadata object first, then a sample object per line.
    fn json_lines(&mut self, lines: &[&str]) -> Result<(), LogError> {
        for (i, line) in lines.iter().enumerate() {
            let n = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let value: Result<Value, String> =
                serde_json::from_str(line).map_err(|e| format!("not JSON: {e}"));
            if let Ok(Value::Object(o)) = &value {
                if let Some(meta) = o.get("meta") {
                    self.metadata(n, meta)?;
                    continue;
                }
            }
            self.accept(n, value.and_then(|v| json_row(&v)))?;
        }
        Ok(())
    }

    /// A JSON Lines metadata object (before any sample).
    fn metadata(&mut self, n: usize, meta: &Value) -> Result<(), LogError> {
        if !self.log.samples.is_empty() || !self.skipped.is_empty() {
            return Err(self.err(Some(n), "metadata after the first sample".into()));
        }
        let Value::Object(m) = meta else {
            return Err(self.err(Some(n), "\"meta\" must be an object".into()));
        };
        for (k, v) in m {
            let v = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            self.log.metadata.insert(k.clone(), v);
        }
        Ok(())
    }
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
    twist: Vec<usize>,
    weights: Vec<usize>,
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
        let (q, belief, twist) = (indexed("q"), indexed("belief"), indexed("twist"));
        let has_state = !q.is_empty() || !belief.is_empty();
        if has_state && !matches!(twist.len(), 0 | 6) {
            return Err(format!(
                "{} twist columns: a twist has six (twist.0 … twist.5)",
                twist.len()
            ));
        }
        Ok(Columns {
            count: names.len(),
            t: find("t").expect("checked"),
            axes: AXES.map(|a| find(a).expect("checked")),
            buttons: find("buttons"),
            q,
            belief,
            twist,
            weights: indexed("weights"),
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
        let state_columns = || {
            [&self.q, &self.belief, &self.twist, &self.weights]
                .into_iter()
                .flatten()
        };
        let state = if self.q.is_empty() && self.belief.is_empty() {
            // A twist or weights without the state they belong to are ignored, as any
            // column SPIN does not read.
            None
        } else if state_columns().all(|&i| fields[i].is_empty()) {
            // The recorded state stopped before this line.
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
                twist: vals(&self.twist, "twist")?,
                weights: vals(&self.weights, "weights")?,
            })
        };
        Ok((Sample { t, axes, buttons }, state))
    }
}

pub(super) fn json_row(v: &Value) -> Result<(Sample, Option<StepState>), String> {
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
        // A twist or weights without the state they belong to are ignored, as any field
        // SPIN does not read.
        None
    } else {
        let twist = array("twist")?.unwrap_or_default();
        if !matches!(twist.len(), 0 | 6) {
            return Err(format!("twist has {} values; a twist has six", twist.len()));
        }
        Some(StepState {
            q: q.unwrap_or_default(),
            belief: belief.unwrap_or_default(),
            twist,
            weights: array("weights")?.unwrap_or_default(),
        })
    };
    Ok((Sample { t, axes, buttons }, state))
}
