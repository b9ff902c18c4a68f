"""The LeRobot worker resets its policy each time the bank starts a run of the skill.

An orchestrator retries a skill by starting it again (``restart: true``); the bank
then opens a new run over its pooled connection to the worker, which must start
the policy over (an ACT policy keeps its queue of actions, a diffusion policy its
observation history). Here the worker (``grasp_lerobot.worker.serve``, in this
process) serves a stand-in policy that counts its resets and answers chunks filled
with that count; ``grasp bank serve`` forwards a skill to it; a client speaking the
openpi wire calls the bank the way the orchestrator does: per attempt, a first call
with ``restart: true``, then more calls of the same run.

Needs GRASP_BIN (the grasp binary). Prints ``ok`` at the end.
"""

import asyncio
import os
import socket
import subprocess
import sys
import textwrap
import threading
import time
import urllib.request
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from websockets.sync.client import connect

from grasp_lerobot import wire, worker as w

CHUNK, DIM = 5, 6


class CountingPolicy:
    """A policy that counts ``reset()`` and answers chunks filled with the count."""

    def __init__(self):
        self.config = SimpleNamespace(
            image_features={},
            robot_state_feature=SimpleNamespace(shape=(DIM,)),
            action_feature=SimpleNamespace(shape=(DIM,)),
            chunk_size=CHUNK,
            type="counting",
        )
        self.resets = 0

    def reset(self):
        self.resets += 1

    def predict_action_chunk(self, batch):
        return torch.full((1, CHUNK, DIM), float(self.resets))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_healthz(port, proc=None, timeout=60):
    end = time.time() + timeout
    while time.time() < end:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"exited with {proc.returncode}: {proc.stderr.read()}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=1) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"nothing answered /healthz on port {port} within {timeout} s")


def main():
    grasp = os.environ.get("GRASP_BIN")
    assert grasp and Path(grasp).is_file(), "GRASP_BIN must name the grasp binary"
    policy = CountingPolicy()
    wk = w.PolicyWorker(policy)
    wport, bport = free_port(), free_port()
    loop = asyncio.new_event_loop()
    threading.Thread(target=lambda: loop.run_until_complete(w.serve(wk, "127.0.0.1", wport)), daemon=True).start()
    wait_healthz(wport)
    reg = Path(os.environ.get("TMPDIR", "/tmp")) / f"grasp-resets-{os.getpid()}.toml"
    reg.write_text(textwrap.dedent(f"""
        [[skill]]
        name = "pick_knife"
        instruction = "Pick up the knife from the table"
        action_dim = {DIM}
        backend = {{ kind = "openpi", url = "ws://127.0.0.1:{wport}" }}
    """))
    bank = subprocess.Popen([grasp, "bank", "serve", "--skills", str(reg), "--listen", f"127.0.0.1:{bport}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_healthz(bport, bank)
        loaded = policy.resets  # the bank's warm connection, opened at load
        state = np.zeros(DIM, dtype=np.float32)
        with connect(f"ws://127.0.0.1:{bport}", compression=None, max_size=None) as ws:
            wire.unpackb(ws.recv())  # metadata

            def call(**extra):
                ws.send(wire.packb({"state": state, "skill": "pick_knife", **extra}))
                r = ws.recv()
                assert not isinstance(r, str), r
                a = wire.unpackb(r)["actions"]
                assert a.shape == (CHUNK, DIM), a.shape
                return float(a[0, 0])

            for attempt in range(1, 4):
                first = call(restart=True)
                assert first == loaded + attempt, f"attempt {attempt}: the policy was reset {first - loaded:.0f} times since load, expected {attempt}"
                again = call()
                assert again == first, f"attempt {attempt}: a second call of the run reset the policy ({again} != {first})"
        print(f"resets at load {loaded}, then one per attempt: {policy.resets - loaded}")
    finally:
        bank.terminate()
        bank.wait(timeout=10)
        reg.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
    print("ok")
    sys.stdout.flush()
    os._exit(0)
