//! The kitchen scenario: truth consistency, reproducibility, the SGG distributions
//! through the multi-layer graph, and the native format round trip.

mod common;

use common::{check_truth, round_trip};
use grasp_core::{Layer, LayerTable, RelScores};
use grasp_graph::{FrameGraph, MultiLayerBuilder, MultiLayerConfig};
use grasp_sim::{kitchen, KitchenConfig, KitchenTask, NoiseConfig};
use std::collections::BTreeSet;

fn cfg(actions: usize) -> KitchenConfig {
    KitchenConfig {
        actions,
        ..KitchenConfig::default()
    }
}

#[test]
fn truth_is_consistent_for_many_plans() {
    for seed in 0..12 {
        let n = 1 + (seed as usize % 6);
        let demo = kitchen::generate(&cfg(n), seed).unwrap();
        assert_eq!(demo.truth.actions.len(), n);
        check_truth(&demo.truth);
        assert_eq!(demo.truth.actions[0].pre[0].other_class, "table");
    }
}

#[test]
fn the_papers_running_example() {
    let c = KitchenConfig {
        tasks: Some(vec![
            KitchenTask {
                object: "cup".into(),
                target: "shelf".into(),
            },
            KitchenTask {
                object: "bowl".into(),
                target: "sink".into(),
            },
        ]),
        ..KitchenConfig::default()
    };
    let demo = kitchen::generate(&c, 4).unwrap();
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
            "person holding cup: on table -> on shelf",
            "person holding bowl: on table -> in sink",
        ]
    );
    assert_eq!(demo.header.agent_classes, Some(vec!["person".to_owned()]));
    assert_eq!(demo.header.predicates.len(), kitchen::PREDICATES.len());
}

#[test]
fn same_seed_same_demo() {
    let a = kitchen::generate(&cfg(3), 42).unwrap();
    let b = kitchen::generate(&cfg(3), 42).unwrap();
    assert_eq!(a.frames, b.frames);
    assert_eq!(a.truth, b.truth);
    assert_ne!(a.frames, kitchen::generate(&cfg(3), 7).unwrap().frames);
}

#[test]
fn distributions_are_valid_and_refer_to_detections() {
    let demo = kitchen::generate(
        &KitchenConfig {
            bystander: true,
            ..cfg(2)
        },
        3,
    )
    .unwrap();
    assert!(demo.truth.objects.iter().filter(|o| o.agent).count() == 2);
    for f in &demo.frames {
        assert!(f.objects.iter().all(|o| o.id.is_none()));
        for r in &f.relations {
            assert!(r.subject < f.objects.len() && r.object < f.objects.len());
            assert_ne!(r.subject, r.object);
            let RelScores::Dist(d) = &r.scores else {
                panic!("kitchen relations are distributions")
            };
            assert_eq!(d.len(), kitchen::PREDICATES.len());
            assert!(d.iter().all(|(_, s)| (0.0..=1.0).contains(&s)));
            assert!(d.iter().map(|x| x.1).sum::<f64>() <= 1.0 + 1e-9);
        }
    }
}

/// With a perfect detector the detections come in truth order (equal scores, stable
/// sort), so truth ids can stand for track ids: the per-layer argmax of the
/// multi-layer graph should then give back the true relations in most frames.
#[test]
fn per_layer_argmax_recovers_the_truth() {
    let c = KitchenConfig {
        noise: NoiseConfig::none(),
        ..cfg(4)
    };
    let mut demo = kitchen::generate(&c, 12).unwrap();
    let mut b = MultiLayerBuilder::new(MultiLayerConfig::default(), LayerTable::default_table());
    let mut g = FrameGraph::default();
    let (mut agree, mut total, mut spurious) = (0usize, 0usize, 0usize);
    for (f, ft) in demo.frames.iter_mut().zip(&demo.truth.frames) {
        for (o, tb) in f.objects.iter_mut().zip(&ft.boxes) {
            assert_eq!(o.bbox.to_array(), tb.bbox);
            o.id = Some(tb.id);
        }
        b.build(f, &demo.vocab, &mut g);
        let got: BTreeSet<(u64, String, u64, Layer)> = g
            .edges
            .iter()
            .filter(|e| matches!(e.layer, Layer::Topological | Layer::Functional))
            .map(|e| {
                (
                    e.subject,
                    demo.vocab.predicate_name(e.predicate).to_owned(),
                    e.object,
                    e.layer,
                )
            })
            .collect();
        for r in &ft.relations {
            total += 1;
            if got.contains(&(r.subject, r.predicate.clone(), r.object, r.layer)) {
                agree += 1;
            }
        }
        // Edges on pairs with no true relation in that layer.
        spurious += got
            .iter()
            .filter(|(s, _, o, l)| {
                !ft.relations
                    .iter()
                    .any(|r| r.subject == *s && r.object == *o && r.layer == *l)
            })
            .count();
    }
    let recall = agree as f64 / total as f64;
    assert!(recall > 0.88 && recall < 0.99, "recall {recall}");
    // Stray edges exist (the long tail) but stay rare: well under one per frame.
    let per_frame = spurious as f64 / demo.frames.len() as f64;
    assert!(per_frame < 0.2, "{per_frame} spurious edges per frame");
}

#[test]
fn frames_round_trip_through_the_native_format() {
    let demo = kitchen::generate(&cfg(1), 2).unwrap();
    round_trip(&demo);
}
