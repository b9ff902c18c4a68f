//! grasp's planner: reads the typed STRIPS domains grasp learns (plus negative
//! preconditions), grounds them and searches for a plan, in process.
//!
//! Fast Downward and VAL remain the reference tools (the tests and the benchmark run them),
//! but they start a Python interpreter and translate the task for every call, about a quarter
//! of a second; planning online, between two skills, needs an answer in milliseconds and
//! without a Python installation.
//!
//! ```
//! let domain = grasp_plan::parse_domain(
//!     "(define (domain d) (:requirements :strips :typing)
//!        (:types knife plate)
//!        (:predicates (below ?o - knife ?p - plate) (inside ?o - knife ?p - plate))
//!        (:action put_inside :parameters (?o - knife ?p - plate)
//!          :precondition (below ?o ?p)
//!          :effect (and (inside ?o ?p) (not (below ?o ?p)))))",
//! ).unwrap();
//! let problem = grasp_plan::parse_problem(
//!     "(define (problem p) (:domain d) (:objects knife_1 - knife plate_1 - plate)
//!        (:init (below knife_1 plate_1)) (:goal (inside knife_1 plate_1)))",
//! ).unwrap();
//! let solution = grasp_plan::plan(&domain, &problem, &Default::default()).unwrap();
//! assert_eq!(solution.plan.to_string(), "(put_inside knife_1 plate_1)\n; cost = 1 (unit cost)\n");
//! ```
//!
//! The pipeline is [`parse_domain`]/[`parse_problem`] → [`check_problem`] → [`ground`] →
//! [`search()`], wrapped by [`plan`]; [`validate_plan`] replays a plan on the lifted domain.

pub mod ast;
mod check;
mod error;
mod ground;
pub mod heuristic;
pub mod lexer;
mod parse;
pub mod search;
mod validate;

pub use ast::{Domain, Problem};
pub use check::{check_domain, check_problem};
pub use error::{Diagnostic, Diagnostics, Error, Limit, ParseError, PlanError, Severity};
pub use ground::{Fact, GroundAction, Task};
pub use lexer::Pos;
pub use parse::{parse_domain, parse_plan, parse_problem, SUPPORTED_REQUIREMENTS};
pub use search::{search, SearchStats, Strategy};
pub use validate::{validate_plan, ValidationError};

use std::fmt;
use std::path::Path;
use std::time::{Duration, Instant};

/// The root of every type hierarchy.
pub const OBJECT: &str = "object";

/// How [`plan`] searches and when it gives up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanOptions {
    pub strategy: Strategy,
    /// Use the relaxed plan's applicable actions as preferred operators
    /// ([`Strategy::Greedy`] only). On by default: it usually cuts expansions severalfold.
    pub preferred_operators: bool,
    /// Give up after expanding this many states ([`PlanError::LimitReached`]).
    pub max_expansions: Option<u64>,
    /// Give up after this much search time (grounding not included).
    pub time_limit: Option<Duration>,
    /// Refuse tasks that ground to more actions than this, to bound memory.
    pub max_ground_actions: usize,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            strategy: Strategy::Greedy,
            preferred_operators: true,
            max_expansions: None,
            time_limit: None,
            max_ground_actions: 1_000_000,
        }
    }
}

impl PlanOptions {
    /// Options for shortest plans (A* with h_max).
    pub fn optimal() -> Self {
        PlanOptions {
            strategy: Strategy::Optimal,
            ..Self::default()
        }
    }
}

/// One plan step: a schema name and its object arguments, lower-case.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct PlanStep {
    pub action: String,
    pub args: Vec<String>,
}

impl fmt::Display for PlanStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}", self.action)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        f.write_str(")")
    }
}

/// A sequential plan. `Display` writes the format VAL's `Validate` and Fast Downward use:
/// one `(action arg...)` per line, then `; cost = N (unit cost)`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Plan {
    pub steps: Vec<PlanStep>,
}

impl Plan {
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// The plan's cost: every action costs 1.
    pub fn cost(&self) -> usize {
        self.steps.len()
    }
}

