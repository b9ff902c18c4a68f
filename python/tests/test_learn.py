"""grasp.Learner / grasp.learn: the outputs of ``grasp learn`` on the same stream, the action
stream as frames are pushed, the CLI's messages for bad input and bad parameters."""

from __future__ import annotations

import json

import numpy as np
import pytest

import grasp
from conftest import report_without_timing, run_cli


def cli_outputs(demo):
    d = demo / "learned"
    return {
        "domain": (d / "domain.pddl").read_text(),
        "problem": (d / "problem.pddl").read_text(),
        "ontology": json.loads((d / "ontology.json").read_text()),
        "report": json.loads((d / "report.json").read_text()),
    }


def assert_same_as_cli(r: grasp.LearnResult, demo):
    c = cli_outputs(demo)
    assert r.domain == c["domain"]
    assert r.problem == c["problem"]
    assert r.ontology == c["ontology"]
    assert report_without_timing(r.report) == report_without_timing(c["report"])
    assert r.actions == c["report"]["actions"]


def test_learn_a_path_gives_the_cli_outputs(demo):
    r = grasp.learn(demo / "frames.jsonl")
    assert len(r.actions) >= 1
    assert_same_as_cli(r, demo)
    assert r.report["extra"]["inputs"][0]["input"] == str(demo / "frames.jsonl")


def test_pushing_dicts_gives_the_cli_outputs_and_streams_the_actions(demo):
    lines = (demo / "frames.jsonl").read_text().splitlines()
    learner = grasp.Learner()
    streamed = []
    for line in lines:
        obj = json.loads(line)
        if "objects" in obj:
            # numpy values in a frame dict are taken too.
            for o in obj["objects"]:
                o["box"] = np.array(o["box"])
        streamed += learner.push(obj)
    assert learner.frames == sum(1 for l in lines if '"header"' not in l)
    r = learner.finish()
    assert_same_as_cli(r, demo)
    # Every action of the report was streamed first, in order.
    assert [(a["trigger"], a["start_frame"]) for a in streamed] == [(a["trigger"], a["start_frame"]) for a in r.actions]
    with pytest.raises(ValueError, match="finished"):
        learner.finish()


def test_learn_an_iterable_of_lines(demo):
    with open(demo / "frames.jsonl") as f:
        r = grasp.learn(f)
    assert_same_as_cli(r, demo)


def test_config_keys_are_the_cli_flags(demo):
    path = demo / "frames.jsonl"
    r = grasp.learn(path, zeta=5, slack=0, mode="literal", tracker_grouping="agents-apart", name="dinner")
    c = r.report["extra"]["config"]
    assert c["extract"]["zeta"] == 5 and c["extract"]["slack"] == 0
    assert c["extract"]["mode"] == "literal"
    assert c["tracking"]["grouping"] == "agents_apart"
    assert r.domain.startswith("(define (domain dinner)")
    out = demo / "cli-zeta5"
    assert run_cli("learn", path, "--out", out, "--quiet", "--zeta", "5", "--slack", "0", "--mode", "literal",
                   "--tracker-grouping", "agents-apart", "--name", "dinner") == 0
    assert r.domain == (out / "domain.pddl").read_text()
    assert r.problem == (out / "problem.pddl").read_text()


def test_model_keys_are_the_cli_flags(demo):
    """The action model's keys give what its flags give: ``paper=True`` is ``--paper``,
    ``mutex_deletes=False`` is ``--no-mutex-deletes``; a key refines ``paper``."""
    path = demo / "frames.jsonl"
    cases = [
        ({"paper": True}, ["--paper"]),
        ({"mutex_deletes": False, "lift": "class"}, ["--no-mutex-deletes", "--lift", "class"]),
        ({"paper": True, "negative_preconditions": True}, ["--paper"]),
    ]
    domains = []
    for i, (kwargs, flags) in enumerate(cases):
        r = grasp.learn(path, **kwargs)
        domains.append(r.domain)
        if i == 2:
            continue  # no flag turns a --paper choice back on; checked against case 0 below
        out = demo / f"cli-model{i}"
        assert run_cli("learn", path, "--out", out, "--quiet", *flags) == 0
        assert r.domain == (out / "domain.pddl").read_text()
        assert r.report["extra"]["config"]["model"] == json.loads((out / "report.json").read_text())["extra"]["config"]["model"]
    default = grasp.learn(path).domain
    assert len(set(domains + [default])) == 4, "each model setting changes the domain"
    with pytest.raises(ValueError, match="^lift: unknown variant `instance`"):
        grasp.Learner(lift="instance")


def test_defaults_are_the_papers():
    text = grasp.default_config()
    assert "alpha = 0.194" in text
    assert "zeta = 10" in text and "theta = 3" in text and "sigma = 0.5" in text


