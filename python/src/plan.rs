//! `Domain`, `Problem`, their readers and `plan`: grasp-plan's PDDL reader (errors at
//! file:line:col), checks and greedy / optimal search, as `grasp plan` runs them.

use crate::{LimitReached, PddlError, Unsolvable};
use grasp_plan::{
    check_domain, Cancel, Diagnostics, LoadedDomain, LoadedProblem, ParseError, PlanError,
    PlanOptions, Strategy,
};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::time::Duration;

fn parse_err(py: Python<'_>, e: &ParseError) -> PyErr {
    located(
        py,
        e.to_string(),
        e.file.clone(),
        Some((e.pos.line, e.pos.col)),
    )
}

fn diag_err(py: Python<'_>, what: &str, d: &Diagnostics) -> PyErr {
    let first = d.errors().next();
    located(
        py,
        format!("invalid {what}:\n{d}"),
        first.and_then(|x| x.file.clone()),
        first.and_then(|x| x.pos.map(|p| (p.line, p.col))),
    )
}

/// A `PddlError` with `file`, `line` and `col` set (None when unknown).
fn located(py: Python<'_>, msg: String, file: Option<String>, pos: Option<(u32, u32)>) -> PyErr {
    let e = PddlError::new_err(msg);
    let v = e.value(py);
    let _ = v.setattr("file", file);
    let _ = v.setattr("line", pos.map(|p| p.0));
    let _ = v.setattr("col", pos.map(|p| p.1));
    e
}

fn read_err(py: Python<'_>, e: grasp_plan::Error) -> PyErr {
    match e {
        grasp_plan::Error::Io { .. } => PyOSError::new_err(e.to_string()),
        grasp_plan::Error::Parse(p) => parse_err(py, &p),
        grasp_plan::Error::Plan(p) => PyValueError::new_err(p.to_string()),
    }
}

/// A parsed and checked PDDL domain (`str()` gives its PDDL text).
#[pyclass(module = "grasp._native", name = "Domain", frozen)]
pub struct PyDomain {
    d: LoadedDomain,
}

/// A parsed PDDL problem (`str()` gives its PDDL text).
#[pyclass(module = "grasp._native", name = "Problem", frozen)]
pub struct PyProblem {
    p: LoadedProblem,
}

#[pymethods]
impl PyDomain {
    /// The domain's name.
    #[getter]
    fn name(&self) -> &str {
        &self.d.domain.name
    }
    /// Requirement keywords (`:strips`, ...).
    #[getter]
    fn requirements(&self) -> Vec<String> {
        self.d.domain.requirements.clone()
    }
    /// Declared types as `(name, parent)`.
    #[getter]
    fn types(&self) -> Vec<(String, String)> {
        let t = &self.d.domain.types;
        t.iter().map(|t| (t.name.clone(), t.ty.clone())).collect()
    }
    /// Declared predicates as `(name, [(parameter, type), ...])`.
    #[getter]
    fn predicates(&self) -> Vec<(String, Vec<(String, String)>)> {
        let p = &self.d.domain.predicates;
        p.iter()
            .map(|p| {
                let ps = p.params.iter().map(|t| (t.name.clone(), t.ty.clone()));
                (p.name.clone(), ps.collect())
            })
            .collect()
    }
    /// The action schemas' names, in order.
    #[getter]
    fn actions(&self) -> Vec<String> {
        let a = &self.d.domain.actions;
        a.iter().map(|a| a.name.clone()).collect()
    }
    /// Warnings of the checks (the domain is usable).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        let d = check_domain(&self.d);
        d.warnings().map(|w| w.to_string()).collect()
    }
    fn __str__(&self) -> String {
        self.d.domain.to_string()
    }
    fn __repr__(&self) -> String {
        format!(
            "<grasp.Domain {} with {} actions>",
            self.d.domain.name,
            self.d.domain.actions.len()
        )
    }
}

#[pymethods]
impl PyProblem {
    /// The problem's name.
    #[getter]
    fn name(&self) -> &str {
        &self.p.problem.name
    }
    /// The domain it is written for.
    #[getter]
    fn domain(&self) -> &str {
        &self.p.problem.domain
    }
    /// Objects as `(name, type)`.
    #[getter]
    fn objects(&self) -> Vec<(String, String)> {
        let o = &self.p.problem.objects;
        o.iter().map(|t| (t.name.clone(), t.ty.clone())).collect()
    }
    /// The initial atoms, as PDDL text.
    #[getter]
    fn init(&self) -> Vec<String> {
        self.p.problem.init.iter().map(|a| a.to_string()).collect()
    }
    /// The goal literals, as PDDL text.
    #[getter]
    fn goal(&self) -> Vec<String> {
        self.p.problem.goal.iter().map(|a| a.to_string()).collect()
    }
    fn __str__(&self) -> String {
        self.p.problem.to_string()
    }
    fn __repr__(&self) -> String {
        format!(
            "<grasp.Problem {} for {}>",
            self.p.problem.name, self.p.problem.domain
        )
    }
}

