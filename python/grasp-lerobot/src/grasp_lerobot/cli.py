"""The ``grasp-lerobot`` command."""

import argparse
import asyncio
import logging
import sys


def _serve(a):
    from . import worker as w

    keys = w.KeyMap.parse(a.state_key, a.image or ())
    policy, pre, post = w.load_policy(a.policy, a.device)
    wk = w.PolicyWorker(policy, pre, post, keys, a.device)
    print(f"grasp-lerobot: {wk.type} policy from {a.policy}: action_dim {wk.action_dim}, chunk {wk.chunk}, cameras {wk.image_names or 'none'}", file=sys.stderr, flush=True)
    print(f"listening on ws://{a.host}:{a.port} (GET /healthz)", file=sys.stderr, flush=True)
    try:
        asyncio.run(w.serve(wk, a.host, a.port, a.api_key, a.max_message_bytes))
    except KeyboardInterrupt:
        pass
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(prog="grasp-lerobot", description="LeRobot policies on the openpi wire, for grasp's policy bank.")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("serve", help="serve a LeRobot pretrained policy directory on the openpi wire",
                       description="Serve one LeRobot pretrained policy (ACT, SmolVLA, Diffusion, pi0: config.json, weights and the processors saved with it) on the openpi wire, so a bank skill with backend kind openpi forwards to it. Replies carry the whole action chunk. The policy is reset on each new connection, when the task text changes, and on restart: true.")
    s.add_argument("--policy", required=True, help="the pretrained policy directory (config.json + model.safetensors)")
    s.add_argument("--host", default="127.0.0.1", help="address to listen on; anything but loopback needs --api-key")
    s.add_argument("--port", type=int, default=8001, help="port (default 8001)")
    s.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="torch device")
    s.add_argument("--api-key", default=None, help="key clients must send (Authorization: Api-Key <key>, Bearer <key> or x-api-key)")
    s.add_argument("--state-key", default=None, help="observation key of the robot state (default: observation.state, observation/state or state)")
    s.add_argument("--image", action="append", metavar="NAME=KEY", help="camera NAME of the policy comes from observation KEY (repeatable)")
    s.add_argument("--max-message-bytes", type=int, default=8 << 20, help="largest request accepted")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        if a.cmd == "serve":
            return _serve(a)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
