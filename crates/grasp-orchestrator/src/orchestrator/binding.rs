//! Object binding (paper III-D: the policy acts on the instance the action means):
//! each object an action names is bound to one tracked instance of the live graph,
//! once per action, and the binding holds through the action's skills and for later
//! actions naming the same object.
//!
//! The first time, among the live nodes of its class, the one under which most of
//! the action's preconditions `P` about it hold (the knife below the plate, not the
//! one already right of it), not bound to another of the action's or the run's
//! objects, then the longest-lived (a false detection makes a short-lived node).
//! Objects stay where the robot leaves them, so a tracker that swaps two knives' ids
//! is caught by where each was left ([`Bindings::follow_swaps`],
//! [`Bindings::note_places`]).
//!
//! **Static objects** (containers, fixtures, destinations: a compartment the action
//! puts something into has no precondition that tells it from the others) are bound
//! first, and by what the demonstration recorded of them: by the perception's own id
//! when the demonstration's ids were the input's ([`ObjectRecord::id_given`]) and the
//! live frames carry ids too (the live node of that id and class); else by where they
//! were ([`ObjectRecord::bbox`]: the live node of the class nearest the demonstrated
//! box); else as any object, by class and preconditions, and when that leaves several
//! live nodes of the class to choose from, a [`BindingWarning`] names the ambiguity.

use super::check::Scene;
use crate::env::{BoundParam, SkillTarget};
use crate::task::TaskAction;
use grasp_core::NodeId;
use grasp_domain::{Atom, ObjectKind, ObjectRecord};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// Something the binding of a task's objects to live instances could not settle.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "warning", rename_all = "snake_case")]
pub enum BindingWarning {
    /// A static object of the task (a destination container, say) is bound by class
    /// alone: several live nodes of its class, and neither a perception id, nor a
    /// demonstrated box, nor a precondition of its action tells which one the
    /// demonstration meant. Re-learn with a perception that gives ids, or with a
    /// grasp that records boxes in `report.json`.
    AmbiguousByClass {
        /// The object's name in the task (`bin_10`).
        name: String,
        /// Its class (`bin`).
        class: String,
        /// The live nodes of that class it could stand for.
        candidates: Vec<NodeId>,
    },
}

impl std::fmt::Display for BindingWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BindingWarning::AmbiguousByClass {
                name,
                class,
                candidates,
            } => {
                let ids: Vec<String> = candidates.iter().map(|c| c.to_string()).collect();
                write!(
                    f,
                    "{name} is bound by class alone: {} live {class} objects (nodes {}) and \
                     no perception id, demonstrated box or precondition tells which one the \
                     demonstration meant",
                    candidates.len(),
                    ids.join(", ")
                )
            }
        }
    }
}

/// How far an object's box centre may seem to move while nothing moves it (pixels;
/// detection jitter is a few, objects lie 45 apart or more).
const DRIFT_PX: f64 = 20.0;

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

/// The run's bindings of object names to live nodes.
#[derive(Debug, Default)]
pub(crate) struct Bindings {
    /// Object name -> the live node it is bound to, kept across actions.
    bound: BTreeMap<String, NodeId>,
    /// The names the current action bound afresh (forgotten if it is skipped).
    fresh: BTreeSet<String>,
    /// Object name -> the centre of its box when the robot last left it: objects
    /// stay where the robot leaves them, so a tracker that swaps two knives' ids is
    /// caught.
    left_at: BTreeMap<String, (f64, f64)>,
    /// The ambiguities found so far, each object once.
    warnings: Vec<BindingWarning>,
}

/// The centre of a box `[x1, y1, x2, y2]`.
fn box_centre(b: &[f64; 4]) -> (f64, f64) {
    ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0)
}

/// Whether a positive precondition of `action` relates `name` to another object
/// (which then tells its instance apart: the bin the object is in).
fn named_by_preconditions(action: &TaskAction, name: &str) -> bool {
    action
        .pre
        .iter()
        .any(|a| a.args.iter().any(|x| x == name) && a.args.iter().any(|x| x != name))
}

impl Bindings {
    /// The live node each object name is bound to so far.
    pub(crate) fn map(&self) -> &BTreeMap<String, NodeId> {
        &self.bound
    }

    /// Binds an object name to a live node for the actions that follow.
    pub(crate) fn bind(&mut self, name: String, node: NodeId) {
        self.bound.insert(name, node);
    }

