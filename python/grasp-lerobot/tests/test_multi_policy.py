"""One LeRobot worker serving a six-skill bank, at most two policies loaded.

Six tiny ACT policies with random weights (each its own seed) are saved, and one
``grasp-lerobot serve`` process serves them all (``--policy NAME=DIR`` six times,
``--max-loaded 2``). ``grasp bank serve`` runs ``crates/grasp-bank/data/lerobot_skills.toml``
with every skill forwarding to that worker: three name their policy (backend option
``policy``, sent as the ``skill`` key), three do not, and the worker matches their
instruction (the ``prompt``) to its policies' names. A client calls every skill through
the bank, each run twice, then the first skills again: each answer must equal what that
policy alone returns on the observation, name the policy that gave it, and the worker must
have unloaded policies (more loads than two) and reloaded them on demand. A request for an
unknown policy gets an error frame naming the known ones, and the worker goes on serving.

It then measures what the note reports: the worker's start time (spawn to ``/healthz``)
and memory (RSS) with one policy and with six loaded, and the time of a call that must
reload its policy (a miss of the least-recently-used cache) against one that finds it
loaded (a hit). ``GRASP_LEROBOT_POLICY_SIZE=default`` builds the policies at ACT's own
size (LeRobot's defaults: a ResNet-18 backbone, a 512-wide transformer) instead of tiny
ones; ``GRASP_LEROBOT_SEPARATE=1`` also starts six workers of one policy each, side by
side (a bank as it was before), and sums their memory.

Run with the LeRobot venv's Python; needs GRASP_BIN (the grasp binary). Fails, never
skips. Prints one JSON line with the measurements, then ``ok``.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

os.environ.setdefault("HF_HUB_OFFLINE", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bank_roundtrip import ACT_DEFAULT_SIZE, ACTION_DIM, CHUNK, IMG, STATE_DIM, direct, free_port, make_policy, wait_healthz  # noqa: E402

from grasp_lerobot import wire  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
REGISTRY = ROOT / "crates/grasp-bank/data/lerobot_skills.toml"
NAMES = ["pick_knife", "pick_fork", "pick_spoon", "place_left", "place_right", "place_inside"]
#: The skills whose backend keeps its `policy` option; the others are matched by prompt.
BY_NAME = NAMES[:3]


def rss_mib(pid):
    """The process's resident memory and its peak, in MiB (``/proc/PID/status``)."""
    fields = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            fields[key] = int(value.split()[0]) / 1024.0
    return round(fields["VmRSS"], 1), round(fields["VmHWM"], 1)


def pss_mib(pid):
    """The process's proportional share of memory in MiB (``smaps_rollup``: pages shared
    with other processes, torch's libraries between workers, counted in part)."""
    for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
        if line.startswith("Pss:"):
            return round(int(line.split()[1]) / 1024.0, 1)
    raise AssertionError(f"no Pss in /proc/{pid}/smaps_rollup")


class Worker:
    """``grasp-lerobot serve`` with these policies, its start time and its log."""

    def __init__(self, policies, max_loaded=None):
        self.port = free_port()
        args = [sys.executable, "-m", "grasp_lerobot.cli", "serve", "--port", str(self.port)]
        for name, d in policies:
            args += ["--policy", f"{name}={d}"]
        if max_loaded is not None:
            args += ["--max-loaded", str(max_loaded)]
        t0 = time.perf_counter()
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.log = []
        threading.Thread(target=lambda: self.log.extend(self.proc.stderr), daemon=True).start()
        wait_healthz(self.port, _Alive(self), "grasp-lerobot serve")
        self.start_s = round(time.perf_counter() - t0, 2)

    def text(self):
        return "".join(self.log)

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


class _Alive:
    """What wait_healthz polls: the process, with its log as stderr."""

    def __init__(self, w):
        self.w = w
        self.returncode = None
        self.stderr = None

    def poll(self):
        self.returncode = self.w.proc.poll()
        if self.returncode is not None:
            time.sleep(0.2)
            raise AssertionError(f"grasp-lerobot serve exited with {self.returncode}: {self.w.text()}")
        return None


