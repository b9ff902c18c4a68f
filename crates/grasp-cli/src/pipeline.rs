//! Glue shared by the subcommands that run Phase I on simulated demonstrations
//! (`demo`, `eval`, `bench sweep`): learn from in-memory frames, and put learned
//! actions in the comparable form of `grasp_sim::score`.

use anyhow::{anyhow, Result};
use grasp_core::{Frame, LayerTable, Triple, Vocab};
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

/// The actions of a `report.json` written by `grasp learn`, at class level.
pub fn report_keys(report: &serde_json::Value) -> Result<Vec<ActionKey>> {
    let objects = &report["objects"];
    let class = |name: &serde_json::Value| -> Result<String> {
        let n = name
            .as_str()
            .ok_or_else(|| anyhow!("report: object name is not a string"))?;
        Ok(objects[n]["class"]
            .as_str()
            .map(str::to_owned)
            .unwrap_or_else(|| n.rsplit_once('_').map_or(n, |x| x.0).to_owned()))
    };
    let rel = |v: &serde_json::Value| -> Result<Vec<(String, String)>> {
        v.as_array()
            .ok_or_else(|| anyhow!("report: expected an array of relations"))?
            .iter()
            .map(|t| {
                Ok((
                    t["predicate"].as_str().unwrap_or_default().to_owned(),
                    class(&t["object"])?,
                ))
            })
            .collect()
    };
    report["actions"]
        .as_array()
        .ok_or_else(|| anyhow!("report: no \"actions\" array"))?
        .iter()
        .map(|a| {
            let tr = &a["trigger"];
            Ok(ActionKey::new(
                tr["predicate"].as_str().unwrap_or_default(),
                &class(&tr["object"])?,
                rel(&a["pre"])?,
                rel(&a["add"])?,
                rel(&a["del"])?,
            ))
        })
        .collect()
}
