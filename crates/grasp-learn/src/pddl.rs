//! PDDL writing (DESIGN.md, "PDDL conventions").
//!
//! `:requirements :strips :typing :negative-preconditions`; types from the ontology
//! (`agent`, `movable`, `static`, then the classes); predicates named from the
//! relation predicates with characters outside `[a-z0-9_-]` turned into `_`; objects
//! named `<class>_<id>`. The output parses in Fast Downward's translator and VAL.

use std::fmt::{self, Write as _};

/// A PDDL identifier from any name: lower case, `[a-z0-9_-]` only, starting with a
/// letter, never a PDDL keyword.
pub fn ident(name: &str) -> String {
    let mut s: String = name
        .trim()
        .chars()
        .map(|c| {
            let c = c.to_ascii_lowercase();
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if !s.starts_with(|c: char| c.is_ascii_alphabetic()) {
        s.insert_str(0, "x_");
    }
    const RESERVED: [&str; 14] = [
        "and", "or", "not", "imply", "exists", "forall", "when", "either", "define", "domain",
        "problem", "increase", "decrease", "assign",
    ];
    if RESERVED.contains(&s.as_str()) {
        s.push('_');
    }
    s
}

/// `(predicate arg...)`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Atom {
    pub predicate: String,
    pub args: Vec<String>,
}

impl fmt::Display for Atom {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}", self.predicate)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        f.write_str(")")
    }
}

/// A lifted action schema with typed parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSchema {
    pub name: String,
    /// `(?var, type)`.
    pub parameters: Vec<(String, String)>,
    pub pre: Vec<Atom>,
    pub neg_pre: Vec<Atom>,
    pub add: Vec<Atom>,
    pub del: Vec<Atom>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Domain {
    pub name: String,
    /// `(type, parent)` in declaration order.
    pub types: Vec<(String, String)>,
    /// `(name, arity)`; every argument is typed `object`.
    pub predicates: Vec<(String, usize)>,
    pub actions: Vec<ActionSchema>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Problem {
    pub name: String,
    pub domain: String,
    /// `(name, type)`.
    pub objects: Vec<(String, String)>,
    pub init: Vec<Atom>,
    pub goal: Vec<Atom>,
}

fn conj(out: &mut String, pos: &[Atom], neg: &[Atom], indent: &str) {
    let n = pos.len() + neg.len();
    if n == 1 {
        match pos.first() {
            Some(a) => {
                let _ = write!(out, "{a}");
            }
            None => {
                let _ = write!(out, "(not {})", neg[0]);
            }
        }
        return;
    }
    out.push_str("(and");
    for a in pos {
        let _ = write!(out, "\n{indent}  {a}");
    }
    for a in neg {
        let _ = write!(out, "\n{indent}  (not {a})");
    }
    out.push(')');
}

/// Groups `(item, parent)` by parent, in first-seen order: `a b - parent`.
fn typed_list(out: &mut String, items: &[(String, String)], indent: &str) {
    let mut parents: Vec<&str> = Vec::new();
    for (_, p) in items {
        if !parents.contains(&p.as_str()) {
            parents.push(p);
        }
    }
    for p in parents {
        let names: Vec<&str> = items
            .iter()
            .filter(|(_, q)| q == p)
            .map(|(n, _)| n.as_str())
            .collect();
        let _ = write!(out, "\n{indent}{} - {p}", names.join(" "));
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut s = String::new();
        let _ = writeln!(s, "(define (domain {})", self.name);
        s.push_str("  (:requirements :strips :typing :negative-preconditions)\n");
        if !self.types.is_empty() {
            s.push_str("  (:types");
            typed_list(&mut s, &self.types, "    ");
            s.push_str(")\n");
        }
        if !self.predicates.is_empty() {
            s.push_str("  (:predicates");
            for (p, arity) in &self.predicates {
                let _ = write!(s, "\n    ({p}");
                for i in 0..*arity {
                    let _ = write!(s, " ?x{i} - object");
                }
                s.push(')');
            }
            s.push_str(")\n");
        }
        for a in &self.actions {
            let _ = writeln!(s, "  (:action {}", a.name);
            s.push_str("    :parameters (");
            let params: Vec<String> = a
                .parameters
                .iter()
                .map(|(v, t)| format!("{v} - {t}"))
                .collect();
            s.push_str(&params.join(" "));
            s.push_str(")\n");
            // VAL's parser rejects an action without :precondition; an empty
            // conjunction says "always applicable" to every tool.
            s.push_str("    :precondition ");
            if a.pre.is_empty() && a.neg_pre.is_empty() {
                s.push_str("(and)");
            } else {
                conj(&mut s, &a.pre, &a.neg_pre, "    ");
            }
            s.push('\n');
            s.push_str("    :effect ");
            conj(&mut s, &a.add, &a.del, "    ");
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
        if !self.objects.is_empty() {
            s.push_str("  (:objects");
            typed_list(&mut s, &self.objects, "    ");
            s.push_str(")\n");
        }
        s.push_str("  (:init");
        for a in &self.init {
            let _ = write!(s, "\n    {a}");
        }
        s.push_str(")\n");
        s.push_str("  (:goal (and");
        for a in &self.goal {
            let _ = write!(s, "\n    {a}");
        }
        s.push_str(")))\n");
        f.write_str(&s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_pddl_safe() {
        assert_eq!(ident("next to"), "next_to");
        assert_eq!(ident("Left-Of"), "left-of");
        assert_eq!(ident("3d thing"), "x_3d_thing");
        assert_eq!(ident("not"), "not_");
        assert_eq!(ident("café"), "caf_");
    }

    #[test]
    fn writes_a_domain_and_problem() {
        let at = |p: &str, a: &[&str]| Atom {
            predicate: p.into(),
            args: a.iter().map(|s| s.to_string()).collect(),
        };
        let d = Domain {
            name: "demo".into(),
            types: vec![
                ("agent".into(), "object".into()),
                ("movable".into(), "object".into()),
                ("person".into(), "agent".into()),
                ("glass".into(), "movable".into()),
            ],
            predicates: vec![("on".into(), 2)],
            actions: vec![ActionSchema {
                name: "holding_glass_on_shelf".into(),
                parameters: vec![
                    ("?a".into(), "person".into()),
                    ("?o".into(), "glass".into()),
                ],
                pre: vec![at("on", &["?o", "?t"])],
                neg_pre: vec![],
                add: vec![at("on", &["?o", "?s"])],
                del: vec![at("on", &["?o", "?t"])],
            }],
        };
        let text = d.to_string();
        assert!(
            text.contains(
                "(:types\n    agent movable - object\n    person - agent\n    glass - movable)"
            ),
            "{text}"
        );
        assert!(text.contains("(on ?x0 - object ?x1 - object)"));
        assert!(text.contains(":precondition (on ?o ?t)\n"));
        assert!(
            text.contains(":effect (and\n      (on ?o ?s)\n      (not (on ?o ?t)))"),
            "{text}"
        );
        let p = Problem {
            name: "p".into(),
            domain: "demo".into(),
            objects: vec![("glass_1".into(), "glass".into())],
            init: vec![],
            goal: vec![],
        };
        let text = p.to_string();
        assert!(text.contains("(:objects\n    glass_1 - glass)"));
        assert!(text.contains("(:goal (and)))"));
    }
}
