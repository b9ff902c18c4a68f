//! Phase II in simulation, the paper's Table IV: learn a demonstration, reproduce it
//! through a policy bank with the paper's skill success rates, retries off and on.

use crate::error::Result;
use crate::pipeline::{action_keys, learn_frames};
use grasp_orchestrator::orchestrator::ActionResult;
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
    /// Skills never say done (as VLA policies): the orchestrator must end them on
    /// their effects.
    pub never_done: bool,
    /// The orchestrator's stall time ([`grasp_orchestrator::RunConfig::stall_seconds`]).
    pub stall_seconds: f64,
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
    /// Robot requests over all episodes (the served table; 0 in process).
    pub requests: u64,
    /// Robot time over all episodes (control steps over the frame rate), in
    /// seconds.
    pub robot_seconds: f64,
    /// How the skill runs ended over all episodes, `effects`, `policy`, `timeout`,
    /// `stalled` ([`grasp_orchestrator::DoneReason`]).
    pub ended: EndCounts,
    /// The episodes whose task failed, in seed order (in process: the served
    /// episodes' results come as the robot saw them and are not kept).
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
    /// Robot seconds per episode.
    pub fn robot_seconds_per_episode(&self) -> f64 {
        self.robot_seconds / self.episodes as f64
    }
    /// Skill calls per episode.
    pub fn calls_per_episode(&self) -> f64 {
        self.skill_calls as f64 / self.episodes as f64
    }
}

/// Skill runs by how they ended ([`grasp_orchestrator::DoneReason`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct EndCounts {
    /// Ended as their effects held.
    pub effects: u64,
    /// Ended as the policy said done.
    pub policy: u64,
    /// Ended at a time or step limit.
    pub timeout: u64,
    /// Ended as the scene stopped changing.
    pub stalled: u64,
}

impl EndCounts {
    /// Counts the runs of `actions`.
    pub fn of(actions: &[ActionResult]) -> Self {
        let mut n = Self::default();
        for c in actions.iter().flat_map(|a| &a.calls) {
            n.add(c.done_reason);
        }
        n
    }

    /// Counts one run.
    pub fn add(&mut self, r: grasp_orchestrator::DoneReason) {
        use grasp_orchestrator::DoneReason::*;
        match r {
            Effects => self.effects += 1,
            Policy => self.policy += 1,
            Timeout => self.timeout += 1,
            Stalled => self.stalled += 1,
        }
    }

    /// The sum of two counts.
    pub fn plus(self, o: Self) -> Self {
        Self {
            effects: self.effects + o.effects,
            policy: self.policy + o.policy,
            timeout: self.timeout + o.timeout,
            stalled: self.stalled + o.stalled,
        }
    }
}

/// What one episode of a row is: the demonstration's seed, the task length, the
/// retry setting, the skills' outcome model and the table's objects.
#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    /// The demonstration's seed (the world's detector and the bank mix it in).
    pub seed: u64,
    /// Pick-and-places of the task.
    pub length: usize,
    /// Retries per action.
    pub retries: u32,
    /// The simulated skills' outcome model.
    pub outcomes: grasp_sim::OutcomeModel,
    /// The table's movable objects (`None`: fork, knife, spoon).
    pub objects: Option<Vec<String>>,
    /// Skills never say done ([`Table4Config::never_done`]).
    pub never_done: bool,
    /// [`Table4Config::stall_seconds`].
    pub stall_seconds: f64,
}

/// What one episode gave, summed into its row.
#[derive(Debug, Clone, Default)]
pub struct EpisodeFigures {
    /// The learned actions were all right.
    pub actions_right: bool,
    /// Every object ended where the demonstration left it.
    pub task_success: bool,
    /// Skill runs.
    pub skill_calls: u64,
    /// Actions executed on the wrong instance (0 where the episode has no audit).
    pub wrong_instance: u64,
    /// Actions a skill was run for (0 where the episode has no audit).
    pub targeted: u64,
    /// Robot requests (0 in process: there is no robot on a wire).
    pub requests: u64,
    /// Robot time (control steps over the frame rate), in seconds.
    pub robot_seconds: f64,
    /// How its skill runs ended (all zero where the episode cannot say).
    pub ended: EndCounts,
    /// What went wrong, when the task failed and the episode can say.
    pub failure: Option<FailedEpisode>,
}

/// An episode's demonstration and what Phase I learned from it, the same for the
/// in-process and the served reproduction.
#[derive(Debug, Clone)]
pub struct LearnedEpisode {
    /// The learned actions were all right (scored against the demonstration's truth).
    pub actions_right: bool,
    /// The task: the learned actions, in order.
    pub actions: Vec<grasp_orchestrator::TaskAction>,
    /// The table's objects and where the demonstration left each, in table order.
    pub goal: Vec<(String, Place)>,
}

