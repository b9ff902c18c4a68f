"""grasp.OCSort against boxmot 25's OcSort on the golden sequences of grasp-track (the rows
boxmot wrote), and its handling of bad input."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

import grasp
from conftest import GOLDEN

BOX_TOL = 0.01
SCORE_TOL = 0.5e-4 + 1e-9


def read_det(path):
    """MOTChallenge det.txt as {frame: (N, 6) [x1, y1, x2, y2, score, class 0]}, and the last frame."""
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    by = defaultdict(list)
    for r in rows:
        by[int(r[0])].append([r[2], r[3], r[2] + r[4], r[3] + r[5], r[6], 0.0])
    last = int(rows[:, 0].max())
    return {f: np.array(v, dtype=np.float64) for f, v in by.items()}, last


def read_tracks(path):
    """Golden tracks: {frame: [(id, x, y, w, h, score), ...]} in the file's row order."""
    by = defaultdict(list)
    for r in np.loadtxt(path, delimiter=",", ndmin=2):
        by[int(r[0])].append((int(r[1]), r[2], r[3], r[4], r[5], r[6]))
    return by


@pytest.mark.parametrize("seq", ["synth20", "hard60", "synth200"])
@pytest.mark.parametrize("use_byte", [False, True])
def test_golden_sequences_row_for_row(seq, use_byte):
    dets, last = read_det(GOLDEN / seq / "det.txt")
    golden = read_tracks(GOLDEN / seq / ("tracks_iou_byte.txt" if use_byte else "tracks_iou.txt"))
    # The golden parameters (the reference's defaults).
    t = grasp.OCSort(det_thresh=0.6, max_age=30, min_hits=3, iou_threshold=0.3, delta_t=3,
                     inertia=0.2, use_byte=use_byte)
    empty = np.empty((0, 6))
    last = max(last, max(golden))
    rows = 0
    for f in range(1, last + 1):
        d = dets.get(f, empty)
        out = t.update(d)
        assert out.dtype == np.float64 and out.ndim == 2 and out.shape[1] == 8
        g = golden.get(f, [])
        assert len(out) == len(g), f"{seq} frame {f}: {len(out)} tracks, golden {len(g)}"
        for row, (gid, x, y, w, h, s) in zip(out, g):
            x1, y1, x2, y2, tid, score, cls, di = row
            # boxmot's ids start at 0; the golden files add 1.
            assert int(tid) + 1 == gid, f"{seq} frame {f}: id {int(tid)} for golden {gid - 1}"
            assert abs(x1 - x) <= BOX_TOL and abs(y1 - y) <= BOX_TOL
            assert abs((x2 - x1) - w) <= BOX_TOL and abs((y2 - y1) - h) <= BOX_TOL
            assert abs(score - s) <= SCORE_TOL
            assert cls == 0
            # det_index names the detection the track took in this frame.
            assert d[int(di), 4] == pytest.approx(score)
        rows += len(out)
    assert rows == sum(len(v) for v in golden.values())
    assert t.frame_count == last


def test_per_class_keeps_classes_apart():
    t = grasp.OCSort(per_class=True, min_hits=1)
    # Two objects of different classes at the same place, one more far away.
    dets = np.array([[0, 0, 20, 40, 0.9, 1], [0, 0, 20, 40, 0.9, 2], [100, 0, 120, 40, 0.9, 1]], float)
    for _ in range(4):
        out = t.update(dets)
    assert len(out) == 3
    assert sorted(out[:, 4].astype(int).tolist()) == [0, 1, 2]
    for row in out:
        assert row[6] == dets[int(row[7]), 5]


def test_input_forms():
    t = grasp.OCSort()
    # float32 arrays, lists, and Fortran-ordered arrays are taken as float64 rows.
    t.update(np.array([[0, 0, 10, 10, 0.9, 0]], dtype=np.float32))
    t.update([[0, 0, 10, 10, 0.9, 0]])
    out = t.update(np.asfortranarray(np.array([[0, 0, 10, 10, 0.9, 0], [50, 50, 60, 60, 0.9, 0]])))
    assert out.shape == (2, 8)
    assert t.update(np.empty((0, 6))).shape[1] == 8


@pytest.mark.parametrize(
    "dets, message",
    [
        (np.zeros((2, 5)), "shape (N, 6)"),
        (np.zeros(6), "shape (N, 6)"),
        (np.array([[0, 0, 10, np.nan, 0.9, 0]]), "dets[0, 3] = NaN"),
        (np.array([[0, 0, 10, 10, 0.9, 1.5]]), "dets[0, 5] = 1.5"),
        (np.array([[0, 0, 10, 10, 0.9, -1]]), "class id"),
        ([["a", 0, 0, 0, 0, 0]], "could not convert"),
    ],
)
def test_bad_detections(dets, message):
    with pytest.raises(ValueError) as e:
        grasp.OCSort().update(dets)
    assert message in str(e.value)


def test_boxmot_calls_with_an_image_give_the_same_tracks():
    # boxmot's call is update(dets, img[, embs]); OC-SORT uses no appearance: ignored.
    a, b = grasp.OCSort(min_hits=1), grasp.OCSort(min_hits=1)
    img = np.zeros((48, 64, 3), np.uint8)
    calls = [
        lambda d: b.update(d, img),
        lambda d: b.update(d, img, None),
        lambda d: b.update(dets=d, img=img, embs=np.zeros((2, 8))),
    ]
    for k in range(5):
        dets = np.array([[10 + 2 * k, 10, 30 + 2 * k, 50, 0.9, 0], [100, 0, 120, 40, 0.8, 1]], float)
        want = a.update(dets)
        assert np.array_equal(calls[k % 3](dets), want), k
    assert b.frame_count == 5


def test_more_detections_in_a_frame_than_the_cap_are_refused():
    t = grasp.OCSort()
    rng = np.random.default_rng(0)

    def dets(n):
        xy = rng.uniform(0, 1000, (n, 2))
        return np.column_stack([xy, xy + 20, np.full(n, 0.9), np.zeros(n)])

    # Before the cap, two frames of 60,000 asked for a 60,000 x 60,000 cost matrix (29 GB).
    for _ in range(2):
        with pytest.raises(ValueError, match="dets: 60000 detections in one frame, more than the cap of 4096 per frame"):
            t.update(dets(60_000))
    assert t.frame_count == 0
    assert t.update(dets(4096)).shape[1] == 8
    with pytest.raises(ValueError, match="4097 detections"):
        t.update(dets(4097))


def test_bad_parameters():
    with pytest.raises(ValueError, match="max_age"):
        grasp.OCSort(max_age=10**6)
    with pytest.raises(ValueError, match="asso_func"):
        grasp.OCSort(asso_func="nope")
    with pytest.raises(ValueError, match="det_thresh"):
        grasp.OCSort(det_thresh=float("nan"))
