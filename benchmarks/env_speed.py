"""Env steps per second with and without forecasts, the batched wrapper's per-env
forecast cost, and memory over a long run.

    python benchmarks/env_speed.py --seed 0 --steps 400
    python benchmarks/env_speed.py --seed 0 --memory-steps 20000 --predictor cv

Same seed and actions for every variant, one process. Prints markdown tables.
"""

from __future__ import annotations

import argparse
import resource
import time

import gymnasium as gym
import numpy as np
import torch

import envs


def actions(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.1, 0.6, size=(n, 1)).astype(np.float32)


def steps_per_s(env: gym.Env, acts: np.ndarray, seed: int) -> float:
    env.reset(seed=seed)
    t = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return len(acts) / (time.perf_counter() - t)


def batched_cost(n_envs: int, predictor: str, steps: int, seed: int, samples: int) -> float:
    """ms of forecasting per env per step in BatchedForecastVecEnv (DummyVecEnv, one process)."""
    from stable_baselines3.common.env_util import make_vec_env

    from envs.batched import BatchedForecastVecEnv

    venv = BatchedForecastVecEnv(make_vec_env(
        "CrossfusorHighway-v0", n_envs=n_envs, seed=seed,
        env_kwargs={"forecast": {"predictor": "defer", "num_samples": samples}}),
        predictor=predictor, num_samples=samples)
    plain = make_vec_env("CrossfusorHighway-v0", n_envs=n_envs, seed=seed,
                         env_kwargs={"forecast": {"predictor": "defer", "num_samples": samples}})
    acts = np.repeat(actions(steps, seed)[:, None], n_envs, 1)
    timings = []
    for v in (venv, plain):
        v.reset()
        t = time.perf_counter()
        for a in acts:
            v.step(a)
        timings.append(time.perf_counter() - t)
    return (timings[0] - timings[1]) * 1000 / (steps * n_envs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--sampler-steps", default="10,5,2", help="DDIM steps to time, comma-separated")
    p.add_argument("--predictor", default="crossfusor")
    p.add_argument("--refresh", default="1", help="refresh_every values to time, comma-separated")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--memory-steps", type=int, default=0, help="only the memory run, this long")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    acts = actions(args.steps, args.seed)
    if args.memory_steps:
        env = gym.make("CrossfusorHighway-v0", forecast={"predictor": args.predictor})
        rss = []
        acts = actions(args.memory_steps, args.seed)
        env.reset(seed=args.seed)
        for i, a in enumerate(acts):
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
            if i % 2000 == 0:
                rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        print(f"max RSS [MiB] every 2000 of {args.memory_steps} steps ({args.predictor}): "
              + ", ".join(f"{r:.0f}" for r in rss))
        return
    base = steps_per_s(envs.CrossfusorHighwayEnv(), acts, args.seed)
    print(f"{args.steps} steps, seed {args.seed}, {args.samples} samples, {args.threads} torch thread(s)\n")
    print("| env | steps/s | ratio to unwrapped |\n|---|---:|---:|")
    print(f"| CrossfusorHighwayEnv, no forecast | {base:.1f} | 1.00 |")
    variants = [("cv", None, 1)] + [(args.predictor, int(k), int(r)) for k in args.sampler_steps.split(",")
                                    for r in args.refresh.split(",")]
    for pred, k, r in variants:
        fc = {"predictor": pred, "num_samples": args.samples, "refresh_every": r}
        if k is not None:
            fc["sampler_steps"] = k
        sps = steps_per_s(gym.make("CrossfusorHighway-v0", forecast=fc), acts, args.seed)
        label = pred if k is None else f"{pred}, DDIM {k} steps, refresh every {r}"
        print(f"| forecast: {label} | {sps:.1f} | {sps / base:.2f} |")
    print("\n| sub-envs | forecast ms per env per step (batched) |\n|---:|---:|")
    for n in (1, 4, 8):
        print(f"| {n} | {batched_cost(n, args.predictor, max(args.steps // 4, 25), args.seed, args.samples):.2f} |")


if __name__ == "__main__":
    main()
