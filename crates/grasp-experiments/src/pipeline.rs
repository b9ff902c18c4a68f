//! Phase I on simulated demonstrations, shared by the drivers and by `grasp demo`: learn
//! from in-memory frames, put learned actions in the comparable form of
//! `grasp_eval::action_score`, and learn one domain from several demonstrations.

use grasp_core::{Frame, LayerTable, Triple, Vocab};
use grasp_eval::ActionKey;
use grasp_learn::{LearnConfig, Learned, Pipeline, PipelineError};

/// Runs the whole of Phase I (alpha, tracking, relations, both graphs, Algorithm 1)
/// over `frames`, through the one [`Pipeline`] every front end drives.
///
/// # Errors
/// A frame the learner rejects.
pub fn learn_frames(
    frames: impl IntoIterator<Item = Frame>,
    vocab: &mut Vocab,
    config: &LearnConfig,
    table: &LayerTable,
) -> Result<Learned, PipelineError> {
    let mut p = Pipeline::new(config.clone(), table.clone());
    for mut f in frames {
        p.push(&mut f, vocab)?;
    }
    Ok(p.finish(vocab)?.learned)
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

/// Learns one domain from the dinner-table demonstrations of `seeds` with `n`
/// pick-and-places each (merged SAM-style when more than one), in one vocabulary;
/// returns it with the ground truth of the first demonstration.
///
/// # Errors
///
/// [`Error::Sim`](crate::Error::Sim) when a demonstration cannot be simulated, [`Error::Pipeline`](crate::Error::Pipeline) when Phase I
/// rejects one of its frames.
pub fn learn_domain(
    seeds: &[u64],
    n: usize,
) -> crate::error::Result<(grasp_plan::Domain, grasp_sim::GroundTruth)> {
    learn_domain_on(seeds, n, None)
}

/// [`learn_domain`] on a table with the movable objects `objects` (`None`: fork,
/// knife, spoon).
///
/// # Errors
///
/// Those of [`learn_domain`], and [`Error::Sim`](crate::Error::Sim) for a bad object list.
pub fn learn_domain_on(
    seeds: &[u64],
    n: usize,
    objects: Option<&[String]>,
) -> crate::error::Result<(grasp_plan::Domain, grasp_sim::GroundTruth)> {
    let mut vocab = Vocab::default();
    let mut demos = Vec::new();
    let mut first_truth = None;
    for &seed in seeds {
        let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
        s.set_actions(n);
        if let Some(o) = objects {
            s.set_objects(o)?;
        }
        let demo = s.generate(seed)?;
        // one vocabulary for all: re-intern the demo's names
        let mut v = std::mem::take(&mut vocab);
        if v.classes.is_empty() {
            v = demo.vocab.clone();
        }
        let frames: Vec<Frame> = demo
            .frames
            .iter()
            .map(|f| {
                let mut f = f.clone();
                for o in &mut f.objects {
                    o.class = v.classes.intern(demo.vocab.class_name(o.class));
                }
                f
            })
            .collect();
        demos.push(learn_frames(
            frames,
            &mut v,
            &LearnConfig::default(),
            &LayerTable::default_table(),
        )?);
        vocab = v;
        first_truth.get_or_insert(demo.truth);
    }
    let model = grasp_learn::ActionModel::build_many(
        &demos,
        &vocab,
        "dinner",
        grasp_learn::model::Merge::Sam,
    );
    Ok((model.domain, first_truth.expect("a demo")))
}
