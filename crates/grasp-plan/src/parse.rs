//! S-expression reader and the domain/problem parsers on top of it.
//!
//! The accepted language is the subset grasp writes and plans for: STRIPS with typing and
//! negative preconditions. Anything outside it (conditional or quantified effects, numeric
//! fluents, disjunctions, `either` types, durative actions...) is rejected here with an error
//! that names the feature, because silently ignoring it would produce wrong plans.
//! Semantic checks (undeclared symbols, arities, requirements) are in [`crate::check_problem`].

use crate::ast::{Action, Atom, Domain, Ident, Literal, PredicateDecl, Problem, Term, Typed};
use crate::error::ParseError;
use crate::lexer::{tokenize, Pos, TokenKind};

/// Lists nested deeper than this are refused: real domains need a handful of levels, and the
/// bound keeps the recursive parsers below far from any stack limit on hostile input.
pub const MAX_DEPTH: usize = 64;

/// Requirements the planner implements.
pub const SUPPORTED_REQUIREMENTS: &[&str] = &[":strips", ":typing", ":negative-preconditions"];

/// Standard PDDL requirements outside the subset: recognised so the error can say so.
const UNSUPPORTED_REQUIREMENTS: &[&str] = &[
    ":disjunctive-preconditions",
    ":equality",
    ":existential-preconditions",
    ":universal-preconditions",
    ":quantified-preconditions",
    ":conditional-effects",
    ":fluents",
    ":numeric-fluents",
    ":object-fluents",
    ":adl",
    ":durative-actions",
    ":duration-inequalities",
    ":continuous-effects",
    ":derived-predicates",
    ":timed-initial-literals",
    ":preferences",
    ":constraints",
    ":action-costs",
];

/// A parsed s-expression: a word or a parenthesised list.
#[derive(Debug, Clone)]
enum Sx {
    Word(Ident),
    List { items: Vec<Sx>, pos: Pos },
}

impl Sx {
    fn pos(&self) -> Pos {
        match self {
            Sx::Word(i) => i.pos,
            Sx::List { pos, .. } => *pos,
        }
    }

    /// A short description for "found ..." in error messages.
    fn describe(&self) -> String {
        match self {
            Sx::Word(w) => format!("`{}`", w.name),
            Sx::List { items, .. } => match items.first() {
                Some(Sx::Word(w)) => format!("a list `({} ...)`", w.name),
                Some(_) => "a list".to_string(),
                None => "an empty list `()`".to_string(),
            },
        }
    }

    fn word(&self) -> Option<&str> {
        match self {
            Sx::Word(w) => Some(&w.name),
            Sx::List { .. } => None,
        }
    }
}

fn err<T>(pos: Pos, message: impl Into<String>) -> Result<T, ParseError> {
    Err(ParseError::new(pos, message))
}

/// Reads exactly one top-level list from `text`.
fn read_sexpr(text: &str) -> Result<Sx, ParseError> {
    let tokens = tokenize(text)?;
    let mut stack: Vec<(Pos, Vec<Sx>)> = Vec::new();
    let mut top: Option<Sx> = None;
    for tok in tokens {
        if top.is_some() {
            return err(
                tok.pos,
                "unexpected text after the end of the definition (expected end of input)",
            );
        }
        match tok.kind {
            TokenKind::Open => {
                if stack.len() >= MAX_DEPTH {
                    return err(
                        tok.pos,
                        format!("lists nested deeper than {MAX_DEPTH} levels"),
                    );
                }
                stack.push((tok.pos, Vec::new()));
            }
            TokenKind::Close => {
                let Some((pos, items)) = stack.pop() else {
                    return err(tok.pos, "unexpected `)` (no list is open)");
                };
                let list = Sx::List { items, pos };
                match stack.last_mut() {
                    Some((_, parent)) => parent.push(list),
                    None => top = Some(list),
                }
            }
            TokenKind::Word(w) => match stack.last_mut() {
                Some((_, parent)) => parent.push(Sx::Word(Ident::new(w, tok.pos))),
                None => {
                    return err(tok.pos, format!("expected `(define`, found `{w}`"));
                }
            },
        }
    }
    if let Some((pos, _)) = stack.last() {
        return err(
            *pos,
            "unbalanced parentheses: this `(` is never closed (expected `)` before end of input)",
        );
    }
    top.ok_or_else(|| {
        ParseError::new(
            Pos { line: 1, col: 1 },
            "expected `(define ...)`, found end of input",
        )
    })
}

