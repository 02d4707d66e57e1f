//! Reading and writing files safely.
//!
//! **Reading** an input file whole: only a **regular file** is read (a FIFO, a device such as
//! `/dev/zero`, a socket or a directory would block or never end), and no more than a limit
//! that fits its kind, with an error naming the file beyond it. Every file SPIN reads — URDF,
//! robot and scene files, meshes, parameter files, input logs, mapping presets — goes through
//! [`read_bounded`] (or [`read_text`]).
//!
//! **Writing** an output whole or not at all ([`write_atomic`], [`write_atomic_with`]): into a
//! temporary file of a fresh name in the same folder, created exclusively (`O_EXCL`: it never
//! opens an existing file or follows a link planted at its name), then renamed over the final
//! name — which replaces a link there instead of writing through it.

use std::io::Read;
use std::path::Path;

/// The FNV-1a 64-bit offset basis: [`fnv1a`]'s state before any byte.
pub const FNV1A_START: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a 64-bit (Fowler, Noll, Vo): `h ← (h ⊕ b) · (2⁴⁰ + 2⁸ + 0xb3)` for each byte `b` of
/// `bytes`, from the state `h` ([`FNV1A_START`] for a fresh hash). Stable across platforms and
/// releases, and `const`, so a build can hash its own sources: the identity of parameter
/// files and scenes in every output, and the key of the sphere-fit cache.
pub const fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
        i += 1;
    }
    h
}

/// The largest URDF, robot, scene, parameter or presets file read (bytes): text written by
/// people or tools, far below this.
pub const TEXT_LIMIT: u64 = 64 << 20;
/// The largest mesh file read (bytes).
pub const MESH_LIMIT: u64 = 512 << 20;
/// The largest input log read (bytes): a ten-hour session at 100 Hz is about 400 MB.
pub const LOG_LIMIT: u64 = 2 << 30;

