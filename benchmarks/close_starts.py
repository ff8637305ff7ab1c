"""Can the emergency ("close") hard starts of training be survived at all?

    python benchmarks/close_starts.py --episodes 40 --seed 0

Drives episodes that start close behind a braking leader (env config
``hard_start_rate`` 1, ``hard_start_mix`` 0:0:1, through the 0.6 actuator lag
and set speed 25 m/s of RESULTS.md 11.6's rounds, 8 s long) with two scripted
drivers: the IDM ego and a constant full brake (-6 m/s^2 from the first step).
Prints how many of the close starts each one survives. (An episode whose ego
has no leader to move starts normally and is skipped.)
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import envs
from agents.evaluate import idm_action

CONFIG = {"hard_start_rate": 1.0, "hard_start_mix": (0.0, 0.0, 1.0), "action_smoothing": 0.6,
          "speed_cap": 25.0, "duration": 8}
DRIVERS = {"IDM ego": idm_action, "full brake": lambda env: np.array([-1.0], dtype=np.float32)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=40, help="episode seeds to try")
    p.add_argument("--seed", type=int, default=0, help="the first episode seed")
    args = p.parse_args(argv)
    for name, drive in DRIVERS.items():
        env = envs.CrossfusorHighwayEnv(config=CONFIG)
        close = crashes = 0
        min_gap = []
        for seed in range(args.seed, args.seed + args.episodes):
            _, info = env.reset(seed=seed)
            if info["start"] != "close":
                continue
            close, gaps, done = close + 1, [], False
            while not done:
                _, _, term, trunc, info = env.step(drive(env))
                gaps.append(info["gap"])
                done = term or trunc
            crashes += bool(info["crashed"])
            min_gap.append(min(gaps))
        print(f"{name}: {close - crashes} of {close} close starts survived (episode seeds {args.seed}-"
              f"{args.seed + args.episodes - 1}); smallest gap {min(min_gap):.1f} m, median of the "
              f"episodes' smallest {np.median(min_gap):.1f} m")
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
