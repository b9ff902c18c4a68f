"""``grasp-lerobot serve``: one LeRobot pretrained policy on the openpi wire.

A skill of grasp's policy bank with ``backend = { kind = "openpi", url = ... }``
forwards to it unchanged. Per connection: the metadata map at once, then one
msgpack observation in, one msgpack reply out: ``actions`` (the whole chunk,
float32 ``[chunk_size, action_dim]``), ``policy_timing.infer_ms`` (the policy's own
time: pre-processing, inference, post-processing) and ``server_timing.infer_ms``
(decode to encode). Errors go back as a text frame and close 1011, as openpi does.

Observation keys are mapped to LeRobot's (``observation.state``,
``observation.images.<name>``, ``task``): see :class:`KeyMap`. The policy is reset
(``policy.reset()``) on every new connection, when the request's ``task`` text
changes (another skill), and on ``restart: true``.
"""

import asyncio
import http
import ipaddress
import json
import logging
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import wire

log = logging.getLogger("grasp_lerobot")

STATE_KEYS = ("observation.state", "observation/state", "state")
TASK_KEYS = ("task", "prompt")


@dataclass
class KeyMap:
    """How openpi observation keys become LeRobot's.

    ``state``: the key holding the robot state (default: the first present of
    ``observation.state``, ``observation/state``, ``state``). ``images``: LeRobot
    camera name -> observation key (default for a camera ``<name>``: the first
    present of ``observation.images.<name>``, ``observation/images/<name>``,
    ``observation/<name>``, and, for a policy with one camera,
    ``observation/image``). Images may be HWC uint8 (as robots give them) or CHW
    float in [0, 1].
    """

    state: str | None = None
    images: dict = field(default_factory=dict)

    @staticmethod
    def parse(state=None, images=()):
        m = KeyMap(state=state)
        for item in images:
            name, sep, key = item.partition("=")
            if not sep or not name or not key:
                raise ValueError(f"--image {item!r}: expected NAME=KEY (a camera of the policy = an observation key)")
            m.images[name] = key
        return m


def _is_loopback(host):
    if host in ("localhost",):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


#: The processor files of a policy folder: LeRobot builds each step they list.
PROCESSOR_FILES = ("policy_preprocessor.json", "policy_postprocessor.json")


def lerobot_steps():
    """LeRobot's own processor steps: the registry names its modules register (the
    processor and policy modules; no plugin is imported), to the step classes."""
    import lerobot.policies.factory  # noqa: F401  (imports the policies' processor steps)
    import lerobot.processor  # noqa: F401
    from lerobot.processor.pipeline import ProcessorStepRegistry

    steps = {n: ProcessorStepRegistry.get(n) for n in ProcessorStepRegistry.list()}
    return {n: c for n, c in steps.items() if c.__module__.split(".")[0] == "lerobot"}


def check_processors(path):
    """Refuses a policy folder whose processor files (:data:`PROCESSOR_FILES`) ask for
    anything but LeRobot's own registered steps, before anything is loaded: LeRobot
    imports and calls the ``class`` a step names (``"subprocess.Popen"`` would run a
    command), and reads a step's ``state_file`` from anywhere. A step must name a
    ``registry_name`` of :func:`lerobot_steps` and no ``class``; its ``state_file``, if
    any, a ``.safetensors`` file in the folder."""
    path = Path(path)
    known = None
    for name in PROCESSOR_FILES:
        f = path / name
        if not f.exists():
            continue
        try:
            cfg = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise ValueError(f"{f}: not a LeRobot processor file (JSON): {e}") from e
        steps = cfg.get("steps") if isinstance(cfg, dict) else None
        if not isinstance(steps, list):
            raise ValueError(f"{f}: not a LeRobot processor file: expected an object with a list of steps")
        for i, step in enumerate(steps):
            at = f"{f}: steps[{i}]"
            if not isinstance(step, dict):
                raise ValueError(f"{at}: expected an object, got {type(step).__name__}")
            if "class" in step:
                raise ValueError(f"{at} names the class {step['class']!r} to import: refused, a policy folder may only use LeRobot's own registered processor steps (registry_name)")
            reg = step.get("registry_name")
            if known is None:
                known = lerobot_steps()
            if not isinstance(reg, str) or reg not in known:
                raise ValueError(f"{at}: registry_name {reg!r} is not one of LeRobot's {len(known)} registered processor steps")
            sf = step.get("state_file")
            if sf is not None and not (isinstance(sf, str) and Path(sf).name == sf and sf.endswith(".safetensors") and (path / sf).is_file()):
                raise ValueError(f"{at}: state_file {sf!r}: expected a .safetensors file in {path}")