/// The bytes of the regular file at `path`, at most `limit` of them; `what` names the kind of
/// file in the errors ("scene file", "mesh", …). The errors are the operating system's, or
/// `InvalidInput` for a file that is not regular or too big; the caller names the path.
pub fn read_bounded(path: &Path, limit: u64, what: &str) -> std::io::Result<Vec<u8>> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let regular = |m: &std::fs::Metadata| {
        if m.is_file() {
            Ok(())
        } else {
            let kind = if m.is_dir() {
                "a directory"
            } else {
                "not a regular file (a FIFO, device or socket)"
            };
            Err(invalid(format!("{kind}; a {what} must be a regular file")))
        }
    };
    let too_big = |len: u64| {
        invalid(format!(
            "{len} bytes; a {what} may be at most {limit} bytes"
        ))
    };
    // Checked before opening: opening a FIFO blocks until a writer comes.
    let meta = std::fs::metadata(path)?;
    regular(&meta)?;
    if meta.len() > limit {
        return Err(too_big(meta.len()));
    }
    let file = std::fs::File::open(path)?;
    // The file opened may not be the one checked (a swap in between): check it again.
    regular(&file.metadata()?)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_bounded`] as UTF-8 text; invalid UTF-8 is an `InvalidData` error with the byte
/// where it starts.
pub fn read_text(path: &Path, limit: u64, what: &str) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, limit, what)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// A temporary name beside `path` no other writer uses, with the same extension (writers
/// such as an image encoder choose the format by it): `.NAME.PID.N.partial.EXT`.
fn temporary_beside(path: &Path) -> std::path::PathBuf {
    static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy());
    let ext = path
        .extension()
        .map_or(String::new(), |e| format!(".{}", e.to_string_lossy()));
    path.with_file_name(format!(".{name}.{}.{n}.partial{ext}", std::process::id()))
}

/// The process id in a temporary name of [`temporary_beside`]'s form exactly,
/// `.NAME.PID.N.partial.EXT` with NAME's own extension EXT (or `.NAME.PID.N.partial` for a
/// NAME without one), PID and N decimal digits, PID not 0.
fn temporary_writer(file_name: &str) -> Option<u32> {
    let digits = |f: &str| !f.is_empty() && f.bytes().all(|b| b.is_ascii_digit());
    let body = file_name.strip_prefix('.')?;
    let at = body.rfind(".partial")?;
    let (stem, ext) = (&body[..at], &body[at + ".partial".len()..]);
    let mut fields = stem.rsplitn(3, '.');
    let (n, pid, name) = (fields.next()?, fields.next()?, fields.next()?);
    let own_ext = Path::new(name)
        .extension()
        .map_or(String::new(), |e| format!(".{}", e.to_string_lossy()));
    if name.is_empty() || !digits(n) || !digits(pid) || ext != own_ext {
        return None;
    }
    pid.parse().ok().filter(|&pid| pid != 0)
}

/// How deep below a locked folder [`remove_stale_temporaries`] looks: the folders a run
/// writes (a study participant's conditions), not a whole tree an output was pointed at.
const TEMPORARIES_DEPTH: usize = 2;

/// Removes, in `dir` and the folders up to [`TEMPORARIES_DEPTH`] below it, the temporaries
/// of [`write_atomic_with`] whose writer is gone (a run killed while writing leaves one: a
/// hidden `.NAME.PID.N.partial.EXT` file). A writer that runs keeps its temporary; other
/// files are never touched; links are not followed. Best effort: a folder that cannot be
/// read or a file that cannot be removed is left as it is. `depth`: how far `dir` is below the
/// locked folder.
fn remove_stale_temporaries(dir: &Path, depth: usize) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        if kind.is_dir() {
            if depth < TEMPORARIES_DEPTH {
                remove_stale_temporaries(&entry.path(), depth + 1);
            }
        } else if let Some(pid) = entry.file_name().to_str().and_then(temporary_writer) {
            if !holder_runs(&pid.to_string()) {
                let _ = remove_if_present(&entry.path());
            }
        }
    }
}

/// Makes `dir` (and its parents) and checks that a file can be created in it — before any
/// work whose results it is to hold (a read-only folder found after an hour of simulation
/// lost the hour).
pub fn prepare_output_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let probe = temporary_beside(&dir.join("probe"));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)?;
    std::fs::remove_file(&probe)
}

/// Removes the file (or link) at `path` if there is one.
pub fn remove_if_present(path: &Path) -> std::io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// A folder one run writes: the lock file `.spin.lock` in it, created exclusively, holding the
/// process id, removed when the lock is dropped. A second run into the same folder is refused
/// instead of tearing the first one's files; a lock whose process is gone (a run killed before
/// it could remove it) is taken over, and the temporaries a killed writer left in the folder
/// are removed (`remove_stale_temporaries`), so a resumed run leaves what a whole one does.
pub struct FolderLock {
    path: std::path::PathBuf,
}

/// Whether the process of a lock file's text runs (Linux: `/proc/PID`; elsewhere it is taken
/// to run).
fn holder_runs(text: &str) -> bool {
    match text.trim().parse::<u32>() {
        Ok(pid) if cfg!(target_os = "linux") => Path::new(&format!("/proc/{pid}")).exists(),
        Ok(_) => true,
        Err(_) => false,
    }
}

impl FolderLock {
    /// Takes the lock of `dir` (which must exist).
    pub fn take(dir: &Path) -> std::io::Result<FolderLock> {
        use std::io::Write;
        let path = dir.join(".spin.lock");
        if path.exists() && !holder_runs(&std::fs::read_to_string(&path).unwrap_or_default()) {
            remove_if_present(&path)?;
        }
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    std::io::Error::new(
                        e.kind(),
                        format!(
                            "another run is writing this folder (process {}); if none is, \
                             remove {}",
                            holder.trim(),
                            path.display()
                        ),
                    )
                } else {
                    e
                }
            })?;
        writeln!(f, "{}", std::process::id())?;
        let lock = FolderLock { path };
        remove_stale_temporaries(dir, 0);
        Ok(lock)
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Writes `path` whole or not at all: `fill` writes the file at the temporary path it is given
/// (created empty and exclusively beforehand), which is then renamed to `path`. On an error the
/// temporary file is removed and `path` is left as it was.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&Path) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = temporary_beside(path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)?;
    let done = fill(&tmp).and_then(|()| std::fs::rename(&tmp, path));
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Writes `bytes` to `path` whole or not at all ([`write_atomic_with`]), synced to disk before
/// the rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    write_atomic_with(path, |tmp| {
        let mut f = std::fs::OpenOptions::new().write(true).open(tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_fifos_directories_and_big_files_are_refused_with_the_path() {
        let e = read_bounded(Path::new("/dev/zero"), TEXT_LIMIT, "scene file").unwrap_err();
        let e = e.to_string();
        assert!(
            e.contains("not a regular file") && e.contains("scene file"),
            "{e}"
        );
        let dir = std::env::temp_dir().join(format!("spin-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = read_bounded(&dir, TEXT_LIMIT, "log")
            .unwrap_err()
            .to_string();
        assert!(e.contains("a directory"), "{e}");
        let fifo = dir.join("fifo");
        let _ = std::fs::remove_file(&fifo);
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            // Would block forever if opened.
            let e = read_bounded(&fifo, TEXT_LIMIT, "mesh")
                .unwrap_err()
                .to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        let big = dir.join("big.toml");
        std::fs::write(&big, vec![b'#'; 2000]).unwrap();
        let e = read_bounded(&big, 1000, "scene file")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("2000 bytes") && e.contains("at most 1000"),
            "{e}"
        );
        assert_eq!(read_bounded(&big, 2000, "scene file").unwrap().len(), 2000);
        std::fs::write(&big, [b'a', 0xff, b'b']).unwrap();
        assert!(read_text(&big, 100, "scene file")
            .unwrap_err()
            .to_string()
            .contains("not UTF-8 text (byte 1)"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn atomic_writes_replace_a_planted_link_instead_of_writing_through_it() {
        let dir = std::env::temp_dir().join(format!("spin-files-w-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let victim = dir.join("victim.txt");
        std::fs::write(&victim, "precious").unwrap();
        let out = dir.join("results.csv");
        std::os::unix::fs::symlink(&victim, &out).unwrap();
        // The names the old code wrote through, planted as links too.
        std::os::unix::fs::symlink(&victim, dir.join("results.csv.partial")).unwrap();
        write_atomic(&out, b"rows").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "rows");
        assert!(!std::fs::symlink_metadata(&out).unwrap().is_symlink());
        // A failing writer leaves the old file and no temporary behind.
        let failed = write_atomic_with(&out, |_| Err(std::io::Error::other("disk full")));
        assert!(failed.is_err());
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "rows");
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".partial"))
            .map(|e| e.file_name())
            .collect();
        assert_eq!(left, vec![std::ffi::OsString::from("results.csv.partial")]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    #[cfg(target_os = "linux")] // Elsewhere a writer is taken to run.
    fn taking_a_lock_removes_the_temporaries_of_writers_that_are_gone_and_only_those() {
        let dir = std::env::temp_dir().join(format!("spin-files-t-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("condition")).unwrap();
        // A process id no process has (above Linux's largest, 2^22).
        let gone = 4_194_304 + 17;
        let stale = [
            dir.join(format!(".trial-01.json.{gone}.0.partial.json")),
            dir.join(format!("condition/.log.csv.{gone}.3.partial.csv")),
            dir.join(format!("condition/.study.{gone}.12.partial")),
            dir.join(format!("condition/a/.log.csv.{gone}.4.partial.csv")),
        ];
        // This process's own temporary; names that only look alike; the user's files.
        let kept = [
            temporary_beside(&dir.join("live.json")),
            dir.join(format!("trial-01.json.{gone}.0.partial.json")),
            dir.join(format!(".{gone}.0.partial.json")),
            dir.join(format!(".notes.txt.{gone}.x.partial")),
            // Not NAME's extension after `.partial`, or not digits, or process 0.
            dir.join(format!(".notes.md.{gone}.1.partial")),
            dir.join(format!(".x.{gone}.8.partial-old")),
            dir.join(format!(".notes.{gone}.12.partial.md")),
            dir.join(format!(".x.json.+{gone}.0.partial.json")),
            dir.join(".x.json.0.0.partial.json"),
            // Deeper than a run writes.
            dir.join(format!("condition/a/b/.log.csv.{gone}.3.partial.csv")),
            dir.join("results.csv.partial"),
            dir.join("condition/trial-01.json"),
        ];
        for f in stale.iter().chain(&kept) {
            std::fs::create_dir_all(f.parent().unwrap()).unwrap();
            std::fs::write(f, "x").unwrap();
        }
        let lock = FolderLock::take(&dir).unwrap();
        for f in &stale {
            assert!(!f.exists(), "{} stayed", f.display());
        }
        for f in &kept {
            assert!(f.exists(), "{} was removed", f.display());
        }
        drop(lock);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
