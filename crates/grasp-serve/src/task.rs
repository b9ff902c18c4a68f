//! The task as a policy: a bank backend whose every run is one whole task.
//!
//! `grasp serve` is a policy bank with a single skill, `grasp_task`, served by
//! [`TaskBackend`] (so the bank's wire, codec, key, size, time and connection rules
//! apply unchanged). The bank starts a run at a connection's first request (and on
//! `restart: true`, and after a task ended): [`TaskBackend::start`] spawns a task
//! thread running today's [`Orchestrator`] over a [`RobotEnv`]; each request of
//! the robot goes to that thread and its answer comes back as the reply. The bank
//! cancels the run when the robot leaves, goes silent past the server's idle
//! timeout, or sends a request that fails; the thread then stops at its next await.

use crate::env::{Abort, Answer, AnswerTx, Request, RobotEnv};
use crate::frames::{FrameParser, FRAMES_KEY, FRAME_KEY};
use crate::perception::ServedPerception;
use crate::status::{outcome_word, result_value, Phase, Status};
use grasp_bank::{
    Backend, BackendError, BackendSpec, Bank, BankBuilder, BankConfig, BankError, BoxFuture,
    Client, ClientConfig, NdArray, Session, SkillSpec, Step, Value,
};
use grasp_core::Vocab;
use grasp_domain::Domain;
use grasp_run::goal::{run_goal_instances, GoalAtom};
use grasp_run::orchestrator::skills_for;
use grasp_run::{ActionOutcome, Orchestrator, RunConfig, TaskAction};
use std::sync::{Arc, Mutex};

/// The name of the one skill of `grasp serve`'s bank.
pub const TASK_SKILL: &str = "grasp_task";

/// What the served policy does.
#[derive(Debug, Clone)]
pub enum Task {
    /// Reproduce these actions in order (a report of `grasp learn`).
    Actions(Vec<TaskAction>),
    /// Goal mode: reach `goal` with the learned `domain`, replanning up to
    /// `replans` times.
    Goal {
        /// The learned domain.
        domain: Domain,
        /// The goal relations, objects by class.
        goal: Vec<GoalAtom>,
        /// Plans after the first when a step fails.
        replans: u32,
    },
}

/// How to serve a task.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// The task.
    pub task: Task,
    /// The policy bank with the skills (`grasp bank serve`, or one in-process).
    pub bank_url: String,
    /// Its API key, when it needs one.
    pub bank_api_key: Option<String>,
    /// The orchestrator's parameters.
    pub run: RunConfig,
    /// The robot's control rate (steps per second): times frames without `t`, and
    /// the live graph's notion of "recent".
    pub fps: f64,
    /// The usual action chunk length, for the metadata (chunks may be shorter; hold
    /// replies are empty).
    pub horizon: usize,
    /// More object classes for the live graph than the task names (goal mode: the
    /// classes the plan may need to see).
    pub classes: Vec<String>,
    /// Observation keys the skills need besides the frames (`state`, camera
    /// images...), announced in the metadata.
    pub observation_keys: Vec<String>,
    /// Longest time of one task, in seconds (the bank's time limit of a run).
    pub max_task_seconds: f64,
}

/// Why `grasp serve` could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The skills' bank could not be reached.
    #[error("the policy bank with the skills at {url}: {source}")]
    Skills {
        /// Its URL.
        url: String,
        /// Why.
        #[source]
        source: grasp_bank::ClientError,
    },
    /// The skills' bank has no skill.
    #[error("the policy bank at {0} lists no skill in its metadata (a plain openpi server?): grasp serve needs a bank with skill signatures")]
    NoSkills(String),
    /// Building the served bank failed.
    #[error(transparent)]
    Bank(#[from] BankError),
}

