"""LeRobot policies on the openpi wire (``grasp-lerobot serve``) and a LeRobot robot
loop for ``grasp serve`` (``grasp-lerobot robot``).

The openpi wire is spoken with ``msgpack`` and ``websockets`` directly
(:mod:`grasp_lerobot.wire`): openpi-client pins numpy < 2 while LeRobot needs numpy 2.
"""

__version__ = "0.1.0"
