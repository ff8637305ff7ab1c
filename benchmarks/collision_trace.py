"""The last seconds before a collision, step by step, for one episode.

    python benchmarks/collision_trace.py --agent pretrained --seed 141 --last 40

Drives episode ``reset(seed=SEED)`` with the agent (its forecast read as
`agents.evaluate` reads it) and prints, for the last `last` steps: time, the
leader's id (a change is a cut-in or the leader leaving), gap, both speeds,
time headway, TTC, the commanded acceleration, and the forecast gap at 1 and
3 s when the agent sees forecasts. ``--aeb T`` and ``--speed-cap V`` drive it
with the emergency brake and set speed of `agents.evaluate`; the last column
then marks the steps where the brake acted.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from agents.evaluate import TTCShield, load_driver, make_agent_env, speed_cap_arg, trained_forecast


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agent", required=True)
    p.add_argument("--seed", type=int, required=True, help="the episode: reset(seed=SEED)")
    p.add_argument("--last", type=int, default=40, help="steps to print before the end")
    p.add_argument("--aeb", type=float, default=None, metavar="TTC", help="as agents.evaluate --aeb")
    p.add_argument("--speed-cap", type=speed_cap_arg, default={}, metavar="V|off",
                   help="as agents.evaluate --speed-cap")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    kind = trained_forecast(args.agent)
    env = make_agent_env(args.agent, None if kind == "none" else {"predictor": kind, "seed": args.seed},
                         args.speed_cap)
    drive = guard = load_driver(args.agent, env)
    if args.aeb is not None:
        drive = guard = TTCShield(drive, env, ttc=args.aeb)
    obs, info = env.reset(seed=args.seed)
    base = env.unwrapped
    fc = getattr(base, "forecaster", None)
    rows, done = [], False
    while not done:
        acted = getattr(guard, "interventions", 0)
        action = drive(obs)
        acted = getattr(guard, "interventions", 0) > acted
        leader, _ = base.road.neighbour_vehicles(base.vehicle, base.vehicle.lane_index)
        gap_fc = (fc.unflatten(obs["forecast"])[2] if fc is not None else None)
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
        rows.append((base.time, id(leader) % 10_000 if leader is not None else None, info["gap"],
                     info["speed"], leader.speed if leader is not None else np.nan, info["time_headway"],
                     info["ttc"], info["acceleration"],
                     gap_fc[1] if gap_fc is not None else np.nan, gap_fc[5] if gap_fc is not None else np.nan,
                     "AEB" if acted else ""))
    print(f"{args.agent} (forecast {kind}), episode seed {args.seed}: {len(rows)} steps, "
          f"crashed={bool(info['crashed'])}")
    print("t [s] | leader | gap [m] | speed [m/s] | leader speed | headway [s] | TTC [s] | accel [m/s^2] "
          "| forecast gap 1 s | 3 s" + (" | brake" if args.aeb is not None else ""))
    for r in rows[-args.last:]:
        print(f"{r[0]:5.1f} | {r[1]} | {r[2]:6.1f} | {r[3]:5.1f} | {r[4]:5.1f} | {r[5]:5.2f} | {r[6]:5.2f} | "
              f"{r[7]:5.2f} | {r[8]:6.1f} | {r[9]:6.1f}" + (f" | {r[10]}" if args.aeb is not None else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
