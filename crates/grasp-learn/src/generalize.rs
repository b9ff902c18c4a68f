//! Schemas that generalize beyond the demonstration they come from.
//!
//! Algorithm 1 (paper III-C) gives grounded actions; lifting them class by class, as
//! the paper does, makes a schema per object class and per place the object was taken
//! from, so a demonstration that moves the knife teaches nothing about the fork and a
//! delete effect is learned only for the place actually left. This pass rewrites the
//! lifted schemas (of either merge, [`Merge`](crate::model::Merge)):
//!
//! 1. **Kinds** ([`Lift::Kind`], default): the moved object `?o` is typed by its kind
//!    (`movable`), the class types stay its subtypes; schemas that then coincide are
//!    one. [`Lift::Class`] keeps the paper's class types.
//! 2. **From-places** ([`FromPlace`]): the relation of `?o` to the reference object of
//!    its destination before the action (`(below ?o ?plate)`) is dropped from the
//!    preconditions when the demonstrations show that where an object comes from does
//!    not matter: objects of the kind leaving two different places of the group
//!    ([`FromPlace::Any`], default), or reaching one destination from two places
//!    ([`FromPlace::Destination`]).
//! 3. **Complete deletes** ([`ModelConfig::mutex_deletes`]): a moved object holds at
//!    most one topological relation towards one reference object at a time (each pair
//!    has one relation per layer, the layer's argmax of paper III-A), and the stream
//!    shows which predicates that relation takes towards each reference type (its
//!    mutex group, [`MutexGroups`]). Adding one member deletes all the others, so no
//!    plan leaves an object in two places at once.
//! 4. **Safe negative preconditions** ([`ModelConfig::negative_preconditions`]): an
//!    action does not make true what already holds, so each add effect's own atom is
//!    required absent before. Nothing else is negated: a closed-world reading of the
//!    observed states would add negatives the true dynamics do not have.
//! 5. **The agent** ([`ModelConfig::agent_parameter`]): no precondition or effect
//!    names the agent, so by default it is not a parameter; the trigger comment keeps
//!    `?a` as a free variable (any agent of the scene performs the action).
//!
//! [`ModelConfig::paper`] turns every step off; the schemas are then exactly the
//! class-level lifting of the paper.

use grasp_domain::{Atom, Literal, Schema, SchemaEvidence, TypedName};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// How the moved object's parameter is typed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lift {
    /// By its kind (`?o - movable`): one schema serves every movable class.
    #[default]
    Kind,
    /// By its class (`?o - knife`), as the paper lifts.
    Class,
}

/// When the place an object is taken from stops being a precondition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FromPlace {
    /// Never: the schema requires the place it was seen taken from.
    Observed,
    /// For one destination, when it was reached from two different places.
    Destination,
    /// For every destination towards a reference type, when objects of the kind were
    /// taken from two different places of its group (default).
    #[default]
    Any,
}

/// How Phase I's grounded actions become schemas beyond the lifting itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Type of the moved object: kind (default) or class (the paper).
    pub lift: Lift,
    /// When the from-place is generalized away (default [`FromPlace::Any`]).
    pub from_place: FromPlace,
    /// Delete the other members of an added relation's mutex group (default on).
    pub mutex_deletes: bool,
    /// Require each add effect absent before (default on).
    pub negative_preconditions: bool,
    /// Keep the agent `?a` as a parameter although no literal names it (default off;
    /// the paper's actions have it).
    pub agent_parameter: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            lift: Lift::Kind,
            from_place: FromPlace::Any,
            mutex_deletes: true,
            negative_preconditions: true,
            agent_parameter: false,
        }
    }
}

impl ModelConfig {
    /// The paper's lifting: class types, the observed from-places, the observed
    /// deletes only, no negative preconditions, the agent as a parameter.
    pub fn paper() -> Self {
        Self {
            lift: Lift::Class,
            from_place: FromPlace::Observed,
            mutex_deletes: false,
            negative_preconditions: false,
            agent_parameter: true,
        }
    }

    fn is_identity(&self) -> bool {
        *self == Self::paper()
    }
}

/// Reference type -> the topological predicates that exclude each other towards it.
pub type MutexGroups = BTreeMap<String, BTreeSet<String>>;

/// The rewritten schemas.
#[derive(Debug, Clone)]
pub struct Generalized {
    /// The schemas, in order of first appearance of their first input.
    pub schemas: Vec<Schema>,
    /// Inputs behind each schema, summed.
    pub support: Vec<usize>,
    /// For each input schema: its output schema and, for each output parameter, the
    /// index of the input parameter it is (to carry bindings over).
    pub map: Vec<(usize, Vec<usize>)>,
    /// What each output schema was seen with.
    pub evidence: Vec<SchemaEvidence>,
}

