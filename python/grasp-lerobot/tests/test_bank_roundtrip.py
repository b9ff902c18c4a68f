"""A LeRobot policy in grasp's bank, offline, end to end.

A tiny ACT policy with random weights (small dimensions, no pretrained backbone) is
saved to a temporary directory and served by ``grasp-lerobot serve``; ``grasp bank
serve`` has a skill whose openpi backend forwards to it; the unmodified PyPI
openpi-client (in the other venv: it pins numpy < 2) calls the bank. The chunk
must have the policy's shape and equal what the same saved policy returns when
called directly here on the same observation. Then it times the calls and prints
the time the bank and the worker add on top of the policy's own inference.

Run with the LeRobot venv's Python; needs GRASP_BIN (the grasp binary) and
OPENPI_PYTHON (a Python with openpi-client). Fails, never skips, when one is
missing. Prints one JSON line with the overhead figures.
"""

import json
import os
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
import urllib.request
from pathlib import Path

import numpy as np

os.environ.setdefault("HF_HUB_OFFLINE", "1")

STATE_DIM, ACTION_DIM, CHUNK, IMG = 6, 6, 10, 64
CALLS = int(os.environ.get("GRASP_LEROBOT_CALLS", "100"))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_healthz(port, proc, what, timeout=120):
    end = time.time() + timeout
    while time.time() < end:
        if proc.poll() is not None:
            raise AssertionError(f"{what} exited with {proc.returncode}: {proc.stderr.read() if proc.stderr else ''}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=1) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.2)
    raise AssertionError(f"{what} did not answer /healthz within {timeout} s")


#: ACT's own sizes (LeRobot's defaults: a ResNet-18 backbone, 512-wide transformer,
#: 4 encoder layers), for measuring memory with a policy of a real size.
ACT_DEFAULT_SIZE = {"dim_model": 512, "n_heads": 8, "dim_feedforward": 3200, "n_encoder_layers": 4, "n_decoder_layers": 1}
ACT_TINY_SIZE = {"dim_model": 32, "n_heads": 2, "dim_feedforward": 64, "n_encoder_layers": 1, "n_decoder_layers": 1}


def make_policy(d, seed=0, size=None):
    """A tiny ACT policy with random weights (``seed``), saved to ``d``; ``size``
    (e.g. :data:`ACT_DEFAULT_SIZE`) overrides its dimensions."""
    import torch
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy

    torch.manual_seed(seed)
    cfg = ACTConfig(
        input_features={
            "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,)),
            "observation.images.front": PolicyFeature(type=FeatureType.VISUAL, shape=(3, IMG, IMG)),
        },
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))},
        chunk_size=CHUNK,
        n_action_steps=CHUNK,
        **(size or ACT_TINY_SIZE),
        use_vae=False,
        pretrained_backbone_weights=None,
        device="cpu",
    )
    ACTPolicy(cfg).save_pretrained(d)


def direct(d, state, image):
    """What the saved policy returns when called directly on the observation."""
    import torch
    from lerobot.policies.act.modeling_act import ACTPolicy

    p = ACTPolicy.from_pretrained(d, local_files_only=True)
    p.eval()
    batch = {
        "observation.state": torch.from_numpy(state)[None],
        "observation.images.front": torch.from_numpy(image.transpose(2, 0, 1).astype(np.float32) / 255.0)[None],
    }
    with torch.inference_mode():
        return p.predict_action_chunk(batch)[0].numpy()


CLIENT = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    from openpi_client.websocket_client_policy import WebsocketClientPolicy
    port, obs_path, out_path, calls = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
    z = np.load(obs_path)
    obs = {"observation/state": z["state"], "observation/image": z["image"], "skill": "pick_knife"}
    c = WebsocketClientPolicy(host="127.0.0.1", port=port)
    meta = c.get_server_metadata()
    assert [s["name"] for s in meta["skills"]] == ["pick_knife"], meta
    r = c.infer(dict(obs, restart=True))
    np.save(out_path, r["actions"])
    total, policy, worker = [], [], []
    for i in range(calls):
        t0 = time.perf_counter()
        r = c.infer(obs)
        total.append((time.perf_counter() - t0) * 1000.0)
        policy.append(r["policy_timing"]["infer_ms"])
        worker.append(r["remote_server_timing"]["infer_ms"])
    print(json.dumps({"total_ms": total, "policy_ms": policy, "worker_ms": worker}))
    """
)


def main():
    grasp = os.environ.get("GRASP_BIN")
    openpi_py = os.environ.get("OPENPI_PYTHON")
    assert grasp and Path(grasp).is_file(), "GRASP_BIN must name the grasp binary"
    assert openpi_py and Path(openpi_py).is_file(), "OPENPI_PYTHON must name a Python with openpi-client (scripts/setup-python)"
    procs = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        pol = tmp / "act"
        make_policy(pol)
        rng = np.random.default_rng(7)
        state = rng.standard_normal(STATE_DIM).astype(np.float32)
        image = rng.integers(0, 256, (IMG, IMG, 3), dtype=np.uint8)
        np.savez(tmp / "obs.npz", state=state, image=image)
        expected = direct(pol, state, image)
        try:
            wport, bport = free_port(), free_port()
            worker = subprocess.Popen(
                [sys.executable, "-m", "grasp_lerobot.cli", "serve", "--policy", str(pol), "--port", str(wport)],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            )
            procs.append(worker)
            wait_healthz(wport, worker, "grasp-lerobot serve")
            reg = tmp / "skills.toml"
            reg.write_text(textwrap.dedent(f"""
                [[skill]]
                name = "pick_knife"
                instruction = "Pick up the knife from the table"
                parameters = ["?h - hand", "?o - knife"]
                preconditions = ["not holding(?h, ?o)"]
                effects = ["holding(?h, ?o)"]
                action_dim = {ACTION_DIM}
                limits = {{ max_steps = 100000, max_seconds = 3600.0 }}
                backend = {{ kind = "openpi", url = "ws://127.0.0.1:{wport}" }}
            """))
            bank = subprocess.Popen(
                [grasp, "bank", "serve", "--skills", str(reg), "--listen", f"127.0.0.1:{bport}"],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            )
            procs.append(bank)
            wait_healthz(bport, bank, "grasp bank serve")
            client = tmp / "client.py"
            client.write_text(CLIENT)
            out = subprocess.run(
                [openpi_py, str(client), str(bport), str(tmp / "obs.npz"), str(tmp / "got.npy"), str(CALLS)],
                capture_output=True, text=True, timeout=600,
            )
            assert out.returncode == 0, f"openpi-client failed:\n{out.stderr}"
            got = np.load(tmp / "got.npy")
            assert got.shape == (CHUNK, ACTION_DIM), got.shape
            assert np.allclose(got, expected, atol=1e-5, rtol=1e-5), f"max difference {np.abs(got - expected).max()}"
            t = json.loads(out.stdout.strip().splitlines()[-1])
            total, policy, wk = (np.array(t[k]) for k in ("total_ms", "policy_ms", "worker_ms"))
            over = total - policy
            wover = wk - policy
            pct = lambda a, q: float(np.percentile(a, q))
            print(json.dumps({
                "calls": CALLS,
                "policy_ms_p50": pct(policy, 50),
                "total_ms_p50": pct(total, 50),
                "overhead_ms_p50": pct(over, 50),
                "overhead_ms_p99": pct(over, 99),
                "worker_overhead_ms_p50": pct(wover, 50),
                "worker_overhead_ms_p99": pct(wover, 99),
            }))
        finally:
            for p in procs:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()


if __name__ == "__main__":
    main()
    print("ok")
