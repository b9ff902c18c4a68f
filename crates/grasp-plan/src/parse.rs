//! S-expression reader and the domain/problem parsers on top of it.
//!
//! The accepted language is the subset grasp writes and plans for: STRIPS with typing and
//! negative preconditions. Anything outside it (conditional or quantified effects, numeric
//! fluents, disjunctions, `either` types, durative actions...) is rejected here with an error
//! that names the feature, because silently ignoring it would produce wrong plans.
//! Semantic checks (undeclared symbols, arities, requirements) are in [`crate::check_problem`].
//!
//! The parsers build [`grasp_domain`]'s plain types and, beside them, the positions of every
//! name in a [`DomainSpans`] / [`ProblemSpans`]. One comment is read rather than skipped: a
//! line `; trigger: (holding ?a ?o)` inside an `(:action ...)` is that schema's
//! [`Schema::trigger`], as grasp-domain's writer puts it ([`TRIGGER_COMMENT`]).

use crate::error::ParseError;
use crate::lexer::{tokenize, tokenize_at, tokenize_with_comments, Pos, TokenKind};
use crate::spans::{
    AtomSpan, DomainSpans, LoadedDomain, LoadedProblem, PredicateSpans, ProblemSpans, SchemaSpans,
    TypedSpan,
};
use grasp_domain::pddl::TRIGGER_COMMENT;
use grasp_domain::{Atom, Domain, Literal, PredicateDecl, Problem, Schema, TypedName, OBJECT};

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

/// A word and where it was read.
#[derive(Debug, Clone)]
struct Ident {
    name: String,
    pos: Pos,
}

/// A parsed s-expression: a word or a parenthesised list (`pos` its `(`, `end` its `)`).
#[derive(Debug, Clone)]
enum Sx {
    Word(Ident),
    List { items: Vec<Sx>, pos: Pos, end: Pos },
}

/// A `; trigger:` comment: where its `;` is, and its atom's text and where that starts.
#[derive(Debug, Clone)]
struct TriggerComment {
    pos: Pos,
    text: String,
    start: Pos,
}

/// The text after a trigger comment's `;`-prefix, when `comment` (the text after `;`) is
/// one: `;`, optional spaces, `trigger:` in any case. Returns the number of characters
/// before the atom too.
fn trigger_text(comment: &str) -> Option<(usize, &str)> {
    let prefix = TRIGGER_COMMENT.trim_start_matches(';').trim_start();
    let body = comment.trim_start();
    let head = body.get(..prefix.len())?;
    if !head.eq_ignore_ascii_case(prefix) {
        return None;
    }
    let skipped = comment.len() - body.len() + prefix.len();
    Some((1 + comment[..skipped].chars().count(), &comment[skipped..]))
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

/// Reads exactly one top-level list from `text`, and the trigger comments in it.
fn read_sexpr(text: &str) -> Result<(Sx, Vec<TriggerComment>), ParseError> {
    let tokens = tokenize_with_comments(text)?;
    let mut stack: Vec<(Pos, Vec<Sx>)> = Vec::new();
    let mut top: Option<Sx> = None;
    let mut triggers = Vec::new();
    for tok in tokens {
        if let TokenKind::Comment(c) = &tok.kind {
            if let Some((skip, t)) = trigger_text(c) {
                triggers.push(TriggerComment {
                    pos: tok.pos,
                    text: t.to_string(),
                    start: Pos {
                        line: tok.pos.line,
                        col: tok.pos.col + skip as u32,
                    },
                });
            }
            continue;
        }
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
                let list = Sx::List {
                    items,
                    pos,
                    end: tok.pos,
                };
                match stack.last_mut() {
                    Some((_, parent)) => parent.push(list),
                    None => top = Some(list),
                }
            }
            TokenKind::Word(w) => match stack.last_mut() {
                Some((_, parent)) => parent.push(Sx::Word(Ident {
                    name: w,
                    pos: tok.pos,
                })),
                None => {
                    return err(tok.pos, format!("expected `(define`, found `{w}`"));
                }
            },
            TokenKind::Comment(_) => {}
        }
    }
    if let Some((pos, _)) = stack.last() {
        return err(
            *pos,
            "unbalanced parentheses: this `(` is never closed (expected `)` before end of input)",
        );
    }
    let top = top.ok_or_else(|| {
        ParseError::new(
            Pos { line: 1, col: 1 },
            "expected `(define ...)`, found end of input",
        )
    })?;
    Ok((top, triggers))
}

