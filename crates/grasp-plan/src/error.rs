//! Error and diagnostic types.
//!
//! The library never prints: everything that can go wrong comes back as one of these
//! values, with enough position information for a caller to print a compiler-style message.
//! Parse errors always have a position; diagnostics of the checks have one when the input
//! was read from text with its spans ([`crate::LoadedDomain`], [`crate::LoadedProblem`]).

use crate::lexer::Pos;
use crate::search::SearchStats;
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// A syntax error, or a construct outside the supported PDDL subset, at a position.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}:{}: {message}", .file.as_deref().unwrap_or("<input>"), .pos)]
pub struct ParseError {
    /// The file the text came from, when known (set by the `*_file` readers or [`ParseError::in_file`]).
    pub file: Option<String>,
    /// Where in the text.
    pub pos: Pos,
    /// What was expected and what was found, or which feature is unsupported.
    pub message: String,
}

impl ParseError {
    pub(crate) fn new(pos: Pos, message: impl Into<String>) -> Self {
        ParseError {
            file: None,
            pos,
            message: message.into(),
        }
    }

    /// Attaches a file name so that the message reads `file:line:col: ...`.
    pub fn in_file(mut self, file: impl Into<String>) -> Self {
        self.file = Some(file.into());
        self
    }
}

/// How serious a [`Diagnostic`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    /// The text is accepted and planned for, but other tools may complain (for example a
    /// feature used without declaring its requirement, which VAL reports as a warning).
    Warning,
    /// The domain or problem is meaningless as written (undeclared symbol, arity mismatch...).
    Error,
}

/// A semantic problem found by [`crate::check_domain`] / [`crate::check_problem`].
///
/// `Display` writes `file:line:col: error: message` for input read from a file,
/// `<input>:line:col: ...` for text of no file, and `error: message` for a domain or
/// problem built in memory, which has no position.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// Whether it stops planning.
    pub severity: Severity,
    /// The file the offending text is in, when it was read from one.
    pub file: Option<String>,
    /// Where in the text; `None` for input built in memory.
    pub pos: Option<Pos>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Warning => "warning",
            Severity::Error => "error",
        };
        match (&self.file, self.pos) {
            (file, Some(pos)) => write!(f, "{}:{pos}: ", file.as_deref().unwrap_or("<input>"))?,
            (Some(file), None) => write!(f, "{file}: ")?,
            (None, None) => {}
        }
        write!(f, "{sev}: {}", self.message)
    }
}

/// A list of diagnostics, displayed one per line.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    /// True when at least one diagnostic is an [`Severity::Error`].
    pub fn has_errors(&self) -> bool {
        self.0.iter().any(|d| d.severity == Severity::Error)
    }

    /// Only the errors.
    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.0.iter().filter(|d| d.severity == Severity::Error)
    }

    /// Only the warnings.
    pub fn warnings(&self) -> impl Iterator<Item = &Diagnostic> {
        self.0.iter().filter(|d| d.severity == Severity::Warning)
    }

    /// True when there is no diagnostic at all.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

/// Which search limit stopped the planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// [`crate::PlanOptions::max_expansions`] states were expanded.
    Expansions(u64),
    /// [`crate::PlanOptions::time_limit`] elapsed.
    Time(Duration),
    /// Grounding produced more than [`crate::PlanOptions::max_ground_actions`] actions.
    GroundActions(usize),
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Limit::Expansions(n) => write!(f, "expansion limit of {n} states"),
            Limit::Time(d) => write!(f, "time limit of {:.3} s", d.as_secs_f64()),
            Limit::GroundActions(n) => write!(f, "grounding limit of {n} actions"),
        }
    }
}

/// Why [`crate::plan`] returned no plan.
#[derive(Debug, Clone, thiserror::Error)]
pub enum PlanError {
    /// The domain or problem has errors (warnings alone never cause this).
    #[error("invalid domain or problem:\n{0}")]
    Invalid(Diagnostics),
    /// The goal is provably unreachable: the whole reachable state space was searched (or the
    /// relaxation already shows the goal unreachable). Not a failure of the planner.
    #[error("the problem is unsolvable (proved after {} expanded states)", .stats.expanded)]
    Unsolvable {
        /// What the search did before proving it.
        stats: SearchStats,
    },
    /// A limit stopped the search before a plan was found or unsolvability proved.
    #[error("no plan found within the {limit} ({} expanded states)", .stats.expanded)]
    LimitReached {
        /// The limit.
        limit: Limit,
        /// What the search did until then.
        stats: SearchStats,
    },
    /// The caller raised [`crate::PlanOptions::cancel`] before a plan was found.
    #[error("the search was cancelled after {} expanded states", .stats.expanded)]
    Cancelled {
        /// What the search did until then.
        stats: SearchStats,
    },
}

/// Errors of the file-reading helpers: I/O, syntax, or planning.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read. (The I/O error's text is in the message, so it is
    /// not also the `source`: a printer of the chain would say it twice.)
    #[error("cannot read {}: {error}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The text is not in the supported PDDL subset.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// Planning failed (including invalid input, [`PlanError::Invalid`]).
    #[error(transparent)]
    Plan(#[from] PlanError),
}