def load_policy(path, device="cpu"):
    """Loads a LeRobot pretrained policy directory (``config.json``, weights and,
    when saved with it, the pre- and post-processors), after
    :func:`check_processors`."""
    path = Path(path)
    if not (path / "config.json").is_file():
        raise FileNotFoundError(f"{path}: no config.json (a LeRobot pretrained policy directory has config.json and model.safetensors)")
    check_processors(path)
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    cfg = PreTrainedConfig.from_pretrained(str(path), local_files_only=True)
    cfg.device = device
    policy = get_policy_class(cfg.type).from_pretrained(str(path), config=cfg, local_files_only=True)
    policy.to(device)
    policy.eval()
    pre = post = None
    if (path / "policy_preprocessor.json").is_file():
        pre, post = make_pre_post_processors(cfg, pretrained_path=str(path))
    return policy, pre, post


def _check_finite(a, what):
    """Refuses a NaN or infinite value in ``a`` (float32), naming ``what`` and where:
    a policy given one answers NaN actions, which a robot would execute."""
    bad = ~np.isfinite(a)
    if bad.any():
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        where = at[0] if len(at) == 1 else list(at)
        raise ValueError(f"{what}: the value at {where} is {a[at]}: NaN and infinite values are refused")


class PolicyWorker:
    """A loaded policy and how to feed it (shared by the connections)."""

    def __init__(self, policy, pre=None, post=None, keymap=None, device="cpu"):
        import torch

        self.torch = torch
        self.policy = policy
        self.pre = pre
        self.post = post
        self.keys = keymap or KeyMap()
        self.device = device
        cfg = policy.config
        self.image_names = [k.removeprefix("observation.images.") for k in cfg.image_features]
        self.state_dim = cfg.robot_state_feature.shape[0] if cfg.robot_state_feature else None
        self.action_dim = cfg.action_feature.shape[0]
        self.chunk = getattr(cfg, "chunk_size", None) or getattr(cfg, "n_action_steps", 1)
        self.type = cfg.type
        self.lock = asyncio.Lock()

    def metadata(self):
        return {
            "server": "grasp-lerobot",
            "policy": self.type,
            "action_dim": self.action_dim,
            "action_horizon": self.chunk,
            "observation_keys": ["observation.state"] + [f"observation.images.{n}" for n in self.image_names] + ["task"],
        }

    def _find(self, obs, candidates, what):
        """The first of ``candidates`` in ``obs``: its key and value."""
        for k in candidates:
            if k in obs:
                return k, obs[k]
        raise KeyError(f"the observation has no {what}: expected one of {', '.join(candidates)} (or map it with --state-key / --image); keys: {', '.join(sorted(map(str, obs)))}")

    def batch(self, obs):
        """The LeRobot batch (tensors with a batch dimension) for one observation."""
        torch = self.torch
        b = {}
        skey = [self.keys.state] if self.keys.state else list(STATE_KEYS)
        if self.state_dim is not None:
            key, value = self._find(obs, skey, "state")
            with np.errstate(over="ignore"):  # a value beyond float32 is inf, refused below
                state = np.asarray(value, dtype=np.float32).reshape(-1)
            if state.shape[0] != self.state_dim:
                raise ValueError(f"state has {state.shape[0]} values, the policy takes {self.state_dim}")
            _check_finite(state, f"observation key {key!r} (the state)")
            b["observation.state"] = torch.from_numpy(state.copy())[None]
        for name in self.image_names:
            if name in self.keys.images:
                cands = [self.keys.images[name]]
            else:
                cands = [f"observation.images.{name}", f"observation/images/{name}", f"observation/{name}"]
                if len(self.image_names) == 1:
                    cands.append("observation/image")
            key, value = self._find(obs, cands, f"image for camera {name!r}")
            img = np.asarray(value)
            if img.ndim != 3:
                raise ValueError(f"camera {name!r}: an image must be HWC or CHW, got shape {img.shape}")
            if img.dtype == np.uint8:
                img = img.astype(np.float32) / 255.0
            else:
                with np.errstate(over="ignore"):
                    img = img.astype(np.float32)
                _check_finite(img, f"observation key {key!r} (camera {name!r})")
            if img.shape[-1] in (1, 3) and img.shape[0] not in (1, 3):
                img = np.transpose(img, (2, 0, 1))
            b[f"observation.images.{name}"] = torch.from_numpy(np.ascontiguousarray(img))[None]
        task = next((obs[k] for k in TASK_KEYS if isinstance(obs.get(k), str)), "")
        b["task"] = [task] if self.pre is not None else task
        return b, task

    def infer(self, obs):
        """The whole action chunk, float32 ``[chunk, action_dim]``, and the policy's time."""
        torch = self.torch
        batch, _ = self.batch(obs)
        t0 = time.perf_counter()
        with torch.inference_mode():
            if self.pre is not None:
                batch = self.pre(batch)
            else:
                batch = {k: (v.to(self.device) if hasattr(v, "to") else v) for k, v in batch.items()}
            chunk = self.policy.predict_action_chunk(batch)
            if self.post is not None:
                chunk = self.post(chunk)
        with np.errstate(over="ignore"):
            actions = chunk[0].detach().to("cpu").numpy().astype(np.float32)
        _check_finite(actions, "the policy's action chunk")
        return actions, (time.perf_counter() - t0) * 1000.0


