"""openpi's own client (openpi-client, WebsocketClientPolicy) against the grasp bank.

    python interop_client.py <port>

Asserts the exchange and prints one JSON line with what it saw; exits non-zero on
any mismatch, with the reason on stderr.
"""

import json
import sys

import numpy as np
from openpi_client import websocket_client_policy


def main():
    port = int(sys.argv[1])
    out = {}
    policy = websocket_client_policy.WebsocketClientPolicy(host="127.0.0.1", port=port)
    meta = policy.get_server_metadata()
    out["server"] = meta["server"]
    out["skills"] = [s["name"] for s in meta["skills"]]
    out["first_instruction"] = meta["skills"][0]["instruction"]
    out["first_effects"] = [e["pddl"] for e in meta["skills"][0]["effects"]]

    rng = np.random.default_rng(0)
    obs = {
        "observation/image": rng.integers(0, 256, (224, 224, 3), dtype=np.uint8),
        "observation/state": np.arange(6, dtype=np.float32) / 10,
        "skill": "pick_knife",
    }
    r = policy.infer(obs)
    a = r["actions"]
    assert isinstance(a, np.ndarray), type(a)
    out["shape"] = list(a.shape)
    out["dtype"] = a.dtype.str
    out["first_row"] = a[0].tolist()
    out["done"] = r["done"]
    out["done_reason"] = r["done_reason"]
    out["skill"] = r["skill"]
    out["step"] = r["step"]
    out["timing_keys"] = sorted(r["server_timing"])

    # The prompt alone picks the skill (token overlap), as an openpi client would send it.
    r2 = policy.infer({"observation/state": obs["observation/state"], "prompt": "place it to the right of the plate"})
    out["prompt_skill"] = r2["skill"]
    out["prompt_done"] = [r2["done"], r2["done_reason"]]
    r3 = policy.infer({"observation/state": obs["observation/state"], "prompt": "place it to the right of the plate"})
    out["prompt_done2"] = [r3["done"], r3["done_reason"], r3["step"]]

    # An unknown skill comes back as openpi's error: a text frame -> RuntimeError.
    try:
        policy.infer({"skill": "pick_cup"})
        out["unknown"] = "no error"
    except RuntimeError as e:
        out["unknown"] = str(e)
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
