"""``grasp-lerobot serve``: LeRobot pretrained policies on the openpi wire.

A skill of grasp's policy bank with ``backend = { kind = "openpi", url = ... }``
forwards to it unchanged. Per connection: the metadata map at once, then one
msgpack observation in, one msgpack reply out: ``actions`` (the whole chunk,
float32 ``[chunk_size, action_dim]``), ``policy_timing.infer_ms`` (the policy's own
time: pre-processing, inference, post-processing) and ``server_timing.infer_ms``
(decode to encode). Errors go back as a text frame and close 1011, as openpi does.

One process may serve several policies (a :class:`PolicySet`): each request picks
one by its ``skill`` key (a policy's name) or its ``prompt`` / ``task`` (matched to
the names as grasp's bank matches a prompt to its skills' instructions:
:func:`pick`), and at most ``max_loaded`` of them are in memory at once, the least
recently used unloaded and loaded again on demand.

Observation keys are mapped to LeRobot's (``observation.state``,
``observation.images.<name>``, ``task``): see :class:`KeyMap`. A policy is reset
(``policy.reset()``) before a connection's first request to it, when the request's
policy or ``task`` text changes (another skill), and on ``restart: true``.
"""

import asyncio
import ctypes
import gc
import http
import ipaddress
import json
import logging
import re
import time
import traceback
import weakref
from collections import OrderedDict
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


def read_config(path):
    """The configuration of a LeRobot pretrained policy directory (``config.json``,
    read as LeRobot reads it; no weights are loaded), after :func:`check_processors`:
    what a worker must know of a policy before it loads it."""
    path = Path(path)
    if not (path / "config.json").is_file():
        raise FileNotFoundError(f"{path}: no config.json (a LeRobot pretrained policy directory has config.json and model.safetensors)")
    check_processors(path)
    import lerobot.policies.factory  # noqa: F401  (registers the policies' configuration types)
    from lerobot.configs.policies import PreTrainedConfig

    return PreTrainedConfig.from_pretrained(str(path), local_files_only=True)


def load_policy(path, device="cpu"):
    """Loads a LeRobot pretrained policy directory (``config.json``, weights and,
    when saved with it, the pre- and post-processors), after
    :func:`check_processors`."""
    path = Path(path)
    cfg = read_config(path)
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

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


@dataclass
class PolicyShape:
    """What a policy's configuration says of its inputs and outputs: its type, camera
    names, state and action widths, chunk length."""

    type: str
    image_names: list
    state_dim: int | None
    action_dim: int
    chunk: int

    @staticmethod
    def of(cfg):
        return PolicyShape(
            type=cfg.type,
            image_names=[k.removeprefix("observation.images.") for k in cfg.image_features],
            state_dim=cfg.robot_state_feature.shape[0] if cfg.robot_state_feature else None,
            action_dim=cfg.action_feature.shape[0],
            chunk=getattr(cfg, "chunk_size", None) or getattr(cfg, "n_action_steps", 1),
        )

    def metadata(self):
        return {
            "policy": self.type,
            "action_dim": self.action_dim,
            "action_horizon": self.chunk,
            "observation_keys": ["observation.state"] + [f"observation.images.{n}" for n in self.image_names] + ["task"],
        }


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
        shape = PolicyShape.of(policy.config)
        self.image_names = shape.image_names
        self.state_dim = shape.state_dim
        self.action_dim = shape.action_dim
        self.chunk = shape.chunk
        self.type = shape.type
        self.shape = shape

    def metadata(self):
        return {"server": "grasp-lerobot", **self.shape.metadata()}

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


#: A policy's name: what a request's ``skill`` key names it by.
POLICY_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


