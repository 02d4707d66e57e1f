//! Errors of model loading and of the dynamics algorithms.

use std::path::PathBuf;
use thiserror::Error;

/// Where in a URDF a problem is: the file, the element (`joint 'elbow'`) and, when the
/// element could be found in the text, its 1-based line and column.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// The file, or `<string>` for URDF text given directly.
    pub file: PathBuf,
    /// The element, e.g. `joint 'panda_joint2'` or `link 'panda_link3' <inertial>`.
    pub element: String,
    /// 1-based line and column of the element's start tag, when found.
    pub line_col: Option<(usize, usize)>,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((line, col)) = self.line_col {
            write!(f, ":{line}:{col}")?;
        }
        write!(f, ": {}", self.element)
    }
}

/// Why a URDF could not be turned into a [`Robot`](crate::Robot).
#[derive(Debug, Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{}: cannot read the file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML or not URDF-shaped (as reported by `urdf-rs`).
    #[error("{}: not a valid URDF document: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A structural or numerical problem with one element.
    #[error("{location}: {reason}")]
    Invalid {
        /// Where.
        location: Location,
        /// What is wrong.
        reason: String,
    },
}

/// Failures of the dynamics algorithms at a particular state.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum DynamicsError {
    /// The articulated inertia seen by a joint is not positive (the subtree beyond it has no
    /// inertia about its axis), so `M(q)` is singular and `q̈` is undefined.
    #[error("joint '{joint}': the articulated inertia about its axis is {value:e}, not positive; the mass matrix is singular (the links beyond this joint have no inertia about its axis)")]
    SingularInertia {
        /// The joint.
        joint: String,
        /// The offending `D = Sᵀ I^A S`.
        value: f64,
    },
}
