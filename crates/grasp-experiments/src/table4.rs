//! Phase II in simulation, the paper's Table IV: learn a demonstration, reproduce it
//! through a policy bank with the paper's skill success rates, retries off and on.

use crate::error::Result;
use crate::pipeline::{action_keys, learn_frames};
use grasp_run::orchestrator::ActionResult;
use grasp_sim::Place;
use serde::Serialize;

/// Seed of the simulated banks' skill outcomes (mixed with each episode's seed).
pub const BANK_SEED: u64 = 11;

/// Table IV's settings.
#[derive(Debug, Clone, Serialize)]
pub struct Table4Config {
    /// Episodes (seeds `0..episodes`) per row.
    pub episodes: u64,
    /// Task lengths (pick-and-places; the paper's "skills").
    pub lengths: Vec<usize>,
    /// Retry settings to compare (0 is the paper's orchestrator).
    pub retries: Vec<u32>,
    /// Concurrent episodes (and runtime worker threads).
    pub jobs: usize,
    /// Every skill always works (isolates perception and orchestration).
    pub perfect_skills: bool,
    /// The table's movable objects (`fork, knife, knife, spoon`: two knives);
    /// `None`: fork, knife, spoon.
    pub objects: Option<Vec<String>>,
}

/// An episode whose task failed: where the objects ended and what each action did.
#[derive(Debug, Clone, Serialize)]
pub struct FailedEpisode {
    /// The demonstration's seed.
    pub seed: u64,
    /// Where the objects ended, by the world's true state.
    pub places: Vec<(String, Option<Place>)>,
    /// The orchestrator's actions.
    pub actions: Vec<ActionResult>,
}

/// One row of the table: a task length with one retry setting.
#[derive(Debug, Clone, Serialize)]
pub struct Table4Row {
    /// Pick-and-places of the task.
    pub length: usize,
    /// Retries per action.
    pub retries: u32,
    /// Episodes run.
    pub episodes: u64,
    /// Episodes whose learned actions were all right.
    pub actions_right: u64,
    /// Episodes that left every object where the demonstration did.
    pub task_success: u64,
    /// Skill calls over all episodes.
    pub skill_calls: u64,
    /// Actions executed on the wrong instance over all episodes (the simulator's
    /// audit: the hand took another object than the one the action was bound to, or
    /// an object of the task moved to another true object).
    pub wrong_instance: u64,
    /// Actions a skill was run for, over all episodes.
    pub targeted: u64,
    /// The episodes whose task failed, in seed order.
    pub failures: Vec<FailedEpisode>,
}

impl Table4Row {
    /// Share of episodes whose learned actions were all right.
    pub fn action_accuracy(&self) -> f64 {
        self.actions_right as f64 / self.episodes as f64
    }
    /// Share of episodes whose task succeeded.
    pub fn success_rate(&self) -> f64 {
        self.task_success as f64 / self.episodes as f64
    }
    /// Skill calls per episode.
    pub fn calls_per_episode(&self) -> f64 {
        self.skill_calls as f64 / self.episodes as f64
    }
}

struct One {
    actions_right: bool,
    task_success: bool,
    skill_calls: u64,
    wrong_instance: u64,
    targeted: u64,
    failure: Option<FailedEpisode>,
}

/// Runs every (length, retries) row in that order on a runtime of `cfg.jobs` threads;
/// `on_row` hears each row as it is done. Each episode has its own simulated bank,
/// seeded from [`BANK_SEED`] and the episode's seed: a bank draws skill outcomes in the
/// order its calls arrive, so a shared one would make the figures depend on `jobs`.
pub fn run(cfg: &Table4Config, on_row: &mut dyn FnMut(&Table4Row)) -> Result<Vec<Table4Row>> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(cfg.jobs.max(1))
        .enable_all()
        .build()?;
    rt.block_on(async {
        let outcomes = if cfg.perfect_skills {
            grasp_sim::OutcomeModel::perfect()
        } else {
            grasp_sim::OutcomeModel::default()
        };
        let mut rows = Vec::new();
        for &n in &cfg.lengths {
            for &retries in &cfg.retries {
                let outcomes = outcomes.clone();
                let objects = cfg.objects.clone();
                let per_seed =
                    crate::par::map_seeds_async(0..cfg.episodes, cfg.jobs, move |seed| {
                        episode(seed, n, retries, outcomes.clone(), objects.clone())
                    })
                    .await?;
                let mut row = Table4Row {
                    length: n,
                    retries,
                    episodes: cfg.episodes,
                    actions_right: 0,
                    task_success: 0,
                    skill_calls: 0,
                    wrong_instance: 0,
                    targeted: 0,
                    failures: Vec::new(),
                };
                for e in per_seed {
                    row.actions_right += e.actions_right as u64;
                    row.task_success += e.task_success as u64;
                    row.skill_calls += e.skill_calls;
                    row.wrong_instance += e.wrong_instance;
                    row.targeted += e.targeted;
                    row.failures.extend(e.failure);
                }
                on_row(&row);
                rows.push(row);
            }
        }
        Ok(rows)
    })
}

async fn episode(
    seed: u64,
    n: usize,
    retries: u32,
    outcomes: grasp_sim::OutcomeModel,
    objects: Option<Vec<String>>,
) -> Result<One> {
    let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
    s.set_actions(n);
    if let Some(o) = &objects {
        s.set_objects(o)?;
    }
    let demo = s.generate(seed)?;
    let truth = demo.truth_keys();
    let mut vocab = demo.vocab.clone();
    let learned = learn_frames(
        demo.frames.iter().cloned(),
        &mut vocab,
        &grasp_learn::LearnConfig::default(),
        &grasp_core::LayerTable::default_table(),
    )?;
    let keys = action_keys(&learned, &vocab);
    let actions_right = grasp_sim::score_demo(&keys, &truth).all_right;
    let model = grasp_learn::ActionModel::build(&learned, &vocab, "dinner");
    let actions =
        grasp_run::TaskAction::from_report(&model.report(&vocab, serde_json::Value::Null));
    let run = grasp_run::RunConfig {
        retries,
        ..Default::default()
    };
    let bank = crate::par::episode_bank(outcomes, BANK_SEED, seed).await?;
    let url = format!("ws://{}", bank.local_addr());
    let e = grasp_sim_robot::episode::reproduce_on(
        &actions,
        &grasp_sim_robot::episode::final_places_of(&demo.truth),
        grasp_sim::WorldConfig::default(),
        seed ^ 0xABCD,
        &url,
        run,
    )
    .await;
    bank.shutdown().await?;
    let e = e?;
    let skill_calls = e.run.actions.iter().map(|x| x.calls.len() as u64).sum();
    let failure = (!e.task_success).then(|| FailedEpisode {
        seed,
        places: e.places.clone(),
        actions: e.run.actions.clone(),
    });
    Ok(One {
        actions_right,
        task_success: e.task_success,
        skill_calls,
        wrong_instance: e.wrong_instance as u64,
        targeted: e.targeted as u64,
        failure,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figures_do_not_depend_on_the_jobs() {
        let cfg = |jobs| Table4Config {
            episodes: 4,
            lengths: vec![2],
            retries: vec![0],
            jobs,
            perfect_skills: false,
            objects: None,
        };
        let counts = |r: &Table4Row| (r.actions_right, r.task_success, r.skill_calls);
        let one = run(&cfg(1), &mut |_| {}).unwrap();
        let three = run(&cfg(3), &mut |_| {}).unwrap();
        assert_eq!(counts(&one[0]), counts(&three[0]));
        assert_eq!(one[0].episodes, 4);
    }
}