@dataclass
class PolicySpec:
    """One ``--policy``: a name and a pretrained policy directory."""

    name: str
    path: Path

    @staticmethod
    def parse(item):
        """``NAME=DIR``, or ``DIR`` alone: then the name is the directory's own name
        (``ckpt/pick_knife`` is ``pick_knife``). A name is letters, digits, ``_``,
        ``-`` and ``.``, starting with a letter or digit."""
        name, sep, rest = item.partition("=")
        if sep and POLICY_NAME.fullmatch(name) and rest:
            return PolicySpec(name, Path(rest))
        if sep and "/" not in name:
            raise ValueError(f"--policy {item!r}: expected NAME=DIR (a name of letters, digits, _, - and ., starting with a letter or digit) or DIR")
        path = Path(item)
        name = path.resolve().name
        if not POLICY_NAME.fullmatch(name):
            raise ValueError(f"--policy {item!r}: the directory's name {name!r} is not a policy name (letters, digits, _, - and .): name it with NAME=DIR")
        return PolicySpec(name, path)


def policy_path(item):
    """The directory of one ``--policy`` item (``NAME=DIR`` or ``DIR``), whatever
    the directory is called (a worker of one policy needs no name)."""
    name, sep, rest = item.partition("=")
    return Path(rest) if sep and POLICY_NAME.fullmatch(name) and rest else Path(item)


def parse_policies(items):
    """The ``--policy`` items as :class:`PolicySpec`, in order; two with one name are
    refused."""
    specs = [PolicySpec.parse(x) for x in items]
    seen = {}
    for sp in specs:
        if sp.name in seen:
            raise ValueError(f"--policy: two policies are named {sp.name!r} ({seen[sp.name]} and {sp.path}): name them with NAME=DIR")
        seen[sp.name] = sp.path
    return specs


class PolicyChoiceError(ValueError):
    """A request names no policy of the worker, or several equally well."""


# The bank's prompt matching (crates/grasp-bank/src/matching.rs), with the policies'
# names as the texts a prompt is matched to.
STOP_WORDS = frozenset(("the", "a", "an", "of", "to", "from", "and", "please", "up"))
MIN_SCORE = 0.3


def _normalise(text):
    return " ".join(text.strip().rstrip(".!").split()).lower()


def _tokens(text):
    return {w.lower() for w in re.split(r"[^0-9A-Za-z]+", text) if w and w.lower() not in STOP_WORDS}


def pick(obs, names, min_score=MIN_SCORE):
    """The policy a request names, as grasp's bank picks a skill: its ``skill`` key
    (str), the policy of exactly that name; else its ``prompt`` (or ``task``): the
    name it equals, exactly or after normalisation (case, surrounding and repeated
    whitespace, a trailing ``.``/``!``; ``_`` read as a space), else the name whose
    words (split at ``_``, ``-``, ``.``) overlap the prompt's most (Jaccard, the
    bank's stop words dropped), at least ``min_score`` and strictly above the
    runner-up. Raises :class:`PolicyChoiceError` naming the known policies otherwise."""
    names = list(names)
    known = ", ".join(names)
    skill = obs.get("skill")
    if skill is not None and not isinstance(skill, str):
        raise ValueError(f"observation key 'skill': must be a str, got {type(skill).__name__}")
    if skill is not None:
        if skill in names:
            return skill
        raise PolicyChoiceError(f"unknown policy {skill!r} (the request's skill key); known policies: {known}")
    prompt = next((obs[k] for k in TASK_KEYS if isinstance(obs.get(k), str)), None)
    if prompt is None:
        raise PolicyChoiceError(f"the observation names no policy: send a `skill` (one of {known}) or a `prompt`")
    if prompt in names:
        return prompt
    norm = _normalise(prompt)
    for n in names:
        if _normalise(n.replace("_", " ")) == norm or _normalise(n) == norm:
            return n
    p = _tokens(prompt)
    scores = []
    for n in names:
        t = _tokens(n)
        union = len(p | t)
        scores.append(len(p & t) / union if union else 0.0)
    best = max(scores)
    if best < min_score or best == 0.0:
        raise PolicyChoiceError(f"prompt {prompt!r} matches no policy name (best overlap {best:.2f} < {min_score:.2f}); known policies: {known} (send the policy's name as `skill`)")
    tied = [n for n, sc in zip(names, scores) if sc == best]
    if len(tied) > 1:
        raise PolicyChoiceError(f"prompt {prompt!r} matches several policies equally well: {', '.join(tied)} (send the policy's name as `skill`)")
    return tied[0]


