//! What a skill is told (paper III-D: the policy acts on the instances the action
//! means): the observation's `target` (the moved object, as before), its `targets`
//! (every bound parameter of the skill: `param`, `name`, `class`, `id`, `box`), and
//! the prompt: the skill's instruction with its placeholders filled with the bound
//! instances.
//!
//! An instruction may name the skill's parameters, `Place the {?o} inside the {?b}`.
//! Each `{?x}` of a parameter becomes the class of its instance (`cereal`) when the
//! live scene holds one object of that class, or the class and the live node id
//! (`bin 12`, the `id` of its `targets` entry) when it holds several, so that the
//! text alone tells a language-conditioned policy which one. Anything else (no
//! placeholder, `{?x}` of no parameter, other braces) is sent as written: a registry
//! without placeholders sends its instructions unchanged.

use super::binding::Bindings;
use super::check::Scene;
use super::select::BoundSkill;
use crate::env::{BoundParam, SkillTarget};
use crate::task::TaskAction;
use grasp_openpi::Value;

/// Every parameter of `skill` with the instance its object is bound to, in the
/// skill's order.
pub(crate) fn bound_params(
    b: &Bindings,
    scene: &Scene,
    skill: &BoundSkill,
    action: &TaskAction,
) -> Vec<BoundParam> {
    skill
        .spec
        .parameters
        .iter()
        .filter_map(|p| {
            let name = skill.binding.get(&p.name)?;
            Some(b.param(scene, &p.name, name, action))
        })
        .collect()
}

/// The prompt of `skill`: its instruction filled with the instances bound to its
/// parameters ([`fill_instruction`]; several of a class: those seen in the last
/// second).
pub(crate) fn prompt(
    b: &Bindings,
    scene: &Scene,
    skill: &BoundSkill,
    action: &TaskAction,
) -> String {
    let several = |class: &str| scene.candidates(Some(class)).len() > 1;
    fill_instruction(
        &skill.spec.instruction,
        &bound_params(b, scene, skill, action),
        &several,
    )
}

/// A box as a wire array `[x1, y1, x2, y2]`.
fn box_value(b: &[f64; 4]) -> Value {
    Value::Array(b.iter().map(|&x| Value::from(x)).collect())
}

/// The observation's `target` entry: `name`, `class`, `id` (the live node) and
/// `box` (`[x1, y1, x2, y2]`, pixels).
pub(crate) fn target_value(t: &SkillTarget) -> Value {
    Value::map([
        ("name", Value::from(t.name.as_str())),
        ("class", Value::from(t.class.as_str())),
        ("id", Value::UInt(t.node)),
        ("box", box_value(&t.bbox)),
    ])
}

/// The observation's `targets` entry: per skill parameter, in the skill's order, a
/// map of `param`, `name`, `class`, `id` (the live node, nil while none is seen) and
/// `box` (nil likewise).
pub(crate) fn targets_value(params: &[BoundParam]) -> Value {
    Value::Array(
        params
            .iter()
            .map(|p| {
                Value::map([
                    ("param", Value::from(p.param.as_str())),
                    ("name", Value::from(p.name.as_str())),
                    ("class", Value::from(p.class.as_str())),
                    ("id", p.node.map_or(Value::Nil, Value::UInt)),
                    ("box", p.bbox.as_ref().map_or(Value::Nil, box_value)),
                ])
            })
            .collect(),
    )
}

/// How an instruction names a bound instance: its class, or `class id` when
/// `several(class)` (the live scene holds several objects of the class).
fn instance_text(p: &BoundParam, several: &dyn Fn(&str) -> bool) -> String {
    match p.node {
        Some(id) if several(&p.class) => format!("{} {id}", p.class),
        _ => p.class.clone(),
    }
}

/// The instruction with each `{?x}` naming a parameter of `params` replaced by its
/// instance ([`instance_text`]); the rest as written.
pub(crate) fn fill_instruction(
    instruction: &str,
    params: &[BoundParam],
    several: &dyn Fn(&str) -> bool,
) -> String {
    let mut out = String::with_capacity(instruction.len());
    let mut rest = instruction;
    while let Some(i) = rest.find("{?") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        let filled = after.find('}').and_then(|j| {
            let var = &after[..j];
            let p = params.iter().find(|p| p.param == var)?;
            Some((instance_text(p, several), j))
        });
        match filled {
            Some((text, j)) => {
                out.push_str(&text);
                rest = &after[j + 1..];
            }
            None => {
                out.push('{');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(param: &str, class: &str, node: Option<u64>) -> BoundParam {
        BoundParam {
            param: param.into(),
            name: format!("{class}_{}", node.unwrap_or(0)),
            class: class.into(),
            node,
            bbox: node.map(|n| [n as f64, 0.0, n as f64 + 10.0, 10.0]),
        }
    }

    #[test]
    fn instructions_name_the_bound_instances_and_others_are_sent_as_written() {
        let ps = [
            param("?h", "gripper", Some(1)),
            param("?o", "cereal", Some(7)),
            param("?b", "bin", Some(12)),
        ];
        let several = |c: &str| c == "bin";
        assert_eq!(
            fill_instruction("Place the {?o} inside the {?b}", &ps, &several),
            "Place the cereal inside the bin 12"
        );
        assert_eq!(
            fill_instruction("Place the {?o} inside the {?b}", &ps, &|_| false),
            "Place the cereal inside the bin"
        );
        // no placeholder, a variable of no parameter, other braces: as written
        for text in [
            "Place the held object inside the bin",
            "Put {?x} in {?b",
            "a {b} and {?} and {",
        ] {
            assert_eq!(fill_instruction(text, &ps, &several), text);
        }
        assert_eq!(
            fill_instruction("{?b}{?b}.", &ps, &several),
            "bin 12bin 12."
        );
        // a parameter without a live instance: its class
        let unseen = [param("?b", "bin", None)];
        assert_eq!(fill_instruction("into {?b}", &unseen, &several), "into bin");
    }

    #[test]
    fn targets_carry_each_parameter_with_its_instance() {
        let v = targets_value(&[param("?b", "bin", Some(12)), param("?o", "can", None)]);
        let Value::Array(items) = &v else {
            panic!("{v:?}")
        };
        assert_eq!(items.len(), 2);
        assert_eq!(items[0].get("param"), Some(&Value::from("?b")));
        assert_eq!(items[0].get("name"), Some(&Value::from("bin_12")));
        assert_eq!(items[0].get("class"), Some(&Value::from("bin")));
        assert_eq!(items[0].get("id"), Some(&Value::UInt(12)));
        assert_eq!(
            items[0].get("box"),
            Some(&box_value(&[12.0, 0.0, 22.0, 10.0]))
        );
        assert_eq!(items[1].get("id"), Some(&Value::Nil));
        assert_eq!(items[1].get("box"), Some(&Value::Nil));
    }
}