fn is_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// A word that must be a PDDL name (letter first, then letters, digits, `-`, `_`).
fn name(sx: &Sx, what: &str) -> Result<Ident, ParseError> {
    match sx {
        Sx::Word(w) if is_name(&w.name) => Ok(w.clone()),
        Sx::Word(w) if w.name.starts_with(|c: char| c.is_ascii_digit()) => err(
            w.pos,
            format!(
                "expected {what}, found the number `{}` (numeric fluents are outside the supported subset)",
                w.name
            ),
        ),
        other => err(
            other.pos(),
            format!("expected {what}, found {}", other.describe()),
        ),
    }
}

fn variable(sx: &Sx, what: &str) -> Result<Ident, ParseError> {
    match sx {
        Sx::Word(w) if w.name.starts_with('?') && is_name(&w.name[1..]) => Ok(w.clone()),
        other => err(
            other.pos(),
            format!("expected {what}, found {}", other.describe()),
        ),
    }
}

fn list<'a>(sx: &'a Sx, what: &str) -> Result<&'a [Sx], ParseError> {
    match sx {
        Sx::List { items, .. } => Ok(items),
        other => err(
            other.pos(),
            format!("expected {what}, found {}", other.describe()),
        ),
    }
}

/// `a b - t c - u d` (names) or `?a ?b - t` (variables). `either` types are refused.
fn typed_list(items: &[Sx], variables: bool, what: &str) -> Result<Vec<Typed>, ParseError> {
    let mut out: Vec<Typed> = Vec::new();
    let mut untyped_from = 0;
    let mut i = 0;
    while i < items.len() {
        if items[i].word() == Some("-") {
            let dash = items[i].pos();
            let Some(ty_sx) = items.get(i + 1) else {
                return err(
                    dash,
                    "expected a type name after `-`, found the end of the list",
                );
            };
            if let Sx::List { items: inner, pos } = ty_sx {
                if inner.first().and_then(Sx::word) == Some("either") {
                    return err(
                        *pos,
                        "`either` types are outside the supported subset (declare a common supertype)",
                    );
                }
            }
            let ty = name(ty_sx, "a type name after `-`")?;
            if untyped_from == out.len() {
                return err(dash, format!("expected {what} before `-`, found none"));
            }
            for t in &mut out[untyped_from..] {
                t.ty = Some(ty.clone());
            }
            untyped_from = out.len();
            i += 2;
        } else {
            let n = if variables {
                variable(&items[i], what)?
            } else {
                name(&items[i], what)?
            };
            out.push(Typed { name: n, ty: None });
            i += 1;
        }
    }
    Ok(out)
}

/// `(pred term...)`; `ground` refuses variables (problems).
fn atom(items: &[Sx], pos: Pos, ground: bool) -> Result<Atom, ParseError> {
    let Some(head) = items.first() else {
        return err(
            pos,
            "expected an atom `(predicate ...)`, found an empty list `()`",
        );
    };
    let predicate = name(head, "a predicate name")?;
    let mut args = Vec::with_capacity(items.len() - 1);
    for a in &items[1..] {
        match a {
            Sx::Word(w) if w.name.starts_with('?') => {
                if ground {
                    return err(
                        w.pos,
                        format!(
                            "expected an object name, found the variable `{}` (problems are ground)",
                            w.name
                        ),
                    );
                }
                args.push(Term::Var(variable(a, "a variable")?));
            }
            _ => args.push(Term::Name(name(
                a,
                if ground {
                    "an object name"
                } else {
                    "a variable or constant"
                },
            )?)),
        }
    }
    Ok(Atom { predicate, args })
}

fn unsupported_condition(head: &str) -> Option<&'static str> {
    Some(match head {
        "or" => "disjunctive conditions (`or`) are outside the supported subset",
        "imply" => "implications (`imply`) are outside the supported subset",
        "exists" => "existential conditions (`exists`) are outside the supported subset",
        "forall" => "universal conditions (`forall`) are outside the supported subset",
        "=" => "equality (`=`) is outside the supported subset",
        "<" | ">" | "<=" | ">=" => "numeric comparisons are outside the supported subset",
        "when" => "conditional effects (`when`) are outside the supported subset",
        "preference" => "preferences are outside the supported subset",
        _ => return None,
    })
}