/// Generates the demonstration of `spec` and learns its task (Phase I).
///
/// # Errors
///
/// [`Error::Sim`](crate::Error::Sim) when the demonstration cannot be simulated, [`Error::Pipeline`](crate::Error::Pipeline) when
/// Phase I rejects one of its frames.
pub fn learn_episode(spec: &EpisodeSpec) -> Result<LearnedEpisode> {
    let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
    s.set_actions(spec.length);
    if let Some(o) = &spec.objects {
        s.set_objects(o)?;
    }
    let demo = s.generate(spec.seed)?;
    let truth = demo.truth_keys();
    let mut vocab = demo.vocab.clone();
    let learned = learn_frames(
        demo.frames.iter().cloned(),
        &mut vocab,
        &grasp_learn::LearnConfig::default(),
        &grasp_core::LayerTable::default_table(),
    )?;
    let keys = action_keys(&learned, &vocab);
    let actions_right = grasp_eval::score_demo(&keys, &truth).all_right;
    let model = grasp_learn::ActionModel::build(&learned, &vocab, "dinner");
    let actions =
        grasp_orchestrator::TaskAction::from_report(&model.report(&vocab, serde_json::Value::Null));
    Ok(LearnedEpisode {
        actions_right,
        actions,
        goal: grasp_sim_robot::episode::final_places_of(&demo.truth),
    })
}

/// Runs every (length, retries) row of `cfg` in that order on a runtime of
/// `cfg.jobs` threads, each episode by `episode`, and sums the episodes into rows;
/// `on_row` hears each row as it is done. The one driver of the in-process table
/// ([`run`]) and the served one ([`crate::table4_served::run_served`]).
///
/// # Errors
///
/// [`Error`](crate::Error) of the first episode that fails (what `episode` returns).
pub fn run_rows<F, Fut>(
    cfg: &Table4Config,
    episode: F,
    on_row: &mut dyn FnMut(&Table4Row),
) -> Result<Vec<Table4Row>>
where
    F: Fn(EpisodeSpec) -> Fut + Clone + Send + Sync + 'static,
    Fut: std::future::Future<Output = Result<EpisodeFigures>> + Send + 'static,
{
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
        for &length in &cfg.lengths {
            for &retries in &cfg.retries {
                let outcomes = outcomes.clone();
                let objects = cfg.objects.clone();
                let never_done = cfg.never_done;
                let stall_seconds = cfg.stall_seconds;
                let episode = episode.clone();
                let per_seed =
                    crate::par::map_seeds_async(0..cfg.episodes, cfg.jobs, move |seed| {
                        episode(EpisodeSpec {
                            seed,
                            length,
                            retries,
                            outcomes: outcomes.clone(),
                            objects: objects.clone(),
                            never_done,
                            stall_seconds,
                        })
                    })
                    .await?;
                let mut row = Table4Row {
                    length,
                    retries,
                    episodes: cfg.episodes,
                    actions_right: 0,
                    task_success: 0,
                    skill_calls: 0,
                    wrong_instance: 0,
                    targeted: 0,
                    requests: 0,
                    robot_seconds: 0.0,
                    ended: EndCounts::default(),
                    failures: Vec::new(),
                };
                for e in per_seed {
                    row.actions_right += e.actions_right as u64;
                    row.task_success += e.task_success as u64;
                    row.skill_calls += e.skill_calls;
                    row.wrong_instance += e.wrong_instance;
                    row.targeted += e.targeted;
                    row.requests += e.requests;
                    row.robot_seconds += e.robot_seconds;
                    row.ended = row.ended.plus(e.ended);
                    row.failures.extend(e.failure);
                }
                on_row(&row);
                rows.push(row);
            }
        }
        Ok(rows)
    })
}

/// Runs every (length, retries) row in that order on a runtime of `cfg.jobs` threads;
/// `on_row` hears each row as it is done. Each episode has its own simulated bank,
/// seeded from [`BANK_SEED`] and the episode's seed: a bank draws skill outcomes in the
/// order its calls arrive, so a shared one would make the figures depend on `jobs`.
///
/// # Errors
///
/// [`Error`](crate::Error) of the first episode that fails: its simulation, learning, bank or orchestrator
/// (see [`Error`](crate::Error)).
pub fn run(cfg: &Table4Config, on_row: &mut dyn FnMut(&Table4Row)) -> Result<Vec<Table4Row>> {
    run_rows(cfg, episode, on_row)
}