    /// A new action starts: no name is fresh.
    pub(crate) fn begin_action(&mut self) {
        self.fresh.clear();
    }

    /// Forgets the bindings the current action made.
    pub(crate) fn unbind_fresh(&mut self) {
        for n in std::mem::take(&mut self.fresh) {
            self.bound.remove(&n);
        }
    }

    /// Makes the current action's bindings part of the run.
    pub(crate) fn keep_fresh(&mut self) {
        self.fresh.clear();
    }

    /// The nodes bound to names other than `name` that are still live.
    fn taken_by_others(&self, scene: &Scene, name: &str) -> BTreeSet<NodeId> {
        self.bound
            .iter()
            .filter(|(n, &id)| n.as_str() != name && scene.is_live(id))
            .map(|(_, &id)| id)
            .collect()
    }

    /// The ambiguities found so far ([`BindingWarning`]), each object once, in the
    /// order found.
    pub(crate) fn warnings(&self) -> &[BindingWarning] {
        &self.warnings
    }

    /// The live node a static object stands for by what the demonstration recorded
    /// of it (see the module doc): the node of its perception id, else the node of
    /// `pool` nearest its demonstrated box, not one of `taken`.
    fn static_node(
        scene: &Scene,
        rec: &ObjectRecord,
        live_ids: bool,
        pool: &[(u64, NodeId)],
        taken: &BTreeSet<NodeId>,
    ) -> Option<NodeId> {
        if rec.id_given && live_ids && scene.is_live(rec.id) && scene.is_of(rec.id, &rec.class) {
            return Some(rec.id);
        }
        let at = box_centre(rec.bbox.as_ref()?);
        pool.iter()
            .filter(|(_, id)| !taken.contains(id))
            .filter_map(|&(_, id)| Some((id, dist(scene.centre(id)?, at))))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    }

    /// Notes the static objects of `action` not bound yet that would be bound by
    /// class alone among several live nodes ([`BindingWarning::AmbiguousByClass`]);
    /// `live_ids`: the live frames carry the perception's own ids. Each object is
    /// noted once.
    pub(crate) fn note_ambiguities(&mut self, scene: &Scene, action: &TaskAction, live_ids: bool) {
        for (name, rec) in &action.objects {
            if rec.kind != ObjectKind::Static
                || self.bound.get(name).is_some_and(|&id| scene.is_live(id))
                || self.warnings.iter().any(|w| match w {
                    BindingWarning::AmbiguousByClass { name: n, .. } => n == name,
                })
            {
                continue;
            }
            let c = Self::candidates(scene, name, action);
            if c.len() < 2
                || rec.bbox.is_some()
                || (rec.id_given && live_ids && c.iter().any(|&(_, id)| id == rec.id))
                || named_by_preconditions(action, name)
            {
                continue;
            }
            self.warnings.push(BindingWarning::AmbiguousByClass {
                name: name.clone(),
                class: rec.class.clone(),
                candidates: c.iter().map(|&(_, id)| id).collect(),
            });
        }
    }

    /// The live nodes of an action's object's class, longest-lived first.
    fn candidates(scene: &Scene, name: &str, action: &TaskAction) -> Vec<(u64, NodeId)> {
        scene.candidates(action.class_of(name))
    }

    /// The live node standing for an action's object now: its binding while that
    /// node is live; otherwise the longest-lived live node of its class not bound to
    /// another object (any, if all are), without binding it (the bound node may
    /// come back into view).
    pub(crate) fn node(&self, scene: &Scene, name: &str, action: &TaskAction) -> Option<NodeId> {
        if let Some(&id) = self.bound.get(name) {
            if scene.is_live(id) {
                return Some(id);
            }
        }
        let c = Self::candidates(scene, name, action);
        let taken = self.taken_by_others(scene, name);
        c.iter()
            .find(|(_, id)| !taken.contains(id))
            .or(c.first())
            .map(|&(_, id)| id)
    }

    /// The literals that do not hold now ([`Scene::unmet`]), with the action's
    /// objects standing for their nodes.
    pub(crate) fn unmet(
        &self,
        scene: &Scene,
        lits: &[(Atom, bool)],
        action: &TaskAction,
    ) -> Vec<String> {
        scene.unmet(lits, |n| self.node(scene, n, action))
    }

