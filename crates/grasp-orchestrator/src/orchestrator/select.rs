//! Skill selection (paper III-D): which skills of the policy bank reproduce an
//! action, found by their signatures alone (no scene needed).
//!
//! A single skill whose effects bring about both the trigger and every positive
//! effect if the bank has one; otherwise first a skill whose effects bring about the
//! trigger (`holding(hand, knife)` -> `pick_knife`), then one whose effects include
//! every positive effect of the action (`right_of(knife, plate)` -> `place_right`).
//! The first skill in the bank's order that fits wins. Parameters are bound by
//! unifying the skills' effects with the action's atoms and checked against the
//! objects' classes and kinds (`?o - movable` takes a knife).

use super::check::same_pred;
use crate::task::TaskAction;
use grasp_bank::SkillSpec;
use grasp_domain::{Atom, Literal, ObjectKind};
use std::collections::BTreeMap;

/// A skill bound to the action's objects: its preconditions and effects ground, as
/// `(atom, positive)`.
#[derive(Debug, Clone)]
pub(crate) struct BoundSkill {
    pub(crate) spec: SkillSpec,
    /// Each parameter (`?o`) -> the action's object it is bound to.
    pub(crate) binding: BTreeMap<String, String>,
    pub(crate) pre: Vec<(Atom, bool)>,
    pub(crate) effects: Vec<(Atom, bool)>,
}

/// Whether an object of `class` and `kind` fits a parameter of type `ty`: the
/// type is `object`, the object's kind, or its class's PDDL type.
fn fits(ty: &str, class: &str, kind: ObjectKind) -> bool {
    let ty = grasp_domain::ident(ty);
    ty == grasp_domain::OBJECT || ty == kind.type_name() || ty == grasp_domain::class_type(class)
}

/// Extends `binding` so that `lit` (positive) equals `atom`; false if it cannot.
fn unify(
    lit: &Literal,
    atom: &Atom,
    binding: &mut BTreeMap<String, String>,
    skill: &SkillSpec,
    action: &TaskAction,
) -> bool {
    if !lit.positive
        || !same_pred(&lit.atom.predicate, &atom.predicate)
        || lit.atom.args.len() != atom.args.len()
    {
        return false;
    }
    let mut b = binding.clone();
    for (var, name) in lit.atom.args.iter().zip(&atom.args) {
        if let Some(prev) = b.get(var) {
            if prev != name {
                return false;
            }
            continue;
        }
        let Some(o) = action.objects.get(name) else {
            return false;
        };
        let ty = skill
            .parameters
            .iter()
            .find(|p| &p.name == var)
            .map_or(grasp_domain::OBJECT, |p| p.ty.as_str());
        if !fits(ty, &o.class, o.kind) {
            return false;
        }
        b.insert(var.clone(), name.clone());
    }
    *binding = b;
    true
}

/// Binds the skill so that its effects include every atom of `goals`; parameters
/// left over are bound to the action's objects by type (the agent for `?h - hand`).
fn bind(skill: &SkillSpec, goals: &[&Atom], action: &TaskAction) -> Option<BoundSkill> {
    let mut binding = BTreeMap::new();
    for g in goals {
        if !skill
            .effects
            .iter()
            .any(|l| unify(l, g, &mut binding, skill, action))
        {
            return None;
        }
    }
    for p in &skill.parameters {
        if binding.contains_key(&p.name) {
            continue;
        }
        let bound: Vec<&String> = binding.values().collect();
        let candidate = action
            .objects
            .iter()
            .find(|(n, o)| !bound.contains(n) && fits(&p.ty, &o.class, o.kind))
            .map(|(n, _)| n.clone())?;
        binding.insert(p.name.clone(), candidate);
    }
    let ground = |l: &Literal| -> Option<(Atom, bool)> {
        Some((l.atom.map_args(|a| binding.get(a).cloned())?, l.positive))
    };
    Some(BoundSkill {
        spec: skill.clone(),
        pre: skill
            .preconditions
            .iter()
            .map(ground)
            .collect::<Option<_>>()?,
        effects: skill.effects.iter().map(ground).collect::<Option<_>>()?,
        binding,
    })
}

