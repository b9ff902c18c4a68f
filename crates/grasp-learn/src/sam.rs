//! Merging the actions of several demonstrations in the manner of safe action-model
//! learning (SAM: Juba, Le and Stern, "Safe Learning of Lifted Action Models", KR
//! 2021).
//!
//! Observations are grouped into one schema by what they do: the trigger predicate,
//! the classes of the agent, the object and the objects of the positive effects, and
//! the lifted positive effects. Then, as SAM does:
//! * preconditions are the lifted atoms present in *every* observation's `P` (an
//!   atom missing once cannot be required);
//! * effects are the union of the observations' effects (an effect seen once is an
//!   effect);
//! * parameters are typed by class (the ontology's classes are the PDDL types).
//!
//! Observations that contradict each other (one adds what another deletes) are
//! reported, not hidden.

use crate::extract::GroundedAction;
use grasp_core::{ClassId, NodeId, PredId, Vocab};
use grasp_domain::{ident, Atom, Literal, Schema, TypedName};
use std::collections::{BTreeMap, BTreeSet};

/// A role of an object in an observation: a schema parameter, or the `k`-th other
/// object of a class (present in preconditions or negative effects only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
enum Role {
    Param(usize),
    Other(ClassId, usize),
}

type Lifted = (PredId, Role, Role);

#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Key {
    trigger: PredId,
    classes: Vec<ClassId>,
    add: Vec<Lifted>,
}

#[derive(Debug, Default)]
struct Merged {
    pre: Option<BTreeSet<Lifted>>,
    del: BTreeSet<Lifted>,
    observations: usize,
}

/// One observation: an action and the classes of its nodes.
pub struct Observation<'a> {
    /// A grounded action of one demonstration.
    pub action: &'a GroundedAction,
    /// The classes of that demonstration's nodes
    /// ([`Learned::classes`](crate::Learned::classes)).
    pub classes: &'a BTreeMap<NodeId, ClassId>,
}

/// What merging gave.
#[derive(Debug, Clone, Default)]
pub struct SamModel {
    /// One lifted schema per group of observations, parameters typed by class.
    pub schemas: Vec<Schema>,
    /// Number of observations behind each schema.
    pub support: Vec<usize>,
    /// Contradictions between observations, in words.
    pub conflicts: Vec<String>,
    /// For each observation (in input order), its schema and the nodes bound to the
    /// schema's first parameters (agent, object, objects of the positive effects).
    pub assignment: Vec<(usize, Vec<NodeId>)>,
}

fn lift(o: &Observation<'_>) -> (Key, BTreeSet<Lifted>, BTreeSet<Lifted>, Vec<NodeId>) {
    let a = o.action;
    let cls = |n: NodeId| o.classes.get(&n).copied().unwrap_or(ClassId::MAX);
    let mut params = vec![a.trigger.subject, a.trigger.object];
    let mut others: Vec<NodeId> = Vec::new();
    for t in &a.add {
        for n in [t.subject, t.object] {
            if !params.contains(&n) && !others.contains(&n) {
                others.push(n);
            }
        }
    }
    others.sort_by_key(|&n| cls(n));
    params.extend(others);
    let mut extra: Vec<NodeId> = Vec::new();
    let mut role = |n: NodeId| -> Role {
        if let Some(i) = params.iter().position(|&p| p == n) {
            return Role::Param(i);
        }
        if !extra.contains(&n) {
            extra.push(n);
        }
        let c = cls(n);
        let k = extra
            .iter()
            .filter(|&&e| cls(e) == c)
            .position(|&e| e == n)
            .unwrap_or(0);
        Role::Other(c, k)
    };
    let mut lifted = |ts: &[grasp_core::Triple]| {
        ts.iter()
            .map(|t| (t.predicate, role(t.subject), role(t.object)))
            .collect::<BTreeSet<_>>()
    };
    let add: Vec<Lifted> = lifted(&a.add).into_iter().collect();
    let pre = lifted(&a.pre);
    let del = lifted(&a.del);
    let key = Key {
        trigger: a.trigger.predicate,
        classes: params.iter().map(|&n| cls(n)).collect(),
        add,
    };
    (key, pre, del, params)
}