fn unsupported_effect(head: &str) -> Option<&'static str> {
    Some(match head {
        "when" => {
            "conditional effects (`when`, `:conditional-effects`) are outside the supported subset"
        }
        "forall" => "universal effects (`forall`) are outside the supported subset",
        "increase" | "decrease" | "assign" | "scale-up" | "scale-down" => {
            "numeric effects (numeric fluents) are outside the supported subset"
        }
        "or" | "exists" | "imply" => "effects must be a conjunction of literals",
        "=" => "equality (`=`) is outside the supported subset",
        _ => return None,
    })
}

/// A conjunction of literals (`()`, a literal, `(and ...)` nested freely), appended to `out`.
/// `effect` selects the error messages for unsupported effect forms.
fn conjunction(
    sx: &Sx,
    out: &mut Vec<Literal>,
    ground: bool,
    effect: bool,
) -> Result<(), ParseError> {
    let what = if effect { "an effect" } else { "a condition" };
    let Sx::List { items, pos } = sx else {
        return err(
            sx.pos(),
            format!("expected {what} (a list), found {}", sx.describe()),
        );
    };
    let Some(head) = items.first() else {
        return Ok(());
    };
    let head_word = head.word().unwrap_or("");
    // `at` is a common predicate name; only `(at start ...)`, `(at end ...)` and
    // `(over all ...)` are the temporal forms.
    let second = items.get(1).and_then(Sx::word);
    if matches!(
        (head_word, second),
        ("at", Some("start" | "end")) | ("over", Some("all"))
    ) {
        return err(
            head.pos(),
            "temporal conditions and effects (durative actions) are outside the supported subset",
        );
    }
    let unsupported = if effect {
        unsupported_effect(head_word)
    } else {
        unsupported_condition(head_word)
    };
    if let Some(msg) = unsupported {
        return err(head.pos(), msg);
    }
    match head_word {
        "and" => {
            for part in &items[1..] {
                conjunction(part, out, ground, effect)?;
            }
            Ok(())
        }
        "not" => {
            if items.len() != 2 {
                return err(
                    *pos,
                    format!(
                        "expected `(not (predicate ...))` with one atom, found {} arguments",
                        items.len() - 1
                    ),
                );
            }
            let inner = list(&items[1], "an atom `(predicate ...)` inside `not`")?;
            let ipos = items[1].pos();
            if let Some(h) = inner.first().and_then(Sx::word) {
                if h == "not" || h == "and" {
                    return err(
                        ipos,
                        format!("expected an atom inside `not`, found `({h} ...)` (only literals are supported)"),
                    );
                }
                let u = if effect {
                    unsupported_effect(h)
                } else {
                    unsupported_condition(h)
                };
                if let Some(msg) = u {
                    return err(ipos, msg);
                }
            }
            out.push(Literal {
                positive: false,
                atom: atom(inner, ipos, ground)?,
            });
            Ok(())
        }
        _ => {
            out.push(Literal {
                positive: true,
                atom: atom(items, *pos, ground)?,
            });
            Ok(())
        }
    }
}

fn requirements(items: &[Sx]) -> Result<Vec<Ident>, ParseError> {
    let mut out = Vec::new();
    for r in items {
        let Sx::Word(w) = r else {
            return err(
                r.pos(),
                format!(
                    "expected a requirement such as `:strips`, found {}",
                    r.describe()
                ),
            );
        };
        if SUPPORTED_REQUIREMENTS.contains(&w.name.as_str()) {
            out.push(w.clone());
        } else if UNSUPPORTED_REQUIREMENTS.contains(&w.name.as_str()) {
            return err(
                w.pos,
                format!(
                    "requirement `{}` is outside the supported subset ({})",
                    w.name,
                    SUPPORTED_REQUIREMENTS.join(" ")
                ),
            );
        } else {
            return err(
                w.pos,
                format!(
                    "unknown requirement `{}` (expected one of {})",
                    w.name,
                    SUPPORTED_REQUIREMENTS.join(" ")
                ),
            );
        }
    }
    Ok(out)
}

