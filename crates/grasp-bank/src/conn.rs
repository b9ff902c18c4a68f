//! Per-connection state: at most one running skill, limits enforced here.
//!
//! Paper III-D: "The communication is synchronous, meaning that the current execution
//! is stopped if a new policy is called", and "when the execution of a policy is
//! over, a signal is sent back to the client". On the openpi wire that becomes:
//!
//! * a request picks its skill (`skill` key, else `prompt`/`task`, see
//!   [`crate::matching`]);
//! * the first request for a skill starts a run (a new [`Session`]); later requests
//!   for the same skill continue it; a request for another skill, or one with
//!   `restart: true`, cancels the running session ([`Session::cancel`]) and starts a
//!   new run;
//! * every reply carries `done` and `done_reason`: the backend's own reason (e.g.
//!   `effects_seen`), else `step_limit` on the `max_steps`-th call of the run, else
//!   `time_limit` once `max_seconds` have passed since the run started: the robot's
//!   time when the request says it (`robot_seconds`, the seconds of robot time since
//!   the run's first request, which the orchestrator sends, so that a simulator
//!   slower than real time is not cut short), else wall time. An `infer`
//!   that would overrun the time limit is abandoned at the limit and answered with
//!   `done: true, done_reason: "time_limit"` and an empty `[0, action_dim]` chunk;
//! * a reply with `done: true` ends the run; the next request for that skill
//!   starts a new one;
//! * a backend's chunk over the bounds of [`crate::bounds`], or with a NaN or infinite
//!   value, fails the call (naming the skill and its backend) and ends the run: it is
//!   never forwarded to the robot.
//!
//! Reply map: `actions` (`[horizon, dim]` f32), `done` (bool), `done_reason` (str or
//! nil), `skill` (str), `step` (1-based call number in the run), `server_timing`
//! (`infer_ms`: time in the backend; `prev_total_ms`: the previous request's total
//! time in the bank, decode to send, as openpi reports it), then the backend's extra
//! entries.

use std::sync::Arc;

use grasp_openpi::Bytes;
use std::time::{Duration, Instant};

use crate::backend::{BackendError, Session, Step};
use crate::bank::Bank;
use crate::bounds::check_chunk;
use crate::matching::MatchError;
use grasp_openpi::codec::{self, CodecError};
use grasp_openpi::value::{shape_text, NdArray, Value};
use grasp_openpi::PolicySession;

/// Bound on [`Session::cancel`], so that a stuck backend cannot stall a connection.
const CANCEL_TIMEOUT: Duration = Duration::from_secs(5);

/// A key of a request that has the wrong type (`grasp serve` reads the same keys).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("observation key `{key}`: {message}")]
pub struct BadKey {
    /// The key.
    pub key: &'static str,
    /// What is wrong.
    pub message: String,
}

/// Takes the `skill` key out of a request map: a str, or absent or nil (`None`).
///
/// # Errors
///
/// [`BadKey`] when it is another kind of value.
pub fn take_skill(obs: &mut Value) -> Result<Option<String>, BadKey> {
    match obs.remove("skill") {
        None | Some(Value::Nil) => Ok(None),
        Some(Value::Str(s)) => Ok(Some(s)),
        Some(v) => Err(BadKey {
            key: "skill",
            message: format!("must be a str, got {}", v.kind()),
        }),
    }
}

/// Takes the `restart` key out of a request map: a bool, or absent or nil (`false`).
///
/// # Errors
///
/// [`BadKey`] when it is another kind of value.
pub fn take_restart(obs: &mut Value) -> Result<bool, BadKey> {
    match obs.remove("restart") {
        None | Some(Value::Nil) => Ok(false),
        Some(Value::Bool(b)) => Ok(b),
        Some(v) => Err(BadKey {
            key: "restart",
            message: format!("must be a bool, got {}", v.kind()),
        }),
    }
}

/// Takes the `robot_seconds` key out of a request map: a finite number of seconds of
/// at least 0, or absent or nil (`None`).
///
/// # Errors
///
/// [`BadKey`] when it is another kind of value, negative or not finite.
fn take_robot_seconds(obs: &mut Value) -> Result<Option<f64>, BadKey> {
    let bad = |message: String| BadKey {
        key: "robot_seconds",
        message,
    };
    match obs.remove("robot_seconds") {
        None | Some(Value::Nil) => Ok(None),
        Some(v) => match v.as_f64() {
            Some(x) if x.is_finite() && x >= 0.0 => Ok(Some(x)),
            Some(x) => Err(bad(format!(
                "must be a finite number of seconds of at least 0, got {x}"
            ))),
            None => Err(bad(format!("must be a number, got {}", v.kind()))),
        },
    }
}

