//! The loop (paper III-D, Fig. 1 left): for each action, map it to skills
//! ([`super::select`]), bind its objects ([`super::binding`]), check its
//! preconditions ([`super::check`]), call each skill through the bank until its run
//! ends ([`DoneReason`]), check its effects, retry.

use super::binding::{BindingWarning, Bindings};
use super::check::Fingerprint;
use super::check::Scene;
use super::observation::{bound_params, prompt, target_value, targets_value};
use super::select::{plan, BoundSkill};
use super::{
    ActionOutcome, ActionResult, DoneReason, RunConfig, RunError, RunResult, SkillCall,
    STALL_PIXELS,
};
use crate::env::{AsyncEnvironment, SkillTarget};
use crate::task::TaskAction;
use grasp_bank::{ClientSkills, SkillSpec};
use grasp_core::{NodeId, Vocab};
use grasp_domain::Atom;
use grasp_learn::Learner;
use grasp_openpi::{Client, NdArray, Value};
use std::collections::BTreeMap;
use std::time::Instant;

/// Reproduces actions in an environment, calling skills through a policy bank.
pub struct Orchestrator<E: AsyncEnvironment> {
    /// The parameters it runs with.
    pub config: RunConfig,
    env: E,
    client: Client,
    skills: Vec<SkillSpec>,
    live: Learner,
    vocab: Vocab,
    steps: u64,
    /// The latest frame time seen (the robot's clock).
    robot_t: f64,
    /// The action's objects bound to live nodes, kept across actions.
    binding: Bindings,
}

impl<E: AsyncEnvironment> Orchestrator<E> {
    /// Connects the pieces and lets perception see the scene for a moment (the
    /// environment holds still for `settle_frames`).
    ///
    /// # Errors
    /// [`RunError::Perception`] when the live scene graph rejects a frame of the
    /// first settling.
    pub async fn new(env: E, client: Client, config: RunConfig) -> Result<Self, RunError> {
        let skills = client.skills();
        let vocab = env.vocab().clone();
        let live = Learner::new(
            config.perception.clone(),
            grasp_core::LayerTable::default_table(),
        );
        let mut o = Self {
            config,
            env,
            client,
            skills,
            live,
            vocab,
            steps: 0,
            robot_t: 0.0,
            binding: Bindings::default(),
        };
        let frames = o.env.hold(o.config.settle_frames.max(1)).await;
        o.perceive(frames)?;
        Ok(o)
    }

    /// The environment, to read its state after a run (the simulator's true
    /// placement, say).
    pub fn env(&self) -> &E {
        &self.env
    }

    /// The skills of the policy bank with their signatures, from the metadata it
    /// sent on connect (none from a plain openpi server, which leaves every action
    /// [`ActionOutcome::NoSkill`]).
    pub fn skills(&self) -> &[SkillSpec] {
        &self.skills
    }

    fn perceive(&mut self, frames: Vec<grasp_core::Frame>) -> Result<(), RunError> {
        for f in frames {
            self.steps += 1;
            if f.t.is_finite() && f.t > self.robot_t {
                self.robot_t = f.t;
            }
            self.live.push(f, &mut self.vocab)?;
        }
        Ok(())
    }

