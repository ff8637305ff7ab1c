"""Does the ACC reward pay for driving well, or can an agent game it?

    python -m agents.reward_check --episodes 10 --seed 0

Drives the same traffic (episode i is ``reset(seed=seed + i)``) with scripted
longitudinal policies and prints each one's mean reward per step, its reward
terms, and how it drove. The known ways agents game highway-env rewards are
scripted here, each as a driver:

* ``stand_still``: full brake from the first step (no crash risk from behind:
  highway-env's IDM followers brake for it).
* ``crawl``: hold 8 m/s, far behind any leader.
* ``oscillate``: full throttle and full brake in turns of 1 s.
* ``idm_dither``: the good driver's acceleration, +-1.5 m/s^2 in turns of one
  step (drives well, but shakes: only the jerk term can tell).
* ``full_throttle``: always accelerate (rushes the leader, crashes).
* ``tailgate``: a bang-bang controller that keeps a 0.5 s headway.

The reward is sound when the good driver (``idm``: IDM with a 1.5 s headway)
earns a higher mean episode return than every gaming driver; `check` says
which ones match or beat it (exit status 1 if any).
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import numpy as np
from tqdm.auto import tqdm

from envs.drivers import idm_action
from envs.highway import CrossfusorHighwayEnv, action_for


def _to_action(env: CrossfusorHighwayEnv, acc: float) -> np.ndarray:
    return np.array([np.clip(action_for(acc, env.config["action"]["acceleration_range"]), -1, 1)],
                    dtype=np.float32)


def _hold_speed(target: float) -> Callable[[CrossfusorHighwayEnv], np.ndarray]:
    return lambda env: _to_action(env, 1.0 * (target - env.acc_state()["speed"]))


def _oscillate(env: CrossfusorHighwayEnv) -> np.ndarray:
    return _to_action(env, 3.0 if int(env.time) % 2 == 0 else -6.0)


def _idm_dither(env: CrossfusorHighwayEnv) -> np.ndarray:
    lo, hi = env.config["action"]["acceleration_range"]
    return np.clip(idm_action(env) + (1 if env.steps % 2 else -1) * 2 * 1.5 / (hi - lo), -1, 1)


def _tailgate(env: CrossfusorHighwayEnv) -> np.ndarray:
    s = env.acc_state()
    if not s["has_leader"]:
        return _to_action(env, 3.0)
    return _to_action(env, 3.0 if s["gap"] > 0.5 * s["speed"] + 2.0 else -6.0)


DRIVERS: dict[str, Callable[[CrossfusorHighwayEnv], np.ndarray]] = {
    "idm": idm_action,
    "stand_still": lambda env: _to_action(env, -6.0),
    "crawl": _hold_speed(8.0),
    "oscillate": _oscillate,
    "idm_dither": _idm_dither,
    "full_throttle": lambda env: _to_action(env, 3.0),
    "tailgate": _tailgate,
}
GOOD = "idm"


def drive(name: str, episodes: int, seed: int, config: dict | None = None,
          progress: bool = True) -> dict[str, float]:
    """Mean episode return, mean reward per step and of each reward term, speed and
    crash rate over `episodes`."""
    env = CrossfusorHighwayEnv(config=config)
    policy = DRIVERS[name]
    rewards, speeds, returns, crashes = [], [], [], 0
    terms: dict[str, list[float]] = {}
    for i in tqdm(range(episodes), desc=name, disable=not progress, leave=False):
        env.reset(seed=seed + i)
        done, start = False, len(rewards)
        while not done:
            _, reward, term, trunc, info = env.step(policy(env))
            rewards.append(reward)
            speeds.append(info["speed"])
            for k, v in info["rewards"].items():  # highway-env's info carries the reward terms
                terms.setdefault(k, []).append(v)
            done = term or trunc
        crashes += bool(info["crashed"])
        returns.append(float(np.sum(rewards[start:])))
    env.close()
    out = {"return": float(np.mean(returns)), "reward_per_step": float(np.mean(rewards)), "mean_speed": float(np.mean(speeds)),
           "crash_rate": crashes / episodes}
    out.update({f"term_{k}": float(np.mean(v)) for k, v in terms.items()})
    return out


def check(episodes: int, seed: int, config: dict | None = None,
          progress: bool = True) -> tuple[dict[str, dict[str, float]], list[str]]:
    """Every driver's figures, and the gaming drivers whose mean episode return is at
    least the good driver's (return, not reward per step: a crash ends the episode,
    and what it forfeits is the rest of the episode's reward)."""
    table = {name: drive(name, episodes, seed, config, progress) for name in DRIVERS}
    good = table[GOOD]["return"]
    gamed = [n for n, row in table.items() if n != GOOD and row["return"] >= good]
    return table, gamed


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=int, default=None, help="episode length [s]")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    for flag, value in (("--episodes", args.episodes), ("--duration", args.duration)):
        if value is not None and value < 1:
            print(f"error: {flag} must be at least 1, got {value}", file=sys.stderr)
            return 2
    config = {"duration": args.duration} if args.duration else None
    table, gamed = check(args.episodes, args.seed, config, progress=not args.no_progress)
    cols = ["return", "reward_per_step", "mean_speed", "crash_rate"] + sorted(k for k in table[GOOD] if k.startswith("term_"))
    print(f"{args.episodes} episodes from seed {args.seed}, same traffic for every driver\n")
    print("| driver | " + " | ".join(c.replace("term_", "") for c in cols) + " |")
    print("|---|" + "---:|" * len(cols))
    for name, row in table.items():
        print(f"| {name} | " + " | ".join(f"{row[c]:.3f}" for c in cols) + " |")
    if gamed:
        print(f"\nREWARD GAMED: {', '.join(gamed)} earn at least what {GOOD} earns")
        return 1
    print(f"\nno scripted gaming driver earns what {GOOD} earns")
    return 0


if __name__ == "__main__":
    sys.exit(main())
