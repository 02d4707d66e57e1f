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
    by_io_kind(Some(source.kind()), message, PyValueError::new_err)
}

pub(crate) fn model_error(e: model::ModelError) -> PyErr {
    match &e {
        model::ModelError::Io { source, .. } => io_error(source, e.to_string()),
        _ => UrdfError::new_err(e.to_string()),
    }
}

/// By the I/O kind the error carries: FileNotFoundError, OSError, or the content's type.
fn by_io_kind(
    kind: Option<std::io::ErrorKind>,
    message: String,
    content: fn(String) -> PyErr,
) -> PyErr {
    match kind {
        Some(std::io::ErrorKind::NotFound) => PyFileNotFoundError::new_err(message),
        Some(_) => PyOSError::new_err(message),
        None => content(message),
    }
}

pub(crate) fn scene_error(e: spin_scene::SceneError) -> PyErr {
    by_io_kind(e.io_kind, e.to_string(), SceneError::new_err)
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
    by_io_kind(e.io_kind, e.to_string(), LogError::new_err)
}

/// An unknown method, likelihood, action space or backend name: ValueError listing the valid.
pub(crate) fn name_error(e: spin_model::names::UnknownName) -> PyErr {
    PyValueError::new_err(e.to_string())
}
