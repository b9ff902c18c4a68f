//! The action model: lifted schemas, the ontology, and the PDDL domain and problem
//! built from what [`Learner`](crate::Learner) learned.
//!
//! Lifting ([`Merge::Exact`], the default): grounded actions that share the trigger
//! predicate, the classes of their objects and the shape of `P`, `E` and `NE` once
//! objects are replaced by typed parameters become one schema. Parameters: `?a` the
//! agent, `?o` the object acted on, then the other objects by class, in order of
//! first appearance. [`Merge::Sam`] merges several demonstrations instead (see
//! [`crate::sam`]).
//!
//! Ontology (paper V, Discussion): an object is *movable* when some action's effect
//! changes one of its relations, *static* otherwise; agents are typed apart. A class
//! is movable when one of its objects is.

use crate::extract::GroundedAction;
use crate::generalize::{generalize, Combine, ModelConfig, MutexGroups};
use crate::learner::Learned;
use grasp_core::{ClassId, NodeId, PredId, Triple, Vocab};
use grasp_domain::{
    class_type, ident, object_name, Atom, Domain, Literal, ObjectKind, PredicateDecl, Problem,
    Schema, TypedName, REQUIREMENTS,
};
use std::collections::{BTreeMap, BTreeSet};

/// One object of the demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectInfo {
    /// PDDL name, `<class>_<id>`.
    pub name: String,
    /// Its node in the continuous scene graph (the track id, or the node a
    /// re-identified track continues).
    pub id: NodeId,
    /// The node's majority class name.
    pub class: String,
    /// Agent, movable or static, by the ontology rule of the module doc.
    pub kind: ObjectKind,
    /// Its box when first noted and its latest box in the demonstration
    /// ([`Learned::boxes`]).
    pub boxes: Option<(grasp_core::BBox, grasp_core::BBox)>,
    /// The id is the input's own, not the tracker's ([`Learned::tracked`]).
    pub id_given: bool,
}

/// A lifted atom: a predicate over parameter indices.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct LiftedAtom {
    predicate: PredId,
    args: [usize; 2],
}

#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct SchemaKey {
    trigger: PredId,
    classes: Vec<ClassId>,
    pre: Vec<LiftedAtom>,
    add: Vec<LiftedAtom>,
    del: Vec<LiftedAtom>,
}

/// A grounded action with its schema and parameter binding.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundAction {
    /// The action as Algorithm 1 emitted it.
    pub action: GroundedAction,
    /// Index of its schema in [`ActionModel::schemas`].
    pub schema: usize,
    /// Object of each schema parameter.
    pub binding: Vec<NodeId>,
}

/// Everything Phase I produces, ready to write.
#[derive(Debug, Clone)]
pub struct ActionModel {
    /// The objects of the (first) demonstration, by node id, with PDDL name and kind.
    pub objects: BTreeMap<NodeId, ObjectInfo>,
    /// The lifted schemas, in order of first appearance (also `domain.actions`).
    pub schemas: Vec<Schema>,
    /// The grounded actions of the first demonstration, in order, each with its
    /// schema and binding.
    pub actions: Vec<BoundAction>,
    /// The typed PDDL domain: the ontology's types, the predicates used, the schemas.
    pub domain: Domain,
    /// The PDDL problem: init = the refined state before the first action, goal =
    /// the final topological relations of the movable objects.
    pub problem: Problem,
    /// `class -> kind` over all demonstrations (agent over movable over static).
    pub class_kinds: BTreeMap<String, ObjectKind>,
    /// Grounded actions behind each schema (all demonstrations).
    pub support: Vec<usize>,
    /// Observations that contradict each other (SAM merging).
    pub conflicts: Vec<String>,
    /// Demonstrations the schemas come from.
    pub demos: usize,
    /// For each schema, what it was seen with and what it infers
    /// ([`crate::generalize`]).
    pub evidence: Vec<grasp_domain::SchemaEvidence>,
    /// The mutex groups found in the demonstrations, by reference type.
    pub mutex_groups: Vec<grasp_domain::MutexGroup>,
}

/// How the grounded actions become schemas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Merge {
    /// One schema per distinct lifted action (same trigger, classes, P, E, NE).
    #[default]
    Exact,
    /// SAM (see [`crate::sam`]): one schema per lifted effect, preconditions
    /// intersected and effects united over the observations.
    Sam,
}

