//! One error type for the whole crate: every failure a user can cause is a message that names
//! the file, the item and the value, and maps to an exit code.

use std::fmt;
use std::path::Path;

/// What went wrong, classified by who has to act.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ErrorKind {
    /// Bad input: a scene, mesh or map that cannot be rendered as written (exit 1).
    Input,
    /// The command line asked for something that cannot be done (exit 2).
    Usage,
    /// The operating system refused a read or write (exit 1).
    Io,
    /// The user interrupted the render (exit 130).
    Interrupted,
}

/// An error with a one-line message for the user.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    pub kind: ErrorKind,
    pub message: String,
}

impl Error {
    /// Bad input in `file`: `item` names what is wrong (a key, a material, a face), `detail` the value.
    #[must_use]
    pub fn input(file: &Path, item: impl fmt::Display, detail: impl fmt::Display) -> Self {
        Self {
            kind: ErrorKind::Input,
            message: format!("{}: {item}: {detail}", file.display()),
        }
    }

    /// Bad input without a file (e.g. a command-line value).
    #[must_use]
    pub fn usage(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Usage,
            message: message.into(),
        }
    }

    /// An I/O failure on `file`.
    #[must_use]
    pub fn io(file: &Path, err: impl fmt::Display) -> Self {
        Self {
            kind: ErrorKind::Io,
            message: format!("{}: {err}", file.display()),
        }
    }

    #[must_use]
    pub fn interrupted() -> Self {
        Self {
            kind: ErrorKind::Interrupted,
            message: "interrupted; no output was written".into(),
        }
    }

    /// The process exit code for this error.
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        match self.kind {
            ErrorKind::Input | ErrorKind::Io => 1,
            ErrorKind::Usage => 2,
            ErrorKind::Interrupted => 130,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;
