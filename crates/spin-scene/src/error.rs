//! Errors of scene and robot-configuration files, with the place they refer to.

use std::path::PathBuf;
use thiserror::Error;

/// A problem with a scene or robot file: the file, a 1-based line and column when known, and
/// what is wrong.
#[derive(Debug, Error)]
#[error("{}{}: {message}", file.display(), line_col.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
pub struct SceneError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line and column.
    pub line_col: Option<(usize, usize)>,
    /// What is wrong.
    pub message: String,
    /// The I/O failure's kind, when the file could not be read (a missing file is
    /// `NotFound`); `None` for a problem with the content.
    pub io_kind: Option<std::io::ErrorKind>,
}

impl SceneError {
    /// An error at a byte offset of `text` (or without a place).
    pub fn at(
        file: &std::path::Path,
        text: &str,
        offset: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        SceneError {
            file: file.to_path_buf(),
            line_col: offset.map(|o| line_col(text, o)),
            message: message.into(),
            io_kind: None,
        }
    }

    /// The file could not be read.
    pub fn unreadable(file: &std::path::Path, e: &std::io::Error) -> Self {
        SceneError {
            io_kind: Some(e.kind()),
            ..SceneError::at(file, "", None, format!("cannot read the file: {e}"))
        }
    }
}

/// 1-based line and column (in characters) of byte `offset` in `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..text.floor_char_boundary(offset)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// A TOML parse/deserialisation error as a [`SceneError`].
pub fn from_toml(file: &std::path::Path, text: &str, e: &toml::de::Error) -> SceneError {
    SceneError::at(
        file,
        text,
        e.span().map(|s| s.start),
        e.message().trim().to_string(),
    )
}
