//! MCAP files: a rosbag2 MCAP storage file (or any MCAP of ROS 2 messages) read through
//! [`super::rosbag`], its chunks decompressed (zstd, lz4) and their CRCs checked by the
//! `mcap` crate.

use super::rosbag::{error, Bag, Message, Topic};
use super::LogError;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// The longest MCAP record, or decompressed chunk, read (a corrupt length fails here rather
/// than allocating it).
const RECORD_LIMIT: usize = 256 << 20;

/// Adds the topics and messages of the MCAP file `bytes` (named `file` in errors) to `bag`:
/// channels become topics (their schema's name the type, a `ros2msg` schema the
/// definition), messages keep their log time. Returns the key/values of its
/// [`METADATA_NAME`] metadata records (a SPIN session's metadata), the later winning.
pub(crate) fn read_ros_messages(
    bytes: &[u8],
    file: &Path,
    bag: &mut Bag,
) -> Result<BTreeMap<String, String>, LogError> {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let index = bag.files.len();
    bag.files.push(file.to_path_buf());
    let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
    let mut channels: HashMap<u16, usize> = HashMap::new();
    let mut metadata = BTreeMap::new();
    let mut count = 0usize;
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
                continue;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => mcap::parse_record(opcode, data),
            Err(e) => Err(e),
        }
        .map_err(|e| {
            error(
                file,
                format!("MCAP: {e} (after {count} messages; a truncated or damaged file?)"),
            )
        })?;
        match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (type_name, definition) = match schemas.get(&c.schema_id) {
                    Some((name, encoding, data)) => (
                        name.clone(),
                        (encoding == "ros2msg").then(|| String::from_utf8_lossy(data).into_owned()),
                    ),
                    None if c.schema_id == 0 => (String::new(), None),
                    None => {
                        return Err(error(
                            file,
                            format!(
                                "MCAP: channel '{}' names schema {}, which is not in the file",
                                c.topic, c.schema_id
                            ),
                        ))
                    }
                };
                let topic = bag.topic(
                    Topic {
                        name: c.topic,
                        type_name,
                        encoding: c.message_encoding,
                        definition,
                    },
                    file,
                )?;
                channels.insert(c.id, topic);
            }
            Record::Message { header, data } => {
                count += 1;
                let Some(&topic) = channels.get(&header.channel_id) else {
                    return Err(error(
                        file,
                        format!(
                            "MCAP message {count}: channel {} is not defined before it",
                            header.channel_id
                        ),
                    ));
                };
                bag.messages.push(Message {
                    topic,
                    file: index,
                    log_time: header.log_time,
                    sequence: header.sequence,
                    data: data.into_owned(),
                });
            }
            Record::Metadata(m) if m.name == METADATA_NAME => metadata.extend(m.metadata),
            _ => {}
        }
    }
    Ok(metadata)
}

/// The channel of a SPIN session's device samples: `{t, x, y, z, roll, pitch, yaw,
/// buttons}` (JSON Lines' field names and numbers), one message a sample.
pub const INPUT_TOPIC: &str = "/spin/input";
/// The channel of a SPIN session's state after each sample: `{t, q, belief, twist,
/// weights}` (see [`super::StepState`]).
pub const STATE_TOPIC: &str = "/spin/state";
/// The metadata record holding a SPIN session's metadata (as the CSV's `# key: value`).
pub const METADATA_NAME: &str = "spin";

const INPUT_SCHEMA: &str = r#"{"type":"object","title":"SPIN device sample (normalised axes in [-1, 1], HID frame)","properties":{"t":{"type":"number"},"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"roll":{"type":"number"},"pitch":{"type":"number"},"yaw":{"type":"number"},"buttons":{"type":"integer"}}}"#;
const STATE_SCHEMA: &str = r#"{"type":"object","title":"SPIN state after a sample: joint positions (rad, m), the belief (user first, then one per target), the operator twist the controller saw and the leaf weights","properties":{"t":{"type":"number"},"q":{"type":"array","items":{"type":"number"}},"belief":{"type":"array","items":{"type":"number"}},"twist":{"type":"array","items":{"type":"number"},"description":"the operator's twist [v; w] (m/s, rad/s, base frame) the mapping made of the sample"},"weights":{"type":"array","items":{"type":"number"},"description":"leaf weights: the operator's, then one per goal"}}}"#;

/// Whether an MCAP file's channels make it a SPIN session (else it is read as a bag).
pub(crate) fn is_spin_session(bag: &Bag) -> bool {
    bag.topics
        .iter()
        .any(|t| t.name == INPUT_TOPIC && t.encoding == "json")
}

/// A SPIN session written as MCAP: JSON channels [`INPUT_TOPIC`] and [`STATE_TOPIC`] with
/// JSON schemas (so Foxglove plots every field), the metadata as a [`METADATA_NAME`] record,
/// log times the sample times in ns. Chunks are zstd-compressed (the `mcap` default).
pub(crate) struct McapSink {
    writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    input: u16,
    state: Option<u16>,
    sequence: u32,
    buffer: String,
}

impl McapSink {
    pub fn create(
        file: std::fs::File,
        metadata: &BTreeMap<String, String>,
        state: bool,
    ) -> mcap::McapResult<McapSink> {
        let mut writer = mcap::WriteOptions::new()
            .profile("spin")
            .library(concat!("spin-io ", env!("CARGO_PKG_VERSION")))
            .create(std::io::BufWriter::new(file))?;
        let none = BTreeMap::new();
        let schema = writer.add_schema("spin.Input", "jsonschema", INPUT_SCHEMA.as_bytes())?;
        let input = writer.add_channel(schema, INPUT_TOPIC, "json", &none)?;
        let state = if state {
            let schema = writer.add_schema("spin.State", "jsonschema", STATE_SCHEMA.as_bytes())?;
            Some(writer.add_channel(schema, STATE_TOPIC, "json", &none)?)
        } else {
            None
        };
        let mut sink = McapSink {
            writer,
            input,
            state,
            sequence: 0,
            buffer: String::new(),
        };
        sink.metadata(metadata)?;
        Ok(sink)
    }

