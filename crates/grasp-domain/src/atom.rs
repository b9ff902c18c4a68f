//! Atoms and literals.
//!
//! An [`Atom`] is a predicate over arguments: object names (`knife_4`) in a ground
//! atom, `?variables` in a lifted one. The relations of a scene graph are binary, so
//! most atoms have two arguments, a subject and an object; the types allow any arity
//! because PDDL does.
//!
//! Two text forms: `Display` writes the short form people read in messages and
//! results, `right_of(knife_4, plate_2)`; [`Atom::pddl`] and [`Literal::pddl`] write
//! PDDL, `(right_of knife_4 plate_2)`. [`Literal::parse`] reads either (the skill
//! registry is written in both).

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// `predicate(arg, ...)`.
///
/// In JSON (the report, the action stream) a binary atom is
/// `{"subject": s, "predicate": p, "object": o}`, any other
/// `{"predicate": p, "args": [...]}`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Atom {
    /// The predicate's PDDL name.
    pub predicate: String,
    /// Object names or `?variables`.
    pub args: Vec<String>,
}

impl Atom {
    /// An atom of any arity.
    pub fn new(predicate: impl Into<String>, args: Vec<String>) -> Atom {
        Atom {
            predicate: predicate.into(),
            args,
        }
    }

    /// `predicate(subject, object)`: a relation of the scene graph.
    pub fn binary(
        predicate: impl Into<String>,
        subject: impl Into<String>,
        object: impl Into<String>,
    ) -> Atom {
        Atom {
            predicate: predicate.into(),
            args: vec![subject.into(), object.into()],
        }
    }

    /// The first argument.
    pub fn subject(&self) -> Option<&str> {
        self.args.first().map(String::as_str)
    }

    /// The second argument.
    pub fn object(&self) -> Option<&str> {
        self.args.get(1).map(String::as_str)
    }

    /// Whether no argument is a `?variable`.
    pub fn is_ground(&self) -> bool {
        !self.args.iter().any(|a| a.starts_with('?'))
    }

    /// The atom with each argument replaced by `f(argument)`; `None` when `f` has no
    /// value for one (grounding a lifted atom with a partial binding).
    pub fn map_args(&self, mut f: impl FnMut(&str) -> Option<String>) -> Option<Atom> {
        Some(Atom {
            predicate: self.predicate.clone(),
            args: self.args.iter().map(|a| f(a)).collect::<Option<Vec<_>>>()?,
        })
    }

    /// The PDDL text of the atom, `(predicate arg ...)`.
    pub fn pddl(&self) -> impl fmt::Display + '_ {
        Pddl(self, true)
    }
}

struct Pddl<'a>(&'a Atom, bool);

impl fmt::Display for Pddl<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.1 {
            f.write_str("(not ")?;
        }
        write!(f, "({}", self.0.predicate)?;
        for a in &self.0.args {
            write!(f, " {a}")?;
        }
        f.write_str(")")?;
        if !self.1 {
            f.write_str(")")?;
        }
        Ok(())
    }
}

impl fmt::Display for Atom {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}({})", self.predicate, self.args.join(", "))
    }
}

#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum AtomJson {
    Binary {
        subject: String,
        predicate: String,
        object: String,
    },
    Any {
        predicate: String,
        #[serde(default)]
        args: Vec<String>,
    },
}

impl Serialize for Atom {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Binary<'a> {
            subject: &'a str,
            predicate: &'a str,
            object: &'a str,
        }
        #[derive(Serialize)]
        struct Any<'a> {
            predicate: &'a str,
            args: &'a [String],
        }
        match self.args.as_slice() {
            [subject, object] => Binary {
                subject,
                predicate: &self.predicate,
                object,
            }
            .serialize(s),
            args => Any {
                predicate: &self.predicate,
                args,
            }
            .serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Atom {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Atom, D::Error> {
        match AtomJson::deserialize(d).map_err(|_| {
            D::Error::custom(
                "expected a relation {\"subject\", \"predicate\", \"object\"} (strings) \
                 or {\"predicate\", \"args\"}",
            )
        })? {
            AtomJson::Binary {
                subject,
                predicate,
                object,
            } => Ok(Atom::binary(predicate, subject, object)),
            AtomJson::Any { predicate, args } => Ok(Atom { predicate, args }),
        }
    }
}

/// An atom or its negation.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Literal {
    /// `false` for `not atom`.
    pub positive: bool,
    /// The atom.
    pub atom: Atom,
}

/// A literal written neither as `pred(?x, ?y)` nor as `(pred ?x ?y)`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct LiteralSyntaxError(pub String);

impl Literal {
    /// `atom`.
    pub fn pos(atom: Atom) -> Literal {
        Literal {
            positive: true,
            atom,
        }
    }

    /// `not atom`.
    pub fn neg(atom: Atom) -> Literal {
        Literal {
            positive: false,
            atom,
        }
    }

