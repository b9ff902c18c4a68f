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
//! until = "both"          # optional: "effects", "policy" or "both" (the default)
//! ```
//!
//! `until` says what ends a run of the skill besides its limits ([`Until`]): the
//! orchestrator watching its effects hold on the live scene graph (`effects`: for
//! VLA policies, which never say done), the policy saying done (`policy`), or
//! whichever comes first (`both`).
//!
//! Parameters are a PDDL typed list (`"?a ?b - type"`; a variable without a type is an
//! `object`). Literals are written `pred(?x, ?y)` or in PDDL form `(pred ?x ?y)`,
//! negated with `not pred(..)`, `!pred(..)` or `(not (pred ..))` (read by
//! [`Literal::parse`]); an argument starting with `?` must be a declared parameter,
//! others are constants. `backend` is a table
//! with a `kind` (or just the kind as a string); its other keys belong to the backend
//! and are checked by the backend's factory. Unknown keys are errors, so a typo such
//! as `max_step` cannot silently fall back to a default.
//!
//! A signature is written in the symbolic layer's own types, [`TypedName`] and
//! [`Literal`] of `grasp-domain`, so the orchestrator compares a skill's effects with
//! the planner's atoms without conversion.
//!
//! Parts: the types here; [`RegistryError`] (`error.rs`); the TOML reader
//! ([`Registry::from_toml_str`], `read.rs`); the invariants
//! ([`SkillSpec::validate`], `validate.rs`); the metadata form
//! ([`SkillSpec::to_value`], `metadata.rs`).

mod error;
mod metadata;
mod read;
mod validate;

use std::path::Path;

use grasp_domain::{Literal, TypedName};

pub use error::RegistryError;
pub use metadata::{skills_in, ClientSkills};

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

/// What ends a run of a skill besides its limits (the registry's `until`). The
/// orchestrator watches the skill's effects on the live continuous scene graph after
/// every action chunk; a run also ends when the robot stops changing the scene
/// (stalled) and at its time limit, whatever this says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Until {
    /// When its effects hold on the live graph (refined over theta frames); a `done`
    /// of the policy is ignored. For policies that never say done (SmolVLA, pi0, ACT).
    Effects,
    /// When the policy says done; the effects are checked afterwards (the paper's
    /// orchestrator).
    Policy,
    /// Whichever comes first.
    #[default]
    Both,
}

impl Until {
    /// The registry's word for it (`effects`, `policy`, `both`).
    pub fn as_str(self) -> &'static str {
        match self {
            Until::Effects => "effects",
            Until::Policy => "policy",
            Until::Both => "both",
        }
    }

    /// Reads the registry's word; `None` for another.
    pub fn parse(word: &str) -> Option<Until> {
        match word {
            "effects" => Some(Until::Effects),
            "policy" => Some(Until::Policy),
            "both" => Some(Until::Both),
            _ => None,
        }
    }

    /// Whether a run ends as soon as its effects hold.
    pub fn on_effects(self) -> bool {
        matches!(self, Until::Effects | Until::Both)
    }

    /// Whether a run ends when the policy says done.
    pub fn on_policy(self) -> bool {
        matches!(self, Until::Policy | Until::Both)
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
    pub parameters: Vec<TypedName>,
    /// What must hold before the call.
    pub preconditions: Vec<Literal>,
    /// What the call brings about.
    pub effects: Vec<Literal>,
    /// Who runs it.
    pub backend: BackendSpec,
    /// Per-run limits.
    pub limits: Limits,
    /// What ends a run besides the limits.
    pub until: Until,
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
            until: Until::default(),
            action_dim: 6,
        }
    }
}

/// A validated list of skills with unique names.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Registry {
    skills: Vec<SkillSpec>,
}

impl Registry {
    /// A registry of skills built in code; validates each, and that names and
    /// instructions are unique ([`SkillSpec::check_distinct`]).
    ///
    /// # Errors
    ///
    /// The first skill's [`RegistryError::Field`] ([`SkillSpec::validate`]), or
    /// [`RegistryError::Duplicate`] / [`RegistryError::DuplicateInstruction`].
    pub fn new(skills: Vec<SkillSpec>) -> Result<Registry, RegistryError> {
        for (i, s) in skills.iter().enumerate() {
            s.validate()?;
            s.check_distinct(&skills[..i])?;
        }
        Ok(Registry { skills })
    }

    /// Reads a registry file.
    ///
    /// # Errors
    ///
    /// [`RegistryError::Io`] when the file cannot be read; otherwise as
    /// [`Registry::from_toml_str`].
    pub fn load(path: &Path) -> Result<Registry, RegistryError> {
        let text = std::fs::read_to_string(path).map_err(|source| RegistryError::Io {
            path: path.to_owned(),
            source,
        })?;
        Registry::from_toml_str(&text)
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

#[cfg(test)]
mod tests {
    use super::*;

    const DINNER: &str = include_str!("../../data/dinner_skills.toml");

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
            vec![TypedName::new("?h", "hand"), TypedName::new("?o", "knife")]
        );
        assert_eq!(pick.effects[0].to_string(), "holding(?h, ?o)");
        assert_eq!(pick.limits.max_seconds, 60.0);
        let place = r.get("place_right").unwrap();
        assert_eq!(place.preconditions[0].pddl().to_string(), "(holding ?h ?o)");
        assert_eq!(place.effects[1].pddl().to_string(), "(not (holding ?h ?o))");
        assert_eq!(place.backend.kind, "openpi");
        assert!(place.backend.options.get("url").is_some());
        // Round trip through metadata.
        let back = SkillSpec::from_value(&place.to_value()).unwrap();
        assert_eq!(back.effects, place.effects);
        assert_eq!(back.parameters, place.parameters);
        assert_eq!(back.limits, place.limits);
    }
}
