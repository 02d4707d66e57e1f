//! Replays as a LeRobot dataset (codebase v3.0, the layout of `lerobot` 0.4's
//! `LeRobotDataset`): one episode per replay, frames at a fixed rate.
//!
//! ```text
//! DIR/meta/info.json                                 fps, features (dtype, shape, names), totals
//! DIR/meta/stats.json                                per feature: min, max, mean, std, count
//! DIR/meta/tasks.parquet                             the task strings (a pandas index) → task_index
//! DIR/meta/episodes/chunk-000/file-000.parquet       one row per episode
//! DIR/data/chunk-000/file-000.parquet                one row per frame
//! ```
//!
//! Frames and what each holds: [`crate::dataset`]. Features, all `float32` vectors but the
//! buttons:
//!
//! - `observation.state`: q, q̇, the tool position and quaternion `(x, y, z, w)`;
//! - `action`: the joint position target (q at the next frame);
//! - `observation.operator`: the twist the controller saw; `observation.device`: the raw
//!   device sample and `observation.buttons` (its bit field, int64);
//! - `observation.belief` (`user` when the method models the operator, then one per
//!   target) and `observation.weights` (the
//!   operator leaf's, then one per goal), SPIN's arbitration;
//! - `timestamp` (`frame_index / fps`), `frame_index`, `episode_index`, `index`, `task_index`.
//!
//! The dataset is written to `DIR.partial` and renamed when whole.

use crate::dataset::{self, row, Episode, Frames};
use arrow_array::{
    ArrayRef, FixedSizeListArray, Float32Array, Int64Array, RecordBatch, StringArray,
};
use arrow_schema::{DataType, Field, Schema};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// One row of `meta/episodes`: the episode, its task, its frame count and its `index` range
/// (the end exclusive).
struct EpisodeRow {
    episode: i64,
    task: String,
    length: i64,
    from: i64,
    to: i64,
}

/// A float32 vector feature's values, frame by frame.
struct Vector {
    name: &'static str,
    names: Vec<String>,
    values: Vec<f32>,
}

/// Writes `episodes` as a LeRobot dataset in `dir` at `fps` frames a second.
pub fn write(dir: &Path, episodes: &[Episode], fps: f64, robot_type: &str) -> Result<(), String> {
    dataset::check(episodes, fps)?;
    dataset::write_whole(dir, |partial| {
        write_into(partial, episodes, fps, robot_type)
    })
}

