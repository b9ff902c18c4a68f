//! Reading the registry's TOML (layout in the [module docs](super)).
//!
//! Two passes: the text is parsed as TOML first (a syntax error is
//! [`RegistryError::Toml`]), then each part is deserialized into the private `Raw*`
//! structs below with serde, tracking the path of the value that failed
//! (`serde_path_to_error`), so that an error names the skill and the field:
//! `skill "pick_knife": limits.max_step: unknown field ...`. Skills are deserialized
//! one at a time because the skill's name labels errors in its other fields.
//! `deny_unknown_fields` everywhere except in `backend`, whose keys belong to the
//! backend, so a typo such as `max_step` cannot silently fall back to a default.

use std::fmt;
use std::marker::PhantomData;

use grasp_domain::{Literal, TypedName, OBJECT};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use super::validate::{too_long, too_wide};
use super::{BackendSpec, Limits, Registry, RegistryError, SkillSpec, Until};
use crate::bounds::{number_text, MAX_ACTION_DIM, MAX_SECONDS};

/// The whole file. Skills stay TOML until their name is known.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegistry {
    #[serde(default)]
    defaults: RawDefaults,
    skill: Option<Vec<toml::Value>>,
}

/// `[defaults]`.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, expecting = "a table")]
struct RawDefaults {
    #[serde(default, deserialize_with = "at_least_one")]
    max_steps: Option<u32>,
    #[serde(default, deserialize_with = "positive")]
    max_seconds: Option<f64>,
    #[serde(default, deserialize_with = "action_width")]
    action_dim: Option<usize>,
    #[serde(default, deserialize_with = "until")]
    until: Option<Until>,
}

/// A skill's `limits`.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, expecting = "a table")]
struct RawLimits {
    #[serde(default, deserialize_with = "at_least_one")]
    max_steps: Option<u32>,
    #[serde(default, deserialize_with = "positive")]
    max_seconds: Option<f64>,
}

/// One `[[skill]]`.
///
/// `name`, `instruction` and `backend` are `Option`s checked by hand in
/// [`RawSkill::into_spec`] rather than left to serde's `missing field` error: that
/// error carries no path (it belongs to the table, not to the field), and the
/// message for a missing `backend` shows how to write one.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table ([[skill]])")]
struct RawSkill {
    name: Option<String>,
    instruction: Option<String>,
    #[serde(default, deserialize_with = "typed_list")]
    parameters: Vec<TypedName>,
    #[serde(default, deserialize_with = "literals")]
    preconditions: Vec<Literal>,
    #[serde(default, deserialize_with = "literals")]
    effects: Vec<Literal>,
    #[serde(default, deserialize_with = "backend")]
    backend: Option<BackendSpec>,
    #[serde(default)]
    limits: RawLimits,
    #[serde(default, deserialize_with = "action_width")]
    action_dim: Option<usize>,
    #[serde(default, deserialize_with = "until")]
    until: Option<Until>,
}

type PathError = serde_path_to_error::Error<toml::de::Error>;

/// The failing value's path (`limits.max_steps`, `effects[1]`; `None` for the value
/// itself) and serde's message.
fn split(e: PathError) -> (Option<String>, String) {
    let path = e.path().iter().next().map(|_| e.path().to_string());
    (path, e.inner().message().to_owned())
}

