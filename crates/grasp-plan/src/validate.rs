//! A plan simulator on the lifted domain, independent of grounding and search.
//!
//! It applies each step's schema to a set of ground atoms (deletes first, then adds, as PDDL
//! prescribes), checking argument types and preconditions, and checks the goal at the end.
//! Because it shares no code with [`crate::ground`] or [`crate::search`], agreeing with it
//! (and with VAL in the tests) is meaningful evidence that plans are right.

use crate::check::TypeTable;
use crate::Plan;
use grasp_domain::{Domain, Literal, Problem, Schema};
use rustc_hash::{FxHashMap, FxHashSet};

/// Why a plan does not solve a problem. Steps are numbered from 1.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ValidationError {
    /// The domain has no schema of this name.
    #[error("step {step}: unknown action `{action}`")]
    UnknownAction {
        /// The step.
        step: usize,
        /// The name.
        action: String,
    },
    /// The step has too few or too many arguments.
    #[error("step {step}: `{action}` takes {expected} arguments, found {found}")]
    Arity {
        /// The step.
        step: usize,
        /// The schema.
        action: String,
        /// Its number of parameters.
        expected: usize,
        /// The number of arguments.
        found: usize,
    },
    /// An argument is neither a constant nor an object.
    #[error("step {step}: unknown object `{object}`")]
    UnknownObject {
        /// The step.
        step: usize,
        /// The argument.
        object: String,
    },
    /// An argument's type is not the parameter's type or below.
    #[error("step {step}: `{object}` is not of type `{expected}` required by `{param}`")]
    WrongType {
        /// The step.
        step: usize,
        /// The argument.
        object: String,
        /// The parameter, `?o`.
        param: String,
        /// The parameter's type.
        expected: String,
    },
    /// A precondition is false in the state the step is applied to.
    #[error("step {step} {action}: precondition {literal} does not hold")]
    Precondition {
        /// The step.
        step: usize,
        /// The step as written, `(move a b)`.
        action: String,
        /// The ground literal, `(not (on a b))`.
        literal: String,
    },
    /// A goal literal is false after the last step.
    #[error("goal {literal} does not hold after the plan")]
    Goal {
        /// The ground literal.
        literal: String,
    },
}

type GroundAtom = (String, Vec<String>);

fn ground(l: &Literal, binding: &FxHashMap<&str, &str>) -> GroundAtom {
    (
        l.atom.predicate.clone(),
        l.atom
            .args
            .iter()
            .map(|t| {
                if t.starts_with('?') {
                    binding.get(t.as_str()).copied().unwrap_or("").to_string()
                } else {
                    t.clone()
                }
            })
            .collect(),
    )
}

fn show(positive: bool, (p, args): &GroundAtom) -> String {
    let atom = if args.is_empty() {
        format!("({p})")
    } else {
        format!("({p} {})", args.join(" "))
    };
    if positive {
        atom
    } else {
        format!("(not {atom})")
    }
}

/// Simulates `plan` from the problem's initial state. Returns the final state's atoms
/// (sorted, as `(pred arg...)` strings) when every step is applicable and the goal holds.
///
/// # Errors
///
/// The first failing step's [`ValidationError`]: [`UnknownAction`](ValidationError::UnknownAction),
/// [`Arity`](ValidationError::Arity), [`UnknownObject`](ValidationError::UnknownObject),
/// [`WrongType`](ValidationError::WrongType) or [`Precondition`](ValidationError::Precondition);
/// [`ValidationError::Goal`] when every step applies but a goal literal is false at the end.
pub fn validate_plan(
    domain: &Domain,
    problem: &Problem,
    plan: &Plan,
) -> Result<Vec<String>, ValidationError> {
    let types = TypeTable::new(domain);
    let objects: FxHashMap<&str, usize> = domain
        .constants
        .iter()
        .chain(&problem.objects)
        .map(|o| (o.name.as_str(), types.get(&o.ty).unwrap_or(0)))
        .collect();
    let actions: FxHashMap<&str, &Schema> = domain
        .actions
        .iter()
        .map(|a| (a.name.as_str(), a))
        .collect();
    let mut state: FxHashSet<GroundAtom> = problem
        .init
        .iter()
        .map(|a| (a.predicate.clone(), a.args.clone()))
        .collect();

    for (i, s) in plan.steps.iter().enumerate() {
        let step = i + 1;
        let Some(a) = actions.get(s.action.as_str()) else {
            return Err(ValidationError::UnknownAction {
                step,
                action: s.action.clone(),
            });
        };
        if a.parameters.len() != s.args.len() {
            return Err(ValidationError::Arity {
                step,
                action: s.action.clone(),
                expected: a.parameters.len(),
                found: s.args.len(),
            });
        }
        let mut binding: FxHashMap<&str, &str> = FxHashMap::default();
        for (p, o) in a.parameters.iter().zip(&s.args) {
            let Some(&ot) = objects.get(o.as_str()) else {
                return Err(ValidationError::UnknownObject {
                    step,
                    object: o.clone(),
                });
            };
            let pt = types.get(&p.ty).unwrap_or(0);
            if !types.is_subtype(ot, pt) {
                return Err(ValidationError::WrongType {
                    step,
                    object: o.clone(),
                    param: p.name.clone(),
                    expected: p.ty.clone(),
                });
            }
            binding.insert(&p.name, o);
        }
        for l in &a.precondition {
            let g = ground(l, &binding);
            if state.contains(&g) != l.positive {
                return Err(ValidationError::Precondition {
                    step,
                    action: s.to_string(),
                    literal: show(l.positive, &g),
                });
            }
        }
        let (adds, dels): (Vec<&Literal>, Vec<&Literal>) =
            a.effect.iter().partition(|l| l.positive);
        for l in dels {
            state.remove(&ground(l, &binding));
        }
        for l in adds {
            state.insert(ground(l, &binding));
        }
    }
    for l in &problem.goal {
        let g = ground(l, &FxHashMap::default());
        if state.contains(&g) != l.positive {
            return Err(ValidationError::Goal {
                literal: show(l.positive, &g),
            });
        }
    }
    let mut out: Vec<String> = state.iter().map(|g| show(true, g)).collect();
    out.sort();
    Ok(out)
}
