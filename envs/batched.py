"""`BatchedForecastVecEnv`: one batched predictor call per step for all sub-envs.

    >>> from stable_baselines3.common.env_util import make_vec_env
    >>> venv = make_vec_env("CrossfusorHighway-v0", n_envs=4,
    ...                     env_kwargs={"forecast": {"predictor": "defer"}})
    >>> venv = BatchedForecastVecEnv(venv, predictor="crossfusor")

Sub-envs run with ``forecast={"predictor": "defer"}``: they record their road
and put the ego's platoon window in ``info``, but run no model. This wrapper
stacks the windows, runs the predictor once, and writes each sub-env's forecast
rows into its observation (and into ``terminal_observation`` on episode ends),
so SubprocVecEnv workers never each load torch models.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from crossfusor.data.windows import History
from crossfusor.predictor import Predictor
from envs.forecast import DEFAULT_HORIZONS, Forecaster


class BatchedForecastVecEnv(VecEnvWrapper):
    """Fills ``obs["forecast"]`` of every sub-env from one batched predictor call.

    Args:
        venv: sub-envs made with ``forecast={"predictor": "defer", ...}`` and
            the same horizons as given here.
        predictor, horizons_s, num_samples, sampler_steps, device, threads, runtime: as for
            `ForecastObservation`.
    """

    def __init__(self, venv: VecEnv, predictor: str | Path | Predictor = "crossfusor",
                 horizons_s: tuple[float, ...] = DEFAULT_HORIZONS, num_samples: int = 8,
                 sampler_steps: int | None = 1, device: str = "cpu", threads: int | None = 1,
                 runtime: str = "torch") -> None:
        super().__init__(venv)
        self.forecaster = Forecaster(predictor, horizons_s, num_samples, sampler_steps,
                                     device=device, threads=threads, runtime=runtime)
        if self.observation_space["forecast"].shape != self.forecaster.space.shape:
            raise ValueError("sub-envs' forecast horizons differ from the wrapper's")

    def reset(self):
        obs = self.venv.reset()
        self._fill([(obs["forecast"], i, info) for i, info in enumerate(self.venv.reset_infos)])
        return obs

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        jobs = []
        for i, info in enumerate(infos):
            if dones[i] and "terminal_observation" in info:
                jobs.append((info["terminal_observation"]["forecast"][None], 0, info))
                jobs.append((obs["forecast"], i, self.venv.reset_infos[i]))
            else:
                jobs.append((obs["forecast"], i, info))
        self._fill(jobs)
        return obs, rewards, dones, infos

    def _fill(self, jobs: list[tuple[np.ndarray, int, dict[str, Any]]]) -> None:
        """jobs: (array to write into, row, info holding that observation's window)."""
        jobs = [j for j in jobs if "platoon_window" in j[2]]
        if not jobs:
            return
        x, v, gap = (np.stack([j[2]["platoon_window"][k] for j in jobs]) for k in range(3))
        seed = int(jobs[0][2]["forecast_seed"])
        samples = self.forecaster.predict(History(x, v, gap), seed)
        for (target, row, info), s in zip(jobs, samples):
            target[row] = self.forecaster.rows(s, info["forecast_facts"])
