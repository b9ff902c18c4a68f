"""``grasp-lerobot robot``: a LeRobot robot as the robot side of ``grasp serve``.

The loop a robot runs against a policy server, on LeRobot's robot API
(``connect``, ``get_observation``, ``send_action``, ``disconnect``) and the
unmodified PyPI ``openpi-client`` (``WebsocketClientPolicy``):

1. observe: ``robot.get_observation()``; its float entries, in the order of
   ``robot.observation_features``, are the state vector (sent under ``state``), its
   camera entries (features given as a shape) are sent as images (camera ``<name>``
   under ``observation/images/<name>``, or the key ``--camera-key`` names), and any
   other entry under its own key;
2. perceive: a detector the user names (``module:function`` or ``file.py:function``)
   turns each observation into a native frame (``grasp/frame``: ``objects`` with
   ``label``, ``box``, ``score``, optional ``relations``: the JSON Lines input
   contract); the frames seen since the last reply go under ``grasp/frames``. With
   no detector, ``grasp serve --perception`` makes the frames from the images;
3. ask: one request with the latest observation; the reply's ``actions`` chunk is
   executed whole, row by row at ``--fps``, column ``i`` of a row going to the
   ``i``-th key of ``robot.action_features``; an empty chunk with ``grasp.hold = n``
   means hold still (send nothing) for ``n`` control steps;
4. until the reply says ``done: true``; the ``grasp`` status (action, skill, phase)
   is printed whenever it changes, the actions' results at the end.

The robot is disconnected however the loop ends (done, error, Ctrl-C).
"""

import importlib
import importlib.util
import math
import sys
import time
from pathlib import Path

import numpy as np

#: Bound on the requests of one task (a 6-action task takes a few hundred).
MAX_REQUESTS = 100_000
#: Longest hold accepted from the server, in control steps.
MAX_HOLD = 10_000


class LoopError(Exception):
    """The loop cannot go on: the message says why, in words."""


#: What a LeRobot robot type needs beyond LeRobot's base install: the Python module its
#: motors (or link) import, and the extra of grasp-lerobot that installs it (LeRobot's
#: extra of the same name).
ROBOT_NEEDS = {
    "so100_follower": ("scservo_sdk", "feetech"),
    "so101_follower": ("scservo_sdk", "feetech"),
    "bi_so_follower": ("scservo_sdk", "feetech"),
    "hope_jr_arm": ("scservo_sdk", "hopejr"),
    "hope_jr_hand": ("scservo_sdk", "hopejr"),
    "lekiwi": ("scservo_sdk", "lekiwi"),
    "lekiwi_client": ("zmq", "lekiwi"),
    "koch_follower": ("dynamixel_sdk", "dynamixel"),
    "omx_follower": ("dynamixel_sdk", "dynamixel"),
    "openarm_follower": ("can", "openarms"),
    "bi_openarm_follower": ("can", "openarms"),
    "reachy2": ("reachy2_sdk", "reachy2"),
    "unitree_g1": ("zmq", "unitree-g1"),
}
#: The same for LeRobot's camera types.
CAMERA_NEEDS = {
    "intelrealsense": ("pyrealsense2", "intelrealsense"),
    "zmq": ("zmq", "lekiwi"),
    "reachy2_camera": ("reachy2_sdk", "reachy2"),
}
#: The extra that installs a module, for an import that fails later.
MODULE_EXTRAS = {
    "scservo_sdk": "feetech",
    "dynamixel_sdk": "dynamixel",
    "can": "damiao",
    "reachy2_sdk": "reachy2",
    "pyrealsense2": "intelrealsense",
    "placo": "kinematics",
    "zmq": "lekiwi",
}


def _install(extra):
    return f"pip install 'grasp-lerobot[{extra}]'"


def check_modules(robot_config, rtype=None):
    """Refuses, before the robot is made, a robot whose type ``rtype`` (default: its
    configuration's; a type of several names gives its first) or a camera's needs a
    module that is not installed, naming the extra that installs it."""
    needs = []
    rtype = rtype or robot_config.type
    if rtype in ROBOT_NEEDS:
        needs.append((f"robot type {rtype}", *ROBOT_NEEDS[rtype]))
    for name, cam in (getattr(robot_config, "cameras", None) or {}).items():
        ctype = getattr(cam, "type", None)
        if ctype in CAMERA_NEEDS:
            needs.append((f"camera {name} (type {ctype})", *CAMERA_NEEDS[ctype]))
    for what, module, extra in needs:
        if importlib.util.find_spec(module) is None:
            raise LoopError(f"{what} needs the Python module {module}, which is not installed: {_install(extra)} (LeRobot's {extra} extra)")


