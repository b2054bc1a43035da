"""The expert's to_classroom route on a floor, with each checkpoint's command at every
fifth frame of it beside the expert's (the robot is driven by the expert throughout),
from the repository root:
    PYTHONPATH=. .venv/bin/python .../along_route.py floor1 100000 CHECKPOINT...
"""

import sys

from sim.env import SimEnv, as_world
from sim.expert import make_expert
from sim.mapfile import load_map
from trainer.runtime import PolicyRuntime

floor, seed = sys.argv[1], int(sys.argv[2])
world = as_world(load_map(floor))
runtimes = [PolicyRuntime.load(c) for c in sys.argv[3:]]
env = SimEnv(world, width=160, height=120, render=True)
obs = env.reset("to_classroom", seed)
expert = make_expert(world, "to_classroom", seed)
expert.reset(env.pose)
k = 0
while True:
    a = expert.act(env.pose)
    if k % 5 == 0:
        x, y, yaw = env.pose
        policies = " ".join(f"p{i}={p.steering:+.2f},{p.throttle:+.2f}" for i, p in
                            enumerate(rt.act("to_classroom", rgb=obs) for rt in runtimes))
        print(f"{k * env.dt:5.1f}s x={x:6.2f} y={y:5.2f} yaw={yaw:5.2f} "
              f"expert={a.steering:+.2f},{a.throttle:+.2f} {policies}")
    obs, info = env.step(a)
    k += 1
    if info.done:
        print(info)
        break