impl ActionModel {
    /// Builds the model of one demonstration. `name` names the domain (`<name>`) and
    /// problem (`<name>-demo`).
    pub fn build(learned: &Learned, vocab: &Vocab, name: &str) -> ActionModel {
        Self::build_many(std::slice::from_ref(learned), vocab, name, Merge::Exact)
    }

    /// Builds the model of several demonstrations: schemas from all of them, the
    /// objects, report actions and problem from the first.
    pub fn build_many(demos: &[Learned], vocab: &Vocab, name: &str, merge: Merge) -> ActionModel {
        Self::build_with(demos, vocab, name, merge, &ModelConfig::default())
    }

    /// [`ActionModel::build_many`] with the generalization settings `cfg`
    /// ([`ModelConfig::paper`] for the paper's class-level lifting).
    pub fn build_with(
        demos: &[Learned],
        vocab: &Vocab,
        name: &str,
        merge: Merge,
        cfg: &ModelConfig,
    ) -> ActionModel {
        let learned = &demos[0];
        // Ontology.
        let movable = moved_objects(learned);
        let mut objects = BTreeMap::new();
        for (&id, &class) in &learned.classes {
            let kind = if learned.agents.contains(&id) {
                ObjectKind::Agent
            } else if movable.contains(&id) {
                ObjectKind::Movable
            } else {
                ObjectKind::Static
            };
            let cname = vocab.class_name(class).to_owned();
            objects.insert(
                id,
                ObjectInfo {
                    name: object_name(Some(&cname), id),
                    id,
                    class: cname,
                    kind,
                    boxes: learned.boxes.get(&id).copied(),
                    id_given: !learned.tracked,
                },
            );
        }
        let mut class_kinds: BTreeMap<String, ObjectKind> = BTreeMap::new();
        for o in objects.values() {
            let k = class_kinds.entry(o.class.clone()).or_insert(o.kind);
            // agent > movable > static
            *k = (*k).min(o.kind);
        }
        // Classes of the other demonstrations.
        for d in &demos[1..] {
            let moved = moved_objects(d);
            for (&id, &class) in &d.classes {
                let kind = if d.agents.contains(&id) {
                    ObjectKind::Agent
                } else if moved.contains(&id) {
                    ObjectKind::Movable
                } else {
                    ObjectKind::Static
                };
                let k = class_kinds
                    .entry(vocab.class_name(class).to_owned())
                    .or_insert(kind);
                *k = (*k).min(kind);
            }
        }
        // One PDDL type per class label, all distinct (`wine glass` and `wine_glass`).
        let type_of = grasp_domain::class_types(class_kinds.keys().map(String::as_str));
        let ty = |label: &str| {
            type_of
                .get(label)
                .cloned()
                .unwrap_or_else(|| class_type(label))
        };
        let pname = |p: PredId| ident(vocab.predicate_name(p));

        // Lifting.
        let mut schemas: Vec<Schema> = Vec::new();
        let mut actions = Vec::new();
        let mut support: Vec<usize> = Vec::new();
        let mut conflicts = Vec::new();
        match merge {
            Merge::Exact => {
                let mut keys: BTreeMap<SchemaKey, usize> = BTreeMap::new();
                for (d, demo) in demos.iter().enumerate() {
                    let class_of = |id: NodeId| demo.classes.get(&id).copied();
                    for a in &demo.actions {
                        let (key, binding) = lift(a, &class_of);
                        let idx = *keys.entry(key.clone()).or_insert_with(|| {
                            schemas.push(schema_of(&key, vocab, &pname, &ty, &schemas));
                            support.push(0);
                            schemas.len() - 1
                        });
                        support[idx] += 1;
                        if d == 0 {
                            actions.push(BoundAction {
                                action: a.clone(),
                                schema: idx,
                                binding,
                            });
                        }
                    }
                }
            }
            Merge::Sam => {
                let obs: Vec<crate::sam::Observation<'_>> = demos
                    .iter()
                    .flat_map(|d| {
                        d.actions.iter().map(move |a| crate::sam::Observation {
                            action: a,
                            classes: &d.classes,
                        })
                    })
                    .collect();
                let m = crate::sam::merge(&obs, vocab, &ty);
                for (a, (idx, binding)) in learned.actions.iter().zip(&m.assignment) {
                    actions.push(BoundAction {
                        action: a.clone(),
                        schema: *idx,
                        binding: binding.clone(),
                    });
                }
                schemas = m.schemas;
                support = m.support;
                conflicts = m.conflicts;
            }
        }

        // Mutex groups: the topological predicates seen towards each reference type.
        let mut groups: MutexGroups = BTreeMap::new();
        for d in demos {
            for (node, preds) in &d.topological {
                let Some(&c) = d.classes.get(node) else {
                    continue;
                };
                groups
                    .entry(ty(vocab.class_name(c)))
                    .or_default()
                    .extend(preds.iter().map(|&p| pname(p)));
            }
        }
        groups.retain(|_, g| g.len() >= 2);
        let kinds_by_type: BTreeMap<String, &'static str> = class_kinds
            .iter()
            .map(|(c, k)| (ty(c), k.type_name()))
            .collect();
        let g = generalize(
            &schemas,
            &support,
            cfg,
            &groups,
            match merge {
                Merge::Exact => Combine::Exact,
                Merge::Sam => Combine::Sam,
            },
            &|t: &str| kinds_by_type.get(t).map(|k| k.to_string()),
        );
        for a in &mut actions {
            let (j, keep) = &g.map[a.schema];
            a.schema = *j;
            a.binding = keep
                .iter()
                .filter_map(|&i| a.binding.get(i).copied())
                .collect();
        }
        let schemas = g.schemas;
        let support = g.support;
        let evidence = g.evidence;
        let mutex_groups = groups
            .into_iter()
            .map(|(reference_type, p)| grasp_domain::MutexGroup {
                reference_type,
                predicates: p.into_iter().collect(),
            })
            .collect();

        // Types.
        let mut types: Vec<TypedName> = Vec::new();
        for k in ObjectKind::ALL {
            if class_kinds.values().any(|&x| x == k) {
                types.push(TypedName::new(k.type_name(), grasp_domain::OBJECT));
            }
        }
        for (c, k) in &class_kinds {
            types.push(TypedName::new(ty(c), k.type_name()));
        }

        // Problem: init = refined state before the demonstration, goal = final
        // topological relations of the movable objects.
        let atom = |t: &Triple| -> Option<Atom> {
            Some(Atom::binary(
                pname(t.predicate),
                objects.get(&t.subject)?.name.clone(),
                objects.get(&t.object)?.name.clone(),
            ))
        };
        let init: BTreeSet<Atom> = learned.init.iter().filter_map(|(_, t)| atom(t)).collect();
        let goal: BTreeSet<Atom> = learned
            .last
            .iter()
            .filter(|t| movable.contains(&t.subject))
            .filter_map(atom)
            .collect();

        // Predicates: all that the schemas, init and goal use.
        let mut preds: BTreeSet<String> = BTreeSet::new();
        for s in &schemas {
            for l in s.precondition.iter().chain(&s.effect) {
                preds.insert(l.atom.predicate.clone());
            }
        }
        preds.extend(init.iter().chain(&goal).map(|a| a.predicate.clone()));

        let dname = ident(name);
        let domain = Domain {
            name: dname.clone(),
            requirements: REQUIREMENTS.iter().map(|r| r.to_string()).collect(),
            types,
            constants: Vec::new(),
            predicates: preds
                .into_iter()
                .map(|p| PredicateDecl::untyped(p, 2))
                .collect(),
            actions: schemas.clone(),
        };
        let problem = Problem {
            name: format!("{dname}-demo"),
            domain: dname,
            requirements: Vec::new(),
            objects: objects
                .values()
                .map(|o| TypedName::new(o.name.clone(), ty(&o.class)))
                .collect(),
            init: init.into_iter().collect(),
            goal: goal.into_iter().map(Literal::pos).collect(),
        };
        ActionModel {
            objects,
            schemas,
            actions,
            domain,
            problem,
            class_kinds,
            support,
            conflicts,
            demos: demos.len(),
            evidence,
            mutex_groups,
        }
    }
}

