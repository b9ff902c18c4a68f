"""A minimal openpi-compatible policy server, for grasp-bank's forwarding tests.

Same wire as openpi's src/openpi/serving/websocket_policy_server.py: websockets'
asyncio server without compression or size limit, msgpack-numpy frames, metadata
first, GET /healthz -> 200, errors as a text frame + close 1011.

    python openpi_server.py [--port 0] [--horizon 50] [--dim 6] [--die-after N] [--fail-after N]

Prints "PORT <n>" on stdout once listening. Each reply holds `actions`
(float32 [horizon, dim], every value = the call number on this connection), what it
received (`received_prompt`, `received_keys`), `policy_timing` and `server_timing`.
--die-after N: the process exits abruptly on receiving the N-th request (a crash
mid-skill). --fail-after N: the N-th request raises (text frame + 1011).
"""

import argparse
import asyncio
import http
import os
import sys
import time
import traceback

import numpy as np
import websockets.asyncio.server as _server
import websockets.frames
from openpi_client import msgpack_numpy


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--port", type=int, default=0)
    p.add_argument("--horizon", type=int, default=50)
    p.add_argument("--dim", type=int, default=6)
    p.add_argument("--die-after", type=int, default=0)
    p.add_argument("--fail-after", type=int, default=0)
    args = p.parse_args()
    total = {"n": 0}

    async def handler(ws):
        packer = msgpack_numpy.Packer()
        await ws.send(packer.pack({"policy": "test-openpi", "action_horizon": args.horizon}))
        calls = 0
        while True:
            try:
                obs = msgpack_numpy.unpackb(await ws.recv())
                calls += 1
                total["n"] += 1
                if args.die_after and total["n"] >= args.die_after:
                    os._exit(3)
                if args.fail_after and total["n"] >= args.fail_after:
                    raise RuntimeError(f"test policy failure at request {total['n']}")
                t0 = time.monotonic()
                reply = {
                    "actions": np.full((args.horizon, args.dim), float(calls), np.float32),
                    "received_prompt": obs.get("prompt"),
                    "received_keys": sorted(k for k in obs if isinstance(k, str)),
                    "policy_timing": {"infer_ms": 0.01},
                }
                state = obs.get("observation/state")
                if isinstance(state, np.ndarray):
                    reply["received_state"] = state
                reply["server_timing"] = {"infer_ms": (time.monotonic() - t0) * 1000}
                await ws.send(packer.pack(reply))
            except websockets.ConnectionClosed:
                break
            except Exception:
                await ws.send(traceback.format_exc())
                await ws.close(code=websockets.frames.CloseCode.INTERNAL_ERROR, reason="Internal server error.")
                break

    def health(conn, request):
        if request.path == "/healthz":
            return conn.respond(http.HTTPStatus.OK, "OK\n")
        return None

    async def run():
        async with _server.serve(
            handler, "127.0.0.1", args.port, compression=None, max_size=None, process_request=health
        ) as server:
            port = server.sockets[0].getsockname()[1]
            print(f"PORT {port}", flush=True)
            await server.serve_forever()

    asyncio.run(run())


if __name__ == "__main__":
    sys.exit(main())
