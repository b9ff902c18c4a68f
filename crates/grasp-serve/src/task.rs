//! The task as a policy: every connection's task is one whole task.
//!
//! `grasp serve` is a [`Policy`] of the openpi wire ([`grasp_openpi::Server`] serves
//! it, with its key, size, time and connection rules). Its metadata lists the task
//! and the one policy it is on the wire, `grasp_task` ([`TASK_SKILL`], in the same
//! `skills` form as a bank's). Each connection is a [`TaskConnection`]: its first
//! request (and one with `restart: true`) starts a task; after the reply that says
//! `done`, a request without `restart: true` is refused ([`CallError::TaskOver`]:
//! a robot that ignores `done` stops rather than doing the task again). A task is
//! today's [`Orchestrator`] over a [`RobotEnv`]; each request of the robot is
//! handed to the task, which runs on the connection's own tokio task until it
//! answers (a chunk, a hold, or the task's end). No thread and no runtime of its
//! own: the orchestrator's awaits are the robot's next request and the skills'
//! bank. The task is dropped where it waits when the robot leaves, goes silent past
//! the server's idle timeout, sends a request that fails, or the task's time is up.
//!
//! Polled in place rather than spawned as a tokio task of its own: on a served
//! episode (`grasp serve --sim`, 220 requests) under callgrind, a spawned task cost
//! about 1.7% more instructions in all than polling in place, and saved none.
//!
//! The reply map is a bank's, so a client of the bank reads it as it reads a
//! skill's: `actions` (`[horizon, dim]` f32), `done`, `done_reason` (`task_done`,
//! `time_limit`, nil), `skill` (`grasp_task`), `step` (the request's number in the
//! task), `server_timing` (`infer_ms`, `prev_total_ms`) and `grasp` ([`Status`]).
//! A request may name the policy (`skill: "grasp_task"`; another name is an error
//! listing it); a `prompt` is not read (the task is the only one).

use crate::env::{lock, Answer, Request, RobotEnv, SharedExchange};
use crate::frames::{FrameParser, FRAMES_KEY, FRAME_KEY};
use crate::perception::ServedPerception;
use crate::status::{outcome_word, result_value, Phase, Status};
use grasp_bank::bounds::check_chunk;
use grasp_bank::{
    take_restart, take_skill, BackendSpec, BadKey, ClientSkills, MatchError, RegistryError,
    SkillSpec,
};
use grasp_core::Vocab;
use grasp_domain::Domain;
use grasp_openpi::value::shape_text;
use grasp_openpi::{Client, ClientConfig, NdArray, Policy, PolicySession, Value};
use grasp_orchestrator::goal::{run_goal_instances, GoalAtom};
use grasp_orchestrator::orchestrator::skills_for;
use grasp_orchestrator::{ActionOutcome, Orchestrator, RunConfig, TaskAction};
use std::future::Future;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::Poll;
use std::time::{Duration, Instant};

/// The name of the served task on the wire: the one entry of the metadata's
/// `skills`, and every reply's `skill`.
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
    /// Longest time of one task, in seconds (a task that runs longer is cut: its reply
    /// says `done`, `time_limit`).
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
        source: grasp_openpi::ClientError,
    },
    /// The skills' bank has no skill.
    #[error("the policy bank at {0} lists no skill in its metadata (a plain openpi server?): grasp serve needs a bank with skill signatures")]
    NoSkills(String),
    /// The task's entry in the metadata is invalid (`max_task_seconds` out of
    /// bounds, an action wider than the bank's bound...), in the skill registry's
    /// words.
    #[error(transparent)]
    Task(#[from] RegistryError),
}

