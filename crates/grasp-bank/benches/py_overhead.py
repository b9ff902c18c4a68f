"""Python side of grasp-bank's overhead benchmark (benches/overhead.rs runs it).

    python py_overhead.py --n 2000 --warmup 200 [--bank-port P]

Starts a minimal openpi-protocol server in a subprocess (websockets asyncio server,
msgpack-numpy, a no-op policy returning a fixed float32 [50, 6] chunk: the shape of
openpi's websocket_policy_server.py without a model), then times openpi-client's
WebsocketClientPolicy.infer with one 224x224x3 uint8 image and a 6-value float32
state. With --bank-port it also times the same client against the Rust bank on that
port. Prints one JSON line of percentiles in milliseconds.
"""

import argparse
import asyncio
import json
import subprocess
import sys
import time

import numpy as np


def serve():
    import websockets.asyncio.server as _server
    from openpi_client import msgpack_numpy

    chunk = np.zeros((50, 6), np.float32)

    async def handler(ws):
        packer = msgpack_numpy.Packer()
        await ws.send(packer.pack({}))
        prev_total = None
        while True:
            try:
                msg = await ws.recv()
                # Like the bank's prev_total_ms: from the request's arrival to the
                # reply's send (openpi's own also counts the wait for the request).
                start = time.monotonic()
                obs = msgpack_numpy.unpackb(msg)
                t = time.monotonic()
                action = {"actions": chunk}
                action["server_timing"] = {"infer_ms": (time.monotonic() - t) * 1000}
                if prev_total is not None:
                    action["server_timing"]["prev_total_ms"] = prev_total * 1000
                del obs
                await ws.send(packer.pack(action))
                prev_total = time.monotonic() - start
            except Exception:
                break

    async def run():
        async with _server.serve(handler, "127.0.0.1", 0, compression=None, max_size=None) as server:
            print(server.sockets[0].getsockname()[1], flush=True)
            await server.serve_forever()

    asyncio.run(run())


def measure(port, n, warmup, extra):
    from openpi_client import websocket_client_policy

    policy = websocket_client_policy.WebsocketClientPolicy(host="127.0.0.1", port=port)
    rng = np.random.default_rng(0)
    obs = {
        "observation/image": rng.integers(0, 256, (224, 224, 3), dtype=np.uint8),
        "observation/state": np.zeros(6, np.float32),
        **extra,
    }
    for _ in range(warmup):
        policy.infer(obs)
    t = []
    server = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        r = policy.infer(obs)
        t.append(time.perf_counter_ns() - t0)
        server.append(r["server_timing"]["prev_total_ms"])
    assert r["actions"].shape == (50, 6) and r["actions"].dtype == np.float32
    t = np.array(t) / 1e6
    s = np.array(server)
    return {
        "n": n,
        "p50_ms": float(np.percentile(t, 50)),
        "p99_ms": float(np.percentile(t, 99)),
        "mean_ms": float(t.mean()),
        "server_p50_ms": float(np.percentile(s, 50)),
        "server_p99_ms": float(np.percentile(s, 99)),
        "server_mean_ms": float(s.mean()),
    }


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--serve", action="store_true")
    p.add_argument("--n", type=int, default=2000)
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--bank-port", type=int, default=0)
    args = p.parse_args()
    if args.serve:
        return serve()
    server = subprocess.Popen([sys.executable, __file__, "--serve"], stdout=subprocess.PIPE, text=True)
    try:
        port = int(server.stdout.readline())
        out = {"python_server": measure(port, args.n, args.warmup, {})}
    finally:
        server.kill()
        server.wait()
    if args.bank_port:
        out["rust_bank"] = measure(args.bank_port, args.n, args.warmup, {"skill": "bench"})
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
