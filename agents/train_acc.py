"""Train an ACC agent on ``CrossfusorHighway-v0`` with Stable-Baselines3.

    python -m agents.train_acc --algo sac --forecast crossfusor --timesteps 50000 --seed 0 --out runs/acc

``--forecast none`` trains on the plain ACC observation (MlpPolicy); ``cv`` and
``crossfusor`` add the forecast (MultiInputPolicy with `ForecastExtractor`).
With ``--n-envs`` > 1 the sub-envs run in subprocesses and one
`BatchedForecastVecEnv` call forecasts for all of them. An evaluation callback
keeps the best model (``OUT/best_model.zip``); TensorBoard logs go to OUT/tb
when tensorboard is installed.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import torch
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import SubprocVecEnv

import envs  # noqa: F401  (registers the env)
from agents.extractor import ForecastExtractor
from envs.batched import BatchedForecastVecEnv

ALGOS = {"sac": SAC, "ppo": PPO, "td3": TD3}


def make_env(forecast: str, n_envs: int, seed: int, config: dict | None = None):
    """A VecEnv of `n_envs` CrossfusorHighway envs with the chosen forecasts."""
    if forecast == "none":
        return make_vec_env(envs.CrossfusorHighwayEnv, n_envs=n_envs, seed=seed,
                            env_kwargs={"config": config})
    if n_envs == 1:
        return make_vec_env("CrossfusorHighway-v0", n_envs=1, seed=seed,
                            env_kwargs={"config": config, "forecast": {"predictor": forecast, "seed": seed}})
    venv = make_vec_env("CrossfusorHighway-v0", n_envs=n_envs, seed=seed, vec_env_cls=SubprocVecEnv,
                        env_kwargs={"config": config, "forecast": {"predictor": "defer", "seed": seed}})
    return BatchedForecastVecEnv(venv, predictor=forecast)


def build(algo: str, forecast: str, env, seed: int, tensorboard_log: str | None = None,
          **algo_kwargs):
    policy = "MlpPolicy" if forecast == "none" else "MultiInputPolicy"
    policy_kwargs = {} if forecast == "none" else {"features_extractor_class": ForecastExtractor}
    return ALGOS[algo](policy, env, seed=seed, policy_kwargs=policy_kwargs, verbose=0,
                       tensorboard_log=tensorboard_log, device="cpu", **algo_kwargs)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=sorted(ALGOS), default="sac")
    p.add_argument("--forecast", choices=("crossfusor", "cv", "none"), default="crossfusor")
    p.add_argument("--timesteps", type=int, default=50_000)
    p.add_argument("--n-envs", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-every", type=int, default=5_000, help="timesteps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    set_random_seed(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_env(args.forecast, args.n_envs, args.seed)
    eval_env = make_env(args.forecast, 1, args.seed + 10_000)
    tb = str(args.out / "tb") if importlib.util.find_spec("tensorboard") else None
    model = build(args.algo, args.forecast, env, args.seed, tensorboard_log=tb)
    callback = EvalCallback(eval_env, best_model_save_path=str(args.out),
                            log_path=str(args.out / "eval"),
                            eval_freq=max(args.eval_every // args.n_envs, 1),
                            n_eval_episodes=args.eval_episodes, deterministic=True)
    progress = importlib.util.find_spec("rich") is not None
    model.learn(total_timesteps=args.timesteps, callback=callback, progress_bar=progress)
    model.save(args.out / "final_model")
    print(f"saved {args.out / 'final_model.zip'} and the best evaluated model in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