/// Why a request failed. Sent to the robot as the error text (then close 1011),
/// in the words of the bank's own errors.
#[derive(Debug, thiserror::Error)]
pub enum CallError {
    /// A key the server reads has the wrong type.
    #[error(transparent)]
    BadKey(#[from] BadKey),
    /// `skill` names another policy than [`TASK_SKILL`].
    #[error(transparent)]
    Match(#[from] MatchError),
    /// A request after the task's `done` reply without `restart: true`: the robot
    /// ignored `done`. Refused rather than starting the task again, so a robot loop
    /// that does not stop at `done` stops here instead of repeating the task.
    #[error("the task on this connection is over (done_reason {reason}): stop at `done`, or send `restart: true` to start a new task")]
    TaskOver {
        /// The `done_reason` of the last reply (`task_done`, `time_limit`, `step_limit`).
        reason: &'static str,
    },
    /// The task failed (the task then ends).
    #[error("skill {:?} ({describe}): {source}", TASK_SKILL)]
    Task {
        /// The served task in a few words (where its skills are).
        describe: String,
        /// Why.
        #[source]
        source: TaskFailure,
    },
}

/// Why the task failed a request.
#[derive(Debug, thiserror::Error)]
pub enum TaskFailure {
    /// The request's frames or camera image are wrong (the frame reader's or the
    /// perception's words).
    #[error("bad observation: {0}")]
    BadObservation(String),
    /// The task itself failed (the skills' bank is gone, a chunk out of bounds...).
    #[error("policy failed: {0}")]
    Failed(String),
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

/// The served task (module docs): built by [`task_policy`], served by
/// [`grasp_openpi::Server`].
pub struct TaskPolicy {
    cfg: Arc<ServeConfig>,
    vocab: Vocab,
    action_dim: usize,
    perception: Option<ServedPerception>,
    limit: Duration,
    describe: String,
    metadata: Value,
}

impl std::fmt::Debug for TaskPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaskPolicy")
            .field("skills", &self.cfg.bank_url)
            .field("action_dim", &self.action_dim)
            .finish()
    }
}

/// The served task: it connects to the skills' bank once to read their
/// signatures, so the metadata can list each action with the skills it maps to.
///
/// # Errors
///
/// [`ServeError::Skills`] when the bank cannot be reached, [`ServeError::NoSkills`]
/// when it lists none, [`ServeError::Task`] when `max_task_seconds` is out of bounds.
pub async fn task_policy(cfg: ServeConfig) -> Result<TaskPolicy, ServeError> {
    task_policy_with(cfg, None).await
}

/// [`task_policy`] with perception on the server: requests with a camera image and
/// no frame get the frame `perception`'s model sees ([`crate::perception`]).
///
/// # Errors
///
/// As [`task_policy`].
pub async fn task_policy_with(
    cfg: ServeConfig,
    perception: Option<ServedPerception>,
) -> Result<TaskPolicy, ServeError> {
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
                                (
                                    "error",
                                    err.map_or(Value::Nil, |e| Value::Str(e.to_string())),
                                ),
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
    // The task's entry in `skills`, as a bank lists a skill: clients that read a
    // bank's metadata read this one too.
    let mut spec = SkillSpec::new(
        TASK_SKILL,
        "Perform the learned task (GraSP-VLA Phase II: every action with its skills)",
    );
    spec.backend = BackendSpec::kind("grasp-task");
    spec.action_dim = action_dim;
    spec.limits.max_steps = u32::MAX;
    spec.limits.max_seconds = cfg.max_task_seconds;
    spec.validate()?;
    let mut vocab = task_vocab(&cfg);
    for p in perception.iter().flat_map(|p| &p.predicates) {
        vocab.predicates.intern(p);
    }
    let metadata = Value::map([
        ("server", Value::from("grasp-bank")),
        ("version", Value::from(env!("CARGO_PKG_VERSION"))),
        ("protocol", Value::from("openpi")),
        ("skills", Value::Array(vec![spec.to_value()])),
        ("task", task),
        ("observation_keys", Value::Array(keys)),
        ("action_dim", Value::from(action_dim as i64)),
        ("action_horizon", Value::from(cfg.horizon as i64)),
        ("fps", Value::from(cfg.fps)),
        ("perception", perception_value(&cfg.run.perception)),
        (
            "skill_bank",
            Value::Array(
                skills
                    .iter()
                    .map(|s| Value::from(s.name.as_str()))
                    .collect(),
            ),
        ),
    ]);
    Ok(TaskPolicy {
        describe: format!("grasp task over the skills at {}", cfg.bank_url),
        limit: Duration::from_secs_f64(spec.limits.max_seconds),
        vocab,
        action_dim,
        cfg: Arc::new(cfg),
        perception,
        metadata,
    })
}

impl TaskPolicy {
    /// The metadata map sent on every connect: `server`, `version`, `protocol`,
    /// `skills` (the task's one entry, [`TASK_SKILL`]), `task` (the actions with the
    /// skills each maps to, or the goal), `observation_keys`, `action_dim`,
    /// `action_horizon`, `fps`, `skill_bank` (the skills' names).
    pub fn metadata(&self) -> &Value {
        &self.metadata
    }
}

impl Policy for TaskPolicy {
    type Session = TaskConnection;

