//! The registry's error type.

use std::path::PathBuf;

/// Why a registry is invalid. Field errors name the skill and the field.
#[derive(Debug, thiserror::Error)]
pub enum RegistryError {
    /// The file could not be read.
    #[error("cannot read skill registry {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not TOML.
    #[error("skill registry is not valid TOML: {0}")]
    Toml(#[from] toml::de::Error),
    /// A field of one skill is missing or wrong.
    #[error("skill {}: {field}: {message}", quote_skill(skill))]
    Field {
        /// The skill's name, or `#N` (1-based position) when it has none.
        skill: String,
        /// The field, e.g. `limits.max_seconds` or `effects[1]`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A top-level field (outside `[[skill]]`) is wrong.
    #[error("skill registry: {field}: {message}")]
    Top {
        /// The field, e.g. `defaults.max_steps`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// Two skills share a name.
    #[error("skill {name:?} is defined twice")]
    Duplicate {
        /// The name.
        name: String,
    },
    /// Two skills share an instruction (after normalisation: case, whitespace and a
    /// trailing `.` or `!` ignored), so a prompt could not tell them apart.
    #[error("skills {first:?} and {second:?} have the same instruction {instruction:?}: a prompt could not tell them apart")]
    DuplicateInstruction {
        /// The earlier skill.
        first: String,
        /// The later skill.
        second: String,
        /// The later skill's instruction.
        instruction: String,
    },
    /// No `[[skill]]` entry.
    #[error("the skill registry defines no skill")]
    Empty,
}

/// `"name"` quoted, `#N` as is.
fn quote_skill(s: &str) -> String {
    if s.starts_with('#') {
        s.to_owned()
    } else {
        format!("{s:?}")
    }
}
