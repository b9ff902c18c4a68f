use super::*;
use crate::multilayer::{Edge, Node};

mod reference;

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

/// xorshift64*, so that the differential test needs no RNG crate.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len() as u64) as usize]
    }
}

/// Every query of the graph, for one frame, compared between the two.
fn assert_same(new: &ContinuousGraph, old: &reference::ContinuousGraph, ids: &[NodeId], ctx: &str) {
    assert_eq!(new.frame(), old.frame(), "{ctx}");
    assert_eq!(new.time().to_bits(), old.time().to_bits(), "{ctx}");
    assert_eq!(new.cell_count(), old.cell_count(), "{ctx}: cell_count");
    let mut a: Vec<_> = new.nodes().cloned().collect();
    let mut b: Vec<_> = old.nodes().cloned().collect();
    a.sort_by_key(|n| n.id);
    b.sort_by_key(|n| n.id);
    assert_eq!(a, b, "{ctx}: nodes");
    let now = new.frame().unwrap();
    let back = now.saturating_sub(new.config.history_frames);
    for l in Layer::ALL {
        for f in back..=now + 1 {
            assert_eq!(
                new.relations(l, f),
                old.relations(l, f),
                "{ctx}: relations({l:?}, {f})"
            );
            for &s in ids {
                assert_eq!(
                    new.relations_of(s, l, f),
                    old.relations_of(s, l, f),
                    "{ctx}: relations_of({s}, {l:?}, {f})"
                );
                assert_eq!(
                    new.has_relations_of(s, l, f),
                    old.has_relations_of(s, l, f),
                    "{ctx}: has_relations_of({s}, {l:?}, {f})"
                );
            }
        }
        for &s in ids {
            for &o in ids {
                let (x, y) = (new.relation(s, o, l), old.relation(s, o, l));
                assert_eq!(
                    x.map(|r| (r.0, r.1.to_bits())),
                    y.map(|r| (r.0, r.1.to_bits())),
                    "{ctx}: relation({s}, {o}, {l:?})"
                );
            }
        }
    }
    for &id in ids {
        assert_eq!(new.is_agent(id), old.is_agent(id), "{ctx}: is_agent({id})");
        assert_eq!(new.node(id), old.node(id), "{ctx}: node({id})");
    }
}

/// The sparse cells against the dense pairs of the previous implementation (kept in
/// `reference`), on random streams: nodes that flicker, vanish and expire, gaps in
/// frames and time (also time standing still or going back), sticky and noisy
/// predicates in every layer, scores outside [0, 1], duplicate and unsorted edges,
/// edges on nodes not in the frame, and random parameters. Every change (to the bit)
/// and every query must agree at every frame.
#[test]
fn sparse_cells_agree_with_the_dense_reference() {
    let ids: Vec<NodeId> = (1..=6).collect();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for run in 0..300 {
        let cfg = GraphConfig {
            theta: rng.below(5) as u32,
            sigma: rng.pick(&[0.0, 0.5, 2.0]),
            decay_per_s: rng.pick(&[0.0, 0.5, 3.0]),
            remove_below: rng.pick(&[0.0, 0.1, 0.5]),
            node_ttl_s: rng.pick(&[0.05, 0.5, 2.0, f64::NAN]),
            history_frames: rng.pick(&[0, 1, 3, 11, 41]),
        };
        let mut new = ContinuousGraph::new(cfg);
        let mut old = reference::ContinuousGraph::new(cfg);
        new.set_agent_classes(vec![0]);
        old.set_agent_classes(vec![0]);
        // How often each node is detected, and the predicate each pair and layer tends
        // to show (none: no edge).
        let presence: Vec<u64> = ids
            .iter()
            .map(|_| rng.pick(&[0, 30, 70, 95, 100]))
            .collect();
        let density = rng.pick(&[10, 40, 80]);
        let noise = rng.pick(&[0, 10, 30]);
        let mut truth = vec![None; ids.len() * ids.len() * 4];
        let (mut k, mut t) = (rng.below(3), 0.0);
        for step in 0..120 {
            for v in truth.iter_mut() {
                if rng.chance(5) {
                    *v = if rng.chance(density) {
                        Some(rng.below(3) as PredId)
                    } else {
                        None
                    };
                }
            }
            let mut nodes = Vec::new();
            for (&id, &p) in ids.iter().zip(&presence) {
                if rng.chance(p) {
                    nodes.push(Node {
                        class: rng.below(3) as ClassId,
                        score: rng.unit(),
                        ..node(id)
                    });
                }
            }
            let mut edges = Vec::new();
            for (si, &s) in ids.iter().enumerate() {
                for (oi, &o) in ids.iter().enumerate() {
                    if s == o {
                        continue;
                    }
                    let seen = |id| nodes.iter().any(|n: &Node| n.id == id);
                    // Now and then an edge on a node the frame does not have.
                    if !(seen(s) && seen(o) || rng.chance(3)) {
                        continue;
                    }
                    for l in Layer::ALL {
                        let mut p = truth[(si * ids.len() + oi) * 4 + l.index()];
                        if rng.chance(noise) {
                            p = if rng.chance(50) {
                                None
                            } else {
                                Some(rng.below(4) as PredId)
                            };
                        }
                        let Some(p) = p else { continue };
                        let n = if rng.chance(5) { 2 } else { 1 };
                        for _ in 0..n {
                            edges.push(Edge {
                                subject: s,
                                object: o,
                                layer: l,
                                predicate: p + rng.below(n) as PredId,
                                score: rng.unit() * 1.3 - 0.1,
                            });
                        }
                    }
                }
            }
            // An edge on a node never seen.
            if rng.chance(2) {
                edges.push(Edge {
                    subject: 1,
                    object: 99,
                    layer: Layer::Topological,
                    predicate: 0,
                    score: 0.9,
                });
            }
            if rng.chance(10) {
                // Unsorted: the graph sorts them (stably) itself.
                for i in (1..edges.len()).rev() {
                    let j = rng.below(i as u64 + 1) as usize;
                    edges.swap(i, j);
                }
            }
            let g = FrameGraph {
                index: k,
                t,
                nodes,
                edges,
            };
            // The reference needs them sorted (its contract): stably, as the new one does.
            let mut sorted = g.clone();
            sorted.edges.sort_by_key(|e| (e.subject, e.object, e.layer));
            let ctx = format!("run {run} step {step} frame {k} {cfg:?}");
            let a = new.update(&g).to_vec();
            let b = old.update(&sorted).to_vec();
            assert_eq!(a.len(), b.len(), "{ctx}: changes {a:?} vs {b:?}");
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x, y, "{ctx}");
                assert_eq!(x.from_weight.to_bits(), y.from_weight.to_bits(), "{ctx}");
            }
            assert_same(&new, &old, &[ids.as_slice(), &[99]].concat(), &ctx);
            k += if rng.chance(10) { 1 + rng.below(5) } else { 1 };
            t += match rng.below(20) {
                0 => 0.0,
                1 => -0.02,
                2 => 0.5 + rng.unit(),
                _ => (1.0 + rng.unit() * 0.2) / 30.0,
            };
        }
    }
}

/// The frame's walk streams every cell through the cache, so a cell's size is its
/// cost at 200 objects: the history's header lives on the heap with its entries.
#[test]
fn a_cell_is_72_bytes() {
    assert_eq!(std::mem::size_of::<super::Cell>(), 72);
}
