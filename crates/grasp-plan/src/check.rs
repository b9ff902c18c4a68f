//! Semantic checks of a domain and problem.
//!
//! The parser only knows the grammar; this module knows the symbols. It reports undeclared
//! types, predicates, constants, objects and variables, arity mismatches and duplicates as
//! [`Severity::Error`]; features used without their `:requirements` entry, arguments whose
//! type does not fit the predicate's declaration, a problem naming another domain, objects
//! named like types and a schema trigger over non-parameters as [`Severity::Warning`].
//! Warnings mark text that Fast Downward plans and VAL accepts (at most with a warning), so
//! they should not stop planning, but a caller writing PDDL wants to know.
//!
//! The checks work on the plain [`Domain`] and [`Problem`]; positions come from the spans
//! of a [`crate::LoadedDomain`] / [`crate::LoadedProblem`] when there are any.

use crate::error::{Diagnostic, Diagnostics, Severity};
use crate::lexer::Pos;
use crate::spans::{nth, AsDomain, AsProblem, AtomSpan, DomainSpans, ProblemSpans, TypedSpan};
use grasp_domain::{Atom, Domain, Problem, TypedName, OBJECT};
use std::collections::HashMap;

/// The type hierarchy: ids, with `object` = 0 as the root.
#[derive(Debug, Clone)]
pub(crate) struct TypeTable {
    pub names: Vec<String>,
    pub parent: Vec<Option<usize>>,
    pub index: HashMap<String, usize>,
}

impl TypeTable {
    /// The table of a checked domain (its diagnostics dropped).
    pub fn new(d: &Domain) -> Self {
        Self::build(d, None, &mut Vec::new())
    }

