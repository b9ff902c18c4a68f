//! The action orchestrator (paper III-D, Fig. 1 left).
//!
//! For each learned action, in order:
//! 1. **Map** it to skills of the policy bank by their signatures: a single skill
//!    whose effects bring about both the trigger and every positive effect if the
//!    bank has one; otherwise first a skill whose effects bring about the trigger
//!    (`holding(hand, knife)` -> `pick_knife`), then one whose effects include every
//!    positive effect of the action (`right_of(knife, plate)` -> `place_right`).
//!    Parameters are bound by unifying the skills' effects with the action's atoms
//!    and checked against the objects' classes and kinds (`?o - movable` takes a
//!    knife).
//! 2. **Check the preconditions** `P` on the live continuous scene graph, built from
//!    the robot's perception with the same Phase I stack (tracking, QSR, refinement).
//!    The paper skips an action whose preconditions fail; so does this, after
//!    watching for up to [`RunConfig::precondition_wait`] control steps.
//! 3. **Call** each skill through the bank until it says done, executing its action
//!    chunks, then let perception settle and **check its effects** on the live graph.
//!    Going past the paper (its Discussion, section V, proposes it): when effects
//!    are missing the action is attempted again, up to [`RunConfig::retries`] times
//!    (default 2; 0 is the paper's behaviour); skills whose effects already hold are
//!    skipped, so a failed place leads to a new pick first.
//!
//! **Instances.** Each object an action names is bound to one tracked instance of
//! the live graph, once per action, and the binding holds through the action's
//! skills and for later actions naming the same object: the first time, among the
//! live nodes of its class, the one under which most of the action's preconditions
//! about it hold (the knife below the plate, not the one already right of it), not
//! bound to another of the action's or the run's objects, then the longest-lived
//! (a false detection makes a short-lived node). The moved object's node and box go
//! to the skill as the observation's `target` entry and to
//! [`crate::Environment::skill_target`], so that with two knives the policy picks the one
//! the action means.

use crate::env::{AsyncEnvironment, SkillTarget};
use crate::task::TaskAction;
use grasp_bank::{ClientSkills, SkillSpec};
use grasp_core::{Layer, NodeId, Vocab};
use grasp_domain::{object_name, pred_name, Atom, Literal, ObjectKind};
use grasp_learn::{LearnConfig, Learner};
use grasp_openpi::{Client, ClientError, NdArray, Value};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;
use thiserror::Error;

/// Orchestrator parameters. Control steps are frames of the environment
/// ([`crate::Environment::fps`] per second, 30 in the simulator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunConfig {
    /// Extra attempts of an action whose effects are missing; default 2, which goes
    /// past the paper (0 is the paper's orchestrator).
    pub retries: u32,
    /// Control steps to hold still after a skill before its effects are checked
    /// (state refinement needs theta frames to confirm a change); default 12.
    pub settle_frames: usize,
    /// Bound on the bank calls (action chunks) of one skill run, whatever the bank's
    /// own limits; default 200.
    pub max_calls_per_skill: usize,
    /// When an action's preconditions do not hold, keep watching for up to this
    /// many control steps before skipping it (perception may not have confirmed the
    /// state yet: a missed detection, refinement's theta frames); default 30, checked
    /// every 5 steps.
    pub precondition_wait: usize,
    /// The perception stack of the live continuous scene graph: Phase I's
    /// parameters (tracking, QSR, state refinement), default
    /// [`LearnConfig::default`].
    pub perception: LearnConfig,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            retries: 2,
            settle_frames: 12,
            max_calls_per_skill: 200,
            precondition_wait: 30,
            perception: LearnConfig::default(),
        }
    }
}

