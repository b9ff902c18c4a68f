//! The dinner-table scenario end to end: ground truth consistency, reproducibility,
//! noise statistics, the native format round trip, and what the QSR source sees.

mod common;

use common::{check_truth, round_trip};
use grasp_core::Layer;
use grasp_graph::qsr::{QsrConfig, QsrSource};
use grasp_sim::{dinner, DinnerConfig, DinnerTask, NoiseConfig, Place, ScenarioConfig};
use std::collections::BTreeSet;

fn cfg(actions: usize) -> DinnerConfig {
    DinnerConfig {
        actions,
        ..DinnerConfig::default()
    }
}

#[test]
fn truth_is_consistent_for_many_plans() {
    for seed in 0..24 {
        let n = 1 + (seed as usize % 6);
        let demo = dinner::generate(&cfg(n), seed).unwrap();
        assert_eq!(demo.truth.actions.len(), n);
        assert_eq!(demo.truth.frames.len(), demo.frames.len());
        check_truth(&demo.truth);
        // The first action always starts from the loading area, below the plate.
        assert_eq!(demo.truth.actions[0].pre[0].predicate, "below");
    }
}

#[test]
fn explicit_tasks_are_played_in_order() {
    let tasks = vec![
        DinnerTask {
            object: "knife".into(),
            target: Place::Right,
        },
        DinnerTask {
            object: "fork".into(),
            target: Place::Left,
        },
        DinnerTask {
            object: "knife".into(),
            target: Place::Inside,
        },
        DinnerTask {
            object: "spoon".into(),
            target: Place::Inside,
        },
    ];
    let c = DinnerConfig {
        tasks: Some(tasks),
        ..DinnerConfig::default()
    };
    let demo = dinner::generate(&c, 9).unwrap();
    check_truth(&demo.truth);
    let d: Vec<&str> = demo
        .truth
        .actions
        .iter()
        .map(|a| a.description.as_str())
        .collect();
    assert_eq!(
        d,
        vec![
            "hand holding knife: below plate -> right_of plate",
            "hand holding fork: below plate -> left_of plate",
            "hand holding knife: right_of plate -> inside plate",
            "hand holding spoon: below plate -> inside plate",
        ]
    );
    // Two objects end inside the plate without overlapping.
    let last = demo.truth.frames.last().unwrap();
    let bx = |id| last.boxes.iter().find(|b| b.id == id).unwrap().bbox;
    let (k, s) = (bx(4), bx(5));
    assert!(k[2] < s[0] || s[2] < k[0], "{k:?} {s:?}");
    // Initial and final class-level states, for a PDDL problem.
    let init = demo.truth.state_at(0, Layer::Topological);
    assert_eq!(init.len(), 3);
    assert!(init.iter().all(|(_, p, o)| p == "below" && o == "plate"));
    let goal = demo
        .truth
        .state_at(demo.truth.frames.len() - 1, Layer::Topological);
    assert!(goal.contains(&("knife".into(), "inside".into(), "plate".into())));
    assert!(goal.contains(&("fork".into(), "left_of".into(), "plate".into())));
}

#[test]
fn same_seed_same_demo() {
    let a = dinner::generate(&cfg(4), 42).unwrap();
    let b = dinner::generate(&cfg(4), 42).unwrap();
    assert_eq!(a.frames, b.frames);
    assert_eq!(a.truth, b.truth);
    let c = dinner::generate(&cfg(4), 43).unwrap();
    assert_ne!(a.frames, c.frames);
    // The plan depends on the seed only, not on the noise settings.
    let quiet = DinnerConfig {
        noise: NoiseConfig::none(),
        ..cfg(4)
    };
    let q = dinner::generate(&quiet, 42).unwrap();
    assert_eq!(q.truth.actions, a.truth.actions);
    assert_eq!(q.truth.frames, a.truth.frames);
}

