//! ROS 2 bags (rosbag2) of SpaceMouse input, read into an [`InputLog`]: a bag directory (its
//! `metadata.yaml` and the storage files it lists), or a bare `.mcap` or `.db3` file.
//!
//! - **Storage**: MCAP (rosbag2's default since Iron; chunks compressed with zstd or lz4 are
//!   read, their CRCs checked) and sqlite3 (`.db3`, the default before Iron). rosbag2's own
//!   compression (`compression_format: zstd`, per file or per message) is undone.
//! - **Messages**: `sensor_msgs/msg/Joy`, `geometry_msgs/msg/Twist` and
//!   `geometry_msgs/msg/TwistStamped` in CDR. The definition the bag carries (MCAP's
//!   `ros2msg` schema; sqlite3's `message_definitions` table, which bags from Jazzy on have)
//!   is checked against the fields read ([`check_definition`]), not assumed.
//! - **Topic**: the one asked for, else the one Joy topic, else the one Twist topic; several
//!   candidates are an error listing them, and a bag with none lists the topics it has.
//! - **Time**: the header stamp when the message has one and it is set, else the log time;
//!   from the first sample, in integer nanoseconds before the one division to seconds.
//! - **Axes**: spacenav_node's convention undone (see [`SPACENAV_FULL_SCALE`]), so a bag of
//!   the device's motion reads as SPIN's own HID reading of it: device counts, normalised by
//!   the device's full scale ([`crate::hid::FULL_SCALE_COUNTS`], or `raw_scale`).
//!
//! Every error names the file, and the message (its 1-based number in the bag, in log-time
//! order) or the record where it is.

use super::read::Reader;
use super::{InputLog, LogError, ReadOptions, Sample, Skipped};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// spacenav_node's `full_scale` parameter default (ros-drivers/joystick_drivers, ROS 2
/// `spacenav/src/spacenav.cpp`: `declare_parameter<double>("full_scale", 512.0)`). The node
/// publishes, from spacenavd's event `(x, y, z, rx, ry, rz)`, the Joy axes and the Twist
/// `(z, −x, y, rz, −rx, ry) / full_scale` (ROS's x forward, y left, z up), the Twist scaled
/// further by `linear_scale` and `angular_scale` (1 by default, as read here). Reading undoes
/// it: spacenavd counts `(−a₁, a₂, a₀, −a₄, a₅, a₃) · full_scale`, then spacenavd's frame to
/// the HID frame ([`crate::spacenavd::spnav_to_hid`]). A count over 512 is exact in
/// `float32`, so the counts come back exactly.
pub const SPACENAV_FULL_SCALE: f64 = 512.0;

/// A message type read from bags.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Joy,
    Twist,
    TwistStamped,
}

impl Kind {
    fn of(type_name: &str) -> Option<Kind> {
        match type_name {
            "sensor_msgs/msg/Joy" => Some(Kind::Joy),
            "geometry_msgs/msg/Twist" => Some(Kind::Twist),
            "geometry_msgs/msg/TwistStamped" => Some(Kind::TwistStamped),
            _ => None,
        }
    }

    /// The fields of the message's own definition (type's last name segment, field name),
    /// as the ROS 2 `.msg` files give them.
    fn fields(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Kind::Joy => &[
                ("Header", "header"),
                ("float32[]", "axes"),
                ("int32[]", "buttons"),
            ],
            Kind::Twist => &[("Vector3", "linear"), ("Vector3", "angular")],
            Kind::TwistStamped => &[("Header", "header"), ("Twist", "twist")],
        }
    }
}

/// One topic of a bag.
#[derive(Clone, Debug)]
pub(crate) struct Topic {
    /// Its name, e.g. `/spacenav/joy`.
    pub name: String,
    /// Its message type, e.g. `sensor_msgs/msg/Joy`.
    pub type_name: String,
    /// Its serialisation (`cdr`).
    pub encoding: String,
    /// The message definition the bag carries (`ros2msg` text), if any.
    pub definition: Option<String>,
}

/// One message of a bag.
pub(crate) struct Message {
    /// Index into [`Bag::topics`].
    pub topic: usize,
    /// Index into [`Bag::files`].
    pub file: usize,
    /// Log time (ns since the epoch).
    pub log_time: u64,
    /// The MCAP message's sequence number (0 from sqlite3 storage, which has none).
    pub sequence: u32,
    /// The serialised message.
    pub data: Vec<u8>,
}

/// What a bag's storage files hold.
#[derive(Default)]
pub(crate) struct Bag {
    pub files: Vec<PathBuf>,
    pub topics: Vec<Topic>,
    pub messages: Vec<Message>,
}

