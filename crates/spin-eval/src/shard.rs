//! Sharded evaluation: shard `i` of `n` runs the episodes whose place in the plan's global
//! order ([`crate::plan::Plan::episodes`]) is `i − 1` modulo `n` — the same keys and seeds as
//! the whole run, so each row is the row the whole run gives — and leaves its rows (a
//! finished [`crate::journal`]) and a manifest in its folder; [`merge`] checks that the
//! shards are of one grid and together hold every episode once, and gives the rows in the
//! order a one-machine run writes them, so the merged `results.csv`, `summary.md` and figures
//! are the one-machine run's, byte for byte.
//!
//! Round-robin rather than contiguous blocks: neighbouring episodes of the global order are
//! the same scene and method, so blocks would hand one shard all the slow episodes.

use crate::eval::{self, Row};
use crate::journal::Journal;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// The manifest's name in a shard's folder.
pub const MANIFEST: &str = "shard.json";
/// The rows' name in a shard's folder (a finished journal).
pub const ROWS: &str = "shard.journal";
/// The manifest format's tag.
const FORMAT: &str = "spin-sa eval shard 1";

/// The identity a shard's journal carries: the grid's fingerprint and the shard, so a shard's
/// journal is resumed by that shard only.
pub fn journal_identity(fingerprint: &str, shard: Shard) -> String {
    format!("{fingerprint}.{}of{}", shard.index, shard.count)
}

/// Which part of a grid a run takes: `index` of `count`, from 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// From 1 to `count`.
    pub index: u64,
    /// How many shards the grid is cut into.
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `I/N` with 1 ≤ I ≤ N (as `$((SLURM_ARRAY_TASK_ID+1))/$SLURM_ARRAY_TASK_COUNT` gives).
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("'{s}': a shard is I/N with 1 ≤ I ≤ N, e.g. 2/8");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u64 = i.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether the episode at `position` of the global order is this shard's.
    pub fn takes(&self, position: usize) -> bool {
        position as u64 % self.count == self.index - 1
    }
}

/// What a finished shard says about itself and its grid.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: String,
    /// The grid's fingerprint (its journal's first line names it too).
    pub fingerprint: String,
    /// This shard's index, from 1.
    pub index: u64,
    /// The shard count.
    pub count: u64,
    /// Episodes in this shard.
    pub episodes: u64,
    /// Episodes in the whole grid.
    pub total: u64,
    /// The grid's setting labels, in order (rows are written setting by setting).
    pub settings: Vec<String>,
    /// Each scene's name and targets, for the belief figure.
    pub scenes: crate::report::SceneTargets,
}

impl Manifest {
    /// The manifest of `shard` of a grid.
    pub fn new(
        shard: Shard,
        fingerprint: &str,
        episodes: u64,
        plan: &crate::plan::Plan,
    ) -> Manifest {
        Manifest {
            format: FORMAT.into(),
            fingerprint: fingerprint.into(),
            index: shard.index,
            count: shard.count,
            episodes,
            total: plan.total,
            settings: plan.settings.iter().map(|s| s.label.clone()).collect(),
            scenes: crate::report::SceneTargets::of(&plan.scenes),
        }
    }

    /// Writes it as `dir/shard.json`, whole or not at all.
    pub fn write(&self, dir: &Path) -> Result<(), String> {
        let path = dir.join(MANIFEST);
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())? + "\n";
        spin_model::files::write_atomic(&path, text.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    fn read(dir: &Path) -> Result<Manifest, String> {
        let path = dir.join(MANIFEST);
        let text =
            spin_model::files::read_text(&path, 1 << 26, "a shard manifest").map_err(|e| {
                format!(
                    "{}: {e} (a finished `spin-sa eval --shard I/N` leaves it; is the shard done?)",
                    path.display()
                )
            })?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| {
            format!(
                "{}: line {}, column {}: {e}",
                path.display(),
                e.line(),
                e.column()
            )
        })?;
        if m.format != FORMAT {
            return Err(format!(
                "{}: format '{}', this build reads '{FORMAT}'",
                path.display(),
                m.format
            ));
        }
        Ok(m)
    }
}

/// Shards merged: every row of the grid in the one-machine run's order, and the grid's
/// manifest (the first shard's).
pub struct Merged {
    /// The rows, setting by setting, each sorted by [`eval::sort_rows`].
    pub rows: Vec<Row>,
    /// The first shard's manifest.
    pub manifest: Manifest,
}