    fn metadata(&self) -> &Value {
        &self.metadata
    }

    fn connect(self: &Arc<Self>) -> TaskConnection {
        TaskConnection {
            policy: self.clone(),
            run: None,
            prev_total: None,
            over: None,
        }
    }
}

/// One robot's connection: at most one task at a time (module docs).
pub struct TaskConnection {
    policy: Arc<TaskPolicy>,
    run: Option<Run>,
    prev_total: Option<Duration>,
    /// The `done_reason` of the reply that ended the last task, until `restart`.
    over: Option<&'static str>,
}

/// A task in progress on a connection.
struct Run {
    task: TaskRun,
    started: Instant,
    steps: u32,
}

/// The orchestrator's future: the task's end (the last reply's `grasp`) or why it
/// failed.
type TaskBody = Pin<Box<dyn Future<Output = Result<Value, String>> + Send>>;

/// One task: the robot's requests go to the orchestrator through the exchange.
struct TaskRun {
    exchange: SharedExchange,
    /// `None` once the task ended.
    body: Option<TaskBody>,
    parser: FrameParser,
}

impl TaskConnection {
    /// Runs one request (an observation map) and returns the reply map.
    ///
    /// # Errors
    ///
    /// [`CallError`]: a `skill` or `restart` key of the wrong type, another
    /// policy's name, or the task failed (it is then over).
    pub async fn call(&mut self, mut obs: Value) -> Result<Value, CallError> {
        match take_skill(&mut obs)? {
            Some(s) if s != TASK_SKILL => {
                return Err(MatchError::UnknownSkill {
                    name: s,
                    known: vec![TASK_SKILL.to_owned()],
                }
                .into())
            }
            _ => {}
        }
        let restart = take_restart(&mut obs)?;
        let policy = self.policy.clone();
        let failed = |source| CallError::Task {
            describe: policy.describe.clone(),
            source,
        };
        if restart {
            self.run = None;
            self.over = None;
        }
        if let Some(reason) = self.over {
            return Err(CallError::TaskOver { reason });
        }
        let run = self.run.get_or_insert_with(|| Run {
            task: TaskRun::start(&policy),
            started: Instant::now(),
            steps: 0,
        });
        let left = policy.limit.saturating_sub(run.started.elapsed());
        run.steps += 1;
        let step_no = run.steps;
        let t0 = Instant::now();
        let outcome = if left.is_zero() {
            None
        } else {
            tokio::time::timeout(left, run.task.step(&obs, &policy))
                .await
                .ok()
        };
        let infer = t0.elapsed();
        let (actions, done, grasp) = match outcome {
            None => {
                self.run = None;
                self.over = Some("time_limit");
                let empty = NdArray::filled_f32(0, policy.action_dim, 0.0);
                (empty, Some("time_limit"), None)
            }
            Some(Err(e)) => {
                self.run = None;
                return Err(failed(e));
            }
            Some(Ok(a)) => {
                // The bank's bounds on a reply's chunk, as for any skill's.
                let bad = match *a.actions.shape() {
                    [h, d] => check_chunk(h, d).err(),
                    _ => None,
                };
                let actions = match (bad, a.actions.to_f32_array()) {
                    (Some(m), _) => {
                        self.run = None;
                        return Err(failed(TaskFailure::Failed(m.to_string())));
                    }
                    (None, Some(x)) if x.shape().len() == 2 => x,
                    (None, _) => {
                        self.run = None;
                        return Err(failed(TaskFailure::Failed(format!(
                            "actions must be a numeric [horizon, dim] array, got {} {}",
                            a.actions.dtype().numpy_str(),
                            shape_text(a.actions.shape())
                        ))));
                    }
                };
                let done = if a.done {
                    Some("task_done")
                } else if step_no == u32::MAX {
                    Some("step_limit")
                } else if run.started.elapsed() >= policy.limit {
                    Some("time_limit")
                } else {
                    None
                };
                if done.is_some() {
                    self.run = None;
                    self.over = done;
                }
                (actions, done, Some(a.grasp))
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
            (Value::from("skill"), Value::from(TASK_SKILL)),
            (Value::from("step"), Value::from(step_no)),
            (Value::from("server_timing"), Value::Map(timing)),
        ];
        if let Some(g) = grasp {
            reply.push((Value::from("grasp"), g));
        }
        Ok(Value::Map(reply))
    }
}

impl PolicySession for TaskConnection {
    type Error = CallError;

