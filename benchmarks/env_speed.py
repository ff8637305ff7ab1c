"""Env steps per second with and without forecasts, the batched wrapper's per-env
forecast cost, and memory over a long run.

    python benchmarks/env_speed.py --seed 0 --steps 400
    python benchmarks/env_speed.py --seed 0 --steps 300 --sampler-steps 1 --refresh 1,3 --runtime torch,onnx
    python benchmarks/env_speed.py --seed 0 --memory-steps 20000 --predictor cv

Same seed and actions for every variant, one process. Prints markdown tables, and the
floor: the time of the network's own forward passes for one forecast (the encoders on one
window, the U-Net on its samples, DDIM-1) in each runtime.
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


def floor_ms(samples: int, runtime: str, repeat: int = 200) -> float:
    """ms of the shipped network's forward passes for one DDIM-1 forecast of `samples` samples."""
    import crossfusor

    model = crossfusor.load_pretrained("cpu").set_runtime(runtime)
    net = model.inference_net
    gen = torch.Generator().manual_seed(0)
    stu, lea, fol = torch.randn(1, 30, 2, generator=gen), torch.randn(1, 30, 3, generator=gen), \
        torch.randn(1, 30, 3, generator=gen)
    u, k = torch.randn(samples, 50, generator=gen), torch.full((samples,), model.config.steps, dtype=torch.long)

    def once() -> None:
        c, _ = net.encode(stu, lea, fol)
        net.denoise(u, k, c.repeat(samples, 1))
        net.prior_mean(c)

    with torch.inference_mode():
        once()
        t = time.perf_counter()
        for _ in range(repeat):
            once()
    return (time.perf_counter() - t) * 1000 / repeat


def batched_cost(n_envs: int, predictor: str, steps: int, seed: int, samples: int,
                 runtime: str = "torch") -> float:
    """ms of forecasting per env per step in BatchedForecastVecEnv (DummyVecEnv, one process),
    a forecast every step."""
    from stable_baselines3.common.env_util import make_vec_env

    from envs.batched import BatchedForecastVecEnv

    venv = BatchedForecastVecEnv(make_vec_env(
        "CrossfusorHighway-v0", n_envs=n_envs, seed=seed,
        env_kwargs={"forecast": {"predictor": "defer", "num_samples": samples}}),
        predictor=predictor, num_samples=samples, runtime=runtime, refresh_every=1)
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
    p.add_argument("--runtime", default="torch", help="forecast runtimes to time, comma-separated: torch, onnx")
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
    runtimes = args.runtime.split(",")
    variants = [("cv", None, 1, "torch")] + [(args.predictor, int(k), int(r), rt) for rt in runtimes
                                             for k in args.sampler_steps.split(",") for r in args.refresh.split(",")]
    for pred, k, r, rt in variants:
        fc = {"predictor": pred, "num_samples": args.samples, "refresh_every": r, "runtime": rt}
        if k is not None:
            fc["sampler_steps"] = k
        sps = steps_per_s(gym.make("CrossfusorHighway-v0", forecast=fc), acts, args.seed)
        label = pred if k is None else f"{pred}, DDIM {k} steps, refresh every {r}, {rt}"
        print(f"| forecast: {label} | {sps:.1f} | {sps / base:.2f} |")
    print(f"\n| runtime | network forward passes per forecast, DDIM-1, {args.samples} samples [ms] |\n|---|---:|")
    for rt in runtimes:
        print(f"| {rt} | {floor_ms(args.samples, rt):.2f} |")
    print("\n| sub-envs | runtime | forecast ms per env per step (batched) |\n|---:|---|---:|")
    for rt in runtimes:
        for n in (1, 4, 8):
            ms = batched_cost(n, args.predictor, max(args.steps // 4, 25), args.seed, args.samples, rt)
            print(f"| {n} | {rt} | {ms:.2f} |")


if __name__ == "__main__":
    main()
