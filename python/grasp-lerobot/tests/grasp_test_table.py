"""A test double of LeRobot's robot API: the simulated dinner table as a robot.

LeRobot 0.4.4 on PyPI has no robot that runs offline without hardware (its
``mock_robot`` type imports ``tests.mocks``, which the wheel does not ship; the
Unitree G1 simulation downloads its MuJoCo environment from the Hub), so the test
of ``grasp-lerobot robot`` drives this one. It is a ``lerobot.robots.Robot``
subclass registered as robot type ``grasp_test_table``, with the physics of
grasp's simulated table (``grasp-sim``'s ``World::step``: the hand moves toward
the commanded centre at most 8 px a step, the gripper closes on the nearest object
centre within 14 px and carries it); no detector noise.

Observation: ``x.pos``, ``y.pos``, ``grip.pos`` (the state), a ``top`` camera (a
small blank image) and ``sim``, the table's true state that ``grasp serve --sim``'s
scripted skills read. Action: ``x.pos``, ``y.pos``, ``grip.pos``.
:func:`detect` is the detector: the boxes of hand, plate and objects, from the
observation's ``sim`` entry.
"""

import math
import os
from dataclasses import dataclass

import numpy as np
from lerobot.robots import Robot, RobotConfig

IMAGE = (640.0, 480.0)
HAND_SIZE = (56.0, 56.0)
PLATE_CENTER, PLATE_SIZE = (320.0, 190.0), (160.0, 160.0)
REST = (606.0, 280.0)
SIZES = {"fork": (26.0, 92.0), "knife": (24.0, 104.0), "spoon": (30.0, 90.0)}
MAX_SPEED, GRASP_RADIUS = 8.0, 14.0


@RobotConfig.register_subclass("grasp_test_table")
@dataclass
class GraspTestTableConfig(RobotConfig):
    """The objects on the table, in loading-area order."""

    objects: str = "fork,knife,spoon"


class GraspTestTable(Robot):
    config_class = GraspTestTableConfig
    name = "grasp_test_table"

    def __init__(self, config):
        super().__init__(config)
        self.objects = [o.strip() for o in config.objects.split(",")]
        if len(set(self.objects)) != len(self.objects) or not set(self.objects) <= set(SIZES):
            raise ValueError(f"objects {config.objects!r}: distinct classes among fork, knife, spoon")
        n = len(self.objects)
        self.centres = [(320.0 + 60.0 * (i - (n - 1) / 2.0), 370.0) for i in range(n)]
        self.hand, self.grip, self.held = REST, False, None
        self._connected = False
        self.actions = 0

    @property
    def observation_features(self):
        return {"x.pos": float, "y.pos": float, "grip.pos": float, "top": (48, 64, 3), "sim": dict}

    @property
    def action_features(self):
        return {"x.pos": float, "y.pos": float, "grip.pos": float}

    @property
    def is_connected(self):
        return self._connected

    @property
    def is_calibrated(self):
        return True

    def connect(self, calibrate=True):
        self._connected = True
        print("grasp_test_table: connected", flush=True)

    def calibrate(self):
        pass

    def configure(self):
        pass

    def get_observation(self):
        assert self._connected, "get_observation on a disconnected robot"
        return {
            "x.pos": self.hand[0],
            "y.pos": self.hand[1],
            "grip.pos": 1.0 if self.grip else 0.0,
            "top": np.zeros((48, 64, 3), dtype=np.uint8),
            "sim": {
                "hand": list(self.hand),
                "grip": self.grip,
                "held": None if self.held is None else self.objects[self.held[0]],
                "held_index": None if self.held is None else self.held[0],
                "objects": {o: list(c) for o, c in zip(self.objects, self.centres)},
            },
        }

    def send_action(self, action):
        assert self._connected, "send_action on a disconnected robot"
        x, y, g = action["x.pos"], action["y.pos"], action["grip.pos"]
        tx, ty = min(max(x, 0.0), IMAGE[0]), min(max(y, 0.0), IMAGE[1])
        dx, dy = tx - self.hand[0], ty - self.hand[1]
        d = math.hypot(dx, dy)
        k = MAX_SPEED / d if d > MAX_SPEED else 1.0
        self.hand = (self.hand[0] + dx * k, self.hand[1] + dy * k)
        close = g > 0.5
        if close and not self.grip:
            near = [(math.hypot(c[0] - self.hand[0], c[1] - self.hand[1]), i) for i, c in enumerate(self.centres)]
            near = [n for n in near if n[0] <= GRASP_RADIUS]
            if near:
                i = min(near)[1]
                c = self.centres[i]
                self.held = (i, (c[0] - self.hand[0], c[1] - self.hand[1]))
        elif not close and self.grip:
            self.held = None
        self.grip = close
        if self.held is not None:
            i, off = self.held
            self.centres[i] = (self.hand[0] + off[0], self.hand[1] + off[1])
        self.actions += 1
        return action

    def disconnect(self):
        self._connected = False
        end = ", ".join(f"{o} {where(c)}" for o, c in zip(self.objects, self.centres))
        print(f"grasp_test_table: disconnected after {self.actions} actions; objects end {end}", flush=True)
        out = os.environ.get("GRASP_TEST_TABLE_END")
        if out:
            with open(out, "w") as f:
                f.write(end + "\n")


def where(c):
    """Where a centre lies w.r.t. the plate (its box spans 240..400 x 110..270),
    named as the QSR predicates: below (the loading area), left_of, right_of, inside."""
    x, y = c
    if y > 270.0:
        return "below"
    if 110.0 <= y <= 270.0:
        if x < 240.0:
            return "left_of"
        if x > 400.0:
            return "right_of"
        return "inside"
    return "elsewhere"


def _box(c, size):
    return [c[0] - size[0] / 2.0, c[1] - size[1] / 2.0, c[0] + size[0] / 2.0, c[1] + size[1] / 2.0]


def detect(obs):
    """The detector: a native frame of the true boxes (hand, plate, objects)."""
    s = obs["sim"]
    objects = [
        {"label": "hand", "box": _box(s["hand"], HAND_SIZE), "score": 0.99},
        {"label": "plate", "box": _box(PLATE_CENTER, PLATE_SIZE), "score": 0.99},
    ]
    for label, c in s["objects"].items():
        objects.append({"label": label, "box": _box(c, SIZES[label]), "score": 0.99})
    return {"objects": objects}
