//! Phase I accuracy on simulated demonstrations: precision, recall and action accuracy
//! over seeds per task length, and the noise sweep (one kind of noise scaled until
//! precision or recall fall below 0.9).

use crate::error::Result;
use crate::pipeline::{action_keys, learn_frames};
use grasp_core::LayerTable;
use grasp_eval::{ActionKey, DemoScore, Tally};
use grasp_learn::LearnConfig;
use grasp_sim::{NoiseConfig, ScenarioConfig};
use serde::Serialize;
use std::ops::Range;

/// One demonstration that was not all right: its score, true and learned actions.
#[derive(Debug, Clone, Serialize)]
pub struct Miss {
    /// The demonstration's seed.
    pub seed: u64,
    /// Its score.
    pub score: DemoScore,
    /// The true actions, in order.
    pub truth: Vec<ActionKey>,
    /// The learned actions: first frame, last frame, action.
    pub learned: Vec<(u64, u64, ActionKey)>,
}

/// The scores of a range of seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Scored {
    /// The pooled counts.
    pub tally: Tally,
    /// The demonstrations that were not all right, in seed order.
    pub misses: Vec<Miss>,
}

/// Learns and scores the demonstrations of `scenario` with `seeds`, on `jobs` threads.
///
/// # Errors
///
/// [`Error`](crate::Error) when a demonstration cannot be simulated, learned or scored.
pub fn score_scenario(
    scenario: &ScenarioConfig,
    seeds: Range<u64>,
    config: &LearnConfig,
    jobs: usize,
) -> Result<Scored> {
    let table = LayerTable::default_table();
    let per_seed = crate::par::map_seeds(seeds, jobs, |seed| -> Result<_> {
        let demo = scenario.generate(seed)?;
        let truth = demo.truth_keys();
        let mut vocab = demo.vocab.clone();
        let learned = learn_frames(demo.frames, &mut vocab, config, &table)?;
        let keys = action_keys(&learned, &vocab);
        let score = grasp_eval::score_demo(&keys, &truth);
        let miss = (!score.all_right).then(|| Miss {
            seed,
            score: score.clone(),
            truth,
            learned: learned
                .actions
                .iter()
                .zip(keys)
                .map(|(a, k)| (a.start_frame, a.end_frame, k))
                .collect(),
        });
        Ok((score, miss))
    })?;
    let mut tally = Tally::default();
    let mut misses = Vec::new();
    for (score, miss) in per_seed {
        tally.add(&score);
        misses.extend(miss);
    }
    Ok(Scored { tally, misses })
}

/// The sweep's settings.
#[derive(Debug, Clone)]
pub struct SweepConfig {
    /// The scenario at default noise (its task length is set per row).
    pub scenario: ScenarioConfig,
    /// Seeds per row: `0..seeds`.
    pub seeds: u64,
    /// Phase I parameters.
    pub learn: LearnConfig,
    /// Worker threads.
    pub jobs: usize,
}

/// Phase I figures for one task length.
#[derive(Debug, Clone, Serialize)]
pub struct LengthRow {
    /// Pick-and-places per demonstration.
    pub length: usize,
    /// The scores of its seeds.
    pub scored: Scored,
}

/// Scores `cfg.seeds` demonstrations with `length` pick-and-places.
///
/// # Errors
///
/// Those of [`score_scenario`].
pub fn length(cfg: &SweepConfig, length: usize) -> Result<LengthRow> {
    let mut s = cfg.scenario.clone();
    s.set_actions(length);
    let scored = score_scenario(&s, 0..cfg.seeds, &cfg.learn, cfg.jobs)?;
    Ok(LengthRow { length, scored })
}

/// One kind of noise the sweep scales: its name, how to set it and its default level.
#[derive(Clone, Copy)]
pub struct Knob {
    /// What is scaled, as the table names it.
    pub name: &'static str,
    /// Sets the level on a noise configuration.
    pub set: fn(&mut NoiseConfig, f64),
    /// The level the sweep starts from (factor 1).
    pub default: f64,
}

impl std::fmt::Debug for Knob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Knob")
            .field("name", &self.name)
            .field("default", &self.default)
            .finish()
    }
}

/// The kinds of noise of the sweep, in the table's order.
pub const KNOBS: [Knob; 5] = [
    Knob {
        name: "jitter px (+2% of size)",
        set: |n, x| n.jitter_px = x,
        default: 1.5,
    },
    Knob {
        name: "miss probability",
        set: |n, x| n.miss_prob = x,
        default: 0.03,
    },
    Knob {
        name: "occlusion starts / frame",
        set: |n, x| n.occlusion_prob = x,
        default: 0.003,
    },
    Knob {
        name: "false positives / frame",
        set: |n, x| n.false_positive_rate = x,
        default: 0.05,
    },
    Knob {
        name: "fork/spoon confusion",
        set: |n, x| {
            for c in &mut n.confusions {
                c.prob = x;
            }
        },
        default: 0.02,
    },
];

/// The factors of the default level the sweep tries, in order.
pub const FACTORS: [f64; 6] = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0];

/// Precision and recall below this end a knob's sweep.
pub const BREAK: f64 = 0.9;

/// One noise level's figures.
#[derive(Debug, Clone, Serialize)]
pub struct LevelRow {
    /// The noise level.
    pub level: f64,
    /// The scores of its seeds.
    pub scored: Scored,
}

/// One kind of noise scaled up.
#[derive(Debug, Clone, Serialize)]
pub struct KnobRow {
    /// The kind of noise.
    pub name: &'static str,
    /// The levels tried, in order.
    pub levels: Vec<LevelRow>,
    /// The first level at which precision or recall fell below [`BREAK`], if any.
    pub broke_at: Option<f64>,
    /// The highest level of the sweep (the default times the last factor).
    pub max_level: f64,
}

/// Scales `knob` (the rest of the noise at default) over [`FACTORS`] with
/// `length` pick-and-places until precision or recall fall below [`BREAK`].
///
/// # Errors
///
/// Those of [`score_scenario`].
pub fn noise_knob(cfg: &SweepConfig, knob: &Knob, length: usize) -> Result<KnobRow> {
    let mut levels = Vec::new();
    let mut broke_at = None;
    for factor in FACTORS {
        let level = knob.default * factor;
        let mut s = cfg.scenario.clone();
        s.set_actions(length);
        (knob.set)(s.noise_mut(), level);
        let scored = score_scenario(&s, 0..cfg.seeds, &cfg.learn, cfg.jobs)?;
        let t = &scored.tally;
        let broke = t.precision() < BREAK || t.recall() < BREAK;
        levels.push(LevelRow { level, scored });
        if broke {
            broke_at = Some(level);
            break;
        }
    }
    Ok(KnobRow {
        name: knob.name,
        levels,
        broke_at,
        max_level: knob.default * FACTORS[FACTORS.len() - 1],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_numbers_do_not_depend_on_the_threads() {
        let cfg = |jobs| SweepConfig {
            scenario: ScenarioConfig::from_name("dinner").unwrap(),
            seeds: 3,
            learn: LearnConfig::default(),
            jobs,
        };
        let one = length(&cfg(1), 2).unwrap();
        let three = length(&cfg(3), 2).unwrap();
        assert_eq!(one.scored.tally, three.scored.tally);
        assert_eq!(one.scored.tally.demos, 3);
    }
}