/// Why the orchestrator could not start or go on.
#[derive(Debug, Error)]
pub enum RunError {
    /// The policy bank failed: a connection error or an error reply.
    #[error("policy bank: {0}")]
    Bank(#[from] ClientError),
    /// The live scene graph rejected a frame of the environment's perception.
    #[error("perception: {0}")]
    Perception(#[from] grasp_learn::LearnError),
    /// The environment failed (the message says how); for implementors of
    /// [`crate::Environment`].
    #[error("environment: {0}")]
    Env(String),
}

/// One call of a skill (one run, until it said done).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkillCall {
    /// The skill's name in the policy bank (`pick_knife`).
    pub skill: String,
    /// The attempt of the action it belongs to, from 0 (0 is the first try, each
    /// retry adds 1).
    pub attempt: u32,
    /// Bank calls (action chunks) of the run.
    pub calls: usize,
    /// Control steps executed.
    pub steps: usize,
    /// Why the bank ended the run (`completed`, `step_limit`, `time_limit`...).
    pub done_reason: Option<String>,
    /// The skill's effects held on the live graph afterwards.
    pub effects_seen: bool,
    /// Wall time of the run, settling included, in seconds.
    pub seconds: f64,
}

/// How the reproduction of one action ended (serialized as `outcome` with the
/// variant's fields alongside).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum ActionOutcome {
    /// Every effect holds on the live graph.
    Done,
    /// Skipped, as the paper does: these preconditions did not hold on the live
    /// graph after [`RunConfig::precondition_wait`].
    PreconditionsFailed {
        /// The preconditions that did not hold, as atoms (`below(knife_4, plate_2)`).
        missing: Vec<String>,
    },
    /// All attempts made; these effects still missing.
    EffectsMissing {
        /// The effects not seen, as atoms, a negative one as `not <atom>`.
        missing: Vec<String>,
    },
    /// No skill of the bank brings the action about.
    NoSkill {
        /// Which atom no skill's effects bring about.
        reason: String,
    },
    /// The bank failed (an error reply, a dead connection), or the live graph
    /// rejected a perception frame mid-action.
    BankError {
        /// The error, in words.
        message: String,
    },
}

impl std::fmt::Display for ActionOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ActionOutcome::Done => f.write_str("done"),
            ActionOutcome::PreconditionsFailed { missing } => {
                write!(f, "skipped, preconditions not seen: {}", missing.join(", "))
            }
            ActionOutcome::EffectsMissing { missing } => {
                write!(f, "failed, effects not seen: {}", missing.join(", "))
            }
            ActionOutcome::NoSkill { reason } => write!(f, "no skill: {reason}"),
            ActionOutcome::BankError { message } => write!(f, "bank error: {message}"),
        }
    }
}

/// What happened to one action.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionResult {
    /// Position of the action in the run (or the goal run's step).
    pub index: usize,
    /// The action as `trigger: P -> E` ([`TaskAction::describe`]).
    pub action: String,
    /// The skills the action maps to.
    pub plan: Vec<String>,
    /// How it ended.
    #[serde(flatten)]
    pub outcome: ActionOutcome,
    /// Attempts made: 1 plus the retries used; 0 when it was skipped or had no skill.
    pub attempts: u32,
    /// Every skill run, in order, across attempts.
    pub calls: Vec<SkillCall>,
    /// Wall time, in seconds.
    pub seconds: f64,
}

/// What happened to a whole task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunResult {
    /// One result per action, in order.
    pub actions: Vec<ActionResult>,
    /// Control steps executed in all since the orchestrator started (the first
    /// settling included).
    pub steps: u64,
    /// Wall time of [`Orchestrator::run`], in seconds.
    pub seconds: f64,
}

/// A skill bound to the action's objects.
#[derive(Debug, Clone)]
struct BoundSkill {
    spec: SkillSpec,
    pre: Vec<(Atom, bool)>,
    effects: Vec<(Atom, bool)>,
}

/// Whether an object of `class` and `kind` fits a parameter of type `ty`: the
/// type is `object`, the object's kind, or its class's PDDL type.
fn fits(ty: &str, class: &str, kind: ObjectKind) -> bool {
    let ty = grasp_domain::ident(ty);
    ty == grasp_domain::OBJECT || ty == kind.type_name() || ty == grasp_domain::class_type(class)
}

/// Predicates compare by their PDDL names (`next to` = `next_to`).
fn same_pred(a: &str, b: &str) -> bool {
    a == b || pred_name(a) == pred_name(b)
}

/// Extends `binding` so that `lit` (positive) equals `atom`; false if it cannot.
fn unify(
    lit: &Literal,
    atom: &Atom,
    binding: &mut BTreeMap<String, String>,
    skill: &SkillSpec,
    action: &TaskAction,
) -> bool {
    if !lit.positive
        || !same_pred(&lit.atom.predicate, &atom.predicate)
        || lit.atom.args.len() != atom.args.len()
    {
        return false;
    }
    let mut b = binding.clone();
    for (var, name) in lit.atom.args.iter().zip(&atom.args) {
        if let Some(prev) = b.get(var) {
            if prev != name {
                return false;
            }
            continue;
        }
        let Some(o) = action.objects.get(name) else {
            return false;
        };
        let ty = skill
            .parameters
            .iter()
            .find(|p| &p.name == var)
            .map_or(grasp_domain::OBJECT, |p| p.ty.as_str());
        if !fits(ty, &o.class, o.kind) {
            return false;
        }
        b.insert(var.clone(), name.clone());
    }
    *binding = b;
    true
}

