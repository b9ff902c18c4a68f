"""The ``grasp-lerobot`` command."""

import argparse
import asyncio
import importlib
import logging
import sys


def _serve(a):
    from . import worker as w

    keys = w.KeyMap.parse(a.state_key, a.image or ())
    if len(a.policy) == 1 and a.max_loaded is None:
        policy, pre, post = w.load_policy(w.policy_path(a.policy[0]), a.device)
        served = wk = w.PolicyWorker(policy, pre, post, keys, a.device)
        print(f"grasp-lerobot: {wk.type} policy from {a.policy[0]}: action_dim {wk.action_dim}, chunk {wk.chunk}, cameras {wk.image_names or 'none'}", file=sys.stderr, flush=True)
    else:
        served = w.PolicySet(w.parse_policies(a.policy), keys, a.device, a.max_loaded).start()
        print(f"grasp-lerobot: {len(served)} policies, at most {served.max_loaded} loaded at once (least recently used unloaded)", file=sys.stderr, flush=True)
        for name, sp in served.specs.items():
            sh = served.shapes[name]
            state = "loaded" if name in served.loaded else "not loaded"
            print(f"  {name}: {sh.type} policy from {sp.path}: action_dim {sh.action_dim}, chunk {sh.chunk}, cameras {sh.image_names or 'none'} ({state})", file=sys.stderr, flush=True)
    print(f"listening on ws://{a.host}:{a.port} (GET /healthz)", file=sys.stderr, flush=True)
    try:
        asyncio.run(w.serve(served, a.host, a.port, a.api_key, a.max_message_bytes))
    except KeyboardInterrupt:
        pass
    return 0


def _make_robot(robot_args, modules):
    """The LeRobot robot the ``--robot.*`` flags describe (parsed by draccus, as
    lerobot-record parses them)."""
    from dataclasses import dataclass

    import draccus
    from lerobot.robots import RobotConfig, make_robot_from_config
    from lerobot.utils.import_utils import register_third_party_plugins

    from .robot import LoopError, check_modules, missing_module

    for name in ("lerobot.cameras.opencv.configuration_opencv", "lerobot.cameras.realsense.configuration_realsense",
                 "lerobot.cameras.zmq.configuration_zmq", "lerobot.robots.so_follower", "lerobot.robots.koch_follower",
                 "lerobot.robots.omx_follower", "lerobot.robots.bi_so_follower", "lerobot.robots.lekiwi",
                 "lerobot.robots.hope_jr", "lerobot.robots.openarm_follower", "lerobot.robots.bi_openarm_follower",
                 "lerobot.robots.reachy2", "lerobot.robots.earthrover_mini_plus", "lerobot.robots.unitree_g1"):
        try:  # each registers its config type; one whose optional SDK is missing is left out
            importlib.import_module(name)
        except Exception:
            pass
    register_third_party_plugins()
    for m in modules:
        try:
            importlib.import_module(m)
        except Exception as e:
            raise LoopError(f"--robot-module {m}: {type(e).__name__}: {e}") from e
    rtype = next((x.split("=", 1)[1] for x in robot_args if x.startswith("--robot.type=")), None)
    if rtype is None and not any(x == "--robot.type" for x in robot_args):
        known = ", ".join(sorted(RobotConfig.get_known_choices()))
        raise LoopError(f"--robot.type is required (one of: {known})")

    @dataclass
    class _Robot:
        robot: RobotConfig

    try:
        cfg = draccus.parse(config_class=_Robot, args=robot_args)
    except SystemExit as e:
        raise LoopError(f"the --robot.* flags: {' '.join(robot_args)}: not a robot configuration (draccus exit {e.code})") from e
    check_modules(cfg.robot, rtype)
    try:
        return make_robot_from_config(cfg.robot)
    except ImportError as e:
        raise missing_module(e, f"making the robot {cfg.robot.type}") from e


