"""``CrossfusorHighway-v0``: the ACC highway scenario with Crossfusor's forecasts."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envs.highway import CrossfusorHighwayEnv

ENV_ID = "CrossfusorHighway-v0"
POLICY_HZ = 10


def make_crossfusor_highway(config: dict | None = None, render_mode: str | None = None,
                            forecast: dict[str, Any] | None = None) -> gym.Env:
    """The scenario with forecasts built into its observation.

    The same `Forecaster` that `ForecastObservation` wraps around any highway-env
    env runs inside, so ``env.unwrapped`` already has the Dict observation and
    Gymnasium's and SB3's env checkers see the whole thing.

    Args:
        config: `CrossfusorHighwayEnv` config overrides (merged key by key).
        forecast: `Forecaster` keyword arguments (predictor, num_samples, ...);
            default: the shipped Crossfusor checkpoint.
    """
    return CrossfusorHighwayEnv(config={**(config or {}), "forecast": dict(forecast or {})},
                                render_mode=render_mode)


def register() -> None:
    if ENV_ID in gym.registry:
        return
    duration_s = CrossfusorHighwayEnv.default_config()["duration"]
    gym.register(id=ENV_ID, entry_point="envs.registration:make_crossfusor_highway",
                 max_episode_steps=duration_s * POLICY_HZ)