#[test]
fn noiseless_detections_are_the_true_boxes() {
    let c = DinnerConfig {
        noise: NoiseConfig::none(),
        ..cfg(3)
    };
    let demo = dinner::generate(&c, 5).unwrap();
    for (f, t) in demo.frames.iter().zip(&demo.truth.frames) {
        assert_eq!(f.objects.len(), 5);
        assert!(f.objects.iter().all(|o| o.id.is_none()));
        assert!(f.relations.is_empty());
        let mut got: Vec<[f64; 4]> = f.objects.iter().map(|o| o.bbox.to_array()).collect();
        let mut want: Vec<[f64; 4]> = t.boxes.iter().map(|b| b.bbox).collect();
        got.sort_by(|a, b| a.partial_cmp(b).unwrap());
        want.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(got, want);
    }
    assert_eq!(demo.truth.noise.missed, 0);
    assert_eq!(demo.truth.noise.false_positives_drawn, 0);
}

#[test]
fn noise_statistics_match_the_config() {
    let noise = NoiseConfig {
        miss_prob: 0.1,
        held_miss_prob: 0.0,
        occlusion_prob: 0.0,
        false_positive_rate: 0.3,
        ..NoiseConfig::default()
    };
    let c = DinnerConfig { noise, ..cfg(6) };
    let demo = dinner::generate(&c, 11).unwrap();
    let st = &demo.truth.noise;
    let frames = demo.frames.len() as u64;
    assert_eq!(st.frames, frames);
    assert_eq!(st.true_instances, 5 * frames);
    let miss = st.missed as f64 / st.true_instances as f64;
    assert!((miss - 0.1).abs() < 0.015, "miss rate {miss}");
    let fp = st.false_positives_drawn as f64 / frames as f64;
    assert!((fp - 0.3).abs() < 0.05, "false positive rate {fp}");
    // Scores of true detections: beta around 0.85; few fall under alpha.
    assert!(st.below_alpha * 1000 < st.true_instances);
    // Fork and spoon get confused about 2 % of the time (2 of the 5 objects).
    let conf = st.confused as f64 / st.detected as f64;
    assert!((conf - 0.02 * 2.0 / 5.0).abs() < 0.006, "confusions {conf}");
    // The frames hold exactly the detections the stats count.
    let dets: u64 = demo.frames.iter().map(|f| f.objects.len() as u64).sum();
    assert_eq!(dets, st.detected + st.false_positives_kept);
    let alpha = c.noise.alpha;
    assert!(demo
        .frames
        .iter()
        .flat_map(|f| &f.objects)
        .all(|o| o.score >= alpha && o.score <= 1.0));
    // Detections come sorted by score.
    for f in &demo.frames {
        assert!(f.objects.windows(2).all(|w| w[0].score >= w[1].score));
    }
}

#[test]
fn default_noise_occludes_in_runs() {
    let demo = dinner::generate(&cfg(6), 3).unwrap();
    let st = &demo.truth.noise;
    let occl = st.occluded as f64 / st.true_instances as f64;
    // 0.003 starts per frame, 10 frames each on average: about 3 % of instances.
    assert!(occl > 0.005 && occl < 0.08, "occluded share {occl}");
    let miss = st.missed as f64 / st.true_instances as f64;
    assert!(miss > 0.02 && miss < 0.05, "miss share {miss}");
}

#[test]
fn frames_round_trip_through_the_native_format() {
    let demo = dinner::generate(&cfg(2), 8).unwrap();
    round_trip(&demo);
    assert_eq!(demo.header.source.as_deref(), Some("grasp-sim dinner"));
    assert_eq!(demo.header.fps, Some(30.0));
}

/// Class-level relations of a frame (no tracking: positions resolved to classes).
fn class_relations(
    src: &QsrSource,
    f: &grasp_core::Frame,
    v: &grasp_core::Vocab,
) -> BTreeSet<(String, String, String)> {
    src.relations(f)
        .into_iter()
        .map(|r| {
            let grasp_core::RelScores::Single { predicate, .. } = r.scores else {
                unreachable!()
            };
            (
                v.class_name(f.objects[r.subject].class).to_owned(),
                v.predicate_name(predicate).to_owned(),
                v.class_name(f.objects[r.object].class).to_owned(),
            )
        })
        .collect()
}