/// The vocabulary the live graph of every task starts with (frames are read
/// against it; other names are dropped).
fn task_vocab(cfg: &ServeConfig) -> Vocab {
    let mut v = Vocab::default();
    let p = &cfg.run.perception;
    for c in p
        .agent_classes
        .iter()
        .chain(&p.qsr.agent_classes)
        .chain(p.qsr.reference_class.iter())
        .chain(&cfg.classes)
    {
        v.classes.intern(c);
    }
    // The predicates the task names, so the relations a robot sends in its frames
    // reach the live graph. The vocabulary folds spellings of one PDDL name, so the
    // domain's `right_of` also stands for `right of`, the spelling of scene-graph
    // models' predicate lists.
    match &cfg.task {
        Task::Actions(actions) => {
            for a in actions {
                for atom in std::iter::once(&a.trigger)
                    .chain(&a.pre)
                    .chain(&a.add)
                    .chain(&a.del)
                {
                    v.predicates.intern(&atom.predicate);
                }
                for o in a.objects.values() {
                    v.classes.intern(&o.class);
                }
            }
        }
        Task::Goal { goal, domain, .. } => {
            for g in goal {
                v.predicates.intern(&g.predicate);
                v.classes.intern(&g.subject.class);
                v.classes.intern(&g.object.class);
            }
            for d in &domain.predicates {
                v.predicates.intern(&d.name);
            }
        }
    }
    v
}

/// The served bank: one skill, [`TASK_SKILL`], whose runs are tasks. It connects
/// to the skills' bank once to read their signatures, so the metadata can list each
/// action with the skills it maps to.
pub async fn task_bank(cfg: ServeConfig) -> Result<Bank, ServeError> {
    task_bank_with(cfg, None).await
}

/// [`task_bank`] with perception on the server: requests with a camera image and
/// no frame get the frame `perception`'s model sees ([`crate::perception`]).
pub async fn task_bank_with(
    cfg: ServeConfig,
    perception: Option<ServedPerception>,
) -> Result<Bank, ServeError> {
    let client = Client::connect(
        &cfg.bank_url,
        ClientConfig {
            api_key: cfg.bank_api_key.clone(),
            ..ClientConfig::default()
        },
    )
    .await
    .map_err(|source| ServeError::Skills {
        url: cfg.bank_url.clone(),
        source,
    })?;
    let skills = client.skills();
    drop(client);
    if skills.is_empty() {
        return Err(ServeError::NoSkills(cfg.bank_url.clone()));
    }
    let action_dim = skills.iter().map(|s| s.action_dim).max().unwrap_or(6);
    let task = match &cfg.task {
        Task::Actions(actions) => Value::map([
            ("mode", Value::from("actions")),
            (
                "actions",
                Value::Array(
                    actions
                        .iter()
                        .enumerate()
                        .map(|(i, a)| {
                            let (plan, err) = match skills_for(&skills, a) {
                                Ok(p) => (p, None),
                                Err(e) => (Vec::new(), Some(e)),
                            };
                            Value::map([
                                ("index", Value::from(i as i64)),
                                ("action", Value::from(a.describe().as_str())),
                                (
                                    "skills",
                                    Value::Array(
                                        plan.iter().map(|s| Value::from(s.as_str())).collect(),
                                    ),
                                ),
                                ("error", err.map_or(Value::Nil, Value::Str)),
                            ])
                        })
                        .collect(),
                ),
            ),
        ]),
        Task::Goal { goal, replans, .. } => Value::map([
            ("mode", Value::from("goal")),
            (
                "goal",
                Value::Array(
                    goal.iter()
                        .map(|g| {
                            Value::from(
                                format!("{}({}, {})", g.predicate, g.subject.class, g.object.class)
                                    .as_str(),
                            )
                        })
                        .collect(),
                ),
            ),
            ("replans", Value::from(*replans as i64)),
        ]),
    };
    let mut keys: Vec<Value> = vec![Value::from(FRAMES_KEY), Value::from(FRAME_KEY)];
    keys.extend(cfg.observation_keys.iter().map(|k| Value::from(k.as_str())));
    if let Some(p) = &perception {
        if !cfg.observation_keys.contains(&p.image_key) {
            keys.push(Value::from(p.image_key.as_str()));
        }
    }
    let mut spec = SkillSpec::new(
        TASK_SKILL,
        "Perform the learned task (GraSP-VLA Phase II: every action with its skills)",
    );
    spec.backend = BackendSpec::kind("grasp-task");
    spec.action_dim = action_dim;
    spec.limits.max_steps = u32::MAX;
    spec.limits.max_seconds = cfg.max_task_seconds;
    let horizon = cfg.horizon;
    let fps = cfg.fps;
    let mut vocab = task_vocab(&cfg);
    for p in perception.iter().flat_map(|p| &p.predicates) {
        vocab.predicates.intern(p);
    }
    let backend = Arc::new(TaskBackend {
        vocab,
        action_dim,
        cfg: Arc::new(cfg),
        perception,
    });
    BankBuilder::new()
        .config(BankConfig {
            single_policy: true,
            ..BankConfig::default()
        })
        .skill(spec, backend)
        .metadata("task", task)
        .metadata("observation_keys", Value::Array(keys))
        .metadata("action_dim", Value::from(action_dim as i64))
        .metadata("action_horizon", Value::from(horizon as i64))
        .metadata("fps", Value::from(fps))
        .metadata(
            "skill_bank",
            Value::Array(
                skills
                    .iter()
                    .map(|s| Value::from(s.name.as_str()))
                    .collect(),
            ),
        )
        .build()
        .await
        .map_err(ServeError::from)
}