    fn call(&mut self, request: Value) -> impl Future<Output = Result<Value, CallError>> + Send {
        TaskConnection::call(self, request)
    }

    fn record_total(&mut self, total: Duration) {
        self.prev_total = Some(total);
    }

    /// Drops the task where it waits.
    async fn end(&mut self) {
        self.run = None;
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

impl TaskRun {
    /// A new task, waiting for its first request.
    fn start(policy: &TaskPolicy) -> TaskRun {
        let exchange = SharedExchange::default();
        let env = RobotEnv::new(
            exchange.clone(),
            Arc::new(Mutex::new(Status::new(0))),
            policy.vocab.clone(),
            policy.cfg.fps,
            policy.action_dim,
        );
        TaskRun {
            exchange,
            body: Some(Box::pin(run_task(policy.cfg.clone(), env))),
            parser: FrameParser::new(policy.vocab.clone(), policy.cfg.fps),
        }
    }

    /// Hands one request to the task and runs the task until it answers.
    async fn step(
        &mut self,
        observation: &Value,
        policy: &TaskPolicy,
    ) -> Result<Answer, TaskFailure> {
        let perceived = match &policy.perception {
            Some(p) => p
                .complete(observation, self.parser.next_index())
                .await
                .map_err(|e| TaskFailure::BadObservation(e.to_string()))?,
            None => None,
        };
        let frames = match &perceived {
            Some(rec) => self.parser.parse_record(rec),
            None => self.parser.parse(observation),
        }
        .map_err(|e| TaskFailure::BadObservation(e.to_string()))?;
        let body = self
            .body
            .as_mut()
            .ok_or_else(|| TaskFailure::Failed("the task is over".into()))?;
        lock(&self.exchange).request = Some(Request {
            obs: observation.clone(),
            frames,
        });
        let exchange = &self.exchange;
        // The task runs until it puts its answer (then waits for the next request,
        // which only the next step brings) or ends.
        let answered = std::future::poll_fn(|cx| {
            if let Poll::Ready(end) = body.as_mut().poll(cx) {
                return Poll::Ready(Err(end));
            }
            match lock(exchange).answer.take() {
                Some(a) => Poll::Ready(Ok(a)),
                None => Poll::Pending,
            }
        })
        .await;
        match answered {
            Ok(a) => Ok(a),
            Err(end) => {
                self.body = None;
                let grasp = end.map_err(TaskFailure::Failed)?;
                Ok(Answer {
                    actions: NdArray::filled_f32(0, policy.action_dim, 0.0),
                    grasp,
                    done: true,
                })
            }
        }
    }
}

/// The task: waits for the first request, runs the orchestrator over the robot,
/// and ends with the `grasp` entry of the last reply (every action's result).
async fn run_task(cfg: Arc<ServeConfig>, mut env: RobotEnv) -> Result<Value, String> {
    env.next_request().await;
    let status = env.status_handle();
    let client = Client::connect(
        &cfg.bank_url,
        ClientConfig {
            api_key: cfg.bank_api_key.clone(),
            ..ClientConfig::default()
        },
    )
    .await
    .map_err(|e| format!("the policy bank with the skills at {}: {e}", cfg.bank_url))?;
    let mut o = Orchestrator::new(env, client, cfg.run.clone())
        .await
        .map_err(|e| e.to_string())?;
    let (results, summary) = match &cfg.task {
        Task::Actions(actions) => {
            lock(&status).actions = actions.len();
            o.check_bindings(actions);
            lock(&status).warnings = o.warnings().iter().map(|w| w.to_string()).collect();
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
            let reached = r.outcome == grasp_orchestrator::goal::GoalOutcome::Reached;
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
    Ok(grasp)
}

/// The metadata's `perception` entry: what the live scene graph perceives with (the
/// parameters `grasp learn` recorded, or `--config`'s): `agent_classes`, `alpha`,
/// `theta`.
fn perception_value(p: &grasp_orchestrator::LearnConfig) -> Value {
    Value::map([
        (
            "agent_classes",
            Value::Array(
                p.agent_classes
                    .iter()
                    .map(|c| Value::from(c.as_str()))
                    .collect(),
            ),
        ),
        ("alpha", Value::Float(p.alpha)),
        ("theta", Value::from(i64::from(p.graph.theta))),
    ])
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
            run: grasp_orchestrator::RunConfig::default(),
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