    /// The live graph as the checks read it.
    fn scene(&self) -> Scene<'_> {
        Scene::new(self.live.graph(), &self.vocab, self.env.fps())
    }

    /// Binds the objects of `action` not bound to a live node yet.
    fn bind_action(&mut self, action: &TaskAction) {
        let scene = Scene::new(self.live.graph(), &self.vocab, self.env.fps());
        self.binding
            .bind_action(&scene, action, self.perception_ids());
    }

    /// Whether the live perception gives its own ids (every frame so far came with
    /// ids, none from the tracker): then a live node's name (`bin_10`) is stable, and
    /// goal mode takes a goal object of that name to be that node.
    pub fn perception_ids(&self) -> bool {
        !self.live.learned().tracked
    }

    /// Looks for what binding the objects of `actions` to the live scene cannot
    /// settle, before any of them runs (static objects left to class alone among
    /// several live instances: see [`BindingWarning`]), and returns every warning so
    /// far. [`Orchestrator::run`] calls it first; a caller of
    /// [`Orchestrator::run_action`] may too (actions met later are checked as they
    /// bind).
    pub fn check_bindings(&mut self, actions: &[TaskAction]) -> &[BindingWarning] {
        let live_ids = self.perception_ids();
        let scene = Scene::new(self.live.graph(), &self.vocab, self.env.fps());
        for a in actions {
            self.binding.note_ambiguities(&scene, a, live_ids);
        }
        self.binding.warnings()
    }

    /// What binding the task's objects could not settle so far, each object once.
    pub fn warnings(&self) -> &[BindingWarning] {
        self.binding.warnings()
    }

    /// The literals that do not hold on the live graph now.
    fn unmet(&self, lits: &[(Atom, bool)], action: &TaskAction) -> Vec<String> {
        self.binding.unmet(&self.scene(), lits, action)
    }

    /// Binds an object name to a live node for the actions that follow (goal mode
    /// names its objects after the live nodes, `knife_12` for node 12).
    pub fn bind(&mut self, name: impl Into<String>, node: NodeId) {
        self.binding.bind(name.into(), node);
    }

    /// The frame the live node `id` was first seen in (`None` for no such node).
    pub fn first_seen(&self, id: NodeId) -> Option<u64> {
        self.live.graph().node(id).map(|n| n.first_frame)
    }

    /// The live node each object name is bound to so far.
    pub fn bindings(&self) -> &BTreeMap<String, NodeId> {
        self.binding.map()
    }

    /// The instance the action's moved object is bound to, for `skill`, with every
    /// parameter of the skill and its instance.
    fn target(&self, index: usize, skill: &BoundSkill, action: &TaskAction) -> Option<SkillTarget> {
        let mut t = self
            .binding
            .target(&self.scene(), index, &skill.spec.name, action)?;
        t.params = self.params(skill, action);
        Some(t)
    }

    /// Every parameter of `skill` with the instance it is bound to, in its order.
    fn params(&self, skill: &BoundSkill, action: &TaskAction) -> Vec<crate::env::BoundParam> {
        bound_params(&self.binding, &self.scene(), skill, action)
    }

    /// Robot time since `since` (a [`Clock`] read at the run's start): the frames' `t`
    /// when they advance, else the control steps over the frame rate.
    fn robot_seconds(&self, since: Clock) -> f64 {
        let dt = self.robot_t - since.t;
        if dt > 0.0 {
            dt
        } else {
            (self.steps - since.steps) as f64 / self.env.fps().max(f64::MIN_POSITIVE)
        }
    }

    /// Whether the run of `skill` (started at `start`) is over after what perception
    /// saw so far, and why: its effects have held for
    /// [`RunConfig::effects_hold_seconds`] (when its `until` allows), its time limit in
    /// robot time, a stall. `held_since` and `stall` carry what earlier checks saw.
    fn run_ended(
        &self,
        skill: &BoundSkill,
        action: &TaskAction,
        start: Clock,
        held_since: &mut Option<f64>,
        stall: &mut Stall,
    ) -> Option<DoneReason> {
        let now = self.robot_seconds(start);
        if skill.spec.until.on_effects() && self.unmet(&skill.effects, action).is_empty() {
            let since = *held_since.get_or_insert(now);
            if now - since >= self.config.effects_hold_seconds {
                return Some(DoneReason::Effects);
            }
        } else {
            *held_since = None;
        }
        if now >= skill.spec.limits.max_seconds {
            return Some(DoneReason::Timeout);
        }
        if stall.still(self.scene().fingerprint(), now) >= self.config.stall_seconds {
            return Some(DoneReason::Stalled);
        }
        None
    }

    /// The robot's clock now.
    fn clock(&self) -> Clock {
        Clock {
            t: self.robot_t,
            steps: self.steps,
        }
    }

    /// Runs one skill until it ends ([`DoneReason`]: its effects hold, the policy says
    /// done, the scene stalls, its time limit); then lets perception settle.
    async fn call(
        &mut self,
        skill: &BoundSkill,
        attempt: u32,
        index: usize,
        action: &TaskAction,
    ) -> Result<SkillCall, RunError> {
        let started = Instant::now();
        let mut call = SkillCall {
            skill: skill.spec.name.clone(),
            attempt,
            calls: 0,
            steps: 0,
            done_reason: DoneReason::Timeout,
            bank_reason: None,
            effects_seen: false,
            robot_seconds: 0.0,
            seconds: 0.0,
        };
        self.env.skill_started(&skill.spec.name, attempt);
        if let Some(t) = self.target(index, skill, action) {
            self.env.skill_target(&t);
        }
        let prompt = prompt(&self.binding, &self.scene(), skill, action);
        let until = skill.spec.until;
        let start = self.clock();
        let mut stall = Stall::new(self.scene().fingerprint(), 0.0);
        // Robot time since which the effects have held at every check.
        let mut held_since: Option<f64> = None;
        loop {
            if call.calls >= self.config.max_calls_per_skill {
                call.done_reason = DoneReason::Timeout;
                break;
            }
            let mut obs = self.env.observe().to_value();
            obs.insert("skill", Value::from(skill.spec.name.as_str()));
            obs.insert("prompt", Value::from(prompt.as_str()));
            // `target` names the moved object only; `targets` every parameter.
            if let Some(t) = self
                .binding
                .target(&self.scene(), index, &skill.spec.name, action)
            {
                obs.insert("target", target_value(&t));
            }
            obs.insert("targets", targets_value(&self.params(skill, action)));
            if call.calls == 0 {
                obs.insert("restart", Value::Bool(true));
            }
            obs.insert("robot_seconds", Value::Float(self.robot_seconds(start)));
            let reply = self.client.infer(&obs).await?;
            call.calls += 1;
            let rows = chunk_rows(&reply.actions);
            // The chunk in pieces of `check_steps` rows, the run's end checked after
            // each: the rest of a chunk is not executed once the run is over.
            let mut ended = None;
            if rows.is_empty() {
                ended = self.run_ended(skill, action, start, &mut held_since, &mut stall);
            }
            for piece in rows.chunks(self.config.check_steps.max(1)) {
                call.steps += piece.len();
                let frames = self.env.act(piece).await;
                self.perceive(frames)?;
                ended = self.run_ended(skill, action, start, &mut held_since, &mut stall);
                if ended.is_some() {
                    break;
                }
            }
            if let Some(reason) = ended {
                call.done_reason = reason;
                break;
            }
            if reply.done {
                call.bank_reason = reply.done_reason.clone();
                // The bank's limits end the run whatever `until` says.
                if matches!(
                    reply.done_reason.as_deref(),
                    Some("time_limit" | "step_limit")
                ) {
                    call.done_reason = DoneReason::Timeout;
                    break;
                }
                if until.on_policy() {
                    call.done_reason = DoneReason::Policy;
                    break;
                }
                // `until = "effects"`: the policy's done is not the end; its next
                // request starts a new run of the skill in the bank.
            } else if rows.is_empty() && until.on_policy() {
                call.done_reason = DoneReason::Policy;
                break;
            }
        }
        call.robot_seconds = self.robot_seconds(start);
        let frames = self.env.hold(self.config.settle_frames).await;
        self.perceive(frames)?;
        call.seconds = started.elapsed().as_secs_f64();
        Ok(call)
    }

    /// Reproduces one action (see the [module doc](super)).
    pub async fn run_action(&mut self, index: usize, action: &TaskAction) -> ActionResult {
        let r = self.run_action_inner(index, action).await;
        if !matches!(r.outcome, ActionOutcome::NoSkill { .. }) {
            let scene = Scene::new(self.live.graph(), &self.vocab, self.env.fps());
            self.binding.note_places(&scene, action);
        }
        r
    }

    async fn run_action_inner(&mut self, index: usize, action: &TaskAction) -> ActionResult {
        let started = Instant::now();
        let mut result = ActionResult {
            index,
            action: action.describe(),
            plan: Vec::new(),
            outcome: ActionOutcome::Done,
            attempts: 0,
            calls: Vec::new(),
            seconds: 0.0,
        };
        let skills = match plan(&self.skills, action) {
            Ok(s) => s,
            Err(e) => {
                result.outcome = ActionOutcome::NoSkill {
                    reason: e.to_string(),
                };
                return result;
            }
        };
        result.plan = skills.iter().map(|s| s.spec.name.clone()).collect();
        let pre: Vec<(Atom, bool)> = action.pre.iter().map(|a| (a.clone(), true)).collect();
        self.binding.begin_action();
        {
            let scene = Scene::new(self.live.graph(), &self.vocab, self.env.fps());
            self.binding.follow_swaps(&scene, action);
        }
        self.bind_action(action);
        let mut missing = self.unmet(&pre, action);
        let mut waited = 0;
        while !missing.is_empty() && waited < self.config.precondition_wait {
            let frames = self.env.hold(5).await;
            waited += 5;
            if let Err(e) = self.perceive(frames) {
                self.binding.unbind_fresh();
                result.outcome = ActionOutcome::BankError {
                    message: e.to_string(),
                };
                return result;
            }
            // Perception may have confirmed another instance: bind afresh.
            self.binding.unbind_fresh();
            self.bind_action(action);
            missing = self.unmet(&pre, action);
        }
        if !missing.is_empty() {
            self.binding.unbind_fresh();
            result.outcome = ActionOutcome::PreconditionsFailed { missing };
            result.seconds = started.elapsed().as_secs_f64();
            return result;
        }
        self.binding.keep_fresh();
        let goal: Vec<(Atom, bool)> = action
            .add
            .iter()
            .map(|a| (a.clone(), true))
            .chain(action.del.iter().map(|a| (a.clone(), false)))
            .collect();
        for attempt in 0..=self.config.retries {
            result.attempts = attempt + 1;
            for s in &skills {
                if self.unmet(&s.effects, action).is_empty() {
                    continue; // already true (a pick that worked before a failed place)
                }
                if !self.unmet(&s.pre, action).is_empty() {
                    break; // this attempt cannot go on; the next starts over
                }
                match self.call(s, attempt, index, action).await {
                    Ok(mut c) => {
                        c.effects_seen = self.unmet(&s.effects, action).is_empty();
                        self.env.skill_ended(&c);
                        let ok = c.effects_seen;
                        result.calls.push(c);
                        if !ok {
                            break;
                        }
                    }
                    Err(e) => {
                        result.outcome = ActionOutcome::BankError {
                            message: e.to_string(),
                        };
                        result.seconds = started.elapsed().as_secs_f64();
                        return result;
                    }
                }
            }
            if self.unmet(&goal, action).is_empty() {
                result.outcome = ActionOutcome::Done;
                result.seconds = started.elapsed().as_secs_f64();
                return result;
            }
        }
        result.outcome = ActionOutcome::EffectsMissing {
            missing: self.unmet(&goal, action),
        };
        result.seconds = started.elapsed().as_secs_f64();
        result
    }

    /// Reproduces the actions in order.
    pub async fn run(&mut self, actions: &[TaskAction]) -> RunResult {
        let started = Instant::now();
        self.check_bindings(actions);
        let mut out = Vec::with_capacity(actions.len());
        for (i, a) in actions.iter().enumerate() {
            out.push(self.run_action(i, a).await);
        }
        RunResult {
            actions: out,
            steps: self.steps,
            seconds: started.elapsed().as_secs_f64(),
            warnings: self.warnings().to_vec(),
        }
    }

    /// Control steps executed so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The objects of the live scene graph seen in the last second, named
    /// `<class>_<id>` as the learned PDDL names objects: `(name, class, node id)`.
    pub fn live_objects(&self) -> Vec<(String, String, u64)> {
        self.scene().objects()
    }

    /// The refined topological relations among the live objects, now.
    pub fn live_state(&self) -> Vec<Atom> {
        self.scene().state()
    }
}

