//! Per-frame cost of Phase I after parsing: multi-layer graph (per-layer argmax over
//! full distributions), continuous-graph update and Algorithm 1, at 20 and 200
//! objects with 38 predicates on every ordered pair.
//!
//! `cargo bench -p grasp-learn --bench phase1`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use grasp_core::{BBox, Frame, LayerTable, Object, RelScores, Relation, Vocab};
use grasp_graph::{ContinuousGraph, FrameGraph, GraphConfig, MultiLayerBuilder, MultiLayerConfig};
use grasp_learn::{ActionExtractor, ExtractConfig};

/// IndoorVG-like predicate list, 38 names, all known to the default layer table.
const PREDICATES: [&str; 38] = [
    "on",
    "in",
    "near",
    "next to",
    "above",
    "under",
    "behind",
    "in front of",
    "left of",
    "right of",
    "on top of",
    "over",
    "against",
    "along",
    "between",
    "laying on",
    "hanging on",
    "mounted on",
    "covering",
    "at",
    "holding",
    "carrying",
    "using",
    "eating",
    "drinking",
    "touching",
    "sitting on",
    "standing on",
    "looking at",
    "watching",
    "cutting",
    "pouring",
    "wearing",
    "part of",
    "has",
    "with",
    "attached to",
    "filled with",
];

/// A tiny deterministic generator, so the bench needs no RNG crate.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn frames(n: usize, count: usize, vocab: &mut Vocab) -> Vec<Frame> {
    let person = vocab.classes.intern("person");
    let classes: Vec<u32> = ["cup", "table", "glass", "shelf", "plate", "chair"]
        .iter()
        .map(|c| vocab.classes.intern(c))
        .collect();
    let preds: Vec<u32> = PREDICATES
        .iter()
        .map(|p| vocab.predicates.intern(p))
        .collect();
    let mut rng = Lcg(42);
    (0..count)
        .map(|k| {
            let objects = (0..n)
                .map(|i| Object {
                    id: Some(i as u64 + 1),
                    class: if i == 0 {
                        person
                    } else {
                        classes[i % classes.len()]
                    },
                    bbox: BBox::new(i as f64, 0.0, i as f64 + 10.0, 10.0),
                    score: 0.9,
                })
                .collect();
            let mut relations = Vec::with_capacity(n * (n - 1));
            for s in 0..n {
                for o in 0..n {
                    if s == o {
                        continue;
                    }
                    // Long-tailed noise with one boosted predicate per pair that
                    // changes now and then, so refinement and extraction have work.
                    let boosted = (s * 7 + o * 3 + k / 20) % preds.len();
                    let d = preds
                        .iter()
                        .enumerate()
                        .map(|(j, &p)| {
                            (
                                p,
                                if j == boosted {
                                    0.5
                                } else {
                                    0.5 * rng.next() / preds.len() as f64
                                },
                            )
                        })
                        .collect();
                    relations.push(Relation {
                        subject: s,
                        object: o,
                        scores: RelScores::Dist(d),
                    });
                }
            }
            Frame {
                index: k as u64,
                t: k as f64 / 30.0,
                objects,
                relations,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("phase1_per_frame");
    for (n, count) in [(20usize, 60usize), (200, 3)] {
        let mut vocab = Vocab::default();
        let fs = frames(n, count, &mut vocab);
        let person = vocab.classes.get("person").unwrap();
        group.throughput(Throughput::Elements(1));
        group.sample_size(if n > 100 { 10 } else { 50 });
        group.bench_with_input(BenchmarkId::new("objects", n), &n, |b, _| {
            let mut builder =
                MultiLayerBuilder::new(MultiLayerConfig::default(), LayerTable::default_table());
            let mut graph = ContinuousGraph::new(GraphConfig::default());
            graph.set_agent_classes(vec![person]);
            let mut x = ActionExtractor::new(ExtractConfig::default());
            let mut fg = FrameGraph::default();
            let mut out = Vec::new();
            let mut k = 0u64;
            b.iter(|| {
                let f = &fs[(k as usize) % fs.len()];
                builder.build(f, &vocab, &mut fg);
                fg.index = k;
                fg.t = k as f64 / 30.0;
                let changes = graph.update(&fg).to_vec();
                x.step(&graph, &changes, &mut out);
                out.clear();
                k += 1;
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