def call(ws, obs):
    ws.send(wire.packb(obs))
    r = ws.recv()
    assert not isinstance(r, str), r
    return wire.unpackb(r)


def main():
    grasp = os.environ.get("GRASP_BIN")
    assert grasp and Path(grasp).is_file(), "GRASP_BIN must name the grasp binary"
    size = ACT_DEFAULT_SIZE if os.environ.get("GRASP_LEROBOT_POLICY_SIZE") == "default" else None
    workers = []
    bank = None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rng = np.random.default_rng(11)
        state = rng.standard_normal(STATE_DIM).astype(np.float32)
        image = rng.integers(0, 256, (IMG, IMG, 3), dtype=np.uint8)
        dirs, expected = {}, {}
        for seed, name in enumerate(NAMES, start=1):
            dirs[name] = tmp / name
            make_policy(dirs[name], seed=seed, size=size)
            expected[name] = direct(dirs[name], state, image)
        for a in NAMES:
            for b in NAMES:
                assert a == b or not np.allclose(expected[a], expected[b]), f"{a} and {b} answer alike: the test could not tell them apart"
        obs = {"observation/state": state, "observation/image": image}
        policies = [(n, dirs[n]) for n in NAMES]
        m = {"policy_size": "act-default" if size else "act-tiny"}
        try:
            # ---- one worker, six policies, two loaded, behind the bank ----------------
            wk = Worker(policies, max_loaded=2)
            workers.append(wk)
            m["six_max2_start_s"] = wk.start_s
            m["six_max2_rss_mib_at_start"] = rss_mib(wk.proc.pid)[0]
            reg = REGISTRY.read_text().replace("ws://127.0.0.1:8001", f"ws://127.0.0.1:{wk.port}")
            for name in NAMES:
                if name not in BY_NAME:
                    reg = reg.replace(f', policy = "{name}"', "")
            assert reg.count("policy = ") == len(BY_NAME), reg
            (tmp / "skills.toml").write_text(reg)
            bport = free_port()
            bank = subprocess.Popen([grasp, "bank", "serve", "--skills", str(tmp / "skills.toml"), "--listen", f"127.0.0.1:{bport}"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            wait_healthz(bport, bank, "grasp bank serve")
            order = NAMES + NAMES[:2] + NAMES[4:]
            with connect(f"ws://127.0.0.1:{bport}", compression=None, max_size=None) as ws:
                meta = wire.unpackb(ws.recv())
                assert [s["name"] for s in meta["skills"]] == NAMES, meta
                for name in order:
                    for first in (True, False):
                        r = call(ws, {**obs, "skill": name, **({"restart": True} if first else {})})
                        assert r["skill"] == name and r["policy"] == name, (name, r.get("skill"), r.get("policy"))
                        got = r["actions"]
                        assert got.shape == (CHUNK, ACTION_DIM), got.shape
                        assert np.allclose(got, expected[name], atol=1e-5, rtol=1e-5), f"{name}: max difference {np.abs(got - expected[name]).max()}"
                        if not first:
                            assert "load_ms" not in r["policy_timing"], f"{name}: the second call of a run reloaded the policy"
            log = wk.text()
            loads, unloads = log.count("loaded policy ") - log.count("unloaded policy "), log.count("unloaded policy ")
            # The first two loaded at start, then a least-recently-used cache of two.
            cache, want = NAMES[:2], 2
            for name in order:
                if name in cache:
                    cache.remove(name)
                else:
                    want += 1
                    cache = cache[-1:]
                cache.append(name)
            assert loads == want and unloads == want - 2, f"{loads} loads, {unloads} unloads (expected {want}, {want - 2}):\n{log}"
            m["bank_calls"] = 2 * len(order)
            m["loads"], m["unloads"] = loads, unloads

            # ---- an unknown policy: an error frame, and the worker goes on --------------
            with connect(f"ws://127.0.0.1:{wk.port}", compression=None, max_size=None) as ws:
                meta = wire.unpackb(ws.recv())
                assert [p["name"] for p in meta["policies"]] == NAMES and meta["max_loaded"] == 2, meta
                ws.send(wire.packb({**obs, "skill": "open_fridge"}))
                text = ws.recv()
                assert isinstance(text, str), text
                assert "unknown policy 'open_fridge' (the request's skill key); known policies: pick_knife, pick_fork" in text, text
                try:
                    ws.recv()
                    raise AssertionError("the connection stayed open after the error")
                except ConnectionClosed as e:
                    assert e.rcvd is not None and e.rcvd.code == 1011, e
            with connect(f"ws://127.0.0.1:{wk.port}", compression=None, max_size=None) as ws:
                wire.unpackb(ws.recv())
                r = call(ws, {**obs, "prompt": "Place the object to the right of the plate"})
                assert r["policy"] == "place_right" and np.allclose(r["actions"], expected["place_right"], atol=1e-5), r.get("policy")

                # ---- switch time: a miss (reload) against a hit, alternating --------------
                miss, miss_load, miss_unload, hit = [], [], [], []
                for k in range(6):
                    for name in (NAMES[k % 3], NAMES[3 + k % 3]):  # two slots, three names: each call misses
                        t0 = time.perf_counter()
                        r = call(ws, {**obs, "skill": name})
                        miss.append((time.perf_counter() - t0) * 1000.0)
                        assert "load_ms" in r["policy_timing"], (k, name)
                        miss_load.append(r["policy_timing"]["load_ms"])
                        miss_unload.append(r["policy_timing"]["unload_ms"])
                    t0 = time.perf_counter()
                    r = call(ws, {**obs, "skill": name})
                    hit.append((time.perf_counter() - t0) * 1000.0)
                    assert "load_ms" not in r["policy_timing"]
            m["miss_call_ms_p50"] = round(statistics.median(miss), 1)
            m["miss_load_ms_p50"] = round(statistics.median(miss_load), 1)
            m["miss_unload_ms_p50"] = round(statistics.median(miss_unload), 1)
            m["hit_call_ms_p50"] = round(statistics.median(hit), 1)
            m["six_max2_rss_mib_after"], m["six_max2_rss_peak_mib"] = rss_mib(wk.proc.pid)
            assert wk.proc.poll() is None, "the worker died"
            bank.terminate()
            bank.wait(timeout=10)
            bank = None
            wk.stop()

            # ---- memory and start time: one policy, six loaded --------------------------
            for label, pols in (("one", policies[:1]), ("six", policies)):
                w = Worker(pols)
                workers.append(w)
                with connect(f"ws://127.0.0.1:{w.port}", compression=None, max_size=None) as ws:
                    wire.unpackb(ws.recv())
                    for name, _ in pols:
                        r = call(ws, {**obs, "skill": name})
                        assert np.allclose(r["actions"], expected[name], atol=1e-5)
                m[f"{label}_start_s"] = w.start_s
                m[f"{label}_rss_mib"], _ = rss_mib(w.proc.pid)
                m[f"{label}_pss_mib"] = pss_mib(w.proc.pid)
                w.stop()
            if os.environ.get("GRASP_LEROBOT_SEPARATE") == "1":
                # Today's bank: six workers of one policy each, running side by side (their
                # shared pages counted once between them: the sum of their Pss).
                t0 = time.perf_counter()
                sep = [Worker([p]) for p in policies]
                workers.extend(sep)
                m["separate_six_start_s"] = round(time.perf_counter() - t0, 2)
                for (name, _), w in zip(policies, sep):
                    with connect(f"ws://127.0.0.1:{w.port}", compression=None, max_size=None) as ws:
                        wire.unpackb(ws.recv())
                        assert np.allclose(call(ws, obs)["actions"], expected[name], atol=1e-5)
                m["separate_six_rss_sum_mib"] = round(sum(rss_mib(w.proc.pid)[0] for w in sep), 1)
                m["separate_six_pss_sum_mib"] = round(sum(pss_mib(w.proc.pid) for w in sep), 1)
                for w in sep:
                    w.stop()
        finally:
            if bank is not None:
                bank.terminate()
                bank.wait(timeout=10)
            for w in workers:
                if w.proc.poll() is None:
                    w.stop()
    print(json.dumps(m))


if __name__ == "__main__":
    main()
    print("ok")
