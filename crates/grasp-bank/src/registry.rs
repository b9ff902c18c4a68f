//! The skill registry: which skills the bank serves, what each means symbolically, and
//! which backend runs it.
//!
//! A skill (paper III-D) is a policy described in natural language ("Pick up the knife
//! from the table") that the orchestrator maps to an action of the learned PDDL domain
//! "using the predicate and object involved". So each skill also carries a symbolic
//! signature in that domain's terms: typed parameters, preconditions and effects. The
//! orchestrator checks preconditions on the live scene graph before the call and
//! watches for the effects during it.
//!
//! The registry is a TOML file (see `data/dinner_skills.toml`):
//!
//! ```toml
//! [defaults]              # optional; every skill inherits these
//! max_steps = 300         # calls (action chunks) per run of a skill
//! max_seconds = 60.0      # wall time per run (the paper's limit)
//! action_dim = 6          # width of the action chunk (SO-101: 6 joints)
//!
//! [[skill]]
//! name = "place_right"
//! instruction = "Place the object to the right of the plate"
//! parameters = ["?h - hand", "?o - movable", "?p - plate"]
//! preconditions = ["holding(?h, ?o)"]
//! effects = ["right_of(?o, ?p)", "not holding(?h, ?o)"]
//! backend = { kind = "openpi", url = "ws://127.0.0.1:8001" }
//! limits = { max_seconds = 60 }
//! ```
//!
//! Parameters are a PDDL typed list (`"?a ?b - type"`; a variable without a type is an
//! `object`). Literals are written `pred(?x, ?y)` or in PDDL form `(pred ?x ?y)`,
//! negated with `not pred(..)`, `!pred(..)` or `(not (pred ..))`; an argument starting
//! with `?` must be a declared parameter, others are constants. `backend` is a table
//! with a `kind` (or just the kind as a string); its other keys belong to the backend
//! and are checked by the backend's factory. Unknown keys are errors, so a typo such
//! as `max_step` cannot silently fall back to a default.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::value::Value;

/// Why a registry is invalid. Field errors name the skill and the field.
#[derive(Debug, thiserror::Error)]
pub enum RegistryError {
    /// The file could not be read.
    #[error("cannot read skill registry {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not TOML.
    #[error("skill registry is not valid TOML: {0}")]
    Toml(#[from] toml::de::Error),
    /// A field of one skill is missing or wrong.
    #[error("skill {}: {field}: {message}", quote_skill(skill))]
    Field {
        /// The skill's name, or `#N` (1-based position) when it has none.
        skill: String,
        /// The field, e.g. `limits.max_seconds` or `effects[1]`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A top-level field (outside `[[skill]]`) is wrong.
    #[error("skill registry: {field}: {message}")]
    Top {
        /// The field, e.g. `defaults.max_steps`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// Two skills share a name.
    #[error("skill {name:?} is defined twice")]
    Duplicate {
        /// The name.
        name: String,
    },
    /// No `[[skill]]` entry.
    #[error("the skill registry defines no skill")]
    Empty,
}

/// `"name"` quoted, `#N` as is.
fn quote_skill(s: &str) -> String {
    if s.starts_with('#') {
        s.to_owned()
    } else {
        format!("{s:?}")
    }
}

/// A typed parameter of a skill: `?o - knife`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Param {
    /// The variable, with its `?`.
    pub name: String,
    /// Its type in the learned domain (`object` when none is given).
    pub ty: String,
}

/// One literal of a precondition or effect: `holding(?h, ?o)` or its negation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Literal {
    /// The predicate, as named in the learned domain (`holding`, `right_of`).
    pub predicate: String,
    /// Variables (`?h`) or constants.
    pub args: Vec<String>,
    /// `not ...`
    pub negated: bool,
}

impl Literal {
    /// Parses `pred(?a, ?b)`, `not pred(..)`, `!pred(..)`, `(pred ?a ?b)` or
    /// `(not (pred ?a ?b))`.
    pub fn parse(s: &str) -> Result<Literal, String> {
        let s = s.trim();
        if s.starts_with('(') {
            return parse_pddl_literal(s);
        }
        let (negated, rest) = if let Some(r) = s.strip_prefix('!') {
            (true, r.trim_start())
        } else if let Some(r) = s.strip_prefix("not ") {
            (true, r.trim_start())
        } else {
            (false, s)
        };
        let open = rest
            .find('(')
            .ok_or_else(|| format!("{s:?} is not a literal like pred(?x, ?y)"))?;
        let inner = rest[open + 1..]
            .strip_suffix(')')
            .ok_or_else(|| format!("{s:?} lacks its closing parenthesis"))?;
        let predicate = rest[..open].trim().to_owned();
        let args = if inner.trim().is_empty() {
            Vec::new()
        } else {
            inner.split(',').map(|a| a.trim().to_owned()).collect()
        };
        Literal::checked(predicate, args, negated, s)
    }