    /// A metadata record (several are merged on reading, the later winning).
    pub fn metadata(&mut self, metadata: &BTreeMap<String, String>) -> mcap::McapResult<()> {
        self.writer.write_metadata(&mcap::records::Metadata {
            name: METADATA_NAME.into(),
            metadata: metadata.clone(),
        })
    }

    /// One sample, and the state after it.
    pub fn push(
        &mut self,
        s: &super::Sample,
        state: Option<&super::StepState>,
    ) -> mcap::McapResult<()> {
        use std::fmt::Write as _;
        let time = (s.t.max(0.0) * 1e9).round() as u64;
        let header = |channel_id, sequence| mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: time,
            publish_time: time,
        };
        use super::write::{json_sample_fields, json_state_fields};
        let b = &mut self.buffer;
        b.clear();
        b.push('{');
        json_sample_fields(b, s);
        b.push('}');
        self.writer
            .write_to_known_channel(&header(self.input, self.sequence), b.as_bytes())?;
        if let (Some(channel), Some(st)) = (self.state, state) {
            b.clear();
            let _ = write!(b, "{{\"t\":{},", s.t);
            json_state_fields(b, st);
            b.push('}');
            self.writer
                .write_to_known_channel(&header(channel, self.sequence), b.as_bytes())?;
        }
        self.sequence += 1;
        Ok(())
    }

    /// Writes the summary and footer, and flushes the file.
    pub fn finish(mut self) -> std::io::Result<()> {
        use std::io::Write as _;
        self.writer.finish().map_err(std::io::Error::other)?;
        self.writer.into_inner().flush()
    }
}

/// A SPIN session's MCAP `bag` (read by [`read_ros_messages`], with its `metadata`) as an
/// input log: each [`INPUT_TOPIC`] message a sample, with the [`STATE_TOPIC`] message of the
/// same sequence number as its state, through the JSON Lines row reader (the same checks,
/// numbers bit for bit).
pub(crate) fn session_log(
    bag: &Bag,
    metadata: BTreeMap<String, String>,
    path: &Path,
    options: &super::ReadOptions,
) -> Result<(super::InputLog, Vec<super::Skipped>), LogError> {
    let find = |name: &str| bag.topics.iter().position(|t| t.name == name);
    let input = find(INPUT_TOPIC).expect("a SPIN session has its input channel");
    let state = find(STATE_TOPIC);
    let of = |topic: usize| -> Vec<&Message> {
        bag.messages.iter().filter(|m| m.topic == topic).collect()
    };
    let (inputs, states) = (of(input), state.map(of).unwrap_or_default());
    // The state follows the first samples (all, or up to where it stopped), each with its
    // sample's sequence number and time.
    if states.len() > inputs.len() {
        return Err(error(
            path,
            format!(
                "{} messages on {INPUT_TOPIC} but {} on {STATE_TOPIC}: a state follows a sample",
                inputs.len(),
                states.len()
            ),
        ));
    }
    let paired = |k: usize| {
        (states[k].sequence, states[k].log_time) == (inputs[k].sequence, inputs[k].log_time)
    };
    if let Some(k) = (0..states.len()).find(|&k| !paired(k)) {
        return Err(error(
            path,
            format!(
                "{STATE_TOPIC} message {} has not the sequence number and time of {INPUT_TOPIC} message {}: the state stops, it does not skip samples",
                k + 1,
                k + 1
            ),
        ));
    }
    let mut reader = super::read::Reader::new(path, options.clone());
    reader.set_metadata(metadata);
    for (k, m) in inputs.iter().enumerate() {
        let row = serde_json::from_slice::<serde_json::Value>(&m.data)
            .map_err(|e| format!("{INPUT_TOPIC}: not JSON: {e}"))
            .and_then(|mut v| {
                if let Some(st) = states.get(k) {
                    let st: serde_json::Value = serde_json::from_slice(&st.data)
                        .map_err(|e| format!("{STATE_TOPIC}: not JSON: {e}"))?;
                    for key in ["q", "belief", "twist", "weights"] {
                        let field = match st.get(key) {
                            Some(f) => f.clone(),
                            None if matches!(key, "twist" | "weights") => continue,
                            None => return Err(format!("{STATE_TOPIC}: no {key}")),
                        };
                        if let serde_json::Value::Object(o) = &mut v {
                            o.insert(key.into(), field);
                        }
                    }
                }
                super::read::json_row(&v)
            });
        reader
            .accept(k + 1, row)
            .map_err(|e| error(path, format!("message {}: {}", k + 1, e.message)))?;
    }
    reader.finish()
}

/// Reads an MCAP file: a SPIN session, else ROS 2 messages as a bag.
pub(crate) fn read(
    path: &Path,
    options: &super::ReadOptions,
) -> Result<(super::InputLog, Vec<super::Skipped>), LogError> {
    let bytes = spin_model::files::read_bounded(path, spin_model::files::LOG_LIMIT, "log")
        .map_err(|e| LogError::io(path, &e))?;
    let mut bag = Bag::default();
    let metadata = read_ros_messages(&bytes, path, &mut bag)?;
    if is_spin_session(&bag) {
        session_log(&bag, metadata, path, options)
    } else {
        super::rosbag::to_input_log(bag, path, options, "rosbag2 (mcap)")
    }
}
