"""What the LeRobot worker and robot loop refuse, and what they say.

* A policy folder whose processor files name a class to import (``subprocess.Popen``)
  or a step that is not LeRobot's is refused before anything is loaded; LeRobot's own
  saved processors load.
* A NaN or infinite state or image is refused naming its key (in a call and on the
  wire), and so is a policy's non-finite chunk.
* ``GET /healthz`` polls are not logged.
* A robot whose SDK is missing (the SO-101 line of docs/serve.md, without the ``feetech``
  extra; a robot whose ``connect`` imports it) ends with an error naming the extra.

Run with the LeRobot venv's Python (``cargo test -p grasp-cli --test serve_cli`` does),
or with pytest there. Prints ``ok`` at the end.
"""

import asyncio
import contextlib
import io
import json
import logging
import os
import re
import shlex
import socket
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from websockets.sync.client import connect

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bank_roundtrip import make_policy  # noqa: E402  (a tiny ACT policy, saved)

from grasp_lerobot import cli, wire, worker as w  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
DIM = 6


def raises(call, *fragments, kind=ValueError):
    """``call()`` raises ``kind`` with every fragment in its message; returns it."""
    try:
        call()
    except kind as e:
        for f in fragments:
            assert f in str(e), f"{f!r} not in: {e}"
        return str(e)
    raise AssertionError(f"no {kind.__name__} (expected one saying {fragments})")


# ---- policy folders: only LeRobot's own processor steps ---------------------------


def test_a_processor_step_naming_a_class_is_refused_before_anything_is_loaded():
    with tempfile.TemporaryDirectory() as tmp:
        pol, ran = Path(tmp) / "act", Path(tmp) / "ran"
        make_policy(pol)
        for name in ("policy_preprocessor.json", "policy_postprocessor.json"):
            (pol / name).write_text(json.dumps({
                "name": name.removesuffix(".json"),
                "steps": [{"class": "subprocess.Popen", "config": {"args": ["touch", str(ran)]}}],
            }))
        try:
            w.load_policy(pol)
            err = "loaded"
        except Exception as e:
            err = f"{type(e).__name__}: {e}"
        time.sleep(0.2)
        assert not ran.exists(), f"the command of the processor file ran ({err})"
        raises(lambda: w.load_policy(pol), "policy_preprocessor.json: steps[0]", "'subprocess.Popen'", "refused")
        # The postprocessor alone is checked too.
        (pol / "policy_preprocessor.json").unlink()
        raises(lambda: w.load_policy(pol), "policy_postprocessor.json: steps[0]", "'subprocess.Popen'")
        assert not ran.exists()


def test_lerobots_own_processors_load_and_others_are_refused():
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_pre_post_processors

    with tempfile.TemporaryDirectory() as tmp:
        pol = Path(tmp) / "act"
        make_policy(pol)
        stats = {"observation.state": {"mean": torch.zeros(DIM), "std": torch.ones(DIM)},
                 "action": {"mean": torch.zeros(DIM), "std": torch.ones(DIM)}}
        cfg = PreTrainedConfig.from_pretrained(str(pol), local_files_only=True)
        pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
        pre.save_pretrained(pol)
        post.save_pretrained(pol)
        saved = json.loads((pol / "policy_preprocessor.json").read_text())
        assert saved["steps"] and all("registry_name" in s for s in saved["steps"]), saved
        assert any("state_file" in s for s in saved["steps"]), saved
        policy, pre, post = w.load_policy(pol)
        assert pre is not None and post is not None
        wk = w.PolicyWorker(policy, pre, post)
        obs = {"state": np.zeros(DIM, np.float32), "observation/image": np.zeros((64, 64, 3), np.uint8)}
        actions, _ = wk.infer(obs)
        assert actions.shape == (10, DIM) and np.all(np.isfinite(actions))

        def edited(step, key, value):
            s = json.loads(json.dumps(saved))
            s["steps"][step][key] = value
            (pol / "policy_preprocessor.json").write_text(json.dumps(s))

        edited(0, "registry_name", "my_step")
        raises(lambda: w.load_policy(pol), "steps[0]: registry_name 'my_step' is not one of LeRobot's")
        i = next(i for i, s in enumerate(saved["steps"]) if "state_file" in s)
        for bad in ("../elsewhere.safetensors", "missing.safetensors", "state.pt"):
            edited(i, "state_file", bad)
            raises(lambda: w.load_policy(pol), f"steps[{i}]: state_file {bad!r}")
        (pol / "policy_preprocessor.json").write_text("{not json")
        raises(lambda: w.load_policy(pol), "policy_preprocessor.json: not a LeRobot processor file")


# ---- non-finite inputs and outputs ------------------------------------------------


class StandIn:
    """A policy with a state and one camera, answering a chunk of ``fill``."""

    def __init__(self, fill=0.5):
        self.config = SimpleNamespace(
            image_features={"observation.images.front": None},
            robot_state_feature=SimpleNamespace(shape=(DIM,)),
            action_feature=SimpleNamespace(shape=(DIM,)),
            chunk_size=4,
            type="stand-in",
        )
        self.fill = fill

    def reset(self):
        pass

    def predict_action_chunk(self, batch):
        return torch.full((1, 4, DIM), self.fill)


def observation(**change):
    obs = {"state": np.zeros(DIM, np.float32), "observation/image": np.zeros((8, 8, 3), np.uint8)}
    obs.update(change)
    return obs


