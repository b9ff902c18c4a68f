"""A robot loop for `grasp serve` on the unmodified openpi-client (`pip install
openpi-client`): each request is the robot's observation plus what it perceives, under
`grasp/frame` (a native frame: objects with label, box, score, as a line of grasp's
JSON Lines input); each reply a chunk to execute, or an empty chunk and `grasp.hold`,
until `done`. `observe()` gives the robot's observation (a dict: state, images...),
`act(row)` executes one row of a chunk (`None`: hold still one control step) and
`detect(obs)` makes the frame. Returns the actions' results."""

from openpi_client.websocket_client_policy import WebsocketClientPolicy


def run(observe, act, detect, host="127.0.0.1", port=8000):
    policy = WebsocketClientPolicy(host=host, port=port)
    frame = 0
    while True:
        obs = observe()
        reply = policy.infer({**obs, "grasp/frame": {**detect(obs), "frame": frame}})
        if reply["done"]:
            return reply["grasp"]["results"]
        steps = list(reply["actions"]) or [None] * reply["grasp"]["hold"]
        for row in steps:
            act(row)
        frame += len(steps)