    /// Binds each object of `action` not bound to a live node yet (see the module
    /// doc): agents and static objects first, so that the movable objects' relations
    /// to them can be checked. `live_ids`: the live frames carry the perception's own
    /// ids (a static object may be bound by its demonstrated id).
    pub(crate) fn bind_action(&mut self, scene: &Scene, action: &TaskAction, live_ids: bool) {
        self.note_ambiguities(scene, action, live_ids);
        let mut names: Vec<(&String, ObjectKind)> =
            action.objects.iter().map(|(n, o)| (n, o.kind)).collect();
        names.sort_by_key(|&(n, k)| (k == ObjectKind::Movable, n.clone()));
        for (name, kind) in names {
            if self.bound.get(name).is_some_and(|&id| scene.is_live(id)) {
                continue;
            }
            let Some(now) = scene.graph().frame() else {
                return;
            };
            let recent = scene.recent();
            let c = Self::candidates(scene, name, action);
            // Established nodes (seen for a second) before fresh ones: a false
            // detection makes a short-lived node.
            let established: Vec<(u64, NodeId)> = c
                .iter()
                .copied()
                .filter(|&(first, _)| first + recent <= now)
                .collect();
            let pool = if established.is_empty() {
                c
            } else {
                established
            };
            let taken = self.taken_by_others(scene, name);
            if kind == ObjectKind::Static {
                let rec = &action.objects[name];
                if let Some(id) = Self::static_node(scene, rec, live_ids, &pool, &taken) {
                    self.bound.insert(name.clone(), id);
                    self.fresh.insert(name.clone());
                    continue;
                }
            }
            let about: Vec<&Atom> = action
                .pre
                .iter()
                .filter(|a| a.args.iter().any(|x| x == name))
                .collect();
            // How many of them would hold with `name` bound to `id`.
            let score = |id: NodeId| -> usize {
                about
                    .iter()
                    .filter(|a| {
                        scene.holds(a, |n| {
                            if n == name {
                                Some(id)
                            } else {
                                self.node(scene, n, action)
                            }
                        })
                    })
                    .count()
            };
            let best = pool
                .iter()
                .map(|&(first, id)| (std::cmp::Reverse(score(id)), taken.contains(&id), first, id))
                .min()
                .map(|t| t.3);
            if let Some(id) = best {
                self.bound.insert(name.clone(), id);
                self.fresh.insert(name.clone());
            }
        }
    }

    /// The live candidate of `name`'s class nearest `at`, within [`DRIFT_PX`].
    fn near(scene: &Scene, name: &str, action: &TaskAction, at: (f64, f64)) -> Option<NodeId> {
        Self::candidates(scene, name, action)
            .into_iter()
            .filter_map(|(_, id)| Some((id, dist(scene.centre(id)?, at))))
            .filter(|&(_, d)| d <= DRIFT_PX)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    }

    /// Before an action: an object whose node left the place the robot last left it
    /// at, while a live node of its class is there, is that node (the tracker
    /// swapped two ids).
    pub(crate) fn follow_swaps(&mut self, scene: &Scene, action: &TaskAction) {
        for (name, rec) in &action.objects {
            let (Some(&at), Some(&id)) = (self.left_at.get(name), self.bound.get(name)) else {
                continue;
            };
            if self
                .same_class_names(scene, name, &rec.class, true)
                .is_empty()
            {
                continue; // the only one of its class: nothing to swap with
            }
            if scene.centre(id).is_some_and(|c| dist(c, at) <= DRIFT_PX) {
                continue;
            }
            if let Some(other) = Self::near(scene, name, action, at) {
                self.bound.insert(name.clone(), other);
            }
        }
    }

    /// After an action: where the robot left its objects. The moved object (the
    /// trigger's) is the live node of its class away from where the others of its
    /// class were left, its bound node first (a tracker may have swapped ids while
    /// it was carried past another); the others did not move.
    pub(crate) fn note_places(&mut self, scene: &Scene, action: &TaskAction) {
        let moved = action.trigger.object().map(str::to_owned);
        for (name, rec) in &action.objects {
            if rec.kind != ObjectKind::Movable
                || Some(name) == moved.as_ref()
                || self.left_at.contains_key(name)
            {
                continue;
            }
            if let Some(c) = self.bound.get(name).and_then(|&id| scene.centre(id)) {
                self.left_at.insert(name.clone(), c);
            }
        }
        let Some(m) = moved else { return };
        let Some(class) = action.class_of(&m).map(str::to_owned) else {
            return;
        };
        let others: Vec<(f64, f64)> = self
            .same_class_names(scene, &m, &class, false)
            .iter()
            .filter_map(|n| self.left_at.get(n).copied())
            .collect();
        let bound = self.bound.get(&m).copied();
        if others.is_empty() {
            // the only one of its class: its node is where it was left
            if let Some(c) = bound.and_then(|id| scene.centre(id)) {
                self.left_at.insert(m, c);
            }
            return;
        }
        let away = |id: NodeId| {
            scene
                .centre(id)
                .is_some_and(|c| others.iter().all(|&o| dist(c, o) > DRIFT_PX))
        };
        let pick = bound
            .filter(|&id| scene.is_live(id) && away(id))
            .or_else(|| {
                Self::candidates(scene, &m, action)
                    .into_iter()
                    .map(|(_, id)| id)
                    .find(|&id| away(id))
            });
        if let Some(id) = pick.or(bound) {
            self.bound.insert(m.clone(), id);
            if let Some(c) = scene.centre(id) {
                self.left_at.insert(m, c);
            }
        }
    }