/// Merges the shards in `dirs`: all of one grid (fingerprint, count, settings), each index
/// from 1 to the count once, each with its own number of rows, no episode twice — else an
/// error naming the folder and what is wrong.
pub fn merge(dirs: &[PathBuf]) -> Result<Merged, String> {
    let first_dir = dirs.first().ok_or("no shard folders given")?;
    let mut manifest: Option<Manifest> = None;
    let mut seen_index = HashSet::new();
    let mut seen_key = HashSet::new();
    let mut rows = Vec::new();
    for dir in dirs {
        let m = Manifest::read(dir)?;
        if let Some(first) = &manifest {
            let field = if m.fingerprint != first.fingerprint {
                Some("grid fingerprint (options, parameter file, scenes or build)")
            } else if m.count != first.count {
                Some("shard count")
            } else if (m.total, &m.settings, &m.scenes)
                != (first.total, &first.settings, &first.scenes)
            {
                Some("grid")
            } else {
                None
            };
            if let Some(field) = field {
                return Err(format!(
                    "{}: another {field} than {}'s: shards of one evaluation only",
                    dir.display(),
                    first_dir.display()
                ));
            }
        }
        if !seen_index.insert(m.index) {
            return Err(format!(
                "{}: shard {}/{} is given twice",
                dir.display(),
                m.index,
                m.count
            ));
        }
        let path = dir.join(ROWS);
        let (fingerprint, shard_rows) = Journal::read(&path).map_err(|e| e.to_string())?;
        let want = journal_identity(
            &m.fingerprint,
            Shard {
                index: m.index,
                count: m.count,
            },
        );
        if fingerprint != want {
            return Err(format!(
                "{}: its rows are of {fingerprint}, its manifest says {want}",
                path.display()
            ));
        }
        if shard_rows.len() as u64 != m.episodes {
            return Err(format!(
                "{}: {} rows, the shard has {} episodes",
                path.display(),
                shard_rows.len(),
                m.episodes
            ));
        }
        for r in &shard_rows {
            if !seen_key.insert(r.key()) {
                return Err(format!(
                    "{}: episode {:?} is in another shard too",
                    path.display(),
                    r.key()
                ));
            }
        }
        rows.extend(shard_rows);
        manifest.get_or_insert(m);
    }
    let manifest = manifest.expect("at least one shard was read");
    let missing: Vec<String> = (1..=manifest.count)
        .filter(|i| !seen_index.contains(i))
        .map(|i| format!("{i}/{}", manifest.count))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "shard{} {} missing (each of the {} shards' folders is needed)",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", "),
            manifest.count
        ));
    }
    if rows.len() as u64 != manifest.total {
        return Err(format!(
            "the shards hold {} episodes, the grid has {}",
            rows.len(),
            manifest.total
        ));
    }
    Ok(Merged {
        rows: in_output_order(rows, &manifest.settings),
        manifest,
    })
}

/// `rows` in the order every output lists them: setting by setting, in `settings`' order,
/// each sorted by [`eval::sort_rows`].
pub fn in_output_order(mut rows: Vec<Row>, settings: &[String]) -> Vec<Row> {
    let mut ordered = Vec::with_capacity(rows.len());
    for setting in settings {
        let (mut mine, others): (Vec<Row>, Vec<Row>) =
            rows.into_iter().partition(|r| r.setting == *setting);
        eval::sort_rows(&mut mine);
        ordered.extend(mine);
        rows = others;
    }
    ordered.extend(rows);
    ordered
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_take_every_nth_episode() {
        let s: Shard = "2/3".parse().unwrap();
        assert_eq!(s, Shard { index: 2, count: 3 });
        let taken: Vec<usize> = (0..9).filter(|&p| s.takes(p)).collect();
        assert_eq!(taken, [1, 4, 7]);
        for bad in ["0/3", "4/3", "3", "a/b", "1/0", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("I/N"), "{bad}: {e}");
        }
        // Every position is taken by exactly one shard.
        let shards: Vec<Shard> = (1..=4).map(|i| Shard { index: i, count: 4 }).collect();
        for p in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.takes(p)).count(), 1);
        }
    }
}
