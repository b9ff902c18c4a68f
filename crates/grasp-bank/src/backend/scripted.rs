//! A scripted backend: fixed or state-echoing action chunks, done after a number of
//! calls, with optional delay and injected faults. For tests, demos and the overhead
//! benchmark, where a real policy would only add noise.
//!
//! Options of `backend = { kind = "scripted", ... }` (all optional):
//!
//! | option | default | meaning |
//! |---|---|---|
//! | `horizon` | 50 | rows of each chunk |
//! | `dim` | the skill's `action_dim` | columns of each chunk |
//! | `fill` | 0.0 | value of every element |
//! | `echo_state` | false | each row starts with `observation/state` (or `observation.state`) |
//! | `done_after` | none | the reply to this call number (1-based) says done |
//! | `done_reason` | `"step_limit"` | the reason it gives |
//! | `delay_ms` | 0 | time each call takes |
//! | `fail_at` | none | this call number fails with a policy error |
//! | `hang_at` | none | this call number never returns (until the bank's time limit) |

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use super::{
    check_keys, count, number_at_most, opt, Backend, BackendError, BoxFuture, Session, Step,
};
use crate::bounds::{check_chunk, MAX_ACTION_DIM, MAX_HORIZON, MAX_SECONDS};
use crate::registry::SkillSpec;
use grasp_openpi::value::{NdArray, Value};

/// What the scripted backend does.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedConfig {
    /// Rows of each chunk.
    pub horizon: usize,
    /// Columns of each chunk; `None`: the skill's `action_dim`.
    pub dim: Option<usize>,
    /// Value of every element.
    pub fill: f32,
    /// Copy the observation's state into the first columns of every row.
    pub echo_state: bool,
    /// Say done in the reply to this call (1-based).
    pub done_after: Option<u32>,
    /// The reason given then.
    pub done_reason: String,
    /// Time each call takes.
    pub delay: Duration,
    /// Fail this call (1-based) with [`BackendError::Policy`].
    pub fail_at: Option<u32>,
    /// Never answer this call (1-based).
    pub hang_at: Option<u32>,
}

impl Default for ScriptedConfig {
    fn default() -> Self {
        ScriptedConfig {
            horizon: 50,
            dim: None,
            fill: 0.0,
            echo_state: false,
            done_after: None,
            done_reason: "step_limit".into(),
            delay: Duration::ZERO,
            fail_at: None,
            hang_at: None,
        }
    }
}

impl ScriptedConfig {
    /// Reads the options of a skill's `backend` table (see the module docs).
    pub fn from_skill(skill: &SkillSpec) -> Result<ScriptedConfig, BackendError> {
        check_keys(
            skill,
            &[
                "horizon",
                "dim",
                "fill",
                "echo_state",
                "done_after",
                "done_reason",
                "delay_ms",
                "fail_at",
                "hang_at",
            ],
        )?;
        let mut c = ScriptedConfig::default();
        let small = |key: &str| -> Result<Option<u32>, BackendError> {
            count(skill, key)?
                .map(|n| {
                    u32::try_from(n).map_err(|_| BackendError::Config {
                        field: key.into(),
                        message: format!("{n} is too large"),
                    })
                })
                .transpose()
        };
        let bounded = |key: &str, max: usize| -> Result<Option<usize>, BackendError> {
            match count(skill, key)? {
                Some(n) if n > max as u64 => Err(BackendError::Config {
                    field: key.into(),
                    message: format!("must be at most {max} (the bank's bound), got {n}"),
                }),
                n => Ok(n.map(|n| n as usize)),
            }
        };
        if let Some(h) = bounded("horizon", MAX_HORIZON)? {
            c.horizon = h;
        }
        c.dim = bounded("dim", MAX_ACTION_DIM)?;
        let width = c.dim.unwrap_or(skill.action_dim);
        check_chunk(c.horizon, width).map_err(|message| BackendError::Config {
            field: if c.dim.is_some() { "dim" } else { "horizon" }.into(),
            message,
        })?;
        if let Some(v) = opt(skill, "fill") {
            c.fill = match v {
                toml::Value::Float(f) => *f as f32,
                toml::Value::Integer(i) => *i as f32,
                other => {
                    return Err(BackendError::Config {
                        field: "fill".into(),
                        message: format!("must be a number, got {other}"),
                    })
                }
            };
        }
        if let Some(v) = opt(skill, "echo_state") {
            c.echo_state = v.as_bool().ok_or_else(|| BackendError::Config {
                field: "echo_state".into(),
                message: format!("must be true or false, got {v}"),
            })?;
        }
        c.done_after = small("done_after")?;
        if let Some(v) = opt(skill, "done_reason") {
            c.done_reason = v
                .as_str()
                .ok_or_else(|| BackendError::Config {
                    field: "done_reason".into(),
                    message: format!("must be a string, got {v}"),
                })?
                .to_owned();
        }
        if let Some(ms) = number_at_most(skill, "delay_ms", MAX_SECONDS * 1000.0, "ms")? {
            c.delay = Duration::from_secs_f64(ms / 1000.0);
        }
        c.fail_at = small("fail_at")?;
        c.hang_at = small("hang_at")?;
        Ok(c)
    }
}

