"""Evaluate an ACC driver on ``CrossfusorHighway-v0``: a trained SB3 agent or the IDM ego.

    python -m agents.evaluate --agent idm --episodes 20 --seed 100 --json out.json
    python -m agents.evaluate --agent runs/acc/best_model.zip --episodes 20 --seed 100

Every driver meets the same traffic: episode i is ``reset(seed=seed + i)``.
Prints per-metric means with 95% confidence intervals (Wilson for rates).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

import envs  # noqa: F401  (registers the env)
from agents.metrics import EpisodeMetrics, episode_metrics, summarise
from envs.collect_platoons import idm_action


def load_driver(agent: str, env: gym.Env) -> Callable[[Any], np.ndarray]:
    """'idm' or an SB3 zip (its algorithm read from the file)."""
    if agent == "idm":
        return lambda obs: idm_action(env.unwrapped)
    from stable_baselines3 import PPO, SAC, TD3

    path = Path(agent)
    if not path.is_file():
        raise SystemExit(f"{path}: no such agent file")
    for algo in (SAC, TD3, PPO):
        try:
            model = algo.load(path, device="cpu")
            break
        except Exception:  # noqa: BLE001 - try the next algorithm's loader
            continue
    else:
        raise SystemExit(f"{path}: not a SAC, TD3 or PPO zip")
    return lambda obs: model.predict(obs, deterministic=True)[0]


def run(agent: str, episodes: int, seed: int, forecast: dict | None, config: dict | None = None,
        progress: bool = True) -> list[EpisodeMetrics]:
    env = gym.make("CrossfusorHighway-v0", config=config, forecast=forecast) if forecast is not None \
        else envs.CrossfusorHighwayEnv(config=config)
    drive = load_driver(agent, env)
    out = []
    for i in tqdm(range(episodes), desc=f"evaluating {agent}", disable=not progress):
        obs, info = env.reset(seed=seed + i)
        rows: dict[str, list] = {k: [] for k in ("time_headway", "ttc", "jerk", "speed", "reward")}
        done = False
        while not done:
            obs, reward, term, trunc, info = env.step(drive(obs))
            for k in ("time_headway", "ttc", "jerk", "speed"):
                rows[k].append(info[k])
            rows["reward"].append(reward)
            done = term or trunc
        out.append(episode_metrics(rows["time_headway"], rows["ttc"], rows["jerk"], rows["speed"],
                                   rows["reward"], bool(info["crashed"])))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agent", required=True, help="idm or a SB3 .zip")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--forecast", choices=("crossfusor", "cv", "none"), default="none",
                   help="the forecasts the agent was trained with (none for idm)")
    p.add_argument("--duration", type=int, default=None, help="episode length [s]")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    forecast = None if args.forecast == "none" else {"predictor": args.forecast, "seed": args.seed}
    config = {"duration": args.duration} if args.duration else None
    episodes = run(args.agent, args.episodes, args.seed, forecast, config)
    summary = summarise(episodes)
    print(f"{args.agent}: {args.episodes} episodes from seed {args.seed}")
    for name, (m, lo, hi) in summary.items():
        print(f"  {name:32s} {m:8.3f}  [{lo:.3f}, {hi:.3f}]")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"agent": args.agent, "seed": args.seed,
                                         "episodes": [asdict(e) for e in episodes],
                                         "summary": summary}, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