    /// The other bound names whose node is of `class`; with `same_node` false, not
    /// those bound to `name`'s own node (two names of one instance are one object).
    fn same_class_names(
        &self,
        scene: &Scene,
        name: &str,
        class: &str,
        same_node: bool,
    ) -> Vec<String> {
        let own = self.bound.get(name).copied();
        self.bound
            .iter()
            .filter(|(n, &id)| n.as_str() != name && (same_node || Some(id) != own))
            .filter(|(_, &id)| scene.is_of(id, class))
            .map(|(n, _)| n.clone())
            .collect()
    }

    /// The instance the action's moved object (the trigger's object) is bound to,
    /// for skill `skill` of the action at `index`: its node while the graph keeps it
    /// (out of view for a moment, its latest box is where it was last seen), else
    /// the one standing for it now.
    pub(crate) fn target(
        &self,
        scene: &Scene,
        index: usize,
        skill: &str,
        action: &TaskAction,
    ) -> Option<SkillTarget> {
        let name = action.trigger.object()?;
        let g = scene.graph();
        let id = self
            .bound
            .get(name)
            .copied()
            .filter(|&id| g.node(id).is_some())
            .or_else(|| self.node(scene, name, action))?;
        let n = g.node(id)?;
        Some(SkillTarget {
            action: index,
            skill: skill.to_owned(),
            name: name.to_owned(),
            class: action.class_of(name)?.to_owned(),
            node: id,
            bbox: n.bbox.to_array(),
            params: Vec::new(),
        })
    }

