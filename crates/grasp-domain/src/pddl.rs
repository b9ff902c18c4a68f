//! Domains, problems and schemas, and their PDDL text.
//!
//! The subset grasp learns and plans in: STRIPS with typing and negative
//! preconditions. A precondition and an effect are conjunctions of literals; a
//! goal is a conjunction of ground literals; the initial state lists the ground
//! atoms that hold (closed world).
//!
//! `Display` writes PDDL that Fast Downward's translator and VAL's parser accept:
//! `(:requirements ...)` as given, types and objects grouped by parent, predicates
//! with typed parameters, an empty precondition as `(and)` (VAL rejects an action
//! without one). A schema's trigger, which PDDL has no place for, is written as a
//! comment line `; trigger: (holding ?a ?o)` inside its action; other tools skip
//! it, and grasp's reader takes it back.

use crate::{Atom, Literal, ObjectKind};
use std::fmt::{self, Write as _};

/// The root of every type hierarchy.
pub const OBJECT: &str = "object";

/// The requirements of every domain grasp learns.
pub const REQUIREMENTS: [&str; 3] = [":strips", ":typing", ":negative-preconditions"];

/// The comment that carries a schema's trigger in PDDL text.
pub const TRIGGER_COMMENT: &str = "; trigger:";

/// A name and its type: a parameter `?o - knife`, an object `knife_4 - knife`, a
/// type `knife - movable` (its parent), a constant.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TypedName {
    /// The name (`?o` for a variable).
    pub name: String,
    /// Its type, [`OBJECT`] when none was given.
    pub ty: String,
}

impl TypedName {
    /// `name - ty`.
    pub fn new(name: impl Into<String>, ty: impl Into<String>) -> TypedName {
        TypedName {
            name: name.into(),
            ty: ty.into(),
        }
    }
}

impl fmt::Display for TypedName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} - {}", self.name, self.ty)
    }
}

/// `(name ?x - t ...)` in `:predicates`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PredicateDecl {
    /// The predicate.
    pub name: String,
    /// Its typed parameters.
    pub params: Vec<TypedName>,
}

impl PredicateDecl {
    /// A predicate whose `arity` parameters are all `object`s (`?x0 - object ...`),
    /// as the learner declares relation predicates.
    pub fn untyped(name: impl Into<String>, arity: usize) -> PredicateDecl {
        PredicateDecl {
            name: name.into(),
            params: (0..arity)
                .map(|i| TypedName::new(format!("?x{i}"), OBJECT))
                .collect(),
        }
    }
}

/// A lifted action schema: typed parameters, a conjunction of literals as
/// precondition, add (positive) and delete (negative) literals as effect, and the
/// functional relation that triggers it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    /// The schema's name.
    pub name: String,
    /// Typed parameters, in order.
    pub parameters: Vec<TypedName>,
    /// Literals that must hold before.
    pub precondition: Vec<Literal>,
    /// Literals made true (positive) or false (negative).
    pub effect: Vec<Literal>,
    /// The functional relation over the parameters whose episode is the action
    /// (Algorithm 1's `r_f`, e.g. `holding(?a, ?o)`). `None` for schemas read from a
    /// domain that does not say.
    pub trigger: Option<Atom>,
}

impl Schema {
    /// The positive preconditions.
    pub fn pre_pos(&self) -> impl Iterator<Item = &Atom> {
        self.precondition
            .iter()
            .filter(|l| l.positive)
            .map(|l| &l.atom)
    }

    /// The negative preconditions.
    pub fn pre_neg(&self) -> impl Iterator<Item = &Atom> {
        self.precondition
            .iter()
            .filter(|l| !l.positive)
            .map(|l| &l.atom)
    }

    /// The add effects.
    pub fn add(&self) -> impl Iterator<Item = &Atom> {
        self.effect.iter().filter(|l| l.positive).map(|l| &l.atom)
    }

    /// The delete effects.
    pub fn del(&self) -> impl Iterator<Item = &Atom> {
        self.effect.iter().filter(|l| !l.positive).map(|l| &l.atom)
    }

    /// The type of a parameter.
    pub fn param_type(&self, var: &str) -> Option<&str> {
        self.parameters
            .iter()
            .find(|p| p.name == var)
            .map(|p| p.ty.as_str())
    }
}