def missing_module(e, what):
    """A LoopError for an ImportError of LeRobot's robot code, naming the extra that
    installs the missing module when it is known."""
    mod = (getattr(e, "name", None) or "").split(".")[0]
    extra = MODULE_EXTRAS.get(mod)
    hint = f": {_install(extra)} (LeRobot's {extra} extra)" if extra else ""
    return LoopError(f"{what}: the Python module {mod or '?'} is not installed{hint}: {e}")


def load_callable(spec, what="--detector"):
    """``module:function`` (an importable module) or ``path/to/file.py:function``."""
    mod, sep, name = spec.rpartition(":")
    if not sep or not mod or not name:
        raise LoopError(f"{what} {spec!r}: expected module:function or file.py:function")
    try:
        if mod.endswith(".py"):
            path = Path(mod)
            if not path.is_file():
                raise LoopError(f"{what} {spec!r}: no file {path}")
            s = importlib.util.spec_from_file_location(path.stem, path)
            m = importlib.util.module_from_spec(s)
            s.loader.exec_module(m)
        else:
            m = importlib.import_module(mod)
    except LoopError:
        raise
    except Exception as e:  # an import error of the user's module, in their words
        raise LoopError(f"{what} {spec!r}: importing {mod} failed: {type(e).__name__}: {e}") from e
    f = getattr(m, name, None)
    if not callable(f):
        raise LoopError(f"{what} {spec!r}: {mod} has no function {name}")
    return f


def _is_camera(feature):
    return isinstance(feature, tuple) and len(feature) == 3


def _is_scalar(feature):
    return feature in (float, int)


class ObservationMap:
    """How a LeRobot observation becomes the request ``grasp serve`` reads."""

    def __init__(self, observation_features, camera_keys=None, state_key="state"):
        feats = dict(observation_features)
        self.state = [k for k, f in feats.items() if _is_scalar(f)]
        self.cameras = [k for k, f in feats.items() if _is_camera(f)]
        self.camera_keys = {c: f"observation/images/{c}" for c in self.cameras}
        for name, key in (camera_keys or {}).items():
            if name not in self.cameras:
                raise LoopError(f"--camera-key {name}={key}: the robot has no camera {name!r} (cameras: {', '.join(self.cameras) or 'none'})")
            self.camera_keys[name] = key
        self.state_key = state_key

    def request(self, obs):
        """The observation part of a request (frames are added by the loop)."""
        out = {}
        missing = [k for k in self.state if k not in obs]
        if missing:
            raise LoopError(f"the robot's observation lacks {', '.join(missing)} (declared in its observation_features)")
        if self.state:
            out[self.state_key] = np.asarray([float(obs[k]) for k in self.state], dtype=np.float32)
        for c in self.cameras:
            if c in obs:
                img = np.asarray(obs[c])
                out[self.camera_keys[c]] = np.ascontiguousarray(img)
        for k, v in obs.items():
            if k not in self.state and k not in self.cameras:
                out[k] = v
        return out


def chunk_rows(actions, action_keys):
    """The chunk as one action dict per row (column ``i`` to ``action_keys[i]``)."""
    a = np.asarray(actions)
    if a.ndim != 2:
        raise LoopError(f"grasp serve sent an action chunk of shape {a.shape}, not [horizon, dim]")
    if a.shape[0] == 0:
        return []
    if a.shape[1] < len(action_keys):
        raise LoopError(f"grasp serve sent actions of {a.shape[1]} values, the robot takes {len(action_keys)} ({', '.join(action_keys)})")
    if not np.all(np.isfinite(a)):
        raise LoopError("grasp serve sent a chunk with a non-finite value")
    return [{k: float(r[i]) for i, k in enumerate(action_keys)} for r in a]


def _status_line(g):
    phase = g.get("phase", "?")
    action = g.get("action")
    n = g.get("actions") or 0
    where = "" if action is None else f"action {action + 1}{f'/{n}' if n else ''} "
    skill = g.get("skill")
    what = f"{skill} " if skill and phase not in ("starting", "done") else ""
    attempt = g.get("attempt") or 0
    again = f" (attempt {attempt + 1})" if attempt else ""
    return f"[grasp] {where}{what}{phase}{again}"


