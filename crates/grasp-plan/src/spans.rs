//! Where the parts of a domain or problem were read: a side table of positions.
//!
//! [`grasp_domain::Domain`] and [`grasp_domain::Problem`] are plain data, built by the
//! learner in process as well as read from files, so they carry no positions. The reader
//! returns the positions beside the value instead: a [`DomainSpans`] (or [`ProblemSpans`])
//! mirrors the value's lists index for index, so that `spans.actions[i].precondition[j]`
//! is where `domain.actions[i].precondition[j]` was written.
//!
//! [`LoadedDomain`] and [`LoadedProblem`] hold a value and its spans. The checks and the
//! planner take anything that is [`AsDomain`] / [`AsProblem`]: a plain value (diagnostics
//! then have no position) or a loaded one (diagnostics point into the text).
//!
//! The spans describe the value *as read*. After changing a loaded value, take it out
//! ([`LoadedDomain::into_inner`]) so that stale positions are not reported.

use crate::lexer::Pos;
use grasp_domain::{Domain, Problem};
use std::ops::Deref;

/// Where an entry of a typed list (`knife_1 - knife`, `?o - knife`, `knife - movable`) was
/// read.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TypedSpan {
    /// The name.
    pub name: Pos,
    /// The type after `-`; `None` when the list gave no type (the type is then `object`).
    pub ty: Option<Pos>,
}

/// Where an atom was read: its predicate and each argument.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct AtomSpan {
    /// The predicate name.
    pub predicate: Pos,
    /// Each argument, in order.
    pub args: Vec<Pos>,
}

/// Where a predicate declaration was read.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PredicateSpans {
    /// The predicate name.
    pub name: Pos,
    /// Its parameters.
    pub params: Vec<TypedSpan>,
}

/// Where the parts of an action schema were read.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SchemaSpans {
    /// The action name.
    pub name: Pos,
    /// The parameters.
    pub parameters: Vec<TypedSpan>,
    /// The atom of each precondition literal.
    pub precondition: Vec<AtomSpan>,
    /// The atom of each effect literal.
    pub effect: Vec<AtomSpan>,
    /// The atom of the `; trigger:` comment, when there is one.
    pub trigger: Option<AtomSpan>,
}

/// Positions of a parsed domain, parallel to the lists of its [`Domain`].
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct DomainSpans {
    /// The file the text came from, when known; diagnostics name it.
    pub file: Option<String>,
    /// The domain name.
    pub name: Pos,
    /// Each requirement keyword.
    pub requirements: Vec<Pos>,
    /// Each declared type.
    pub types: Vec<TypedSpan>,
    /// Each constant.
    pub constants: Vec<TypedSpan>,
    /// Each predicate declaration.
    pub predicates: Vec<PredicateSpans>,
    /// Each action schema.
    pub actions: Vec<SchemaSpans>,
}

/// Positions of a parsed problem, parallel to the lists of its [`Problem`].
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ProblemSpans {
    /// The file the text came from, when known; diagnostics name it.
    pub file: Option<String>,
    /// The problem name.
    pub name: Pos,
    /// The domain name of `(:domain NAME)`.
    pub domain: Pos,
    /// Each requirement keyword.
    pub requirements: Vec<Pos>,
    /// Each object.
    pub objects: Vec<TypedSpan>,
    /// Each atom of `:init`.
    pub init: Vec<AtomSpan>,
    /// The atom of each goal literal.
    pub goal: Vec<AtomSpan>,
}

/// A domain read from text, with the positions it was read at.
///
/// Dereferences to the [`Domain`], so it can be passed wherever a `&Domain` is expected;
/// passed to [`crate::check_domain`], [`crate::check_problem`] or [`crate::plan`] as
/// itself, it makes their diagnostics point into the text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadedDomain {
    /// The domain.
    pub domain: Domain,
    /// Where its parts were read.
    pub spans: DomainSpans,
}

/// A problem read from text, with the positions it was read at (see [`LoadedDomain`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadedProblem {
    /// The problem.
    pub problem: Problem,
    /// Where its parts were read.
    pub spans: ProblemSpans,
}

impl LoadedDomain {
    /// The domain, without its positions.
    pub fn into_inner(self) -> Domain {
        self.domain
    }

    /// Names the file the text came from, so that diagnostics read `file:line:col: ...`.
    pub fn in_file(mut self, file: impl Into<String>) -> Self {
        self.spans.file = Some(file.into());
        self
    }
}

impl LoadedProblem {
    /// The problem, without its positions.
    pub fn into_inner(self) -> Problem {
        self.problem
    }

    /// Names the file the text came from, so that diagnostics read `file:line:col: ...`.
    pub fn in_file(mut self, file: impl Into<String>) -> Self {
        self.spans.file = Some(file.into());
        self
    }
}

impl Deref for LoadedDomain {
    type Target = Domain;
    fn deref(&self) -> &Domain {
        &self.domain
    }
}

impl Deref for LoadedProblem {
    type Target = Problem;
    fn deref(&self) -> &Problem {
        &self.problem
    }
}

impl From<LoadedDomain> for Domain {
    fn from(l: LoadedDomain) -> Domain {
        l.domain
    }
}

impl From<LoadedProblem> for Problem {
    fn from(l: LoadedProblem) -> Problem {
        l.problem
    }
}

/// A domain to check or plan on, with its positions when it was read from text:
/// [`Domain`] (no positions) or [`LoadedDomain`].
pub trait AsDomain {
    /// The domain.
    fn as_domain(&self) -> &Domain;
    /// Where its parts were read, if it was read from text.
    fn domain_spans(&self) -> Option<&DomainSpans>;
}

/// A problem to check or plan for, with its positions when it was read from text:
/// [`Problem`] (no positions) or [`LoadedProblem`].
pub trait AsProblem {
    /// The problem.
    fn as_problem(&self) -> &Problem;
    /// Where its parts were read, if it was read from text.
    fn problem_spans(&self) -> Option<&ProblemSpans>;
}

impl AsDomain for Domain {
    fn as_domain(&self) -> &Domain {
        self
    }
    fn domain_spans(&self) -> Option<&DomainSpans> {
        None
    }
}

impl AsDomain for LoadedDomain {
    fn as_domain(&self) -> &Domain {
        &self.domain
    }
    fn domain_spans(&self) -> Option<&DomainSpans> {
        Some(&self.spans)
    }
}

impl<T: AsDomain + ?Sized> AsDomain for &T {
    fn as_domain(&self) -> &Domain {
        (**self).as_domain()
    }
    fn domain_spans(&self) -> Option<&DomainSpans> {
        (**self).domain_spans()
    }
}

impl AsProblem for Problem {
    fn as_problem(&self) -> &Problem {
        self
    }
    fn problem_spans(&self) -> Option<&ProblemSpans> {
        None
    }
}

impl AsProblem for LoadedProblem {
    fn as_problem(&self) -> &Problem {
        &self.problem
    }
    fn problem_spans(&self) -> Option<&ProblemSpans> {
        Some(&self.spans)
    }
}

impl<T: AsProblem + ?Sized> AsProblem for &T {
    fn as_problem(&self) -> &Problem {
        (**self).as_problem()
    }
    fn problem_spans(&self) -> Option<&ProblemSpans> {
        (**self).problem_spans()
    }
}

/// The `i`-th span of an optional list: `None` without spans, or past the end of a list
/// that no longer matches its value.
pub(crate) fn nth<T>(spans: Option<&[T]>, i: usize) -> Option<&T> {
    spans.and_then(|s| s.get(i))
}
