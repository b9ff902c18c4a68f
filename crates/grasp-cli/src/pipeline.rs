//! Glue shared by the subcommands that run Phase I on simulated demonstrations
//! (`demo`, `eval`, `bench sweep`): learn from in-memory frames, and put learned
//! actions in the comparable form of `grasp_sim::score`.

use anyhow::Result;
use grasp_core::{Frame, LayerTable, Triple, Vocab};
use grasp_domain::Report;
use grasp_learn::{LearnConfig, Learned, Learner};
use grasp_sim::ActionKey;

/// Runs the whole of Phase I (alpha, tracking, relations, both graphs, Algorithm 1)
/// over `frames`.
pub fn learn_frames(
    frames: impl IntoIterator<Item = Frame>,
    vocab: &mut Vocab,
    config: &LearnConfig,
    table: &LayerTable,
) -> Result<Learned> {
    let mut l = Learner::new(config.clone(), table.clone());
    for f in frames {
        l.push(f, vocab)?;
    }
    Ok(l.finish())
}

/// The learned actions at class level (`knife below plate -> knife right_of plate`),
/// as the simulator's ground truth states them.
pub fn action_keys(learned: &Learned, vocab: &Vocab) -> Vec<ActionKey> {
    let class = |id| {
        learned
            .classes
            .get(&id)
            .map_or("unknown", |&c| vocab.class_name(c))
            .to_owned()
    };
    let rel = |v: &[Triple]| {
        v.iter()
            .map(|t| {
                (
                    vocab.predicate_name(t.predicate).to_owned(),
                    class(t.object),
                )
            })
            .collect::<Vec<_>>()
    };
    learned
        .actions
        .iter()
        .map(|a| {
            ActionKey::new(
                vocab.predicate_name(a.trigger.predicate),
                &class(a.trigger.object),
                rel(&a.pre),
                rel(&a.add),
                rel(&a.del),
            )
        })
        .collect()
}

/// The actions of a report written by `grasp learn`, at class level.
pub fn report_keys(report: &Report) -> Vec<ActionKey> {
    // Report::from_json checked that every object named is in the table.
    let class = |name: &str| {
        report
            .objects
            .get(name)
            .map_or("unknown", |o| o.class.as_str())
    };
    let rel = |v: &[grasp_domain::Atom]| {
        v.iter()
            .map(|t| (t.predicate.clone(), class(t.object().unwrap_or_default())))
            .collect::<Vec<_>>()
    };
    report
        .actions
        .iter()
        .map(|r| {
            let a = &r.action;
            ActionKey::new(
                &a.trigger.predicate,
                class(a.trigger.object().unwrap_or_default()),
                rel(&a.pre),
                rel(&a.add),
                rel(&a.del),
            )
        })
        .collect()
}