/// Checks `(define (KIND name) ...)` and returns the name and the sections after it.
fn define<'a>(top: &'a Sx, kind: &str) -> Result<(Ident, &'a [Sx]), ParseError> {
    let items = list(top, "`(define ...)`")?;
    let top_pos = top.pos();
    match items.first() {
        Some(Sx::Word(w)) if w.name == "define" => {}
        Some(other) => {
            return err(
                other.pos(),
                format!("expected `define`, found {}", other.describe()),
            )
        }
        None => return err(top_pos, "expected `(define ...)`, found an empty list `()`"),
    }
    let Some(header) = items.get(1) else {
        return err(top_pos, format!("expected `({kind} NAME)` after `define`"));
    };
    let h = list(header, &format!("`({kind} NAME)`"))?;
    match h.first().and_then(Sx::word) {
        Some(k) if k == kind => {}
        Some(other @ ("domain" | "problem")) => {
            return err(
                header.pos(),
                format!(
                "expected `({kind} NAME)`, found `({other} ...)`: this is a {other}, not a {kind}"
            ),
            )
        }
        _ => {
            return err(
                header.pos(),
                format!("expected `({kind} NAME)`, found {}", header.describe()),
            )
        }
    }
    if h.len() != 2 {
        return err(
            header.pos(),
            format!("expected `({kind} NAME)` with exactly one name"),
        );
    }
    let n = name(&h[1], &format!("the {kind} name"))?;
    Ok((n, &items[2..]))
}

/// Splits a section `(:keyword ...)` into its keyword and body.
fn section<'a>(sx: &'a Sx, what: &str) -> Result<(&'a Ident, &'a [Sx]), ParseError> {
    if let Sx::List { items, .. } = sx {
        if let Some(Sx::Word(w)) = items.first() {
            if w.name.starts_with(':') {
                return Ok((w, &items[1..]));
            }
        }
    }
    err(
        sx.pos(),
        format!("expected {what}, found {}", sx.describe()),
    )
}

fn once(seen: &mut Vec<String>, kw: &Ident) -> Result<(), ParseError> {
    if seen.contains(&kw.name) {
        return err(kw.pos, format!("duplicate `{}` section", kw.name));
    }
    seen.push(kw.name.clone());
    Ok(())
}

/// Parses a domain file's text.
pub fn parse_domain(text: &str) -> Result<Domain, ParseError> {
    let top = read_sexpr(text)?;
    let (dname, sections) = define(&top, "domain")?;
    let mut d = Domain {
        name: dname,
        source: None,
        requirements: Vec::new(),
        types: Vec::new(),
        constants: Vec::new(),
        predicates: Vec::new(),
        actions: Vec::new(),
    };
    let mut seen = Vec::new();
    for s in sections {
        let (kw, body) = section(s, "a domain section such as `(:action ...)`")?;
        match kw.name.as_str() {
            ":requirements" => {
                once(&mut seen, kw)?;
                d.requirements = requirements(body)?;
            }
            ":types" => {
                once(&mut seen, kw)?;
                d.types = typed_list(body, false, "a type name")?;
            }
            ":constants" => {
                once(&mut seen, kw)?;
                d.constants = typed_list(body, false, "a constant name")?;
            }
            ":predicates" => {
                once(&mut seen, kw)?;
                for p in body {
                    let items = list(p, "a predicate declaration `(name ?x - type ...)`")?;
                    let Some(first) = items.first() else {
                        return err(
                            p.pos(),
                            "expected a predicate declaration `(name ?x - type ...)`, found an empty list `()`",
                        );
                    };
                    d.predicates.push(PredicateDecl {
                        name: name(first, "a predicate name")?,
                        params: typed_list(&items[1..], true, "a `?variable`")?,
                    });
                }
            }
            ":action" => d.actions.push(action(body, kw.pos)?),
            ":functions" => {
                return err(
                    kw.pos,
                    "`:functions` (numeric fluents) is outside the supported subset",
                )
            }
            ":derived" => {
                return err(kw.pos, "derived predicates (`:derived`) are outside the supported subset")
            }
            ":durative-action" => {
                return err(kw.pos, "durative actions are outside the supported subset")
            }
            ":constraints" => {
                return err(kw.pos, "`:constraints` is outside the supported subset")
            }
            other => {
                return err(
                    kw.pos,
                    format!("unknown domain section `{other}` (expected :requirements, :types, :constants, :predicates or :action)"),
                )
            }
        }
    }
    Ok(d)
}

