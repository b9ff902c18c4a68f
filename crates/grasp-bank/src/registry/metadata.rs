//! A skill in the bank's metadata map, and back (what [`ClientSkills::skills`] reads).
//!
//! The layout is the wire's, read by clients in any language: each skill a map with
//! `name`, `instruction`, `parameters` (maps `name`, `type`), `preconditions` and
//! `effects` (maps `predicate`, `args`, `negated`, `pddl`), `backend` (the kind only:
//! options may hold URLs and keys), `limits` (`max_steps`, `max_seconds`),
//! `until` (`effects`, `policy`, `both`) and `action_dim`.

use grasp_domain::{Atom, Literal, TypedName};

use super::{BackendSpec, SkillSpec, Until};
use grasp_openpi::value::Value;

/// The skills a bank's metadata map lists under `skills`, read back (module docs);
/// none for a plain openpi server's. Their `backend` has the kind only.
pub fn skills_in(metadata: &Value) -> Vec<SkillSpec> {
    metadata
        .get("skills")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(SkillSpec::from_value).collect())
        .unwrap_or_default()
}

/// The bank's skills as a client of the wire sees them.
pub trait ClientSkills {
    /// The skills listed in the metadata the server sent on the last connect
    /// ([`skills_in`]; empty for a plain openpi server).
    fn skills(&self) -> Vec<SkillSpec>;
}

impl ClientSkills for grasp_openpi::Client {
    fn skills(&self) -> Vec<SkillSpec> {
        skills_in(self.metadata())
    }
}

impl SkillSpec {
    /// The skill as the bank's metadata lists it (module docs).
    pub fn to_value(&self) -> Value {
        let params = self
            .parameters
            .iter()
            .map(|p| {
                Value::map([
                    ("name", Value::from(p.name.as_str())),
                    ("type", Value::from(p.ty.as_str())),
                ])
            })
            .collect();
        let lits = |l: &[Literal]| Value::Array(l.iter().map(literal_to_value).collect());
        Value::map([
            ("name", Value::from(self.name.as_str())),
            ("instruction", Value::from(self.instruction.as_str())),
            ("parameters", Value::Array(params)),
            ("preconditions", lits(&self.preconditions)),
            ("effects", lits(&self.effects)),
            ("backend", Value::from(self.backend.kind.as_str())),
            (
                "limits",
                Value::map([
                    ("max_steps", Value::from(self.limits.max_steps)),
                    ("max_seconds", Value::Float(self.limits.max_seconds)),
                ]),
            ),
            ("until", Value::from(self.until.as_str())),
            ("action_dim", Value::Int(self.action_dim as i64)),
        ])
    }

    /// Reads a skill back from metadata written by [`SkillSpec::to_value`] (missing
    /// optional parts take defaults; a literal may also be given as text, see
    /// [`Literal::parse`]). `None` when it has no name or instruction.
    pub fn from_value(v: &Value) -> Option<SkillSpec> {
        let mut s = SkillSpec::new(v.get("name")?.as_str()?, v.get("instruction")?.as_str()?);
        let lits = |key: &str| -> Vec<Literal> {
            v.get(key)
                .and_then(Value::as_array)
                .map(|a| a.iter().filter_map(literal_from_value).collect())
                .unwrap_or_default()
        };
        s.parameters = v
            .get("parameters")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|p| {
                        Some(TypedName::new(
                            p.get("name")?.as_str()?,
                            p.get("type")?.as_str()?,
                        ))
                    })
                    .collect()
            })
            .unwrap_or_default();
        s.preconditions = lits("preconditions");
        s.effects = lits("effects");
        if let Some(k) = v.get("backend").and_then(Value::as_str) {
            s.backend = BackendSpec::kind(k);
        }
        if let Some(l) = v.get("limits") {
            if let Some(n) = l.get("max_steps").and_then(Value::as_i64) {
                s.limits.max_steps = u32::try_from(n).unwrap_or(u32::MAX);
            }
            if let Some(x) = l.get("max_seconds").and_then(Value::as_f64) {
                s.limits.max_seconds = x;
            }
        }
        if let Some(u) = v
            .get("until")
            .and_then(Value::as_str)
            .and_then(Until::parse)
        {
            s.until = u;
        }
        if let Some(d) = v.get("action_dim").and_then(Value::as_i64) {
            s.action_dim = usize::try_from(d).unwrap_or(0);
        }
        Some(s)
    }
}

/// `{predicate, args, negated, pddl}`.
fn literal_to_value(l: &Literal) -> Value {
    Value::map([
        ("predicate", Value::from(l.atom.predicate.as_str())),
        (
            "args",
            Value::Array(
                l.atom
                    .args
                    .iter()
                    .map(|a| Value::from(a.as_str()))
                    .collect(),
            ),
        ),
        ("negated", Value::Bool(!l.positive)),
        ("pddl", Value::Str(l.pddl().to_string())),
    ])
}

/// A literal map as [`literal_to_value`] writes it (`negated` defaults to false), or
/// a literal's text.
fn literal_from_value(v: &Value) -> Option<Literal> {
    if let Some(s) = v.as_str() {
        return Literal::parse(s).ok();
    }
    let atom = Atom::new(
        v.get("predicate")?.as_str()?,
        v.get("args")?
            .as_array()?
            .iter()
            .map(|a| a.as_str().map(str::to_owned))
            .collect::<Option<_>>()?,
    );
    Some(Literal {
        positive: !v.get("negated").and_then(Value::as_bool).unwrap_or(false),
        atom,
    })
}