/// A PDDL domain.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Domain {
    /// The domain's name.
    pub name: String,
    /// Requirement keywords with their colon (`:strips`).
    pub requirements: Vec<String>,
    /// Declared types with their parent, in declaration order.
    pub types: Vec<TypedName>,
    /// Constants.
    pub constants: Vec<TypedName>,
    /// Declared predicates.
    pub predicates: Vec<PredicateDecl>,
    /// The action schemas.
    pub actions: Vec<Schema>,
}

impl Domain {
    /// The schema of this name.
    pub fn schema(&self, name: &str) -> Option<&Schema> {
        self.actions.iter().find(|s| s.name == name)
    }

    /// The parent of a declared type.
    pub fn parent(&self, ty: &str) -> Option<&str> {
        self.types
            .iter()
            .find(|t| t.name == ty)
            .map(|t| t.ty.as_str())
    }

    /// Whether `ty` is `ancestor` or one of its subtypes.
    pub fn is_subtype(&self, ty: &str, ancestor: &str) -> bool {
        let mut cur = ty;
        for _ in 0..=self.types.len() {
            if cur == ancestor {
                return true;
            }
            match self.parent(cur) {
                Some(p) if p != cur => cur = p,
                _ => return ancestor == OBJECT,
            }
        }
        false
    }

    /// The ontology kind of a type: the first of `agent`, `movable`, `static`
    /// among the type and its ancestors.
    pub fn kind_of_type(&self, ty: &str) -> Option<ObjectKind> {
        let mut cur = ty;
        for _ in 0..=self.types.len() {
            if let Some(k) = ObjectKind::from_type_name(cur) {
                return Some(k);
            }
            match self.parent(cur) {
                Some(p) if p != cur => cur = p,
                _ => return None,
            }
        }
        None
    }

    /// Whether a predicate is declared.
    pub fn has_predicate(&self, name: &str) -> bool {
        self.predicates.iter().any(|p| p.name == name)
    }
}

/// A PDDL problem.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Problem {
    /// The problem's name.
    pub name: String,
    /// The `(:domain name)` it is written for.
    pub domain: String,
    /// Requirement keywords of the problem file, if any.
    pub requirements: Vec<String>,
    /// Typed objects.
    pub objects: Vec<TypedName>,
    /// Ground atoms true initially (everything else is false).
    pub init: Vec<Atom>,
    /// A conjunction of ground literals.
    pub goal: Vec<Literal>,
}

impl Problem {
    /// The type of an object.
    pub fn object_type(&self, name: &str) -> Option<&str> {
        self.objects
            .iter()
            .find(|o| o.name == name)
            .map(|o| o.ty.as_str())
    }
}

/// Writes `a b - parent` lines, grouped by parent in first-seen order.
fn typed_list(out: &mut String, items: &[TypedName], indent: &str) {
    let mut parents: Vec<&str> = Vec::new();
    for t in items {
        if !parents.contains(&t.ty.as_str()) {
            parents.push(&t.ty);
        }
    }
    for p in parents {
        let names: Vec<&str> = items
            .iter()
            .filter(|t| t.ty == p)
            .map(|t| t.name.as_str())
            .collect();
        let _ = write!(out, "\n{indent}{} - {p}", names.join(" "));
    }
}

/// A conjunction: one literal alone, else `(and ...)` one per line.
fn conjunction(out: &mut String, lits: &[Literal], indent: &str) {
    if let [one] = lits {
        let _ = write!(out, "{}", one.pddl());
        return;
    }
    out.push_str("(and");
    for l in lits {
        let _ = write!(out, "\n{indent}  {}", l.pddl());
    }
    out.push(')');
}

