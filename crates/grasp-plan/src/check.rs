//! Semantic checks of a parsed domain and problem.
//!
//! The parser only knows the grammar; this module knows the symbols. It reports undeclared
//! types, predicates, constants, objects and variables, arity mismatches and duplicates as
//! [`Severity::Error`]; features used without their `:requirements` entry, arguments whose
//! type does not fit the predicate's declaration, a problem naming another domain and
//! objects named like types as [`Severity::Warning`]. Warnings mark text that Fast Downward
//! plans and VAL accepts (at most with a warning), so they should not stop planning, but a
//! caller writing PDDL wants to know.

use crate::ast::{Atom, Domain, Ident, Problem, Term, Typed};
use crate::error::{Diagnostic, Diagnostics, Severity};
use crate::lexer::Pos;
use crate::OBJECT;
use std::collections::HashMap;

/// The type hierarchy: ids, with `object` = 0 as the root.
#[derive(Debug, Clone)]
pub(crate) struct TypeTable {
    pub names: Vec<String>,
    pub parent: Vec<Option<usize>>,
    pub index: HashMap<String, usize>,
}

impl TypeTable {
    /// Builds the table, reporting duplicates and cycles. Parents that are never declared
    /// themselves (`a b - t` without `t` on its own) become subtypes of `object`, as Fast
    /// Downward and VAL accept.
    pub fn new(d: &Domain, diags: &mut Vec<Diagnostic>) -> Self {
        let mut t = TypeTable {
            names: vec![OBJECT.to_string()],
            parent: vec![None],
            index: HashMap::from([(OBJECT.to_string(), 0)]),
        };
        let file = d.source.clone();
        let add = |t: &mut TypeTable, n: &str| -> usize {
            if let Some(&i) = t.index.get(n) {
                return i;
            }
            t.names.push(n.to_string());
            t.parent.push(Some(0));
            t.index.insert(n.to_string(), t.names.len() - 1);
            t.names.len() - 1
        };
        let mut declared: HashMap<&str, Pos> = HashMap::new();
        for ty in &d.types {
            let n = ty.name.name.as_str();
            if n == OBJECT {
                if ty.type_name() != OBJECT {
                    diags.push(error(
                        &file,
                        ty.name.pos,
                        "`object` is the root type and cannot have a parent type",
                    ));
                }
                continue;
            }
            if let Some(first) = declared.get(n) {
                diags.push(error(
                    &file,
                    ty.name.pos,
                    format!("type `{n}` is declared twice (first at {first})"),
                ));
                continue;
            }
            declared.insert(n, ty.name.pos);
            let id = add(&mut t, n);
            let p = add(&mut t, ty.type_name());
            t.parent[id] = Some(p);
        }
        // Cycles: walking up from any type must reach `object` within `len` steps.
        for start in 0..t.names.len() {
            let mut cur = start;
            let mut steps = 0;
            while let Some(p) = t.parent[cur] {
                cur = p;
                steps += 1;
                if steps > t.names.len() {
                    let pos = declared
                        .get(t.names[start].as_str())
                        .copied()
                        .unwrap_or_default();
                    diags.push(error(
                        &file,
                        pos,
                        format!(
                            "the type hierarchy has a cycle through `{}`",
                            t.names[start]
                        ),
                    ));
                    // Break the cycle so later walks terminate.
                    t.parent[start] = Some(0);
                    break;
                }
            }
        }
        t
    }

    pub fn get(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }

    /// True when `sub` is `sup` or one of its descendants.
    pub fn is_subtype(&self, mut sub: usize, sup: usize) -> bool {
        let mut steps = 0;
        loop {
            if sub == sup {
                return true;
            }
            match self.parent[sub] {
                Some(p) if steps <= self.names.len() => {
                    sub = p;
                    steps += 1;
                }
                _ => return false,
            }
        }
    }
}

fn diag(file: &Option<String>, severity: Severity, pos: Pos, m: impl Into<String>) -> Diagnostic {
    Diagnostic {
        severity,
        file: file.clone(),
        pos,
        message: m.into(),
    }
}

fn error(file: &Option<String>, pos: Pos, m: impl Into<String>) -> Diagnostic {
    diag(file, Severity::Error, pos, m)
}

fn warning(file: &Option<String>, pos: Pos, m: impl Into<String>) -> Diagnostic {
    diag(file, Severity::Warning, pos, m)
}

