//! Goal-based imitation (the paper's introduction): plan from the current scene
//! with the learned domain to a goal, execute the plan through the skills with the
//! [`Orchestrator`], and plan again from the scene as perceived when a step does not
//! end [`ActionOutcome::Done`] or the goal is not seen after the plan. Goals name
//! objects by class, so a goal from one demonstration applies to another scene.

use crate::env::Environment;
use crate::orchestrator::{ActionOutcome, ActionResult, Orchestrator};
use crate::task::TaskAction;
use grasp_domain::{class_type, Atom, Domain, Literal, ObjectRecord, Problem, TypedName};
use grasp_plan::{PlanError, PlanOptions};
use serde::Serialize;
use std::collections::BTreeMap;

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

/// A grounded plan step as an action for the orchestrator: the schema's trigger,
/// preconditions and effects with the step's objects.
fn step_action(
    domain: &Domain,
    step: &grasp_plan::PlanStep,
    objects: &BTreeMap<String, ObjectRecord>,
) -> Result<TaskAction, String> {
    let a = domain
        .schema(&step.action)
        .ok_or_else(|| format!("the plan names no schema of the domain: {step}"))?;
    let bind: BTreeMap<&str, &str> = a
        .parameters
        .iter()
        .zip(&step.args)
        .map(|(p, v)| (p.name.as_str(), v.as_str()))
        .collect();
    let ground = |atom: &Atom| {
        atom.map_args(|t| Some(bind.get(t).map_or(t, |v| *v).to_owned()))
            .expect("total")
    };
    let trigger = a.trigger.as_ref().ok_or_else(|| {
        format!(
            "schema {} has no trigger (no `; trigger:` line in the domain)",
            a.name
        )
    })?;
    // A trigger's agent that is not a parameter is any agent: the scene's first.
    let agent = objects
        .iter()
        .find(|(_, o)| o.kind == grasp_domain::ObjectKind::Agent)
        .map(|(n, o)| (n.clone(), o.clone()));
    let trigger = trigger
        .map_args(|t| match bind.get(t) {
            Some(v) => Some((*v).to_owned()),
            None if t.starts_with('?') => agent.as_ref().map(|(n, _)| n.clone()),
            None => Some(t.to_owned()),
        })
        .ok_or_else(|| format!("no agent in view for the trigger of {}", a.name))?;
    let mut objects: BTreeMap<String, ObjectRecord> = step
        .args
        .iter()
        .filter_map(|n| Some((n.clone(), objects.get(n)?.clone())))
        .collect();
    if let Some((n, o)) = agent {
        if trigger.args.contains(&n) {
            objects.entry(n).or_insert(o);
        }
    }
    Ok(TaskAction {
        trigger,
        pre: a.pre_pos().map(ground).collect(),
        add: a.add().map(ground).collect(),
        del: a.del().map(ground).collect(),
        objects,
    })
}

/// Plans with `domain` from the live scene to `goal`, executes the plan, and plans
/// again (up to `max_replans` times) when a step fails.
pub async fn run_goal<E: Environment>(
    o: &mut Orchestrator<E>,
    domain: &Domain,
    goal: &[ClassAtom],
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
                Some((name, ObjectRecord { id, class, kind }))
            })
            .collect();
        let by_class = |c: &str| {
            objects
                .iter()
                .find(|(_, o)| class_type(&o.class) == class_type(c))
                .map(|(n, _)| n.clone())
        };
        let Some(goal_atoms) = goal
            .iter()
            .map(|g| {
                Some(Atom::binary(
                    g.predicate.clone(),
                    by_class(&g.subject_class)?,
                    by_class(&g.object_class)?,
                ))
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
                    && a.args.iter().all(|n| objects.contains_key(n))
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
