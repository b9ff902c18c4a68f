//! [`RobotEnv`]: the orchestrator's environment when the robot drives.
//!
//! The orchestrator pulls (observe, act, hold); the robot pushes requests. The
//! bridge keeps exactly one robot request unanswered while the orchestrator
//! computes: `act(rows)` answers it with that chunk and completes when the next
//! request brings its frames; `hold(n)` answers with an empty chunk and
//! `grasp.hold = k` until `n` frames have come in; `observe()` is the latest request.
//!
//! The environment and its connection share one exchange: the connection puts
//! the robot's request there and polls the task ([`crate::task`]) until the task
//! puts its answer there (or ends). The task is polled by its connection only, on
//! the server's runtime, and only while a request is pending, so waiting for the
//! next request needs no waker: the next poll comes with it. When the robot
//! leaves, the connection drops the task where it waits.

use crate::status::{Phase, Status};
use grasp_core::{Frame, Vocab};
use grasp_openpi::{NdArray, Value};
use grasp_orchestrator::{AsyncEnvironment, Observation, SkillCall, SkillTarget};
use std::sync::{Arc, Mutex};
use std::task::Poll;

/// One robot request, its frames already read and checked.
#[derive(Debug)]
pub(crate) struct Request {
    pub obs: Value,
    pub frames: Vec<Frame>,
}

/// One answer of the task to the robot's pending request.
#[derive(Debug)]
pub(crate) struct Answer {
    pub actions: NdArray,
    pub grasp: Value,
    pub done: bool,
}

/// The robot's pending request (put by the connection, taken by the environment)
/// and the task's answer to it (put by the environment, taken by the connection).
#[derive(Debug, Default)]
pub(crate) struct Exchange {
    pub request: Option<Request>,
    pub answer: Option<Answer>,
}

/// The exchange shared by a connection and its task.
pub(crate) type SharedExchange = Arc<Mutex<Exchange>>;

/// Locks, whether or not a panic poisoned the lock (the data stays consistent:
/// each field is replaced whole).
pub(crate) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The robot behind [`AsyncEnvironment`], request by request (module docs).
pub struct RobotEnv {
    exchange: SharedExchange,
    status: Arc<Mutex<Status>>,
    latest: Value,
    pending: Vec<Frame>,
    vocab: Vocab,
    fps: f64,
    action_dim: usize,
}

impl RobotEnv {
    pub(crate) fn new(
        exchange: SharedExchange,
        status: Arc<Mutex<Status>>,
        vocab: Vocab,
        fps: f64,
        action_dim: usize,
    ) -> RobotEnv {
        RobotEnv {
            exchange,
            status,
            latest: Value::Map(Vec::new()),
            pending: Vec::new(),
            vocab,
            fps,
            action_dim,
        }
    }

    /// Waits for the robot's next request (module docs: the connection polls the
    /// task again when it has put one).
    pub(crate) async fn next_request(&mut self) {
        let exchange = &self.exchange;
        let r = std::future::poll_fn(|_| match lock(exchange).request.take() {
            Some(r) => Poll::Ready(r),
            None => Poll::Pending,
        })
        .await;
        self.latest = r.obs;
        self.pending.extend(r.frames);
    }

    /// The status shared with the task.
    pub(crate) fn status_handle(&self) -> Arc<Mutex<Status>> {
        self.status.clone()
    }

    fn status(&self) -> std::sync::MutexGuard<'_, Status> {
        lock(&self.status)
    }

    /// Answers the pending request, then waits for the next.
    async fn answer(&mut self, actions: NdArray, hold: Option<usize>) {
        let grasp = self.status().to_value(hold);
        lock(&self.exchange).answer = Some(Answer {
            actions,
            grasp,
            done: false,
        });
        self.next_request().await;
    }
}

impl AsyncEnvironment for RobotEnv {
    fn observe(&mut self) -> Observation {
        let mut obs = Observation::default();
        if let Value::Map(entries) = &self.latest {
            for (k, v) in entries {
                let Some(k) = k.as_str() else { continue };
                if k.starts_with("grasp/") {
                    continue;
                }
                if k == "state" {
                    if let Some(s) = v.as_ndarray().and_then(|a| a.to_f64_vec()) {
                        obs.state = s.into_iter().map(|x| x as f32).collect();
                        continue;
                    }
                }
                obs.extra.push((k.to_owned(), v.clone()));
            }
        }
        obs
    }

    async fn act(&mut self, rows: &[Vec<f32>]) -> Vec<Frame> {
        if !rows.is_empty() {
            self.status().phase = Phase::Acting;
            let dim = rows[0].len();
            let flat: Vec<f32> = rows
                .iter()
                .flat_map(|r| r.iter().copied().chain(std::iter::repeat(0.0)).take(dim))
                .collect();
            let chunk = NdArray::from_slice(vec![rows.len(), dim], &flat)
                .unwrap_or_else(|_| NdArray::filled_f32(0, self.action_dim, 0.0));
            self.answer(chunk, None).await;
        }
        std::mem::take(&mut self.pending)
    }

    async fn hold(&mut self, frames: usize) -> Vec<Frame> {
        {
            let mut s = self.status();
            if s.phase == Phase::Acting {
                s.phase = Phase::Settling;
            }
        }
        let mut out = std::mem::take(&mut self.pending);
        while out.len() < frames {
            let empty = NdArray::filled_f32(0, self.action_dim, 0.0);
            self.answer(empty, Some(frames - out.len())).await;
            out.append(&mut self.pending);
        }
        out
    }

    fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    fn fps(&self) -> f64 {
        self.fps
    }

    fn skill_started(&mut self, skill: &str, attempt: u32) {
        let mut s = self.status();
        s.skill = Some(skill.to_owned());
        s.attempt = attempt;
        s.phase = Phase::Acting;
    }

    fn skill_target(&mut self, _target: &SkillTarget) {}

    fn skill_ended(&mut self, call: &SkillCall) {
        self.status().last_skill = Some(Value::map([
            ("skill", Value::from(call.skill.as_str())),
            ("attempt", Value::from(i64::from(call.attempt))),
            ("done_reason", Value::from(call.done_reason.as_str())),
            ("effects_seen", Value::Bool(call.effects_seen)),
            ("robot_seconds", Value::Float(call.robot_seconds)),
        ]));
    }
}