#[test]
fn qsr_on_noisy_frames_mostly_agrees_with_the_truth() {
    let mut demo = dinner::generate(&cfg(4), 21).unwrap();
    let src = QsrSource::new(
        QsrConfig {
            agent_classes: vec!["hand".into()],
            ..QsrConfig::default()
        },
        &mut demo.vocab,
    );
    let t = &demo.truth;
    let class = |id| t.object(id).unwrap().class.clone();
    let mut same = 0;
    for (f, ft) in demo.frames.iter().zip(&t.frames) {
        let want: BTreeSet<_> = ft
            .relations
            .iter()
            .map(|r| (class(r.subject), r.predicate.clone(), class(r.object)))
            .collect();
        if class_relations(&src, f, &demo.vocab) == want {
            same += 1;
        }
    }
    let share = same as f64 / demo.frames.len() as f64;
    // A frame is wrong when any of its 5 detections is missed, confused or joined by
    // a false positive: about 1 - 0.97^5 * 0.95 of them, plus occlusions.
    assert!(share > 0.7 && share < 0.97, "agreement {share}");
}

#[test]
fn scenario_config_by_name_and_json() {
    let mut s = ScenarioConfig::from_name("dinner").unwrap();
    s.set_actions(2);
    let demo = s.generate(1).unwrap();
    assert_eq!(demo.truth.actions.len(), 2);
    let json = serde_json::to_string(&s).unwrap();
    let back: ScenarioConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, s);
    let short: ScenarioConfig = serde_json::from_str(
        r#"{"scenario": "dinner", "actions": 5, "noise": {"miss_prob": 0.2}}"#,
    )
    .unwrap();
    let ScenarioConfig::Dinner(d) = &short else {
        panic!()
    };
    assert_eq!(
        (d.actions, d.noise.miss_prob, d.noise.alpha),
        (5, 0.2, 0.194)
    );
    assert!(ScenarioConfig::from_name("garage").is_none());
    assert!(matches!(
        dinner::generate(&cfg(0), 1),
        Err(grasp_sim::SimError::ActionCount { got: 0, max: 6 })
    ));
    let bad = DinnerConfig {
        noise: NoiseConfig {
            miss_prob: 1.5,
            ..NoiseConfig::default()
        },
        ..cfg(1)
    };
    assert!(matches!(
        dinner::generate(&bad, 1),
        Err(grasp_sim::SimError::Config(_))
    ));
}

#[test]
fn two_knives_keep_their_ids_in_the_truth() {
    let c = DinnerConfig {
        objects: Some(
            ["fork", "knife", "knife", "spoon"]
                .iter()
                .map(|s| s.to_string())
                .collect(),
        ),
        tasks: Some(vec![
            DinnerTask {
                object: "knife#2".into(),
                target: Place::Right,
            },
            DinnerTask {
                object: "knife#1".into(),
                target: Place::Left,
            },
            DinnerTask {
                object: "knife#2".into(),
                target: Place::Inside,
            },
        ]),
        ..DinnerConfig::default()
    };
    let demo = dinner::generate(&c, 4).unwrap();
    check_truth(&demo.truth);
    let ids: Vec<(u64, &str)> = demo
        .truth
        .objects
        .iter()
        .map(|o| (o.id, o.class.as_str()))
        .collect();
    assert_eq!(
        ids,
        [
            (1, "hand"),
            (2, "plate"),
            (3, "fork"),
            (4, "knife"),
            (5, "knife"),
            (6, "spoon")
        ]
    );
    let moved: Vec<u64> = demo.truth.actions.iter().map(|a| a.object).collect();
    assert_eq!(moved, [5, 4, 5]);
    // Every object is detected: six boxes a frame in the truth.
    assert!(demo.truth.frames.iter().all(|f| f.boxes.len() == 6));
    let last = demo.truth.frames.last().unwrap();
    let has = |s: u64, p: &str| {
        last.relations
            .iter()
            .any(|r| r.subject == s && r.object == 2 && r.predicate == p)
    };
    assert!(has(4, "left_of") && has(5, "inside") && has(3, "below") && has(6, "below"));
}
