//! Goal-based imitation (the paper's introduction): plan from the current scene
//! with the learned domain to a goal, execute the plan through the skills with the
//! [`Orchestrator`], and plan again from the scene as perceived when a step does not
//! end [`ActionOutcome::Done`] or the goal is not seen after the plan. Goals name
//! objects by class, so a goal from one demonstration applies to another scene;
//! with several objects of one class ([`GoalAtom`]: two knives, each with its own
//! place), each goal object of that class is matched to its own live instance, the
//! plan is made over the instances, and each step acts on the instances it names.

use crate::env::AsyncEnvironment;
use crate::orchestrator::{ActionOutcome, ActionResult, Orchestrator};
use crate::task::TaskAction;
use grasp_domain::{
    class_type, Atom, Domain, Literal, ObjectKind, ObjectRecord, Problem, TypedName,
};
use grasp_plan::{PlanError, PlanOptions};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// A goal relation between objects named by class: `right_of(knife, plate)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ClassAtom {
    /// The predicate, as the learned domain names it (`right_of`).
    pub predicate: String,
    /// The class of the subject (as the problem's types name it); the live object
    /// of that class first by name stands for it.
    pub subject_class: String,
    /// The class of the object.
    pub object_class: String,
}

/// An object of a goal: its class, and a key telling goal objects of one class
/// apart (the same key is the same object; the problem's object name, say).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct GoalObject {
    /// The class (as the problem's types name it).
    pub class: String,
    /// Goal objects of one class with different keys are different instances.
    pub key: String,
}

/// A goal relation between goal objects: `right_of(knife #1, plate)`,
/// `left_of(knife #2, plate)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct GoalAtom {
    /// The predicate, as the learned domain names it.
    pub predicate: String,
    /// The subject.
    pub subject: GoalObject,
    /// The object.
    pub object: GoalObject,
}

impl GoalAtom {
    /// A class-level atom: each class is one object.
    pub fn from_class_atom(a: &ClassAtom) -> GoalAtom {
        let obj = |c: &str| GoalObject {
            class: c.to_owned(),
            key: class_type(c),
        };
        GoalAtom {
            predicate: a.predicate.clone(),
            subject: obj(&a.subject_class),
            object: obj(&a.object_class),
        }
    }
}

/// How a goal run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum GoalOutcome {
    /// Every goal relation holds on the live scene graph.
    Reached,
    /// No plan reaches the goal from the current state with the learned domain.
    Unsolvable,
    /// A plan step failed and no replanning was left.
    StepFailed {
        /// The failed step in VAL's form (`(holding_knife_right_of hand_1 knife_4
        /// plate_2)`), or why the goal is not seen.
        step: String,
    },
    /// The planner or the input failed (a goal object out of view, a schema
    /// without a trigger).
    Error {
        /// The error, in words.
        message: String,
    },
}

/// What a goal run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalResult {
    /// How it ended.
    #[serde(flatten)]
    pub outcome: GoalOutcome,
    /// Plans made (1 + replans).
    pub plans: u32,
    /// Every plan step executed, across plans, as the orchestrator reported it.
    pub steps: Vec<ActionResult>,
}

impl std::fmt::Display for GoalOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GoalOutcome::Reached => f.write_str("Reached"),
            GoalOutcome::Unsolvable => {
                f.write_str("Unsolvable: no plan reaches the goal with the learned domain")
            }
            GoalOutcome::StepFailed { step } => write!(f, "Step failed: {step}"),
            GoalOutcome::Error { message } => write!(f, "Error: {message}"),
        }
    }
}

/// The goal of a problem as class-level atoms (objects typed by class).
pub fn goal_of(problem: &Problem) -> Vec<ClassAtom> {
    problem
        .goal
        .iter()
        .filter(|l| l.positive && l.atom.args.len() == 2)
        .filter_map(|l| {
            let class = |i: usize| problem.object_type(&l.atom.args[i]).map(str::to_owned);
            Some(ClassAtom {
                predicate: l.atom.predicate.clone(),
                subject_class: class(0)?,
                object_class: class(1)?,
            })
        })
        .collect()
}

