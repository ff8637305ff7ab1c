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
from envs.errors import EnvConfigError
from envs.forecast import DEFAULT_HORIZONS, Forecaster, stale_samples


class BatchedForecastVecEnv(VecEnvWrapper):
    """Fills ``obs["forecast"]`` of every sub-env from one batched predictor call.

    Args:
        venv: sub-envs made with ``forecast={"predictor": "defer", ...}`` and
            the same horizons as given here.
        predictor, horizons_s, num_samples, sampler_steps, device, threads, runtime: as for
            `ForecastObservation`.
        refresh_every: as for `ForecastObservation` (3 by default, as there): a sub-env's
            forecast is run every this many steps and re-based on its ego's positions in
            between, so that an agent trained here meets the forecasts a single env gives.

    One call draws every window's samples from one seed (the first window's), so a sampling
    predictor's samples differ from those of sub-envs forecasting alone; their distribution
    does not.
    """

    def __init__(self, venv: VecEnv, predictor: str | Path | Predictor = "crossfusor",
                 horizons_s: tuple[float, ...] = DEFAULT_HORIZONS, num_samples: int = 8,
                 sampler_steps: int | None = 1, device: str = "cpu", threads: int | None = 1,
                 runtime: str = "torch", refresh_every: int = 3) -> None:
        super().__init__(venv)
        self.forecaster = Forecaster(predictor, horizons_s, num_samples, sampler_steps,
                                     device=device, refresh_every=refresh_every, threads=threads, runtime=runtime)
        if self.observation_space["forecast"].shape != self.forecaster.space.shape:
            raise EnvConfigError("sub-envs' forecast horizons differ from the wrapper's")
        self._cache: list[dict[str, Any] | None] = [None] * self.num_envs  # each sub-env's last forecast

    def reset(self):
        obs = self.venv.reset()
        self._cache = [None] * self.num_envs
        self._fill([(obs["forecast"], i, info, None, i) for i, info in enumerate(self.venv.reset_infos)])
        return obs

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        jobs = []
        for i, info in enumerate(infos):
            if dones[i] and "terminal_observation" in info:
                jobs.append((info["terminal_observation"]["forecast"][None], 0, info, i, None))
                jobs.append((obs["forecast"], i, self.venv.reset_infos[i], None, i))  # a new episode
            else:
                jobs.append((obs["forecast"], i, info, i, i))
        self._fill(jobs)
        return obs, rewards, dones, infos

    def _fill(self, jobs: list[tuple[np.ndarray, int, dict[str, Any], int | None, int | None]]) -> None:
        """jobs: (array to write into, row, info holding that observation's window, the sub-env
        whose last forecast it may re-use (None: a new episode's first observation), the sub-env
        whose last forecast a fresh one becomes (None: an episode's terminal observation))."""
        fresh = []
        for target, row, info, read, write in jobs:
            if "platoon_window" not in info:  # the ego is off the road: nothing forecast
                if read is None and write is not None:  # a new episode starts with none kept
                    self._cache[write] = None
                continue
            facts = info["forecast_facts"]
            stale = None if read is None else stale_samples(self._cache[read], facts,
                                                                 self.forecaster.refresh_every)
            if stale is None:
                fresh.append((target, row, info, write))
            else:
                target[row] = self.forecaster.rows(stale, facts)
        if not fresh:
            return
        x, v, gap = (np.stack([j[2]["platoon_window"][k] for j in fresh]) for k in range(3))
        seed = int(fresh[0][2]["forecast_seed"])
        samples = self.forecaster.predict(History(x, v, gap), seed)
        for (target, row, info, write), s in zip(fresh, samples):
            facts = info["forecast_facts"]
            target[row] = self.forecaster.rows(s, facts)
            if write is not None:
                self._cache[write] = {"samples": s, "s": facts["s_now"], "time": facts["time"], "key": facts["key"]}
