//! Per-frame cost of Phase I after parsing: multi-layer graph (per-layer argmax over
//! full distributions), continuous-graph update and Algorithm 1, at 20 and 200
//! objects with 38 predicates on every ordered pair.
//!
//! `cargo bench -p grasp-learn --bench phase1`
//!
//! Beside it, `phase1_limit_per_frame`: the same frames' scores, copied into one array
//! per frame, read once with the relation threshold's compare and nothing else. That
//! is the floor of a frame on this machine (every score has to be read), measured in
//! the same run; at 200 objects it is the machine's memory bandwidth. After criterion
//! the binary times the two again, taking turns, and prints their ratio, with a
//! third beside them: the scores read once where they lie, a vector per relation, so
//! that the ratio splits into the input's layout and Phase I's own work
//! (`GRASP_BENCH_RATIO=1`: that alone, without criterion).
//!
//! With `GRASP_BENCH_FRAMES=N` set the binary skips criterion and runs N frames at 20 objects and
//! N/10 at 200 once (`GRASP_BENCH_OBJECTS=20` or `200`: that size alone), so that `valgrind --tool=callgrind --toggle-collect='*fixed_frames*'` gives
//! instruction counts that repeat from run to run (wall time moves with the load of the
//! machine).

use criterion::{BenchmarkId, Criterion, Throughput};
use grasp_core::{BBox, Dist, Frame, LayerTable, Object, RelScores, Relation, Vocab};
use grasp_graph::{ContinuousGraph, FrameGraph, GraphConfig, MultiLayerBuilder, MultiLayerConfig};
use grasp_learn::{ActionExtractor, ExtractConfig};
use std::sync::Arc;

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
    // One list for every distribution of the stream, as the readers share it.
    let list: Arc<[u32]> = preds.clone().into();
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
                    let d = (0..preds.len())
                        .map(|j| {
                            if j == boosted {
                                0.5
                            } else {
                                0.5 * rng.next() / preds.len() as f64
                            }
                        })
                        .collect();
                    relations.push(Relation {
                        subject: s,
                        object: o,
                        scores: RelScores::Dist(Dist::new(list.clone(), d)),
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

/// The state one run carries from frame to frame.
struct Pipeline {
    builder: MultiLayerBuilder,
    graph: ContinuousGraph,
    x: ActionExtractor,
    fg: FrameGraph,
    out: Vec<grasp_learn::GroundedAction>,
    k: u64,
}

impl Pipeline {
    fn new(vocab: &Vocab) -> Self {
        let mut graph = ContinuousGraph::new(GraphConfig::default());
        graph.set_agent_classes(vec![vocab.classes.get("person").unwrap()]);
        Self {
            builder: MultiLayerBuilder::new(
                MultiLayerConfig::default(),
                LayerTable::default_table(),
            ),
            graph,
            x: ActionExtractor::new(ExtractConfig::default()),
            fg: FrameGraph::default(),
            out: Vec::new(),
            k: 0,
        }
    }

    /// One frame: the frame graph, the continuous graph, Algorithm 1.
    fn frame(&mut self, fs: &[Frame], vocab: &Vocab) {
        let k = self.k;
        let f = &fs[(k as usize) % fs.len()];
        self.builder.build(f, vocab, &mut self.fg);
        self.fg.index = k;
        self.fg.t = k as f64 / 30.0;
        let changes = self.graph.update(&self.fg).to_vec();
        self.x.step(&self.graph, &changes, &mut self.out);
        self.out.clear();
        self.k += 1;
    }
}

/// `n` frames through a fresh pipeline; the only function callgrind counts.
#[inline(never)]
fn fixed_frames(fs: &[Frame], vocab: &Vocab, n: usize) -> u64 {
    let mut p = Pipeline::new(vocab);
    for _ in 0..n {
        p.frame(fs, vocab);
    }
    p.graph.cell_count() as u64 + p.k
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("phase1_per_frame");
    for (n, count) in [(20usize, 60usize), (200, 3)] {
        let mut vocab = Vocab::default();
        let fs = frames(n, count, &mut vocab);
        group.throughput(Throughput::Elements(1));
        group.sample_size(if n > 100 { 10 } else { 50 });
        group.bench_with_input(BenchmarkId::new("objects", n), &n, |b, _| {
            let mut p = Pipeline::new(&vocab);
            b.iter(|| p.frame(&fs, &vocab));
        });
    }
    group.finish();
}

/// The continuous graph and Algorithm 1 alone, over frame graphs built beforehand: the
/// part of a frame after the multi-layer graph, timed without the builder's cost.
fn bench_graph(c: &mut Criterion) {
    let mut group = c.benchmark_group("phase1_graph_per_frame");
    for (n, count) in [(20usize, 60usize), (200, 3)] {
        let mut vocab = Vocab::default();
        let fs = frames(n, count, &mut vocab);
        let mut p = Pipeline::new(&vocab);
        let mut fgs: Vec<FrameGraph> = fs
            .iter()
            .map(|f| {
                let mut fg = FrameGraph::default();
                p.builder.build(f, &vocab, &mut fg);
                fg
            })
            .collect();
        group.throughput(Throughput::Elements(1));
        group.sample_size(if n > 100 { 10 } else { 50 });
        group.bench_with_input(BenchmarkId::new("objects", n), &n, |b, _| {
            b.iter(|| {
                let k = p.k;
                let len = fgs.len();
                let fg = &mut fgs[(k as usize) % len];
                fg.index = k;
                fg.t = k as f64 / 30.0;
                let changes = p.graph.update(fg).to_vec();
                p.x.step(&p.graph, &changes, &mut p.out);
                p.out.clear();
                p.k += 1;
            });
        });
    }
    group.finish();
}

/// Every frame's scores, in one contiguous array per frame (the limit's input).
fn flat_scores(fs: &[Frame]) -> Vec<Vec<f64>> {
    fs.iter()
        .map(|f| {
            f.relations
                .iter()
                .flat_map(|r| match &r.scores {
                    RelScores::Dist(d) => d.scores.as_slice(),
                    RelScores::Single { .. } => &[],
                })
                .copied()
                .collect()
        })
        .collect()
}

/// One read of a frame's scores: how many reach the threshold. A count vectorizes, so
/// the loop runs at the speed the memory delivers the scores.
#[inline(never)]
fn scan(scores: &[f64], thr: f64) -> usize {
    scores.iter().filter(|&&x| x >= thr).count()
}

/// One read of a frame's scores where they lie, a vector per relation as the readers
/// fill them: the limit of a frame with this input's layout (the relation records and
/// each vector's heap header are read too), between [`scan`] and Phase I.
#[inline(never)]
fn scan_in_place(f: &Frame, thr: f64) -> usize {
    f.relations
        .iter()
        .map(|r| match &r.scores {
            RelScores::Dist(d) => scan(&d.scores, thr),
            RelScores::Single { .. } => 0,
        })
        .sum()
}

/// The frames of [`bench`], scanned once each ([`scan`]): the limit of a frame.
fn bench_limit(c: &mut Criterion) {
    let mut group = c.benchmark_group("phase1_limit_per_frame");
    let thr = MultiLayerConfig::default().rel_threshold;
    for (n, count) in [(20usize, 60usize), (200, 3)] {
        let mut vocab = Vocab::default();
        let flat = flat_scores(&frames(n, count, &mut vocab));
        group.throughput(Throughput::Elements(1));
        group.sample_size(if n > 100 { 10 } else { 50 });
        group.bench_with_input(BenchmarkId::new("objects", n), &n, |b, _| {
            let mut k = 0;
            b.iter(|| {
                k += 1;
                scan(&flat[k % flat.len()], thr)
            });
        });
    }
    group.finish();
}

/// Phase I, the limit and the scores read where they lie, taking turns in batches, so
/// that all three see the same machine: the medians per frame and the ratios to the
/// limit.
fn ratio_to_limit() {
    let thr = MultiLayerConfig::default().rel_threshold;
    println!("\nphase1 against the limit (one read of the scores), taking turns:");
    for (n, count, batch) in [(20usize, 60usize, 600usize), (200, 3, 6)] {
        let mut vocab = Vocab::default();
        let fs = frames(n, count, &mut vocab);
        let flat = flat_scores(&fs);
        let mut p = Pipeline::new(&vocab);
        let (mut full, mut floor, mut lying) = (Vec::new(), Vec::new(), Vec::new());
        let mut hits = 0;
        for round in 0..41 {
            let t = std::time::Instant::now();
            for _ in 0..batch {
                p.frame(&fs, &vocab);
            }
            let a = t.elapsed().as_secs_f64() / batch as f64;
            let t = std::time::Instant::now();
            for k in 0..batch {
                hits += std::hint::black_box(scan(&flat[k % flat.len()], thr));
            }
            let b = t.elapsed().as_secs_f64() / batch as f64;
            let t = std::time::Instant::now();
            for k in 0..batch {
                hits += std::hint::black_box(scan_in_place(&fs[k % fs.len()], thr));
            }
            let c = t.elapsed().as_secs_f64() / batch as f64;
            // The first round warms the caches and the graph up.
            if round > 0 {
                full.push(a);
                floor.push(b);
                lying.push(c);
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (a, b, c) = (median(&mut full), median(&mut floor), median(&mut lying));
        println!(
            "  {n} objects: phase1 {:.1} us, limit {:.1} us ({:.1} MB of scores), {:.2}x the limit",
            a * 1e6,
            b * 1e6,
            flat[0].len() as f64 * 8.0 / 1e6,
            a / b,
        );
        println!(
            "    the scores read where they lie (a vector per relation): {:.1} us, {:.2}x the limit",
            c * 1e6,
            c / b,
        );
        std::hint::black_box(hits);
    }
}

/// The criterion group, in a private module: the macro defines a `pub fn benches`.
mod group {
    criterion::criterion_group!(
        benches,
        super::bench,
        super::bench_graph,
        super::bench_limit
    );
}

fn main() {
    if let Some(n) = std::env::var("GRASP_BENCH_FRAMES")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        let only = std::env::var("GRASP_BENCH_OBJECTS")
            .ok()
            .and_then(|v| v.parse::<usize>().ok());
        for (objects, count, n) in [(20usize, 60usize, n), (200, 3, n.div_ceil(10))] {
            if only.is_some_and(|o| o != objects) {
                continue;
            }
            let mut vocab = Vocab::default();
            let fs = frames(objects, count, &mut vocab);
            let r = fixed_frames(&fs, &vocab, n);
            println!("{objects} objects: {n} frames ({r})");
        }
        return;
    }
    if std::env::var_os("GRASP_BENCH_RATIO").is_some() {
        ratio_to_limit();
        return;
    }
    group::benches();
    Criterion::default().configure_from_args().final_summary();
    // Only a full run (no filter) prints the ratio.
    if std::env::args().skip(1).all(|a| a.starts_with('-')) {
        ratio_to_limit();
    }
}