def test_write_puts_the_four_files(demo, tmp_path):
    r = grasp.learn(demo / "frames.jsonl")
    paths = r.write(tmp_path / "out")
    assert sorted(p.rsplit("/", 1)[1] for p in paths) == ["domain.pddl", "ontology.json", "problem.pddl", "report.json"]
    assert (tmp_path / "out" / "domain.pddl").read_text() == r.domain
    assert json.loads((tmp_path / "out" / "report.json").read_text()) == r.report


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"zetta": 3}, "unknown field `zetta`"),
        ({"alpha": 2.0}, "alpha = 2: expected a value in [0, 1]"),
        ({"theta": 0}, "theta = 0"),
        ({"tracker_max_age": 10**6}, "max_age"),
        ({"mode": "sometimes"}, "mode: unknown variant `sometimes`"),
        ({"format": "xml"}, "format = \"xml\""),
        ({"fps": -1.0}, "fps = -1"),
    ],
)
def test_bad_parameters_raise_value_error(kwargs, message):
    with pytest.raises(ValueError) as e:
        grasp.Learner(**kwargs)
    assert message in str(e.value)


def test_bad_frame_has_the_cli_message(tmp_path, capfd):
    frames = tmp_path / "bad.jsonl"
    frames.write_text(
        '{"frame": 0, "objects": [{"id": 1, "label": "cup", "box": [0, 0, 10, 10], "score": 0.9}]}\n'
        '{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [10, 0, 5, 10], "score": 0.9}]}\n'
    )
    with pytest.raises(ValueError) as e:
        grasp.learn(frames)
    msg = str(e.value)
    assert msg.startswith(f"{frames}: line 2 (frame 1), objects[0].box")
    capfd.readouterr()
    assert run_cli("learn", frames, "--out", tmp_path / "out", "--quiet") == 2
    assert f"error: {msg}" in capfd.readouterr().err
    assert not (tmp_path / "out").exists()

    # The same message through push, with the lines counted from the first push.
    learner = grasp.Learner()
    lines = frames.read_text().splitlines()
    learner.push(lines[0])
    with pytest.raises(ValueError) as e:
        learner.push(json.loads(lines[1]))
    assert str(e.value) == msg.replace(str(frames), "<frames>")
    # A rejected frame ends the stream.
    with pytest.raises(ValueError, match="finished"):
        learner.push(lines[0])


@pytest.mark.parametrize(
    "frame, message",
    [
        ("not json", "line 1: "),
        ('{"frame": 0, "objects": [{"label": "cup", "box": [0, 0, 1], "score": 0.9}]}', "objects[0].box"),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_pushed_frames(frame, message):
    with pytest.raises(ValueError) as e:
        grasp.Learner().push(frame if isinstance(frame, str) else json.dumps(frame))
    assert message in str(e.value)


def test_no_frames_is_an_error(tmp_path):
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    with pytest.raises(ValueError, match="no frames"):
        grasp.learn(empty)
    with pytest.raises(OSError):
        grasp.learn(tmp_path / "missing.jsonl")


def test_pushed_dicts_read_as_their_lines():
    """A dict goes straight into the reader's record (no json.dumps): the frames and the
    messages of its JSON line, tuples and numpy values taken; json.dumps's TypeError for
    what it could not write, the stream left as it was; a NaN named by its field."""
    bad = {"frame": 0, "objects": [{"id": 1, "label": "cup", "box": (10, 0, 5, np.int64(10)), "score": np.float32(0.5)}]}
    with pytest.raises(ValueError) as from_dict:
        grasp.Learner().push(bad)
    line = json.dumps({"frame": 0, "objects": [{"id": 1, "label": "cup", "box": [10, 0, 5, 10], "score": 0.5}]})
    with pytest.raises(ValueError) as from_line:
        grasp.Learner().push(line)
    assert str(from_dict.value) == str(from_line.value)
    assert str(from_dict.value).startswith("<frames>: line 1 (frame 0), objects[0].box: x2 < x1")

    learner = grasp.Learner()
    with pytest.raises(TypeError, match="^set is not JSON serializable$"):
        learner.push({"frame": 0, "objects": [], "extra": {1, 2}})
    learner.push({"frame": 0, "objects": [{"label": "cup", "box": np.array([0.0, 0.0, 1.0, 1.0])}]})
    assert learner.frames == 1
    with pytest.raises(ValueError, match=r"line 2 \(frame 1\), objects\[0\]\.box\[2\]: null \(a NaN or missing value\?\)"):
        learner.push({"frame": 1, "objects": [{"label": "cup", "box": [0.0, 0.0, float("nan"), 1.0]}]})

    # A REACT dump given as a dict is read as the dump it is.
    learner = grasp.Learner()
    learner.push({"header": {"classes": ["hand", "cup"], "predicates": ["on", "holding"]}})
    learner.push({"boxes": [[0, 0, 10, 10], [5, 5, 20, 20]], "pred_labels": [1, 2], "pred_scores": [0.9, 0.8],
                  "rel_pair_idxs": [[0, 1]], "pred_rel_scores": [[0.5, 0.1, 0.4]]})
    assert learner.frames == 1
