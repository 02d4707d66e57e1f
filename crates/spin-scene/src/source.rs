//! A scene or robot file being read: its text (read under the project's size limit), the
//! directory its relative paths start from, and the file, line and column its errors point
//! at. Robot and scene loading share it.

use crate::error::SceneError;
use crate::file::Finite;
use std::path::Path;

/// The text of a scene or robot file, read with [`spin_model::files::TEXT_LIMIT`]; an error
/// without a place if it cannot be read.
pub(crate) fn read(path: &Path) -> Result<String, SceneError> {
    use spin_model::files::{read_text, TEXT_LIMIT};
    read_text(path, TEXT_LIMIT, "scene or robot file").map_err(|e| SceneError::unreadable(path, &e))
}

/// The numbers of a list of [`Finite`]s.
pub(crate) fn finite_vec(v: &[Finite]) -> Vec<f64> {
    v.iter().map(|x| x.0).collect()
}

/// A file being read: where its errors point and where its relative paths start.
#[derive(Clone, Copy)]
pub(crate) struct Ctx<'a> {
    /// The file.
    pub(crate) path: &'a Path,
    /// Its text (for line and column of byte offsets).
    pub(crate) text: &'a str,
    /// Its directory.
    pub(crate) dir: &'a Path,
}

impl Ctx<'_> {
    /// An error at byte `offset` of the file.
    pub(crate) fn err(&self, offset: usize, message: impl Into<String>) -> SceneError {
        SceneError::at(self.path, self.text, Some(offset), message)
    }

    /// An error at byte `offset` of the file, or at no place.
    pub(crate) fn err_near(&self, offset: Option<usize>, message: impl Into<String>) -> SceneError {
        SceneError::at(self.path, self.text, offset, message)
    }
}