    fn checked(
        predicate: String,
        args: Vec<String>,
        negated: bool,
        src: &str,
    ) -> Result<Literal, String> {
        if !is_symbol(&predicate) {
            return Err(format!(
                "{src:?}: predicate {predicate:?} is not a PDDL name"
            ));
        }
        for a in &args {
            let bare = a.strip_prefix('?').unwrap_or(a);
            if !is_symbol(bare) {
                return Err(format!("{src:?}: argument {a:?} is not a PDDL name"));
            }
        }
        Ok(Literal {
            predicate,
            args,
            negated,
        })
    }

    /// PDDL form: `(holding ?h ?o)`, `(not (holding ?h ?o))`.
    pub fn to_pddl(&self) -> String {
        let mut atom = format!("({}", self.predicate);
        for a in &self.args {
            atom.push(' ');
            atom.push_str(a);
        }
        atom.push(')');
        if self.negated {
            format!("(not {atom})")
        } else {
            atom
        }
    }

    fn to_value(&self) -> Value {
        Value::map([
            ("predicate", Value::from(self.predicate.as_str())),
            (
                "args",
                Value::Array(self.args.iter().map(|a| Value::from(a.as_str())).collect()),
            ),
            ("negated", Value::Bool(self.negated)),
            ("pddl", Value::Str(self.to_pddl())),
        ])
    }

    fn from_value(v: &Value) -> Option<Literal> {
        if let Some(s) = v.as_str() {
            return Literal::parse(s).ok();
        }
        Some(Literal {
            predicate: v.get("predicate")?.as_str()?.to_owned(),
            args: v
                .get("args")?
                .as_array()?
                .iter()
                .map(|a| a.as_str().map(str::to_owned))
                .collect::<Option<_>>()?,
            negated: v.get("negated").and_then(Value::as_bool).unwrap_or(false),
        })
    }
}

impl fmt::Display for Literal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.negated {
            f.write_str("not ")?;
        }
        write!(f, "{}({})", self.predicate, self.args.join(", "))
    }
}

fn parse_pddl_literal(s: &str) -> Result<Literal, String> {
    let toks: Vec<String> = s
        .replace('(', " ( ")
        .replace(')', " ) ")
        .split_whitespace()
        .map(str::to_owned)
        .collect();
    let bad = || format!("{s:?} is not a PDDL literal like (pred ?x ?y)");
    let t: Vec<&str> = toks.iter().map(String::as_str).collect();
    let (negated, atom) = match t.as_slice() {
        ["(", "not", "(", rest @ .., ")", ")"] => (true, rest),
        ["(", rest @ .., ")"] => (false, rest),
        _ => return Err(bad()),
    };
    let (pred, args) = atom.split_first().ok_or_else(bad)?;
    if args.iter().any(|a| *a == "(" || *a == ")") {
        return Err(bad());
    }
    Literal::checked(
        (*pred).to_owned(),
        args.iter().map(|a| (*a).to_owned()).collect(),
        negated,
        s,
    )
}

fn is_symbol(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic())
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
}

/// Limits of one run of a skill, enforced by the bank (not the backend): a run ends
/// with `done` after `max_steps` calls or `max_seconds` after its first call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Calls (action chunks) per run.
    pub max_steps: u32,
    /// Wall-clock seconds per run. The paper gave each policy 60 s.
    pub max_seconds: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_steps: 300,
            max_seconds: 60.0,
        }
    }
}