fn is_name(s: &str) -> bool {
    grasp_domain::is_symbol(s)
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

/// `a b - t c - u d` (names) or `?a ?b - t` (variables), untyped entries of type `object`.
/// `either` types are refused.
fn typed_list(
    items: &[Sx],
    variables: bool,
    what: &str,
) -> Result<(Vec<TypedName>, Vec<TypedSpan>), ParseError> {
    let mut out: Vec<TypedName> = Vec::new();
    let mut spans: Vec<TypedSpan> = Vec::new();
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
            if let Sx::List {
                items: inner, pos, ..
            } = ty_sx
            {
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
            for (t, sp) in out[untyped_from..]
                .iter_mut()
                .zip(&mut spans[untyped_from..])
            {
                t.ty.clone_from(&ty.name);
                sp.ty = Some(ty.pos);
            }
            untyped_from = out.len();
            i += 2;
        } else {
            let n = if variables {
                variable(&items[i], what)?
            } else {
                name(&items[i], what)?
            };
            out.push(TypedName::new(n.name, OBJECT));
            spans.push(TypedSpan {
                name: n.pos,
                ty: None,
            });
            i += 1;
        }
    }
    Ok((out, spans))
}

/// `(pred term...)`; `ground` refuses variables (problems).
fn atom(items: &[Sx], pos: Pos, ground: bool) -> Result<(Atom, AtomSpan), ParseError> {
    let Some(head) = items.first() else {
        return err(
            pos,
            "expected an atom `(predicate ...)`, found an empty list `()`",
        );
    };
    let predicate = name(head, "a predicate name")?;
    let mut args = Vec::with_capacity(items.len() - 1);
    let mut arg_pos = Vec::with_capacity(items.len() - 1);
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
                let v = variable(a, "a variable")?;
                arg_pos.push(v.pos);
                args.push(v.name);
            }
            _ => {
                let n = name(
                    a,
                    if ground {
                        "an object name"
                    } else {
                        "a variable or constant"
                    },
                )?;
                arg_pos.push(n.pos);
                args.push(n.name);
            }
        }
    }
    Ok((
        Atom::new(predicate.name, args),
        AtomSpan {
            predicate: predicate.pos,
            args: arg_pos,
        },
    ))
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

/// A conjunction of literals (`()`, a literal, `(and ...)` nested freely), appended to `out`
/// (and the literals' positions to `spans`). `effect` selects the error messages for
/// unsupported effect forms.
fn conjunction(
    sx: &Sx,
    out: &mut Vec<Literal>,
    spans: &mut Vec<AtomSpan>,
    ground: bool,
    effect: bool,
) -> Result<(), ParseError> {
    let what = if effect { "an effect" } else { "a condition" };
    let Sx::List { items, pos, .. } = sx else {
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
                conjunction(part, out, spans, ground, effect)?;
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
            let (a, span) = atom(inner, ipos, ground)?;
            out.push(Literal::neg(a));
            spans.push(span);
            Ok(())
        }
        _ => {
            let (a, span) = atom(items, *pos, ground)?;
            out.push(Literal::pos(a));
            spans.push(span);
            Ok(())
        }
    }
}