fn action(body: &[Sx], pos: Pos) -> Result<Action, ParseError> {
    let Some(first) = body.first() else {
        return err(pos, "expected an action name after `:action`");
    };
    let mut a = Action {
        name: name(first, "an action name")?,
        parameters: Vec::new(),
        precondition: Vec::new(),
        effect: Vec::new(),
    };
    let mut seen = Vec::new();
    let mut i = 1;
    while i < body.len() {
        let key = match &body[i] {
            Sx::Word(w) if w.name.starts_with(':') => w,
            other => {
                return err(
                    other.pos(),
                    format!(
                        "expected `:parameters`, `:precondition` or `:effect`, found {}",
                        other.describe()
                    ),
                )
            }
        };
        once(&mut seen, key)?;
        let Some(value) = body.get(i + 1) else {
            return err(key.pos, format!("expected a value after `{}`", key.name));
        };
        match key.name.as_str() {
            ":parameters" => {
                a.parameters = typed_list(
                    list(value, "a parameter list `(?x - type ...)`")?,
                    true,
                    "a `?variable`",
                )?
            }
            ":precondition" => conjunction(value, &mut a.precondition, false, false)?,
            ":effect" => conjunction(value, &mut a.effect, false, true)?,
            ":duration" | ":condition" => {
                return err(key.pos, "durative actions are outside the supported subset")
            }
            other => {
                return err(
                    key.pos,
                    format!(
                        "expected `:parameters`, `:precondition` or `:effect`, found `{other}`"
                    ),
                )
            }
        }
        i += 2;
    }
    Ok(a)
}

/// Parses a problem file's text.
pub fn parse_problem(text: &str) -> Result<Problem, ParseError> {
    let top = read_sexpr(text)?;
    let (pname, sections) = define(&top, "problem")?;
    let mut domain = None;
    let mut requirements_ = Vec::new();
    let mut objects = Vec::new();
    let mut init = None;
    let mut goal = None;
    let mut seen = Vec::new();
    for s in sections {
        let (kw, body) = section(s, "a problem section such as `(:init ...)`")?;
        match kw.name.as_str() {
            ":domain" => {
                once(&mut seen, kw)?;
                if body.len() != 1 {
                    return err(kw.pos, "expected `(:domain NAME)` with exactly one name");
                }
                domain = Some(name(&body[0], "the domain name")?);
            }
            ":requirements" => {
                once(&mut seen, kw)?;
                requirements_ = requirements(body)?;
            }
            ":objects" => {
                once(&mut seen, kw)?;
                objects = typed_list(body, false, "an object name")?;
            }
            ":init" => {
                once(&mut seen, kw)?;
                let mut atoms = Vec::with_capacity(body.len());
                for f in body {
                    let items = list(f, "a ground atom `(predicate object ...)`")?;
                    match items.first().and_then(Sx::word) {
                        Some("not") => {
                            return err(
                                f.pos(),
                                "negative literals are not allowed in `:init` (closed world: leave the atom out)",
                            )
                        }
                        Some("=") => {
                            return err(
                                f.pos(),
                                "numeric fluents (`(= ...)` in `:init`) are outside the supported subset",
                            )
                        }
                        Some("at")
                            if items
                                .get(1)
                                .and_then(Sx::word)
                                .is_some_and(|w| w.starts_with(|c: char| c.is_ascii_digit())) =>
                        {
                            return err(
                                f.pos(),
                                "timed initial literals are outside the supported subset",
                            )
                        }
                        _ => {}
                    }
                    atoms.push(atom(items, f.pos(), true)?);
                }
                init = Some(atoms);
            }
            ":goal" => {
                once(&mut seen, kw)?;
                if body.len() != 1 {
                    return err(
                        kw.pos,
                        format!(
                            "expected `(:goal CONDITION)` with one condition, found {}",
                            body.len()
                        ),
                    );
                }
                let mut g = Vec::new();
                conjunction(&body[0], &mut g, true, false)?;
                goal = Some(g);
            }
            ":metric" => {
                return err(
                    kw.pos,
                    "`:metric` is outside the supported subset (plans have unit cost)",
                )
            }
            ":constraints" => {
                return err(kw.pos, "`:constraints` is outside the supported subset")
            }
            other => {
                return err(
                    kw.pos,
                    format!("unknown problem section `{other}` (expected :domain, :requirements, :objects, :init or :goal)"),
                )
            }
        }
    }
    let top_pos = top.pos();
    Ok(Problem {
        name: pname,
        source: None,
        domain: domain
            .ok_or_else(|| ParseError::new(top_pos, "missing `(:domain NAME)` section"))?,
        requirements: requirements_,
        objects,
        init: init.ok_or_else(|| ParseError::new(top_pos, "missing `(:init ...)` section"))?,
        goal: goal.ok_or_else(|| ParseError::new(top_pos, "missing `(:goal ...)` section"))?,
    })
}