/// Whether two input schemas become one, by [`Merge`](crate::model::Merge).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Combine {
    /// Only schemas equal in everything (trigger, parameters, P, E, NE).
    Exact,
    /// Schemas with the same trigger, parameters and add effects: preconditions
    /// intersected, deletes united (SAM).
    Sam,
}

struct Rewritten {
    schema: Schema,
    keep: Vec<usize>,
    from: Vec<String>,
    from_generalized: bool,
    seen_type: String,
}

/// The moved object's variable and the agent's: the trigger's object and subject.
fn roles(s: &Schema) -> Option<(&str, &str)> {
    let t = s.trigger.as_ref()?;
    Some((t.args.first()?.as_str(), t.args.get(1)?.as_str()))
}

/// The from-atoms of a schema: positive preconditions relating `?o` to a parameter
/// that an add effect also relates `?o` to, with a predicate of that parameter type's
/// mutex group.
fn from_atoms(s: &Schema, obj: &str, groups: &MutexGroups) -> Vec<Atom> {
    let refs: BTreeSet<&str> = s
        .add()
        .filter(|a| a.subject() == Some(obj))
        .filter_map(|a| a.object())
        .collect();
    s.pre_pos()
        .filter(|a| a.subject() == Some(obj) && a.args.len() == 2)
        .filter(|a| {
            a.object().is_some_and(|r| {
                refs.contains(r)
                    && s.param_type(r)
                        .and_then(|t| groups.get(t))
                        .is_some_and(|g| g.contains(&a.predicate))
            })
        })
        .cloned()
        .collect()
}

/// The PDDL texts of `atoms`, sorted: an order-free form to compare sets by.
fn texts<'a>(atoms: impl IntoIterator<Item = &'a Atom>) -> Vec<String> {
    sorted(atoms.into_iter().map(|a| a.pddl().to_string()).collect())
}

fn sorted(mut v: Vec<String>) -> Vec<String> {
    v.sort();
    v
}

/// The type of the object a from-atom relates `?o` to.
fn reference_type(s: &Schema, a: &Atom) -> String {
    a.object()
        .and_then(|r| s.param_type(r))
        .unwrap_or_default()
        .to_owned()
}

