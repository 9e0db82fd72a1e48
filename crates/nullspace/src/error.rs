//! Errors as values: every failure on user input is reported with a message a user can act on.

use std::fmt;

/// The one error type of the library; each variant carries a human-readable message.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// Arrays whose shapes do not agree, e.g. "U has 6 columns but the robot has 7 joints".
    Shape(String),
    /// NaN or infinite values where finite numbers are required.
    NonFinite(String),
    /// An argument, option or name that is not valid (unknown recipe, S ≥ T, zero steps, …).
    Invalid(String),
    /// Too few samples (or only zero actions) for what was asked.
    InsufficientData(String),
    /// A file could not be read or written.
    Io { path: String, message: String },
    /// A file was read but its content is malformed; `row` is 1-based where known.
    Parse { path: String, row: Option<usize>, message: String },
}

/// Result with the library's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// `text` on one line: the line breaks a quoted piece of a user's file (or path) brings in
/// written as `\n` and `\r`, so that every error stays one line (docs/robustness.md).
fn one_line(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains(['\n', '\r']) {
        text.replace('\n', "\\n").replace('\r', "\\r").into()
    } else {
        text.into()
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Shape(m) => write!(f, "shape mismatch: {}", one_line(m)),
            Error::NonFinite(m) => write!(f, "non-finite value: {}", one_line(m)),
            Error::Invalid(m) => write!(f, "invalid input: {}", one_line(m)),
            Error::InsufficientData(m) => write!(f, "not enough data: {}", one_line(m)),
            Error::Io { path, message } => write!(f, "{}: {}", one_line(path), one_line(message)),
            Error::Parse { path, row: Some(r), message } => {
                write!(f, "{}: row {r}: {}", one_line(path), one_line(message))
            }
            Error::Parse { path, row: None, message } => write!(f, "{}: {}", one_line(path), one_line(message)),
        }
    }
}

impl std::error::Error for Error {}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<std::path::Path>, e: impl fmt::Display) -> Self {
        Error::Io { path: path.as_ref().display().to_string(), message: e.to_string() }
    }
    /// The same error with `what` (a group, a file) in front of its message, so that a wrapped
    /// error keeps its kind and reads "shape mismatch: group 0: …", not "…: group 0: shape mismatch: …".
    pub fn within(self, what: impl fmt::Display) -> Self {
        let pre = |m: String| format!("{what}: {m}");
        match self {
            Error::Shape(m) => Error::Shape(pre(m)),
            Error::NonFinite(m) => Error::NonFinite(pre(m)),
            Error::Invalid(m) => Error::Invalid(pre(m)),
            Error::InsufficientData(m) => Error::InsufficientData(pre(m)),
            Error::Io { path, message } => Error::Io { path: format!("{what}: {path}"), message },
            Error::Parse { path, row, message } => Error::Parse { path: format!("{what}: {path}"), row, message },
        }
    }
    /// A parse error in `path` at 1-based `row` (if known).
    pub fn parse(path: impl AsRef<std::path::Path>, row: Option<usize>, e: impl fmt::Display) -> Self {
        Error::Parse { path: path.as_ref().display().to_string(), row, message: e.to_string() }
    }
}