fn requirements(items: &[Sx]) -> Result<(Vec<String>, Vec<Pos>), ParseError> {
    let mut out = Vec::new();
    let mut spans = Vec::new();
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
            out.push(w.name.clone());
            spans.push(w.pos);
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
    Ok((out, spans))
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
///
/// # Errors
///
/// [`ParseError`] at the first place the text is not a domain in the supported PDDL subset:
/// a character outside ASCII, unbalanced parentheses, a missing or duplicate section, an
/// unsupported feature.
pub fn parse_domain(text: &str) -> Result<Domain, ParseError> {
    parse_domain_spanned(text).map(LoadedDomain::into_inner)
}

/// Parses a domain file's text, keeping where each part was read (for diagnostics that
/// point into the text; name the file with [`LoadedDomain::in_file`]).
///
/// # Errors
///
/// [`ParseError`] at the first place the text is not a domain in the supported PDDL subset:
/// a character outside ASCII, unbalanced parentheses, a missing or duplicate section, an
/// unsupported feature.
pub fn parse_domain_spanned(text: &str) -> Result<LoadedDomain, ParseError> {
    let (top, triggers) = read_sexpr(text)?;
    let (dname, sections) = define(&top, "domain")?;
    let mut d = Domain {
        name: dname.name,
        ..Domain::default()
    };
    let mut sp = DomainSpans {
        name: dname.pos,
        ..DomainSpans::default()
    };
    let mut seen = Vec::new();
    for s in sections {
        let (kw, body) = section(s, "a domain section such as `(:action ...)`")?;
        match kw.name.as_str() {
            ":requirements" => {
                once(&mut seen, kw)?;
                (d.requirements, sp.requirements) = requirements(body)?;
            }
            ":types" => {
                once(&mut seen, kw)?;
                (d.types, sp.types) = typed_list(body, false, "a type name")?;
            }
            ":constants" => {
                once(&mut seen, kw)?;
                (d.constants, sp.constants) = typed_list(body, false, "a constant name")?;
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
                    let n = name(first, "a predicate name")?;
                    let (params, param_spans) = typed_list(&items[1..], true, "a `?variable`")?;
                    d.predicates.push(PredicateDecl {
                        name: n.name,
                        params,
                    });
                    sp.predicates.push(PredicateSpans {
                        name: n.pos,
                        params: param_spans,
                    });
                }
            }
            ":action" => {
                let (a, a_spans) = action(body, kw.pos)?;
                let (a, a_spans) = with_trigger(a, a_spans, s, &triggers)?;
                d.actions.push(a);
                sp.actions.push(a_spans);
            }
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
    Ok(LoadedDomain {
        domain: d,
        spans: sp,
    })
}

/// Sets the trigger of the action read from the list `sx` from the trigger comment inside
/// it, if any. The trigger's arguments must be parameters of the action.
fn with_trigger(
    mut a: Schema,
    mut spans: SchemaSpans,
    sx: &Sx,
    triggers: &[TriggerComment],
) -> Result<(Schema, SchemaSpans), ParseError> {
    let Sx::List { pos, end, .. } = sx else {
        return Ok((a, spans));
    };
    let mut inside = triggers.iter().filter(|t| *pos < t.pos && t.pos < *end);
    let Some(t) = inside.next() else {
        return Ok((a, spans));
    };
    if let Some(second) = inside.next() {
        return err(
            second.pos,
            format!(
                "action `{}` has a second `{TRIGGER_COMMENT}` comment (the first is at {})",
                a.name, t.pos
            ),
        );
    }
    let expected = "expected `; trigger: (predicate ?param ...)`";
    let tokens = tokenize_at(&t.text, t.start)?;
    let mut items = Vec::new();
    let mut it = tokens.into_iter();
    let open = match it.next() {
        Some(tok) if tok.kind == TokenKind::Open => tok.pos,
        Some(tok) => return err(tok.pos, format!("{expected}, found no `(`")),
        None => return err(t.start, format!("{expected}, found nothing")),
    };
    loop {
        match it.next() {
            Some(tok) => match tok.kind {
                TokenKind::Word(w) => items.push(Sx::Word(Ident {
                    name: w,
                    pos: tok.pos,
                })),
                TokenKind::Close => break,
                TokenKind::Open | TokenKind::Comment(_) => {
                    return err(tok.pos, format!("{expected}: a trigger is one atom"))
                }
            },
            None => {
                return err(
                    open,
                    format!("{expected}: this `(` is never closed on its line"),
                )
            }
        }
    }
    if let Some(tok) = it.next() {
        return err(
            tok.pos,
            format!("{expected}: unexpected text after the atom"),
        );
    }
    let (atom, atom_span) = atom(&items, open, false)?;
    for (j, (arg, at)) in atom.args.iter().zip(&atom_span.args).enumerate() {
        // The first argument is the agent: a schema may leave it out of its
        // parameters (any agent of the scene performs it), but it stays a variable.
        if j == 0 && arg.starts_with('?') {
            continue;
        }
        if a.param_type(arg).is_none() {
            return err(
                *at,
                format!(
                    "the trigger of action `{}` names `{arg}`, which is not one of its parameters",
                    a.name
                ),
            );
        }
    }
    a.trigger = Some(atom);
    spans.trigger = Some(atom_span);
    Ok((a, spans))
}

fn action(body: &[Sx], pos: Pos) -> Result<(Schema, SchemaSpans), ParseError> {
    let Some(first) = body.first() else {
        return err(pos, "expected an action name after `:action`");
    };
    let n = name(first, "an action name")?;
    let mut a = Schema {
        name: n.name,
        parameters: Vec::new(),
        precondition: Vec::new(),
        effect: Vec::new(),
        trigger: None,
    };
    let mut sp = SchemaSpans {
        name: n.pos,
        ..SchemaSpans::default()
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
                (a.parameters, sp.parameters) = typed_list(
                    list(value, "a parameter list `(?x - type ...)`")?,
                    true,
                    "a `?variable`",
                )?
            }
            ":precondition" => conjunction(
                value,
                &mut a.precondition,
                &mut sp.precondition,
                false,
                false,
            )?,
            ":effect" => conjunction(value, &mut a.effect, &mut sp.effect, false, true)?,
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
    Ok((a, sp))
}

/// Parses a problem file's text.
///
/// # Errors
///
/// [`ParseError`] at the first place the text is not a problem in the supported PDDL subset:
/// a character outside ASCII, unbalanced parentheses, a missing `(:domain ...)`, `(:init ...)` or
/// `(:goal ...)` section, a duplicate section, an unsupported feature.
pub fn parse_problem(text: &str) -> Result<Problem, ParseError> {
    parse_problem_spanned(text).map(LoadedProblem::into_inner)
}

/// Parses a problem file's text, keeping where each part was read (see
/// [`parse_domain_spanned`]).
///
/// # Errors
///
/// [`ParseError`] at the first place the text is not a problem in the supported PDDL subset:
/// a character outside ASCII, unbalanced parentheses, a missing `(:domain ...)`, `(:init ...)` or
/// `(:goal ...)` section, a duplicate section, an unsupported feature.
pub fn parse_problem_spanned(text: &str) -> Result<LoadedProblem, ParseError> {
    let (top, _) = read_sexpr(text)?;
    let (pname, sections) = define(&top, "problem")?;
    let mut sp = ProblemSpans {
        name: pname.pos,
        ..ProblemSpans::default()
    };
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
                let n = name(&body[0], "the domain name")?;
                sp.domain = n.pos;
                domain = Some(n.name);
            }
            ":requirements" => {
                once(&mut seen, kw)?;
                (requirements_, sp.requirements) = requirements(body)?;
            }
            ":objects" => {
                once(&mut seen, kw)?;
                (objects, sp.objects) = typed_list(body, false, "an object name")?;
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
                    let (a, span) = atom(items, f.pos(), true)?;
                    atoms.push(a);
                    sp.init.push(span);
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
                conjunction(&body[0], &mut g, &mut sp.goal, true, false)?;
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
    let problem = Problem {
        name: pname.name,
        domain: domain
            .ok_or_else(|| ParseError::new(top_pos, "missing `(:domain NAME)` section"))?,
        requirements: requirements_,
        objects,
        init: init.ok_or_else(|| ParseError::new(top_pos, "missing `(:init ...)` section"))?,
        goal: goal.ok_or_else(|| ParseError::new(top_pos, "missing `(:goal ...)` section"))?,
    };
    Ok(LoadedProblem { problem, spans: sp })
}

/// Parses a plan as written by [`crate::Plan`]'s `Display`, Fast Downward or VAL users:
/// one `(action arg...)` per line, `;` comments ignored.
///
/// # Errors
///
/// [`ParseError`] at the first character outside ASCII or the first step that is not a
/// parenthesised `(action arg...)`.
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
                TokenKind::Comment(_) => {}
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
        assert_eq!(d.name, "dinner-table");
        assert_eq!(d.requirements.len(), 3);
        assert_eq!(d.types.len(), 8);
        assert_eq!(d.types[0].ty, "object");
        assert_eq!(d.types[3].ty, "movable");
        assert_eq!(d.predicates[1].params.len(), 2);
        let a = &d.actions[0];
        assert_eq!(a.parameters[1].name, "?o");
        assert_eq!(a.parameters[1].ty, "knife");
        assert_eq!(a.precondition.len(), 1);
        assert_eq!(a.effect.len(), 2);
        assert!(!a.effect[1].positive);
    }

    #[test]
    fn round_trips_through_display() {
        let d = parse_domain(DOMAIN).unwrap();
        let again = parse_domain(&d.to_string()).unwrap();
        assert_eq!(d.to_string(), again.to_string());
        assert_eq!(again, d);
    }

    fn at(p: &str, a: &[&str]) -> Atom {
        Atom::new(p, a.iter().map(|s| s.to_string()).collect())
    }

    /// A domain as the learner builds it: triggers, a constant, an empty precondition.
    fn built() -> Domain {
        Domain {
            name: "demo".into(),
            requirements: grasp_domain::REQUIREMENTS
                .iter()
                .map(|r| r.to_string())
                .collect(),
            types: vec![
                TypedName::new("agent", "object"),
                TypedName::new("movable", "object"),
                TypedName::new("static", "object"),
                TypedName::new("hand", "agent"),
                TypedName::new("glass", "movable"),
                TypedName::new("shelf", "static"),
            ],
            constants: vec![TypedName::new("table_1", "static")],
            predicates: vec![
                PredicateDecl::untyped("on", 2),
                PredicateDecl::untyped("holding", 2),
                PredicateDecl::untyped("free", 1),
            ],
            actions: vec![
                Schema {
                    name: "holding_glass_on_shelf".into(),
                    parameters: vec![
                        TypedName::new("?a", "hand"),
                        TypedName::new("?o", "glass"),
                        TypedName::new("?s", "shelf"),
                    ],
                    precondition: vec![
                        Literal::pos(at("on", &["?o", "table_1"])),
                        Literal::neg(at("on", &["?o", "?s"])),
                    ],
                    effect: vec![
                        Literal::pos(at("on", &["?o", "?s"])),
                        Literal::neg(at("on", &["?o", "table_1"])),
                    ],
                    trigger: Some(at("holding", &["?a", "?o"])),
                },
                Schema {
                    name: "release".into(),
                    parameters: vec![TypedName::new("?a", "hand")],
                    precondition: vec![],
                    effect: vec![Literal::pos(at("free", &["?a"]))],
                    trigger: Some(at("free", &["?a"])),
                },
                Schema {
                    name: "untriggered".into(),
                    parameters: vec![],
                    precondition: vec![Literal::pos(at("free", &["table_1"]))],
                    effect: vec![Literal::neg(at("free", &["table_1"]))],
                    trigger: None,
                },
            ],
        }
    }

    #[test]
    fn a_built_domain_round_trips_with_its_triggers() {
        let d = built();
        let text = d.to_string();
        assert!(text.contains("; trigger: (holding ?a ?o)"), "{text}");
        let back = parse_domain_spanned(&text).unwrap();
        assert_eq!(back.domain, d, "{text}");
        // The trigger's position is kept: the line of the first action's comment.
        let line = text
            .lines()
            .position(|l| l.contains("; trigger: (holding"))
            .unwrap() as u32
            + 1;
        let t = back.spans.actions[0].trigger.as_ref().unwrap();
        assert_eq!(t.predicate.line, line);
        assert_eq!(
            &text.lines().nth(line as usize - 1).unwrap()[t.predicate.col as usize - 1..],
            "holding ?a ?o)"
        );
        assert_eq!(back.spans.actions[2].trigger, None);
        assert!(crate::check_domain(&back).is_empty());
    }

    #[test]
    fn the_learner_requirements_are_supported() {
        for r in grasp_domain::REQUIREMENTS {
            assert!(SUPPORTED_REQUIREMENTS.contains(&r), "{r}");
        }
    }

    #[test]
    fn the_fixtures_round_trip() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
        let mut n = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let dir = entry.unwrap().path();
            let text = std::fs::read_to_string(dir.join("domain.pddl")).unwrap();
            let d = parse_domain(&text).unwrap();
            assert_eq!(
                parse_domain(&d.to_string()).unwrap(),
                d,
                "{}",
                dir.display()
            );
            let text = std::fs::read_to_string(dir.join("problem.pddl")).unwrap();
            let p = parse_problem(&text).unwrap();
            assert_eq!(
                parse_problem(&p.to_string()).unwrap(),
                p,
                "{}",
                dir.display()
            );
            n += 1;
        }
        assert_eq!(n, 7);
    }

    #[test]
    fn trigger_comments() {
        let with = |comment: &str| {
            format!(
                "(define (domain d) (:predicates (p ?x))\n  (:action a\n    {comment}\n    :parameters (?x ?y) :effect (p ?x)))"
            )
        };
        // Case and spacing as people write them; other comments are ignored.
        let d = parse_domain(&with(";Trigger:  (Holding ?x ?y) ; why")).unwrap();
        assert_eq!(d.actions[0].trigger, Some(at("holding", &["?x", "?y"])));
        // The agent may be left out of the parameters: any agent performs it.
        let d = parse_domain(&with("; trigger: (holding ?agent ?y)")).unwrap();
        assert_eq!(d.actions[0].trigger, Some(at("holding", &["?agent", "?y"])));
        let d = parse_domain(&with("; triggers nothing")).unwrap();
        assert_eq!(d.actions[0].trigger, None);
        // Outside an action, a trigger comment is just a comment.
        let d =
            parse_domain("; trigger: (p ?z)\n(define (domain d) (:predicates (p ?x)))").unwrap();
        assert!(d.actions.is_empty());
        let cases = [
            (
                "; trigger: (holding ?x ?z)",
                3,
                28,
                "`?z`, which is not one of its parameters",
            ),
            (
                "; trigger: (holding ?x knife_1)",
                3,
                28,
                "`knife_1`, which is not one",
            ),
            ("; trigger: holding(?x)", 3, 16, "found no `(`"),
            ("; trigger:", 3, 15, "found nothing"),
            ("; trigger: (holding (?x))", 3, 25, "one atom"),
            ("; trigger: (holding ?x", 3, 16, "never closed"),
            ("; trigger: (holding ?x) (p ?y)", 3, 29, "after the atom"),
            ("; trigger: (holding ?x é)", 3, 28, "ASCII"),
            (
                "; trigger: (p ?x)\n    ; trigger: (p ?y)",
                4,
                5,
                "second `; trigger:`",
            ),
        ];
        for (comment, line, col, needle) in cases {
            let e = parse_domain(&with(comment)).unwrap_err();
            assert!(e.message.contains(needle), "{comment}: {e}");
            assert_eq!(e.pos, Pos { line, col }, "{comment}: {e}");
        }
    }

    #[test]
    fn spans_point_at_the_text() {
        let l = parse_domain_spanned(DOMAIN).unwrap();
        let s = &l.spans;
        assert_eq!(s.name, Pos { line: 1, col: 17 });
        assert_eq!(s.requirements[2], Pos { line: 2, col: 34 });
        assert_eq!(s.types[4].name, Pos { line: 5, col: 10 });
        assert_eq!(s.types[4].ty, Some(Pos { line: 5, col: 24 }));
        let a = &s.actions[0];
        assert_eq!(a.parameters[2].name, Pos { line: 12, col: 39 });
        assert_eq!(
            a.precondition[0].args,
            [Pos { line: 13, col: 26 }, Pos { line: 13, col: 29 }]
        );
        assert_eq!(a.effect[1].predicate, Pos { line: 16, col: 13 });
        let p = parse_problem_spanned("(define (problem p) (:domain d) (:objects a b - t c)\n (:init (on a b)) (:goal (not (on b a))))").unwrap();
        assert_eq!(p.spans.objects[1].ty, Some(Pos { line: 1, col: 49 }));
        assert_eq!(p.spans.objects[2].ty, None);
        assert_eq!(p.spans.init[0].args[1], Pos { line: 2, col: 15 });
        assert_eq!(p.spans.goal[0].predicate, Pos { line: 2, col: 32 });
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
        assert_eq!(p.objects[2].ty, "object");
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