impl Registry {
    /// Parses registry TOML (format in the [module docs](super)).
    ///
    /// # Errors
    ///
    /// [`RegistryError::Toml`] when `text` is not TOML; [`RegistryError::Top`] for a malformed
    /// top-level table; [`RegistryError::Empty`] without skills; [`RegistryError::Field`] naming the
    /// skill and field that is missing or invalid (see [`SkillSpec::validate`]);
    /// [`RegistryError::Duplicate`] or [`RegistryError::DuplicateInstruction`] when two skills share
    /// a name or an instruction.
    pub fn from_toml_str(text: &str) -> Result<Registry, RegistryError> {
        let root: toml::Table = text.parse()?;
        let raw: RawRegistry =
            serde_path_to_error::deserialize(toml::Value::Table(root)).map_err(|e| {
                let (field, message) = split(e);
                RegistryError::Top {
                    field: field.unwrap_or_else(|| "(top level)".into()),
                    message,
                }
            })?;
        let entries = raw.skill.ok_or(RegistryError::Empty)?;
        let mut skills: Vec<SkillSpec> = Vec::with_capacity(entries.len());
        for (i, entry) in entries.into_iter().enumerate() {
            let label = entry
                .get("name")
                .and_then(toml::Value::as_str)
                .map_or_else(|| format!("#{}", i + 1), str::to_owned);
            let skill: RawSkill = serde_path_to_error::deserialize(entry).map_err(|e| {
                let (field, message) = split(e);
                RegistryError::Field {
                    skill: label.clone(),
                    field: field.unwrap_or_else(|| "skill".into()),
                    message,
                }
            })?;
            let skill = skill.into_spec(&label, &raw.defaults)?;
            skill.validate()?;
            skill.check_distinct(&skills)?;
            skills.push(skill);
        }
        if skills.is_empty() {
            return Err(RegistryError::Empty);
        }
        Ok(Registry { skills })
    }
}

impl RawSkill {
    /// The spec, with the defaults filled in; errors for the missing required fields.
    fn into_spec(self, label: &str, defaults: &RawDefaults) -> Result<SkillSpec, RegistryError> {
        let missing = |field: &str, hint: &str| RegistryError::Field {
            skill: label.to_owned(),
            field: field.to_owned(),
            message: format!("missing{hint}"),
        };
        let name = self.name.ok_or_else(|| missing("name", ""))?;
        let instruction = self.instruction.ok_or_else(|| missing("instruction", ""))?;
        let backend = self.backend.ok_or_else(|| {
            missing(
                "backend",
                " (e.g. backend = { kind = \"openpi\", url = \"ws://...\" })",
            )
        })?;
        let mut limits = Limits::default();
        for l in [
            (defaults.max_steps, defaults.max_seconds),
            (self.limits.max_steps, self.limits.max_seconds),
        ] {
            limits.max_steps = l.0.unwrap_or(limits.max_steps);
            limits.max_seconds = l.1.unwrap_or(limits.max_seconds);
        }
        let mut s = SkillSpec::new(&name, &instruction);
        s.parameters = self.parameters;
        s.preconditions = self.preconditions;
        s.effects = self.effects;
        s.backend = backend;
        s.limits = limits;
        s.action_dim = self
            .action_dim
            .or(defaults.action_dim)
            .unwrap_or(s.action_dim);
        s.until = self.until.or(defaults.until).unwrap_or_default();
        Ok(s)
    }
}

/// `until`: `"effects"`, `"policy"` or `"both"`.
fn until<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Until>, D::Error> {
    let word = String::deserialize(d)?;
    Until::parse(&word).map(Some).ok_or_else(|| {
        de::Error::custom(format!(
            "must be \"effects\", \"policy\" or \"both\", got {word:?}"
        ))
    })
}

/// An integer of at least 1 (counts and widths).
fn at_least_one<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: TryFrom<i64>,
{
    let n = match toml::Value::deserialize(d)? {
        toml::Value::Integer(n) => n,
        v => return Err(type_error("an integer", &v)),
    };
    if n < 1 {
        return Err(de::Error::custom(format!("must be at least 1, got {n}")));
    }
    T::try_from(n)
        .map(Some)
        .map_err(|_| de::Error::custom(format!("{n} is too large")))
}

/// `action_dim`: from 1 to [`MAX_ACTION_DIM`].
fn action_width<'de, D: Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
    let n: Option<u64> = at_least_one(d)?;
    match n {
        Some(n) if n > MAX_ACTION_DIM as u64 => Err(de::Error::custom(too_wide(n))),
        n => Ok(n.map(|n| n as usize)),
    }
}

/// A finite number above 0 (an integer is fine too), at most [`MAX_SECONDS`].
fn positive<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let x = match toml::Value::deserialize(d)? {
        toml::Value::Float(x) => x,
        toml::Value::Integer(i) => i as f64,
        v => return Err(type_error("a number", &v)),
    };
    if !(x.is_finite() && x > 0.0) {
        Err(de::Error::custom(format!(
            "must be a positive number, got {}",
            number_text(x)
        )))
    } else if x > MAX_SECONDS {
        Err(de::Error::custom(too_long(x)))
    } else {
        Ok(Some(x))
    }
}

