"""Can the emergencies be survived at all, and by how hard a brake?

    python benchmarks/close_starts.py --episodes 40 --seed 0
    python benchmarks/close_starts.py --evaluation-episodes 216 233 --brakes -6 -5.8 -5.5 -5.3

By default it drives the emergency ("close") hard starts of training: episodes
that start close behind a braking leader (env config ``hard_start_rate`` 1,
``hard_start_mix`` 0:0:1, 8 s long). ``--evaluation-episodes`` drives the named
evaluation episodes instead (the plain start `agents.evaluate` gives
``reset(seed=S)``; the first 8 s). Both go through the 0.6 actuator lag and set
speed 25 m/s of the shipped agent's car, with scripted drivers: the IDM ego and a
constant brake from the first step for each of ``--brakes`` (m/s^2; default -6,
full braking). Prints how many episodes each survives and the smallest gaps.
(A hard start whose ego has no leader to move starts normally and is skipped.)
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import envs
from envs.drivers import idm_action
from envs.highway import action_for

ACTUATOR = {"action_smoothing": 0.6, "speed_cap": 25.0, "duration": 8}
CLOSE = {**ACTUATOR, "hard_start_rate": 1.0, "hard_start_mix": (0.0, 0.0, 1.0)}


def constant_brake(acc: float):
    """A driver that commands `acc` [m/s^2] at every step (through the default action map)."""
    action = np.array([action_for(acc, envs.CrossfusorHighwayEnv.default_config()["action"]["acceleration_range"])],
                      dtype=np.float32)
    return lambda env: action


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=40, help="close-start episode seeds to try")
    p.add_argument("--seed", type=int, default=0, help="the first close-start episode seed")
    p.add_argument("--evaluation-episodes", type=int, nargs="+", default=None, metavar="S",
                   help="drive these evaluation episodes (plain starts) instead of close starts")
    p.add_argument("--brakes", type=float, nargs="+", default=[-6.0], metavar="A",
                   help="constant-brake drivers [m/s^2], each from the first step (default -6)")
    args = p.parse_args(argv)
    lo, hi = envs.CrossfusorHighwayEnv.default_config()["action"]["acceleration_range"]
    for a in args.brakes:
        if not lo <= a <= 0:
            p.error(f"--brakes: {a} m/s^2 is not a brake within the car's range [{lo:g}, 0]")
    drivers = {"IDM ego": idm_action,
               **{("full brake" if a == lo else f"constant {a:g} m/s^2"): constant_brake(a) for a in args.brakes}}
    evaluation = args.evaluation_episodes is not None
    seeds = args.evaluation_episodes if evaluation else range(args.seed, args.seed + args.episodes)
    kind, which = (("evaluation episodes", ", ".join(map(str, seeds))) if evaluation
                   else ("close starts", f"episode seeds {args.seed}-{args.seed + args.episodes - 1}"))
    for name, drive in drivers.items():
        env = envs.CrossfusorHighwayEnv(config=ACTUATOR if evaluation else CLOSE)
        driven = crashes = 0
        min_gap = []
        for seed in seeds:
            _, info = env.reset(seed=seed)
            if not evaluation and info["start"] != "close":
                continue
            driven, gaps, done = driven + 1, [], False
            while not done:
                _, _, term, trunc, info = env.step(drive(env))
                gaps.append(info["gap"])
                done = term or trunc
            crashes += bool(info["crashed"])
            min_gap.append(min(gaps))
        print(f"{name}: {driven - crashes} of {driven} {kind} survived ({which}); smallest gap "
              f"{min(min_gap):.2f} m, median of the episodes' smallest {np.median(min_gap):.2f} m")
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