/// The schema key of a grounded action and the objects bound to its parameters.
fn lift(
    a: &GroundedAction,
    class_of: &dyn Fn(NodeId) -> Option<ClassId>,
) -> (SchemaKey, Vec<NodeId>) {
    let mut binding = vec![a.trigger.subject, a.trigger.object];
    let mut others: Vec<NodeId> = Vec::new();
    for t in a.pre.iter().chain(&a.add).chain(&a.del) {
        for n in [t.subject, t.object] {
            if !binding.contains(&n) && !others.contains(&n) {
                others.push(n);
            }
        }
    }
    // Order the other parameters by class, then by first appearance: stable across
    // groundings with different track ids.
    let cls = |n: NodeId| class_of(n).unwrap_or(ClassId::MAX);
    others.sort_by_key(|&n| cls(n));
    binding.extend(others);
    let pos = |n: NodeId| binding.iter().position(|&b| b == n).expect("bound");
    let lift_all = |ts: &[Triple]| -> Vec<LiftedAtom> {
        let mut v: Vec<LiftedAtom> = ts
            .iter()
            .map(|t| LiftedAtom {
                predicate: t.predicate,
                args: [pos(t.subject), pos(t.object)],
            })
            .collect();
        v.sort();
        v
    };
    let key = SchemaKey {
        trigger: a.trigger.predicate,
        classes: binding.iter().map(|&n| cls(n)).collect(),
        pre: lift_all(&a.pre),
        add: lift_all(&a.add),
        del: lift_all(&a.del),
    };
    (key, binding)
}