impl Bag {
    /// The index of topic `topic`, added if new; a topic seen again with another type is an
    /// error.
    pub fn topic(&mut self, topic: Topic, file: &Path) -> Result<usize, LogError> {
        if let Some(k) = self.topics.iter().position(|t| t.name == topic.name) {
            if self.topics[k].type_name != topic.type_name {
                return Err(error(
                    file,
                    format!(
                        "topic '{}' has type '{}' here and '{}' before",
                        topic.name, topic.type_name, self.topics[k].type_name
                    ),
                ));
            }
            if self.topics[k].definition.is_none() {
                self.topics[k].definition = topic.definition;
            }
            return Ok(k);
        }
        self.topics.push(topic);
        Ok(self.topics.len() - 1)
    }
}

/// A problem with the content of `path` that is on no line (see [`LogError`]).
pub(crate) fn error(path: &Path, message: String) -> LogError {
    super::read::error(path, None, message)
}

/// Whether `path` is a rosbag2 bag directory: one holding a `metadata.yaml`.
pub fn is_bag_dir(path: &Path) -> bool {
    path.is_dir() && path.join("metadata.yaml").is_file()
}

/// The topics and messages of a bare sqlite3 storage file.
pub(crate) fn read_db3_file(path: &Path) -> Result<Bag, LogError> {
    let mut bag = Bag::default();
    read_db3(path, None, &mut bag)?;
    Ok(bag)
}

/// rosbag2's compression of a bag's files or messages.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Compression {
    None,
    File,
    Message,
}

/// A bag directory: `metadata.yaml` (its `rosbag2_bagfile_information`: storage, files,
/// compression), then each storage file in order.
pub(crate) fn read_bag_dir(dir: &Path) -> Result<Bag, LogError> {
    let meta_path = dir.join("metadata.yaml");
    let bytes = spin_model::files::read_bounded(&meta_path, 1 << 20, "bag metadata")
        .map_err(|e| LogError::io(&meta_path, &e))?;
    let text = String::from_utf8(bytes).map_err(|_| error(&meta_path, "not UTF-8 text".into()))?;
    let docs = yaml_rust2::YamlLoader::load_from_str(&text).map_err(|e| LogError {
        path: meta_path.clone(),
        line: Some(e.marker().line()),
        message: format!("not YAML: {}", e.info()),
        io_kind: None,
    })?;
    let info = &docs.first().map_or(&yaml_rust2::Yaml::BadValue, |d| {
        &d["rosbag2_bagfile_information"]
    });
    if info.is_badvalue() {
        return Err(error(
            &meta_path,
            "no rosbag2_bagfile_information: not a rosbag2 metadata file".into(),
        ));
    }
    let field = |key: &str| info[key].as_str().unwrap_or("").to_owned();
    let storage = field("storage_identifier");
    let format = field("compression_format");
    let mode = field("compression_mode").to_ascii_uppercase();
    let compression = match (format.as_str(), mode.as_str()) {
        ("", _) | (_, "") | (_, "NONE") => Compression::None,
        ("zstd", "FILE") => Compression::File,
        ("zstd", "MESSAGE") => Compression::Message,
        _ => {
            return Err(error(
                &meta_path,
                format!(
                    "compression '{format}' in mode '{mode}': only zstd (FILE or MESSAGE) is read"
                ),
            ))
        }
    };
    let Some(files) = info["relative_file_paths"].as_vec() else {
        return Err(error(
            &meta_path,
            "no relative_file_paths: which files hold the messages?".into(),
        ));
    };
    let mut bag = Bag::default();
    for f in files {
        let Some(name) = f.as_str() else {
            return Err(error(
                &meta_path,
                "relative_file_paths holds a non-string".into(),
            ));
        };
        let file = dir.join(name);
        let bytes =
            spin_model::files::read_bounded(&file, spin_model::files::LOG_LIMIT, "bag file")
                .map_err(|e| LogError::io(&file, &e))?;
        let bytes = if compression == Compression::File {
            unzstd(&bytes, &file)?
        } else {
            bytes
        };
        let first = bag.messages.len();
        match storage.as_str() {
            "mcap" => {
                super::mcap::read_ros_messages(&bytes, &file, &mut bag)?;
            }
            "sqlite3" => read_db3(&file, Some(&bytes), &mut bag)?,
            other => {
                return Err(error(
                    &meta_path,
                    format!("storage_identifier '{other}': only mcap and sqlite3 are read"),
                ))
            }
        }
        if compression == Compression::Message {
            for (k, m) in bag.messages[first..].iter_mut().enumerate() {
                m.data = unzstd(&m.data, &file).map_err(|e| {
                    error(&file, format!("message {}: {}", first + k + 1, e.message))
                })?;
            }
        }
    }
    Ok(bag)
}