fn has_requirement(reqs: &[&Ident], r: &str) -> bool {
    reqs.iter().any(|i| i.name == r)
}

/// Shared state while checking one domain (and optionally a problem against it).
struct Checker<'a> {
    domain: &'a Domain,
    types: TypeTable,
    /// Predicate name -> parameter type ids (`None` for an undeclared parameter type).
    predicates: HashMap<&'a str, Vec<Option<usize>>>,
    /// Constant/object name -> type id (`None` when its type is undeclared).
    objects: HashMap<&'a str, Option<usize>>,
    diags: Vec<Diagnostic>,
}

impl<'a> Checker<'a> {
    fn new(domain: &'a Domain) -> Self {
        let mut diags = Vec::new();
        let types = TypeTable::new(domain, &mut diags);
        let mut c = Checker {
            domain,
            types,
            predicates: HashMap::new(),
            objects: HashMap::new(),
            diags,
        };
        let file = &domain.source;
        for p in &domain.predicates {
            let ptypes = c.typed_vars(file, &p.params, "predicate");
            if c.predicates.contains_key(p.name.name.as_str()) {
                c.diags.push(error(
                    file,
                    p.name.pos,
                    format!("predicate `{}` is declared twice", p.name),
                ));
            } else {
                c.predicates.insert(&p.name.name, ptypes);
            }
        }
        c.declare_objects(file, &domain.constants, "constant");
        c
    }

    fn type_of(&mut self, file: &Option<String>, t: &Typed) -> Option<usize> {
        let n = t.type_name();
        let id = self.types.get(n);
        if id.is_none() {
            let pos = t.ty.as_ref().map_or(t.name.pos, |i| i.pos);
            self.diags
                .push(error(file, pos, format!("undeclared type `{n}`")));
        }
        id
    }

    /// Checks a typed variable list (no duplicates, declared types); returns the types.
    fn typed_vars(
        &mut self,
        file: &Option<String>,
        vars: &[Typed],
        what: &str,
    ) -> Vec<Option<usize>> {
        let mut out = Vec::with_capacity(vars.len());
        for (i, v) in vars.iter().enumerate() {
            if vars[..i].iter().any(|w| w.name.name == v.name.name) {
                self.diags.push(error(
                    file,
                    v.name.pos,
                    format!("{what} parameter `{}` is declared twice", v.name),
                ));
            }
            out.push(self.type_of(file, v));
        }
        out
    }

    fn declare_objects(&mut self, file: &Option<String>, objs: &'a [Typed], what: &str) {
        for o in objs {
            let ty = self.type_of(file, o);
            if self.objects.contains_key(o.name.name.as_str()) {
                self.diags.push(error(
                    file,
                    o.name.pos,
                    format!(
                        "{what} `{}` is declared twice (as a constant or object)",
                        o.name
                    ),
                ));
                continue;
            }
            if self.types.get(&o.name.name).is_some() {
                self.diags.push(warning(
                    file,
                    o.name.pos,
                    format!(
                        "{what} `{}` has the name of a type, which several PDDL tools reject",
                        o.name
                    ),
                ));
            }
            self.objects.insert(&o.name.name, ty);
        }
    }