class RobotLoop:
    """One task of ``grasp serve`` on one LeRobot robot."""

    def __init__(self, robot, client, detector=None, fps=30.0, camera_keys=None, state_key="state",
                 prompt=None, out=None, max_requests=MAX_REQUESTS):
        self.robot = robot
        self.client = client
        self.detector = detector
        self.period = 1.0 / fps if fps > 0 else 0.0
        self.obs_map = ObservationMap(robot.observation_features, camera_keys, state_key)
        self.action_keys = list(robot.action_features)
        self.prompt = prompt
        self.out = out or (lambda s: print(s, flush=True))
        self.max_requests = max_requests
        self.frame = 0
        self.requests = 0
        self.steps = 0

    def _observe(self, frames):
        obs = self.robot.get_observation()
        if self.detector is not None:
            try:
                f = self.detector(obs)
            except Exception as e:  # the user's detector, in its own words
                raise LoopError(f"the detector failed on control step {self.frame}: {type(e).__name__}: {e}") from e
            if f is None:
                f = {"objects": []}
            if not isinstance(f, dict):
                raise LoopError(f"the detector returned {type(f).__name__}, not a native frame (a dict with objects)")
            f = dict(f)
            f.setdefault("frame", self.frame)
            frames.append(f)
        self.frame += 1
        return obs

    def _tick(self, t0):
        if self.period:
            left = t0 + self.period - time.monotonic()
            if left > 0:
                time.sleep(left)

    def run(self):
        """Runs the task to ``done``; returns the final ``grasp`` entry."""
        frames = []
        obs = self._observe(frames)
        last_status = None
        while True:
            if self.requests >= self.max_requests:
                raise LoopError(f"no `done` after {self.max_requests} requests")
            req = self.obs_map.request(obs)
            if self.detector is not None:
                req["grasp/frames"] = frames
            if self.prompt is not None:
                req["prompt"] = self.prompt
            if self.requests == 0:
                req["restart"] = True
            reply = self._infer(req)
            self.requests += 1
            g = reply.get("grasp") or {}
            status = (g.get("action"), g.get("skill"), g.get("phase"), g.get("attempt"))
            if status != last_status:
                self.out(_status_line(g))
                last_status = status
            if reply.get("done") is True:
                return g
            rows = chunk_rows(reply.get("actions", np.zeros((0, 0))), self.action_keys)
            frames = []
            if rows:
                for row in rows:
                    t0 = time.monotonic()
                    self.robot.send_action(row)
                    self._tick(t0)
                    obs = self._observe(frames)
                    self.steps += 1
            else:
                hold = g.get("hold", 1)
                if not isinstance(hold, (int, np.integer)) or isinstance(hold, bool):
                    hold = 1
                for _ in range(max(1, min(int(hold), MAX_HOLD))):
                    t0 = time.monotonic()
                    self._tick(t0)
                    obs = self._observe(frames)
                    self.steps += 1

    def _infer(self, req):
        from websockets.exceptions import ConnectionClosed

        try:
            return self.client.infer(req)
        except ConnectionClosed as e:
            why = f"code {e.rcvd.code}: {e.rcvd.reason}" if e.rcvd else "no close frame"
            raise LoopError(f"grasp serve closed the connection ({why})") from e
        except RuntimeError as e:  # openpi-client: the server answered with its error text
            raise LoopError(f"grasp serve refused the observation: {str(e).strip()}") from e
        except OSError as e:
            raise LoopError(f"grasp serve went away: {e}") from e


def connect_client(url, api_key=None):
    """openpi-client's ``WebsocketClientPolicy`` on ``url``, or a clear error."""
    try:
        from openpi_client.websocket_client_policy import WebsocketClientPolicy
    except ImportError as e:
        raise LoopError(f"openpi-client is not installed in this Python ({sys.executable}): pip install --no-deps openpi-client==0.1.2 (scripts/setup-python does): {e}") from e
    try:
        return WebsocketClientPolicy(host=url, api_key=api_key)
    except Exception as e:  # refused, unreachable, wrong key: say where and why
        raise LoopError(f"cannot reach grasp serve at {url}: {type(e).__name__}: {e} (is `grasp serve` running there?)") from e


def print_results(g, out):
    results = g.get("results") or []
    done = sum(1 for r in results if r.get("outcome") == "done")
    for r in results:
        skills = ", ".join(
            f"{c.get('skill')}{' ok' if c.get('effects_seen') else ' failed'}" for c in r.get("skills") or []
        )
        outcome, message = r.get("outcome"), r.get("message")
        said = outcome if message in (None, outcome) else f"{outcome} ({message})"
        out(f"  {r.get('index', 0) + 1:>2}. {r.get('action')}: {said} [{skills}]")
    out(f"{done}/{len(results)} actions done")
    return done == len(results)


def check_fps(fps):
    if not (math.isfinite(fps) and fps >= 0):
        raise LoopError(f"--fps {fps}: must be a rate >= 0 (0: no pacing, for simulated robots)")
