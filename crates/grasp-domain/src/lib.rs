//! The symbolic layer of grasp as plain data: what Phase I produces and Phase II
//! consumes.
//!
//! One definition of each concept, shared by every crate that deals in symbols:
//! the learner builds these types, the planner plans on them, the policy bank's
//! skill signatures and the orchestrator's tasks are written in them.
//!
//! * [`atom`]: [`Atom`] (a predicate over names or `?variables`) and [`Literal`]
//!   (an atom or its negation), with the short text syntax the skill registry uses.
//! * [`pddl`]: [`Domain`], [`Problem`], [`Schema`] (with its explicit trigger),
//!   [`TypedName`], [`PredicateDecl`], and their PDDL text (`Display`).
//! * [`kind`]: [`ObjectKind`], the ontology's agent / movable / static (paper V, Discussion).
//! * [`name`]: the naming rules: PDDL identifiers, object names `<class>_<id>`,
//!   type names of classes. One normaliser for the whole project.
//! * [`report`]: the records of `report.json` and of the action stream, with the
//!   `version` every reader checks.
//! * [`results`]: the record of a Phase II run (`results.json`), with its own version.
//! * [`timeline`]: the records of a timeline file (`grasp learn --timeline`, read by
//!   `grasp view`), with their own version.
//!
//! Nothing here does input or output beyond (de)serialising these records; the
//! PDDL *reader* with located errors is `grasp-plan`.

pub mod atom;
pub mod kind;
pub mod name;
pub mod pddl;
pub mod report;
pub mod results;
pub mod timeline;

pub use atom::{Atom, Literal, LiteralSyntaxError};
pub use kind::ObjectKind;
pub use name::{class_type, class_types, ident, is_symbol, object_name, pred_name};
pub use pddl::{Domain, PredicateDecl, Problem, Schema, TypedName, OBJECT, REQUIREMENTS};
pub use report::{
    ActionRecord, MutexGroup, ObjectRecord, Ontology, OntologyEntry, Report, ReportAction,
    ReportError, SchemaEvidence, StreamAction, REPORT_VERSION,
};
pub use results::{ResultsError, RunAction, RunCall, RunResults, RESULTS_VERSION};
