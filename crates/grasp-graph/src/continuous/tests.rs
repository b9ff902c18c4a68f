use super::*;
use crate::multilayer::{Edge, Node};

const ABOVE: PredId = 8;
const BELOW: PredId = 5;

fn node(id: NodeId) -> Node {
    Node {
        id,
        class: 0,
        bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
        score: 0.9,
    }
}

/// A frame at 30 fps with nodes 1 and 2 and, optionally, one topological edge 1 -> 2.
fn frame(k: u64, pred: Option<PredId>, score: f64) -> FrameGraph {
    FrameGraph {
        index: k,
        t: k as f64 / 30.0,
        nodes: vec![node(1), node(2)],
        edges: pred
            .map(|p| Edge {
                subject: 1,
                object: 2,
                layer: Layer::Topological,
                predicate: p,
                score,
            })
            .into_iter()
            .collect(),
    }
}

fn run(g: &mut ContinuousGraph, seq: &[Option<PredId>]) -> Vec<Option<PredId>> {
    let start = g.frame().map_or(0, |f| f + 1);
    seq.iter()
        .enumerate()
        .map(|(i, &p)| {
            g.update(&frame(start + i as u64, p, 0.8));
            g.relation(1, 2, Layer::Topological).map(|r| r.0)
        })
        .collect()
}

#[test]
fn state_refinement_follows_the_papers_example() {
    // Fig. 3 of the paper: with theta = 3, a single "below" (5) between "above" (8)
    // is a false positive and the state stays "above".
    let mut g = ContinuousGraph::new(GraphConfig::default());
    let a = Some(ABOVE);
    let b = Some(BELOW);
    assert_eq!(
        run(&mut g, &[a, a, a]),
        [None, None, a],
        "accepted after theta = 3 observations"
    );
    assert_eq!(run(&mut g, &[a, a, b, a, a]), [a, a, a, a, a]);
    // A real change, seen three times in a row, is accepted on the third.
    assert_eq!(run(&mut g, &[b, b, b, b]), [a, a, b, b]);
    // Two in a row, interrupted, do not count.
    assert_eq!(run(&mut g, &[a, a, b, a, a, a]), [b, b, b, b, b, a]);
}

#[test]
fn theta_one_disables_refinement() {
    let mut g = ContinuousGraph::new(GraphConfig {
        theta: 1,
        ..Default::default()
    });
    assert_eq!(
        run(&mut g, &[Some(ABOVE), Some(BELOW), None]),
        [Some(ABOVE), Some(BELOW), None]
    );
}

#[test]
fn a_relation_that_stops_being_seen_ends_after_theta_absent_frames() {
    let mut g = ContinuousGraph::new(GraphConfig::default());
    let a = Some(ABOVE);
    run(&mut g, &[a, a, a]);
    assert_eq!(run(&mut g, &[None, None, None]), [a, a, None]);
}

#[test]
fn confidence_starts_at_the_detector_score_and_grows_with_sigma() {
    let cfg = GraphConfig {
        decay_per_s: 0.0,
        ..Default::default()
    };
    let mut g = ContinuousGraph::new(cfg);
    for k in 0..3 {
        g.update(&frame(k, Some(ABOVE), 0.6));
    }
    assert_eq!(g.relation(1, 2, Layer::Topological), Some((ABOVE, 0.6)));
    // Re-detected 1/30 s later: w = 0.6 + 0.5 * (1/30).
    g.update(&frame(3, Some(ABOVE), 0.6));
    let w = g.relation(1, 2, Layer::Topological).unwrap().1;
    assert!((w - (0.6 + 0.5 / 30.0)).abs() < 1e-12, "{w}");
    // Unseen for 9 frames (node 2 missing), then re-detected: the gain is
    // sigma * (tau_c - tau_r) = 0.5 * 10/30.
    for k in 4..13 {
        g.update(&FrameGraph {
            index: k,
            t: k as f64 / 30.0,
            nodes: vec![node(1)],
            edges: vec![],
        });
    }
    g.update(&frame(13, Some(ABOVE), 0.6));
    let w2 = g.relation(1, 2, Layer::Topological).unwrap().1;
    assert!((w2 - (w + 0.5 * 10.0 / 30.0)).abs() < 1e-9, "{w2}");
    // and it is clamped to 1
    for k in 14..200 {
        g.update(&frame(k, Some(ABOVE), 0.6));
    }
    assert_eq!(g.relation(1, 2, Layer::Topological).unwrap().1, 1.0);
}