/// Rewrites `schemas` (with the number of grounded actions behind each) by `cfg`.
/// `kind_type` gives the kind type (`movable`) of a class type.
pub fn generalize(
    schemas: &[Schema],
    support: &[usize],
    cfg: &ModelConfig,
    groups: &MutexGroups,
    combine: Combine,
    kind_type: &dyn Fn(&str) -> Option<String>,
) -> Generalized {
    if cfg.is_identity() {
        return Generalized {
            schemas: schemas.to_vec(),
            support: support.to_vec(),
            map: schemas
                .iter()
                .enumerate()
                .map(|(i, s)| (i, (0..s.parameters.len()).collect()))
                .collect(),
            evidence: schemas
                .iter()
                .map(|s| {
                    let (obj, ty) = roles(s)
                        .and_then(|(_, o)| Some((o, s.param_type(o)?.to_owned())))
                        .unwrap_or(("", String::new()));
                    SchemaEvidence {
                        schema: s.name.clone(),
                        object_type: ty.clone(),
                        object_types_seen: vec![ty],
                        from_seen: vec![texts(&from_atoms(s, obj, groups))],
                        from_generalized: false,
                    }
                })
                .collect(),
        };
    }
    // The from-predicates seen per (trigger, moved-object type after lifting,
    // reference type), for FromPlace::Any.
    let lifted_type = |s: &Schema, obj: &str| -> String {
        let ty = s.param_type(obj).unwrap_or(grasp_domain::OBJECT).to_owned();
        match cfg.lift {
            Lift::Kind => kind_type(&ty).unwrap_or(ty),
            Lift::Class => ty,
        }
    };
    type GroupKey = (String, String, String);
    let mut from_preds: BTreeMap<GroupKey, BTreeSet<String>> = BTreeMap::new();
    // The from-sets seen per (trigger, moved-object type, add effects), for
    // FromPlace::Destination.
    let mut dest_froms: BTreeMap<(String, String, Vec<String>), BTreeSet<Vec<String>>> =
        BTreeMap::new();
    for s in schemas {
        let Some((_, obj)) = roles(s) else { continue };
        let trig = s
            .trigger
            .as_ref()
            .map_or(String::new(), |t| t.predicate.clone());
        let ty = lifted_type(s, obj);
        let froms = from_atoms(s, obj, groups);
        for a in &froms {
            from_preds
                .entry((trig.clone(), ty.clone(), reference_type(s, a)))
                .or_default()
                .insert(a.predicate.clone());
        }
        dest_froms
            .entry((trig, ty, texts(s.add())))
            .or_default()
            .insert(texts(&froms));
    }

    let rewrite = |s: &Schema| -> Rewritten {
        let Some((agent, obj)) = roles(s) else {
            return Rewritten {
                schema: s.clone(),
                keep: (0..s.parameters.len()).collect(),
                from: Vec::new(),
                from_generalized: false,
                seen_type: String::new(),
            };
        };
        let (agent, obj) = (agent.to_owned(), obj.to_owned());
        let seen_type = s
            .param_type(&obj)
            .unwrap_or(grasp_domain::OBJECT)
            .to_owned();
        let ty = lifted_type(s, &obj);
        let trig = s
            .trigger
            .as_ref()
            .map_or(String::new(), |t| t.predicate.clone());
        let froms = from_atoms(s, &obj, groups);
        let drop_from = !froms.is_empty()
            && match cfg.from_place {
                FromPlace::Observed => false,
                FromPlace::Destination => dest_froms
                    .get(&(trig.clone(), ty.clone(), texts(s.add())))
                    .is_some_and(|f| f.len() >= 2),
                FromPlace::Any => froms.iter().all(|a| {
                    from_preds
                        .get(&(trig.clone(), ty.clone(), reference_type(s, a)))
                        .is_some_and(|p| p.len() >= 2)
                }),
            };
        let mut pre: Vec<Literal> = s
            .precondition
            .iter()
            .filter(|l| !(drop_from && l.positive && froms.contains(&l.atom)))
            .cloned()
            .collect();
        let adds: Vec<Atom> = s.add().cloned().collect();
        let mut dels: Vec<Atom> = s
            .del()
            .filter(|a| !(drop_from && cfg.mutex_deletes && froms.contains(a)))
            .cloned()
            .collect();
        if cfg.mutex_deletes {
            for a in &adds {
                let (Some(subj), Some(r)) = (a.subject(), a.object()) else {
                    continue;
                };
                if subj != obj {
                    continue;
                }
                let Some(g) = s.param_type(r).and_then(|t| groups.get(t)) else {
                    continue;
                };
                if !g.contains(&a.predicate) {
                    continue;
                }
                for q in g.iter().filter(|q| **q != a.predicate) {
                    let d = Atom::binary(q.clone(), obj.clone(), r.to_owned());
                    if !dels.contains(&d) && !adds.contains(&d) {
                        dels.push(d);
                    }
                }
            }
            dels.sort_by_key(|a| a.pddl().to_string());
        }
        if cfg.negative_preconditions {
            for a in &adds {
                let n = Literal::neg(a.clone());
                if !pre.contains(&n) {
                    pre.push(n);
                }
            }
        }
        let used = |v: &str| {
            pre.iter()
                .map(|l| &l.atom)
                .chain(&adds)
                .chain(&dels)
                .any(|a| a.args.iter().any(|x| x == v))
        };
        let keep: Vec<usize> = s
            .parameters
            .iter()
            .enumerate()
            .filter(|(_, p)| cfg.agent_parameter || p.name != agent || used(&p.name))
            .map(|(i, _)| i)
            .collect();
        let parameters = keep
            .iter()
            .map(|&i| {
                let p = &s.parameters[i];
                if p.name == obj {
                    TypedName::new(p.name.clone(), ty.clone())
                } else {
                    p.clone()
                }
            })
            .collect();
        Rewritten {
            schema: Schema {
                name: s.name.clone(),
                trigger: s.trigger.clone(),
                parameters,
                precondition: pre,
                effect: adds
                    .into_iter()
                    .map(Literal::pos)
                    .chain(dels.into_iter().map(Literal::neg))
                    .collect(),
            },
            keep,
            from: texts(&froms),
            from_generalized: drop_from,
            seen_type,
        }
    };

    // Merge the rewritten schemas.
    let mut out = Generalized {
        schemas: Vec::new(),
        support: Vec::new(),
        map: Vec::new(),
        evidence: Vec::new(),
    };
    let key = |s: &Schema| -> String {
        let mut parts = vec![
            s.trigger
                .as_ref()
                .map_or(String::new(), |t| t.pddl().to_string()),
            s.parameters
                .iter()
                .map(|p| format!("{} - {}", p.name, p.ty))
                .collect::<Vec<_>>()
                .join(" "),
        ];
        parts.push(texts(s.add()).join(" "));
        if combine == Combine::Exact {
            let pre: Vec<String> = s
                .precondition
                .iter()
                .map(|l| l.pddl().to_string())
                .collect();
            parts.push(sorted(pre).join(" "));
            parts.push(texts(s.del()).join(" "));
        }
        parts.join(" | ")
    };
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for (i, s) in schemas.iter().enumerate() {
        let r = rewrite(s);
        let k = key(&r.schema);
        let n = support.get(i).copied().unwrap_or(0);
        match index.get(&k) {
            Some(&j) => {
                let into = &mut out.schemas[j];
                if combine == Combine::Sam {
                    // SAM: a precondition missing once is no precondition; an
                    // effect seen once is an effect.
                    into.precondition
                        .retain(|l| r.schema.precondition.contains(l));
                    for l in r.schema.effect.iter().filter(|l| !l.positive) {
                        if !into.effect.contains(l) {
                            into.effect.push(l.clone());
                        }
                    }
                }
                out.support[j] += n;
                let e = &mut out.evidence[j];
                if !e.object_types_seen.contains(&r.seen_type) {
                    e.object_types_seen.push(r.seen_type.clone());
                    e.object_types_seen.sort();
                }
                if !e.from_seen.contains(&r.from) {
                    e.from_seen.push(r.from.clone());
                    e.from_seen.sort();
                }
                e.from_generalized |= r.from_generalized;
                out.map.push((j, r.keep));
            }
            None => {
                index.insert(k, out.schemas.len());
                out.map.push((out.schemas.len(), r.keep));
                out.evidence.push(SchemaEvidence {
                    schema: String::new(),
                    object_type: roles(&r.schema)
                        .and_then(|(_, o)| r.schema.param_type(o))
                        .unwrap_or_default()
                        .to_owned(),
                    object_types_seen: vec![r.seen_type.clone()],
                    from_seen: vec![r.from.clone()],
                    from_generalized: r.from_generalized,
                });
                out.schemas.push(r.schema);
                out.support.push(n);
            }
        }
    }
    // One naming rule for every merge.
    let names = name_schemas(&out.schemas);
    for ((s, e), n) in out.schemas.iter_mut().zip(&mut out.evidence).zip(names) {
        s.name = n.clone();
        e.schema = n;
    }
    out
}