/// zstd-decompressed `bytes` of `file`, at most the log size limit.
fn unzstd(bytes: &[u8], file: &Path) -> Result<Vec<u8>, LogError> {
    use std::io::Read as _;
    let mut out = Vec::new();
    zstd::stream::read::Decoder::new(bytes)
        .and_then(|d| {
            d.take(spin_model::files::LOG_LIMIT + 1)
                .read_to_end(&mut out)
        })
        .map_err(|e| error(file, format!("zstd: {e}")))?;
    if out.len() as u64 > spin_model::files::LOG_LIMIT {
        return Err(error(
            file,
            "zstd: decompressed beyond the log size limit".into(),
        ));
    }
    Ok(out)
}

/// The topics and messages of a sqlite3 bag file (`bytes` when already read and
/// decompressed: sqlite then reads them from memory).
fn read_db3(path: &Path, bytes: Option<&[u8]>, bag: &mut Bag) -> Result<(), LogError> {
    use rusqlite::{Connection, OpenFlags};
    let sql = |e: rusqlite::Error| error(path, format!("sqlite3: {e}"));
    let conn = match bytes {
        None => Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(sql)?,
        Some(bytes) => {
            let mut conn = Connection::open_in_memory().map_err(sql)?;
            conn.deserialize_read_exact(rusqlite::MAIN_DB, bytes, bytes.len(), true)
                .map_err(sql)?;
            conn
        }
    };
    let tables: Vec<String> = conn
        .prepare("SELECT name FROM sqlite_master WHERE type = 'table'")
        .and_then(|mut s| s.query_map([], |r| r.get(0))?.collect())
        .map_err(|e| error(path, format!("not a sqlite3 bag: {e}")))?;
    for needed in ["topics", "messages"] {
        if !tables.iter().any(|t| t == needed) {
            return Err(error(
                path,
                format!("not a rosbag2 sqlite3 file: no '{needed}' table"),
            ));
        }
    }
    let mut definitions = BTreeMap::new();
    if tables.iter().any(|t| t == "message_definitions") {
        let rows: Vec<(String, String, String)> = conn
            .prepare(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions",
            )
            .and_then(|mut s| {
                s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
                    .collect()
            })
            .map_err(sql)?;
        for (ty, encoding, text) in rows {
            if encoding == "ros2msg" {
                definitions.insert(ty, text);
            }
        }
    }
    let file = bag.files.len();
    bag.files.push(path.to_path_buf());
    let topics: Vec<(i64, String, String, String)> = conn
        .prepare("SELECT id, name, type, serialization_format FROM topics")
        .and_then(|mut s| {
            s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?
                .collect()
        })
        .map_err(sql)?;
    let mut by_id = BTreeMap::new();
    for (id, name, type_name, encoding) in topics {
        let definition = definitions.get(&type_name).cloned();
        let k = bag.topic(
            Topic {
                name,
                type_name,
                encoding,
                definition,
            },
            path,
        )?;
        by_id.insert(id, k);
    }
    let mut statement = conn
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(sql)?;
    let rows = statement
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, i64>(1)?,
                r.get::<_, Vec<u8>>(2)?,
            ))
        })
        .map_err(sql)?;
    for (k, row) in rows.enumerate() {
        let (topic_id, timestamp, data) =
            row.map_err(|e| error(path, format!("message {}: sqlite3: {e}", k + 1)))?;
        let Some(&topic) = by_id.get(&topic_id) else {
            return Err(error(
                path,
                format!(
                    "message {}: topic id {topic_id} is not in the topics table",
                    k + 1
                ),
            ));
        };
        let log_time = u64::try_from(timestamp).map_err(|_| {
            error(
                path,
                format!("message {}: negative timestamp {timestamp}", k + 1),
            )
        })?;
        bag.messages.push(Message {
            topic,
            file,
            log_time,
            sequence: 0,
            data,
        });
    }
    Ok(())
}

