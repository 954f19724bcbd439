"""The peer beside `cisense bench sim`: the same kind of world in VMAS (Bettini et al., the
vectorised multi-agent simulator people would otherwise pick), timed on one thread.

World: 5 robots (discs r = 0.3 m, a 16-ray LiDAR over 360° with 10 m range that sees the
walls), 20 movers (discs r = 0.25 m, a random force each step, as scripted agents) and 7 walls
(line segments: a 20 x 14 m box and three inner walls), dt = 0.1 s. Each step: the robots'
random actions, VMAS's physics (collisions between every collidable pair), and every robot's
observation (its position, velocity and LiDAR scan). By default the movers do not collide
(cisense's humans follow routes and touch nothing), so VMAS skips their pairs; with
`--movers-collide` they are full colliding discs, as a crowd in VMAS usually is.

Env-steps/s = batch size x steps / wall time, with torch on one thread, for each batch size;
the best is the figure `scripts/peer-bench.sh` compares against. VMAS's rate grows with the
batch up to a few thousand worlds (measured here: batch 1 ≈ 40, 32 ≈ 800, 512 ≈ 6 400, 8192
≈ 8 200 env-steps/s), so the default batches are the large ones. Needs torch and vmas
(`pip install torch vmas==1.5.2`): not a dependency of the project, which never imports it.

    python3 scripts/peer/vmas_bench.py --json
"""

import argparse
import json
import math
import sys
import time

import torch
from vmas import make_env
from vmas.simulator.core import Agent, Landmark, Line, Sphere, World
from vmas.simulator.scenario import BaseScenario
from vmas.simulator.sensors import Lidar

# (centre x, centre y, length, rotation): a 20 x 14 m box and three inner walls.
WALLS = [
    (0.0, 7.0, 20.0, 0.0),
    (0.0, -7.0, 20.0, 0.0),
    (10.0, 0.0, 14.0, math.pi / 2),
    (-10.0, 0.0, 14.0, math.pi / 2),
    (-3.0, 2.0, 8.0, math.pi / 2),
    (4.0, -3.0, 8.0, math.pi / 2),
    (0.0, 3.0, 6.0, 0.0),
]
ROBOTS, MOVERS, RAYS, RANGE = 5, 20, 16, 10.0


class Indoor(BaseScenario):
    def __init__(self, movers_collide=False):
        super().__init__()
        self.movers_collide = movers_collide

    def make_world(self, batch_dim, device, **kwargs):
        world = World(batch_dim, device, dt=0.1, substeps=1)
        self.walls = []
        for i, spec in enumerate(WALLS):
            wall = Landmark(f"wall_{i}", collide=True, shape=Line(length=spec[2]))
            world.add_landmark(wall)
            self.walls.append((wall, spec))
        for i in range(ROBOTS):
            lidar = Lidar(
                world,
                n_rays=RAYS,
                max_range=RANGE,
                entity_filter=lambda e: e.name.startswith("wall"),
                render=False,
            )
            world.add_agent(
                Agent(f"robot_{i}", shape=Sphere(0.3), u_range=1.0, sensors=[lidar])
            )
        for i in range(MOVERS):
            world.add_agent(
                Agent(
                    f"mover_{i}",
                    shape=Sphere(0.25),
                    collide=self.movers_collide,
                    u_range=1.0,
                    action_script=self.wander,
                )
            )
        return world

    @staticmethod
    def wander(agent, world):
        u = torch.rand(world.batch_dim, 2, device=world.device) * 2.0 - 1.0
        agent.action.u = u * agent.u_range

    def reset_world_at(self, env_index=None):
        rows = 1 if env_index is not None else self.world.batch_dim
        dev = self.world.device
        for wall, (x, y, _, rot) in self.walls:
            wall.set_pos(
                torch.tensor([[x, y]], device=dev).expand(rows, 2), batch_index=env_index
            )
            wall.set_rot(
                torch.tensor([[rot]], device=dev).expand(rows, 1), batch_index=env_index
            )
        for agent in self.world.agents:
            pos = torch.rand(rows, 2, device=dev) * torch.tensor([18.0, 12.0]) - torch.tensor(
                [9.0, 6.0]
            )
            agent.set_pos(pos, batch_index=env_index)

    def observation(self, agent):
        if not agent.sensors:
            return agent.state.pos
        return torch.cat(
            [agent.state.pos, agent.state.vel, agent.sensors[0].measure()], dim=-1
        )

    def reward(self, agent):
        return torch.zeros(self.world.batch_dim, device=self.world.device)


def rate(batch, steps, movers_collide):
    """Env-steps/s of `steps` steps of `batch` worlds (after one warm-up step)."""
    env = make_env(Indoor(movers_collide), num_envs=batch, device="cpu", continuous_actions=True, seed=0)
    env.reset()
    actions = [
        [torch.rand(batch, 2) * 2.0 - 1.0 for _ in range(ROBOTS)] for _ in range(steps + 1)
    ]
    env.step(actions[0])
    t = time.perf_counter()
    for a in actions[1:]:
        env.step(a)
    return batch * steps / (time.perf_counter() - t)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batches", default="128,512,2048,8192", help="batch sizes to time")
    p.add_argument("--env-steps", type=int, default=20000, help="env-steps per batch size")
    p.add_argument("--movers-collide", action="store_true", help="movers are colliding discs")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rates = {}
    for b in (int(v) for v in args.batches.split(",")):
        steps = max(20, args.env_steps // b)
        rates[b] = rate(b, steps, args.movers_collide)
        if not args.json:
            print(f"batch {b:5}: {rates[b]:10.0f} env-steps/s", file=sys.stderr)
    best = max(rates, key=rates.get)
    out = {
        "peer": "vmas",
        "vmas": __import__("vmas").__version__,
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "robots": ROBOTS,
        "movers": MOVERS,
        "movers_collide": args.movers_collide,
        "walls": len(WALLS),
        "rays": RAYS,
        "rates": {str(b): r for b, r in rates.items()},
        "best_batch": best,
        "steps_per_s": rates[best],
    }
    print(json.dumps(out) if args.json else f"best: batch {best}, {rates[best]:.0f} env-steps/s")


if __name__ == "__main__":
    main()
