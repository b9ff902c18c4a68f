//! Phase II end to end in simulation: a demonstration is learned, then reproduced by
//! the orchestrator through a real policy-bank server (websocket on loopback) with
//! the `sim` backend, on a fresh simulated tabletop watched by a noisy detector.

use grasp_core::LayerTable;
use grasp_learn::{ActionModel, LearnConfig, Learner};
use grasp_orchestrator::{ActionOutcome, DoneReason, RunConfig, TaskAction};
use grasp_sim::skills::OutcomeModel;
use grasp_sim::{DinnerConfig, GroundTruth, ScenarioConfig, WorldConfig};
use grasp_sim_robot::episode::{
    final_places, final_places_of, reproduce, reproduce_on, serve_sim_bank,
};
use std::net::SocketAddr;

fn learn(seed: u64, actions: usize) -> (Vec<TaskAction>, GroundTruth) {
    let s = ScenarioConfig::Dinner(DinnerConfig {
        actions,
        ..DinnerConfig::default()
    });
    let demo = s.generate(seed).unwrap();
    let mut vocab = demo.vocab.clone();
    let mut l = Learner::new(LearnConfig::default(), LayerTable::default_table());
    for f in demo.frames.iter().cloned() {
        l.push(f, &mut vocab).unwrap();
    }
    let model = ActionModel::build(&l.finish(), &vocab, "dinner");
    let report = model.report(&vocab, serde_json::Value::Null);
    (TaskAction::from_report(&report), demo.truth)
}

async fn bank(outcomes: OutcomeModel) -> (grasp_openpi::ServerHandle, String) {
    sim_bank_of(outcomes, false).await
}