/// `must be an integer, got float`: TOML's type names, not serde's `i64`.
fn type_error<E: de::Error>(what: &str, got: &toml::Value) -> E {
    E::custom(format!("must be {what}, got {}", got.type_str()))
}

/// A string or an array of strings, each read as a `T`.
struct OneOrMany<T>(PhantomData<T>);

impl<'de, T: Deserialize<'de>> Visitor<'de> for OneOrMany<T> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an array of strings")
    }

    fn visit_str<E: de::Error>(self, s: &str) -> Result<Vec<T>, E> {
        T::deserialize(de::value::StrDeserializer::<E>::new(s)).map(|t| vec![t])
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0));
        while let Some(t) = seq.next_element()? {
            out.push(t);
        }
        Ok(out)
    }
}

fn one_or_many<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Vec<T>, D::Error> {
    d.deserialize_any(OneOrMany(PhantomData))
}

/// `parameters`: a PDDL typed list spread over strings.
fn typed_list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<TypedName>, D::Error> {
    let items: Vec<String> = one_or_many(d)?;
    parse_params(&items).map_err(de::Error::custom)
}

/// One literal's text, read with [`Literal::parse`].
struct Lit(Literal);

impl<'de> Deserialize<'de> for Lit {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Lit, D::Error> {
        let s = String::deserialize(d)?;
        Literal::parse(&s).map(Lit).map_err(de::Error::custom)
    }
}

/// `preconditions`, `effects`.
fn literals<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Literal>, D::Error> {
    Ok(one_or_many::<D, Lit>(d)?.into_iter().map(|l| l.0).collect())
}

/// `backend`: the kind as a string, or a table with a `kind` whose other keys are
/// the backend's options (checked later by the backend's factory, so they are kept
/// as TOML).
fn backend<'de, D: Deserializer<'de>>(d: D) -> Result<Option<BackendSpec>, D::Error> {
    struct Spec;
    impl<'de> Visitor<'de> for Spec {
        type Value = BackendSpec;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a table with a `kind` or the kind as a string")
        }

        fn visit_str<E: de::Error>(self, kind: &str) -> Result<BackendSpec, E> {
            Ok(BackendSpec::kind(kind))
        }

        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<BackendSpec, A::Error> {
            let (mut kind, mut options) = (None, toml::Table::new());
            while let Some(key) = map.next_key::<String>()? {
                if key == "kind" {
                    kind = Some(map.next_value::<String>()?);
                } else {
                    let v = map.next_value::<toml::Value>()?;
                    options.insert(key, v);
                }
            }
            let kind = kind.ok_or_else(|| de::Error::missing_field("kind"))?;
            Ok(BackendSpec { kind, options })
        }
    }
    d.deserialize_any(Spec).map(Some)
}

