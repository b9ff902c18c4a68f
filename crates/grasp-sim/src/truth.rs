//! How the simulator states the ground truth ([`grasp_eval::truth`], the record
//! `truth.json`) in the terms the learner produces.
//!
//! Algorithm 1 (paper III-C) turns a functional relation `<agent, holding, o>` into an
//! action whose preconditions P are the topological relations of `o` (as subject)
//! before, whose add effects are the relations after that were not in P, and whose
//! delete effects are the relations of P absent after. The simulator knows the true
//! before and after of every pick-and-place, so it writes each action the same way:
//! [`TrueAction::pre`], [`TrueAction::add`], [`TrueAction::del`].
//!
//! Per frame it also keeps the noiseless boxes and the true relations (for the dinner
//! table, the QSR relations of the noiseless boxes, computed by the same
//! [`grasp_graph::qsr`] code the learner runs on the noisy ones), so that the tracker,
//! the relation source and the continuous graph can be checked stage by stage.

use grasp_eval::truth::{FrameTruth, ObjectRelation, TrueAction, TrueRelation};

/// Fills the human-readable [`TrueAction::description`], e.g. `hand holding fork: below
/// plate -> left_of plate`.
pub(crate) fn describe(a: &mut TrueAction) {
    let list = |v: &[ObjectRelation]| {
        v.iter()
            .map(|r| format!("{} {}", r.predicate, r.other_class))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let after: Vec<ObjectRelation> = a
        .pre
        .iter()
        .filter(|r| !a.del.contains(r))
        .chain(&a.add)
        .cloned()
        .collect();
    a.description = format!(
        "{} {} {}: {} -> {}",
        a.agent_class,
        a.trigger,
        a.object_class,
        list(&a.pre),
        list(&after)
    );
}

/// The first and last frame of the run of `rel` in `frames` that contains `at`, if
/// `rel` holds at `at`.
pub(crate) fn run_around(frames: &[FrameTruth], rel: &TrueRelation, at: usize) -> Option<[u64; 2]> {
    let has = |k: usize| frames[k].relations.binary_search(rel).is_ok();
    if at >= frames.len() || !has(at) {
        return None;
    }
    let mut a = at;
    while a > 0 && has(a - 1) {
        a -= 1;
    }
    let mut b = at;
    while b + 1 < frames.len() && has(b + 1) {
        b += 1;
    }
    Some([frames[a].frame, frames[b].frame])
}