class _QuietHealthz(logging.Filter):
    """Drops the line websockets logs for each answered ``GET /healthz`` (``HTTP response
    sent (200 OK)``: the only 200 answered without an upgrade), which a supervisor polls
    every few seconds; refused keys (401) and connections are still logged."""

    def filter(self, record):
        return not (record.msg == "HTTP response sent (%d %s)" and record.args and record.args[0] == 200)


#: websockets' log of the worker's port, without the ``/healthz`` polls.
ws_log = logging.getLogger("grasp_lerobot.websockets")
ws_log.addFilter(_QuietHealthz())


async def serve(worker, host="127.0.0.1", port=8001, api_key=None, max_message_bytes=8 << 20):
    """Serves ``worker`` until cancelled. Anything but loopback needs a non-blank key."""
    from websockets.asyncio.server import serve as ws_serve

    api_key = (api_key or "").strip() or None
    if not _is_loopback(host) and api_key is None:
        raise ValueError(f"listening on {host} (not loopback) requires a non-blank API key (--api-key)")
    meta = wire.packb(worker.metadata())

    def process_request(connection, request):
        if request.path == "/healthz":
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        if not wire.api_key_ok(request.headers, api_key):
            return connection.respond(http.HTTPStatus.UNAUTHORIZED, "missing or wrong API key\n")
        return None

    async def handler(ws):
        await ws.send(meta)
        last_task = None
        worker.policy.reset()
        async for msg in ws:
            t0 = time.perf_counter()
            try:
                if isinstance(msg, str):
                    raise ValueError("expected a binary frame holding a msgpack observation map (openpi protocol), got a text frame")
                obs = wire.unpackb(msg)
                if not isinstance(obs, dict):
                    raise ValueError(f"the observation must be a msgpack map, got {type(obs).__name__}")
                obs = {(k.decode() if isinstance(k, bytes) else k): v for k, v in obs.items()}
                task = next((obs[k] for k in TASK_KEYS if isinstance(obs.get(k), str)), None)
                async with worker.lock:
                    if obs.get("restart") is True or task != last_task:
                        worker.policy.reset()
                    last_task = task
                    actions, infer_ms = await asyncio.to_thread(worker.infer, obs)
                reply = {
                    "actions": actions,
                    "policy_timing": {"infer_ms": infer_ms},
                    "server_timing": {"infer_ms": (time.perf_counter() - t0) * 1000.0},
                }
                await ws.send(wire.packb(reply))
            except Exception:
                text = traceback.format_exc()
                log.warning("call failed: %s", text)
                await ws.send(text)
                await ws.close(1011, "Internal server error. Traceback in previous frame.")
                return

    async with ws_serve(handler, host, port, compression=None, max_size=max_message_bytes, process_request=process_request, logger=ws_log) as server:
        log.info("serving %s on ws://%s:%d", worker.type, host, port)
        await server.serve_forever()


def describe(worker):
    return json.dumps(worker.metadata())