/// The goal of a problem over its objects: objects of one class stay apart (keyed
/// by the problem's object names).
pub fn goal_instances(problem: &Problem) -> Vec<GoalAtom> {
    problem
        .goal
        .iter()
        .filter(|l| l.positive && l.atom.args.len() == 2)
        .filter_map(|l| {
            let obj = |i: usize| {
                let name = &l.atom.args[i];
                Some(GoalObject {
                    class: problem.object_type(name)?.to_owned(),
                    key: name.clone(),
                })
            };
            Some(GoalAtom {
                predicate: l.atom.predicate.clone(),
                subject: obj(0)?,
                object: obj(1)?,
            })
        })
        .collect()
}

/// A grounded plan step as an action for the orchestrator: the schema's trigger,
/// preconditions and effects with the step's objects. A variable of the trigger
/// that is not a parameter (`?a` of `holding(?a, ?o)` when the schema has no agent
/// parameter) stands for the live agent (the first agent by name when there are
/// several).
fn step_action(
    domain: &Domain,
    step: &grasp_plan::PlanStep,
    objects: &BTreeMap<String, ObjectRecord>,
) -> Result<TaskAction, String> {
    let a = domain
        .schema(&step.action)
        .ok_or_else(|| format!("the plan names no schema of the domain: {step}"))?;
    let mut bind: BTreeMap<&str, &str> = a
        .parameters
        .iter()
        .zip(&step.args)
        .map(|(p, v)| (p.name.as_str(), v.as_str()))
        .collect();
    let agent = objects
        .iter()
        .find(|(_, o)| o.kind == ObjectKind::Agent)
        .map(|(n, _)| n.as_str());
    let trigger = a.trigger.as_ref().ok_or_else(|| {
        format!(
            "schema {} has no trigger (no `; trigger:` line in the domain)",
            a.name
        )
    })?;
    let mut extra = Vec::new();
    for v in &trigger.args {
        if !bind.contains_key(v.as_str()) {
            let agent = agent.ok_or_else(|| {
                format!(
                    "schema {}: the trigger's {v} is no parameter and no agent is in view",
                    a.name
                )
            })?;
            bind.insert(v.as_str(), agent);
            extra.push(agent.to_owned());
        }
    }
    let ground = |atom: &Atom| {
        atom.map_args(|t| Some(bind.get(t).map_or(t, |v| *v).to_owned()))
            .expect("total")
    };
    let objects = step
        .args
        .iter()
        .chain(&extra)
        .filter_map(|n| Some((n.clone(), objects.get(n)?.clone())))
        .collect();
    Ok(TaskAction {
        trigger: ground(trigger),
        pre: a.pre_pos().map(ground).collect(),
        add: a.add().map(ground).collect(),
        del: a.del().map(ground).collect(),
        objects,
    })
}

/// Plans with `domain` from the live scene to `goal`, executes the plan, and plans
/// again (up to `max_replans` times) when a step fails. Each class of the goal is
/// one object ([`run_goal_instances`] keeps several of one class apart).
pub async fn run_goal<E: AsyncEnvironment>(
    o: &mut Orchestrator<E>,
    domain: &Domain,
    goal: &[ClassAtom],
    max_replans: u32,
) -> GoalResult {
    let goal: Vec<GoalAtom> = goal.iter().map(GoalAtom::from_class_atom).collect();
    run_goal_instances(o, domain, &goal, max_replans).await
}