/// Which backend runs a skill: a kind (`openpi`, `scripted`, `sim`, ...) and the
/// kind's own options, checked by the factory registered for the kind
/// (see [`crate::BankBuilder::factory`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BackendSpec {
    /// The kind.
    pub kind: String,
    /// The remaining keys of the `backend` table.
    pub options: toml::Table,
}

impl BackendSpec {
    /// A spec of this kind without options.
    pub fn kind(kind: &str) -> BackendSpec {
        BackendSpec {
            kind: kind.to_owned(),
            options: toml::Table::new(),
        }
    }

    /// Adds one option.
    pub fn with(mut self, key: &str, value: impl Into<toml::Value>) -> BackendSpec {
        self.options.insert(key.to_owned(), value.into());
        self
    }
}

/// One skill of the bank.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillSpec {
    /// Unique name, e.g. `pick_knife` (the orchestrator's handle; the `skill` key).
    pub name: String,
    /// The natural-language instruction, sent as `prompt` to VLA backends.
    pub instruction: String,
    /// Typed parameters in the learned domain's terms.
    pub parameters: Vec<Param>,
    /// What must hold before the call.
    pub preconditions: Vec<Literal>,
    /// What the call brings about.
    pub effects: Vec<Literal>,
    /// Who runs it.
    pub backend: BackendSpec,
    /// Per-run limits.
    pub limits: Limits,
    /// Width of an action chunk, used for the empty chunk of a reply that ends a run
    /// without calling the backend.
    pub action_dim: usize,
}

impl SkillSpec {
    /// A skill without signature, default limits and a `scripted` backend; fill in
    /// the rest with the public fields.
    pub fn new(name: &str, instruction: &str) -> SkillSpec {
        SkillSpec {
            name: name.to_owned(),
            instruction: instruction.to_owned(),
            parameters: Vec::new(),
            preconditions: Vec::new(),
            effects: Vec::new(),
            backend: BackendSpec::kind("scripted"),
            limits: Limits::default(),
            action_dim: 6,
        }
    }

    /// Checks the invariants the TOML reader checks (for specs built in code).
    pub fn validate(&self) -> Result<(), RegistryError> {
        let err = |field: &str, message: String| RegistryError::Field {
            skill: self.name.clone(),
            field: field.to_owned(),
            message,
        };
        if !is_symbol(&self.name) {
            return Err(err(
                "name",
                format!(
                    "{:?} must start with a letter and use only letters, digits, _ and -",
                    self.name
                ),
            ));
        }
        if self.instruction.trim().is_empty() {
            return Err(err("instruction", "must not be empty".into()));
        }
        for (i, p) in self.parameters.iter().enumerate() {
            let ok = p.name.strip_prefix('?').is_some_and(is_symbol) && is_symbol(&p.ty);
            if !ok {
                return Err(err(
                    &format!("parameters[{i}]"),
                    format!("bad parameter {} - {}", p.name, p.ty),
                ));
            }
            if self.parameters[..i].iter().any(|q| q.name == p.name) {
                return Err(err(
                    &format!("parameters[{i}]"),
                    format!("{} is declared twice", p.name),
                ));
            }
        }
        for (field, lits) in [
            ("preconditions", &self.preconditions),
            ("effects", &self.effects),
        ] {
            for (i, l) in lits.iter().enumerate() {
                for a in &l.args {
                    if a.starts_with('?') && !self.parameters.iter().any(|p| &p.name == a) {
                        return Err(err(
                            &format!("{field}[{i}]"),
                            format!("{l}: {a} is not a parameter of the skill"),
                        ));
                    }
                }
            }
        }
        if self.limits.max_steps == 0 {
            return Err(err("limits.max_steps", "must be at least 1".into()));
        }
        if !(self.limits.max_seconds.is_finite() && self.limits.max_seconds > 0.0) {
            return Err(err(
                "limits.max_seconds",
                format!("must be a positive number, got {}", self.limits.max_seconds),
            ));
        }
        if self.action_dim == 0 {
            return Err(err("action_dim", "must be at least 1".into()));
        }
        if !is_symbol(&self.backend.kind) {
            return Err(err(
                "backend.kind",
                format!("{:?} is not a backend kind", self.backend.kind),
            ));
        }
        Ok(())
    }

