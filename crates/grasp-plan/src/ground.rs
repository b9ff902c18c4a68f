//! Grounding: from lifted schemas and typed objects to propositional facts and actions.
//!
//! Learned domains have one schema per (object class, from-relation, to-relation) with three
//! typed parameters, so plain typed instantiation is already small; two prunings keep larger
//! problems small as well:
//!
//! * **static facts**: predicates that no effect mentions never change, so their literals are
//!   evaluated against `:init` while parameters are being bound (an unmatched static
//!   precondition cuts the whole subtree of bindings) and vanish from the ground actions;
//! * **relaxed reachability**: a fixpoint from the initial state ignoring delete effects and
//!   negative preconditions keeps only actions whose positive preconditions can ever hold
//!   and facts that can ever become true. This over-approximates reachability, so nothing
//!   usable is dropped.
//!
//! The input is expected to have passed [`crate::check_problem`] without errors.

use crate::check::TypeTable;
use crate::error::{Limit, PlanError};
use crate::search::SearchStats;
use grasp_domain::{Domain, Literal, Problem};
use rustc_hash::{FxHashMap, FxHashSet};
use std::fmt::Write as _;

/// A fluent ground atom: predicate and object ids (see [`Task::fact_name`]).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Fact {
    /// Index into [`Task::predicate_names`].
    pub predicate: u32,
    /// Indices into [`Task::object_names`].
    pub args: Vec<u32>,
}

/// A ground action over fact ids; every list is sorted and free of duplicates.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroundAction {
    /// Index into [`Task::schema_names`].
    pub schema: u32,
    /// Object ids bound to the schema's parameters, in order.
    pub args: Vec<u32>,
    /// Facts that must be true before.
    pub pre_pos: Vec<u32>,
    /// Facts that must be false before.
    pub pre_neg: Vec<u32>,
    /// Facts made true.
    pub add: Vec<u32>,
    /// Deletes that are not also added (PDDL applies deletes first, then adds).
    pub del: Vec<u32>,
}

/// A grounded planning task. Only fluent facts (those some action can change, reachable from
/// the initial state) get ids; static facts were compiled away.
#[derive(Debug, Clone)]
pub struct Task {
    /// Objects by id: the domain's constants, then the problem's objects.
    pub object_names: Vec<String>,
    /// Predicates by id, as declared.
    pub predicate_names: Vec<String>,
    /// Schemas by id, as declared.
    pub schema_names: Vec<String>,
    /// Fluent facts by id.
    pub facts: Vec<Fact>,
    /// Ground actions by id.
    pub actions: Vec<GroundAction>,
    /// Facts true initially, sorted.
    pub init: Vec<u32>,
    /// Facts the goal wants true, sorted.
    pub goal_pos: Vec<u32>,
    /// Facts the goal wants false, sorted.
    pub goal_neg: Vec<u32>,
    /// Set when grounding alone proves the goal unreachable: a positive goal fact that no
    /// action can ever add, or a static goal literal that is false.
    pub goal_unreachable: bool,
}

impl Task {
    /// `(predicate arg...)`.
    pub fn fact_name(&self, f: u32) -> String {
        let fact = &self.facts[f as usize];
        let mut s = format!("({}", self.predicate_names[fact.predicate as usize]);
        for &a in &fact.args {
            let _ = write!(s, " {}", self.object_names[a as usize]);
        }
        s.push(')');
        s
    }

    /// `(schema arg...)`, as in a plan file.
    pub fn action_name(&self, a: u32) -> String {
        let act = &self.actions[a as usize];
        let mut s = format!("({}", self.schema_names[act.schema as usize]);
        for &o in &act.args {
            let _ = write!(s, " {}", self.object_names[o as usize]);
        }
        s.push(')');
        s
    }
}

#[derive(Clone, Copy)]
enum Arg {
    Param(usize),
    Obj(u32),
}

struct LiftedLit {
    predicate: u32,
    positive: bool,
    args: Vec<Arg>,
}

struct Interner {
    ids: FxHashMap<Fact, u32>,
    facts: Vec<Fact>,
}

impl Interner {
    fn intern(&mut self, predicate: u32, args: Vec<u32>) -> u32 {
        let key = Fact { predicate, args };
        if let Some(&id) = self.ids.get(&key) {
            return id;
        }
        let id = self.facts.len() as u32;
        self.facts.push(key.clone());
        self.ids.insert(key, id);
        id
    }
}