/// The backend of [`TASK_SKILL`] (module docs).
pub struct TaskBackend {
    cfg: Arc<ServeConfig>,
    vocab: Vocab,
    action_dim: usize,
    perception: Option<ServedPerception>,
}

impl Backend for TaskBackend {
    fn start<'a>(
        &'a self,
        _skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        Box::pin(async move {
            let (req_tx, req_rx) = std::sync::mpsc::channel::<Request>();
            let (ans_tx, ans_rx) = tokio::sync::mpsc::unbounded_channel();
            let abort = Arc::new(Abort::default());
            let env = RobotEnv::new(
                req_rx,
                ans_tx.clone(),
                Arc::new(Mutex::new(Status::new(0))),
                abort.clone(),
                self.vocab.clone(),
                self.cfg.fps,
                self.action_dim,
            );
            let cfg = self.cfg.clone();
            let dim = self.action_dim;
            let a = abort.clone();
            std::thread::Builder::new()
                .name("grasp-task".into())
                .spawn(move || task_thread(cfg, env, ans_tx, a, dim))
                .map_err(|e| BackendError::Other(Box::new(e)))?;
            Ok(Box::new(TaskSession {
                tx: Some(req_tx),
                rx: ans_rx,
                parser: FrameParser::new(self.vocab.clone(), self.cfg.fps),
                abort,
                perception: self.perception.clone(),
            }) as Box<dyn Session>)
        })
    }

    fn describe(&self) -> String {
        format!("grasp task over the skills at {}", self.cfg.bank_url)
    }
}

/// One task on one connection: requests to the task thread, its answers back.
struct TaskSession {
    tx: Option<std::sync::mpsc::Sender<Request>>,
    rx: tokio::sync::mpsc::UnboundedReceiver<Result<Answer, String>>,
    parser: FrameParser,
    abort: Arc<Abort>,
    perception: Option<ServedPerception>,
}

impl Drop for TaskSession {
    fn drop(&mut self) {
        self.tx = None;
        self.abort.set();
    }
}