/// No skill of the bank brings about these atoms of an action ([`skills_for`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no skill brings about {}", atoms.join(", "))]
pub struct NoSkillError {
    /// The atoms, as `holding(hand_1, cup_4)`: the trigger, or the effects.
    pub atoms: Vec<String>,
}

/// The skills that reproduce `action`: one for the trigger, one for the effects
/// (or a single skill doing both); the error says which atom no skill brings about.
pub(crate) fn plan(
    skills: &[SkillSpec],
    action: &TaskAction,
) -> Result<Vec<BoundSkill>, NoSkillError> {
    let adds: Vec<&Atom> = action.add.iter().collect();
    // A single skill that does it all.
    let all: Vec<&Atom> = std::iter::once(&action.trigger)
        .chain(adds.iter().copied())
        .collect();
    if let Some(s) = skills.iter().find_map(|s| bind(s, &all, action)) {
        return Ok(vec![s]);
    }
    let first = skills
        .iter()
        .find_map(|s| bind(s, &[&action.trigger], action))
        .ok_or_else(|| NoSkillError {
            atoms: vec![action.trigger.to_string()],
        })?;
    let second = skills
        .iter()
        .find_map(|s| bind(s, &adds, action))
        .ok_or_else(|| NoSkillError {
            atoms: adds.iter().map(|a| a.to_string()).collect(),
        })?;
    Ok(vec![first, second])
}