    /// The skill as the bank's metadata lists it (no backend options: they may hold
    /// URLs and keys).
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
        let lits = |l: &[Literal]| Value::Array(l.iter().map(Literal::to_value).collect());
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
            ("action_dim", Value::Int(self.action_dim as i64)),
        ])
    }

    /// Reads a skill back from metadata written by [`SkillSpec::to_value`] (missing
    /// optional parts take defaults). `None` when it has no name or instruction.
    pub fn from_value(v: &Value) -> Option<SkillSpec> {
        let mut s = SkillSpec::new(v.get("name")?.as_str()?, v.get("instruction")?.as_str()?);
        let lits = |key: &str| -> Vec<Literal> {
            v.get(key)
                .and_then(Value::as_array)
                .map(|a| a.iter().filter_map(Literal::from_value).collect())
                .unwrap_or_default()
        };
        s.parameters = v
            .get("parameters")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|p| {
                        Some(Param {
                            name: p.get("name")?.as_str()?.to_owned(),
                            ty: p.get("type")?.as_str()?.to_owned(),
                        })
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
        if let Some(d) = v.get("action_dim").and_then(Value::as_i64) {
            s.action_dim = usize::try_from(d).unwrap_or(0);
        }
        Some(s)
    }
}

/// A validated list of skills with unique names.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Registry {
    skills: Vec<SkillSpec>,
}

const SKILL_KEYS: &[&str] = &[
    "name",
    "instruction",
    "parameters",
    "preconditions",
    "effects",
    "backend",
    "limits",
    "action_dim",
];

impl Registry {
    /// A registry of skills built in code; validates each and the name uniqueness.
    pub fn new(skills: Vec<SkillSpec>) -> Result<Registry, RegistryError> {
        for (i, s) in skills.iter().enumerate() {
            s.validate()?;
            if skills[..i].iter().any(|t| t.name == s.name) {
                return Err(RegistryError::Duplicate {
                    name: s.name.clone(),
                });
            }
        }
        Ok(Registry { skills })
    }

    /// Reads a registry file.
    pub fn load(path: &Path) -> Result<Registry, RegistryError> {
        let text = std::fs::read_to_string(path).map_err(|source| RegistryError::Io {
            path: path.to_owned(),
            source,
        })?;
        Registry::from_toml_str(&text)
    }

    /// Parses registry TOML (format in the module docs).
    pub fn from_toml_str(text: &str) -> Result<Registry, RegistryError> {
        let root: toml::Table = text.parse()?;
        let mut defaults = SkillSpec::new("defaults", "-");
        for (k, v) in &root {
            match k.as_str() {
                "skill" | "defaults" => {}
                _ => {
                    return Err(RegistryError::Top {
                        field: k.clone(),
                        message: "unknown field (expected `defaults` or `[[skill]]`)".into(),
                    })
                }
            }
            if k == "defaults" {
                let t = v.as_table().ok_or_else(|| RegistryError::Top {
                    field: "defaults".into(),
                    message: "must be a table".into(),
                })?;
                for (dk, dv) in t {
                    let field = format!("defaults.{dk}");
                    let r = match dk.as_str() {
                        "max_steps" | "max_seconds" => read_limit(&mut defaults.limits, dk, dv),
                        "action_dim" => read_usize(dv).map(|d| defaults.action_dim = d),
                        _ => Err(
                            "unknown field (expected max_steps, max_seconds, action_dim)".into(),
                        ),
                    };
                    r.map_err(|message| RegistryError::Top { field, message })?;
                }
            }
        }
        let entries = match root.get("skill") {
            None => return Err(RegistryError::Empty),
            Some(toml::Value::Array(a)) => a,
            Some(_) => {
                return Err(RegistryError::Top {
                    field: "skill".into(),
                    message: "must be an array of tables ([[skill]])".into(),
                })
            }
        };
        let mut skills = Vec::with_capacity(entries.len());
        for (i, e) in entries.iter().enumerate() {
            let skill = read_skill(i, e, &defaults)?;
            skill.validate()?;
            if skills.iter().any(|s: &SkillSpec| s.name == skill.name) {
                return Err(RegistryError::Duplicate { name: skill.name });
            }
            skills.push(skill);
        }
        if skills.is_empty() {
            return Err(RegistryError::Empty);
        }
        Ok(Registry { skills })
    }

