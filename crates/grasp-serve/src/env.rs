//! [`RobotEnv`]: the orchestrator's [`Environment`] when the robot drives.
//!
//! The orchestrator pulls (observe, act, hold); the robot pushes requests. The
//! bridge keeps exactly one robot request unanswered while the orchestrator
//! computes: `act(rows)` answers it with that chunk and returns the frames the next
//! request carries; `hold(n)` answers with an empty chunk and `grasp.hold = k`
//! until `n` frames have come in; `observe()` is the latest request. When the robot
//! leaves (the bank drops the task's session), every call returns at once with no
//! frame and the task thread drops the orchestrator at its next await.

use crate::status::{Phase, Status};
use grasp_core::{Frame, Vocab};
use grasp_openpi::{NdArray, Value};
use grasp_run::{Environment, Observation};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use tokio::sync::mpsc::UnboundedSender;
use tokio::sync::Notify;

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

/// The task's end of the robot's requests: an error text ends the task.
pub(crate) type AnswerTx = UnboundedSender<Result<Answer, String>>;

/// Set when the robot is gone: the environment stops waiting, the task thread
/// stops the orchestrator.
#[derive(Debug, Default)]
pub(crate) struct Abort {
    flag: AtomicBool,
    notify: Notify,
}

impl Abort {
    pub fn set(&self) {
        self.flag.store(true, Ordering::SeqCst);
        self.notify.notify_one();
    }
    pub fn is_set(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }
    pub async fn wait(&self) {
        if !self.is_set() {
            self.notify.notified().await;
        }
    }
}

/// The robot behind [`Environment`], request by request (module docs).
pub struct RobotEnv {
    rx: Receiver<Request>,
    tx: AnswerTx,
    status: Arc<Mutex<Status>>,
    abort: Arc<Abort>,
    latest: Value,
    pending: Vec<Frame>,
    vocab: Vocab,
    fps: f64,
    action_dim: usize,
}

impl RobotEnv {
    pub(crate) fn new(
        rx: Receiver<Request>,
        tx: AnswerTx,
        status: Arc<Mutex<Status>>,
        abort: Arc<Abort>,
        vocab: Vocab,
        fps: f64,
        action_dim: usize,
    ) -> RobotEnv {
        RobotEnv {
            rx,
            tx,
            status,
            abort,
            latest: Value::Map(Vec::new()),
            pending: Vec::new(),
            vocab,
            fps,
            action_dim,
        }
    }

    /// Waits for the robot's next request; false when it is gone.
    pub(crate) fn next_request(&mut self) -> bool {
        if self.abort.is_set() {
            return false;
        }
        match self.rx.recv() {
            Ok(r) => {
                self.latest = r.obs;
                self.pending.extend(r.frames);
                true
            }
            Err(_) => {
                self.abort.set();
                false
            }
        }
    }

    /// The status shared with the task thread.
    pub(crate) fn status_handle(&self) -> Arc<Mutex<Status>> {
        self.status.clone()
    }

    fn status(&self) -> std::sync::MutexGuard<'_, Status> {
        self.status.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Answers the pending request, then waits for the next; false when the robot
    /// is gone.
    fn answer(&mut self, actions: NdArray, hold: Option<usize>) -> bool {
        if self.abort.is_set() {
            return false;
        }
        let grasp = self.status().to_value(hold);
        let sent = self.tx.send(Ok(Answer {
            actions,
            grasp,
            done: false,
        }));
        if sent.is_err() {
            self.abort.set();
            return false;
        }
        self.next_request()
    }
}

impl Environment for RobotEnv {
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

    fn act(&mut self, rows: &[Vec<f32>]) -> Vec<Frame> {
        if !rows.is_empty() {
            self.status().phase = Phase::Acting;
            let dim = rows[0].len();
            let flat: Vec<f32> = rows
                .iter()
                .flat_map(|r| r.iter().copied().chain(std::iter::repeat(0.0)).take(dim))
                .collect();
            let chunk = NdArray::from_slice(vec![rows.len(), dim], &flat)
                .unwrap_or_else(|_| NdArray::filled_f32(0, self.action_dim, 0.0));
            self.answer(chunk, None);
        }
        std::mem::take(&mut self.pending)
    }

    fn hold(&mut self, frames: usize) -> Vec<Frame> {
        {
            let mut s = self.status();
            if s.phase == Phase::Acting {
                s.phase = Phase::Settling;
            }
        }
        let mut out = std::mem::take(&mut self.pending);
        while out.len() < frames {
            let empty = NdArray::filled_f32(0, self.action_dim, 0.0);
            if !self.answer(empty, Some(frames - out.len())) {
                break;
            }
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
}