impl Session for TaskSession {
    fn infer<'a>(
        &'a mut self,
        observation: &'a Value,
    ) -> BoxFuture<'a, Result<Step, BackendError>> {
        Box::pin(async move {
            let perceived = match &self.perception {
                Some(p) => p
                    .complete(observation, self.parser.next_index())
                    .await
                    .map_err(BackendError::BadObservation)?,
                None => None,
            };
            let frames = match &perceived {
                Some(rec) => self.parser.parse_record(rec),
                None => self.parser.parse(observation),
            }
            .map_err(BackendError::BadObservation)?;
            let tx = self
                .tx
                .as_ref()
                .ok_or_else(|| BackendError::Policy("the task is over".into()))?;
            tx.send(Request {
                obs: observation.clone(),
                frames,
            })
            .map_err(|_| BackendError::Policy("the task thread ended".into()))?;
            match self.rx.recv().await {
                Some(Ok(a)) => {
                    let mut step = Step::actions(a.actions);
                    step.extra.push(("grasp".into(), a.grasp));
                    if a.done {
                        step.done = Some("task_done".into());
                        self.tx = None;
                    }
                    Ok(step)
                }
                Some(Err(e)) => {
                    self.tx = None;
                    Err(BackendError::Policy(e))
                }
                None => Err(BackendError::Policy(
                    "the task thread ended without an answer".into(),
                )),
            }
        })
    }

    fn cancel(&mut self) -> BoxFuture<'_, ()> {
        self.tx = None;
        self.abort.set();
        Box::pin(async {})
    }
}

/// The task thread: waits for the first request, runs the orchestrator over the
/// robot, answers the last request with the task's end.
fn task_thread(
    cfg: Arc<ServeConfig>,
    mut env: RobotEnv,
    tx: AnswerTx,
    abort: Arc<Abort>,
    dim: usize,
) {
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            let _ = tx.send(Err(format!("cannot start the task's runtime: {e}")));
            return;
        }
    };
    if !env.next_request() {
        return;
    }
    let status = env.status_handle();
    let fail = |m: String| {
        let _ = tx.send(Err(m));
    };
    let body = async {
        let client = Client::connect(
            &cfg.bank_url,
            ClientConfig {
                api_key: cfg.bank_api_key.clone(),
                ..ClientConfig::default()
            },
        )
        .await
        .map_err(|e| format!("the policy bank with the skills at {}: {e}", cfg.bank_url))?;
        let mut o = Orchestrator::new(env, client, cfg.run.clone()).map_err(|e| e.to_string())?;
        let (results, summary) = match &cfg.task {
            Task::Actions(actions) => {
                lock(&status).actions = actions.len();
                let mut results = Vec::with_capacity(actions.len());
                for (i, a) in actions.iter().enumerate() {
                    {
                        let mut s = lock(&status);
                        s.action = Some(i);
                        s.skill = None;
                        s.attempt = 0;
                        s.phase = Phase::CheckingPreconditions;
                    }
                    let r = o.run_action(i, a).await;
                    lock(&status).last = Some(result_value(&r));
                    results.push(r);
                }
                let done = results
                    .iter()
                    .filter(|r| r.outcome == ActionOutcome::Done)
                    .count();
                let summary = Value::map([
                    (
                        "outcome",
                        Value::from(if done == results.len() {
                            "done"
                        } else {
                            "failed"
                        }),
                    ),
                    (
                        "message",
                        Value::from(format!("{done}/{} actions done", results.len()).as_str()),
                    ),
                ]);
                (results, summary)
            }
            Task::Goal {
                domain,
                goal,
                replans,
            } => {
                lock(&status).phase = Phase::CheckingPreconditions;
                let r = run_goal_instances(&mut o, domain, goal, *replans).await;
                let reached = r.outcome == grasp_run::goal::GoalOutcome::Reached;
                let summary = Value::map([
                    (
                        "outcome",
                        Value::from(if reached { "done" } else { "failed" }),
                    ),
                    ("message", Value::from(r.outcome.to_string().as_str())),
                    ("plans", Value::from(r.plans as i64)),
                ]);
                (r.steps, summary)
            }
        };
        let mut s = lock(&status);
        s.phase = Phase::Done;
        s.action = None;
        s.skill = None;
        let mut grasp = s.to_value(None);
        grasp.insert("task", summary);
        grasp.insert(
            "results",
            Value::Array(results.iter().map(result_value).collect()),
        );
        grasp.insert(
            "outcomes",
            Value::Array(
                results
                    .iter()
                    .map(|r| Value::from(outcome_word(&r.outcome)))
                    .collect(),
            ),
        );
        Ok::<Value, String>(grasp)
    };
    let outcome = rt.block_on(async {
        tokio::select! {
            biased;
            _ = abort.wait() => None,
            r = body => Some(r),
        }
    });
    match outcome {
        None => {}
        Some(Ok(grasp)) => {
            let _ = tx.send(Ok(Answer {
                actions: NdArray::filled_f32(0, dim, 0.0),
                grasp,
                done: true,
            }));
        }
        Some(Err(m)) => fail(m),
    }
}