    /// Builds the table, reporting duplicates and cycles. Parents that are never declared
    /// themselves (`a b - t` without `t` on its own) become subtypes of `object`, as Fast
    /// Downward and VAL accept.
    fn build(d: &Domain, spans: Option<&DomainSpans>, diags: &mut Vec<Diagnostic>) -> Self {
        let mut t = TypeTable {
            names: vec![OBJECT.to_string()],
            parent: vec![None],
            index: HashMap::from([(OBJECT.to_string(), 0)]),
        };
        let file = file_of(spans);
        let type_spans = spans.map(|s| s.types.as_slice());
        let add = |t: &mut TypeTable, n: &str| -> usize {
            if let Some(&i) = t.index.get(n) {
                return i;
            }
            t.names.push(n.to_string());
            t.parent.push(Some(0));
            t.index.insert(n.to_string(), t.names.len() - 1);
            t.names.len() - 1
        };
        let mut declared: HashMap<&str, Option<Pos>> = HashMap::new();
        for (i, ty) in d.types.iter().enumerate() {
            let n = ty.name.as_str();
            let pos = nth(type_spans, i).map(|s| s.name);
            if n == OBJECT {
                if ty.ty != OBJECT {
                    diags.push(error(
                        file,
                        pos,
                        "`object` is the root type and cannot have a parent type",
                    ));
                }
                continue;
            }
            if let Some(first) = declared.get(n) {
                diags.push(error(
                    file,
                    pos,
                    format!("type `{n}` is declared twice{}", first_at(*first)),
                ));
                continue;
            }
            declared.insert(n, pos);
            let id = add(&mut t, n);
            let p = add(&mut t, &ty.ty);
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
                    let pos = declared.get(t.names[start].as_str()).copied().flatten();
                    diags.push(error(
                        file,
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

fn file_of(spans: Option<&DomainSpans>) -> Option<&str> {
    spans.and_then(|s| s.file.as_deref())
}

/// ` (first at 3:5)`, or nothing without a position.
fn first_at(first: Option<Pos>) -> String {
    first.map_or(String::new(), |p| format!(" (first at {p})"))
}

fn diag(
    file: Option<&str>,
    severity: Severity,
    pos: Option<Pos>,
    m: impl Into<String>,
) -> Diagnostic {
    Diagnostic {
        severity,
        file: file.map(str::to_string),
        pos,
        message: m.into(),
    }
}

fn error(file: Option<&str>, pos: Option<Pos>, m: impl Into<String>) -> Diagnostic {
    diag(file, Severity::Error, pos, m)
}

fn warning(file: Option<&str>, pos: Option<Pos>, m: impl Into<String>) -> Diagnostic {
    diag(file, Severity::Warning, pos, m)
}

fn has_requirement<'r>(mut reqs: impl Iterator<Item = &'r String>, r: &str) -> bool {
    reqs.any(|i| i == r)
}

/// Whether a typed-list entry was written with a type: as read when there are spans, else
/// whether its type is other than `object`.
fn typed(t: &TypedName, span: Option<&TypedSpan>) -> bool {
    match span {
        Some(s) => s.ty.is_some(),
        None => t.ty != OBJECT,
    }
}

/// Where the type of an entry was written (its name when no type was).
fn type_pos(span: Option<&TypedSpan>) -> Option<Pos> {
    span.map(|s| s.ty.unwrap_or(s.name))
}

/// Shared state while checking one domain (and optionally a problem against it).
struct Checker<'a> {
    domain: &'a Domain,
    spans: Option<&'a DomainSpans>,
    types: TypeTable,
    /// Predicate name -> parameter type ids (`None` for an undeclared parameter type).
    predicates: HashMap<&'a str, Vec<Option<usize>>>,
    /// Constant/object name -> type id (`None` when its type is undeclared).
    objects: HashMap<&'a str, Option<usize>>,
    diags: Vec<Diagnostic>,
}

impl<'a> Checker<'a> {
    fn new(domain: &'a Domain, spans: Option<&'a DomainSpans>) -> Self {
        let mut diags = Vec::new();
        let types = TypeTable::build(domain, spans, &mut diags);
        let mut c = Checker {
            domain,
            spans,
            types,
            predicates: HashMap::new(),
            objects: HashMap::new(),
            diags,
        };
        let file = file_of(spans);
        let pred_spans = spans.map(|s| s.predicates.as_slice());
        for (i, p) in domain.predicates.iter().enumerate() {
            let sp = nth(pred_spans, i);
            let ptypes = c.typed_vars(
                file,
                &p.params,
                sp.map(|s| s.params.as_slice()),
                "predicate",
            );
            if c.predicates.contains_key(p.name.as_str()) {
                c.diags.push(error(
                    file,
                    sp.map(|s| s.name),
                    format!("predicate `{}` is declared twice", p.name),
                ));
            } else {
                c.predicates.insert(&p.name, ptypes);
            }
        }
        c.declare_objects(
            file,
            &domain.constants,
            spans.map(|s| s.constants.as_slice()),
            "constant",
        );
        c
    }

    fn type_of(
        &mut self,
        file: Option<&str>,
        t: &TypedName,
        span: Option<&TypedSpan>,
    ) -> Option<usize> {
        let id = self.types.get(&t.ty);
        if id.is_none() {
            self.diags.push(error(
                file,
                type_pos(span),
                format!("undeclared type `{}`", t.ty),
            ));
        }
        id
    }

    /// Checks a typed variable list (no duplicates, declared types); returns the types.
    fn typed_vars(
        &mut self,
        file: Option<&str>,
        vars: &[TypedName],
        spans: Option<&[TypedSpan]>,
        what: &str,
    ) -> Vec<Option<usize>> {
        let mut out = Vec::with_capacity(vars.len());
        for (i, v) in vars.iter().enumerate() {
            let sp = nth(spans, i);
            if vars[..i].iter().any(|w| w.name == v.name) {
                self.diags.push(error(
                    file,
                    sp.map(|s| s.name),
                    format!("{what} parameter `{}` is declared twice", v.name),
                ));
            }
            out.push(self.type_of(file, v, sp));
        }
        out
    }

    fn declare_objects(
        &mut self,
        file: Option<&str>,
        objs: &'a [TypedName],
        spans: Option<&[TypedSpan]>,
        what: &str,
    ) {
        for (i, o) in objs.iter().enumerate() {
            let sp = nth(spans, i);
            let ty = self.type_of(file, o, sp);
            if self.objects.contains_key(o.name.as_str()) {
                self.diags.push(error(
                    file,
                    sp.map(|s| s.name),
                    format!(
                        "{what} `{}` is declared twice (as a constant or object)",
                        o.name
                    ),
                ));
                continue;
            }
            if self.types.get(&o.name).is_some() {
                self.diags.push(warning(
                    file,
                    sp.map(|s| s.name),
                    format!(
                        "{what} `{}` has the name of a type, which several PDDL tools reject",
                        o.name
                    ),
                ));
            }
            self.objects.insert(&o.name, ty);
        }
    }

    /// Checks one atom: declared predicate, arity, declared terms, compatible types.
    /// `vars` maps the variables in scope to their types (`None` in problems: ground).
    fn atom(
        &mut self,
        file: Option<&str>,
        a: &Atom,
        span: Option<&AtomSpan>,
        vars: Option<&HashMap<&str, Option<usize>>>,
        context: &str,
    ) {
        let pred_pos = span.map(|s| s.predicate);
        let Some(ptypes) = self.predicates.get(a.predicate.as_str()).cloned() else {
            self.diags.push(error(
                file,
                pred_pos,
                format!("undeclared predicate `{}` in {context}", a.predicate),
            ));
            return;
        };
        if ptypes.len() != a.args.len() {
            self.diags.push(error(
                file,
                pred_pos,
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
        for (i, (term, want)) in a.args.iter().zip(ptypes).enumerate() {
            let pos = span.and_then(|s| s.args.get(i)).copied();
            let got = if term.starts_with('?') {
                match vars.and_then(|m| m.get(term.as_str())) {
                    Some(t) => *t,
                    None => {
                        self.diags.push(error(
                            file,
                            pos,
                            format!("undeclared variable `{term}` in {context}"),
                        ));
                        continue;
                    }
                }
            } else {
                match self.objects.get(term.as_str()) {
                    Some(t) => *t,
                    None => {
                        let hint = if vars.is_some() {
                            " (the domain can only use its `:constants`)"
                        } else {
                            ""
                        };
                        self.diags.push(error(
                            file,
                            pos,
                            format!("undeclared object `{term}` in {context}{hint}"),
                        ));
                        continue;
                    }
                }
            };
            if let (Some(got), Some(want)) = (got, want) {
                // A warning, not an error: Fast Downward and VAL ignore predicate argument
                // types (an atom is just an atom), so refusing would reject domains they plan.
                if !self.types.is_subtype(got, want) {
                    self.diags.push(warning(
                        file,
                        pos,
                        format!(
                            "`{term}` is of type `{}`, but predicate `{}` expects a `{}` there ({context})",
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
        let file = file_of(self.spans);
        let action_spans = self.spans.map(|s| s.actions.as_slice());
        let mut negative_warned = false;
        let mut names: HashMap<&str, Option<Pos>> = HashMap::new();
        for (i, a) in d.actions.iter().enumerate() {
            let sp = nth(action_spans, i);
            let name_pos = sp.map(|s| s.name);
            if let Some(first) = names.get(a.name.as_str()) {
                self.diags.push(error(
                    file,
                    name_pos,
                    format!("action `{}` is declared twice{}", a.name, first_at(*first)),
                ));
            }
            names.insert(&a.name, name_pos);
            let ptypes = self.typed_vars(
                file,
                &a.parameters,
                sp.map(|s| s.parameters.as_slice()),
                "action",
            );
            let vars: HashMap<&str, Option<usize>> = a
                .parameters
                .iter()
                .zip(ptypes)
                .map(|(p, t)| (p.name.as_str(), t))
                .collect();
            let ctx = format!("action `{}`", a.name);
            let pre_spans = sp.map(|s| s.precondition.as_slice());
            for (j, l) in a.precondition.iter().enumerate() {
                let lsp = nth(pre_spans, j);
                self.atom(
                    file,
                    &l.atom,
                    lsp,
                    Some(&vars),
                    &format!("the precondition of {ctx}"),
                );
                if !l.positive
                    && !negative_warned
                    && !has_requirement(d.requirements.iter(), ":negative-preconditions")
                {
                    negative_warned = true;
                    self.diags.push(warning(
                        file,
                        lsp.map(|s| s.predicate),
                        format!(
                            "negative precondition in {ctx} but `:negative-preconditions` is not in :requirements"
                        ),
                    ));
                }
            }
            let eff_spans = sp.map(|s| s.effect.as_slice());
            for (j, l) in a.effect.iter().enumerate() {
                self.atom(
                    file,
                    &l.atom,
                    nth(eff_spans, j),
                    Some(&vars),
                    &format!("the effect of {ctx}"),
                );
            }
            // The reader refuses such a trigger; a schema built in memory only gets a
            // warning, since planning does not use triggers.
            if let Some(t) = &a.trigger {
                let tsp = sp.and_then(|s| s.trigger.as_ref());
                for (j, arg) in t.args.iter().enumerate() {
                    // The agent (first argument) may be a free variable: any agent.
                    let free_agent = j == 0 && arg.starts_with('?');
                    if !free_agent && !vars.contains_key(arg.as_str()) {
                        self.diags.push(warning(
                            file,
                            tsp.and_then(|s| s.args.get(j)).copied(),
                            format!(
                                "the trigger {} of {ctx} names `{arg}`, which is not one of its parameters",
                                t.pddl()
                            ),
                        ));
                    }
                }
            }
        }
    }

    fn check_problem(&mut self, p: &'a Problem, spans: Option<&'a ProblemSpans>) {
        let file = spans.and_then(|s| s.file.as_deref());
        if p.domain != self.domain.name {
            self.diags.push(warning(
                file,
                spans.map(|s| s.domain),
                format!(
                    "the problem is for domain `{}` but the domain is `{}`",
                    p.domain, self.domain.name
                ),
            ));
        }
        let object_spans = spans.map(|s| s.objects.as_slice());
        self.declare_objects(file, &p.objects, object_spans, "object");
        if !has_requirement(
            self.domain.requirements.iter().chain(&p.requirements),
            ":typing",
        ) {
            if let Some(i) =
                (0..p.objects.len()).find(|&i| typed(&p.objects[i], nth(object_spans, i)))
            {
                self.diags.push(warning(
                    file,
                    nth(object_spans, i).map(|s| s.name),
                    "typed objects but `:typing` is not in :requirements",
                ));
            }
        }
        let init_spans = spans.map(|s| s.init.as_slice());
        for (i, a) in p.init.iter().enumerate() {
            self.atom(file, a, nth(init_spans, i), None, "`:init`");
        }
        let negative_ok = has_requirement(
            self.domain.requirements.iter().chain(&p.requirements),
            ":negative-preconditions",
        );
        let goal_spans = spans.map(|s| s.goal.as_slice());
        let mut warned = false;
        for (i, l) in p.goal.iter().enumerate() {
            let lsp = nth(goal_spans, i);
            self.atom(file, &l.atom, lsp, None, "`:goal`");
            if !l.positive && !warned && !negative_ok {
                warned = true;
                self.diags.push(warning(
                    file,
                    lsp.map(|s| s.predicate),
                    "negative goal but `:negative-preconditions` is not in :requirements",
                ));
            }
        }
    }
}

/// Warns when typed lists are used in the domain without `:typing`.
fn typing_warning(d: &Domain, spans: Option<&DomainSpans>) -> Option<Diagnostic> {
    if has_requirement(d.requirements.iter(), ":typing") {
        return None;
    }
    fn zip<'x, T, S>(
        items: &'x [T],
        spans: Option<&'x [S]>,
    ) -> impl Iterator<Item = (&'x T, Option<&'x S>)> {
        items
            .iter()
            .enumerate()
            .map(move |(i, t)| (t, nth(spans, i)))
    }
    let types = zip(&d.types, spans.map(|s| s.types.as_slice()));
    let constants = zip(&d.constants, spans.map(|s| s.constants.as_slice()));
    let predicates = zip(&d.predicates, spans.map(|s| s.predicates.as_slice()))
        .flat_map(|(p, s)| zip(&p.params, s.map(|s| s.params.as_slice())));
    let actions = zip(&d.actions, spans.map(|s| s.actions.as_slice()))
        .flat_map(|(a, s)| zip(&a.parameters, s.map(|s| s.parameters.as_slice())));
    let mut written = types
        .chain(constants)
        .chain(predicates)
        .chain(actions)
        .filter(|(t, s)| typed(t, *s));
    written.next().map(|(_, s)| {
        warning(
            file_of(spans),
            s.and_then(|s| s.ty),
            "typed lists but `:typing` is not in :requirements",
        )
    })
}

/// Checks a domain on its own: a [`Domain`] (diagnostics without positions) or a
/// [`crate::LoadedDomain`] (diagnostics at `file:line:col`).
pub fn check_domain(domain: &impl AsDomain) -> Diagnostics {
    let (d, spans) = (domain.as_domain(), domain.domain_spans());
    let mut c = Checker::new(d, spans);
    c.check_actions();
    c.diags.extend(typing_warning(d, spans));
    Diagnostics(c.diags)
}

/// Checks a domain and a problem written for it (the domain's own diagnostics included).
/// Each takes its positions from its spans, when it has any (see [`check_domain`]).
pub fn check_problem(domain: &impl AsDomain, problem: &impl AsProblem) -> Diagnostics {
    let (d, spans) = (domain.as_domain(), domain.domain_spans());
    let mut c = Checker::new(d, spans);
    c.check_actions();
    c.diags.extend(typing_warning(d, spans));
    c.check_problem(problem.as_problem(), problem.problem_spans());
    Diagnostics(c.diags)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{parse_domain, parse_domain_spanned, parse_problem, parse_problem_spanned};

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
        let d = parse_domain_spanned(D).unwrap();
        let diags = check_domain(&d);
        assert!(!diags.has_errors(), "{diags}");
        let w: Vec<_> = diags.warnings().collect();
        assert_eq!(w.len(), 1, "{diags}");
        assert!(w[0].message.contains(":negative-preconditions"));
        assert_eq!(w[0].pos.unwrap().line, 8);
        // The same domain without its text: the same diagnostic, without a position.
        let plain = check_domain(&d.domain);
        assert_eq!(plain.0.len(), 1);
        assert_eq!(plain.0[0].pos, None);
        assert_eq!(plain.0[0].message, w[0].message);
    }

    #[test]
    fn undeclared_symbols_and_arity() {
        let text = D
            .replace(
                "(clear ?p)",
                "(clear ?p ?k) (near ?k) (on ?z ?p) (on table ?p) (on ?k foo)",
            )
            .replace("?k - knife", "?k - spork");
        let d = parse_domain_spanned(&text).unwrap();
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
        // In memory, the same findings, unlocated.
        let plain = messages(&check_domain(&d.domain));
        assert_eq!(plain.len(), m.len());
        for e in expect {
            assert!(
                plain.iter().any(|x| x.contains(e) && !x.starts_with('<')),
                "missing {e:?} in {plain:#?}"
            );
        }
    }

    #[test]
    fn problem_checks() {
        let d = parse_domain_spanned(D).unwrap();
        let p = parse_problem_spanned(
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
        let d = parse_domain_spanned("(define (domain d) (:types a - b b - a a - c object - a))")
            .unwrap();
        let m = messages(&check_domain(&d));
        assert!(m.iter().any(|x| x.contains("cycle")), "{m:?}");
        assert!(m.iter().any(|x| x.contains("declared twice")), "{m:?}");
        assert!(m.iter().any(|x| x.contains("root type")), "{m:?}");
    }

    #[test]
    fn positions_name_the_file_and_mixed_inputs() {
        let d = parse_domain_spanned(D).unwrap().in_file("d.pddl");
        let p = parse_problem(
            "(define (problem p) (:domain d) (:objects k - knife) (:init) (:goal (on k nowhere)))",
        )
        .unwrap();
        let m = messages(&check_problem(&d, &p));
        assert!(
            m.iter()
                .any(|x| x.starts_with("d.pddl:8:") && x.contains("negative precondition")),
            "{m:#?}"
        );
        // The problem was built without its text: its diagnostic has no position.
        assert!(
            m.contains(&"error: undeclared object `nowhere` in `:goal`".to_string()),
            "{m:#?}"
        );
    }

    #[test]
    fn typing_without_the_requirement() {
        let text = D.replace(" :typing", "");
        let d = parse_domain_spanned(&text).unwrap();
        let w: Vec<String> = check_domain(&d).warnings().map(|w| w.to_string()).collect();
        assert!(
            w.contains(
                &"<input>:3:28: warning: typed lists but `:typing` is not in :requirements"
                    .to_string()
            ),
            "{w:#?}"
        );
        assert!(
            check_domain(&d.domain)
                .warnings()
                .any(|w| w.pos.is_none() && w.message.starts_with("typed lists")),
            "in memory too"
        );
    }

    #[test]
    fn a_trigger_over_non_parameters_warns_in_memory() {
        let mut d = parse_domain(D).unwrap();
        d.actions[0].trigger = Some(Atom::binary("holding", "?h", "?z"));
        let diags = check_domain(&d);
        assert!(!diags.has_errors(), "{diags}");
        assert!(
            diags.warnings().any(|w| w.message
                == "the trigger (holding ?h ?z) of action `put` names `?z`, which is not one of its parameters"),
            "{diags}"
        );
        // A free agent (the first argument) is not a problem: any agent acts.
        assert!(
            !diags.warnings().any(|w| w.message.contains("`?h`")),
            "{diags}"
        );
    }
}