/// Writes the dataset into the new folder `partial`.
fn write_into(
    partial: &Path,
    episodes: &[Episode],
    fps: f64,
    robot_type: &str,
) -> Result<(), String> {
    let first = &episodes[0];
    let io = |p: &Path, e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    for sub in ["data/chunk-000", "meta/episodes/chunk-000"] {
        let d = partial.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| io(&d, &e))?;
    }

    let mut tasks: Vec<String> = Vec::new();
    let (mut state, mut action, mut operator, mut device, mut belief, mut weights) = (
        vector("observation.state", state_names(&first.joints)),
        vector("action", first.joints.clone()),
        vector(
            "observation.operator",
            ["vx", "vy", "vz", "wx", "wy", "wz"]
                .map(String::from)
                .to_vec(),
        ),
        vector(
            "observation.device",
            spin_io::log::AXES.map(String::from).to_vec(),
        ),
        vector("observation.belief", first.belief_names()),
        vector(
            "observation.weights",
            std::iter::once("operator".to_string())
                .chain(first.targets.clone())
                .collect(),
        ),
    );
    let (mut buttons, mut timestamp, mut frame_index, mut episode_index, mut index, mut task_index) = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    let mut episode_rows = Vec::new();
    let dof = first.joints.len();
    for (e, episode) in episodes.iter().enumerate() {
        let frames = Frames::of(episode, fps)?;
        let task = match tasks.iter().position(|t| t == &episode.task) {
            Some(k) => k,
            None => {
                tasks.push(episode.task.clone());
                tasks.len() - 1
            }
        };
        let from = index.len() as i64;
        fn f32s(v: &[f64]) -> impl Iterator<Item = f32> + '_ {
            v.iter().map(|&x| x as f32)
        }
        for f in 0..frames.len {
            for (part, width) in [
                (&frames.q, dof),
                (&frames.qd, dof),
                (&frames.tool_position, 3),
                (&frames.tool_orientation, 4),
            ] {
                state.values.extend(f32s(row(part, width, f)));
            }
        }
        action.values.extend(f32s(&frames.action));
        operator.values.extend(f32s(&frames.operator));
        device.values.extend(f32s(&frames.device));
        belief.values.extend(f32s(&frames.belief));
        weights.values.extend(f32s(&frames.weights));
        buttons.extend(&frames.buttons);
        for f in 0..frames.len {
            timestamp.push((f as f64 / fps) as f32);
            frame_index.push(f as i64);
            episode_index.push(e as i64);
            index.push(index.len() as i64);
            task_index.push(task as i64);
        }
        episode_rows.push(EpisodeRow {
            episode: e as i64,
            task: episode.task.clone(),
            length: frames.len as i64,
            from,
            to: index.len() as i64,
        });
    }

    let vectors = [&state, &action, &operator, &device, &belief, &weights];
    let mut fields = Vec::new();
    let mut columns: Vec<ArrayRef> = Vec::new();
    for v in vectors {
        let (field, column) = fixed_list(v);
        fields.push(field);
        columns.push(column);
    }
    fields.push(Field::new("observation.buttons", DataType::Int64, false));
    columns.push(Arc::new(Int64Array::from(buttons.clone())));
    fields.push(Field::new("timestamp", DataType::Float32, false));
    columns.push(Arc::new(Float32Array::from(timestamp.clone())));
    for (name, values) in [
        ("frame_index", &frame_index),
        ("episode_index", &episode_index),
        ("index", &index),
        ("task_index", &task_index),
    ] {
        fields.push(Field::new(name, DataType::Int64, false));
        columns.push(Arc::new(Int64Array::from(values.clone())));
    }
    let data = partial.join("data/chunk-000/file-000.parquet");
    write_parquet(&data, Schema::new(fields), columns)?;

    let e_rows = &episode_rows;
    let tasks_list = {
        let mut b =
            arrow_array::builder::ListBuilder::new(arrow_array::builder::StringBuilder::new());
        for r in e_rows {
            b.values().append_value(&r.task);
            b.append(true);
        }
        b.finish()
    };
    let ints = |f: &dyn Fn(&EpisodeRow) -> i64| -> ArrayRef {
        Arc::new(Int64Array::from(e_rows.iter().map(f).collect::<Vec<_>>()))
    };
    // One data file and one episodes file (chunk 0, file 0) hold everything.
    let zero = |_: &EpisodeRow| 0;
    let episode_columns: Vec<(&str, ArrayRef)> = vec![
        ("episode_index", ints(&|r| r.episode)),
        ("tasks", Arc::new(tasks_list)),
        ("length", ints(&|r| r.length)),
        ("data/chunk_index", ints(&zero)),
        ("data/file_index", ints(&zero)),
        ("dataset_from_index", ints(&|r| r.from)),
        ("dataset_to_index", ints(&|r| r.to)),
        ("meta/episodes/chunk_index", ints(&zero)),
        ("meta/episodes/file_index", ints(&zero)),
    ];
    let schema = Schema::new(
        episode_columns
            .iter()
            .map(|(n, c)| Field::new(*n, c.data_type().clone(), false))
            .collect::<Vec<_>>(),
    );
    let episodes_file = partial.join("meta/episodes/chunk-000/file-000.parquet");
    write_parquet(
        &episodes_file,
        schema,
        episode_columns.into_iter().map(|(_, c)| c).collect(),
    )?;

    // tasks.parquet as pandas writes a frame indexed by the task text: LeRobot reads it with
    // pandas and looks tasks up by that index.
    let pandas = json!({
        "index_columns": ["__index_level_0__"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": null, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
        ],
        "creator": {"library": "spin-sa", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.3"
    });
    let schema = Schema::new(vec![
        Field::new("task_index", DataType::Int64, false),
        Field::new("__index_level_0__", DataType::Utf8, false),
    ])
    .with_metadata([("pandas".to_string(), pandas.to_string())].into());
    write_parquet(
        &partial.join("meta/tasks.parquet"),
        schema,
        vec![
            Arc::new(Int64Array::from(
                (0..tasks.len() as i64).collect::<Vec<_>>(),
            )),
            Arc::new(StringArray::from(tasks.clone())),
        ],
    )?;

    let mut features = serde_json::Map::new();
    for v in vectors {
        features.insert(
            v.name.into(),
            json!({"dtype": "float32", "shape": [v.names.len()], "names": v.names}),
        );
    }
    features.insert(
        "observation.buttons".into(),
        json!({"dtype": "int64", "shape": [1], "names": null}),
    );
    features.insert(
        "timestamp".into(),
        json!({"dtype": "float32", "shape": [1], "names": null}),
    );
    for name in ["frame_index", "episode_index", "index", "task_index"] {
        features.insert(
            name.into(),
            json!({"dtype": "int64", "shape": [1], "names": null}),
        );
    }
    let info = json!({
        "codebase_version": "v3.0",
        "robot_type": robot_type,
        "total_episodes": episodes.len(),
        "total_frames": index.len(),
        "total_tasks": tasks.len(),
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": format!("0:{}", episodes.len())},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": null,
        "features": features,
    });
    write_json(&partial.join("meta/info.json"), &info)?;

    let mut stats = serde_json::Map::new();
    for v in vectors {
        stats.insert(v.name.into(), stat(&v.values, v.names.len()));
    }
    let as_f32 = |v: &[i64]| v.iter().map(|&x| x as f32).collect::<Vec<_>>();
    stats.insert("observation.buttons".into(), stat(&as_f32(&buttons), 1));
    stats.insert("timestamp".into(), stat(&timestamp, 1));
    for (name, v) in [
        ("frame_index", &frame_index),
        ("episode_index", &episode_index),
        ("index", &index),
        ("task_index", &task_index),
    ] {
        stats.insert(name.into(), stat(&as_f32(v), 1));
    }
    write_json(&partial.join("meta/stats.json"), &Value::Object(stats))
}