/// The names of the skills that reproduce `action` with these skills (one for the
/// trigger, one for the effects, or a single one), as
/// [`Orchestrator::run_action`](super::Orchestrator::run_action) would call them;
/// the error says which atom no skill brings about.
///
/// # Errors
///
/// [`NoSkillError`]: the atoms (the trigger, or the effects) no skill brings about.
pub fn skills_for(skills: &[SkillSpec], action: &TaskAction) -> Result<Vec<String>, NoSkillError> {
    Ok(plan(skills, action)?
        .into_iter()
        .map(|s| s.spec.name)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dinner() -> Vec<SkillSpec> {
        grasp_bank::Registry::from_toml_str(grasp_bank::DINNER_SKILLS)
            .unwrap()
            .skills()
            .to_vec()
    }

    /// Skills from a registry's `[[skill]]` tables (scripted backends).
    fn skills(toml: &str) -> Vec<SkillSpec> {
        grasp_bank::Registry::from_toml_str(toml)
            .unwrap()
            .skills()
            .to_vec()
    }

    fn action(obj: &str, from: &str, to: &str) -> TaskAction {
        let line = crate::task::tests::line(obj, from, to).to_string();
        TaskAction::from_json(&line).unwrap().remove(0)
    }

    fn names(p: &[BoundSkill]) -> Vec<&str> {
        p.iter().map(|b| b.spec.name.as_str()).collect()
    }

    const PICK_KNIFE: &str = r#"
[[skill]]
name = "pick_knife"
instruction = "Pick up the knife"
parameters = ["?h - hand", "?o - knife"]
preconditions = ["not holding(?h, ?o)"]
effects = ["holding(?h, ?o)"]
backend = { kind = "scripted" }
"#;

    fn place(name: &str, ty: &str, pred: &str) -> String {
        format!(
            r#"
[[skill]]
name = "{name}"
instruction = "Place it ({name})"
parameters = ["?h - hand", "?o - {ty}", "?p - plate"]
preconditions = ["holding(?h, ?o)"]
effects = ["{pred}(?o, ?p)", "not holding(?h, ?o)"]
backend = {{ kind = "scripted" }}
"#
        )
    }

    #[test]
    fn actions_map_to_pick_then_place() {
        let s = dinner();
        let p = plan(&s, &action("knife", "below", "right_of")).unwrap();
        assert_eq!(names(&p), ["pick_knife", "place_right"]);
        assert_eq!(p[1].effects[0].0.to_string(), "right_of(knife_4, plate_2)");
        assert_eq!(p[1].pre[0].0.to_string(), "holding(hand_1, knife_4)");
        let p = plan(&s, &action("spoon", "right_of", "inside")).unwrap();
        assert_eq!(names(&p), ["pick_spoon", "place_inside"]);
        let e = plan(&s, &action("cup", "below", "inside"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("holding(hand_1, cup_4)"), "{e}");
        let e = plan(&s, &action("fork", "below", "above"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("above(fork_4, plate_2)"), "{e}");
    }

    #[test]
    fn a_move_below_to_right_of_is_a_pick_then_a_place_bound_to_its_objects() {
        let s = skills(&format!(
            "{PICK_KNIFE}{}",
            place("place_right", "movable", "right_of")
        ));
        let p = plan(&s, &action("knife", "below", "right_of")).unwrap();
        assert_eq!(names(&p), ["pick_knife", "place_right"]);
        let ground = |v: &[(Atom, bool)]| -> Vec<String> {
            v.iter()
                .map(|(a, pos)| format!("{}{a}", if *pos { "" } else { "not " }))
                .collect()
        };
        assert_eq!(ground(&p[0].pre), ["not holding(hand_1, knife_4)"]);
        assert_eq!(ground(&p[0].effects), ["holding(hand_1, knife_4)"]);
        assert_eq!(ground(&p[1].pre), ["holding(hand_1, knife_4)"]);
        assert_eq!(
            ground(&p[1].effects),
            ["right_of(knife_4, plate_2)", "not holding(hand_1, knife_4)"]
        );
        assert_eq!(
            skills_for(&s, &action("knife", "below", "right_of")).unwrap(),
            ["pick_knife", "place_right"]
        );
    }

    #[test]
    fn no_skill_fits_by_effect_or_by_type() {
        let s = skills(&format!(
            "{PICK_KNIFE}{}",
            place("place_right", "knife", "right_of")
        ));
        // no skill's effects bring about left_of
        let e = plan(&s, &action("knife", "below", "left_of"))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "no skill brings about left_of(knife_4, plate_2)");
        // the effects match, but `?o - knife` takes no fork: neither the pick nor the place
        let e = plan(&s, &action("fork", "below", "right_of"))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "no skill brings about holding(hand_1, fork_4)");
        assert_eq!(
            skills_for(&s, &action("fork", "below", "right_of")).unwrap_err(),
            NoSkillError {
                atoms: vec!["holding(hand_1, fork_4)".into()]
            }
        );
        // a skill without signature brings nothing about
        let bare = skills("[[skill]]\nname = \"wave\"\ninstruction = \"Wave\"\nbackend = { kind = \"scripted\" }\n");
        assert!(plan(&bare, &action("knife", "below", "right_of")).is_err());
    }

    #[test]
    fn of_two_skills_that_fit_the_first_in_the_bank_wins_and_one_doing_all_beats_two() {
        let two = format!(
            "{PICK_KNIFE}{}{}",
            place("place_right_of_knife", "knife", "right_of"),
            place("place_right", "movable", "right_of")
        );
        let p = plan(&skills(&two), &action("knife", "below", "right_of")).unwrap();
        assert_eq!(names(&p), ["pick_knife", "place_right_of_knife"]);
        // the other order, the other place
        let swapped = format!(
            "{PICK_KNIFE}{}{}",
            place("place_right", "movable", "right_of"),
            place("place_right_of_knife", "knife", "right_of")
        );
        let p = plan(&skills(&swapped), &action("knife", "below", "right_of")).unwrap();
        assert_eq!(names(&p), ["pick_knife", "place_right"]);
        // a skill whose effects bring about the trigger and the effects is run alone,
        // even after the pick and the place in the bank's order
        let whole = format!(
            r#"{two}
[[skill]]
name = "move_knife_right"
instruction = "Move the knife right of the plate"
parameters = ["?h - hand", "?o - knife", "?p - plate"]
effects = ["holding(?h, ?o)", "right_of(?o, ?p)"]
backend = {{ kind = "scripted" }}
"#
        );
        let p = plan(&skills(&whole), &action("knife", "below", "right_of")).unwrap();
        assert_eq!(names(&p), ["move_knife_right"]);
        assert_eq!(p[0].effects[1].0.to_string(), "right_of(knife_4, plate_2)");
    }
}
