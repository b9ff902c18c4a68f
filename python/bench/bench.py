"""Benchmarks of the Python package, each against its baseline in the same process.

1. ``grasp.OCSort.update`` against boxmot's ``OcSort.update`` (same parameters), per frame
   on a synthetic 50-object sequence; both trackers' tracks are compared row for row.
2. ``grasp.learn`` on the 41-minute synthetic stream of ``grasp bench stream`` against the
   ``grasp learn`` binary on the same file.

Run it with a Python that has grasp installed, and boxmot for part 1 (boxmot pulls torch:
keep it out of the test environment)::

    python python/bench/bench.py --grasp target/release/grasp [--frames 73800] [--skip-boxmot]
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import grasp


def sequence(objects: int, frames: int, seed: int = 0):
    """Detections (N, 6) per frame: boxes moving at constant speed with jitter, 5 % misses,
    a few false positives, scores in [0.3, 1)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform([0, 0], [1800, 1000], size=(objects, 2))
    vel = rng.uniform(-3, 3, size=(objects, 2))
    size = rng.uniform([30, 60], [80, 160], size=(objects, 2))
    out = []
    for _ in range(frames):
        pos = pos + vel
        bounce = (pos < 0) | (pos > [1840, 1000])
        vel[bounce] *= -1
        keep = rng.random(objects) > 0.05
        p = pos[keep] + rng.normal(0, 1.5, size=(keep.sum(), 2))
        s = size[keep]
        score = rng.uniform(0.3, 1.0, size=keep.sum())
        d = np.column_stack([p, p + s, score, np.zeros(keep.sum())])
        fp = rng.uniform([0, 0], [1800, 1000], size=(2, 2))
        d = np.vstack([d, np.column_stack([fp, fp + 40, rng.uniform(0.3, 0.7, 2), np.zeros(2)])])
        out.append(d)
    return out


def time_updates(tracker, seq):
    times, outs = [], []
    for d in seq:
        t0 = time.perf_counter()
        o = tracker.update(d, None) if tracker.__class__.__module__.startswith("boxmot") else tracker.update(d)
        times.append(time.perf_counter() - t0)
        outs.append(o)
    return times, outs


def bench_ocsort(objects: int, frames: int, skip_boxmot: bool) -> None:
    seq = sequence(objects, frames)
    params = dict(det_thresh=0.6, max_age=30, min_hits=3, iou_threshold=0.3, delta_t=3, inertia=0.2, use_byte=False)
    ours_t, ours = time_updates(grasp.OCSort(**params), seq)
    print(f"OC-SORT, {objects} objects, {frames} frames, {sum(len(d) for d in seq)} detections")
    ms = lambda v: f"mean {statistics.mean(v) * 1e3:.3f} ms, median {statistics.median(v) * 1e3:.3f} ms"
    print(f"  grasp.OCSort.update:   {ms(ours_t)} per frame")
    if skip_boxmot:
        return
    try:
        from boxmot import OcSort
        import boxmot
    except ImportError as e:
        print(f"  boxmot: not importable ({e}); run with --skip-boxmot or install boxmot")
        return
    theirs_t, theirs = time_updates(OcSort(**params), seq)
    print(f"  boxmot {boxmot.__version__} OcSort.update: {ms(theirs_t)} per frame")
    print(f"  ratio (boxmot / grasp, mean): {statistics.mean(theirs_t) / statistics.mean(ours_t):.1f}x")
    same = sum(
        1
        for a, b in zip(ours, theirs)
        if a.shape == b.shape and np.array_equal(a[:, 4], b[:, 4]) and np.allclose(a[:, :4], b[:, :4], atol=0.01)
    )
    print(f"  frames with identical tracks (ids, order, boxes within 0.01 px): {same} of {frames}")


def bench_learn(exe: str, frames: int, runs: int) -> None:
    with tempfile.TemporaryDirectory(prefix="grasp-pybench-") as tmp:
        d = pathlib.Path(tmp)
        # grasp bench stream writes the streams (and times the CLI once on each).
        subprocess.run([exe, "bench", "stream", "--frames", str(frames), "--short", "300", "--dir", str(d)],
                       check=True, stdout=subprocess.DEVNULL)
        stream = d / f"stream-{frames}.jsonl"
        mib = stream.stat().st_size / 2**20
        cli, py = [], []
        for i in range(runs):
            t0 = time.perf_counter()
            subprocess.run([exe, "learn", str(stream), "--out", str(d / f"cli-{i}"), "--quiet"], check=True)
            cli.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            r = grasp.learn(stream)
            py.append(time.perf_counter() - t0)
        expected = (d / "cli-0" / "domain.pddl").read_text()
        print(f"learn, {frames} frames ({mib:.0f} MiB), {runs} runs each, alternating")
        print(f"  grasp learn (binary): " + ", ".join(f"{t:.2f}" for t in cli) + f" s; median {statistics.median(cli):.2f} s")
        print(f"  grasp.learn (Python): " + ", ".join(f"{t:.2f}" for t in py) + f" s; median {statistics.median(py):.2f} s")
        print(f"  Python / binary (median): {statistics.median(py) / statistics.median(cli):.3f}")
        print(f"  same domain as the binary: {r.domain == expected}; {len(r.actions)} actions")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grasp", default="target/release/grasp", help="the grasp binary to compare grasp.learn with")
    ap.add_argument("--frames", type=int, default=73_800, help="frames of the learn stream (73,800 = 41 min at 30 fps)")
    ap.add_argument("--runs", type=int, default=3, help="runs of each learner")
    ap.add_argument("--objects", type=int, default=50, help="objects of the OC-SORT sequence")
    ap.add_argument("--track-frames", type=int, default=1000, help="frames of the OC-SORT sequence")
    ap.add_argument("--skip-boxmot", action="store_true", help="time grasp.OCSort alone")
    ap.add_argument("--skip-learn", action="store_true", help="no learn benchmark")
    a = ap.parse_args()
    print(f"Python {sys.version.split()[0]}, numpy {np.__version__}, grasp {grasp.__version__}")
    bench_ocsort(a.objects, a.track_frames, a.skip_boxmot)
    if not a.skip_learn:
        bench_learn(a.grasp, a.frames, a.runs)


if __name__ == "__main__":
    main()
