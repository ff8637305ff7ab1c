"""What a SAC or TD3 agent's critic thinks of each command, step by step, in one episode.

    python benchmarks/critic_probe.py --agent pretrained --seed 216

Drives episode ``reset(seed=SEED)`` with the agent, as `agents.evaluate` does, and
prints for every step with TTC below ``--ttc-below`` s (and the first steps):
gap, speed, TTC, the agent's command, and the critic's value Q(s, a) of
accelerations from -6 to +3 m/s^2 across the action range, with the best of
them. (SAC's critic is the smaller of its two Q networks, as SAC uses it.) It
tells two failures apart: a critic that prefers full braking while the actor
commands less (the actor does not reach its bound), and a critic that does not
see the collision coming (Q stays high right up to it; the actor follows).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from agents.evaluate import load_agent_for, make_agent_env, trained_forecast
from envs.highway import action_for, commanded_acceleration


def critic_values(model, obs, actions: np.ndarray) -> np.ndarray:
    """Q(obs, a) for each action in `actions` (in [-1, 1]); SAC: the smaller of its critics."""
    ot, _ = model.policy.obs_to_tensor(obs)
    n = len(actions)
    batch = {k: v.repeat(n, 1) for k, v in ot.items()} if isinstance(ot, dict) else ot.repeat(n, 1)
    with torch.no_grad():
        qs = model.critic(batch, torch.as_tensor(actions, dtype=torch.float32)[:, None])
    return torch.min(torch.cat(qs, dim=1), dim=1).values.numpy()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agent", required=True, help="pretrained or a SAC/TD3 zip")
    p.add_argument("--seed", type=int, required=True, help="the episode: reset(seed=SEED)")
    p.add_argument("--ttc-below", type=float, default=4.0, help="print the steps with TTC below this [s]")
    p.add_argument("--first", type=int, default=2, help="also print this many first steps")
    p.add_argument("--points", type=int, default=10, help="accelerations across the range")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    kind = trained_forecast(args.agent)
    env = make_agent_env(args.agent, None if kind == "none" else {"predictor": kind, "seed": args.seed})
    model = load_agent_for(args.agent, env)
    if not hasattr(model, "critic"):
        raise SystemExit(f"{args.agent}: a {type(model).__name__} has no Q critic (SAC or TD3 only)")
    lo, hi = env.unwrapped.config["action"]["acceleration_range"]  # the agent's action map
    brake = env.unwrapped.config["max_brake"]
    accels = np.linspace(lo if brake is None else -brake, hi, args.points)  # what the car can do
    actions = action_for(accels, (lo, hi))  # the actions that command them
    obs, info = env.reset(seed=args.seed)
    print(f"{args.agent} (forecast {kind}), episode seed {args.seed}; Q(s, a) for a = "
          + " ".join(f"{a:+.1f}" for a in accels) + " m/s^2")
    print("t [s] | gap [m] | speed [m/s] | TTC [s] | command [m/s^2] | best by Q | Q(s, a)")
    done, step = False, 0
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        if step < args.first or info["ttc"] < args.ttc_below:
            q = critic_values(model, obs, actions)
            cmd = commanded_acceleration(action[0], (lo, hi), brake)
            print(f"{step / 10:5.1f} | {info['gap']:6.1f} | {info['speed']:5.1f} | {min(info['ttc'], 60):5.2f} | "
                  f"{cmd:+6.2f} | {accels[q.argmax()]:+5.1f} | " + " ".join(f"{x:5.1f}" for x in q))
        obs, _, term, trunc, info = env.step(action)
        done, step = term or trunc, step + 1
    print(f"{step} steps, crashed={bool(info['crashed'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