    /// Checks one atom: declared predicate, arity, declared terms, compatible types.
    /// `vars` maps the variables in scope to their types (`None` in problems: ground).
    fn atom(
        &mut self,
        file: &Option<String>,
        a: &Atom,
        vars: Option<&HashMap<&str, Option<usize>>>,
        context: &str,
    ) {
        let Some(ptypes) = self.predicates.get(a.predicate.name.as_str()).cloned() else {
            self.diags.push(error(
                file,
                a.predicate.pos,
                format!("undeclared predicate `{}` in {context}", a.predicate),
            ));
            return;
        };
        if ptypes.len() != a.args.len() {
            self.diags.push(error(
                file,
                a.predicate.pos,
                format!(
                    "predicate `{}` takes {} argument{}, found {} in {context}",
                    a.predicate,
                    ptypes.len(),
                    if ptypes.len() == 1 { "" } else { "s" },
                    a.args.len()
                ),
            ));
            return;
        }
        for (term, want) in a.args.iter().zip(ptypes) {
            let got = match term {
                Term::Var(v) => match vars.and_then(|m| m.get(v.name.as_str())) {
                    Some(t) => *t,
                    None => {
                        self.diags.push(error(
                            file,
                            v.pos,
                            format!("undeclared variable `{v}` in {context}"),
                        ));
                        continue;
                    }
                },
                Term::Name(n) => match self.objects.get(n.name.as_str()) {
                    Some(t) => *t,
                    None => {
                        let hint = if vars.is_some() {
                            " (the domain can only use its `:constants`)"
                        } else {
                            ""
                        };
                        self.diags.push(error(
                            file,
                            n.pos,
                            format!("undeclared object `{n}` in {context}{hint}"),
                        ));
                        continue;
                    }
                },
            };
            if let (Some(got), Some(want)) = (got, want) {
                // A warning, not an error: Fast Downward and VAL ignore predicate argument
                // types (an atom is just an atom), so refusing would reject domains they plan.
                if !self.types.is_subtype(got, want) {
                    self.diags.push(warning(
                        file,
                        term.ident().pos,
                        format!(
                            "`{}` is of type `{}`, but predicate `{}` expects a `{}` there ({context})",
                            term.ident(),
                            self.types.names[got],
                            a.predicate,
                            self.types.names[want]
                        ),
                    ));
                }
            }
        }
    }

    fn check_actions(&mut self) {
        let d = self.domain;
        let file = &d.source;
        let reqs: Vec<&Ident> = d.requirements.iter().collect();
        let mut negative_warned = false;
        let mut names: HashMap<&str, Pos> = HashMap::new();
        for a in &d.actions {
            if let Some(first) = names.get(a.name.name.as_str()) {
                self.diags.push(error(
                    file,
                    a.name.pos,
                    format!("action `{}` is declared twice (first at {first})", a.name),
                ));
            }
            names.insert(&a.name.name, a.name.pos);
            let ptypes = self.typed_vars(file, &a.parameters, "action");
            let vars: HashMap<&str, Option<usize>> = a
                .parameters
                .iter()
                .zip(ptypes)
                .map(|(p, t)| (p.name.name.as_str(), t))
                .collect();
            let ctx = format!("action `{}`", a.name);
            for l in &a.precondition {
                self.atom(
                    file,
                    &l.atom,
                    Some(&vars),
                    &format!("the precondition of {ctx}"),
                );
                if !l.positive
                    && !negative_warned
                    && !has_requirement(&reqs, ":negative-preconditions")
                {
                    negative_warned = true;
                    self.diags.push(warning(
                        file,
                        l.atom.predicate.pos,
                        format!(
                            "negative precondition in {ctx} but `:negative-preconditions` is not in :requirements"
                        ),
                    ));
                }
            }
            for l in &a.effect {
                self.atom(file, &l.atom, Some(&vars), &format!("the effect of {ctx}"));
            }
        }
    }

    fn check_problem(&mut self, p: &'a Problem) {
        let file = &p.source;
        if p.domain.name != self.domain.name.name {
            self.diags.push(warning(
                file,
                p.domain.pos,
                format!(
                    "the problem is for domain `{}` but the domain is `{}`",
                    p.domain, self.domain.name
                ),
            ));
        }
        self.declare_objects(file, &p.objects, "object");
        if !has_requirement(
            &self.domain.requirements.iter().collect::<Vec<_>>(),
            ":typing",
        ) && !has_requirement(&p.requirements.iter().collect::<Vec<_>>(), ":typing")
        {
            if let Some(o) = p.objects.iter().find(|o| o.ty.is_some()) {
                self.diags.push(warning(
                    file,
                    o.name.pos,
                    "typed objects but `:typing` is not in :requirements",
                ));
            }
        }
        for a in &p.init {
            self.atom(file, a, None, "`:init`");
        }
        let reqs: Vec<&Ident> = self
            .domain
            .requirements
            .iter()
            .chain(&p.requirements)
            .collect();
        let mut warned = false;
        for l in &p.goal {
            self.atom(file, &l.atom, None, "`:goal`");
            if !l.positive && !warned && !has_requirement(&reqs, ":negative-preconditions") {
                warned = true;
                self.diags.push(warning(
                    file,
                    l.atom.predicate.pos,
                    "negative goal but `:negative-preconditions` is not in :requirements",
                ));
            }
        }
    }
}

