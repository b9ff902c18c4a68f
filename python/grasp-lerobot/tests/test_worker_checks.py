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


# ---- one worker, several policies ------------------------------------------------

SIX = ["pick_knife", "pick_fork", "pick_spoon", "place_left", "place_right", "place_inside"]


def test_policies_are_named_and_picked_as_the_bank_picks_skills():
    assert w.PolicySpec.parse("pick_knife=ckpt/a") == w.PolicySpec("pick_knife", Path("ckpt/a"))
    assert w.PolicySpec.parse("ckpt/pick_knife") == w.PolicySpec("pick_knife", Path("ckpt/pick_knife"))
    assert w.PolicySpec.parse("/data/run=3/pick_fork").name == "pick_fork"  # an = in the path
    raises(lambda: w.parse_policies(["a=x", "b=y", "a=z"]), "two policies are named 'a' (x and z): name them with NAME=DIR")
    raises(lambda: w.parse_policies(["ckpt/a", "other/a"]), "two policies are named 'a'")
    raises(lambda: w.PolicySpec.parse("pick knife=x"), "--policy 'pick knife=x': expected NAME=DIR")
    # The bank's rules (crates/grasp-bank/src/matching.rs), against the names.
    for prompt, want in [
        ("Pick up the knife from the table", "pick_knife"),
        ("Place the object to the left of the plate", "place_left"),
        ("Place the object to the right of the plate", "place_right"),
        ("Place the object inside the plate", "place_inside"),
        ("place_inside", "place_inside"),
        ("  Pick Fork. ", "pick_fork"),
        ("Place the fork inside the bin_10", "place_inside"),
    ]:
        assert w.pick({"prompt": prompt}, SIX) == want, prompt
        assert w.pick({"task": prompt}, SIX) == want, prompt
    # `skill` first, exactly.
    assert w.pick({"skill": "place_left", "prompt": "Pick up the knife"}, SIX) == "place_left"
    for obs, says in [
        ({"skill": "open_fridge"}, "unknown policy 'open_fridge' (the request's skill key); known policies: pick_knife, pick_fork, pick_spoon, place_left, place_right, place_inside"),
        ({"prompt": "open the fridge"}, "prompt 'open the fridge' matches no policy name (best overlap 0.00 < 0.30)"),
        ({"prompt": "pick up"}, "prompt 'pick up' matches several policies equally well: pick_knife, pick_fork, pick_spoon"),
        ({"state": 1}, "the observation names no policy: send a `skill` (one of pick_knife, "),
    ]:
        raises(lambda: w.pick(obs, SIX), says, kind=w.PolicyChoiceError)
    raises(lambda: w.pick({"skill": 3}, SIX), "observation key 'skill': must be a str, got int")


class Named(StandIn):
    """A stand-in policy answering a chunk filled with its number."""

    def __init__(self, n):
        super().__init__(float(n))


def test_a_policy_set_keeps_at_most_max_loaded_the_least_recently_used_unloaded():
    import gc
    import weakref

    gc.disable()  # an unloaded policy must be freed by its last reference going, not a collection
    try:
        loads = []

        def loader(sp):
            loads.append(sp.name)
            return w.PolicyWorker(Named(SIX.index(sp.name)))

        ps = w.PolicySet([w.PolicySpec(n, Path(n)) for n in SIX], max_loaded=2, loader=loader)
        for n in SIX:  # start() reads configurations; here the stand-ins are their own
            ps.shapes[n] = w.PolicyShape.of(StandIn().config)
        for n in SIX[:2]:
            ps.acquire(n)
        assert list(ps.loaded) == SIX[:2]
        wk, timing = ps.acquire("pick_knife")
        assert timing is None and list(ps.loaded) == ["pick_fork", "pick_knife"]  # a hit moves it last
        knife = weakref.ref(wk.policy)
        del wk
        wk, timing = ps.acquire("place_inside")
        assert set(timing) == {"unload_ms", "load_ms"}, timing
        assert list(ps.loaded) == ["pick_knife", "place_inside"], "the least recently used (pick_fork) goes"
        assert wk.infer(observation())[0][0, 0] == 5.0
        del wk
        ps.acquire("pick_spoon")
        assert list(ps.loaded) == ["place_inside", "pick_spoon"]
        assert knife() is None, "an unloaded policy stays in memory"
        assert loads == ["pick_knife", "pick_fork", "place_inside", "pick_spoon"] and ps.unloads == 2
    finally:
        gc.enable()
    raises(lambda: w.PolicySet([w.PolicySpec("a", Path("a"))], max_loaded=0), "--max-loaded 0: at least one policy must fit")
    meta = ps.metadata()
    assert [p["name"] for p in meta["policies"]] == SIX and meta["max_loaded"] == 2, meta
    assert meta["policies"][0]["action_dim"] == DIM and meta["policies"][0]["observation_keys"][0] == "observation.state"