def _robot(a, robot_args):
    from . import robot as r

    r.check_fps(a.fps)
    detector = r.load_callable(a.detector) if a.detector else None
    keys = {}
    for item in a.camera_key or ():
        name, sep, key = item.partition("=")
        if not sep or not name or not key:
            raise r.LoopError(f"--camera-key {item!r}: expected NAME=KEY (a camera of the robot = a request key)")
        keys[name] = key
    robot = _make_robot(robot_args, a.robot_module or ())
    out = lambda s: print(s, flush=True)  # noqa: E731
    client = r.connect_client(a.server, a.api_key)
    meta = client.get_server_metadata()
    acts = (meta.get("task") or {}).get("actions") or []
    out(f"grasp serve at {a.server}: {len(acts)} actions" + "".join(f"\n  {x.get('index', 0) + 1}. {x.get('action')} [{' then '.join(x.get('skills') or []) or 'no skill'}]" for x in acts))
    loop = r.RobotLoop(robot, client, detector, a.fps, keys, a.state_key, a.prompt, out, a.max_requests)
    connected = False
    try:
        try:
            robot.connect()
        except ImportError as e:
            raise r.missing_module(e, f"connecting the robot {robot.name}") from e
        connected = True
        out(f"robot {robot.name} connected: state {', '.join(loop.obs_map.state) or 'none'}; cameras {', '.join(loop.obs_map.cameras) or 'none'}; actions {', '.join(loop.action_keys)}")
        g = loop.run()
        ok = r.print_results(g, out)
        out(f"{loop.requests} requests, {loop.steps} control steps")
        return 0 if ok else 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr, flush=True)
        return 130
    finally:
        if connected:
            try:
                robot.disconnect()
                out("robot disconnected")
            except Exception as e:
                print(f"error: disconnecting the robot: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
        try:
            client._ws.close()
        except Exception:
            pass


def main(argv=None):
    p = argparse.ArgumentParser(prog="grasp-lerobot", description="LeRobot policies on the openpi wire, for grasp's policy bank (serve), and LeRobot robots as the robot side of grasp serve (robot).")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("serve", help="serve LeRobot pretrained policy directories on the openpi wire",
                       description="Serve LeRobot pretrained policies (ACT, SmolVLA, Diffusion, pi0: config.json, weights and the processors saved with it) on the openpi wire, so a bank skill with backend kind openpi forwards to it. Replies carry the whole action chunk. With several --policy, one process serves them all: a request picks one by its skill key (the policy's name; the bank sends it when the skill's backend says policy = NAME) or else by its prompt, matched to the names as the bank matches prompts to instructions; at most --max-loaded are in memory, the least recently used unloaded and loaded again on demand. A policy is reset before a connection's first request to it, when the request's policy or task text changes, and on restart: true.")
    s.add_argument("--policy", required=True, action="append", metavar="[NAME=]DIR",
                   help="a pretrained policy directory (config.json + model.safetensors), named NAME or else by the directory's own name (ckpt/pick_knife: pick_knife); repeatable: one process serves them all")
    s.add_argument("--max-loaded", type=int, default=None, metavar="N",
                   help="at most N policies in memory at once (default: all); a request for another unloads the least recently used and loads it (its load time in policy_timing.load_ms)")
    s.add_argument("--host", default="127.0.0.1", help="address to listen on; anything but loopback needs --api-key")
    s.add_argument("--port", type=int, default=8001, help="port (default 8001)")
    s.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="torch device")
    s.add_argument("--api-key", default=None, help="key clients must send (Authorization: Api-Key <key>, Bearer <key> or x-api-key)")
    s.add_argument("--state-key", default=None, help="observation key of the robot state (default: observation.state, observation/state or state)")
    s.add_argument("--image", action="append", metavar="NAME=KEY", help="camera NAME of the policy comes from observation KEY (repeatable)")
    s.add_argument("--max-message-bytes", type=int, default=8 << 20, help="largest request accepted")
    r = sub.add_parser("robot", help="run a LeRobot robot against grasp serve",
                       description="The robot side of grasp serve on LeRobot's robot API: each control step observes the robot (get_observation), runs the --detector on it, and executes one row of the current action chunk (send_action); after each chunk it sends the latest observation and the frames seen to grasp serve with openpi-client, until the reply says done. The robot is given as lerobot-record takes it: --robot.type=TYPE and --robot.<field>=VALUE (for example --robot.port=/dev/ttyACM0 --robot.cameras=\"{front: {type: opencv, index_or_path: 0, width: 640, height: 480, fps: 30}}\"). Its float observation entries are sent, in order, as the state under --state-key; camera NAME as observation/images/NAME; other entries under their own key. Column i of a chunk row goes to the i-th action key of the robot. Exit 0 when every action of the task is done, 1 when the task ended otherwise, 2 on an error (unreachable server, bad flags), 130 on Ctrl-C; the robot is disconnected in every case.",
                       epilog="--robot.type=TYPE, --robot.<field>=VALUE: the LeRobot robot configuration (draccus flags, as lerobot-record and lerobot-teleoperate take them).")
    r.add_argument("--server", default="ws://127.0.0.1:8000", help="URL of grasp serve (default ws://127.0.0.1:8000)")
    r.add_argument("--api-key", default=None, help="key of grasp serve, when it requires one (sent as Authorization: Api-Key <key>)")
    r.add_argument("--detector", default=None, metavar="MODULE:FUNCTION",
                   help="the perception: a function (module:function or file.py:function) taking the robot's observation dict and returning one native frame, a dict with objects (label, box [x1, y1, x2, y2] in pixels, score, optional id) and optional relations, as one line of grasp's JSON Lines input; frame numbers are added when missing. Without it no frames are sent: run grasp serve --perception, which makes them from the camera image")
    r.add_argument("--camera-key", action="append", metavar="NAME=KEY", help="send camera NAME under request key KEY (default observation/images/NAME; for grasp serve --perception, the key its --perception-image reads); repeatable")
    r.add_argument("--state-key", default="state", help="request key of the robot's state vector (default state)")
    r.add_argument("--fps", type=float, default=30.0, help="control rate in steps per second (default 30; 0: no pacing, for simulated robots); grasp serve's --fps should match it")
    r.add_argument("--prompt", default=None, help="text sent as prompt with each request (optional)")
    r.add_argument("--robot-module", action="append", metavar="MODULE", help="import MODULE first: a module that registers a robot type (RobotConfig.register_subclass) outside LeRobot and its lerobot_robot_* plugins; repeatable")
    r.add_argument("--max-requests", type=int, default=100_000, help="give up after this many requests without done")
    argv = list(sys.argv[1:] if argv is None else argv)
    robot_args = [x for x in argv if x.startswith("--robot.")]
    a = p.parse_args([x for x in argv if not x.startswith("--robot.")])
    logging.basicConfig(level=logging.INFO if a.cmd == "serve" else logging.WARNING, format="%(message)s")
    if a.cmd != "robot" and robot_args:
        print(f"error: {robot_args[0]}: --robot.* flags belong to grasp-lerobot robot", file=sys.stderr)
        return 2
    try:
        if a.cmd == "serve":
            return _serve(a)
        if a.cmd == "robot":
            return _robot(a, robot_args)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:
        from .robot import LoopError

        if isinstance(e, LoopError):
            print(f"error: {e}", file=sys.stderr, flush=True)
            return 2
        raise
    return 1


if __name__ == "__main__":
    sys.exit(main())