/// Binds the skill so that its effects include every atom of `goals`; parameters
/// left over are bound to the action's objects by type (the agent for `?h - hand`).
fn bind(skill: &SkillSpec, goals: &[&Atom], action: &TaskAction) -> Option<BoundSkill> {
    let mut binding = BTreeMap::new();
    for g in goals {
        if !skill
            .effects
            .iter()
            .any(|l| unify(l, g, &mut binding, skill, action))
        {
            return None;
        }
    }
    for p in &skill.parameters {
        if binding.contains_key(&p.name) {
            continue;
        }
        let bound: Vec<&String> = binding.values().collect();
        let candidate = action
            .objects
            .iter()
            .find(|(n, o)| !bound.contains(n) && fits(&p.ty, &o.class, o.kind))
            .map(|(n, _)| n.clone())?;
        binding.insert(p.name.clone(), candidate);
    }
    let ground = |l: &Literal| -> Option<(Atom, bool)> {
        Some((l.atom.map_args(|a| binding.get(a).cloned())?, l.positive))
    };
    Some(BoundSkill {
        spec: skill.clone(),
        pre: skill
            .preconditions
            .iter()
            .map(ground)
            .collect::<Option<_>>()?,
        effects: skill.effects.iter().map(ground).collect::<Option<_>>()?,
    })
}