/// Merges the observations into lifted schemas; `class_type` names the PDDL type
/// of a class label (the model's table of distinct types).
pub fn merge(
    observations: &[Observation<'_>],
    vocab: &Vocab,
    class_type: &dyn Fn(&str) -> String,
) -> SamModel {
    let mut groups: BTreeMap<Key, Merged> = BTreeMap::new();
    let mut keys = Vec::with_capacity(observations.len());
    for o in observations {
        let (key, pre, del, params) = lift(o);
        keys.push((key.clone(), params));
        let g = groups.entry(key).or_default();
        g.pre = Some(match g.pre.take() {
            None => pre,
            Some(p) => p.intersection(&pre).copied().collect(),
        });
        g.del.extend(del);
        g.observations += 1;
    }
    let cname = |c: ClassId| {
        if c == ClassId::MAX {
            "object".to_owned()
        } else {
            ident(vocab.class_name(c))
        }
    };
    let pname = |p: PredId| ident(vocab.predicate_name(p));
    let mut out = SamModel::default();
    let mut index: BTreeMap<Key, usize> = BTreeMap::new();
    for (key, g) in groups {
        index.insert(key.clone(), out.schemas.len());
        let pre = g.pre.unwrap_or_default();
        // Variables: the parameters, then the other objects that survived.
        let mut vars: Vec<(Role, String, String)> = Vec::new();
        let var_of = |r: Role, vars: &mut Vec<(Role, String, String)>| -> String {
            if let Some(v) = vars.iter().find(|v| v.0 == r) {
                return v.1.clone();
            }
            let (base, class) = match r {
                Role::Param(0) => ("a".to_owned(), key.classes[0]),
                Role::Param(1) => ("o".to_owned(), key.classes[1]),
                Role::Param(i) => (cname(key.classes[i]), key.classes[i]),
                Role::Other(c, _) => (cname(c), c),
            };
            let mut name = format!("?{base}");
            let mut n = 2;
            while vars.iter().any(|v| v.1 == name) {
                name = format!("?{base}{n}");
                n += 1;
            }
            let ty = if class == ClassId::MAX {
                "object".to_owned()
            } else {
                class_type(vocab.class_name(class))
            };
            vars.push((r, name.clone(), ty));
            name
        };
        for i in 0..key.classes.len() {
            var_of(Role::Param(i), &mut vars);
        }
        let atoms = |ls: &mut dyn Iterator<Item = &Lifted>,
                     vars: &mut Vec<(Role, String, String)>|
         -> Vec<Atom> {
            ls.map(|&(p, s, o)| Atom::binary(pname(p), var_of(s, vars), var_of(o, vars)))
                .collect()
        };
        let add_set: BTreeSet<Lifted> = key.add.iter().copied().collect();
        let pre_atoms = atoms(&mut pre.iter(), &mut vars);
        let add_atoms = atoms(&mut key.add.iter(), &mut vars);
        // An effect both added and deleted: observations disagree.
        let clash: Vec<&Lifted> = g.del.iter().filter(|d| add_set.contains(d)).collect();
        let del_atoms = atoms(
            &mut g.del.iter().filter(|d| !add_set.contains(d)),
            &mut vars,
        );
        let mut name = format!("{}_{}", pname(key.trigger), cname(key.classes[1]));
        for a in &add_atoms {
            name.push('_');
            name.push_str(&a.predicate);
        }
        let base = name.clone();
        let mut n = 2;
        while out.schemas.iter().any(|s| s.name == name) {
            name = format!("{base}_{n}");
            n += 1;
        }
        for c in clash {
            out.conflicts.push(format!(
                "{name}: {}({}, {}) is added by some observations and deleted by others",
                pname(c.0),
                role_text(c.1),
                role_text(c.2)
            ));
        }
        out.schemas.push(Schema {
            name,
            trigger: Some(Atom::binary(
                pname(key.trigger),
                vars[0].1.clone(),
                vars[1].1.clone(),
            )),
            parameters: vars
                .iter()
                .map(|(_, v, t)| TypedName::new(v.clone(), t.clone()))
                .collect(),
            precondition: pre_atoms.into_iter().map(Literal::pos).collect(),
            effect: add_atoms
                .into_iter()
                .map(Literal::pos)
                .chain(del_atoms.into_iter().map(Literal::neg))
                .collect(),
        });
        out.support.push(g.observations);
    }
    out.assignment = keys
        .into_iter()
        .map(|(k, params)| (index[&k], params))
        .collect();
    out
}

fn role_text(r: Role) -> String {
    match r {
        Role::Param(i) => format!("parameter {i}"),
        Role::Other(_, k) => format!("other object {k}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::Triple;

    fn t(s: NodeId, p: PredId, o: NodeId) -> Triple {
        Triple {
            subject: s,
            predicate: p,
            object: o,
        }
    }

    fn vocab() -> Vocab {
        let mut v = Vocab::default();
        for c in ["hand", "knife", "plate", "table"] {
            v.classes.intern(c);
        }
        for p in ["holding", "below", "right_of", "inside", "near"] {
            v.predicates.intern(p);
        }
        v
    }

    fn act(pre: Vec<Triple>, add: Vec<Triple>, del: Vec<Triple>) -> GroundedAction {
        GroundedAction {
            trigger: t(1, 0, 2),
            start_frame: 0,
            end_frame: 1,
            emitted_frame: 2,
            confidence: 1.0,
            pre,
            add,
            del,
        }
    }

    #[test]
    fn preconditions_intersect_and_effects_unite() {
        let v = vocab();
        // node 1 hand, 2 knife, 3 plate, 4 table
        let classes: BTreeMap<NodeId, ClassId> =
            [(1, 0), (2, 1), (3, 2), (4, 3)].into_iter().collect();
        let a1 = act(
            vec![t(2, 1, 3), t(2, 4, 4)],
            vec![t(2, 2, 3)],
            vec![t(2, 1, 3)],
        ); // from below, near table
        let a2 = act(
            vec![t(2, 3, 3), t(2, 4, 4)],
            vec![t(2, 2, 3)],
            vec![t(2, 3, 3)],
        ); // from inside, near table
        let obs = [
            Observation {
                action: &a1,
                classes: &classes,
            },
            Observation {
                action: &a2,
                classes: &classes,
            },
        ];
        let m = merge(&obs, &v, &grasp_domain::class_type);
        assert_eq!(m.schemas.len(), 1);
        let s = &m.schemas[0];
        assert_eq!(s.name, "holding_knife_right_of");
        assert_eq!(m.support, [2]);
        let txt = |v: &mut dyn Iterator<Item = &Atom>| {
            v.map(|a| a.pddl().to_string()).collect::<Vec<_>>()
        };
        assert_eq!(
            txt(&mut s.pre_pos()),
            ["(near ?o ?table)"],
            "only what held both times"
        );
        assert_eq!(txt(&mut s.add()), ["(right_of ?o ?plate)"]);
        assert_eq!(
            txt(&mut s.del()),
            ["(below ?o ?plate)", "(inside ?o ?plate)"],
            "every deletion seen"
        );
        assert_eq!(
            s.parameters
                .iter()
                .map(|p| p.ty.as_str())
                .collect::<Vec<_>>(),
            ["hand", "knife", "plate", "table"]
        );
        assert!(m.conflicts.is_empty());
    }

    #[test]
    fn contradictions_are_reported() {
        let v = vocab();
        let classes: BTreeMap<NodeId, ClassId> = [(1, 0), (2, 1), (3, 2)].into_iter().collect();
        let a1 = act(vec![t(2, 1, 3)], vec![t(2, 2, 3)], vec![t(2, 1, 3)]);
        let a2 = act(vec![t(2, 1, 3)], vec![t(2, 2, 3)], vec![t(2, 2, 3)]); // deletes what it adds
        let obs = [
            Observation {
                action: &a1,
                classes: &classes,
            },
            Observation {
                action: &a2,
                classes: &classes,
            },
        ];
        let m = merge(&obs, &v, &grasp_domain::class_type);
        assert_eq!(m.conflicts.len(), 1, "{:?}", m.conflicts);
        assert!(m.conflicts[0].contains("right_of"));
    }
}