/// Parses a plan as written by [`crate::Plan`]'s `Display`, Fast Downward or VAL users:
/// one `(action arg...)` per line, `;` comments ignored.
pub fn parse_plan(text: &str) -> Result<crate::Plan, ParseError> {
    let tokens = tokenize(text)?;
    let mut steps = Vec::new();
    let mut i = 0;
    while i < tokens.len() {
        let open = &tokens[i];
        if open.kind != TokenKind::Open {
            return err(open.pos, "expected `(` starting a plan step");
        }
        i += 1;
        let mut words = Vec::new();
        loop {
            let Some(t) = tokens.get(i) else {
                return err(open.pos, "unbalanced parentheses: plan step never closed");
            };
            i += 1;
            match &t.kind {
                TokenKind::Close => break,
                TokenKind::Open => return err(t.pos, "expected a name in a plan step, found `(`"),
                TokenKind::Word(w) => {
                    if !is_name(w) {
                        return err(
                            t.pos,
                            format!("expected a name in a plan step, found `{w}`"),
                        );
                    }
                    words.push(w.clone());
                }
            }
        }
        let mut it = words.into_iter();
        let Some(action) = it.next() else {
            return err(
                open.pos,
                "expected an action name, found an empty step `()`",
            );
        };
        steps.push(crate::PlanStep {
            action,
            args: it.collect(),
        });
    }
    Ok(crate::Plan { steps })
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOMAIN: &str = "(define (domain Dinner-Table)
  (:requirements :strips :typing :negative-preconditions)
  (:types
    agent movable static - object
    fork knife spoon - movable
    hand - agent
    plate - static)
  (:predicates
    (below ?x0 - object ?x1 - object)
    (inside ?x0 - object ?x1 - object))
  (:action holding_knife_inside_plate
    :parameters (?a - hand ?o - knife ?plate - plate)
    :precondition (below ?o ?plate)
    :effect (and
      (inside ?o ?plate)
      (not (below ?o ?plate)))))";

    #[test]
    fn parses_the_learned_shape() {
        let d = parse_domain(DOMAIN).unwrap();
        assert_eq!(d.name.name, "dinner-table");
        assert_eq!(d.requirements.len(), 3);
        assert_eq!(d.types.len(), 8);
        assert_eq!(d.types[0].type_name(), "object");
        assert_eq!(d.types[3].type_name(), "movable");
        assert_eq!(d.predicates[1].params.len(), 2);
        let a = &d.actions[0];
        assert_eq!(a.parameters[1].name.name, "?o");
        assert_eq!(a.parameters[1].type_name(), "knife");
        assert_eq!(a.precondition.len(), 1);
        assert_eq!(a.effect.len(), 2);
        assert!(!a.effect[1].positive);
    }

    #[test]
    fn round_trips_through_display() {
        let d = parse_domain(DOMAIN).unwrap();
        let again = parse_domain(&d.to_string()).unwrap();
        assert_eq!(d.to_string(), again.to_string());
    }

    #[test]
    fn empty_and_nested_conjunctions() {
        let d = parse_domain(
            "(define (domain d) (:predicates (p) (q))
             (:action a :parameters () :precondition () :effect (and (and (p)) (and) (not (q)))))",
        )
        .unwrap();
        assert!(d.actions[0].precondition.is_empty());
        assert_eq!(d.actions[0].effect.len(), 2);
    }

    fn parse_err(text: &str) -> ParseError {
        parse_domain(text).unwrap_err()
    }

    #[test]
    fn errors_have_positions_and_expectations() {
        let e = parse_err("(define (domain d)\n  (:predicates (p ?x - ))\n)");
        assert_eq!(e.pos, Pos { line: 2, col: 22 });
        assert!(e.message.contains("type name after `-`"), "{e}");
        let e = parse_err("(define (domain d)\n (:predicates (p)");
        assert!(e.message.contains("never closed"), "{e}");
        assert_eq!(e.pos, Pos { line: 2, col: 2 });
        let e = parse_err("(define (domain d)) (extra)");
        assert!(e.message.contains("after the end"), "{e}");
        let e = parse_err("(define (problem p))");
        assert!(e.message.contains("this is a problem"), "{e}");
        assert_eq!(
            e.in_file("x.pddl").to_string(),
            "x.pddl:1:9: expected `(domain NAME)`, found `(problem ...)`: this is a problem, not a domain"
        );
    }

    #[test]
    fn rejects_features_outside_the_subset() {
        let cases = [
            (
                "(define (domain d) (:requirements :conditional-effects))",
                "outside the supported subset",
            ),
            (
                "(define (domain d) (:requirements :foo))",
                "unknown requirement",
            ),
            ("(define (domain d) (:functions (f)))", "numeric fluents"),
            ("(define (domain d) (:types a - (either b c)))", "either"),
            (
                "(define (domain d) (:action a :parameters () :effect (forall (?x) (p ?x))))",
                "universal effects",
            ),
            (
                "(define (domain d) (:action a :parameters () :effect (when (p) (q))))",
                "conditional effects",
            ),
            (
                "(define (domain d) (:action a :parameters () :effect (increase (f) 1)))",
                "numeric",
            ),
            (
                "(define (domain d) (:action a :parameters () :precondition (or (p) (q))))",
                "disjunctive",
            ),
            (
                "(define (domain d) (:action a :parameters () :precondition (forall (?x) (p ?x))))",
                "universal",
            ),
            (
                "(define (domain d) (:action a :parameters (?x ?y) :precondition (= ?x ?y)))",
                "equality",
            ),
            (
                "(define (domain d) (:action a :parameters () :precondition (not (not (p)))))",
                "only literals",
            ),
            ("(define (domain d) (:durative-action a))", "durative"),
            (
                "(define (domain d) (:action a :parameters () :effect (at end (p))))",
                "temporal",
            ),
        ];
        for (text, needle) in cases {
            let e = parse_err(text);
            assert!(e.message.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn problem_sections() {
        let p = parse_problem(
            "(define (problem p) (:domain d) (:objects a b - t c)
             (:init (on a b)) (:goal (and (on b a) (not (on a b)))))",
        )
        .unwrap();
        assert_eq!(p.objects[2].type_name(), "object");
        assert_eq!(p.init.len(), 1);
        assert_eq!(p.goal.len(), 2);
        let bad = [
            (
                "(define (problem p) (:domain d) (:init (not (on a))) (:goal ()))",
                "closed world",
            ),
            (
                "(define (problem p) (:domain d) (:init (= (f) 1)) (:goal ()))",
                "numeric",
            ),
            (
                "(define (problem p) (:domain d) (:init (on ?x)) (:goal ()))",
                "problems are ground",
            ),
            (
                "(define (problem p) (:domain d) (:init) (:goal (on a)) (:metric minimize (c)))",
                ":metric",
            ),
            (
                "(define (problem p) (:domain d) (:init))",
                "missing `(:goal",
            ),
        ];
        for (text, needle) in bad {
            let e = parse_problem(text).unwrap_err();
            assert!(e.message.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn deep_nesting_is_refused() {
        let text = format!(
            "(define (domain d) {}{})",
            "(".repeat(1000),
            ")".repeat(1000)
        );
        assert!(parse_err(&text).message.contains("nested deeper"));
    }

    #[test]
    fn plans() {
        let p = parse_plan("; c\n(Move A b)\n(noop)\n; cost = 2 (unit cost)\n").unwrap();
        assert_eq!(p.steps.len(), 2);
        assert_eq!(p.steps[0].action, "move");
        assert_eq!(p.steps[0].args, ["a", "b"]);
        assert!(parse_plan("(a (b))").is_err());
    }
}