fn lock(s: &Mutex<Status>) -> std::sync::MutexGuard<'_, Status> {
    s.lock().unwrap_or_else(|p| p.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::FrameParser;

    #[test]
    fn relations_the_robot_sends_with_the_tasks_predicates_are_kept() {
        let line = serde_json::json!({
            "trigger": {"subject": "hand_1", "predicate": "holding", "object": "cup_4"},
            "start_frame": 10, "end_frame": 40, "emitted_frame": 50, "confidence": 0.9,
            "pre": [{"subject": "cup_4", "predicate": "on", "object": "tray_2"}],
            "add": [{"subject": "cup_4", "predicate": "right_of", "object": "tray_2"}],
            "del": [{"subject": "cup_4", "predicate": "on", "object": "tray_2"}],
            "objects": {
                "hand_1": {"id": 1, "class": "hand", "kind": "agent"},
                "cup_4": {"id": 4, "class": "cup", "kind": "movable"},
                "tray_2": {"id": 2, "class": "tray", "kind": "static"}
            }
        });
        let actions = TaskAction::from_json(&line.to_string()).unwrap();
        let cfg = ServeConfig {
            task: Task::Actions(actions),
            bank_url: String::new(),
            bank_api_key: None,
            run: grasp_run::RunConfig::default(),
            fps: 30.0,
            horizon: 50,
            classes: Vec::new(),
            observation_keys: Vec::new(),
            max_task_seconds: 60.0,
        };
        let mut parser = FrameParser::new(task_vocab(&cfg), 30.0);
        let frame = serde_json::json!({"frame": 0, "objects": [
            {"id": 2, "label": "tray", "box": [0, 0, 100, 100], "score": 0.9},
            {"id": 4, "label": "cup", "box": [110, 0, 150, 40], "score": 0.9}
        ], "relations": [
            {"subject": 4, "object": 2, "predicate": "right of", "score": 0.8},
            {"subject": 4, "object": 2, "predicate": "on", "score": 0.7},
            {"subject": 4, "object": 2, "predicate": "under", "score": 0.9}
        ]});
        let obs = Value::map([(
            crate::frames::FRAME_KEY,
            Value::from(frame.to_string().as_str()),
        )]);
        let frames = parser.parse(&obs).unwrap();
        let vocab = task_vocab(&cfg);
        let mut kept: Vec<String> = frames[0]
            .relations
            .iter()
            .filter_map(|r| match r.scores {
                grasp_core::RelScores::Single { predicate, .. } => {
                    Some(vocab.predicate_name(predicate).to_owned())
                }
                grasp_core::RelScores::Dist(_) => None,
            })
            .collect();
        kept.sort();
        // `under` names nothing of the task and is dropped; the other two are kept,
        // the robot's `right of` as the task's `right_of`.
        assert_eq!(kept, ["on", "right_of"]);
    }
}