fn bind(args: &[Arg], binding: &[u32]) -> Vec<u32> {
    args.iter()
        .map(|a| match *a {
            Arg::Param(i) => binding[i],
            Arg::Obj(o) => o,
        })
        .collect()
}

fn sort_dedup(v: &mut Vec<u32>) {
    v.sort_unstable();
    v.dedup();
}

/// Grounds a checked domain and problem. Fails only with
/// [`PlanError::LimitReached`]`(`[`Limit::GroundActions`]`)` when more than `max_actions`
/// type-consistent actions pass the static pruning.
pub(crate) fn ground_checked(
    domain: &Domain,
    problem: &Problem,
    max_actions: usize,
) -> Result<Task, PlanError> {
    let types = TypeTable::new(domain);

    // Objects: domain constants first, then the problem's objects.
    let mut object_names = Vec::new();
    let mut object_types = Vec::new();
    let mut object_ids: FxHashMap<&str, u32> = FxHashMap::default();
    for o in domain.constants.iter().chain(&problem.objects) {
        if object_ids.contains_key(o.name.as_str()) {
            continue;
        }
        object_ids.insert(&o.name, object_names.len() as u32);
        object_names.push(o.name.clone());
        object_types.push(types.get(&o.ty).unwrap_or(0));
    }
    // objects_of_type[t]: every object whose type is `t` or below, in declaration order.
    let objects_of_type: Vec<Vec<u32>> = (0..types.names.len())
        .map(|t| {
            (0..object_names.len() as u32)
                .filter(|&o| types.is_subtype(object_types[o as usize], t))
                .collect()
        })
        .collect();

    let predicate_names: Vec<String> = domain.predicates.iter().map(|p| p.name.clone()).collect();
    let pred_ids: FxHashMap<&str, u32> = predicate_names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i as u32))
        .collect();
    let mut fluent = vec![false; predicate_names.len()];
    for a in &domain.actions {
        for l in &a.effect {
            if let Some(&p) = pred_ids.get(l.atom.predicate.as_str()) {
                fluent[p as usize] = true;
            }
        }
    }

    let ground_args = |args: &[String]| -> Vec<u32> {
        args.iter()
            .map(|t| object_ids.get(t.as_str()).copied().unwrap_or(0))
            .collect()
    };

    let mut interner = Interner {
        ids: FxHashMap::default(),
        facts: Vec::new(),
    };
    let mut static_facts: FxHashSet<Fact> = FxHashSet::default();
    let mut init = Vec::new();
    for a in &problem.init {
        let Some(&p) = pred_ids.get(a.predicate.as_str()) else {
            continue;
        };
        let args = ground_args(&a.args);
        if fluent[p as usize] {
            init.push(interner.intern(p, args));
        } else {
            static_facts.insert(Fact { predicate: p, args });
        }
    }
    sort_dedup(&mut init);

    let mut goal_unreachable = false;
    let mut goal_pos = Vec::new();
    let mut goal_neg = Vec::new();
    for l in &problem.goal {
        let Some(&p) = pred_ids.get(l.atom.predicate.as_str()) else {
            continue;
        };
        let args = ground_args(&l.atom.args);
        if fluent[p as usize] {
            let f = interner.intern(p, args);
            if l.positive {
                goal_pos.push(f);
            } else {
                goal_neg.push(f);
            }
        } else if static_facts.contains(&Fact { predicate: p, args }) != l.positive {
            goal_unreachable = true;
        }
    }
    sort_dedup(&mut goal_pos);
    sort_dedup(&mut goal_neg);
    if goal_pos.iter().any(|f| goal_neg.contains(f)) {
        goal_unreachable = true;
    }

    let mut actions = Vec::new();
    let mut schema_names = Vec::new();
    for (si, a) in domain.actions.iter().enumerate() {
        schema_names.push(a.name.clone());
        let params: FxHashMap<&str, usize> = a
            .parameters
            .iter()
            .enumerate()
            .map(|(i, p)| (p.name.as_str(), i))
            .collect();
        let lift = |l: &Literal| -> Option<LiftedLit> {
            Some(LiftedLit {
                predicate: *pred_ids.get(l.atom.predicate.as_str())?,
                positive: l.positive,
                args: l
                    .atom
                    .args
                    .iter()
                    .map(|t| {
                        if t.starts_with('?') {
                            Arg::Param(params.get(t.as_str()).copied().unwrap_or(0))
                        } else {
                            Arg::Obj(object_ids.get(t.as_str()).copied().unwrap_or(0))
                        }
                    })
                    .collect(),
            })
        };
        let pre: Vec<LiftedLit> = a.precondition.iter().filter_map(lift).collect();
        let eff: Vec<LiftedLit> = a.effect.iter().filter_map(lift).collect();
        // Static literals are tested as soon as their last parameter is bound:
        // statics_at[k] holds those fully bound once parameters 0..k are.
        let n = a.parameters.len();
        let mut statics_at: Vec<Vec<&LiftedLit>> = vec![Vec::new(); n + 1];
        for l in pre.iter().filter(|l| !fluent[l.predicate as usize]) {
            let depth = l
                .args
                .iter()
                .map(|a| match a {
                    Arg::Param(i) => i + 1,
                    Arg::Obj(_) => 0,
                })
                .max()
                .unwrap_or(0);
            statics_at[depth].push(l);
        }
        let domains: Vec<&[u32]> = a
            .parameters
            .iter()
            .map(|p| objects_of_type[types.get(&p.ty).unwrap_or(0)].as_slice())
            .collect();
        let holds = |l: &LiftedLit, binding: &[u32]| {
            static_facts.contains(&Fact {
                predicate: l.predicate,
                args: bind(&l.args, binding),
            }) == l.positive
        };

        let mut binding = vec![0u32; n];
        // Iterative depth-first enumeration: cursor[k] is the next candidate index for
        // parameter k. Depth 0 checks ground static literals once.
        if !statics_at[0].iter().all(|l| holds(l, &binding)) {
            continue;
        }
        let mut cursor = vec![0usize; n + 1];
        let mut depth = 0usize;
        loop {
            if depth == n {
                let mut g = GroundAction {
                    schema: si as u32,
                    args: binding.clone(),
                    pre_pos: Vec::new(),
                    pre_neg: Vec::new(),
                    add: Vec::new(),
                    del: Vec::new(),
                };
                for l in pre.iter().filter(|l| fluent[l.predicate as usize]) {
                    let f = interner.intern(l.predicate, bind(&l.args, &binding));
                    if l.positive {
                        &mut g.pre_pos
                    } else {
                        &mut g.pre_neg
                    }
                    .push(f);
                }
                for l in &eff {
                    let f = interner.intern(l.predicate, bind(&l.args, &binding));
                    if l.positive { &mut g.add } else { &mut g.del }.push(f);
                }
                for v in [&mut g.pre_pos, &mut g.pre_neg, &mut g.add, &mut g.del] {
                    sort_dedup(v);
                }
                let add = &g.add;
                g.del.retain(|f| add.binary_search(f).is_err());
                let contradictory = g.pre_pos.iter().any(|f| g.pre_neg.binary_search(f).is_ok());
                if !contradictory {
                    if actions.len() >= max_actions {
                        return Err(PlanError::LimitReached {
                            limit: Limit::GroundActions(max_actions),
                            stats: SearchStats::default(),
                        });
                    }
                    actions.push(g);
                }
                if n == 0 {
                    break;
                }
                depth -= 1;
                continue;
            }
            let dom = domains[depth];
            let mut advanced = false;
            while cursor[depth] < dom.len() {
                binding[depth] = dom[cursor[depth]];
                cursor[depth] += 1;
                if statics_at[depth + 1].iter().all(|l| holds(l, &binding)) {
                    advanced = true;
                    break;
                }
            }
            if advanced {
                depth += 1;
                cursor[depth] = 0;
            } else if depth == 0 {
                break;
            } else {
                depth -= 1;
            }
        }
    }

    Ok(prune_unreachable(Task {
        object_names,
        predicate_names,
        schema_names,
        facts: interner.facts,
        actions,
        init,
        goal_pos,
        goal_neg,
        goal_unreachable,
    }))
}