    /// The PDDL text: `(holding ?h ?o)`, `(not (holding ?h ?o))`.
    pub fn pddl(&self) -> impl fmt::Display + '_ {
        Pddl(&self.atom, self.positive)
    }

    /// Reads `pred(?a, ?b)`, `not pred(..)`, `!pred(..)`, `(pred ?a ?b)` or
    /// `(not (pred ?a ?b))`. Predicates and arguments (without their `?`) must be
    /// PDDL names ([`crate::is_symbol`]).
    ///
    /// # Errors
    ///
    /// [`LiteralSyntaxError`] (saying what is wrong) when `s` is none of these forms or a
    /// predicate or argument is not a PDDL name.
    pub fn parse(s: &str) -> Result<Literal, LiteralSyntaxError> {
        let s = s.trim();
        if s.starts_with('(') {
            return parse_pddl(s);
        }
        let (negated, rest) = if let Some(r) = s.strip_prefix('!') {
            (true, r.trim_start())
        } else if let Some(r) = s.strip_prefix("not ") {
            (true, r.trim_start())
        } else {
            (false, s)
        };
        let err = |m: String| LiteralSyntaxError(m);
        let open = rest
            .find('(')
            .ok_or_else(|| err(format!("{s:?} is not a literal like pred(?x, ?y)")))?;
        let inner = rest[open + 1..]
            .strip_suffix(')')
            .ok_or_else(|| err(format!("{s:?} lacks its closing parenthesis")))?;
        let predicate = rest[..open].trim().to_owned();
        let args = if inner.trim().is_empty() {
            Vec::new()
        } else {
            inner.split(',').map(|a| a.trim().to_owned()).collect()
        };
        checked(predicate, args, negated, s)
    }
}

fn checked(
    predicate: String,
    args: Vec<String>,
    negated: bool,
    src: &str,
) -> Result<Literal, LiteralSyntaxError> {
    if !crate::is_symbol(&predicate) {
        return Err(LiteralSyntaxError(format!(
            "{src:?}: predicate {predicate:?} is not a PDDL name"
        )));
    }
    for a in &args {
        let bare = a.strip_prefix('?').unwrap_or(a);
        if !crate::is_symbol(bare) {
            return Err(LiteralSyntaxError(format!(
                "{src:?}: argument {a:?} is not a PDDL name"
            )));
        }
    }
    Ok(Literal {
        positive: !negated,
        atom: Atom { predicate, args },
    })
}

fn parse_pddl(s: &str) -> Result<Literal, LiteralSyntaxError> {
    let spaced = s.replace('(', " ( ").replace(')', " ) ");
    let t: Vec<&str> = spaced.split_whitespace().collect();
    let bad = || LiteralSyntaxError(format!("{s:?} is not a PDDL literal like (pred ?x ?y)"));
    let (negated, atom) = match t.as_slice() {
        ["(", "not", "(", rest @ .., ")", ")"] => (true, rest),
        ["(", rest @ .., ")"] => (false, rest),
        _ => return Err(bad()),
    };
    let (pred, args) = atom.split_first().ok_or_else(bad)?;
    if args.iter().any(|a| *a == "(" || *a == ")") {
        return Err(bad());
    }
    checked(
        (*pred).to_owned(),
        args.iter().map(|a| (*a).to_owned()).collect(),
        negated,
        s,
    )
}

impl fmt::Display for Literal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.positive {
            f.write_str("not ")?;
        }
        write!(f, "{}", self.atom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_forms() {
        let a = Atom::binary("right_of", "knife_4", "plate_2");
        assert_eq!(a.to_string(), "right_of(knife_4, plate_2)");
        assert_eq!(a.pddl().to_string(), "(right_of knife_4 plate_2)");
        let l = Literal::neg(Atom::binary("holding", "?h", "?o"));
        assert_eq!(l.to_string(), "not holding(?h, ?o)");
        assert_eq!(l.pddl().to_string(), "(not (holding ?h ?o))");
        assert!(!l.atom.is_ground() && a.is_ground());
    }

    #[test]
    fn literal_forms() {
        let a = Literal::parse("not holding(?h, ?o)").unwrap();
        assert_eq!(a, Literal::parse("(not (holding ?h ?o))").unwrap());
        assert_eq!(a, Literal::parse("!holding(?h,?o)").unwrap());
        assert_eq!(Literal::parse("handempty()").unwrap().atom.args.len(), 0);
        assert!(Literal::parse("holding ?h ?o").is_err());
        assert!(Literal::parse("(holding ?h (x))").is_err());
        assert!(Literal::parse("hold ing(?h)").is_err());
    }

    #[test]
    fn json_forms() {
        let a = Atom::binary("on", "cup_1", "table_2");
        let j = serde_json::to_string(&a).unwrap();
        assert_eq!(
            j,
            r#"{"subject":"cup_1","predicate":"on","object":"table_2"}"#
        );
        assert_eq!(serde_json::from_str::<Atom>(&j).unwrap(), a);
        let u = Atom::new("handempty", vec![]);
        let j = serde_json::to_string(&u).unwrap();
        assert_eq!(serde_json::from_str::<Atom>(&j).unwrap(), u);
        let e = serde_json::from_str::<Atom>(r#"{"subject": 1}"#).unwrap_err();
        assert!(e.to_string().contains("expected a relation"), "{e}");
    }
}