/// The live objects standing for the goal's objects: with `by_name` (the live
/// perception gives its own, stable ids), a goal object named as a live object of
/// its class (`bin_10`) is that object; otherwise a class with one goal object takes
/// its live object first by name; a class with several takes as many live
/// instances, among its longest-lived, matched so that most goal atoms already
/// hold. `None` when a class has fewer live instances than goal objects.
fn match_goal(
    goal: &[GoalAtom],
    objects: &BTreeMap<String, ObjectRecord>,
    first_seen: &dyn Fn(u64) -> u64,
    state: &[Atom],
    by_name: bool,
) -> Option<BTreeMap<(String, String), String>> {
    let mut keys: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for g in goal {
        for o in [&g.subject, &g.object] {
            let ks = keys.entry(class_type(&o.class)).or_default();
            if !ks.contains(&o.key) {
                ks.push(o.key.clone());
            }
        }
    }
    let mut out = BTreeMap::new();
    for (class, ks) in &keys {
        let mut live: Vec<&String> = objects
            .iter()
            .filter(|(_, o)| class_type(&o.class) == *class)
            .map(|(n, _)| n)
            .collect();
        let mut ks = ks.clone();
        if by_name {
            ks.retain(|k| match live.iter().position(|n| *n == k) {
                Some(i) => {
                    out.insert((class.clone(), k.clone()), live.remove(i).clone());
                    false
                }
                None => true,
            });
            if ks.is_empty() {
                continue;
            }
        }
        let ks = &ks;
        if ks.len() == 1 {
            out.insert((class.clone(), ks[0].clone()), live.first()?.to_string());
            continue;
        }
        if live.len() < ks.len() {
            return None;
        }
        live.sort_by_key(|n| (first_seen(objects[*n].id), objects[*n].id));
        live.truncate(ks.len() + 2);
        out.extend(best_matching(class, ks, &live, goal, state));
    }
    Some(out)
}

/// The injective map of the keys `ks` of `class` to `live` objects under which most
/// goal atoms about them already hold in `state` (ties: the first in `live` order).
fn best_matching(
    class: &str,
    ks: &[String],
    live: &[&String],
    goal: &[GoalAtom],
    state: &[Atom],
) -> BTreeMap<(String, String), String> {
    fn rec(
        k: usize,
        used: &mut Vec<usize>,
        score: &dyn Fn(usize, usize) -> usize,
        n: usize,
        nk: usize,
        best: &mut (usize, Vec<usize>),
        acc: usize,
    ) {
        if k == nk {
            if best.1.is_empty() || acc > best.0 {
                *best = (acc, used.clone());
            }
            return;
        }
        for c in 0..n {
            if !used.contains(&c) {
                used.push(c);
                rec(k + 1, used, score, n, nk, best, acc + score(k, c));
                used.pop();
            }
        }
    }
    let score = |k: usize, c: usize| {
        goal.iter()
            .filter(|g| class_type(&g.subject.class) == class && g.subject.key == ks[k])
            .filter(|g| {
                state.iter().any(|a| {
                    a.predicate == g.predicate
                        && a.subject() == Some(live[c].as_str())
                        && a.object()
                            .is_some_and(|o| goal_object_could_be(o, &g.object))
                })
            })
            .count()
    };
    let mut best = (0, Vec::new());
    rec(
        0,
        &mut Vec::new(),
        &score,
        live.len(),
        ks.len(),
        &mut best,
        0,
    );
    ks.iter()
        .zip(best.1)
        .map(|(k, c)| ((class.to_owned(), k.clone()), live[c].to_string()))
        .collect()
}

/// Whether the live object named `name` (`plate_2`) is of the goal object's class.
fn goal_object_could_be(name: &str, g: &GoalObject) -> bool {
    name.rsplit_once('_')
        .is_some_and(|(c, _)| class_type(c) == class_type(&g.class))
}