def test_a_worker_of_several_policies_answers_each_and_survives_an_unknown_one():
    import weakref

    made = {}

    def loader(sp):
        wk = w.PolicyWorker(Named(SIX.index(sp.name)))
        made.setdefault(sp.name, []).append(weakref.ref(wk.policy))
        return wk

    ps = w.PolicySet([w.PolicySpec(n, Path(n)) for n in SIX], max_loaded=2, loader=loader)
    for n in SIX:
        ps.shapes[n] = w.PolicyShape.of(StandIn().config)
    with served(ps) as port:
        # A connection idle after its request keeps no policy in memory once it is unloaded.
        with connect(f"ws://127.0.0.1:{port}") as idle:
            wire.unpackb(idle.recv())
            idle.send(wire.packb(observation(skill="place_left")))
            assert wire.unpackb(idle.recv())["policy"] == "place_left"
            with connect(f"ws://127.0.0.1:{port}") as ws:
                wire.unpackb(ws.recv())
                for n in SIX[:2]:
                    ws.send(wire.packb(observation(skill=n)))
                    wire.unpackb(ws.recv())
            assert "place_left" not in ps.loaded
            assert all(r() is None for r in made["place_left"]), "an unloaded policy is kept by the connection that used it last"
            alive = [n for n, refs in made.items() for r in refs if r() is not None]
            assert sorted(alive) == sorted(ps.loaded), (alive, list(ps.loaded))
        ps.loads = 0
        with connect(f"ws://127.0.0.1:{port}") as ws:
            meta = wire.unpackb(ws.recv())
            assert [p["name"] for p in meta["policies"]] == SIX
            for n in SIX[2:] + SIX[:3]:
                ws.send(wire.packb(observation(skill=n)))
                r = wire.unpackb(ws.recv())
                assert r["policy"] == n and r["actions"][0, 0] == SIX.index(n), (n, r)
                assert "load_ms" in r["policy_timing"], n  # two slots, each call another policy
            ws.send(wire.packb(observation(prompt="Place the object to the right of the plate")))
            assert wire.unpackb(ws.recv())["policy"] == "place_right"
            ws.send(wire.packb(observation(skill="open_fridge")))
            text = ws.recv()
        assert isinstance(text, str) and "PolicyChoiceError: unknown policy 'open_fridge'" in text, text
        with connect(f"ws://127.0.0.1:{port}") as ws:
            wire.unpackb(ws.recv())
            ws.send(wire.packb(observation(skill="pick_spoon")))
            assert wire.unpackb(ws.recv())["actions"][0, 0] == 2.0
    # Seven misses, then place_right (a miss), then pick_spoon (loaded).
    assert ps.loads == 8 and list(ps.loaded) == ["place_right", "pick_spoon"], (ps.loads, list(ps.loaded))


def test_bad_policy_flags_are_exit_2_naming_them():
    for args, says in [
        (["serve", "--policy", "a=x", "--policy", "a=y"], "error: --policy: two policies are named 'a' (x and y)"),
        (["serve", "--policy", "a=x", "--policy", "b=y", "--max-loaded", "0"], "error: --max-loaded 0: at least one policy must fit on the device"),
        (["serve", "--policy", "a=/nonexistent/a", "--policy", "b=/nonexistent/b"], "error: /nonexistent/a: no config.json"),
    ]:
        code, out, err = run_cli(args)
        assert code == 2 and says in err, (args, code, err)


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


# ---- the robot loop's results ----------------------------------------------------

def test_results_say_each_outcome_once():
    from grasp_lerobot import robot
    lines = []
    g = {"results": [
        {"index": 0, "action": "a", "outcome": "failed", "message": "failed, effects not seen: left_of(knife_3, plate_2)",
         "skills": [{"skill": "pick_knife", "effects_seen": False}]},
        {"index": 1, "action": "b", "outcome": "skipped", "message": "skipped, preconditions not seen: below(fork_5, plate_2)"},
        {"index": 2, "action": "c", "outcome": "failed", "message": "bank error: policy bank: gone"},
        {"index": 3, "action": "d", "outcome": "done", "message": "done"},
    ]}
    assert not robot.print_results(g, lines.append)
    assert lines == [
        "   1. a: failed, effects not seen: left_of(knife_3, plate_2) [pick_knife failed]",
        "   2. b: skipped, preconditions not seen: below(fork_5, plate_2) []",
        "   3. c: failed (bank error: policy bank: gone) []",
        "   4. d: done []",
        "1/4 actions done",
    ], lines


if __name__ == "__main__":
    for name, f in list(globals().items()):
        if name.startswith("test_") and callable(f):
            f()
            print(f"{name}: ok", flush=True)
    print("ok")
    sys.stdout.flush()
    os._exit(0)
