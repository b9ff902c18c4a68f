//! grasp's planner: reads the typed STRIPS domains grasp learns (plus negative
//! preconditions), checks them, grounds them and searches for a plan, in process.
//!
//! Fast Downward and VAL remain the reference tools (the tests and the benchmark run them),
//! but they start a Python interpreter and translate the task for every call, about a quarter
//! of a second; planning online, between two skills, needs an answer in milliseconds and
//! without a Python installation.
//!
//! # Types
//!
//! The planner reads into and plans on [`grasp_domain`]'s [`Domain`] and [`Problem`]
//! (re-exported here), the types the learner builds: a domain learned in process is planned
//! on as it is, without going through text.
//!
//! ```
//! use grasp_domain::{Atom, Literal, PredicateDecl, Schema, TypedName};
//! use grasp_plan::{plan, Domain, PlanOptions, Problem};
//!
//! let atom = |p: &str, a: &[&str]| Atom::new(p, a.iter().map(|s| s.to_string()).collect());
//! let domain = Domain {
//!     name: "d".into(),
//!     requirements: vec![":strips".into(), ":typing".into()],
//!     types: vec![TypedName::new("knife", "object"), TypedName::new("plate", "object")],
//!     predicates: vec![PredicateDecl::untyped("below", 2), PredicateDecl::untyped("inside", 2)],
//!     actions: vec![Schema {
//!         name: "put_inside".into(),
//!         parameters: vec![TypedName::new("?o", "knife"), TypedName::new("?p", "plate")],
//!         precondition: vec![Literal::pos(atom("below", &["?o", "?p"]))],
//!         effect: vec![
//!             Literal::pos(atom("inside", &["?o", "?p"])),
//!             Literal::neg(atom("below", &["?o", "?p"])),
//!         ],
//!         trigger: None,
//!     }],
//!     ..Domain::default()
//! };
//! let problem = Problem {
//!     name: "p".into(),
//!     domain: "d".into(),
//!     objects: vec![TypedName::new("knife_1", "knife"), TypedName::new("plate_1", "plate")],
//!     init: vec![atom("below", &["knife_1", "plate_1"])],
//!     goal: vec![Literal::pos(atom("inside", &["knife_1", "plate_1"]))],
//!     ..Problem::default()
//! };
//! let solution = plan(&domain, &problem, &PlanOptions::default()).unwrap();
//! assert_eq!(solution.plan.to_string(), "(put_inside knife_1 plate_1)\n; cost = 1 (unit cost)\n");
//!
//! // A mistake in memory is reported without a position.
//! let mut broken = problem.clone();
//! broken.goal[0].atom.predicate = "on".into();
//! let e = plan(&domain, &broken, &PlanOptions::default()).unwrap_err();
//! assert_eq!(e.to_string(), "invalid domain or problem:\nerror: undeclared predicate `on` in `:goal`");
//! ```
//!
//! # Text
//!
//! [`parse_domain`] and [`parse_problem`] read PDDL text into the same types (names
//! lower-cased, variables with their `?`, untyped entries of type `object`, a
//! `; trigger: (holding ?a ?o)` comment inside an action as that schema's
//! [`trigger`](grasp_domain::Schema::trigger)); grasp-domain's `Display` writes them back.
//! Positions are not part of those types: [`parse_domain_spanned`] and
//! [`parse_problem_spanned`] return them beside the value, as a [`LoadedDomain`] /
//! [`LoadedProblem`] (a value and its [`DomainSpans`] / [`ProblemSpans`]). The checks and
//! the planner take either kind of input ([`AsDomain`], [`AsProblem`]); given loaded ones,
//! their diagnostics say where. [`read_domain`] and [`read_problem`] read files into loaded
//! values that name the file, so `plan(&read_domain(d)?, &read_problem(p)?, &options)`
//! reports `domain.pddl:12:5: error: ...`.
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
//! // Written back and read again, the domain is the same value.
//! assert_eq!(grasp_plan::parse_domain(&domain.to_string()).unwrap(), domain);
//!
//! // With spans, a check points into the text.
//! let text = "(define (problem p) (:domain d) (:objects knife_1 - knife)\n  (:init) (:goal (on knife_1)))";
//! let problem = grasp_plan::parse_problem_spanned(text).unwrap().in_file("p.pddl");
//! let diags = grasp_plan::check_problem(&domain, &problem);
//! assert_eq!(diags.to_string(), "p.pddl:2:19: error: undeclared predicate `on` in `:goal`");
//! ```
//!
//! The pipeline is [`parse_domain`]/[`parse_problem`] → [`check_problem`] → [`ground`] →
//! [`search()`], wrapped by [`plan`]; [`validate_plan`] replays a plan on the lifted domain.

mod check;
mod error;
#[doc(hidden)]
pub mod fuzzing;
mod ground;
pub mod heuristic;
pub mod lexer;
mod parse;
pub mod search;
mod spans;
#[doc(hidden)]
pub mod testkit;
mod validate;

pub use check::{check_domain, check_problem};
pub use error::{Diagnostic, Diagnostics, Error, Limit, ParseError, PlanError, Severity};
pub use grasp_domain::{Domain, Problem, OBJECT};
pub use ground::{Fact, GroundAction, Task};
pub use lexer::Pos;
pub use parse::{
    parse_domain, parse_domain_spanned, parse_plan, parse_problem, parse_problem_spanned,
    SUPPORTED_REQUIREMENTS,
};
pub use search::{search, SearchStats, Strategy};
pub use spans::{
    AsDomain, AsProblem, AtomSpan, DomainSpans, LoadedDomain, LoadedProblem, PredicateSpans,
    ProblemSpans, SchemaSpans, TypedSpan,
};
pub use validate::{validate_plan, ValidationError};