/// A sim bank on a free loopback port, its skills never saying done with `never_done`.
async fn sim_bank_of(
    outcomes: OutcomeModel,
    never_done: bool,
) -> (grasp_openpi::ServerHandle, String) {
    let h = serve_sim_bank(
        outcomes,
        7,
        never_done,
        SocketAddr::from(([127, 0, 0, 1], 0)),
    )
    .await
    .unwrap();
    let url = format!("ws://{}", h.local_addr());
    (h, url)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn perfect_skills_reproduce_the_demonstration() {
    let (_h, url) = bank(OutcomeModel::perfect()).await;
    for seed in [1u64, 2, 3] {
        let (actions, truth) = learn(seed, 4);
        assert_eq!(actions.len(), 4, "seed {seed}: Phase I");
        let e = reproduce(
            &actions,
            final_places(&truth),
            WorldConfig::default(),
            seed,
            &url,
            RunConfig {
                retries: 0,
                ..Default::default()
            },
        )
        .await
        .unwrap();
        for a in &e.run.actions {
            assert_eq!(a.outcome, ActionOutcome::Done, "seed {seed}: {a:#?}");
            assert_eq!(a.attempts, 1);
            assert_eq!(a.plan.len(), 2);
        }
        assert!(e.task_success, "seed {seed}: {:?}", e.places);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_skill_that_always_fails_is_retried_then_reported() {
    let mut outcomes = OutcomeModel::perfect();
    outcomes.success.insert("pick_fork".into(), 0.0);
    let (_h, url) = bank(outcomes).await;
    // find a demonstration that moves the fork
    let (seed, (actions, truth)) = (0u64..)
        .map(|s| (s, learn(s, 3)))
        .find(|(_, (a, _))| {
            a.iter()
                .any(|a| a.trigger.object().is_some_and(|o| o.starts_with("fork")))
        })
        .unwrap();
    let e = reproduce(
        &actions,
        final_places(&truth),
        WorldConfig::default(),
        seed,
        &url,
        RunConfig {
            retries: 2,
            ..Default::default()
        },
    )
    .await
    .unwrap();
    assert!(!e.task_success);
    let fork = e
        .run
        .actions
        .iter()
        .find(|a| a.action.contains("fork"))
        .unwrap();
    assert!(
        matches!(
            fork.outcome,
            ActionOutcome::EffectsMissing { .. } | ActionOutcome::PreconditionsFailed { .. }
        ),
        "{fork:#?}"
    );
    if let ActionOutcome::EffectsMissing { .. } = fork.outcome {
        assert_eq!(fork.attempts, 3);
        assert_eq!(
            fork.calls.iter().filter(|c| c.skill == "pick_fork").count(),
            3,
            "{fork:#?}"
        );
        assert!(fork.calls.iter().all(|c| !c.effects_seen));
    }
    // actions on other objects still succeed
    assert!(
        e.run
            .actions
            .iter()
            .filter(|a| !a.action.contains("fork"))
            .all(|a| a.outcome == ActionOutcome::Done),
        "{:#?}",
        e.run.actions
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn retries_recover_from_unreliable_picks() {
    // The paper's rates; with 2 retries most episodes succeed where with 0 few do.
    let (_h, url) = bank(OutcomeModel::default()).await;
    let mut ok = [0usize; 2];
    for seed in 0..6u64 {
        let (actions, truth) = learn(seed, 3);
        for (i, retries) in [0u32, 2].into_iter().enumerate() {
            let e = reproduce(
                &actions,
                final_places(&truth),
                WorldConfig::default(),
                seed * 10 + i as u64,
                &url,
                RunConfig {
                    retries,
                    ..Default::default()
                },
            )
            .await
            .unwrap();
            ok[i] += e.task_success as usize;
        }
    }
    assert!(ok[1] >= ok[0], "{ok:?}");
    assert!(ok[1] >= 4, "{ok:?}");
}

fn knives() -> Vec<String> {
    ["fork", "knife", "knife", "spoon"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// Learns a two-knife demonstration with these tasks.
fn learn_tasks(seed: u64, tasks: &[(&str, grasp_sim::Place)]) -> (Vec<TaskAction>, GroundTruth) {
    let s = ScenarioConfig::Dinner(DinnerConfig {
        objects: Some(knives()),
        tasks: Some(
            tasks
                .iter()
                .map(|&(o, target)| grasp_sim::DinnerTask {
                    object: o.into(),
                    target,
                })
                .collect(),
        ),
        ..DinnerConfig::default()
    });
    let demo = s.generate(seed).unwrap();
    let mut vocab = demo.vocab.clone();
    let mut l = Learner::new(LearnConfig::default(), LayerTable::default_table());
    for f in demo.frames.iter().cloned() {
        l.push(f, &mut vocab).unwrap();
    }
    let model = ActionModel::build(&l.finish(), &vocab, "dinner");
    let report = model.report(&vocab, serde_json::Value::Null);
    (TaskAction::from_report(&report), demo.truth)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_knives_each_action_acts_on_its_own_knife() {
    use grasp_sim::Place::{Inside, Left, Right};
    let (_h, url) = bank(OutcomeModel::perfect()).await;
    // Both knives below the plate, then both left of it: only the binding kept from
    // the first action tells which knife goes inside last.
    let (actions, truth) = learn_tasks(
        5,
        &[
            ("knife#2", Left),
            ("knife#1", Left),
            ("knife#2", Inside),
            ("fork", Right),
        ],
    );
    assert_eq!(actions.len(), 4, "Phase I: {actions:#?}");
    let names: Vec<&str> = actions.iter().filter_map(|a| a.trigger.object()).collect();
    assert_eq!(
        names[0], names[2],
        "Phase I keeps the knives apart: {names:?}"
    );
    assert_ne!(names[0], names[1]);
    let goal = final_places_of(&truth);
    let e = reproduce_on(
        &actions,
        &goal,
        WorldConfig::default(),
        5,
        &url,
        RunConfig {
            retries: 0,
            ..Default::default()
        },
    )
    .await
    .unwrap();
    for a in &e.run.actions {
        assert_eq!(a.outcome, ActionOutcome::Done, "{a:#?}");
    }
    assert!(e.task_success, "{:?}", e.places);
    assert_eq!(e.targeted, 4, "{:#?}", e.run.actions);
    assert_eq!(e.wrong_instance, 0, "{:#?}", e.run.actions);
    // The knife moved first is the one inside at the end; the other is left.
    let knives: Vec<_> = e.places.iter().filter(|(c, _)| c == "knife").collect();
    assert_eq!(knives.len(), 2);
    assert!(knives.iter().any(|(_, p)| *p == Some(Inside)));
    assert!(knives.iter().any(|(_, p)| *p == Some(Left)));
}

async fn never_done_bank(outcomes: OutcomeModel) -> (grasp_openpi::ServerHandle, String) {
    sim_bank_of(outcomes, true).await
}

/// Skills that never say done (as VLA policies) are ended on their effects: the
/// demonstration is reproduced, every run ends as `effects`, none runs to its limit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn skills_that_never_say_done_end_on_their_effects() {
    let (_h, url) = never_done_bank(OutcomeModel::perfect()).await;
    for seed in [1u64, 2] {
        let (actions, truth) = learn(seed, 3);
        let e = reproduce(
            &actions,
            final_places(&truth),
            WorldConfig::default(),
            seed,
            &url,
            RunConfig {
                retries: 0,
                ..Default::default()
            },
        )
        .await
        .unwrap();
        assert!(e.task_success, "seed {seed}: {:?}", e.places);
        for a in &e.run.actions {
            assert_eq!(a.outcome, ActionOutcome::Done, "seed {seed}: {a:#?}");
            for c in &a.calls {
                assert_eq!(c.done_reason, DoneReason::Effects, "seed {seed}: {c:?}");
                assert!(c.bank_reason.is_none(), "{c:?}");
                assert!(c.robot_seconds < 10.0, "{c:?}");
            }
        }
    }
}

/// A never-done skill whose grasp misses holds still afterwards: the run ends as
/// `stalled` after `stall_seconds` of robot time, long before its 60 s limit; with
/// stalls off (`stall_seconds` past the limit) it ends as `timeout` at the limit,
/// counted in the robot's time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_skill_that_stops_changing_the_scene_ends_as_stalled_else_at_its_time_limit() {
    let mut outcomes = OutcomeModel::perfect();
    outcomes.success.insert("pick_fork".into(), 0.0);
    let (_h, url) = never_done_bank(outcomes).await;
    let (seed, (actions, truth)) = (0u64..)
        .map(|s| (s, learn(s, 1)))
        .find(|(_, (a, _))| {
            a.iter()
                .any(|a| a.trigger.object().is_some_and(|o| o.starts_with("fork")))
        })
        .unwrap();
    let run = |config: RunConfig| {
        let (actions, url) = (actions.clone(), url.clone());
        let goal = final_places(&truth);
        async move {
            reproduce(&actions, goal, WorldConfig::default(), seed, &url, config)
                .await
                .unwrap()
        }
    };
    let e = run(RunConfig {
        retries: 0,
        stall_seconds: 3.0,
        ..Default::default()
    })
    .await;
    let c = &e.run.actions[0].calls[0];
    assert_eq!(c.skill, "pick_fork");
    assert_eq!(c.done_reason, DoneReason::Stalled, "{c:?}");
    assert!(c.robot_seconds >= 3.0 && c.robot_seconds < 15.0, "{c:?}");
    assert!(!c.effects_seen);
    let e = run(RunConfig {
        retries: 0,
        stall_seconds: 1e9,
        ..Default::default()
    })
    .await;
    let c = &e.run.actions[0].calls[0];
    assert_eq!(c.done_reason, DoneReason::Timeout, "{c:?}");
    // The shipped skills' limit is 60 s; chunks are 50 steps (1.7 s at 30 Hz).
    assert!(c.robot_seconds >= 60.0 && c.robot_seconds < 62.0, "{c:?}");
}