    /// The skills, in file order.
    pub fn skills(&self) -> &[SkillSpec] {
        &self.skills
    }

    /// A skill by name.
    pub fn get(&self, name: &str) -> Option<&SkillSpec> {
        self.skills.iter().find(|s| s.name == name)
    }

    /// Takes the skills.
    pub fn into_skills(self) -> Vec<SkillSpec> {
        self.skills
    }
}

fn read_skill(i: usize, e: &toml::Value, defaults: &SkillSpec) -> Result<SkillSpec, RegistryError> {
    let t = e.as_table().ok_or_else(|| RegistryError::Field {
        skill: format!("#{}", i + 1),
        field: "skill".into(),
        message: "must be a table".into(),
    })?;
    let label = t
        .get("name")
        .and_then(toml::Value::as_str)
        .map_or_else(|| format!("#{}", i + 1), str::to_owned);
    let err = |field: &str, message: String| RegistryError::Field {
        skill: label.clone(),
        field: field.to_owned(),
        message,
    };
    for k in t.keys() {
        if !SKILL_KEYS.contains(&k.as_str()) {
            return Err(err(
                k,
                format!("unknown field (expected one of {})", SKILL_KEYS.join(", ")),
            ));
        }
    }
    let req_str = |key: &str| -> Result<String, RegistryError> {
        match t.get(key) {
            None => Err(err(key, "missing".into())),
            Some(toml::Value::String(s)) => Ok(s.clone()),
            Some(v) => Err(err(key, format!("must be a string, got {}", v.type_str()))),
        }
    };
    let mut s = SkillSpec::new(&req_str("name")?, &req_str("instruction")?);
    s.limits = defaults.limits;
    s.action_dim = defaults.action_dim;
    s.backend = match t.get("backend") {
        None => {
            return Err(err(
                "backend",
                "missing (e.g. backend = { kind = \"openpi\", url = \"ws://...\" })".into(),
            ))
        }
        Some(toml::Value::String(k)) => BackendSpec::kind(k),
        Some(toml::Value::Table(bt)) => {
            let mut options = bt.clone();
            let kind = match options.remove("kind") {
                Some(toml::Value::String(k)) => k,
                Some(v) => {
                    return Err(err(
                        "backend.kind",
                        format!("must be a string, got {}", v.type_str()),
                    ))
                }
                None => return Err(err("backend.kind", "missing".into())),
            };
            BackendSpec { kind, options }
        }
        Some(v) => {
            return Err(err(
                "backend",
                format!("must be a table or a string, got {}", v.type_str()),
            ))
        }
    };
    let strings = |key: &str| -> Result<Vec<String>, RegistryError> {
        match t.get(key) {
            None => Ok(Vec::new()),
            Some(toml::Value::Array(a)) => a
                .iter()
                .enumerate()
                .map(|(j, v)| {
                    v.as_str().map(str::to_owned).ok_or_else(|| {
                        err(
                            &format!("{key}[{j}]"),
                            format!("must be a string, got {}", v.type_str()),
                        )
                    })
                })
                .collect(),
            Some(toml::Value::String(one)) => Ok(vec![one.clone()]),
            Some(v) => Err(err(
                key,
                format!("must be an array of strings, got {}", v.type_str()),
            )),
        }
    };
    s.parameters = parse_params(&strings("parameters")?).map_err(|m| err("parameters", m))?;
    for (key, out) in [
        ("preconditions", &mut s.preconditions),
        ("effects", &mut s.effects),
    ] {
        for (j, lit) in strings(key)?.iter().enumerate() {
            out.push(Literal::parse(lit).map_err(|m| err(&format!("{key}[{j}]"), m))?);
        }
    }
    match t.get("limits") {
        None => {}
        Some(toml::Value::Table(lt)) => {
            for (lk, lv) in lt {
                read_limit(&mut s.limits, lk, lv).map_err(|m| err(&format!("limits.{lk}"), m))?;
            }
        }
        Some(v) => {
            return Err(err(
                "limits",
                format!("must be a table, got {}", v.type_str()),
            ))
        }
    }
    if let Some(v) = t.get("action_dim") {
        s.action_dim = read_usize(v).map_err(|m| err("action_dim", m))?;
    }
    Ok(s)
}

