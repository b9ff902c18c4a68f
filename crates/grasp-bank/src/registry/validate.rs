//! The invariants of a skill, checked for specs read from TOML and built in code.

use grasp_domain::is_symbol;

use super::{RegistryError, SkillSpec};
use crate::bounds::{number_text, MAX_ACTION_DIM, MAX_SECONDS};
use crate::matching::normalise;

/// The message for a time over [`MAX_SECONDS`].
pub(super) fn too_long(x: f64) -> String {
    format!(
        "must be at most {MAX_SECONDS} s (one day, the bank's bound on a time), got {}",
        number_text(x)
    )
}

/// The message for an action width over [`MAX_ACTION_DIM`].
pub(super) fn too_wide(n: u64) -> String {
    format!("must be at most {MAX_ACTION_DIM} (the bank's bound on action_dim), got {n}")
}

impl SkillSpec {
    /// The first placeholder `{?x}` of the instruction (the orchestrator fills it
    /// with the instance bound to parameter `?x`) that names no parameter, as `?x`.
    fn unknown_placeholder(&self) -> Option<&str> {
        let mut rest = self.instruction.as_str();
        while let Some(i) = rest.find("{?") {
            let after = &rest[i + 1..];
            if let Some(j) = after.find('}') {
                let var = &after[..j];
                if var[1..]
                    .chars()
                    .all(|c| c.is_alphanumeric() || c == '_' || c == '-')
                    && !var[1..].is_empty()
                    && !self.parameters.iter().any(|p| p.name == var)
                {
                    return Some(var);
                }
            }
            rest = after;
        }
        None
    }

    /// Checks the invariants the TOML reader checks (for specs built in code): PDDL
    /// names, a non-empty instruction, distinct parameters, every `?variable` of a
    /// literal declared, positive limits and action width.
    ///
    /// # Errors
    ///
    /// [`RegistryError::Field`] naming the first field that breaks one of these invariants.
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
        if let Some(v) = self.unknown_placeholder() {
            let params: Vec<&str> = self.parameters.iter().map(|p| p.name.as_str()).collect();
            return Err(err(
                "instruction",
                format!(
                    "{{{v}}} names no parameter of the skill (its parameters: {})",
                    if params.is_empty() {
                        "none".to_owned()
                    } else {
                        params.join(", ")
                    }
                ),
            ));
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
                for a in &l.atom.args {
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
                format!(
                    "must be a positive number, got {}",
                    number_text(self.limits.max_seconds)
                ),
            ));
        }
        if self.limits.max_seconds > MAX_SECONDS {
            return Err(err("limits.max_seconds", too_long(self.limits.max_seconds)));
        }
        if self.action_dim == 0 {
            return Err(err("action_dim", "must be at least 1".into()));
        }
        if self.action_dim > MAX_ACTION_DIM {
            return Err(err("action_dim", too_wide(self.action_dim as u64)));
        }
        if !is_symbol(&self.backend.kind) {
            return Err(err(
                "backend.kind",
                format!("{:?} is not a backend kind", self.backend.kind),
            ));
        }
        Ok(())
    }

    /// Checks that no skill of `earlier` has this skill's name
    /// ([`RegistryError::Duplicate`]) or instruction, compared as prompt matching
    /// compares them (case, whitespace and a trailing `.`/`!` ignored:
    /// [`RegistryError::DuplicateInstruction`]).
    ///
    /// # Errors
    ///
    /// [`RegistryError::Duplicate`] or [`RegistryError::DuplicateInstruction`], as above.
    pub fn check_distinct(&self, earlier: &[SkillSpec]) -> Result<(), RegistryError> {
        if earlier.iter().any(|s| s.name == self.name) {
            return Err(RegistryError::Duplicate {
                name: self.name.clone(),
            });
        }
        let mine = normalise(&self.instruction);
        if let Some(first) = earlier.iter().find(|s| normalise(&s.instruction) == mine) {
            return Err(RegistryError::DuplicateInstruction {
                first: first.name.clone(),
                second: self.name.clone(),
                instruction: self.instruction.clone(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::Registry;

    fn skill(instruction: &str) -> String {
        format!(
            "[[skill]]\nname = \"place_inside\"\ninstruction = \"{instruction}\"\n\
             parameters = [\"?o - movable\", \"?b - bin\"]\nbackend = \"scripted\"\n"
        )
    }

    #[test]
    fn an_instruction_names_only_parameters_in_its_placeholders() {
        for ok in [
            "Place the {?o} inside the {?b}",
            "Place the held object inside the bin",
            "Braces {like this} and {?} and {? o} stay text",
        ] {
            assert!(Registry::from_toml_str(&skill(ok)).is_ok(), "{ok}");
        }
        let e = Registry::from_toml_str(&skill("Place the {?o} inside the {?bin}"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "skill \"place_inside\": instruction: {?bin} names no parameter of the skill \
             (its parameters: ?o, ?b)"
        );
    }
}