/// The naming rule of schemas: `<trigger>_<type of ?o>`, then for each add effect
/// its predicate and, when it relates `?o` to another parameter, that parameter's
/// type (`holding_movable_inside_plate`); `_2`, `_3` ... for repeats, in order.
pub fn name_schemas(schemas: &[Schema]) -> Vec<String> {
    let mut names: Vec<String> = Vec::with_capacity(schemas.len());
    for s in schemas {
        let obj = roles(s).map(|(_, o)| o.to_owned()).unwrap_or_default();
        let ty = |v: &str| grasp_domain::ident(s.param_type(v).unwrap_or(grasp_domain::OBJECT));
        let mut name = format!(
            "{}_{}",
            s.trigger
                .as_ref()
                .map_or("action".to_owned(), |t| t.predicate.clone()),
            ty(&obj)
        );
        for a in s.add() {
            name.push('_');
            name.push_str(&a.predicate);
            let other = if a.subject() == Some(obj.as_str()) {
                a.object()
            } else {
                a.subject()
            };
            if let Some(o) = other.filter(|o| *o != obj) {
                name.push('_');
                name.push_str(&ty(o));
            }
        }
        let base = name.clone();
        let mut n = 2;
        while names.contains(&name) {
            name = format!("{base}_{n}");
            n += 1;
        }
        names.push(name);
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema(name: &str, obj_ty: &str, from: &str, to: &str) -> Schema {
        let at = |p: &str| Atom::binary(p, "?o", "?plate");
        Schema {
            name: name.into(),
            trigger: Some(Atom::binary("holding", "?a", "?o")),
            parameters: vec![
                TypedName::new("?a", "hand"),
                TypedName::new("?o", obj_ty),
                TypedName::new("?plate", "plate"),
            ],
            precondition: vec![Literal::pos(at(from))],
            effect: vec![Literal::pos(at(to)), Literal::neg(at(from))],
        }
    }

    fn groups() -> MutexGroups {
        let g: BTreeSet<String> = ["below", "inside", "left_of", "right_of"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        [("plate".to_owned(), g)].into()
    }

    fn kind(_: &str) -> Option<String> {
        Some("movable".into())
    }

    #[test]
    fn the_papers_settings_change_nothing() {
        let s = vec![
            schema("holding_knife_inside_plate", "knife", "below", "inside"),
            schema("holding_fork_inside_plate", "fork", "left_of", "inside"),
        ];
        let g = generalize(
            &s,
            &[1, 1],
            &ModelConfig::paper(),
            &groups(),
            Combine::Exact,
            &kind,
        );
        assert_eq!(g.schemas, s);
        assert_eq!(g.map, vec![(0, vec![0, 1, 2]), (1, vec![0, 1, 2])]);
    }

    #[test]
    fn kinds_from_places_mutex_deletes_and_negatives() {
        let s = vec![
            schema("x", "knife", "below", "inside"),
            schema("y", "fork", "left_of", "inside"),
            schema("z", "spoon", "below", "right_of"),
        ];
        let g = generalize(
            &s,
            &[1, 2, 1],
            &ModelConfig::default(),
            &groups(),
            Combine::Exact,
            &kind,
        );
        // knife and fork into the plate are one schema: over kinds, from anywhere.
        assert_eq!(g.schemas.len(), 2, "{:#?}", g.schemas);
        let inside = &g.schemas[0];
        assert_eq!(inside.name, "holding_movable_inside_plate");
        assert_eq!(g.support, vec![3, 1]);
        assert_eq!(g.map[0].0, 0);
        assert_eq!(g.map[1].0, 0);
        assert_eq!(g.map[2].0, 1);
        // no agent parameter: no literal names it
        assert_eq!(g.map[0].1, vec![1, 2]);
        assert_eq!(
            inside.parameters,
            [
                TypedName::new("?o", "movable"),
                TypedName::new("?plate", "plate")
            ]
        );
        assert_eq!(inside.trigger, Some(Atom::binary("holding", "?a", "?o")));
        let at = |p: &str| Atom::binary(p, "?o", "?plate");
        assert_eq!(inside.precondition, [Literal::neg(at("inside"))]);
        let dels: Vec<&Atom> = inside.del().collect();
        assert_eq!(dels, [&at("below"), &at("left_of"), &at("right_of")]);
        assert_eq!(inside.add().collect::<Vec<_>>(), [&at("inside")]);
        let e = &g.evidence[0];
        assert_eq!(e.object_types_seen, ["fork", "knife"]);
        assert_eq!(
            e.from_seen,
            vec![
                vec!["(below ?o ?plate)".to_owned()],
                vec!["(left_of ?o ?plate)".to_owned()]
            ]
        );
        assert!(e.from_generalized);
    }

    #[test]
    fn one_from_place_seen_stays_a_precondition() {
        let s = vec![
            schema("x", "knife", "below", "inside"),
            schema("y", "fork", "below", "left_of"),
        ];
        let g = generalize(
            &s,
            &[1, 1],
            &ModelConfig::default(),
            &groups(),
            Combine::Exact,
            &kind,
        );
        for s in &g.schemas {
            assert!(s.pre_pos().any(|a| a.predicate == "below"), "{s:?}");
        }
        assert!(!g.evidence[0].from_generalized);
        // Destination: inside from two places is needed, and only inside widens.
        let s = vec![
            schema("x", "knife", "below", "inside"),
            schema("y", "fork", "left_of", "inside"),
            schema("z", "fork", "below", "right_of"),
        ];
        let cfg = ModelConfig {
            from_place: FromPlace::Destination,
            ..ModelConfig::default()
        };
        let g = generalize(&s, &[1, 1, 1], &cfg, &groups(), Combine::Exact, &kind);
        assert_eq!(g.schemas.len(), 2);
        assert_eq!(g.schemas[0].pre_pos().count(), 0, "{:?}", g.schemas[0]);
        assert_eq!(g.schemas[1].pre_pos().count(), 1, "{:?}", g.schemas[1]);
    }

    #[test]
    fn without_mutex_deletes_only_the_observed_places_are_deleted() {
        let s = vec![
            schema("x", "knife", "below", "inside"),
            schema("y", "fork", "left_of", "inside"),
        ];
        let cfg = ModelConfig {
            mutex_deletes: false,
            ..ModelConfig::default()
        };
        let g = generalize(&s, &[1, 1], &cfg, &groups(), Combine::Sam, &kind);
        assert_eq!(g.schemas.len(), 1);
        let dels: Vec<&str> = g.schemas[0].del().map(|a| a.predicate.as_str()).collect();
        assert_eq!(dels, ["below", "left_of"]);
    }

    #[test]
    fn names_follow_one_rule() {
        let s = vec![
            schema("a", "knife", "below", "inside"),
            schema("b", "knife", "left_of", "inside"),
        ];
        assert_eq!(
            name_schemas(&s),
            ["holding_knife_inside_plate", "holding_knife_inside_plate_2"]
        );
    }
}
