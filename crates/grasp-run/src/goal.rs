//! Goal-based imitation (the paper's introduction): plan from the current scene
//! with the learned domain to a goal, execute the plan through the skills, and plan
//! again when an effect is missing.

use crate::env::Environment;
use crate::orchestrator::{ActionOutcome, ActionResult, Orchestrator};
use crate::task::{Atom, TaskAction};
use grasp_plan::ast::{Domain, Term};
use grasp_plan::{PlanError, PlanOptions};
use serde::Serialize;
use std::collections::BTreeMap;

/// A goal relation between objects named by class: `right_of(knife, plate)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ClassAtom {
    pub predicate: String,
    pub subject_class: String,
    pub object_class: String,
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
    StepFailed { step: String },
    /// The planner or the input failed.
    Error { message: String },
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalResult {
    #[serde(flatten)]
    pub outcome: GoalOutcome,
    /// Plans made (1 + replans).
    pub plans: u32,
    pub steps: Vec<ActionResult>,
}

/// The goal of a problem file as class-level atoms (objects typed by class).
pub fn goal_of(problem: &grasp_plan::Problem) -> Vec<ClassAtom> {
    let class: BTreeMap<&str, &str> = problem
        .objects
        .iter()
        .map(|o| (o.name.name.as_str(), o.type_name()))
        .collect();
    problem
        .goal
        .iter()
        .filter(|l| l.positive && l.atom.args.len() == 2)
        .filter_map(|l| {
            let arg = |i: usize| {
                class
                    .get(l.atom.args[i].ident().name.as_str())
                    .map(|c| c.to_string())
            };
            Some(ClassAtom {
                predicate: l.atom.predicate.name.clone(),
                subject_class: arg(0)?,
                object_class: arg(1)?,
            })
        })
        .collect()
}

/// The kind (agent / movable / static) of each type: its ancestor among those.
fn kinds(domain: &Domain) -> BTreeMap<String, String> {
    let parent: BTreeMap<&str, &str> = domain
        .types
        .iter()
        .map(|t| (t.name.name.as_str(), t.type_name()))
        .collect();
    let mut out = BTreeMap::new();
    for t in parent.keys() {
        let mut cur = *t;
        let mut kind = "static".to_owned();
        for _ in 0..32 {
            if matches!(cur, "agent" | "movable" | "static") {
                kind = cur.to_owned();
                break;
            }
            match parent.get(cur) {
                Some(p) if *p != cur => cur = p,
                _ => break,
            }
        }
        out.insert(t.to_string(), kind);
    }
    out
}

/// A grounded plan step as an action for the orchestrator. The trigger is read off
/// the schema's name (`<trigger>_<object type>_...`, as grasp names schemas) over
/// its first two parameters (the agent and the object).
fn step_action(
    domain: &Domain,
    step: &grasp_plan::PlanStep,
    classes: &BTreeMap<String, String>,
    kinds: &BTreeMap<String, String>,
) -> Option<TaskAction> {
    let a = domain.actions.iter().find(|a| a.name.name == step.action)?;
    let bind: BTreeMap<&str, &str> = a
        .parameters
        .iter()
        .zip(&step.args)
        .map(|(p, v)| (p.name.name.as_str(), v.as_str()))
        .collect();
    let ground = |args: &[Term]| -> Option<(String, String)> {
        let g = |t: &Term| match t {
            Term::Var(v) => bind.get(v.name.as_str()).map(|s| s.to_string()),
            Term::Name(n) => Some(n.name.clone()),
        };
        Some((g(args.first()?)?, g(args.get(1)?)?))
    };
    let atom = |l: &grasp_plan::ast::Literal| -> Option<Atom> {
        let (s, o) = ground(&l.atom.args)?;
        Some(Atom {
            predicate: l.atom.predicate.name.clone(),
            subject: s,
            object: o,
        })
    };
    let obj_ty = a.parameters.get(1)?.type_name();
    let trigger_pred = step
        .action
        .find(&format!("_{obj_ty}"))
        .map_or("holding", |i| &step.action[..i])
        .to_owned();
    let trigger = Atom {
        predicate: trigger_pred,
        subject: step.args.first()?.clone(),
        object: step.args.get(1)?.clone(),
    };
    let mut objects = BTreeMap::new();
    for n in &step.args {
        let class = classes.get(n).cloned().unwrap_or_else(|| n.clone());
        let kind = kinds
            .get(&class)
            .cloned()
            .unwrap_or_else(|| "static".into());
        objects.insert(n.clone(), (class, kind));
    }
    Some(TaskAction {
        trigger,
        pre: a
            .precondition
            .iter()
            .filter(|l| l.positive)
            .map(atom)
            .collect::<Option<_>>()?,
        add: a
            .effect
            .iter()
            .filter(|l| l.positive)
            .map(atom)
            .collect::<Option<_>>()?,
        del: a
            .effect
            .iter()
            .filter(|l| !l.positive)
            .map(atom)
            .collect::<Option<_>>()?,
        objects,
    })
}

