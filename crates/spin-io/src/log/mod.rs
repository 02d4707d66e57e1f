//! Input logs: the device samples of a session (and optionally the state after each), as CSV,
//! JSON Lines or MCAP, read strictly; and ROS 2 bags of SpaceMouse input ([`rosbag`]).
//!
//! **CSV**: optional metadata lines `# key: value` first, then a header naming the columns,
//! then one sample per line. Required columns `t,x,y,z,roll,pitch,yaw` (time in s; axes in
//! [−1, 1], HID frame, `roll, pitch, yaw` = rotation about x, y, z; or raw counts with a raw
//! scale), optional `buttons` (bit field, default 0); columns are found by name, so another
//! order or extra columns are fine. SPIN's own logs add the state after each sample: the joint
//! positions `q.0 …`, the belief `belief.0 …`, the twist the controller was given
//! `twist.0 … twist.5` (the sample mapped and deadbanded: `[v; ω]` in m/s and rad/s, base
//! frame) and the leaf weights `weights.0 …` (the operator's, then one per goal), so a log
//! keeps both the raw device sample and the command made of it.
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
//! sample with the same field names (`q`, `belief`, `twist` and `weights` as arrays).
//!
//! Parsing is strict: a malformed line, a non-finite value, an axis out of range, a time that
//! goes backwards, a missing column or an empty file is an error naming the file and line.
//! With `lenient`, bad sample lines are skipped and counted instead (header errors and an
//! empty result stay errors). Numbers are written in Rust's shortest round-trip form, so a log
//! read back is bit-identical to what was recorded.

pub mod mcap;
mod read;
pub mod rosbag;
#[cfg(test)]
mod tests;
mod write;

pub use read::{parse, MAX_COLUMNS};
pub use write::{write, LogWriter, StateShape};

use std::collections::BTreeMap;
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
#[derive(Clone, Debug, PartialEq, Default)]
pub struct StepState {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Belief (`user` first, then one per target).
    pub belief: Vec<f64>,
    /// The operator's twist `[v; ω]` (m/s, rad/s, base frame) the device mapping made of the
    /// sample — scaled, deadbanded, in the mapping's frame resolved — as the controller saw
    /// it: six values, or none in a log that does not record it.
    pub twist: Vec<f64>,
    /// The leaf weights of the step that used the sample: the operator's, then one per goal
    /// (empty in a log that does not record them).
    pub weights: Vec<f64>,
}

impl StepState {
    /// The first of what this recorded state holds that `replayed` does not equal, bit for
    /// bit: `"q"`, `"belief"`, then `"twist"` and `"weights"` when they were recorded (older
    /// logs have none); `None` when they agree.
    pub fn difference(&self, replayed: &StepState) -> Option<&'static str> {
        if self.q != replayed.q {
            Some("q")
        } else if self.belief != replayed.belief {
            Some("belief")
        } else if !self.twist.is_empty() && self.twist != replayed.twist {
            Some("twist")
        } else if !self.weights.is_empty() && self.weights != replayed.weights {
            Some("weights")
        } else {
            None
        }
    }
}

/// A log read from a file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct InputLog {
    /// `key → value` metadata (empty for logs of other tools).
    pub metadata: BTreeMap<String, String>,
    /// The samples, time non-decreasing.
    pub samples: Vec<Sample>,
    /// The state after each sample, when recorded: one per sample from the first, as far as
    /// it was recorded (all of them, or up to where it stopped: a teleop session's first
    /// method switch), or empty.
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
    /// MCAP: a SPIN session (its JSON channels, see [`mcap::INPUT_TOPIC`]), or ROS 2
    /// messages (a rosbag2 storage file or another recorder's), read as a bag.
    Mcap,
    /// A rosbag2 sqlite3 storage file (`.db3`).
    Sqlite3,
    /// A rosbag2 bag directory: `metadata.yaml` and the storage files it lists.
    BagDirectory,
}

impl Format {
    /// From a path: `.csv`, `.jsonl` / `.ndjson`, `.mcap`, `.db3`, or a directory holding a
    /// `metadata.yaml`.
    pub fn from_path(path: &Path) -> Result<Format, LogError> {
        if rosbag::is_bag_dir(path) {
            return Ok(Format::BagDirectory);
        }
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Ok(Format::Csv),
            Some("jsonl") | Some("ndjson") => Ok(Format::JsonLines),
            Some("mcap") => Ok(Format::Mcap),
            Some("db3") => Ok(Format::Sqlite3),
            _ => Err(LogError {
                path: path.to_path_buf(),
                line: None,
                message: if path.is_dir() {
                    "a folder without metadata.yaml is not a rosbag2 bag".into()
                } else {
                    "unknown log format: expected a .csv, .jsonl, .ndjson, .mcap or .db3 file, \
                     or a rosbag2 bag directory"
                        .into()
                },
                io_kind: None,
            }),
        }
    }
}

/// How to read.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ReadOptions {
    /// Skip (and count) bad sample lines (bag messages) instead of failing.
    pub lenient: bool,
    /// The axes are raw device counts: divide by this and clip to [−1, 1]. For a bag: the
    /// device's full scale (default [`crate::hid::FULL_SCALE_COUNTS`]).
    pub raw_scale: Option<f64>,
    /// A bag's input topic (default: the one Joy topic, else the one Twist topic).
    pub topic: Option<String>,
    /// spacenav_node's `full_scale` the bag was recorded with (default
    /// [`rosbag::SPACENAV_FULL_SCALE`]).
    pub spacenav_full_scale: Option<f64>,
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
    /// The I/O failure's kind, when the file could not be read or written (a missing file
    /// is `NotFound`); `None` for a problem with the content.
    pub io_kind: Option<std::io::ErrorKind>,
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

impl LogError {
    /// The file `path` could not be read or written: the I/O error's text and kind.
    pub fn io(path: &Path, e: &std::io::Error) -> LogError {
        LogError {
            path: path.to_path_buf(),
            line: None,
            message: e.to_string(),
            io_kind: Some(e.kind()),
        }
    }
}

/// A line skipped in lenient mode.
#[derive(Clone, Debug, PartialEq)]
pub struct Skipped {
    /// 1-based line.
    pub line: usize,
    /// Why.
    pub reason: String,
}

/// Reads the log at `path` (format from [`Format::from_path`]); also returns the lines (bag
/// messages) skipped in lenient mode.
pub fn read(path: &Path, options: ReadOptions) -> Result<(InputLog, Vec<Skipped>), LogError> {
    match Format::from_path(path)? {
        Format::Mcap => mcap::read(path, &options),
        Format::Sqlite3 => {
            let bag = rosbag::read_db3_file(path)?;
            rosbag::to_input_log(bag, path, &options, "rosbag2 (sqlite3)")
        }
        Format::BagDirectory => {
            let bag = rosbag::read_bag_dir(path)?;
            rosbag::to_input_log(bag, path, &options, "rosbag2")
        }
        text => {
            let bytes = spin_model::files::read_bounded(path, spin_model::files::LOG_LIMIT, "log")
                .map_err(|e| LogError::io(path, &e))?;
            let text_content = String::from_utf8(bytes).map_err(|e| LogError {
                path: path.to_path_buf(),
                line: None,
                message: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
                io_kind: None,
            })?;
            parse(&text_content, text, path, options)
        }
    }
}