/// The topic to read: `asked`, else the one Joy topic, else the one Twist topic.
fn pick_topic(bag: &Bag, asked: Option<&str>, path: &Path) -> Result<usize, LogError> {
    let listing = || {
        bag.topics
            .iter()
            .map(|t| format!("{} ({})", t.name, t.type_name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(name) = asked {
        let Some(k) = bag.topics.iter().position(|t| t.name == name) else {
            return Err(error(
                path,
                format!("no topic '{name}'; the bag has: {}", listing()),
            ));
        };
        if Kind::of(&bag.topics[k].type_name).is_none() {
            return Err(error(
                path,
                format!(
                    "topic '{name}' is {}: only sensor_msgs/msg/Joy, geometry_msgs/msg/Twist and TwistStamped are read",
                    bag.topics[k].type_name
                ),
            ));
        }
        return Ok(k);
    }
    let of = |want: &[Kind]| -> Vec<usize> {
        (0..bag.topics.len())
            .filter(|&k| Kind::of(&bag.topics[k].type_name).is_some_and(|t| want.contains(&t)))
            .collect()
    };
    for want in [&[Kind::Joy][..], &[Kind::Twist, Kind::TwistStamped]] {
        let found = of(want);
        match found.len() {
            0 => continue,
            1 => return Ok(found[0]),
            _ => {
                let names: Vec<&str> = found.iter().map(|&k| bag.topics[k].name.as_str()).collect();
                return Err(error(
                    path,
                    format!(
                        "several input topics: {}; pick one with --topic",
                        names.join(", ")
                    ),
                ));
            }
        }
    }
    Err(error(
        path,
        if bag.topics.is_empty() {
            "the bag has no topics".into()
        } else {
            format!(
                "no sensor_msgs/msg/Joy, geometry_msgs/msg/Twist or TwistStamped topic; the bag has: {}",
                listing()
            )
        },
    ))
}

/// Checks a `ros2msg` definition's own fields (the text before the first `===` line of the
/// dependencies, comments and constants left out) against what `kind` reads: the same
/// names, in order, of the same types (their last name segment: `std_msgs/Header` is
/// `Header`).
fn check_definition(kind: Kind, text: &str) -> Result<(), String> {
    let own = text.split("\n===").next().unwrap_or("");
    let fields: Vec<(String, String)> = own
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .filter_map(|l| {
            let mut parts = l.split_whitespace();
            let ty = parts.next()?;
            let name = parts.next()?;
            let ty = ty.rsplit('/').next().unwrap_or(ty);
            Some((ty.to_owned(), name.to_owned()))
        })
        .collect();
    let expected = kind.fields();
    let same = fields.len() == expected.len()
        && fields
            .iter()
            .zip(expected)
            .all(|((t, n), (et, en))| t == et && n == en);
    if same {
        Ok(())
    } else {
        let show = |f: &mut dyn Iterator<Item = (String, String)>| {
            f.map(|(t, n)| format!("{t} {n}"))
                .collect::<Vec<_>>()
                .join("; ")
        };
        Err(format!(
            "its definition has fields [{}], not [{}]",
            show(&mut fields.iter().cloned()),
            show(&mut expected.iter().map(|(t, n)| (t.to_string(), n.to_string())))
        ))
    }
}

#[derive(Deserialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}

#[derive(Deserialize)]
struct Header {
    stamp: Time,
    #[allow(dead_code)] // read to keep the CDR stream aligned
    frame_id: String,
}

#[derive(Deserialize)]
struct Joy {
    header: Header,
    axes: Vec<f32>,
    buttons: Vec<i32>,
}

#[derive(Deserialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
struct Twist {
    linear: Vector3,
    angular: Vector3,
}

#[derive(Deserialize)]
struct TwistStamped {
    header: Header,
    twist: Twist,
}

/// A CDR message: the 4-byte encapsulation header (`00 01`: little-endian CDR, `00 00`:
/// big-endian), then the body, read whole.
fn decode<T: for<'de> Deserialize<'de>>(data: &[u8]) -> Result<T, String> {
    use cdr_encoding::from_bytes;
    if data.len() < 4 {
        return Err(format!("{} bytes: shorter than the CDR header", data.len()));
    }
    let body = &data[4..];
    let (value, used) = match data[..2] {
        [0, 1] => from_bytes::<T, byteorder::LittleEndian>(body),
        [0, 0] => from_bytes::<T, byteorder::BigEndian>(body),
        [a, b] => {
            return Err(format!(
                "CDR encapsulation {a:02x} {b:02x}: only plain CDR is read"
            ))
        }
        _ => unreachable!(),
    }
    .map_err(|e| format!("CDR: {e}"))?;
    // Alignment padding (at most 3 bytes of a 4-byte word, or 7 after a double) may follow.
    if body.len() - used >= 8 {
        return Err(format!(
            "CDR: {} bytes left over after the message",
            body.len() - used
        ));
    }
    Ok(value)
}

/// Nanoseconds of a header stamp, `None` if unset (zero).
fn stamp_ns(h: &Header) -> Option<i128> {
    let ns = i128::from(h.stamp.sec) * 1_000_000_000 + i128::from(h.stamp.nanosec);
    (ns != 0).then_some(ns)
}

/// One message as (time in ns, spacenavd-frame counts, buttons).
fn sample_of(
    kind: Kind,
    data: &[u8],
    full_scale: f64,
) -> Result<(Option<i128>, [f64; 6], u32), String> {
    let (stamp, a, buttons) = match kind {
        Kind::Joy => {
            let joy: Joy = decode(data)?;
            if joy.axes.len() != 6 {
                return Err(format!(
                    "{} axes: a SpaceMouse Joy message has 6",
                    joy.axes.len()
                ));
            }
            if joy.buttons.len() > 32 {
                return Err(format!(
                    "{} buttons: at most 32 are read",
                    joy.buttons.len()
                ));
            }
            let bits =
                joy.buttons
                    .iter()
                    .enumerate()
                    .fold(0u32, |b, (i, &v)| if v != 0 { b | 1 << i } else { b });
            let a: [f64; 6] = std::array::from_fn(|i| f64::from(joy.axes[i]));
            (stamp_ns(&joy.header), a, bits)
        }
        Kind::Twist => {
            let t: Twist = decode(data)?;
            (None, twist_axes(&t), 0)
        }
        Kind::TwistStamped => {
            let t: TwistStamped = decode(data)?;
            (stamp_ns(&t.header), twist_axes(&t.twist), 0)
        }
    };
    let spnav = [-a[1], a[2], a[0], -a[4], a[5], a[3]].map(|v| v * full_scale);
    Ok((stamp, crate::spacenavd::spnav_to_hid(spnav), buttons))
}

fn twist_axes(t: &Twist) -> [f64; 6] {
    [
        t.linear.x,
        t.linear.y,
        t.linear.z,
        t.angular.x,
        t.angular.y,
        t.angular.z,
    ]
}

/// The input log of a bag's input topic (see the module doc), with `metadata` (an MCAP
/// file's own) and `source` naming the storage.
pub(crate) fn to_input_log(
    bag: Bag,
    path: &Path,
    options: &ReadOptions,
    source: &str,
) -> Result<(InputLog, Vec<Skipped>), LogError> {
    let topic = pick_topic(&bag, options.topic.as_deref(), path)?;
    let t = &bag.topics[topic];
    let kind = Kind::of(&t.type_name).expect("picked topics are of a read kind");
    let place = |m: &Message| bag.files[m.file].as_path();
    if t.encoding != "cdr" {
        return Err(error(
            path,
            format!(
                "topic '{}' is serialised as '{}', not cdr",
                t.name, t.encoding
            ),
        ));
    }
    if let Some(text) = &t.definition {
        check_definition(kind, text)
            .map_err(|e| error(path, format!("topic '{}' ({}): {e}", t.name, t.type_name)))?;
    }
    let full_scale = options.spacenav_full_scale.unwrap_or(SPACENAV_FULL_SCALE);
    if !(full_scale.is_finite() && full_scale > 0.0) {
        return Err(error(
            path,
            format!("spacenav full scale {full_scale} must be a positive number"),
        ));
    }
    super::read::check_raw_scale(path, options)?;
    let raw_options = ReadOptions {
        raw_scale: Some(options.raw_scale.unwrap_or(crate::hid::FULL_SCALE_COUNTS)),
        ..options.clone()
    };
    let mut mine: Vec<&Message> = bag.messages.iter().filter(|m| m.topic == topic).collect();
    if mine.is_empty() {
        return Err(error(path, format!("topic '{}' has no messages", t.name)));
    }
    mine.sort_by_key(|m| m.log_time);
    let mut reader = Reader::new(path, raw_options);
    let mut first: Option<i128> = None;
    for (k, m) in mine.iter().enumerate() {
        let number = k + 1;
        let row = sample_of(kind, &m.data, full_scale).map(|(stamp, axes, buttons)| {
            let ns = stamp.unwrap_or(i128::from(m.log_time));
            let t0 = *first.get_or_insert(ns);
            let sample = Sample {
                t: (ns - t0) as f64 / 1e9,
                axes,
                buttons,
            };
            (sample, None)
        });
        reader.accept(number, row).map_err(|e| {
            error(
                place(m),
                format!("message {number} on '{}': {}", t.name, e.message),
            )
        })?;
    }
    let (mut log, skipped) = reader.finish()?;
    log.metadata.insert("source".into(), source.into());
    log.metadata.insert("topic".into(), t.name.clone());
    Ok((log, skipped))
}