/// One in-process episode: the orchestrator drives the simulated table itself.
async fn episode(spec: EpisodeSpec) -> Result<EpisodeFigures> {
    let learned = learn_episode(&spec)?;
    let run = grasp_orchestrator::RunConfig {
        retries: spec.retries,
        stall_seconds: spec.stall_seconds,
        ..Default::default()
    };
    let bank =
        crate::par::episode_bank(spec.outcomes.clone(), BANK_SEED, spec.seed, spec.never_done)
            .await?;
    let url = format!("ws://{}", bank.local_addr());
    let e = grasp_sim_robot::episode::reproduce_on(
        &learned.actions,
        &learned.goal,
        grasp_sim::WorldConfig::default(),
        spec.seed ^ 0xABCD,
        &url,
        run,
    )
    .await;
    bank.shutdown().await?;
    let e = e?;
    let skill_calls = e.run.actions.iter().map(|x| x.calls.len() as u64).sum();
    let failure = (!e.task_success).then(|| FailedEpisode {
        seed: spec.seed,
        places: e.places.clone(),
        actions: e.run.actions.clone(),
    });
    Ok(EpisodeFigures {
        actions_right: learned.actions_right,
        task_success: e.task_success,
        skill_calls,
        wrong_instance: e.wrong_instance as u64,
        targeted: e.targeted as u64,
        requests: 0,
        robot_seconds: e.run.steps as f64 / grasp_sim::WorldConfig::default().fps,
        ended: EndCounts::of(&e.run.actions),
        failure,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_driver_gives_each_episode_its_row_and_the_objects_and_sums_them() {
        use std::sync::{Arc, Mutex};
        let seen = Arc::new(Mutex::new(Vec::new()));
        let log = seen.clone();
        let objects: Vec<String> = ["fork", "knife", "knife", "spoon"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let cfg = Table4Config {
            episodes: 3,
            lengths: vec![2, 4],
            retries: vec![0, 2],
            jobs: 2,
            perfect_skills: true,
            objects: Some(objects.clone()),
            never_done: false,
            stall_seconds: 3.0,
        };
        let mut heard = Vec::new();
        let rows = run_rows(
            &cfg,
            move |spec: EpisodeSpec| {
                let log = log.clone();
                async move {
                    let figures = EpisodeFigures {
                        task_success: spec.seed.is_multiple_of(2),
                        skill_calls: spec.length as u64 + spec.retries as u64,
                        requests: 1,
                        ..EpisodeFigures::default()
                    };
                    log.lock().unwrap().push(spec);
                    Ok(figures)
                }
            },
            &mut |r| heard.push((r.length, r.retries)),
        )
        .unwrap();
        assert_eq!(heard, [(2, 0), (2, 2), (4, 0), (4, 2)]);
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), 12);
        assert!(seen
            .iter()
            .all(|s| s.objects.as_deref() == Some(&objects[..])));
        assert!(seen
            .iter()
            .all(|s| s.outcomes == grasp_sim::OutcomeModel::perfect()));
        for r in &rows {
            let mut seeds: Vec<u64> = seen
                .iter()
                .filter(|s| (s.length, s.retries) == (r.length, r.retries))
                .map(|s| s.seed)
                .collect();
            seeds.sort();
            assert_eq!(seeds, [0, 1, 2]);
            assert_eq!(r.task_success, 2); // seeds 0 and 2
            assert_eq!(r.skill_calls, 3 * (r.length as u64 + r.retries as u64));
            assert_eq!((r.requests, r.episodes), (3, 3));
        }
    }

    #[test]
    fn the_figures_do_not_depend_on_the_jobs() {
        let cfg = |jobs| Table4Config {
            episodes: 4,
            lengths: vec![2],
            retries: vec![0],
            jobs,
            perfect_skills: false,
            objects: None,
            never_done: false,
            stall_seconds: 3.0,
        };
        let counts = |r: &Table4Row| (r.actions_right, r.task_success, r.skill_calls);
        let one = run(&cfg(1), &mut |_| {}).unwrap();
        let three = run(&cfg(3), &mut |_| {}).unwrap();
        assert_eq!(counts(&one[0]), counts(&three[0]));
        assert_eq!(one[0].episodes, 4);
    }
}

/// One row of the paper's Table IV (the real robot, 10 runs each): what the drivers'
/// rows are printed beside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// GraSP-VLA's action accuracy.
    pub action_accuracy: f64,
    /// GraSP-VLA's task success.
    pub task_success: f64,
    /// The task success of the fully fine-tuned VLA the paper compares with.
    pub full_ft: f64,
}

/// The paper's Table IV row for tasks of `skills` pick-and-places (2, 4 or 6; `None`
/// for a length the paper did not run).
pub fn paper_row(skills: usize) -> Option<PaperRow> {
    let (action_accuracy, task_success, full_ft) = match skills {
        2 => (1.0, 0.6, 0.2),
        4 => (1.0, 0.4, 0.1),
        6 => (0.9, 0.4, 0.0),
        _ => return None,
    };
    Some(PaperRow {
        action_accuracy,
        task_success,
        full_ft,
    })
}