/// Counters of what the bank asked of a [`ScriptedBackend`], for tests.
#[derive(Debug, Default)]
pub struct ScriptedStats {
    /// Runs started.
    pub starts: AtomicU64,
    /// Inference calls answered or begun.
    pub infers: AtomicU64,
    /// Runs cancelled by the bank.
    pub cancels: AtomicU64,
}

/// The scripted backend (module docs).
#[derive(Debug)]
pub struct ScriptedBackend {
    config: ScriptedConfig,
    stats: Arc<ScriptedStats>,
}

impl ScriptedBackend {
    /// A backend doing what `config` says.
    pub fn new(config: ScriptedConfig) -> ScriptedBackend {
        ScriptedBackend {
            config,
            stats: Arc::default(),
        }
    }

    /// Its counters (shared: they keep counting after the backend moves into a bank).
    pub fn stats(&self) -> Arc<ScriptedStats> {
        self.stats.clone()
    }
}

/// A config's chunk against the bank's bounds ([`check_chunk`]), with this width.
fn check_config(c: &ScriptedConfig, width: usize) -> Result<(), BackendError> {
    check_chunk(c.horizon, width).map_err(|message| BackendError::Config {
        field: if c.horizon > MAX_HORIZON || c.dim.is_none() {
            "horizon"
        } else {
            "dim"
        }
        .into(),
        message,
    })
}

impl Backend for ScriptedBackend {
    /// Checks the chunk against the bank's bounds: a config built in code does not go
    /// through [`ScriptedConfig::from_skill`].
    fn load(&self) -> BoxFuture<'_, Result<(), BackendError>> {
        let r = check_config(&self.config, self.config.dim.unwrap_or(1));
        Box::pin(async move { r })
    }

    fn start<'a>(
        &'a self,
        skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        let dim = self.config.dim.unwrap_or(skill.action_dim);
        // The width may be the skill's: checked again here, before allocating.
        if let Err(e) = check_config(&self.config, dim) {
            return Box::pin(async move { Err(e) });
        }
        let session = ScriptedSession {
            chunk: NdArray::filled_f32(self.config.horizon, dim, self.config.fill),
            dim,
            config: self.config.clone(),
            calls: 0,
            stats: self.stats.clone(),
        };
        self.stats.starts.fetch_add(1, Ordering::Relaxed);
        Box::pin(async move { Ok(Box::new(session) as Box<dyn Session>) })
    }

    fn describe(&self) -> String {
        match self.config.dim {
            Some(d) => format!("scripted {} x {d}", self.config.horizon),
            None => format!("scripted {} x action_dim", self.config.horizon),
        }
    }
}

struct ScriptedSession {
    chunk: NdArray,
    dim: usize,
    config: ScriptedConfig,
    calls: u32,
    stats: Arc<ScriptedStats>,
}

impl ScriptedSession {
    fn echo(&self, obs: &Value) -> Result<NdArray, BackendError> {
        let state = obs
            .get("observation/state")
            .or_else(|| obs.get("observation.state"))
            .and_then(Value::as_ndarray)
            .and_then(NdArray::to_f64_vec)
            .ok_or_else(|| {
                BackendError::BadObservation(
                    "echo_state needs a numeric `observation/state` array".into(),
                )
            })?;
        let mut row = vec![self.config.fill; self.dim];
        for (r, s) in row.iter_mut().zip(&state) {
            *r = *s as f32;
        }
        let all: Vec<f32> = row
            .iter()
            .copied()
            .cycle()
            .take(self.dim * self.config.horizon)
            .collect();
        NdArray::from_slice(vec![self.config.horizon, self.dim], &all)
            .map_err(|e| BackendError::Policy(e.to_string()))
    }
}

impl Session for ScriptedSession {
    fn infer<'a>(&'a mut self, obs: &'a Value) -> BoxFuture<'a, Result<Step, BackendError>> {
        Box::pin(async move {
            self.calls += 1;
            self.stats.infers.fetch_add(1, Ordering::Relaxed);
            let n = self.calls;
            if !self.config.delay.is_zero() {
                tokio::time::sleep(self.config.delay).await;
            }
            if self.config.hang_at == Some(n) {
                std::future::pending::<()>().await;
            }
            if self.config.fail_at == Some(n) {
                return Err(BackendError::Policy(format!(
                    "scripted failure at call {n}"
                )));
            }
            let actions = if self.config.echo_state {
                self.echo(obs)?
            } else {
                self.chunk.clone()
            };
            Ok(Step {
                actions,
                done: (self.config.done_after == Some(n)).then(|| self.config.done_reason.clone()),
                extra: Vec::new(),
            })
        })
    }

    fn cancel(&mut self) -> BoxFuture<'_, ()> {
        self.stats.cancels.fetch_add(1, Ordering::Relaxed);
        Box::pin(async {})
    }
}