/// The skills that reproduce `action`: one for the trigger, one for the effects
/// (or a single skill doing both).
fn plan(skills: &[SkillSpec], action: &TaskAction) -> Result<Vec<BoundSkill>, String> {
    let adds: Vec<&Atom> = action.add.iter().collect();
    // A single skill that does it all.
    let all: Vec<&Atom> = std::iter::once(&action.trigger)
        .chain(adds.iter().copied())
        .collect();
    if let Some(s) = skills.iter().find_map(|s| bind(s, &all, action)) {
        return Ok(vec![s]);
    }
    let first = skills
        .iter()
        .find_map(|s| bind(s, &[&action.trigger], action))
        .ok_or_else(|| format!("no skill brings about {}", action.trigger))?;
    let second = skills
        .iter()
        .find_map(|s| bind(s, &adds, action))
        .ok_or_else(|| {
            format!(
                "no skill brings about {}",
                adds.iter()
                    .map(|a| a.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
    Ok(vec![first, second])
}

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
    /// Object name -> the live node it is bound to, kept across actions.
    bound: BTreeMap<String, NodeId>,
    /// The names the current action bound afresh (forgotten if it is skipped).
    fresh: BTreeSet<String>,
    /// Object name -> the centre of its box when the robot last left it: objects
    /// stay where the robot leaves them, so a tracker that swaps two knives' ids is
    /// caught.
    left_at: BTreeMap<String, (f64, f64)>,
}

impl<E: AsyncEnvironment> Orchestrator<E> {
    /// Connects the pieces and lets perception see the scene for a moment (the
    /// environment holds still for `settle_frames`).
    ///
    /// # Errors
    ///
    /// [`RunError::Perception`] when the live scene graph rejects a frame seen
    /// meanwhile.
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
            bound: BTreeMap::new(),
            fresh: BTreeSet::new(),
            left_at: BTreeMap::new(),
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
            self.live.push(f, &mut self.vocab)?;
        }
        Ok(())
    }

    /// Whether node `id` was seen in the last second.
    fn is_live(&self, id: NodeId) -> bool {
        let g = self.live.graph();
        let (Some(now), Some(n)) = (g.frame(), g.node(id)) else {
            return false;
        };
        now - n.last_frame <= self.env.fps().round() as u64
    }

    /// The nodes bound to names other than `name` that are still live.
    fn taken_by_others(&self, name: &str) -> BTreeSet<NodeId> {
        self.bound
            .iter()
            .filter(|(n, &id)| n.as_str() != name && self.is_live(id))
            .map(|(_, &id)| id)
            .collect()
    }

    /// The live nodes of an action's object's class, seen in the last second,
    /// longest-lived first.
    fn candidates(&self, name: &str, action: &TaskAction) -> Vec<(u64, NodeId)> {
        let Some(cid) = action
            .class_of(name)
            .and_then(|c| self.vocab.classes.get(c))
        else {
            return Vec::new();
        };
        let g = self.live.graph();
        let Some(now) = g.frame() else {
            return Vec::new();
        };
        let recent = self.env.fps().round() as u64;
        let mut v: Vec<(u64, NodeId)> = g
            .nodes()
            .filter(|n| n.class == cid && now - n.last_frame <= recent)
            .map(|n| (n.first_frame, n.id))
            .collect();
        v.sort_unstable();
        v
    }

    /// The live node standing for an action's object now: its binding while that
    /// node is live; otherwise the longest-lived live node of its class not bound to
    /// another object (any, if all are), without binding it (the bound node may
    /// come back into view).
    fn node(&self, name: &str, action: &TaskAction) -> Option<NodeId> {
        if let Some(&id) = self.bound.get(name) {
            if self.is_live(id) {
                return Some(id);
            }
        }
        let c = self.candidates(name, action);
        let taken = self.taken_by_others(name);
        c.iter()
            .find(|(_, id)| !taken.contains(id))
            .or(c.first())
            .map(|&(_, id)| id)
    }

    /// Binds each object of `action` not bound to a live node yet (see the module
    /// doc): agents and static objects first, so that the movable objects' relations
    /// to them can be checked.
    fn bind_action(&mut self, action: &TaskAction) {
        let mut names: Vec<(&String, ObjectKind)> =
            action.objects.iter().map(|(n, o)| (n, o.kind)).collect();
        names.sort_by_key(|&(n, k)| (k == ObjectKind::Movable, n.clone()));
        for (name, _) in names {
            if self.bound.get(name).is_some_and(|&id| self.is_live(id)) {
                continue;
            }
            let Some(now) = self.live.graph().frame() else {
                return;
            };
            let recent = self.env.fps().round() as u64;
            let c = self.candidates(name, action);
            // Established nodes (seen for a second) before fresh ones: a false
            // detection makes a short-lived node.
            let established: Vec<(u64, NodeId)> = c
                .iter()
                .copied()
                .filter(|&(first, _)| first + recent <= now)
                .collect();
            let pool = if established.is_empty() {
                c
            } else {
                established
            };
            let taken = self.taken_by_others(name);
            let about: Vec<&Atom> = action
                .pre
                .iter()
                .filter(|a| a.args.iter().any(|x| x == name))
                .collect();
            let score = |id: NodeId| -> usize {
                about
                    .iter()
                    .filter(|a| self.holds_as(a, action, name, id))
                    .count()
            };
            let best = pool
                .iter()
                .map(|&(first, id)| (std::cmp::Reverse(score(id)), taken.contains(&id), first, id))
                .min()
                .map(|t| t.3);
            if let Some(id) = best {
                self.bound.insert(name.clone(), id);
                self.fresh.insert(name.clone());
            }
        }
    }

    /// The centre of node `id`'s latest box.
    fn centre(&self, id: NodeId) -> Option<(f64, f64)> {
        let b = self.live.graph().node(id)?.bbox;
        Some(((b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0))
    }

    /// The live candidate of `name`'s class nearest `at`, within [`DRIFT_PX`].
    fn near(&self, name: &str, action: &TaskAction, at: (f64, f64)) -> Option<NodeId> {
        self.candidates(name, action)
            .into_iter()
            .filter_map(|(_, id)| Some((id, dist(self.centre(id)?, at))))
            .filter(|&(_, d)| d <= DRIFT_PX)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    }

    /// Before an action: an object whose node left the place the robot last left it
    /// at, while a live node of its class is there, is that node (the tracker
    /// swapped two ids).
    fn follow_swaps(&mut self, action: &TaskAction) {
        for (name, rec) in &action.objects {
            let (Some(&at), Some(&id)) = (self.left_at.get(name), self.bound.get(name)) else {
                continue;
            };
            if self.same_class_names(name, &rec.class, true).is_empty() {
                continue; // the only one of its class: nothing to swap with
            }
            if self.centre(id).is_some_and(|c| dist(c, at) <= DRIFT_PX) {
                continue;
            }
            if let Some(other) = self.near(name, action, at) {
                self.bound.insert(name.clone(), other);
            }
        }
    }

    /// After an action: where the robot left its objects. The moved object (the
    /// trigger's) is the live node of its class away from where the others of its
    /// class were left, its bound node first (a tracker may have swapped ids while
    /// it was carried past another); the others did not move.
    fn note_places(&mut self, action: &TaskAction) {
        let moved = action.trigger.object().map(str::to_owned);
        for (name, rec) in &action.objects {
            if rec.kind != ObjectKind::Movable
                || Some(name) == moved.as_ref()
                || self.left_at.contains_key(name)
            {
                continue;
            }
            if let Some(c) = self.bound.get(name).and_then(|&id| self.centre(id)) {
                self.left_at.insert(name.clone(), c);
            }
        }
        let Some(m) = moved else { return };
        let Some(class) = action.class_of(&m).map(str::to_owned) else {
            return;
        };
        let others: Vec<(f64, f64)> = self
            .same_class_names(&m, &class, false)
            .iter()
            .filter_map(|n| self.left_at.get(n).copied())
            .collect();
        let bound = self.bound.get(&m).copied();
        if others.is_empty() {
            // the only one of its class: its node is where it was left
            if let Some(c) = bound.and_then(|id| self.centre(id)) {
                self.left_at.insert(m, c);
            }
            return;
        }
        let away = |id: NodeId| {
            self.centre(id)
                .is_some_and(|c| others.iter().all(|&o| dist(c, o) > DRIFT_PX))
        };
        let pick = bound
            .filter(|&id| self.is_live(id) && away(id))
            .or_else(|| {
                self.candidates(&m, action)
                    .into_iter()
                    .map(|(_, id)| id)
                    .find(|&id| away(id))
            });
        if let Some(id) = pick.or(bound) {
            self.bound.insert(m.clone(), id);
            if let Some(c) = self.centre(id) {
                self.left_at.insert(m, c);
            }
        }
    }

    /// The other bound names whose node is of `class`; with `same_node` false, not
    /// those bound to `name`'s own node (two names of one instance are one object).
    fn same_class_names(&self, name: &str, class: &str, same_node: bool) -> Vec<String> {
        let g = self.live.graph();
        let own = self.bound.get(name).copied();
        self.bound
            .iter()
            .filter(|(n, &id)| n.as_str() != name && (same_node || Some(id) != own))
            .filter(|(_, &id)| {
                g.node(id)
                    .is_some_and(|x| self.vocab.class_name(x.class) == class)
            })
            .map(|(n, _)| n.clone())
            .collect()
    }

    /// Forgets the bindings the current action made.
    fn unbind_fresh(&mut self) {
        for n in std::mem::take(&mut self.fresh) {
            self.bound.remove(&n);
        }
    }

    /// Makes the current action's bindings part of the run.
    fn keep_fresh(&mut self) {
        self.fresh.clear();
    }

    /// Binds an object name to a live node for the actions that follow (goal mode
    /// names its objects after the live nodes, `knife_12` for node 12).
    pub fn bind(&mut self, name: impl Into<String>, node: NodeId) {
        self.bound.insert(name.into(), node);
    }

    /// The frame the live node `id` was first seen in (`None` for no such node).
    pub fn first_seen(&self, id: NodeId) -> Option<u64> {
        self.live.graph().node(id).map(|n| n.first_frame)
    }

    /// The live node each object name is bound to so far.
    pub fn bindings(&self) -> &BTreeMap<String, NodeId> {
        &self.bound
    }

    /// Whether `atom` holds on the live graph now.
    fn holds(&self, atom: &Atom, action: &TaskAction) -> bool {
        let (Some(s), Some(o)) = (
            atom.subject().and_then(|n| self.node(n, action)),
            atom.object().and_then(|n| self.node(n, action)),
        ) else {
            return false;
        };
        self.related(s, o, &atom.predicate)
    }

    /// Whether `atom` would hold with `name` bound to node `id`.
    fn holds_as(&self, atom: &Atom, action: &TaskAction, name: &str, id: NodeId) -> bool {
        let pick = |n: &str| {
            if n == name {
                Some(id)
            } else {
                self.node(n, action)
            }
        };
        let (Some(s), Some(o)) = (atom.subject().and_then(pick), atom.object().and_then(pick))
        else {
            return false;
        };
        self.related(s, o, &atom.predicate)
    }

    /// Whether the live graph relates `s` to `o` by `predicate` in some layer.
    fn related(&self, s: NodeId, o: NodeId, predicate: &str) -> bool {
        Layer::ALL.iter().any(|&l| {
            self.live
                .graph()
                .relation(s, o, l)
                .is_some_and(|(p, _)| same_pred(self.vocab.predicate_name(p), predicate))
        })
    }

    fn unmet(&self, lits: &[(Atom, bool)], action: &TaskAction) -> Vec<String> {
        lits.iter()
            .filter(|(a, positive)| self.holds(a, action) != *positive)
            .map(|(a, positive)| {
                if *positive {
                    a.to_string()
                } else {
                    format!("not {a}")
                }
            })
            .collect()
    }

    /// The instance the action's moved object (the trigger's object) is bound to,
    /// for skill `skill`: its node while the graph keeps it (out of view for a
    /// moment, its latest box is where it was last seen), else the one standing for
    /// it now.
    fn target(&self, index: usize, skill: &str, action: &TaskAction) -> Option<SkillTarget> {
        let name = action.trigger.object()?;
        let id = self
            .bound
            .get(name)
            .copied()
            .filter(|&id| self.live.graph().node(id).is_some())
            .or_else(|| self.node(name, action))?;
        let n = self.live.graph().node(id)?;
        Some(SkillTarget {
            action: index,
            skill: skill.to_owned(),
            name: name.to_owned(),
            class: action.class_of(name)?.to_owned(),
            node: id,
            bbox: n.bbox.to_array(),
        })
    }

    /// Runs one skill until the bank says done; then lets perception settle.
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
            done_reason: None,
            effects_seen: false,
            seconds: 0.0,
        };
        self.env.skill_started(&skill.spec.name, attempt);
        if let Some(t) = self.target(index, &skill.spec.name, action) {
            self.env.skill_target(&t);
        }
        while call.calls < self.config.max_calls_per_skill {
            let mut obs = self.env.observe().to_value();
            obs.insert("skill", Value::from(skill.spec.name.as_str()));
            obs.insert("prompt", Value::from(skill.spec.instruction.as_str()));
            if let Some(t) = self.target(index, &skill.spec.name, action) {
                obs.insert("target", target_value(&t));
            }
            if call.calls == 0 {
                obs.insert("restart", Value::Bool(true));
            }
            let reply = self.client.infer(&obs).await?;
            call.calls += 1;
            let rows = chunk_rows(&reply.actions);
            call.steps += rows.len();
            let frames = self.env.act(&rows).await;
            self.perceive(frames)?;
            if reply.done || rows.is_empty() {
                call.done_reason = reply.done_reason.clone();
                break;
            }
        }
        let frames = self.env.hold(self.config.settle_frames).await;
        self.perceive(frames)?;
        call.seconds = started.elapsed().as_secs_f64();
        Ok(call)
    }

    /// Reproduces one action (see the module doc).
    pub async fn run_action(&mut self, index: usize, action: &TaskAction) -> ActionResult {
        let r = self.run_action_inner(index, action).await;
        if !matches!(r.outcome, ActionOutcome::NoSkill { .. }) {
            self.note_places(action);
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
            Err(reason) => {
                result.outcome = ActionOutcome::NoSkill { reason };
                return result;
            }
        };
        result.plan = skills.iter().map(|s| s.spec.name.clone()).collect();
        let pre: Vec<(Atom, bool)> = action.pre.iter().map(|a| (a.clone(), true)).collect();
        self.fresh.clear();
        self.follow_swaps(action);
        self.bind_action(action);
        let mut missing = self.unmet(&pre, action);
        let mut waited = 0;
        while !missing.is_empty() && waited < self.config.precondition_wait {
            let frames = self.env.hold(5).await;
            waited += 5;
            if let Err(e) = self.perceive(frames) {
                self.unbind_fresh();
                result.outcome = ActionOutcome::BankError {
                    message: e.to_string(),
                };
                return result;
            }
            // Perception may have confirmed another instance: bind afresh.
            self.unbind_fresh();
            self.bind_action(action);
            missing = self.unmet(&pre, action);
        }
        if !missing.is_empty() {
            self.unbind_fresh();
            result.outcome = ActionOutcome::PreconditionsFailed { missing };
            result.seconds = started.elapsed().as_secs_f64();
            return result;
        }
        self.keep_fresh();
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
        let mut out = Vec::with_capacity(actions.len());
        for (i, a) in actions.iter().enumerate() {
            out.push(self.run_action(i, a).await);
        }
        RunResult {
            actions: out,
            steps: self.steps,
            seconds: started.elapsed().as_secs_f64(),
        }
    }

    /// Control steps executed so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The objects of the live scene graph seen in the last second, named
    /// `<class>_<id>` as the learned PDDL names objects: `(name, class, node id)`.
    pub fn live_objects(&self) -> Vec<(String, String, u64)> {
        let g = self.live.graph();
        let Some(now) = g.frame() else {
            return Vec::new();
        };
        let recent = self.env.fps().round() as u64;
        let mut v: Vec<(String, String, u64)> = g
            .nodes()
            .filter(|n| now - n.last_frame <= recent)
            .map(|n| {
                let c = self.vocab.class_name(n.class).to_owned();
                (object_name(Some(&c), n.id), c, n.id)
            })
            .collect();
        v.sort();
        v
    }

    /// The refined topological relations among the live objects, now.
    pub fn live_state(&self) -> Vec<Atom> {
        let g = self.live.graph();
        let Some(now) = g.frame() else {
            return Vec::new();
        };
        let live: std::collections::BTreeSet<String> =
            self.live_objects().into_iter().map(|o| o.0).collect();
        let name = |id| {
            g.node(id)
                .map(|n| object_name(Some(self.vocab.class_name(n.class)), id))
        };
        g.relations(Layer::Topological, now)
            .into_iter()
            .filter_map(|t| {
                let (s, o) = (name(t.subject)?, name(t.object)?);
                (live.contains(&s) && live.contains(&o))
                    .then(|| Atom::binary(pred_name(self.vocab.predicate_name(t.predicate)), s, o))
            })
            .collect()
    }
}