fn requirements(out: &mut String, reqs: &[String]) {
    if !reqs.is_empty() {
        let _ = writeln!(out, "  (:requirements {})", reqs.join(" "));
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut s = String::new();
        let _ = writeln!(s, "(define (domain {})", self.name);
        requirements(&mut s, &self.requirements);
        if !self.types.is_empty() {
            s.push_str("  (:types");
            typed_list(&mut s, &self.types, "    ");
            s.push_str(")\n");
        }
        if !self.constants.is_empty() {
            s.push_str("  (:constants");
            typed_list(&mut s, &self.constants, "    ");
            s.push_str(")\n");
        }
        if !self.predicates.is_empty() {
            s.push_str("  (:predicates");
            for p in &self.predicates {
                let _ = write!(s, "\n    ({}", p.name);
                for t in &p.params {
                    let _ = write!(s, " {t}");
                }
                s.push(')');
            }
            s.push_str(")\n");
        }
        for a in &self.actions {
            let _ = writeln!(s, "  (:action {}", a.name);
            if let Some(t) = &a.trigger {
                let _ = writeln!(s, "    {TRIGGER_COMMENT} {}", t.pddl());
            }
            let params: Vec<String> = a.parameters.iter().map(|p| p.to_string()).collect();
            let _ = writeln!(s, "    :parameters ({})", params.join(" "));
            s.push_str("    :precondition ");
            if a.precondition.is_empty() {
                s.push_str("(and)");
            } else {
                conjunction(&mut s, &a.precondition, "    ");
            }
            s.push_str("\n    :effect ");
            conjunction(&mut s, &a.effect, "    ");
            s.push_str(")\n");
        }
        s.push_str(")\n");
        f.write_str(&s)
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut s = String::new();
        let _ = writeln!(s, "(define (problem {})", self.name);
        let _ = writeln!(s, "  (:domain {})", self.domain);
        requirements(&mut s, &self.requirements);
        if !self.objects.is_empty() {
            s.push_str("  (:objects");
            typed_list(&mut s, &self.objects, "    ");
            s.push_str(")\n");
        }
        s.push_str("  (:init");
        for a in &self.init {
            let _ = write!(s, "\n    {}", a.pddl());
        }
        s.push_str(")\n");
        s.push_str("  (:goal (and");
        for l in &self.goal {
            let _ = write!(s, "\n    {}", l.pddl());
        }
        s.push_str(")))\n");
        f.write_str(&s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(p: &str, a: &[&str]) -> Atom {
        Atom::new(p, a.iter().map(|s| s.to_string()).collect())
    }

    #[test]
    fn writes_a_domain_and_problem() {
        let d = Domain {
            name: "demo".into(),
            requirements: REQUIREMENTS.iter().map(|r| r.to_string()).collect(),
            types: vec![
                TypedName::new("agent", "object"),
                TypedName::new("movable", "object"),
                TypedName::new("person", "agent"),
                TypedName::new("glass", "movable"),
            ],
            constants: vec![],
            predicates: vec![PredicateDecl::untyped("on", 2)],
            actions: vec![Schema {
                name: "holding_glass_on_shelf".into(),
                parameters: vec![
                    TypedName::new("?a", "person"),
                    TypedName::new("?o", "glass"),
                ],
                precondition: vec![Literal::pos(at("on", &["?o", "?t"]))],
                effect: vec![
                    Literal::pos(at("on", &["?o", "?s"])),
                    Literal::neg(at("on", &["?o", "?t"])),
                ],
                trigger: Some(at("holding", &["?a", "?o"])),
            }],
        };
        let text = d.to_string();
        assert!(
            text.contains("(:requirements :strips :typing :negative-preconditions)"),
            "{text}"
        );
        assert!(
            text.contains(
                "(:types\n    agent movable - object\n    person - agent\n    glass - movable)"
            ),
            "{text}"
        );
        assert!(text.contains("(on ?x0 - object ?x1 - object)"));
        assert!(text.contains("; trigger: (holding ?a ?o)\n"), "{text}");
        assert!(text.contains(":precondition (on ?o ?t)\n"));
        assert!(
            text.contains(":effect (and\n      (on ?o ?s)\n      (not (on ?o ?t)))"),
            "{text}"
        );
        assert_eq!(d.kind_of_type("glass"), Some(ObjectKind::Movable));
        assert!(d.is_subtype("person", "agent") && d.is_subtype("person", OBJECT));
        assert!(!d.is_subtype("person", "movable"));
        let p = Problem {
            name: "p".into(),
            domain: "demo".into(),
            objects: vec![TypedName::new("glass_1", "glass")],
            ..Problem::default()
        };
        let text = p.to_string();
        assert!(text.contains("(:objects\n    glass_1 - glass)"));
        assert!(text.contains("(:goal (and)))"));
    }
}