/// Relaxed reachability (no deletes, negative preconditions assumed satisfiable) and
/// renumbering of the facts that survive. See the module comment for why this is sound.
fn prune_unreachable(mut t: Task) -> Task {
    let nf = t.facts.len();
    let mut reached = vec![false; nf];
    let mut queue: Vec<u32> = Vec::new();
    for &f in &t.init {
        reached[f as usize] = true;
        queue.push(f);
    }
    let mut waiting: Vec<usize> = t.actions.iter().map(|a| a.pre_pos.len()).collect();
    let mut pre_of: Vec<Vec<u32>> = vec![Vec::new(); nf];
    for (i, a) in t.actions.iter().enumerate() {
        for &f in &a.pre_pos {
            pre_of[f as usize].push(i as u32);
        }
    }
    let mut enabled = vec![false; t.actions.len()];
    let fire =
        |i: usize, reached: &mut Vec<bool>, queue: &mut Vec<u32>, enabled: &mut Vec<bool>| {
            enabled[i] = true;
            for &g in &t.actions[i].add {
                if !reached[g as usize] {
                    reached[g as usize] = true;
                    queue.push(g);
                }
            }
        };
    for (i, &w) in waiting.iter().enumerate() {
        if w == 0 {
            fire(i, &mut reached, &mut queue, &mut enabled);
        }
    }
    while let Some(f) = queue.pop() {
        for &a in &pre_of[f as usize] {
            let a = a as usize;
            waiting[a] -= 1;
            if waiting[a] == 0 {
                fire(a, &mut reached, &mut queue, &mut enabled);
            }
        }
    }

    let mut new_id = vec![u32::MAX; nf];
    let mut facts = Vec::new();
    for (f, fact) in t.facts.iter().enumerate() {
        if reached[f] {
            new_id[f] = facts.len() as u32;
            facts.push(fact.clone());
        }
    }
    // Unreachable facts are false in every reachable state: a negative precondition or goal
    // on them always holds, a delete of them does nothing.
    let map = |v: &[u32]| -> Vec<u32> {
        v.iter()
            .filter_map(|&f| Some(new_id[f as usize]).filter(|&n| n != u32::MAX))
            .collect()
    };
    let mut actions = Vec::new();
    for (i, a) in t.actions.iter().enumerate() {
        if !enabled[i] {
            continue;
        }
        let g = GroundAction {
            schema: a.schema,
            args: a.args.clone(),
            pre_pos: map(&a.pre_pos),
            pre_neg: map(&a.pre_neg),
            add: map(&a.add),
            del: map(&a.del),
        };
        // Drop actions that can never change a state: every add already required true and
        // every delete already required false.
        let noop = g.add.iter().all(|f| g.pre_pos.binary_search(f).is_ok())
            && g.del.iter().all(|f| g.pre_neg.binary_search(f).is_ok());
        if !noop {
            actions.push(g);
        }
    }
    if t.goal_pos.iter().any(|&f| !reached[f as usize]) {
        t.goal_unreachable = true;
    }
    t.goal_pos = map(&t.goal_pos);
    t.goal_neg = map(&t.goal_neg);
    t.init = map(&t.init);
    t.facts = facts;
    t.actions = actions;
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{parse_domain, parse_problem};

    #[test]
    fn static_pruning_and_reachability() {
        let d = parse_domain(
            "(define (domain d) (:requirements :strips :typing)
  (:types loc obj)
  (:predicates (at ?o - obj ?l - loc) (road ?a - loc ?b - loc))
  (:action go :parameters (?o - obj ?a - loc ?b - loc)
    :precondition (and (at ?o ?a) (road ?a ?b))
    :effect (and (at ?o ?b) (not (at ?o ?a)))))",
        )
        .unwrap();
        let p = parse_problem(
            "(define (problem p) (:domain d)
  (:objects o1 o2 - obj l1 l2 l3 l4 - loc)
  (:init (at o1 l1) (road l1 l2) (road l2 l3) (road l4 l1))
  (:goal (at o1 l3)))",
        )
        .unwrap();
        let t = ground_checked(&d, &p, 1000).unwrap();
        // Only road-connected moves of o1 from reachable places: l1->l2, l2->l3.
        let names: Vec<String> = (0..t.actions.len() as u32)
            .map(|a| t.action_name(a))
            .collect();
        assert_eq!(names, ["(go o1 l1 l2)", "(go o1 l2 l3)"]);
        assert_eq!(t.facts.len(), 3);
        assert!(!t.goal_unreachable);
        assert!(ground_checked(&d, &p, 1).is_err());
    }
}