/// The names of the skills that reproduce `action` with these skills (one for the
/// trigger, one for the effects, or a single one), as [`Orchestrator::run_action`]
/// would call them; the error says which atom no skill brings about.
pub fn skills_for(skills: &[SkillSpec], action: &TaskAction) -> Result<Vec<String>, String> {
    Ok(plan(skills, action)?
        .into_iter()
        .map(|s| s.spec.name)
        .collect())
}

/// How far an object's box centre may seem to move while nothing moves it (pixels;
/// detection jitter is a few, objects lie 45 apart or more).
const DRIFT_PX: f64 = 20.0;

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

/// The observation's `target` entry: `name`, `class`, `id` (the live node) and
/// `box` (`[x1, y1, x2, y2]`, pixels).
fn target_value(t: &SkillTarget) -> Value {
    Value::map([
        ("name", Value::from(t.name.as_str())),
        ("class", Value::from(t.class.as_str())),
        ("id", Value::UInt(t.node)),
        (
            "box",
            Value::Array(t.bbox.iter().map(|&x| Value::from(x)).collect()),
        ),
    ])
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

#[cfg(test)]
mod tests {
    use super::*;

    fn skills() -> Vec<SkillSpec> {
        grasp_bank::Registry::from_toml_str(grasp_bank::DINNER_SKILLS)
            .unwrap()
            .skills()
            .to_vec()
    }

    fn action(obj: &str, from: &str, to: &str) -> TaskAction {
        let line = crate::task::tests::line(obj, from, to).to_string();
        TaskAction::from_json(&line).unwrap().remove(0)
    }

    #[test]
    fn actions_map_to_pick_then_place() {
        let s = skills();
        let p = plan(&s, &action("knife", "below", "right_of")).unwrap();
        let names: Vec<_> = p.iter().map(|b| b.spec.name.as_str()).collect();
        assert_eq!(names, ["pick_knife", "place_right"]);
        assert_eq!(p[1].effects[0].0.to_string(), "right_of(knife_4, plate_2)");
        assert_eq!(p[1].pre[0].0.to_string(), "holding(hand_1, knife_4)");
        let p = plan(&s, &action("spoon", "right_of", "inside")).unwrap();
        assert_eq!(
            p.iter().map(|b| b.spec.name.as_str()).collect::<Vec<_>>(),
            ["pick_spoon", "place_inside"]
        );
        let e = plan(&s, &action("cup", "below", "inside")).unwrap_err();
        assert!(e.contains("holding(hand_1, cup_4)"), "{e}");
        let e = plan(&s, &action("fork", "below", "above")).unwrap_err();
        assert!(e.contains("above(fork_4, plate_2)"), "{e}");
    }
}
