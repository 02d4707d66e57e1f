//! Building a [`Robot`] from URDF (parsed by `urdf-rs`), with validation.
//!
//! Fixed joints are folded into their parent (their links become frames of the parent's
//! joint, their inertias are added to it); movable joints (`revolute`, `continuous`,
//! `prismatic`) become the dofs, ordered depth-first from the root with children in file
//! order. `floating`, `planar` and `spherical` joints are rejected with an error.

use crate::error::{Location, ModelError};
use crate::model::Robot;
use crate::spatial::Se3;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

mod elements;
#[cfg(test)]
mod tests;
mod tree;

impl Robot {
    /// Reads and validates a URDF file.
    ///
    /// Mesh files named by the URDF are not opened here: kinematics and dynamics need none.
    ///
    /// ```
    /// let robot = spin_model::Robot::from_urdf_file(concat!(
    ///     env!("CARGO_MANIFEST_DIR"), "/../../robots/panda.urdf"))?;
    /// assert_eq!(robot.dof(), 9);
    /// # Ok::<(), spin_model::ModelError>(())
    /// ```
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Robot, ModelError> {
        let path = path.as_ref();
        let text =
            crate::files::read_text(path, crate::files::TEXT_LIMIT, "URDF").map_err(|source| {
                ModelError::Io {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
        Self::from_urdf_str_at(&text, path)
    }

    /// Builds a robot from URDF text; errors name the file as `<string>`.
    pub fn from_urdf_str(text: &str) -> Result<Robot, ModelError> {
        Self::from_urdf_str_at(text, Path::new("<string>"))
    }

    /// Builds a robot from URDF text that was read from `path` (used in error messages).
    pub fn from_urdf_str_at(text: &str, path: &Path) -> Result<Robot, ModelError> {
        // The XML parser behind urdf-rs recurses per element: 30 000 nested elements overflowed
        // the stack (an abort no `catch_unwind` contains). A URDF nests four deep.
        let depth = xml_depth(text);
        if depth > MAX_XML_DEPTH {
            return Err(ModelError::Parse {
                path: path.to_path_buf(),
                message: format!(
                    "elements nested {depth} deep (at most {MAX_XML_DEPTH} are read): not a URDF"
                ),
            });
        }
        // urdf-rs reports missing required attributes and bad numbers; it must not panic on
        // any input, but it is a dependency: contain a panic as a parse error all the same.
        let parsed = std::panic::catch_unwind(|| urdf_rs::read_from_string(text));
        let urdf = match parsed {
            Ok(Ok(u)) => u,
            Ok(Err(e)) => {
                return Err(ModelError::Parse {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                })
            }
            Err(_) => {
                return Err(ModelError::Parse {
                    path: path.to_path_buf(),
                    message: "the URDF parser failed on this input".into(),
                })
            }
        };
        Builder {
            text,
            path: path.to_path_buf(),
        }
        .build(&urdf)
    }
}

/// A URDF's link tree, by the indices of its elements in the file.
struct Tree<'u> {
    link_by_name: HashMap<&'u str, usize>,
    joint_by_name: HashMap<&'u str, usize>,
    /// `parent_of[child link] = (joint, parent link)`.
    parent_of: Vec<Option<(usize, usize)>>,
    /// Each link's child joints, in file order.
    children: Vec<Vec<usize>>,
    root: usize,
}

struct Builder<'a> {
    text: &'a str,
    path: PathBuf,
}

impl Builder<'_> {
    fn err(&self, tag: &str, name: &str, detail: &str, reason: impl Into<String>) -> ModelError {
        self.err_at(tag, name, 0, detail, reason)
    }

    /// As [`Self::err`], locating the `nth` (0-based) element of that tag and name.
    fn err_at(
        &self,
        tag: &str,
        name: &str,
        nth: usize,
        detail: &str,
        reason: impl Into<String>,
    ) -> ModelError {
        let element = if detail.is_empty() {
            format!("{tag} '{name}'")
        } else {
            format!("{tag} '{name}' {detail}")
        };
        ModelError::Invalid {
            location: Location {
                file: self.path.clone(),
                element,
                line_col: find_element(self.text, tag, name, nth),
            },
            reason: reason.into(),
        }
    }