/// [`run_goal`] over instances: goal objects of one class with different keys are
/// different live instances (two knives, each with its own place).
pub async fn run_goal_instances<E: AsyncEnvironment>(
    o: &mut Orchestrator<E>,
    domain: &Domain,
    goal: &[GoalAtom],
    max_replans: u32,
) -> GoalResult {
    let declared: std::collections::BTreeSet<&str> =
        domain.predicates.iter().map(|p| p.name.as_str()).collect();
    let mut result = GoalResult {
        outcome: GoalOutcome::Unsolvable,
        plans: 0,
        steps: Vec::new(),
    };
    loop {
        // The live objects whose class is a type of the domain, with their kind.
        let objects: BTreeMap<String, ObjectRecord> = o
            .live_objects()
            .into_iter()
            .filter_map(|(name, class, id)| {
                let kind = domain.kind_of_type(&class_type(&class))?;
                Some((name, ObjectRecord::new(id, class, kind)))
            })
            .collect();
        let state: Vec<Atom> = o
            .live_state()
            .into_iter()
            .filter(|a| {
                declared.contains(a.predicate.as_str())
                    && a.args.iter().all(|n| objects.contains_key(n))
            })
            .collect();
        // (in a block: no borrow of the orchestrator lives across an await)
        let matched = {
            let first_seen = |id: u64| o.first_seen(id).unwrap_or(u64::MAX);
            match_goal(goal, &objects, &first_seen, &state, o.perception_ids())
        };
        let Some(matched) = matched else {
            result.outcome = GoalOutcome::Error {
                message: "an object of the goal is not in view".into(),
            };
            return result;
        };
        let inst = |g: &GoalObject| matched[&(class_type(&g.class), g.key.clone())].clone();
        let goal_atoms: Vec<Atom> = goal
            .iter()
            .map(|g| Atom::binary(g.predicate.clone(), inst(&g.subject), inst(&g.object)))
            .collect();
        // Classes with several goal objects, and static objects (the destination
        // container of several of one class): the steps act on the instances they
        // name, not on any live object of the class.
        let mut per_class: BTreeMap<String, BTreeSet<&str>> = BTreeMap::new();
        for g in goal {
            for x in [&g.subject, &g.object] {
                per_class
                    .entry(class_type(&x.class))
                    .or_default()
                    .insert(x.key.as_str());
            }
        }
        for (name, rec) in &objects {
            if rec.kind == ObjectKind::Static
                || per_class
                    .get(&class_type(&rec.class))
                    .is_some_and(|k| k.len() > 1)
            {
                o.bind(name.clone(), rec.id);
            }
        }
        if goal_atoms
            .iter()
            .any(|g| !declared.contains(g.predicate.as_str()))
        {
            // No action of the domain brings such a relation about.
            result.outcome = GoalOutcome::Unsolvable;
            return result;
        }
        if goal_atoms.iter().all(|g| state.contains(g)) {
            result.outcome = GoalOutcome::Reached;
            return result;
        }
        if result.plans > max_replans {
            result.outcome = GoalOutcome::StepFailed {
                step: "the goal is not seen after the last plan".into(),
            };
            return result;
        }
        let problem = Problem {
            name: "live".into(),
            domain: domain.name.clone(),
            requirements: Vec::new(),
            objects: objects
                .iter()
                .map(|(n, o)| TypedName::new(n.clone(), class_type(&o.class)))
                .collect(),
            init: state,
            goal: goal_atoms.into_iter().map(Literal::pos).collect(),
        };
        result.plans += 1;
        let plan = match grasp_plan::plan(domain, &problem, &PlanOptions::default()) {
            Ok(s) => s.plan,
            Err(PlanError::Unsolvable { .. }) => {
                result.outcome = GoalOutcome::Unsolvable;
                return result;
            }
            Err(e) => {
                result.outcome = GoalOutcome::Error {
                    message: e.to_string(),
                };
                return result;
            }
        };
        let mut failed = None;
        for step in &plan.steps {
            let act = match step_action(domain, step, &objects) {
                Ok(a) => a,
                Err(message) => {
                    result.outcome = GoalOutcome::Error { message };
                    return result;
                }
            };
            let r = o.run_action(result.steps.len(), &act).await;
            let ok = r.outcome == ActionOutcome::Done;
            result.steps.push(r);
            if !ok {
                failed = Some(step.to_string());
                break;
            }
        }
        match failed {
            None => {} // the loop checks the goal on the live graph
            Some(step) if result.plans > max_replans => {
                result.outcome = GoalOutcome::StepFailed { step };
                return result;
            }
            Some(_) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOMAIN: &str = "(define (domain d)
  (:requirements :strips :typing)
  (:types agent movable static - object knife - movable hand - agent plate - static)
  (:predicates (below ?x - object ?y - object) (left_of ?x - object ?y - object))
  (:action holding_knife_left_of
    ; trigger: (holding ?a ?o)
    :parameters (?a - hand ?o - knife ?p - plate)
    :precondition (below ?o ?p)
    :effect (and (left_of ?o ?p) (not (below ?o ?p)))))";

    fn objects() -> BTreeMap<String, ObjectRecord> {
        let rec = |id, class: &str, kind| ObjectRecord::new(id, class, kind);
        [
            ("hand_1".to_string(), rec(1, "hand", ObjectKind::Agent)),
            (
                "knife_12".to_string(),
                rec(12, "knife", ObjectKind::Movable),
            ),
            (
                "knife_13".to_string(),
                rec(13, "knife", ObjectKind::Movable),
            ),
            ("plate_2".to_string(), rec(2, "plate", ObjectKind::Static)),
        ]
        .into_iter()
        .collect()
    }

    #[test]
    fn steps_ground_the_trigger_with_or_without_the_agent_parameter() {
        let mut d = grasp_plan::parse_domain(DOMAIN).unwrap();
        let step = |args: &[&str]| grasp_plan::PlanStep {
            action: "holding_knife_left_of".into(),
            args: args.iter().map(|s| s.to_string()).collect(),
        };
        let with = step_action(&d, &step(&["hand_1", "knife_13", "plate_2"]), &objects()).unwrap();
        assert_eq!(with.trigger.to_string(), "holding(hand_1, knife_13)");
        assert_eq!(with.pre[0].to_string(), "below(knife_13, plate_2)");
        // the lifted schema without `?a`: the trigger's agent is the live one
        d.actions[0].parameters.remove(0);
        let without = step_action(&d, &step(&["knife_13", "plate_2"]), &objects()).unwrap();
        assert_eq!(without, with);
        let mut no_agent = objects();
        no_agent.remove("hand_1");
        let e = step_action(&d, &step(&["knife_13", "plate_2"]), &no_agent).unwrap_err();
        assert!(e.contains("no agent is in view"), "{e}");
    }

    #[test]
    fn goal_objects_of_one_class_get_their_own_instances() {
        let objects = objects();
        let g = |p: &str, key: &str| GoalAtom {
            predicate: p.into(),
            subject: GoalObject {
                class: "knife".into(),
                key: key.into(),
            },
            object: GoalObject {
                class: "plate".into(),
                key: "plate".into(),
            },
        };
        let goal = [g("left_of", "a"), g("below", "b")];
        // knife_13 already below the plate: it stands for `b`, knife_12 for `a`
        let state = [Atom::binary("below", "knife_13", "plate_2")];
        let m = match_goal(&goal, &objects, &|id| id, &state, false).unwrap();
        assert_eq!(m[&("knife".into(), "a".into())], "knife_12");
        assert_eq!(m[&("knife".into(), "b".into())], "knife_13");
        let state = [Atom::binary("below", "knife_12", "plate_2")];
        let m = match_goal(&goal, &objects, &|id| id, &state, false).unwrap();
        assert_eq!(m[&("knife".into(), "a".into())], "knife_13");
        assert_eq!(m[&("knife".into(), "b".into())], "knife_12");
        // three knives in the goal, two in view
        let goal3 = [g("left_of", "a"), g("below", "b"), g("below", "c")];
        assert!(match_goal(&goal3, &objects, &|id| id, &state, false).is_none());
        // class-level goals: one knife, the first by name
        let one = [GoalAtom::from_class_atom(&ClassAtom {
            predicate: "left_of".into(),
            subject_class: "knife".into(),
            object_class: "plate".into(),
        })];
        let m = match_goal(&one, &objects, &|id| id, &state, false).unwrap();
        assert_eq!(m[&("knife".into(), "knife".into())], "knife_12");
        // a perception with stable ids: a goal object named as a live one is it,
        // whatever holds already
        let named = |p: &str, key: &str| GoalAtom {
            subject: GoalObject {
                class: "knife".into(),
                key: key.into(),
            },
            ..g(p, "x")
        };
        let goal = [named("left_of", "knife_13"), named("below", "knife_12")];
        let state = [Atom::binary("below", "knife_13", "plate_2")];
        let m = match_goal(&goal, &objects, &|id| id, &state, true).unwrap();
        assert_eq!(m[&("knife".into(), "knife_13".into())], "knife_13");
        assert_eq!(m[&("knife".into(), "knife_12".into())], "knife_12");
        let m = match_goal(&goal, &objects, &|id| id, &state, false).unwrap();
        assert_eq!(m[&("knife".into(), "knife_12".into())], "knife_13");
    }
}
