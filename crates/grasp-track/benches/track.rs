//! Per-frame cost of `OcSort::update` on the golden sequences.
//!
//! Each iteration runs a fresh tracker over the whole 300-frame sequence; the reported
//! throughput (elements = frames) gives the per-frame time. boxmot 25.0.0 on the same 2-core
//! machine: 3.9-4.8 ms/frame on synth20, 49-52 ms/frame on synth200.

use std::hint::black_box;

use criterion::{criterion_main, Criterion, Throughput};
use grasp_track::mot::{self, MotSequence};
use grasp_track::{OcSort, OcSortConfig, Track};

fn load(seq: &str) -> MotSequence {
    let path = format!("{}/tests/data/{seq}/det.txt", env!("CARGO_MANIFEST_DIR"));
    mot::read_det_file(path).expect("det.txt")
}

fn run(seq: &MotSequence, cfg: &OcSortConfig, out: &mut Vec<Track>) -> usize {
    let mut t = OcSort::new(cfg.clone()).expect("config");
    let mut n = 0;
    for (_, dets) in seq.iter() {
        t.update_into(black_box(dets), out);
        n += out.len();
    }
    n
}

fn bench(c: &mut Criterion) {
    for name in ["synth20", "synth200"] {
        let seq = load(name);
        let mut g = c.benchmark_group(name);
        g.throughput(Throughput::Elements(u64::from(seq.num_frames())));
        if name == "synth200" {
            g.sample_size(30);
        }
        for (mode, use_byte) in [("iou", false), ("iou_byte", true)] {
            let cfg = OcSortConfig {
                use_byte,
                ..OcSortConfig::default()
            };
            let mut out = Vec::new();
            g.bench_function(mode, |b| b.iter(|| run(&seq, &cfg, &mut out)));
        }
        g.finish();
    }
}

/// The criterion group, in a private module: the macro defines a `pub fn benches`.
mod group {
    criterion::criterion_group!(benches, super::bench);
}
criterion_main!(group::benches);