fn checked(py: Python<'_>, d: LoadedDomain) -> PyResult<PyDomain> {
    let diags = check_domain(&d);
    if diags.has_errors() {
        return Err(diag_err(py, "domain", &diags));
    }
    Ok(PyDomain { d })
}

/// Parses and checks a domain from its text; `file` names it in messages.
#[pyfunction]
#[pyo3(signature = (text, file=None))]
pub fn parse_domain(py: Python<'_>, text: &str, file: Option<String>) -> PyResult<PyDomain> {
    let d = grasp_plan::parse_domain_spanned(text).map_err(|e| {
        let e = match &file {
            Some(f) => e.in_file(f),
            None => e,
        };
        parse_err(py, &e)
    })?;
    let d = match file {
        Some(f) => d.in_file(f),
        None => d,
    };
    checked(py, d)
}

/// Parses a problem from its text; `file` names it in messages.
#[pyfunction]
#[pyo3(signature = (text, file=None))]
pub fn parse_problem(py: Python<'_>, text: &str, file: Option<String>) -> PyResult<PyProblem> {
    let p = grasp_plan::parse_problem_spanned(text).map_err(|e| {
        let e = match &file {
            Some(f) => e.in_file(f),
            None => e,
        };
        parse_err(py, &e)
    })?;
    Ok(PyProblem {
        p: match file {
            Some(f) => p.in_file(f),
            None => p,
        },
    })
}

/// Reads, parses and checks a domain file.
#[pyfunction]
pub fn read_domain(py: Python<'_>, path: PathBuf) -> PyResult<PyDomain> {
    let d = grasp_plan::read_domain(&path).map_err(|e| read_err(py, e))?;
    checked(py, d)
}

/// Reads and parses a problem file.
#[pyfunction]
pub fn read_problem(py: Python<'_>, path: PathBuf) -> PyResult<PyProblem> {
    let p = grasp_plan::read_problem(&path).map_err(|e| read_err(py, e))?;
    Ok(PyProblem { p })
}

/// A plan for `problem` with `domain` as `[(action, [arg, ...]), ...]`; raises
/// `Unsolvable` or `LimitReached` as `grasp plan` exits 11 or 12. The search runs with
/// the GIL released and stops within a moment of Ctrl-C (`KeyboardInterrupt`).
#[pyfunction]
#[pyo3(signature = (domain, problem, optimal=false, time_limit=grasp_plan::DEFAULT_TIME_LIMIT.as_secs_f64(), max_expansions=grasp_plan::DEFAULT_MAX_EXPANSIONS))]
pub fn plan(
    py: Python<'_>,
    domain: &PyDomain,
    problem: &PyProblem,
    optimal: bool,
    time_limit: f64,
    max_expansions: u64,
) -> PyResult<Vec<(String, Vec<String>)>> {
    let (d, p) = (&domain.d, &problem.p);
    if p.problem.domain != d.domain.name {
        return Err(PddlError::new_err(format!(
            "the problem is for domain `{}`, but the domain is `{}`",
            p.problem.domain, d.domain.name
        )));
    }
    if !(time_limit.is_finite() && time_limit > 0.0 && time_limit <= 1e9) {
        return Err(PyValueError::new_err(format!(
            "time_limit = {time_limit}: expected a positive number of seconds"
        )));
    }
    let mut opts = if optimal {
        PlanOptions::optimal()
    } else {
        PlanOptions::default()
    };
    opts.time_limit = Some(Duration::from_secs_f64(time_limit));
    opts.max_expansions = Some(max_expansions);
    if optimal {
        opts.strategy = Strategy::Optimal;
    }
    let cancel = Cancel::new();
    opts.cancel = Some(cancel.clone());
    match crate::signals::interruptible(py, &cancel, || grasp_plan::plan(d, p, &opts))? {
        Ok(sol) => Ok(sol
            .plan
            .steps
            .into_iter()
            .map(|s| (s.action, s.args))
            .collect()),
        Err(PlanError::Invalid(diags)) => Err(diag_err(py, "domain or problem", &diags)),
        Err(e @ PlanError::Unsolvable { .. }) => Err(Unsolvable::new_err(e.to_string())),
        Err(e @ PlanError::LimitReached { .. }) => Err(LimitReached::new_err(e.to_string())),
        // Only `signals::interruptible` raises the flag, and it returns Python's exception then.
        Err(e @ PlanError::Cancelled { .. }) => Err(PyRuntimeError::new_err(e.to_string())),
    }
}

impl PyDomain {
    /// The domain, for the scores.
    pub(crate) fn domain(&self) -> &grasp_plan::Domain {
        &self.d.domain
    }
}