fn read_limit(l: &mut Limits, key: &str, v: &toml::Value) -> Result<(), String> {
    match key {
        "max_steps" => {
            let n = read_usize(v)?;
            l.max_steps = u32::try_from(n).map_err(|_| format!("{n} is too large"))?;
        }
        "max_seconds" => {
            let x = match v {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                other => return Err(format!("must be a number, got {}", other.type_str())),
            };
            if !(x.is_finite() && x > 0.0) {
                return Err(format!("must be a positive number, got {x}"));
            }
            l.max_seconds = x;
        }
        _ => return Err("unknown field (expected max_steps or max_seconds)".into()),
    }
    Ok(())
}

fn read_usize(v: &toml::Value) -> Result<usize, String> {
    match v {
        toml::Value::Integer(i) if *i >= 1 => {
            usize::try_from(*i).map_err(|_| format!("{i} is too large"))
        }
        toml::Value::Integer(i) => Err(format!("must be at least 1, got {i}")),
        other => Err(format!("must be an integer, got {}", other.type_str())),
    }
}

/// Parses a PDDL typed list spread over strings: `["?h - hand", "?a ?b - cup", "?x"]`.
fn parse_params(items: &[String]) -> Result<Vec<Param>, String> {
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
                out.extend(pending.drain(..).map(|name| Param {
                    name,
                    ty: ty.to_owned(),
                }));
            } else if tok.starts_with('?') {
                pending.push(tok.to_owned());
            } else {
                return Err(format!(
                    "{item:?}: {tok:?} is neither a ?variable nor `- type`"
                ));
            }
        }
        // A variable without a type at the end of its string is an `object`.
        out.extend(pending.drain(..).map(|name| Param {
            name,
            ty: "object".into(),
        }));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DINNER: &str = include_str!("../data/dinner_skills.toml");

    #[test]
    fn parses_the_dinner_registry() {
        let r = Registry::from_toml_str(DINNER).unwrap();
        let names: Vec<&str> = r.skills().iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "pick_knife",
                "pick_fork",
                "pick_spoon",
                "place_left",
                "place_right",
                "place_inside"
            ]
        );
        let pick = r.get("pick_knife").unwrap();
        assert_eq!(pick.instruction, "Pick up the knife from the table");
        assert_eq!(
            pick.parameters,
            vec![
                Param {
                    name: "?h".into(),
                    ty: "hand".into()
                },
                Param {
                    name: "?o".into(),
                    ty: "knife".into()
                }
            ]
        );
        assert_eq!(pick.effects[0].to_string(), "holding(?h, ?o)");
        assert_eq!(pick.limits.max_seconds, 60.0);
        let place = r.get("place_right").unwrap();
        assert_eq!(place.preconditions[0].to_pddl(), "(holding ?h ?o)");
        assert_eq!(place.effects[1].to_pddl(), "(not (holding ?h ?o))");
        assert_eq!(place.backend.kind, "openpi");
        assert!(place.backend.options.get("url").is_some());
        // Round trip through metadata.
        let back = SkillSpec::from_value(&place.to_value()).unwrap();
        assert_eq!(back.effects, place.effects);
        assert_eq!(back.parameters, place.parameters);
        assert_eq!(back.limits, place.limits);
    }

    #[test]
    fn literal_forms() {
        let a = Literal::parse("not holding(?h, ?o)").unwrap();
        assert_eq!(a, Literal::parse("(not (holding ?h ?o))").unwrap());
        assert_eq!(a, Literal::parse("!holding(?h,?o)").unwrap());
        assert_eq!(Literal::parse("handempty()").unwrap().args.len(), 0);
        assert!(Literal::parse("holding ?h ?o").is_err());
        assert!(Literal::parse("(holding ?h (x))").is_err());
        assert!(Literal::parse("hold ing(?h)").is_err());
    }

    fn err_of(toml_text: &str) -> String {
        Registry::from_toml_str(toml_text).unwrap_err().to_string()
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