def test_non_finite_inputs_are_refused_naming_the_key():
    wk = w.PolicyWorker(StandIn())
    assert wk.infer(observation())[0].shape == (4, DIM)
    for x in (np.nan, np.inf, -np.inf):
        s = np.zeros(DIM, np.float32)
        s[2] = x
        raises(lambda: wk.infer(observation(state=s)), "observation key 'state' (the state): the value at 2 is", "NaN and infinite values are refused")
    # Finite in float64, infinite in the policy's float32.
    s = np.zeros(DIM)
    s[5] = 1e300
    raises(lambda: wk.infer(observation(state=s)), "observation key 'state'", "the value at 5 is inf")
    raises(lambda: wk.infer({"observation.state": [0, 0, float("nan"), 0, 0, 0], "observation/image": observation()["observation/image"]}),
           "observation key 'observation.state'")
    img = np.zeros((8, 8, 3), np.float32)
    img[1, 2, 0] = np.nan
    raises(lambda: wk.infer(observation(**{"observation/image": img})), "observation key 'observation/image' (camera 'front'): the value at [1, 2, 0] is nan")
    raises(lambda: wk.infer({"state": observation()["state"], "observation/images/front": img}), "observation key 'observation/images/front'")


def test_a_non_finite_chunk_of_the_policy_is_refused():
    raises(lambda: w.PolicyWorker(StandIn(float("nan"))).infer(observation()), "the policy's action chunk: the value at [0, 0] is nan")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def healthz(port):
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=2) as r:
        return r.status


@contextlib.contextmanager
def served(wk, **kw):
    """``wk`` served in this process; yields its port."""
    port = free_port()
    loop = asyncio.new_event_loop()
    task = loop.create_task(w.serve(wk, "127.0.0.1", port, **kw))
    t = threading.Thread(target=lambda: loop.run_until_complete(asyncio.wait([task])), daemon=True)
    t.start()
    end = time.time() + 30
    while True:
        try:
            healthz(port)
            break
        except OSError:
            assert time.time() < end, "the worker did not start"
            time.sleep(0.05)
    try:
        yield port
    finally:
        loop.call_soon_threadsafe(task.cancel)
        t.join(timeout=10)


class Records(logging.Handler):
    def __init__(self):
        super().__init__()
        self.lines = []

    def emit(self, record):
        self.lines.append(record.getMessage())


def test_healthz_polls_are_not_logged():
    log = Records()
    root = logging.getLogger()
    level = root.level
    root.addHandler(log)
    root.setLevel(logging.INFO)
    try:
        with served(w.PolicyWorker(StandIn()), api_key="k") as port:
            for _ in range(3):
                assert healthz(port) == 200
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)
            except urllib.error.HTTPError as e:
                assert e.code == 401
    finally:
        root.removeHandler(log)
        root.setLevel(level)
    polls = [l for l in log.lines if "200 OK" in l]
    assert not polls, f"/healthz polls were logged: {polls}"
    assert any("401" in l for l in log.lines), f"a refused key is still logged: {log.lines}"


def test_the_wire_refuses_a_non_finite_state_naming_the_key():
    with served(w.PolicyWorker(StandIn())) as port:
        with connect(f"ws://127.0.0.1:{port}") as ws:
            wire.unpackb(ws.recv())
            ws.send(wire.packb(observation()))
            assert wire.unpackb(ws.recv())["actions"].shape == (4, DIM)
            s = np.zeros(DIM, np.float32)
            s[0] = np.nan
            ws.send(wire.packb(observation(state=s)))
            text = ws.recv()
    assert isinstance(text, str) and "observation key 'state' (the state): the value at 0 is nan" in text, text


# ---- robots whose SDK is missing ----------------------------------------------------


def run_cli(args):
    """``grasp-lerobot ARGS`` in this process: exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(args)
    return code, out.getvalue(), err.getvalue()


def readme_commands(path, start):
    """The commands of ``path``'s sh blocks that begin with ``start`` (continuation
    lines joined), as argument lists."""
    text = path.read_text(encoding="utf-8")
    cmds = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        for cmd in block.replace("\\\n", " ").splitlines():
            if cmd.strip().startswith(start):
                cmds.append(shlex.split(cmd, comments=True))
    return cmds


def test_the_readme_so101_line_names_the_feetech_extra():
    cmds = [c for p in (ROOT / "docs" / "serve.md", ROOT / "python" / "grasp-lerobot" / "README.md")
            for c in readme_commands(p, "grasp-lerobot robot --robot.type=so101_follower")]
    assert len(cmds) == 2, cmds
    with tempfile.TemporaryDirectory() as tmp:
        # The README's detector, as a user writes it.
        Path(tmp, "my_perception.py").write_text("def detect(obs):\n    return {'objects': []}\n")
        sys.path.insert(0, tmp)
        try:
            for cmd in cmds:
                assert cmd[0] == "grasp-lerobot", cmd
                assert any(a.startswith("--robot.id=") for a in cmd), f"no --robot.id: LeRobot would calibrate: {cmd}"
                code, out, err = run_cli(cmd[1:])
                assert code == 2, (code, out, err)
                assert "robot type so101_follower needs the Python module scservo_sdk, which is not installed: pip install 'grasp-lerobot[feetech]'" in err, err
        finally:
            sys.path.remove(tmp)


def test_a_robot_whose_connect_misses_its_sdk_names_the_extra():
    with served(w.PolicyWorker(StandIn())) as port:
        code, out, err = run_cli(["robot", "--robot.type=grasp_test_missing_sdk", "--robot-module", "grasp_test_missing_sdk",
                                  "--server", f"ws://127.0.0.1:{port}"])
    assert code == 2, (code, out, err)
    assert "connecting the robot grasp_test_missing_sdk: the Python module scservo_sdk is not installed: pip install 'grasp-lerobot[feetech]'" in err, err
    assert "Traceback" not in err, err


if __name__ == "__main__":
    for name, f in list(globals().items()):
        if name.startswith("test_") and callable(f):
            f()
            print(f"{name}: ok", flush=True)
    print("ok")
    sys.stdout.flush()
    os._exit(0)
