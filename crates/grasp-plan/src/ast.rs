//! The parsed (lifted) form of a domain and a problem.
//!
//! Every name keeps the position it was read at so that [`crate::check_problem`] can point at it.
//! Names are lower-case (PDDL is case-insensitive); variables keep their leading `?`.
//! `Display` writes standard PDDL back, which the tests use for round trips.

use crate::lexer::Pos;
use std::fmt;

/// A name (or `?variable`, or `:keyword`) and where it was read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ident {
    pub name: String,
    pub pos: Pos,
}

impl Ident {
    pub fn new(name: impl Into<String>, pos: Pos) -> Self {
        Ident {
            name: name.into(),
            pos,
        }
    }
}

impl fmt::Display for Ident {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name)
    }
}

/// An entry of a typed list (`a b - t`): a name and its declared type, `None` when the
/// list gave none (the type is then `object`, or for `:types` the root).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Typed {
    pub name: Ident,
    pub ty: Option<Ident>,
}

impl Typed {
    /// The type name, `object` when none was written.
    pub fn type_name(&self) -> &str {
        self.ty.as_ref().map_or(crate::OBJECT, |t| t.name.as_str())
    }
}

/// An argument of an atom: a `?variable` or a constant/object name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Term {
    Var(Ident),
    Name(Ident),
}

impl Term {
    pub fn ident(&self) -> &Ident {
        match self {
            Term::Var(i) | Term::Name(i) => i,
        }
    }
}

/// `(predicate arg...)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Atom {
    pub predicate: Ident,
    pub args: Vec<Term>,
}

impl fmt::Display for Atom {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}", self.predicate)?;
        for a in &self.args {
            write!(f, " {}", a.ident())?;
        }
        f.write_str(")")
    }
}

/// An atom or its negation `(not atom)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Literal {
    pub positive: bool,
    pub atom: Atom,
}

impl fmt::Display for Literal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.positive {
            write!(f, "{}", self.atom)
        } else {
            write!(f, "(not {})", self.atom)
        }
    }
}

/// `(name ?x - t ...)` in `:predicates`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PredicateDecl {
    pub name: Ident,
    pub params: Vec<Typed>,
}

/// An action schema: typed parameters, a conjunction of literals as precondition and a
/// conjunction of add (positive) and delete (negative) literals as effect.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Action {
    pub name: Ident,
    pub parameters: Vec<Typed>,
    pub precondition: Vec<Literal>,
    pub effect: Vec<Literal>,
}

/// A parsed `(define (domain ...))`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Domain {
    pub name: Ident,
    /// File name used in diagnostics, when known.
    pub source: Option<String>,
    /// Requirement keywords as written, e.g. `:strips`.
    pub requirements: Vec<Ident>,
    /// Declared types with their parent (`None`: a direct subtype of `object`).
    pub types: Vec<Typed>,
    pub constants: Vec<Typed>,
    pub predicates: Vec<PredicateDecl>,
    pub actions: Vec<Action>,
}

/// A parsed `(define (problem ...))`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    pub name: Ident,
    pub source: Option<String>,
    /// The `(:domain name)` it is written for.
    pub domain: Ident,
    pub requirements: Vec<Ident>,
    pub objects: Vec<Typed>,
    /// Ground atoms true initially (closed world: everything else is false).
    pub init: Vec<Atom>,
    /// A conjunction of ground literals.
    pub goal: Vec<Literal>,
}

fn write_typed_list(f: &mut fmt::Formatter<'_>, items: &[Typed]) -> fmt::Result {
    for (i, t) in items.iter().enumerate() {
        if i > 0 {
            f.write_str(" ")?;
        }
        write!(f, "{}", t.name)?;
        if let Some(ty) = &t.ty {
            write!(f, " - {ty}")?;
        }
    }
    Ok(())
}

fn write_conjunction(f: &mut fmt::Formatter<'_>, lits: &[Literal]) -> fmt::Result {
    match lits {
        [] => f.write_str("()"),
        [one] => write!(f, "{one}"),
        _ => {
            f.write_str("(and")?;
            for l in lits {
                write!(f, " {l}")?;
            }
            f.write_str(")")
        }
    }
}

fn write_requirements(f: &mut fmt::Formatter<'_>, reqs: &[Ident]) -> fmt::Result {
    if !reqs.is_empty() {
        f.write_str("  (:requirements")?;
        for r in reqs {
            write!(f, " {r}")?;
        }
        f.write_str(")\n")?;
    }
    Ok(())
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "(define (domain {})", self.name)?;
        write_requirements(f, &self.requirements)?;
        if !self.types.is_empty() {
            f.write_str("  (:types ")?;
            write_typed_list(f, &self.types)?;
            f.write_str(")\n")?;
        }
        if !self.constants.is_empty() {
            f.write_str("  (:constants ")?;
            write_typed_list(f, &self.constants)?;
            f.write_str(")\n")?;
        }
        if !self.predicates.is_empty() {
            f.write_str("  (:predicates")?;
            for p in &self.predicates {
                write!(f, " ({}", p.name)?;
                if !p.params.is_empty() {
                    f.write_str(" ")?;
                    write_typed_list(f, &p.params)?;
                }
                f.write_str(")")?;
            }
            f.write_str(")\n")?;
        }
        for a in &self.actions {
            writeln!(f, "  (:action {}", a.name)?;
            f.write_str("    :parameters (")?;
            write_typed_list(f, &a.parameters)?;
            f.write_str(")\n    :precondition ")?;
            write_conjunction(f, &a.precondition)?;
            f.write_str("\n    :effect ")?;
            write_conjunction(f, &a.effect)?;
            f.write_str(")\n")?;
        }
        f.write_str(")\n")
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "(define (problem {})", self.name)?;
        writeln!(f, "  (:domain {})", self.domain)?;
        write_requirements(f, &self.requirements)?;
        if !self.objects.is_empty() {
            f.write_str("  (:objects ")?;
            write_typed_list(f, &self.objects)?;
            f.write_str(")\n")?;
        }
        f.write_str("  (:init")?;
        for a in &self.init {
            write!(f, " {a}")?;
        }
        f.write_str(")\n  (:goal ")?;
        // `(:goal ())` is rejected by some tools; an empty conjunction is `(and)`.
        if self.goal.is_empty() {
            f.write_str("(and)")?;
        } else {
            write_conjunction(f, &self.goal)?;
        }
        f.write_str("))\n")
    }
}