    fn finite<const N: usize>(
        &self,
        tag: &str,
        name: &str,
        what: &str,
        v: [f64; N],
    ) -> Result<(), ModelError> {
        // Bounded too: an axis of 1e300 overflowed to a zero axis in its norm, a mass of 1e308
        // gave NaN bias forces.
        if v.iter()
            .all(|x| x.is_finite() && x.abs() <= MAX_URDF_MAGNITUDE)
        {
            Ok(())
        } else {
            Err(self.err(
                tag,
                name,
                what,
                format!(
                    "a value in {v:?} is not finite or beyond ±{MAX_URDF_MAGNITUDE:e} (origins, \
                     axes, masses and inertias)"
                ),
            ))
        }
    }

    fn pose(
        &self,
        tag: &str,
        name: &str,
        what: &str,
        p: &urdf_rs::Pose,
    ) -> Result<Se3, ModelError> {
        self.finite(tag, name, what, p.xyz.0)?;
        self.finite(tag, name, what, p.rpy.0)?;
        Ok(Se3::from_xyz_rpy(p.xyz.0, p.rpy.0))
    }
}

/// 1-based line and column of the `nth` (0-based) start tag `<tag … name="name" …>` in `text`.
fn find_element(text: &str, tag: &str, name: &str, nth: usize) -> Option<(usize, usize)> {
    let open = format!("<{tag}");
    let mut from = 0;
    let mut seen = 0;
    while let Some(rel) = text[from..].find(&open) {
        let start = from + rel;
        let after = start + open.len();
        let end = text[after..]
            .find('>')
            .map(|e| after + e)
            .unwrap_or(text.len());
        let is_tag = text[after..].starts_with(|c: char| c.is_whitespace() || c == '>' || c == '/');
        let head = &text[after..end];
        if is_tag
            && (head.contains(&format!("name=\"{name}\""))
                || head.contains(&format!("name='{name}'")))
        {
            seen += 1;
        }
        if is_tag && seen == nth + 1 {
            let line = text[..start].matches('\n').count() + 1;
            let col = start - text[..start].rfind('\n').map(|p| p + 1).unwrap_or(0) + 1;
            return Some((line, col));
        }
        from = after;
    }
    None
}

/// The most links of a robot loaded (an arm with a hand has a few dozen).
pub const MAX_LINKS: usize = 1024;

/// The largest magnitude of an origin, axis, mass or inertia value in a URDF.
pub const MAX_URDF_MAGNITUDE: f64 = 1e9;

/// The deepest XML element nesting read (a URDF's is four).
pub const MAX_XML_DEPTH: usize = 256;

/// The deepest element nesting of an XML text, by a scan of its tags (comments, processing
/// instructions, declarations and CDATA skipped; quoted attribute values may hold `>`).
fn xml_depth(text: &str) -> usize {
    let b = text.as_bytes();
    let (mut i, mut depth, mut deepest) = (0, 0usize, 0usize);
    let skip_to = |from: usize, end: &[u8]| {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |k| from + k + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i + 1..];
        if rest.starts_with(b"!--") {
            i = skip_to(i, b"-->");
        } else if rest.starts_with(b"![CDATA[") {
            i = skip_to(i, b"]]>");
        } else if rest.starts_with(b"?") || rest.starts_with(b"!") {
            i = skip_to(i, b">");
        } else if rest.starts_with(b"/") {
            depth = depth.saturating_sub(1);
            i = skip_to(i, b">");
        } else {
            // A start tag: to its '>' outside quotes; self-closing if "/>".
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if j < b.len() && b[j - 1] != b'/' {
                depth += 1;
                deepest = deepest.max(depth);
            }
            i = j + 1;
        }
    }
    deepest
}
