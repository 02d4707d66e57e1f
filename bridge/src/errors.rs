//! The module's exception types (`UrdfError`, `SceneError`, `LogError`, each a
//! `ValueError`) and the helpers that turn the crates' errors into Python exceptions of the
//! right kind: FileNotFoundError for a missing file, OSError for another I/O failure, the
//! module's own type or ValueError for invalid content.

use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use spin_model as model;

create_exception!(
    spin_sa,
    UrdfError,
    PyValueError,
    "A URDF file that cannot be loaded: the message names the file, element and reason."
);
create_exception!(
    spin_sa,
    SceneError,
    PyValueError,
    "A scene or robot file that cannot be loaded: file:line:column and the reason."
);
create_exception!(
    spin_sa,
    LogError,
    PyValueError,
    "An input log that cannot be read: file:line and the reason."
);

/// An I/O failure as FileNotFoundError (the file is missing) or OSError (anything else).
fn io_error(source: &std::io::Error, message: String) -> PyErr {
    if source.kind() == std::io::ErrorKind::NotFound {
        PyFileNotFoundError::new_err(message)
    } else {
        PyOSError::new_err(message)
    }
}

pub(crate) fn model_error(e: model::ModelError) -> PyErr {
    match &e {
        model::ModelError::Io { source, .. } => io_error(source, e.to_string()),
        _ => UrdfError::new_err(e.to_string()),
    }
}

pub(crate) fn scene_error(e: spin_scene::SceneError) -> PyErr {
    if e.message.starts_with("cannot read the file") {
        PyFileNotFoundError::new_err(e.to_string())
    } else {
        SceneError::new_err(e.to_string())
    }
}

/// A session error as Python's exception of its kind: FileNotFoundError for a missing file,
/// OSError for another I/O failure, ValueError for an invalid setting.
pub(crate) fn session_error(e: spin_session::SessionError) -> PyErr {
    match &e {
        spin_session::SessionError::Io { source, .. } => io_error(source, e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub(crate) fn log_error(e: spin_io::log::LogError) -> PyErr {
    // Told by the file system, not by the message's words.
    if e.line.is_none() && std::fs::symlink_metadata(&e.path).is_err() {
        PyFileNotFoundError::new_err(e.to_string())
    } else {
        LogError::new_err(e.to_string())
    }
}
