//! A cache of sphere fits on disk, so that loading a mesh robot does not fit its meshes again
//! (`scene check` of the bundled UR5e's shelf: 2.89 s without the cache, 0.08 s from it).
//!
//! A fit is a function of the mesh the link's collision elements make (its points and
//! triangles, in the link frame), the [`FitOptions`] and the code that fits. The key is the
//! FNV-1a hash ([`spin_model::files::fnv1a`]) of all three, the code being this crate's
//! `fit.rs` and `convert.rs` and the workspace's `Cargo.lock` (parry's voxelizer) as this build
//! compiled them: a changed mesh, option, fitting algorithm or dependency version is a miss.
//! (Not covered: a dependency patched or given other features without its version changing.)
//! Files are kept in one folder per version of that code, so older ones can be deleted whole.
//!
//! A hit is used only if its spheres enclose every vertex of the mesh — what every fit does
//! ([`crate::fit`]) — so neither a collision of keys nor a file this code did not write can
//! hand a link undersized collision spheres; anything else is fitted again and replaced.
//!
//! Where: the folder `SPIN_FIT_CACHE` names (relative to the working directory), else
//! `$XDG_CACHE_HOME/spin/fits`, else `$HOME/.cache/spin/fits`; `SPIN_FIT_CACHE=off` turns it
//! off (an empty value counts as unset). Within it, `CODE/KEY.fit` (both 16 hex digits): the
//! magic `SPINFIT1`, the key and the sphere count (`u64`), each sphere's `(x, y, z, r)`
//! (`f64`), all little-endian, then the FNV-1a of everything before it. It is written whole or
//! not at all ([`spin_model::files::write_atomic`]), so processes fitting at once do not see
//! each other's halves.
//!
//! The cache is best effort: a folder it cannot create or a file it cannot write only means
//! the next load fits again. It never fails a load.

use crate::fit::{fit, FitOptions};
use nalgebra::Vector3;
use spin_model::files::{self, fnv1a, FNV1A_START};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The hash of the code a fit depends on (once a process).
fn code() -> u64 {
    static CODE: OnceLock<u64> = OnceLock::new();
    *CODE.get_or_init(|| {
        [
            include_bytes!("fit.rs").as_slice(),
            include_bytes!("convert.rs"),
            include_bytes!("../../../Cargo.lock"),
        ]
        .iter()
        .fold(FNV1A_START, |h, bytes| fnv1a(h, bytes))
    })
}
/// The largest cache file read (bytes): a fit of 16 spheres is 544.
const FILE_LIMIT: u64 = 1 << 20;
const MAGIC: &[u8; 8] = b"SPINFIT1";
/// The environment variable naming the cache's folder (or `off`).
pub const ENV: &str = "SPIN_FIT_CACHE";

/// A fit cache in a folder, or none.
#[derive(Clone, Debug, PartialEq)]
pub struct FitCache {
    dir: Option<PathBuf>,
}

impl FitCache {
    /// The cache in `dir` (created when first written).
    pub fn at(dir: impl Into<PathBuf>) -> FitCache {
        FitCache {
            dir: Some(dir.into()),
        }
    }

    /// No cache: every fit is computed.
    pub fn off() -> FitCache {
        FitCache { dir: None }
    }

    /// The cache the environment names (see the module documentation).
    pub fn from_env() -> FitCache {
        let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
        match var(ENV) {
            Some(v) if v == "off" => FitCache::off(),
            Some(v) => FitCache::at(v),
            None => match (var("XDG_CACHE_HOME"), var("HOME")) {
                (Some(xdg), _) => FitCache::at(Path::new(&xdg).join("spin/fits")),
                (None, Some(home)) => FitCache::at(Path::new(&home).join(".cache/spin/fits")),
                (None, None) => FitCache::off(),
            },
        }
    }

    /// The process's cache: [`FitCache::from_env`], read once.
    pub fn global() -> &'static FitCache {
        static CACHE: OnceLock<FitCache> = OnceLock::new();
        CACHE.get_or_init(FitCache::from_env)
    }

    /// The spheres ([`crate::fit::Fit::spheres`]) of the fit of `points`/`triangles` with
    /// `options`: read from the cache, or fitted and stored.
    pub fn spheres(
        &self,
        points: &[Vector3<f64>],
        triangles: &[[u32; 3]],
        options: &FitOptions,
    ) -> Vec<(Vector3<f64>, f64)> {
        let Some(dir) = &self.dir else {
            return fit(points, triangles, options).spheres;
        };
        let key = key(points, triangles, options);
        let folder = dir.join(format!("{:016x}", code()));
        let path = folder.join(format!("{key:016x}.fit"));
        if let Some(spheres) = read(&path, key).filter(|s| encloses(s, points, triangles)) {
            return spheres;
        }
        let spheres = fit(points, triangles, options).spheres;
        let bytes = encode(key, &spheres);
        // A fit the cache would not take back is not written (it would be rewritten each load).
        if decode(&bytes, key).is_some_and(|s| encloses(&s, points, triangles))
            && std::fs::create_dir_all(&folder).is_ok()
        {
            let _ = files::write_atomic(&path, &bytes);
        }
        spheres
    }
}