    /// The instance an object of the action stands for, as a skill's parameter
    /// `param` is told it: its bound node while the graph keeps it (its latest box),
    /// else the one standing for it now, else none.
    pub(crate) fn param(
        &self,
        scene: &Scene,
        param: &str,
        name: &str,
        action: &TaskAction,
    ) -> BoundParam {
        let g = scene.graph();
        let node = self
            .bound
            .get(name)
            .copied()
            .filter(|&id| g.node(id).is_some())
            .or_else(|| self.node(scene, name, action));
        BoundParam {
            param: param.to_owned(),
            name: name.to_owned(),
            class: action.class_of(name).unwrap_or_default().to_owned(),
            node,
            bbox: node.and_then(|id| g.node(id)).map(|n| n.bbox.to_array()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::orchestrator::check::tests::Live;
    use grasp_domain::ObjectRecord;

    /// `hand_1` moves `knife` from `from` to `to` of `plate_2` (names of the
    /// demonstration: the live ids differ).
    fn action(knife: &str, from: &str, to: &str) -> TaskAction {
        let rec = |id, class: &str, kind| ObjectRecord::new(id, class, kind);
        let at = |p: &str| Atom::binary(p, knife, "plate_2");
        TaskAction {
            trigger: Atom::binary("holding", "hand_1", knife),
            pre: vec![at(from)],
            add: vec![at(to)],
            del: vec![at(from)],
            objects: [
                ("hand_1".into(), rec(1, "hand", ObjectKind::Agent)),
                (knife.into(), rec(4, "knife", ObjectKind::Movable)),
                ("plate_2".into(), rec(2, "plate", ObjectKind::Static)),
            ]
            .into_iter()
            .collect(),
        }
    }

    /// Knife 3 (seen first, so the longest-lived) right of the plate, knife 5 below
    /// it; both established (seen for more than a second).
    fn two_knives() -> Live {
        let mut live = Live::new();
        live.see(
            5,
            &[(1, "hand", 0.0), (3, "knife", 100.0), (2, "plate", 200.0)],
            &[(3, "right_of", 2)],
        );
        live.see(
            20,
            &[
                (1, "hand", 0.0),
                (3, "knife", 100.0),
                (2, "plate", 200.0),
                (5, "knife", 300.0),
            ],
            &[(3, "right_of", 2), (5, "below", 2)],
        );
        live
    }

    fn bound(b: &Bindings) -> Vec<(&str, NodeId)> {
        b.map().iter().map(|(n, &id)| (n.as_str(), id)).collect()
    }

    #[test]
    fn of_two_knives_the_action_binds_the_one_its_preconditions_hold_of() {
        let live = two_knives();
        let mut b = Bindings::default();
        let below = action("knife_4", "below", "right_of");
        b.bind_action(&live.scene(), &below, false);
        assert_eq!(bound(&b), [("hand_1", 1), ("knife_4", 5), ("plate_2", 2)]);
        assert!(b
            .unmet(&live.scene(), &[(below.pre[0].clone(), true)], &below)
            .is_empty());
        // the skill acts on that knife: its node and box
        let t = b.target(&live.scene(), 0, "pick_knife", &below).unwrap();
        assert_eq!(
            (t.name.as_str(), t.class.as_str(), t.node),
            ("knife_4", "knife", 5)
        );
        assert_eq!(t.bbox, [300.0, 100.0, 320.0, 140.0]);
        // the preconditions of another action point at the other knife
        let mut b = Bindings::default();
        b.bind_action(
            &live.scene(),
            &action("knife_4", "right_of", "left_of"),
            false,
        );
        assert_eq!(b.map()["knife_4"], 3);
        // none holding of either: the longest-lived
        let mut b = Bindings::default();
        b.bind_action(
            &live.scene(),
            &action("knife_4", "inside", "left_of"),
            false,
        );
        assert_eq!(b.map()["knife_4"], 3);
    }

    #[test]
    fn a_binding_is_kept_across_actions_and_forgotten_when_its_action_is_skipped() {
        let live = two_knives();
        let s = live.scene();
        let mut b = Bindings::default();
        b.begin_action();
        b.bind_action(&s, &action("knife_4", "right_of", "left_of"), false);
        b.keep_fresh();
        assert_eq!(b.map()["knife_4"], 3);
        // a later action naming knife_4 acts on knife 3, although its preconditions
        // hold of knife 5 (and then are not met)
        let below = action("knife_4", "below", "right_of");
        b.begin_action();
        b.bind_action(&s, &below, false);
        assert_eq!(b.map()["knife_4"], 3);
        assert_eq!(
            b.unmet(&s, &[(below.pre[0].clone(), true)], &below),
            ["below(knife_4, plate_2)"]
        );
        // another knife of the run whose preconditions hold of neither does not take
        // knife 3, the longest-lived
        b.bind_action(&s, &action("knife_6", "inside", "right_of"), false);
        assert_eq!(b.map()["knife_6"], 5);
        // that action is skipped: knife_6 is forgotten, knife_4 kept
        b.unbind_fresh();
        assert_eq!(bound(&b), [("hand_1", 1), ("knife_4", 3), ("plate_2", 2)]);
        // a skipped first action leaves nothing bound
        let mut b = Bindings::default();
        b.begin_action();
        b.bind_action(&s, &below, false);
        b.unbind_fresh();
        assert!(b.map().is_empty());
    }

    #[test]
    fn a_binding_follows_the_object_when_the_tracker_swaps_two_ids() {
        let mut live = two_knives();
        let mut b = Bindings::default();
        let first = action("knife_4", "below", "right_of");
        let second = action("knife_6", "right_of", "left_of");
        for a in [&first, &second] {
            b.begin_action();
            b.bind_action(&live.scene(), a, false);
            b.keep_fresh();
            b.note_places(&live.scene(), a);
        }
        assert_eq!((b.map()["knife_4"], b.map()["knife_6"]), (5, 3));
        // nothing moved, but the tracker swapped the knives' ids
        live.see(
            5,
            &[
                (1, "hand", 0.0),
                (5, "knife", 100.0),
                (2, "plate", 200.0),
                (3, "knife", 300.0),
            ],
            &[],
        );
        let third = action("knife_4", "below", "left_of");
        b.follow_swaps(&live.scene(), &third);
        assert_eq!(b.map()["knife_4"], 3);
    }
}