def _release_memory(device, gone=()):
    """Gives freed memory back after policies were unloaded: ``gone`` are weak
    references to them (a full garbage collection, some 300 ms with torch loaded, runs
    only when one is still alive, held by a cycle), then torch's CUDA cache and glibc's
    heap (``malloc_trim``), so the process shrinks."""
    if any(r() is not None for r in gone):
        gc.collect()
    if device == "cuda":
        import torch

        torch.cuda.empty_cache()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


class PolicySet:
    """Several named policies served by one worker, at most ``max_loaded`` of them
    loaded (on the device) at once: a request for one that is not loaded unloads the
    least recently used and loads it (:meth:`acquire`). Every folder is checked and
    every configuration read when the set is made, so a bad one stops the worker at
    start; the first ``max_loaded`` policies are loaded then too."""

    def __init__(self, specs, keymap=None, device="cpu", max_loaded=None, loader=None):
        if not specs:
            raise ValueError("no policy to serve (--policy DIR)")
        self.specs = OrderedDict((sp.name, sp) for sp in specs)
        self.max_loaded = len(specs) if max_loaded is None else max_loaded
        if self.max_loaded < 1:
            raise ValueError(f"--max-loaded {self.max_loaded}: at least one policy must fit on the device")
        self.keys = keymap or KeyMap()
        self.device = device
        self.loader = loader or (lambda sp: PolicyWorker(*load_policy(sp.path, device), self.keys, device))
        self.loaded = OrderedDict()  # name -> PolicyWorker, least recently used first
        self.shapes = {}
        self.loads = 0
        self.unloads = 0

    @staticmethod
    def of_worker(worker, name="policy"):
        """A set of one policy, already loaded."""
        ps = PolicySet([PolicySpec(name, Path("."))], worker.keys, worker.device, 1, loader=lambda sp: worker)
        ps.loaded[name] = worker
        ps.shapes[name] = worker.shape
        return ps

    def start(self):
        """Checks every folder and reads its configuration; loads the first
        ``max_loaded``."""
        for name, sp in self.specs.items():
            self.shapes[name] = PolicyShape.of(read_config(sp.path))
        for name in list(self.specs)[: self.max_loaded]:
            self.acquire(name)
        return self

    def __len__(self):
        return len(self.specs)

    def names(self):
        return list(self.specs)

    def pick(self, obs):
        """The name of the policy a request is for (:func:`pick`); a set of one
        takes every request."""
        if len(self.specs) == 1:
            return next(iter(self.specs))
        return pick(obs, self.specs)

    def acquire(self, name):
        """The loaded policy ``name`` and how long making room and loading it took:
        ``{"unload_ms": .., "load_ms": ..}`` (``unload_ms`` when one was unloaded),
        ``None`` when it was loaded already. Unloads the least recently used beyond
        ``max_loaded``. Blocking: call it from a thread, one call at a time; a caller
        must not keep a policy it got past its call, or an unloaded one stays in memory."""
        wk = self.loaded.get(name)
        if wk is not None:
            self.loaded.move_to_end(name)
            return wk, None
        timing = {}
        if len(self.loaded) >= self.max_loaded:
            t0 = time.perf_counter()
            gone = []
            while len(self.loaded) >= self.max_loaded:
                old = next(iter(self.loaded))
                try:
                    gone.append(weakref.ref(self.loaded[old].policy))
                except TypeError:
                    pass
                del self.loaded[old]  # the set held the only reference
                self.unloads += 1
                log.info("unloaded policy %s (least recently used; --max-loaded %d)", old, self.max_loaded)
            _release_memory(self.device, gone)
            timing["unload_ms"] = (time.perf_counter() - t0) * 1000.0
        t0 = time.perf_counter()
        wk = self.loader(self.specs[name])
        timing["load_ms"] = (time.perf_counter() - t0) * 1000.0
        self.loaded[name] = wk
        self.shapes[name] = wk.shape
        self.loads += 1
        log.info("loaded policy %s from %s in %.0f ms", name, self.specs[name].path, timing["load_ms"])
        return wk, timing

    def metadata(self):
        """One policy: its own metadata (``policy``, ``action_dim``...); several:
        ``policies``, each with its ``name``, and ``max_loaded``."""
        if len(self.specs) == 1:
            return {"server": "grasp-lerobot", **self.shapes[next(iter(self.specs))].metadata()}
        return {
            "server": "grasp-lerobot",
            "policies": [{"name": n, **self.shapes[n].metadata()} for n in self.specs],
            "max_loaded": self.max_loaded,
        }

    def describe_types(self):
        if len(self.specs) == 1:
            return self.shapes[next(iter(self.specs))].type
        return f"{len(self.specs)} policies ({', '.join(self.specs)}; at most {self.max_loaded} loaded)"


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
    """Serves ``worker`` (a :class:`PolicyWorker`, or a :class:`PolicySet` of several
    policies) until cancelled. Anything but loopback needs a non-blank key."""
    from websockets.asyncio.server import serve as ws_serve

    api_key = (api_key or "").strip() or None
    if not _is_loopback(host) and api_key is None:
        raise ValueError(f"listening on {host} (not loopback) requires a non-blank API key (--api-key)")
    policies = worker if isinstance(worker, PolicySet) else PolicySet.of_worker(worker)
    meta = wire.packb(policies.metadata())
    lock = asyncio.Lock()  # one policy call at a time: they share the device

    def process_request(connection, request):
        if request.path == "/healthz":
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        if not wire.api_key_ok(request.headers, api_key):
            return connection.respond(http.HTTPStatus.UNAUTHORIZED, "missing or wrong API key\n")
        return None

    async def handler(ws):
        await ws.send(meta)
        last = None  # (policy, task) of this connection's previous request
        async for msg in ws:
            t0 = time.perf_counter()
            try:
                if isinstance(msg, str):
                    raise ValueError("expected a binary frame holding a msgpack observation map (openpi protocol), got a text frame")
                obs = wire.unpackb(msg)
                if not isinstance(obs, dict):
                    raise ValueError(f"the observation must be a msgpack map, got {type(obs).__name__}")
                obs = {(k.decode() if isinstance(k, bytes) else k): v for k, v in obs.items()}
                name = policies.pick(obs)
                task = next((obs[k] for k in TASK_KEYS if isinstance(obs.get(k), str)), None)
                async with lock:
                    wk, loading = await asyncio.to_thread(policies.acquire, name)
                    if obs.get("restart") is True or (name, task) != last:
                        wk.policy.reset()
                    last = (name, task)
                    actions, infer_ms = await asyncio.to_thread(wk.infer, obs)
                    wk = None  # not kept between requests: the set may unload it
                reply = {"actions": actions, "policy_timing": {"infer_ms": infer_ms, **(loading or {})}}
                if len(policies) > 1:
                    reply["policy"] = name
                reply["server_timing"] = {"infer_ms": (time.perf_counter() - t0) * 1000.0}
                await ws.send(wire.packb(reply))
            except Exception:
                text = traceback.format_exc()
                log.warning("call failed: %s", text)
                await ws.send(text)
                await ws.close(1011, "Internal server error. Traceback in previous frame.")
                return

    async with ws_serve(handler, host, port, compression=None, max_size=max_message_bytes, process_request=process_request, logger=ws_log) as server:
        log.info("serving %s on ws://%s:%d", policies.describe_types(), host, port)
        await server.serve_forever()


def describe(worker):
    return json.dumps(worker.metadata())