/// The problem "from the live scene to `goal`" in PDDL text.
fn problem_text(
    domain: &Domain,
    objects: &[(String, String)],
    state: &[Atom],
    goal: &[Atom],
) -> String {
    let mut s = format!(
        "(define (problem live)\n  (:domain {})\n  (:objects",
        domain.name
    );
    for (n, c) in objects {
        s += &format!("\n    {n} - {}", grasp_learn::model::class_type(c));
    }
    s += ")\n  (:init";
    for a in state {
        s += &format!("\n    ({} {} {})", a.predicate, a.subject, a.object);
    }
    s += ")\n  (:goal (and";
    for a in goal {
        s += &format!("\n    ({} {} {})", a.predicate, a.subject, a.object);
    }
    s + ")))\n"
}

/// Plans with `domain` from the live scene to `goal`, executes the plan, and plans
/// again (up to `max_replans` times) when a step fails.
pub async fn run_goal<E: Environment>(
    o: &mut Orchestrator<E>,
    domain: &Domain,
    goal: &[ClassAtom],
    max_replans: u32,
) -> GoalResult {
    let kinds = kinds(domain);
    let declared: std::collections::BTreeSet<&str> = domain
        .predicates
        .iter()
        .map(|p| p.name.name.as_str())
        .collect();
    let mut result = GoalResult {
        outcome: GoalOutcome::Unsolvable,
        plans: 0,
        steps: Vec::new(),
    };
    loop {
        let objects: Vec<(String, String)> = o
            .live_objects()
            .into_iter()
            .filter(|(_, c)| kinds.contains_key(&grasp_learn::model::class_type(c)))
            .collect();
        let classes: BTreeMap<String, String> = objects.iter().cloned().collect();
        let by_class = |c: &str| objects.iter().find(|(_, k)| k == c).map(|(n, _)| n.clone());
        let Some(goal_atoms) = goal
            .iter()
            .map(|g| {
                Some(Atom {
                    predicate: g.predicate.clone(),
                    subject: by_class(&g.subject_class)?,
                    object: by_class(&g.object_class)?,
                })
            })
            .collect::<Option<Vec<_>>>()
        else {
            result.outcome = GoalOutcome::Error {
                message: "an object of the goal is not in view".into(),
            };
            return result;
        };
        if goal_atoms
            .iter()
            .any(|g| !declared.contains(g.predicate.as_str()))
        {
            // No action of the domain brings such a relation about.
            result.outcome = GoalOutcome::Unsolvable;
            return result;
        }
        let state: Vec<Atom> = o
            .live_state()
            .into_iter()
            .filter(|a| {
                declared.contains(a.predicate.as_str())
                    && classes.contains_key(&a.subject)
                    && classes.contains_key(&a.object)
            })
            .collect();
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
        let text = problem_text(domain, &objects, &state, &goal_atoms);
        let problem = match grasp_plan::parse_problem(&text) {
            Ok(p) => p,
            Err(e) => {
                result.outcome = GoalOutcome::Error {
                    message: e.to_string(),
                };
                return result;
            }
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
            let Some(act) = step_action(domain, step, &classes, &kinds) else {
                failed = Some(step.to_string());
                break;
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
