//! Phase II in simulation, the paper's Table IV: learn a demonstration, reproduce it
//! through a policy bank with the paper's skill success rates, retries off and on.

use crate::error::{Error, Result};
use crate::pipeline::{action_keys, learn_frames};
use grasp_run::orchestrator::ActionResult;
use grasp_sim::Place;
use serde::Serialize;
use std::net::SocketAddr;

/// Seed of the simulated bank's skill outcomes.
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
    failure: Option<FailedEpisode>,
}

/// Runs every (length, retries) row in that order against one simulated bank on a
/// runtime of `cfg.jobs` threads; `on_row` hears each row as it is done.
///
/// The bank draws each skill call's outcome from a counter shared by all connections,
/// so with more than one job the outcomes depend on the order the calls arrive in.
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
        let handle = grasp_sim_robot::episode::serve_sim_bank(
            outcomes,
            BANK_SEED,
            SocketAddr::from(([127, 0, 0, 1], 0)),
        )
        .await
        .map_err(Error::BankStart)?;
        let url = format!("ws://{}", handle.local_addr());
        let mut rows = Vec::new();
        for &n in &cfg.lengths {
            for &retries in &cfg.retries {
                let url = url.clone();
                let per_seed =
                    crate::par::map_seeds_async(0..cfg.episodes, cfg.jobs, move |seed| {
                        episode(seed, n, retries, url.clone())
                    })
                    .await?;
                let mut row = Table4Row {
                    length: n,
                    retries,
                    episodes: cfg.episodes,
                    actions_right: 0,
                    task_success: 0,
                    skill_calls: 0,
                    failures: Vec::new(),
                };
                for e in per_seed {
                    row.actions_right += e.actions_right as u64;
                    row.task_success += e.task_success as u64;
                    row.skill_calls += e.skill_calls;
                    row.failures.extend(e.failure);
                }
                on_row(&row);
                rows.push(row);
            }
        }
        handle.shutdown().await?;
        Ok(rows)
    })
}

async fn episode(seed: u64, n: usize, retries: u32, url: String) -> Result<One> {
    let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
    s.set_actions(n);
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
    let e = grasp_sim_robot::episode::reproduce(
        &actions,
        grasp_sim_robot::episode::final_places(&demo.truth),
        grasp_sim::WorldConfig::default(),
        seed ^ 0xABCD,
        &url,
        run,
    )
    .await?;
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
        failure,
    })
}
