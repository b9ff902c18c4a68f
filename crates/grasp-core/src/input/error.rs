//! Where an input error is and what it says.

use std::fmt;
use thiserror::Error;

/// Where an input error is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// 1-based line number in the input.
    pub line: usize,
    /// The frame number, when the line got far enough to have one.
    pub frame: Option<u64>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.frame {
            Some(k) => write!(f, "line {} (frame {})", self.line, k),
            None => write!(f, "line {}", self.line),
        }
    }
}

/// Why a stream cannot be read: the input failed, a line is not JSON, or a field is
/// invalid (with the line, the frame when known, and the field).
#[derive(Debug, Error)]
pub enum InputError {
    /// The input could not be read.
    #[error("reading input: {0}")]
    Io(#[from] std::io::Error),
    /// A line is not JSON.
    #[error("{at}: not valid JSON: {message}")]
    Json {
        /// The line.
        at: Location,
        /// The parser's message.
        message: String,
    },
    /// A line as a whole cannot be read: not UTF-8, or longer than the cap.
    #[error("{at}: {message}")]
    Line {
        /// The line.
        at: Location,
        /// What is wrong with it.
        message: String,
    },
    /// A field is missing, of the wrong type or out of range.
    #[error("{at}, {field}: {message}")]
    Invalid {
        /// The line and frame.
        at: Location,
        /// The field's path in the line, e.g. `objects[3].box`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

impl InputError {
    /// The location of the error, when it has one.
    pub fn location(&self) -> Option<&Location> {
        match self {
            InputError::Io(_) => None,
            InputError::Json { at, .. }
            | InputError::Line { at, .. }
            | InputError::Invalid { at, .. } => Some(at),
        }
    }
}