/// Parses a PDDL typed list spread over strings: `["?h - hand", "?a ?b - cup", "?x"]`.
fn parse_params(items: &[String]) -> Result<Vec<TypedName>, String> {
    let mut out = Vec::new();
    let mut pending: Vec<String> = Vec::new();
    for item in items {
        let mut toks = item.split_whitespace();
        while let Some(tok) = toks.next() {
            if tok == "-" {
                let ty = toks
                    .next()
                    .ok_or_else(|| format!("{item:?}: `-` without a type"))?;
                if pending.is_empty() {
                    return Err(format!("{item:?}: type {ty} without a variable"));
                }
                out.extend(pending.drain(..).map(|name| TypedName::new(name, ty)));
            } else if tok.starts_with('?') {
                pending.push(tok.to_owned());
            } else {
                return Err(format!(
                    "{item:?}: {tok:?} is neither a ?variable nor `- type`"
                ));
            }
        }
        // A variable without a type at the end of its string is an `object`.
        out.extend(pending.drain(..).map(|name| TypedName::new(name, OBJECT)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(toml_text: &str) -> String {
        Registry::from_toml_str(toml_text).unwrap_err().to_string()
    }

    #[test]
    fn until_comes_from_the_skill_else_the_defaults_else_both() {
        let skill = |name: &str, extra: &str| {
            format!("[[skill]]\nname = \"{name}\"\ninstruction = \"do {name}\"\nbackend = \"scripted\"\n{extra}")
        };
        let text = format!(
            "[defaults]\nuntil = \"effects\"\n{}{}",
            skill("a", ""),
            skill("b", "until = \"policy\"\n")
        );
        let r = Registry::from_toml_str(&text).unwrap();
        assert_eq!(r.get("a").unwrap().until, Until::Effects);
        assert_eq!(r.get("b").unwrap().until, Until::Policy);
        let r = Registry::from_toml_str(&skill("c", "")).unwrap();
        assert_eq!(r.get("c").unwrap().until, Until::Both);
        // The metadata a client reads carries it.
        let back = SkillSpec::from_value(&r.get("c").unwrap().to_value()).unwrap();
        assert_eq!(back.until, Until::Both);
        let spec = Registry::from_toml_str(&text)
            .unwrap()
            .into_skills()
            .remove(1);
        assert_eq!(
            SkillSpec::from_value(&spec.to_value()).unwrap().until,
            Until::Policy
        );
        assert_eq!(
            err_of(&skill("d", "until = \"done\"\n")),
            "skill \"d\": until: must be \"effects\", \"policy\" or \"both\", got \"done\""
        );
    }

    #[test]
    fn errors_name_skill_and_field() {
        let base = "[[skill]]\nname = \"pick_knife\"\ninstruction = \"Pick up the knife\"\nbackend = \"scripted\"\n";
        assert!(Registry::from_toml_str(base).is_ok());
        let e = err_of(&format!("{base}limits = {{ max_seconds = -1 }}\n"));
        assert_eq!(
            e,
            "skill \"pick_knife\": limits.max_seconds: must be a positive number, got -1"
        );
        let e = err_of(&format!("{base}limits = {{ max_step = 3 }}\n"));
        assert!(
            e.starts_with("skill \"pick_knife\": limits.max_step: unknown field"),
            "{e}"
        );
        let e = err_of(&format!("{base}effects = [\"holding(?h, ?o)\"]\n"));
        assert_eq!(
            e,
            "skill \"pick_knife\": effects[0]: holding(?h, ?o): ?h is not a parameter of the skill"
        );
        let e = err_of(&format!("{base}effects = [\"holding(?h\"]\n"));
        assert!(e.starts_with("skill \"pick_knife\": effects[0]:"), "{e}");
        let e = err_of(&format!("{base}parameters = [\"?h hand\"]\n"));
        assert!(e.starts_with("skill \"pick_knife\": parameters:"), "{e}");
        let e = err_of("[[skill]]\ninstruction = \"x\"\nbackend = \"scripted\"\n");
        assert_eq!(e, "skill #1: name: missing");
        let e = err_of("[[skill]]\nname = \"a\"\ninstruction = \"x\"\n");
        assert!(e.starts_with("skill \"a\": backend: missing"), "{e}");
        let e = err_of(&format!("{base}{base}"));
        assert_eq!(e, "skill \"pick_knife\" is defined twice");
        let e = err_of(&format!("{base}colour = 1\n"));
        assert!(
            e.starts_with("skill \"pick_knife\": colour: unknown field"),
            "{e}"
        );
        let e = err_of("[defaults]\nmax_steps = 0\n[[skill]]\nname = \"a\"\ninstruction = \"x\"\nbackend = \"s\"\n");
        assert_eq!(
            e,
            "skill registry: defaults.max_steps: must be at least 1, got 0"
        );
        assert_eq!(err_of(""), "the skill registry defines no skill");
        assert!(err_of("[[skill]\n").starts_with("skill registry is not valid TOML"));
        let e = err_of(&base.replace("pick_knife", "pick knife"));
        assert!(e.starts_with("skill \"pick knife\": name:"), "{e}");
    }

    #[test]
    fn typed_lists() {
        let p = parse_params(&["?a ?b - cup".into(), "?x".into()]).unwrap();
        assert_eq!(
            p.iter().map(|p| p.ty.as_str()).collect::<Vec<_>>(),
            ["cup", "cup", "object"]
        );
        assert!(parse_params(&["- cup".into()]).is_err());
    }
}
