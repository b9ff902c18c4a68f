"""A robot type whose SDK is missing when it connects, as a LeRobot robot whose motor
bus imports its vendor's SDK in ``connect`` (``import scservo_sdk``, Feetech's, which
the LeRobot test venv does not have). Registered as ``grasp_test_missing_sdk``."""

from dataclasses import dataclass

from lerobot.robots import Robot, RobotConfig


@RobotConfig.register_subclass("grasp_test_missing_sdk")
@dataclass
class MissingSdkConfig(RobotConfig):
    pass


class MissingSdk(Robot):
    config_class = MissingSdkConfig
    name = "grasp_test_missing_sdk"

    @property
    def observation_features(self):
        return {"x.pos": float}

    @property
    def action_features(self):
        return {"x.pos": float}

    @property
    def is_connected(self):
        return False

    @property
    def is_calibrated(self):
        return True

    def connect(self, calibrate=True):
        import scservo_sdk  # noqa: F401

    def calibrate(self):
        pass

    def configure(self):
        pass

    def get_observation(self):
        raise AssertionError("never connected")

    def send_action(self, action):
        raise AssertionError("never connected")

    def disconnect(self):
        raise AssertionError("never connected")