#[test]
fn unseen_relations_decay_and_are_removed() {
    let cfg = GraphConfig {
        decay_per_s: 0.5,
        remove_below: 0.1,
        node_ttl_s: 100.0,
        ..Default::default()
    };
    let mut g = ContinuousGraph::new(cfg);
    for k in 0..3 {
        g.update(&frame(k, Some(ABOVE), 0.71));
    }
    // node 2 vanishes: w = 0.71 - 0.5 t; below 0.1 after 1.22 s, i.e. 37 frames.
    let mut removed_at = None;
    for k in 3..100 {
        let ch = g.update(&FrameGraph {
            index: k,
            t: k as f64 / 30.0,
            nodes: vec![node(1)],
            edges: vec![],
        });
        if let Some(c) = ch.iter().find(|c| c.to.is_none()) {
            removed_at = Some(k);
            assert!(c.from_weight < 0.1);
            break;
        }
    }
    assert_eq!(removed_at, Some(2 + 37));
    assert_eq!(g.relation(1, 2, Layer::Topological), None);
}

#[test]
fn nodes_expire_with_their_relations() {
    let cfg = GraphConfig {
        node_ttl_s: 0.5,
        ..Default::default()
    };
    let mut g = ContinuousGraph::new(cfg);
    for k in 0..3 {
        g.update(&frame(k, Some(ABOVE), 0.9));
    }
    let mut ended = false;
    for k in 3..30 {
        let ch = g.update(&FrameGraph {
            index: k,
            t: k as f64 / 30.0,
            nodes: vec![node(1)],
            edges: vec![],
        });
        ended |= ch
            .iter()
            .any(|c| c.to.is_none() && c.subject == 1 && c.object == 2);
    }
    assert!(ended);
    assert!(g.node(2).is_none());
    assert!(g.node(1).is_some());
    assert_eq!(g.cell_count(), 0);
}

#[test]
fn history_answers_queries_in_the_window() {
    let mut g = ContinuousGraph::new(GraphConfig::default());
    let a = Some(ABOVE);
    let b = Some(BELOW);
    run(&mut g, &[a, a, a, a, b, b, b, b]); // above from frame 2, below from frame 6
    let at = |g: &ContinuousGraph, k| {
        g.relations_of(1, Layer::Topological, k)
            .iter()
            .map(|t| t.predicate)
            .collect::<Vec<_>>()
    };
    assert_eq!(at(&g, 1), Vec::<PredId>::new());
    assert_eq!(at(&g, 2), [ABOVE]);
    assert_eq!(at(&g, 5), [ABOVE]);
    assert_eq!(at(&g, 6), [BELOW]);
    for k in 0..8 {
        assert_eq!(
            g.has_relations_of(1, Layer::Topological, k),
            !at(&g, k).is_empty()
        );
    }
    assert!(!g.has_relations_of(2, Layer::Topological, 7));
    assert_eq!(g.relations(Layer::Topological, 7).len(), 1);
    assert!(g.relations(Layer::Functional, 7).is_empty());
}

#[test]
fn majority_label_of_a_flickering_node() {
    let mut g = ContinuousGraph::new(GraphConfig::default());
    for (k, c) in [0, 0, 1, 0, 1, 1, 1].iter().enumerate() {
        g.update(&FrameGraph {
            index: k as u64,
            t: k as f64 / 30.0,
            nodes: vec![Node {
                class: *c,
                ..node(1)
            }],
            edges: vec![],
        });
        // 3:3 at frame 5 is a tie, kept by the class seen first
        let want = if k < 6 { 0 } else { 1 };
        assert_eq!(g.node(1).unwrap().class, want, "frame {k}");
    }
}

#[test]
fn memory_is_bounded_by_live_nodes() {
    // Objects come and go for 20,000 frames; the graph must not keep them.
    let mut g = ContinuousGraph::new(GraphConfig::default());
    for k in 0..20_000u64 {
        let base = 1 + (k / 100) * 2; // a new pair every 100 frames
        let nodes = vec![node(base), node(base + 1)];
        let edges = vec![Edge {
            subject: base,
            object: base + 1,
            layer: Layer::Topological,
            predicate: ABOVE,
            score: 0.9,
        }];
        g.update(&FrameGraph {
            index: k,
            t: k as f64 / 30.0,
            nodes,
            edges,
        });
        assert!(g.cell_count() <= 2, "frame {k}: {} cells", g.cell_count());
        assert!(g.nodes().count() <= 4);
    }
}