/// The PDDL schema of a key, named `<trigger>_<object class>_<effect>...`.
fn schema_of(
    key: &SchemaKey,
    vocab: &Vocab,
    pname: &dyn Fn(PredId) -> String,
    class_ty: &dyn Fn(&str) -> String,
    existing: &[Schema],
) -> Schema {
    let cname = |c: ClassId| {
        if c == ClassId::MAX {
            "object".to_owned()
        } else {
            ident(vocab.class_name(c))
        }
    };
    let mut vars: Vec<String> = Vec::new();
    for (i, &c) in key.classes.iter().enumerate() {
        let base = match i {
            0 => "a".to_owned(),
            1 => "o".to_owned(),
            _ => cname(c),
        };
        let mut v = format!("?{base}");
        let mut n = 2;
        while vars.contains(&v) {
            v = format!("?{base}{n}");
            n += 1;
        }
        vars.push(v);
    }
    let atoms = |ls: &[LiftedAtom]| -> Vec<Atom> {
        ls.iter()
            .map(|l| {
                Atom::binary(
                    pname(l.predicate),
                    vars[l.args[0]].clone(),
                    vars[l.args[1]].clone(),
                )
            })
            .collect()
    };
    let mut name = format!("{}_{}", pname(key.trigger), cname(key.classes[1]));
    for l in &key.add {
        name.push('_');
        name.push_str(&pname(l.predicate));
        let other = if l.args[0] == 1 { l.args[1] } else { l.args[0] };
        if other != 1 {
            name.push('_');
            name.push_str(&cname(key.classes[other]));
        }
    }
    let base = name.clone();
    let mut n = 2;
    while existing.iter().any(|s| s.name == name) {
        name = format!("{base}_{n}");
        n += 1;
    }
    Schema {
        name,
        trigger: Some(Atom::binary(
            pname(key.trigger),
            vars[0].clone(),
            vars[1].clone(),
        )),
        parameters: vars
            .iter()
            .zip(&key.classes)
            .map(|(v, &c)| {
                let ty = if c == ClassId::MAX {
                    grasp_domain::OBJECT.to_owned()
                } else {
                    class_ty(vocab.class_name(c))
                };
                TypedName::new(v.clone(), ty)
            })
            .collect(),
        precondition: atoms(&key.pre).into_iter().map(Literal::pos).collect(),
        effect: atoms(&key.add)
            .into_iter()
            .map(Literal::pos)
            .chain(atoms(&key.del).into_iter().map(Literal::neg))
            .collect(),
    }
}

/// The objects some action of `learned` moved (the subjects of its effects): the
/// ontology's movable objects.
pub(crate) fn moved_objects(learned: &Learned) -> BTreeSet<NodeId> {
    learned
        .actions
        .iter()
        .flat_map(|a| a.add.iter().chain(&a.del).map(|t| t.subject))
        .collect()
}

/// The problem's goal of one demonstration: the relations of its moved objects at the
/// last frame, between objects whose class it knows (what [`ActionModel::build`]
/// makes atoms of).
pub(crate) fn goal_triples<'a>(
    learned: &'a Learned,
    moved: &'a BTreeSet<NodeId>,
) -> impl Iterator<Item = &'a Triple> + 'a {
    learned.last.iter().filter(move |t| {
        moved.contains(&t.subject)
            && learned.classes.contains_key(&t.subject)
            && learned.classes.contains_key(&t.object)
    })
}
