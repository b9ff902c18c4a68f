//! `grasp._native`: the Python extension of grasp (PyO3). Thin over the library crates:
//! conversion of Python values to their types and back, the GIL released while they work.
//! The public Python API is the `grasp` package (`pysrc/grasp/__init__.py`), which
//! normalises paths, texts and dicts before calling in here.
//!
//! * [`ocsort`]: `OCSort`, grasp-track's OC-SORT with boxmot's array layout.
//! * [`learn`]: `Learner` and `learn_file`, grasp-learn's streaming Phase I (paper III).
//! * [`plan`]: `Domain`, `Problem`, `parse_domain`, `parse_problem`, `plan` (grasp-plan).
//! * [`eval`]: `eval_actions`, `eval_domain`, the scores of `grasp eval`.
//! * [`signals`]: Ctrl-C in the long calls made with the GIL released.

use pyo3::prelude::*;

mod eval;
mod frame;
mod learn;
mod ocsort;
mod plan;
mod signals;

pyo3::create_exception!(
    _native,
    PddlError,
    pyo3::exceptions::PyValueError,
    "A PDDL text that does not parse or does not check; `file`, `line` and `col` locate the first error when known."
);
pyo3::create_exception!(
    _native,
    Unsolvable,
    pyo3::exceptions::PyRuntimeError,
    "The planner proved the problem has no plan (exit 11 of `grasp plan`)."
);
pyo3::create_exception!(
    _native,
    LimitReached,
    pyo3::exceptions::PyRuntimeError,
    "The planner stopped at its limit of states or seconds (exit 12 of `grasp plan`)."
);

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PddlError", py.get_type::<PddlError>())?;
    m.add("Unsolvable", py.get_type::<Unsolvable>())?;
    m.add("LimitReached", py.get_type::<LimitReached>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<ocsort::PyOcSort>()?;
    m.add_class::<learn::PyLearner>()?;
    m.add_class::<learn::PyLearnResult>()?;
    m.add_function(wrap_pyfunction!(learn::learn_file, m)?)?;
    m.add_function(wrap_pyfunction!(learn::default_config, m)?)?;
    m.add_class::<plan::PyDomain>()?;
    m.add_class::<plan::PyProblem>()?;
    m.add_function(wrap_pyfunction!(plan::parse_domain, m)?)?;
    m.add_function(wrap_pyfunction!(plan::parse_problem, m)?)?;
    m.add_function(wrap_pyfunction!(plan::read_domain, m)?)?;
    m.add_function(wrap_pyfunction!(plan::read_problem, m)?)?;
    m.add_function(wrap_pyfunction!(plan::plan, m)?)?;
    m.add_function(wrap_pyfunction!(eval::eval_actions, m)?)?;
    m.add_function(wrap_pyfunction!(eval::eval_domain, m)?)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    Ok(())
}

/// Runs the `grasp` command line `args` (program name first) in this process, the GIL
/// released; returns its exit code.
#[pyfunction]
fn cli_main(py: Python<'_>, args: Vec<String>) -> u8 {
    py.detach(|| grasp_cli::main_from(args))
}