fn vector(name: &'static str, names: Vec<String>) -> Vector {
    Vector {
        name,
        names,
        values: Vec::new(),
    }
}

fn state_names(joints: &[String]) -> Vec<String> {
    joints
        .iter()
        .map(|j| format!("q.{j}"))
        .chain(joints.iter().map(|j| format!("qd.{j}")))
        .chain(
            [
                "tool.x", "tool.y", "tool.z", "tool.qx", "tool.qy", "tool.qz", "tool.qw",
            ]
            .map(String::from),
        )
        .collect()
}

/// A `fixed_size_list<float32>[n]` column, as the Hugging Face `datasets` `Sequence(length=n)`
/// LeRobot declares for a vector feature.
fn fixed_list(v: &Vector) -> (Field, ArrayRef) {
    let item = Arc::new(Field::new("item", DataType::Float32, true));
    let n = v.names.len() as i32;
    let values = Arc::new(Float32Array::from(v.values.clone()));
    let array = FixedSizeListArray::new(item.clone(), n, values, None);
    (
        Field::new(v.name, DataType::FixedSizeList(item, n), false),
        Arc::new(array),
    )
}

fn write_parquet(path: &Path, schema: Schema, columns: Vec<ArrayRef>) -> Result<(), String> {
    use parquet::arrow::ArrowWriter;
    use parquet::basic::Compression;
    use parquet::file::properties::WriterProperties;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let schema = Arc::new(schema);
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| err(&e))?;
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let mut w = ArrowWriter::try_new(file, schema, Some(props)).map_err(|e| err(&e))?;
    w.write(&batch).map_err(|e| err(&e))?;
    w.close().map_err(|e| err(&e))?;
    Ok(())
}

fn write_json(path: &Path, value: &Value) -> Result<(), String> {
    let text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    std::fs::write(path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))
}

/// LeRobot's statistics of a feature of `width` values a frame: per value min, max, mean,
/// std (population), and the frame count.
fn stat(values: &[f32], width: usize) -> Value {
    let n = values.len() / width.max(1);
    let column = |k: usize| values.iter().skip(k).step_by(width).map(|&v| f64::from(v));
    let mut out: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for k in 0..width {
        let (min, max) = column(k).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let mean = column(k).sum::<f64>() / n as f64;
        let var = column(k).map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
        out.entry("min").or_default().push(min);
        out.entry("max").or_default().push(max);
        out.entry("mean").or_default().push(mean);
        out.entry("std").or_default().push(var.sqrt());
    }
    let mut v = serde_json::to_value(out).expect("numbers serialise");
    v["count"] = json!([n]);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_are_per_value_over_the_frames() {
        let s = stat(&[1.0, 10.0, 3.0, 30.0], 2);
        assert_eq!(s["min"], json!([1.0, 10.0]));
        assert_eq!(s["max"], json!([3.0, 30.0]));
        assert_eq!(s["mean"], json!([2.0, 20.0]));
        assert_eq!(s["std"], json!([1.0, 10.0]));
        assert_eq!(s["count"], json!([2]));
    }
}