/// Warns when typed lists are used in the domain without `:typing`.
fn typing_warning(d: &Domain) -> Option<Diagnostic> {
    if d.requirements.iter().any(|r| r.name == ":typing") {
        return None;
    }
    let mut typed = d
        .types
        .iter()
        .chain(&d.constants)
        .chain(d.predicates.iter().flat_map(|p| &p.params))
        .chain(d.actions.iter().flat_map(|a| &a.parameters))
        .filter_map(|t| t.ty.as_ref());
    typed.next().map(|t| {
        warning(
            &d.source,
            t.pos,
            "typed lists but `:typing` is not in :requirements",
        )
    })
}

/// Checks a domain on its own.
pub fn check_domain(domain: &Domain) -> Diagnostics {
    let mut c = Checker::new(domain);
    c.check_actions();
    c.diags.extend(typing_warning(domain));
    Diagnostics(c.diags)
}

/// Checks a domain and a problem written for it (the domain's own diagnostics included).
pub fn check_problem(domain: &Domain, problem: &Problem) -> Diagnostics {
    let mut c = Checker::new(domain);
    c.check_actions();
    c.diags.extend(typing_warning(domain));
    c.check_problem(problem);
    Diagnostics(c.diags)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{parse_domain, parse_problem};

    const D: &str = "(define (domain d)
  (:requirements :strips :typing)
  (:types movable static - object knife - movable plate - static)
  (:constants table - static)
  (:predicates (on ?x - movable ?y - static) (clear ?x - object))
  (:action put
    :parameters (?k - knife ?p - plate)
    :precondition (and (clear ?p) (not (on ?k ?p)))
    :effect (on ?k ?p)))";

    fn messages(d: &Diagnostics) -> Vec<String> {
        d.0.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn missing_requirement_is_a_warning() {
        let d = parse_domain(D).unwrap();
        let diags = check_domain(&d);
        assert!(!diags.has_errors(), "{diags}");
        let w: Vec<_> = diags.warnings().collect();
        assert_eq!(w.len(), 1, "{diags}");
        assert!(w[0].message.contains(":negative-preconditions"));
        assert_eq!(w[0].pos.line, 8);
    }

    #[test]
    fn undeclared_symbols_and_arity() {
        let text = D
            .replace(
                "(clear ?p)",
                "(clear ?p ?k) (near ?k) (on ?z ?p) (on table ?p) (on ?k foo)",
            )
            .replace("?k - knife", "?k - spork");
        let d = parse_domain(&text).unwrap();
        let m = messages(&check_domain(&d));
        let expect = [
            "predicate `clear` takes 1 argument, found 2",
            "undeclared predicate `near`",
            "undeclared variable `?z`",
            "`table` is of type `static`, but predicate `on` expects a `movable`",
            "undeclared object `foo`",
            "undeclared type `spork`",
        ];
        for e in expect {
            assert!(m.iter().any(|x| x.contains(e)), "missing {e:?} in {m:#?}");
        }
    }

    #[test]
    fn problem_checks() {
        let d = parse_domain(D).unwrap();
        let p = parse_problem(
            "(define (problem p) (:domain other)
  (:objects knife_1 - knife plate_1 - plate knife - knife table - plate x - thing)
  (:init (on knife_1 plate_1) (on plate_1 plate_1) (clear nobody))
  (:goal (and (on knife_1) (not (clear plate_1)))))",
        )
        .unwrap();
        let diags = check_problem(&d, &p);
        let m = messages(&diags);
        let expect = [
            "<input>:1:30: warning: the problem is for domain `other`",
            "object `knife` has the name of a type",
            "object `table` is declared twice",
            "undeclared type `thing`",
            "`plate_1` is of type `plate`, but predicate `on` expects a `movable`",
            "undeclared object `nobody`",
            "takes 2 arguments, found 1",
            "negative goal",
        ];
        for e in expect {
            assert!(m.iter().any(|x| x.contains(e)), "missing {e:?} in {m:#?}");
        }
    }

    #[test]
    fn type_cycles_and_duplicates() {
        let d = parse_domain("(define (domain d) (:types a - b b - a a - c object - a))").unwrap();
        let m = messages(&check_domain(&d));
        assert!(m.iter().any(|x| x.contains("cycle")), "{m:?}");
        assert!(m.iter().any(|x| x.contains("declared twice")), "{m:?}");
        assert!(m.iter().any(|x| x.contains("root type")), "{m:?}");
    }
}
