//! Backends: what actually produces a skill's actions.
//!
//! A [`Backend`] is shared by every connection of the bank (it holds the loaded
//! policy, a warm connection pool, a simulator handle...), so its methods take
//! `&self`. Each run of a skill on one connection gets its own [`Session`] from
//! [`Backend::start`]: the per-connection state lives there, which is what lets two
//! clients run skills at once without seeing each other (paper III-D: one running
//! policy per client, a new call stops the current one).
//!
//! The traits are async, with boxed futures so that they stay object-safe and a
//! backend written outside this crate (the simulator's) plugs in as
//! `Arc<dyn Backend>`. A backend around blocking code should run it with
//! `tokio::task::spawn_blocking` inside its futures. The bank, not the backend,
//! enforces the step and time limits: it drops an `infer` future that overruns the
//! time limit and then calls [`Session::cancel`], so futures must be cancel-safe in
//! the sense that dropping them leaves the backend usable.

pub mod openpi;
pub mod scripted;

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;

use crate::bounds::{number_text, MAX_SECONDS};
use crate::registry::SkillSpec;
use grasp_openpi::value::{NdArray, Value};

/// A boxed, sendable future (the return type of the backend traits).
pub type BoxFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// Why a backend failed. The message reaches the client as the error text.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// A remote policy server could not be reached.
    #[error("remote policy server {url} is unreachable: {reason}")]
    Unreachable {
        /// Its URL.
        url: String,
        /// Why (connection refused, timeout...).
        reason: String,
    },
    /// A remote policy server answered with an error (its text frame).
    #[error("remote policy server {url} failed:\n{message}")]
    Remote {
        /// Its URL.
        url: String,
        /// The server's error text.
        message: String,
    },
    /// The remote went away during a call and did not come back.
    #[error("remote policy server {url} dropped the connection during a call and could not be reached again: {reason}")]
    Dropped {
        /// Its URL.
        url: String,
        /// Why.
        reason: String,
    },
    /// An option of the skill's `backend` table is wrong.
    #[error("backend.{field}: {message}")]
    Config {
        /// The option.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The observation lacks what the policy needs.
    #[error("bad observation: {0}")]
    BadObservation(String),
    /// The policy itself failed.
    #[error("policy failed: {0}")]
    Policy(String),
    /// Anything else.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync>),
}

/// The result of one inference call.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The action chunk, `[horizon, dim]`; the bank sends it as f32.
    pub actions: NdArray,
    /// `Some(reason)` when the backend considers the skill finished, e.g.
    /// `"effects_seen"` from a simulator that saw the skill's effects.
    pub done: Option<String>,
    /// More entries for the reply map (e.g. a remote's `policy_timing`). Keys the
    /// bank sets itself (`actions`, `done`, `done_reason`, `skill`, `step`,
    /// `server_timing`) are ignored.
    pub extra: Vec<(String, Value)>,
}

impl Step {
    /// A step with these actions, not done, without extras.
    pub fn actions(actions: NdArray) -> Step {
        Step {
            actions,
            done: None,
            extra: Vec::new(),
        }
    }
}

/// A policy (or policy server, or simulator) behind one or more skills.
pub trait Backend: Send + Sync + 'static {
    /// Loads the policy or connects to it. The bank calls this once for every
    /// backend before its server accepts a connection, so that the first call does
    /// not pay for loading (paper III-D: "all available policies are loaded in memory
    /// in advance"). An error here stops the bank from starting.
    fn load(&self) -> BoxFuture<'_, Result<(), BackendError>> {
        Box::pin(async { Ok(()) })
    }

    /// Starts one run of `skill` for one connection (a fresh episode: the backend
    /// resets whatever state it keeps per run).
    fn start<'a>(
        &'a self,
        skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>>;

    /// One line describing the backend (kind and target), for logs and errors.
    fn describe(&self) -> String;
}

/// One run of a skill on one connection.
pub trait Session: Send {
    /// Computes an action chunk for this observation. The observation is the
    /// request map without the bank's own keys (`skill`, `restart`), with `prompt`
    /// set to the skill's instruction when the client sent none.
    fn infer<'a>(&'a mut self, observation: &'a Value)
        -> BoxFuture<'a, Result<Step, BackendError>>;

    /// The bank ends the run before the backend said done: another skill was
    /// called on the connection (preemption), a limit was reached, or the client
    /// left. The session is dropped right after.
    fn cancel(&mut self) -> BoxFuture<'_, ()> {
        Box::pin(async {})
    }
}

/// Builds the backend of a skill from its [`crate::BackendSpec`]: registered per
/// backend kind with [`crate::BankBuilder::factory`]. A factory may return clones of
/// one `Arc` for several skills (one simulator behind all of them); the bank loads
/// each distinct backend once.
pub type BackendFactory =
    Box<dyn Fn(&SkillSpec) -> Result<Arc<dyn Backend>, BackendError> + Send + Sync>;

/// Reads an optional option of a backend table.
pub(crate) fn opt<'a>(skill: &'a SkillSpec, key: &str) -> Option<&'a toml::Value> {
    skill.backend.options.get(key)
}

/// Refuses the options of a skill's `backend` table that its kind does not know
/// (`known`), so a typo cannot fall back to a default. For backend factories,
/// including those registered outside this crate.
pub fn check_keys(skill: &SkillSpec, known: &[&str]) -> Result<(), BackendError> {
    for k in skill.backend.options.keys() {
        if !known.contains(&k.as_str()) {
            let expected = if known.is_empty() {
                "it takes none".to_owned()
            } else {
                format!("expected one of {}", known.join(", "))
            };
            return Err(BackendError::Config {
                field: k.clone(),
                message: format!(
                    "unknown option for backend kind {:?} ({expected})",
                    skill.backend.kind
                ),
            });
        }
    }
    Ok(())
}

/// A non-negative number option of at most `max` (in the option's unit, `unit`).
pub(crate) fn number_at_most(
    skill: &SkillSpec,
    key: &str,
    max: f64,
    unit: &str,
) -> Result<Option<f64>, BackendError> {
    let x = match opt(skill, key) {
        None => return Ok(None),
        Some(toml::Value::Float(f)) if f.is_finite() && *f >= 0.0 => *f,
        Some(toml::Value::Integer(i)) if *i >= 0 => *i as f64,
        Some(v) => {
            return Err(BackendError::Config {
                field: key.into(),
                message: format!("must be a non-negative number, got {v}"),
            })
        }
    };
    if x > max {
        return Err(BackendError::Config {
            field: key.into(),
            message: format!(
                "must be at most {max} {unit} (the bank's bound), got {}",
                number_text(x)
            ),
        });
    }
    Ok(Some(x))
}

/// A non-negative number option in seconds, at most [`MAX_SECONDS`] (one day).
pub(crate) fn seconds(skill: &SkillSpec, key: &str) -> Result<Option<f64>, BackendError> {
    number_at_most(skill, key, MAX_SECONDS, "s")
}

/// A non-negative integer option.
pub(crate) fn count(skill: &SkillSpec, key: &str) -> Result<Option<u64>, BackendError> {
    match opt(skill, key) {
        None => Ok(None),
        Some(toml::Value::Integer(i)) if *i >= 0 => Ok(Some(*i as u64)),
        Some(v) => Err(BackendError::Config {
            field: key.into(),
            message: format!("must be a non-negative integer, got {v}"),
        }),
    }
}