/// The key of a fit: the code, the options and the mesh, hashed.
fn key(points: &[Vector3<f64>], triangles: &[[u32; 3]], options: &FitOptions) -> u64 {
    // Every field, by name: a new one is a compile error here, not a stale hit.
    let FitOptions {
        voxel,
        slack,
        max_spheres,
    } = *options;
    let mut h = fnv1a(code(), &[u8::from(voxel.is_some())]);
    h = fnv1a(h, &voxel.unwrap_or(0.0).to_bits().to_le_bytes());
    h = fnv1a(h, &slack.to_bits().to_le_bytes());
    h = fnv1a(h, &(max_spheres as u64).to_le_bytes());
    h = fnv1a(h, &(points.len() as u64).to_le_bytes());
    for p in points {
        for x in p.iter() {
            h = fnv1a(h, &x.to_bits().to_le_bytes());
        }
    }
    for t in triangles {
        for v in t {
            h = fnv1a(h, &v.to_le_bytes());
        }
    }
    h
}

fn encode(key: u64, spheres: &[(Vector3<f64>, f64)]) -> Vec<u8> {
    let mut out = Vec::with_capacity(32 + 32 * spheres.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&key.to_le_bytes());
    out.extend_from_slice(&(spheres.len() as u64).to_le_bytes());
    for (c, r) in spheres {
        for x in [c.x, c.y, c.z, *r] {
            out.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }
    let sum = fnv1a(FNV1A_START, &out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// Whether every vertex of the `triangles` is inside one of `spheres`, as every fit's are
/// (within 1 nm, for rounding); a point no triangle uses is not part of the surface fitted.
fn encloses(
    spheres: &[(Vector3<f64>, f64)],
    points: &[Vector3<f64>],
    triangles: &[[u32; 3]],
) -> bool {
    let mut used = vec![false; points.len()];
    for &v in triangles.iter().flatten() {
        if let Some(u) = used.get_mut(v as usize) {
            *u = true;
        }
    }
    points
        .iter()
        .zip(used)
        .filter(|(_, used)| *used)
        .all(|(p, _)| spheres.iter().any(|(c, r)| (p - c).norm() <= r + 1e-9))
}

/// The spheres stored at `path` under `key` ([`decode`]).
fn read(path: &Path, key: u64) -> Option<Vec<(Vector3<f64>, f64)>> {
    let bytes = files::read_bounded(path, FILE_LIMIT, "sphere-fit cache file").ok()?;
    decode(&bytes, key)
}

/// The spheres of a cache file's `bytes`, if it is whole, `key`'s, and every sphere finite
/// with a positive radius.
fn decode(bytes: &[u8], key: u64) -> Option<Vec<(Vector3<f64>, f64)>> {
    let word = |at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(bytes.get(at..at + 8)?.try_into().ok()?))
    };
    let body = &bytes[..bytes.len().checked_sub(8)?];
    if !body.starts_with(MAGIC) || word(8)? != key || fnv1a(FNV1A_START, body) != word(body.len())?
    {
        return None;
    }
    let n = usize::try_from(word(16)?).ok()?;
    if n.checked_mul(32).and_then(|b| b.checked_add(24)) != Some(body.len()) {
        return None;
    }
    (0..n)
        .map(|i| {
            let x = |k: usize| word(24 + 32 * i + 8 * k).map(f64::from_bits);
            let (c, r) = (Vector3::new(x(0)?, x(1)?, x(2)?), x(3)?);
            (c.iter().all(|v| v.is_finite()) && r.is_finite() && r > 0.0).then_some((c, r))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 × 2 × 1 cm box's surface, 12 triangles.
    fn a_box() -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let points = (0..8)
            .map(|i| {
                Vector3::new(
                    if i & 1 == 0 { -0.02 } else { 0.02 },
                    if i & 2 == 0 { -0.01 } else { 0.01 },
                    if i & 4 == 0 { -0.005 } else { 0.005 },
                )
            })
            .collect();
        let triangles = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        (points, triangles)
    }

    /// The box, the default options and a fresh fit's spheres (as bits).
    type Fixture = (Vec<Vector3<f64>>, Vec<[u32; 3]>, FitOptions, Vec<u64>);

    fn fixture() -> Fixture {
        let (points, triangles) = a_box();
        let options = FitOptions::default();
        let fresh = bits(&fit(&points, &triangles, &options).spheres);
        assert!(!fresh.is_empty());
        (points, triangles, options, fresh)
    }

    fn bits(spheres: &[(Vector3<f64>, f64)]) -> Vec<u64> {
        spheres
            .iter()
            .flat_map(|(c, r)| [c.x, c.y, c.z, *r].map(f64::to_bits))
            .collect()
    }

    /// The cache files of this build's code in the cache at `dir`.
    fn cache_files(dir: &Path) -> Vec<PathBuf> {
        let folder = dir.join(format!("{:016x}", code()));
        std::fs::read_dir(folder)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect()
    }

    fn only_file(dir: &Path) -> PathBuf {
        let files = cache_files(dir);
        assert_eq!(files.len(), 1, "{files:?}");
        files[0].clone()
    }

    fn temporary_folder(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("spin-fit-cache-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_hit_is_the_files_spheres_if_they_enclose_the_mesh_and_other_inputs_miss() {
        let (points, triangles, options, fresh) = fixture();
        let dir = temporary_folder("hit");
        let cache = FitCache::at(&dir);
        assert_eq!(bits(&cache.spheres(&points, &triangles, &options)), fresh);
        let file = only_file(&dir);
        let stored = std::fs::read(&file).unwrap();
        assert_eq!(bits(&cache.spheres(&points, &triangles, &options)), fresh);
        // What a hit returns is the file's: another whole file under the key that encloses
        // the mesh is read as is; one that does not is fitted again and replaced.
        let key = key(&points, &triangles, &options);
        assert_eq!(
            file.file_name().unwrap(),
            format!("{key:016x}.fit").as_str()
        );
        let enclosing = vec![(Vector3::zeros(), 0.1)];
        std::fs::write(&file, encode(key, &enclosing)).unwrap();
        let hit = cache.spheres(&points, &triangles, &options);
        assert_eq!(bits(&hit), bits(&enclosing));
        let undersized = vec![(Vector3::zeros(), 0.02)]; // the box's corners are 2.3 cm out
        std::fs::write(&file, encode(key, &undersized)).unwrap();
        assert_eq!(bits(&cache.spheres(&points, &triangles, &options)), fresh);
        assert_eq!(std::fs::read(&file).unwrap(), stored);
        // Other options (each field), other triangles, or a moved point, are other keys.
        for other in [
            FitOptions {
                slack: 0.002,
                ..options
            },
            FitOptions {
                voxel: Some(0.004),
                ..options
            },
            FitOptions {
                max_spheres: 2,
                ..options
            },
        ] {
            cache.spheres(&points, &triangles, &other);
        }
        let mut turned = triangles.clone();
        turned[0].rotate_left(1);
        cache.spheres(&points, &turned, &options);
        let mut moved = points.clone();
        moved[0].x -= 1e-9;
        cache.spheres(&moved, &triangles, &options);
        assert_eq!(cache_files(&dir).len(), 6);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_file_that_is_not_whole_or_not_its_keys_is_fitted_again_and_replaced() {
        let (points, triangles, options, fresh) = fixture();
        let dir = temporary_folder("bad");
        let cache = FitCache::at(&dir);
        cache.spheres(&points, &triangles, &options);
        let file = only_file(&dir);
        let good = std::fs::read(&file).unwrap();
        let mut flipped = good.clone();
        flipped[30] ^= 1; // a centre's bit: the checksum no longer matches
                          // Whole files (their checksums made to match) that are still not this key's fit.
        let resummed = |mut bytes: Vec<u8>| {
            let body = bytes.len() - 8;
            let sum = fnv1a(FNV1A_START, &bytes[..body]).to_le_bytes();
            bytes[body..].copy_from_slice(&sum);
            bytes
        };
        let mut negative = good.clone();
        negative[24 + 31] |= 0x80; // the first radius's sign bit
        let negative = resummed(negative);
        let mut other_key = good.clone();
        other_key[8] ^= 1;
        let other_key = resummed(other_key);
        let mut miscounted = good.clone();
        miscounted[16] += 1;
        let miscounted = resummed(miscounted);
        let mut not_a_number = good.clone();
        not_a_number[24 + 24..24 + 32].copy_from_slice(&f64::NAN.to_bits().to_le_bytes());
        let not_a_number = resummed(not_a_number);
        for bad in [
            Vec::new(),
            good[..good.len() - 1].to_vec(),
            good[..20].to_vec(),
            flipped,
            negative,
            other_key,
            miscounted,
            not_a_number,
            b"not a fit".to_vec(),
        ] {
            std::fs::write(&file, &bad).unwrap();
            assert_eq!(bits(&cache.spheres(&points, &triangles, &options)), fresh);
            assert_eq!(std::fs::read(&file).unwrap(), good, "replaced whole");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn off_or_an_unwritable_folder_still_fits() {
        let (points, triangles, options, fresh) = fixture();
        assert_eq!(
            bits(&FitCache::off().spheres(&points, &triangles, &options)),
            fresh
        );
        // A folder under a regular file cannot be created.
        let dir = temporary_folder("blocked");
        std::fs::create_dir_all(&dir).unwrap();
        let blocker = dir.join("file");
        std::fs::write(&blocker, b"").unwrap();
        let cache = FitCache::at(blocker.join("fits"));
        assert_eq!(bits(&cache.spheres(&points, &triangles, &options)), fresh);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