use std::fmt;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How [`plan`] searches and when it gives up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanOptions {
    /// How the search orders states.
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
    /// Stop when this flag is raised ([`PlanError::Cancelled`]): another thread (a
    /// watcher of Ctrl-C, a caller that no longer needs the plan) cancels the search,
    /// which checks the flag at every expansion.
    pub cancel: Option<Cancel>,
}

/// A flag that cancels a running search from another thread ([`PlanOptions::cancel`]).
/// Clones share the flag; two options are equal when they hold the same flag.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A flag not raised yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Raises the flag: a search holding it stops at its next expansion.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether the flag was raised.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

impl PartialEq for Cancel {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for Cancel {}

/// Default bound on expanded states: memory grows with the states the search
/// keeps, so an unbounded search of a large unsolvable task grows until the
/// machine runs out.
pub const DEFAULT_MAX_EXPANSIONS: u64 = 2_000_000;

/// Default bound on search time.
pub const DEFAULT_TIME_LIMIT: Duration = Duration::from_secs(120);

impl Default for PlanOptions {
    /// Greedy best-first with preferred operators, bounded by
    /// [`DEFAULT_MAX_EXPANSIONS`], [`DEFAULT_TIME_LIMIT`] and a million ground actions.
    fn default() -> Self {
        PlanOptions {
            strategy: Strategy::Greedy,
            preferred_operators: true,
            max_expansions: Some(DEFAULT_MAX_EXPANSIONS),
            time_limit: Some(DEFAULT_TIME_LIMIT),
            max_ground_actions: 1_000_000,
            cancel: None,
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
    /// The schema's name.
    pub action: String,
    /// The objects bound to its parameters, in order.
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
    /// The steps, in order.
    pub steps: Vec<PlanStep>,
}

impl Plan {
    /// The number of steps.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// True for the empty plan (the goal holds initially).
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
    /// The plan.
    pub plan: Plan,
    /// What grounding and search did.
    pub stats: SearchStats,
    /// Warning-level diagnostics of the input (errors prevent planning).
    pub warnings: Diagnostics,
}

/// Checks and grounds a domain and problem. Fails with [`PlanError::Invalid`] when the check
/// finds errors, or [`PlanError::LimitReached`] past `max_ground_actions`.
pub fn ground(
    domain: &impl AsDomain,
    problem: &impl AsProblem,
    max_ground_actions: usize,
) -> Result<Task, PlanError> {
    let diags = check_problem(domain, problem);
    if diags.has_errors() {
        return Err(PlanError::Invalid(diags));
    }
    ground::ground_checked(domain.as_domain(), problem.as_problem(), max_ground_actions)
}

/// Plans for `problem` in `domain`.
///
/// Either may be a plain [`Domain`] / [`Problem`], as goal mode builds in memory, or a
/// [`LoadedDomain`] / [`LoadedProblem`] read from text, whose diagnostics then carry
/// positions. Returns [`PlanError::Invalid`] when the input has errors,
/// [`PlanError::Unsolvable`] when the goal is provably unreachable, and
/// [`PlanError::LimitReached`] when a limit of `options` stopped the search first, and
/// [`PlanError::Cancelled`] when its [`Cancel`] flag was raised.
pub fn plan(
    domain: &impl AsDomain,
    problem: &impl AsProblem,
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
    let task = ground::ground_checked(
        domain.as_domain(),
        problem.as_problem(),
        options.max_ground_actions,
    )?;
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
        Err(PlanError::Cancelled { stats }) => Err(PlanError::Cancelled {
            stats: with_time(stats),
        }),
        Err(e) => Err(e),
    }
}

fn read(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|error| Error::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// Reads and parses a domain file, keeping positions: parse errors, and the diagnostics of
/// [`check_domain`], [`check_problem`] and [`plan`] given the result, name the file, line and
/// column. The result dereferences to the [`Domain`]; [`LoadedDomain::into_inner`] drops the
/// positions.
pub fn read_domain(path: &Path) -> Result<LoadedDomain, Error> {
    let name = path.display().to_string();
    let d = parse_domain_spanned(&read(path)?).map_err(|e| e.in_file(&name))?;
    Ok(d.in_file(name))
}

/// Reads and parses a problem file, keeping positions (see [`read_domain`]).
pub fn read_problem(path: &Path) -> Result<LoadedProblem, Error> {
    let name = path.display().to_string();
    let p = parse_problem_spanned(&read(path)?).map_err(|e| e.in_file(&name))?;
    Ok(p.in_file(name))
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

#[cfg(test)]
mod tests {
    /// Issue 25 row 14: the I/O error's text was in the message and the error's
    /// `source` too, so a printer of the chain (anyhow's `{:#}`) said it twice.
    #[test]
    fn a_read_error_says_its_cause_once() {
        let e = super::read_domain(std::path::Path::new("/nonexistent/d.pddl")).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("cannot read /nonexistent/d.pddl: "),
            "{text}"
        );
        assert!(std::error::Error::source(&e).is_none(), "{text}");
    }

    #[test]
    fn searches_are_bounded_by_default() {
        for o in [super::PlanOptions::default(), super::PlanOptions::optimal()] {
            assert!(
                o.max_expansions.is_some() && o.time_limit.is_some(),
                "{o:?}"
            );
        }
    }
}
