"""``CrossfusorHighway-v0``: the ACC highway scenario with Crossfusor's forecasts."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envs.forecast import ForecastObservation
from envs.highway import CrossfusorHighwayEnv

ENV_ID = "CrossfusorHighway-v0"
POLICY_HZ = 10


def make_crossfusor_highway(config: dict | None = None, render_mode: str | None = None,
                            forecast: dict[str, Any] | None = None) -> gym.Env:
    """The scenario wrapped in `ForecastObservation`.

    Args:
        config: `CrossfusorHighwayEnv` config overrides (merged key by key).
        forecast: `ForecastObservation` keyword arguments (predictor, num_samples, ...).
    """
    env = CrossfusorHighwayEnv(config=config, render_mode=render_mode)
    return ForecastObservation(env, **(forecast or {}))


def register() -> None:
    if ENV_ID in gym.registry:
        return
    duration_s = CrossfusorHighwayEnv.default_config()["duration"]
    gym.register(id=ENV_ID, entry_point="envs.registration:make_crossfusor_highway",
                 max_episode_steps=duration_s * POLICY_HZ)