/// Why a request failed. Sent to the client as the error text (then close 1011).
#[derive(Debug, thiserror::Error)]
pub enum CallError {
    /// Not msgpack.
    #[error("cannot decode the observation: {0}")]
    Codec(#[from] CodecError),
    /// msgpack, but not a map.
    #[error("the observation must be a msgpack map, got {0}")]
    NotAMap(&'static str),
    /// A bank key has the wrong type.
    #[error(transparent)]
    BadKey(#[from] BadKey),
    /// No skill could be picked.
    #[error(transparent)]
    Match(#[from] MatchError),
    /// The backend failed.
    #[error("skill {skill:?} ({backend}): {source}")]
    Backend {
        /// The skill.
        skill: String,
        /// [`crate::Backend::describe`].
        backend: String,
        /// Why.
        #[source]
        source: BackendError,
    },
}

struct Run {
    skill: usize,
    session: Box<dyn Session>,
    started: Instant,
    steps: u32,
}

/// The state of one client connection (module docs).
pub struct Connection {
    bank: Arc<Bank>,
    run: Option<Run>,
    prev_total: Option<Duration>,
}

impl Connection {
    pub(crate) fn new(bank: Arc<Bank>) -> Connection {
        Connection {
            bank,
            run: None,
            prev_total: None,
        }
    }

    /// The running skill's name, if a run is in progress.
    pub fn running(&self) -> Option<&str> {
        self.run
            .as_ref()
            .map(|r| self.bank.skills()[r.skill].name.as_str())
    }

    /// Records the total time of the last request, reported as `prev_total_ms` in
    /// the next reply.
    pub fn record_total(&mut self, total: Duration) {
        self.prev_total = Some(total);
    }

    /// Decodes a request, runs it and encodes the reply (what the server does around
    /// [`Connection::call`]).
    ///
    /// # Errors
    ///
    /// As [`Connection::call`], and [`CallError::Codec`] when the request is not
    /// msgpack.
    pub async fn call_bytes(&mut self, request: &Bytes) -> Result<Vec<u8>, CallError> {
        let obs = codec::decode_bytes(request)?;
        let reply = self.call(obs).await?;
        Ok(codec::encode(&reply)?)
    }

    /// Runs one request (an observation map) and returns the reply map.
    ///
    /// # Errors
    ///
    /// [`CallError`]: not a map, a bank key of the wrong type, no skill matched, or
    /// the backend failed (the run is then over).
    pub async fn call(&mut self, mut obs: Value) -> Result<Value, CallError> {
        if !matches!(obs, Value::Map(_)) {
            return Err(CallError::NotAMap(obs.kind()));
        }
        let skill_key = take_skill(&mut obs)?;
        let restart = take_restart(&mut obs)?;
        let robot_seconds = take_robot_seconds(&mut obs)?;
        let prompt = ["prompt", "task"]
            .iter()
            .find_map(|k| obs.get(k).and_then(Value::as_str));
        let idx = self.bank.resolve(skill_key.as_deref(), prompt)?;
        if obs.get("prompt").is_none() {
            let instruction = self.bank.skills()[idx].instruction.clone();
            obs.insert("prompt", Value::Str(instruction));
        }

        let bank = self.bank.clone();
        let spec = &bank.skills()[idx];
        let backend_err = |source| CallError::Backend {
            skill: spec.name.clone(),
            backend: bank.backend(idx).describe(),
            source,
        };
        if restart || self.run.as_ref().is_some_and(|r| r.skill != idx) {
            self.end().await;
        }
        if self.run.is_none() {
            let started = Instant::now();
            let session = bank.backend(idx).start(spec).await.map_err(backend_err)?;
            self.run = Some(Run {
                skill: idx,
                session,
                started,
                steps: 0,
            });
        }
        let run = self.run.as_mut().expect("a run was just ensured");
        let limit = Duration::from_secs_f64(spec.limits.max_seconds);
        // The robot's time when it says it (module docs; past `Duration`'s range it
        // saturates), else the bank's clock.
        let elapsed = robot_seconds.map_or_else(
            || run.started.elapsed(),
            |x| Duration::try_from_secs_f64(x).unwrap_or(Duration::MAX),
        );
        let left = limit.saturating_sub(elapsed);
        run.steps += 1;
        let step_no = run.steps;
        let t0 = Instant::now();
        let outcome = if left.is_zero() {
            None
        } else {
            tokio::time::timeout(left, run.session.infer(&obs))
                .await
                .ok()
        };
        let infer = t0.elapsed();
        let (actions, done, extra) = match outcome {
            None => {
                let empty = NdArray::filled_f32(0, spec.action_dim, 0.0);
                self.end().await;
                (empty, Some("time_limit".to_owned()), Vec::new())
            }
            Some(Err(e)) => {
                self.end().await;
                return Err(backend_err(e));
            }
            Some(Ok(Step {
                actions,
                done,
                extra,
            })) => {
                // Bounded before converting: a backend cannot make the bank
                // allocate (or send) more than one bounded chunk.
                if let [h, d] = *actions.shape() {
                    if let Err(m) = check_chunk(h, d) {
                        self.end().await;
                        return Err(backend_err(BackendError::Policy(m.to_string())));
                    }
                }
                let actions = match actions.to_f32_array() {
                    Some(a) if a.shape().len() == 2 => a,
                    _ => {
                        self.end().await;
                        return Err(backend_err(BackendError::Policy(format!(
                            "actions must be a numeric [horizon, dim] array, got {} {}",
                            actions.dtype().numpy_str(),
                            shape_text(actions.shape())
                        ))));
                    }
                };
                // A NaN or infinite action would be sent to the robot as a command.
                if let Err(m) = check_finite(&actions) {
                    self.end().await;
                    return Err(backend_err(BackendError::Policy(m)));
                }
                let limit_reason = if step_no >= spec.limits.max_steps {
                    Some("step_limit")
                } else if robot_seconds.is_none() && run.started.elapsed() >= limit {
                    Some("time_limit")
                } else {
                    None
                };
                let done = match (done, limit_reason) {
                    (Some(r), _) => {
                        // The backend finished by itself: no cancel, just drop.
                        self.run = None;
                        Some(r)
                    }
                    (None, Some(r)) => {
                        self.end().await;
                        Some(r.to_owned())
                    }
                    (None, None) => None,
                };
                (actions, done, extra)
            }
        };

        let mut timing = vec![(Value::from("infer_ms"), Value::Float(ms(infer)))];
        if let Some(p) = self.prev_total {
            timing.push((Value::from("prev_total_ms"), Value::Float(ms(p))));
        }
        let mut reply = vec![
            (Value::from("actions"), Value::NdArray(actions)),
            (Value::from("done"), Value::Bool(done.is_some())),
            (Value::from("done_reason"), Value::from(done)),
            (Value::from("skill"), Value::from(spec.name.as_str())),
            (Value::from("step"), Value::from(step_no)),
            (Value::from("server_timing"), Value::Map(timing)),
        ];
        const OWN: [&str; 6] = [
            "actions",
            "done",
            "done_reason",
            "skill",
            "step",
            "server_timing",
        ];
        for (k, v) in extra {
            if !OWN.contains(&k.as_str()) {
                reply.push((Value::Str(k), v));
            }
        }
        Ok(Value::Map(reply))
    }

    /// Ends the running skill, if any, telling its backend ([`Session::cancel`],
    /// bounded in time). Called on preemption, on limits and when the client leaves.
    pub async fn end(&mut self) {
        if let Some(mut run) = self.run.take() {
            let _ = tokio::time::timeout(CANCEL_TIMEOUT, run.session.cancel()).await;
        }
    }
}

/// Refuses a chunk (`[horizon, dim]` f32, as [`NdArray::to_f32_array`] gives it) with a
/// NaN or infinite element, naming the first; a value too large for f32 is infinite
/// there. The caller's error names the skill and its backend.
fn check_finite(actions: &NdArray) -> Result<(), String> {
    let dim = actions.shape().get(1).copied().unwrap_or(1).max(1);
    let values = actions.to_vec::<f32>().unwrap_or_default();
    match values.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!(
            "actions[{}, {}] is {}: an action chunk must be finite",
            i / dim,
            i % dim,
            values[i]
        )),
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

/// The bank on the wire: each connection of [`grasp_openpi::Server`] is a
/// [`Connection`].
impl PolicySession for Connection {
    type Error = CallError;

    fn call(
        &mut self,
        request: Value,
    ) -> impl std::future::Future<Output = Result<Value, CallError>> + Send {
        Connection::call(self, request)
    }

    fn record_total(&mut self, total: Duration) {
        Connection::record_total(self, total);
    }

    fn end(&mut self) -> impl std::future::Future<Output = ()> + Send {
        Connection::end(self)
    }
}