/// The robot's clock at a moment: its latest frame time and the control steps so far.
#[derive(Debug, Clone, Copy)]
struct Clock {
    t: f64,
    steps: u64,
}

/// When the live scene last changed, for [`RunConfig::stall_seconds`].
struct Stall {
    /// The scene at its last change.
    at: Fingerprint,
    /// Robot time of that change.
    since: f64,
}

impl Stall {
    fn new(at: Fingerprint, since: f64) -> Self {
        Self { at, since }
    }

    /// Robot seconds the scene has stayed as it was at its last change, given the
    /// scene `now` at robot time `t` (a change resets it).
    fn still(&mut self, now: Fingerprint, t: f64) -> f64 {
        if self.at.changed(&now, STALL_PIXELS) {
            self.at = now;
            self.since = t;
        }
        t - self.since
    }
}

/// The rows of a `[horizon, dim]` chunk.
fn chunk_rows(a: &NdArray) -> Vec<Vec<f32>> {
    let shape = a.shape();
    let Some(values) = a.to_f64_vec() else {
        return Vec::new();
    };
    let dim = if shape.len() == 2 {
        shape[1]
    } else {
        values.len()
    };
    if dim == 0 {
        return Vec::new();
    }
    values
        .chunks(dim)
        .map(|r| r.iter().map(|&x| x as f32).collect())
        .collect()
}