impl fmt::Display for Plan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for s in &self.steps {
            writeln!(f, "{s}")?;
        }
        writeln!(f, "; cost = {} (unit cost)", self.cost())
    }
}

impl Task {
    /// Turns ground action ids (as returned by [`search()`]) into a plan.
    pub fn to_plan(&self, actions: &[u32]) -> Plan {
        Plan {
            steps: actions
                .iter()
                .map(|&a| {
                    let act = &self.actions[a as usize];
                    PlanStep {
                        action: self.schema_names[act.schema as usize].clone(),
                        args: act
                            .args
                            .iter()
                            .map(|&o| self.object_names[o as usize].clone())
                            .collect(),
                    }
                })
                .collect(),
        }
    }
}

/// A plan and how it was found.
#[derive(Debug, Clone)]
pub struct Solution {
    pub plan: Plan,
    pub stats: SearchStats,
    /// Warning-level diagnostics of the input (errors prevent planning).
    pub warnings: Diagnostics,
}

/// Checks and grounds a domain and problem. Fails with [`PlanError::Invalid`] when the check
/// finds errors, or [`PlanError::LimitReached`] past `max_ground_actions`.
pub fn ground(
    domain: &Domain,
    problem: &Problem,
    max_ground_actions: usize,
) -> Result<Task, PlanError> {
    let diags = check_problem(domain, problem);
    if diags.has_errors() {
        return Err(PlanError::Invalid(diags));
    }
    ground::ground_checked(domain, problem, max_ground_actions)
}

/// Plans for `problem` in `domain`.
///
/// Returns [`PlanError::Invalid`] when the input has errors, [`PlanError::Unsolvable`] when
/// the goal is provably unreachable, and [`PlanError::LimitReached`] when a limit of
/// `options` stopped the search first.
pub fn plan(
    domain: &Domain,
    problem: &Problem,
    options: &PlanOptions,
) -> Result<Solution, PlanError> {
    let start = Instant::now();
    let diags = check_problem(domain, problem);
    if diags.has_errors() {
        return Err(PlanError::Invalid(diags));
    }
    let with_time = |mut s: SearchStats| {
        s.ground_time = start.elapsed().saturating_sub(s.search_time);
        s
    };
    let task = ground::ground_checked(domain, problem, options.max_ground_actions)?;
    match search(&task, options) {
        Ok((actions, stats)) => Ok(Solution {
            plan: task.to_plan(&actions),
            stats: with_time(stats),
            warnings: Diagnostics(diags.0),
        }),
        Err(PlanError::Unsolvable { stats }) => Err(PlanError::Unsolvable {
            stats: with_time(stats),
        }),
        Err(PlanError::LimitReached { limit, stats }) => Err(PlanError::LimitReached {
            limit,
            stats: with_time(stats),
        }),
        Err(e) => Err(e),
    }
}

fn read(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads and parses a domain file; errors and diagnostics name the file.
pub fn read_domain(path: &Path) -> Result<Domain, Error> {
    let name = path.display().to_string();
    let mut d = parse_domain(&read(path)?).map_err(|e| e.in_file(&name))?;
    d.source = Some(name);
    Ok(d)
}

/// Reads and parses a problem file; errors and diagnostics name the file.
pub fn read_problem(path: &Path) -> Result<Problem, Error> {
    let name = path.display().to_string();
    let mut p = parse_problem(&read(path)?).map_err(|e| e.in_file(&name))?;
    p.source = Some(name);
    Ok(p)
}

/// Reads a plan file (one `(action arg...)` per line).
pub fn read_plan(path: &Path) -> Result<Plan, Error> {
    let name = path.display().to_string();
    Ok(parse_plan(&read(path)?).map_err(|e| e.in_file(name))?)
}

/// [`read_domain`] + [`read_problem`] + [`plan`].
pub fn plan_files(domain: &Path, problem: &Path, options: &PlanOptions) -> Result<Solution, Error> {
    let d = read_domain(domain)?;
    let p = read_problem(problem)?;
    Ok(plan(&d, &p, options)?)
}

#[cfg(test)]
mod fuzz;
