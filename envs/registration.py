"""``CrossfusorHighway-v0``: the ACC highway scenario with Crossfusor's forecasts.

    >>> import gymnasium as gym, envs
    >>> env = gym.make("CrossfusorHighway-v0", forecast={"predictor": "cv"})   # the predictor
    >>> env = gym.make("CrossfusorHighway-v0", forecast=None)                  # no forecasts
    >>> env = gym.make("CrossfusorHighway-v0", config={"duration": 60})        # 60 s episodes

The episode ends at the config's ``duration`` [s] (the env truncates itself;
the registration sets no step limit of its own, so any duration holds).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envs.highway import CrossfusorHighwayEnv

ENV_ID = "CrossfusorHighway-v0"


class _Shipped:
    """The default of `make_crossfusor_highway`'s ``forecast``: the config's own, else the shipped Crossfusor."""

    def __repr__(self) -> str:
        return "SHIPPED"


SHIPPED: Any = _Shipped()


def make_crossfusor_highway(config: dict | None = None, render_mode: str | None = None,
                            forecast: dict[str, Any] | None = SHIPPED) -> gym.Env:
    """The scenario with forecasts built into its observation.

    The same `Forecaster` that `ForecastObservation` wraps around any highway-env
    env runs inside, so ``env.unwrapped`` already has the Dict observation and
    Gymnasium's and SB3's env checkers see the whole thing.

    Args:
        config: `CrossfusorHighwayEnv` config overrides (merged key by key);
            its ``forecast`` key is used when `forecast` is not given.
        forecast: `Forecaster` settings (predictor, num_samples, threads, ...),
            merged over those of ``config["forecast"]``; None for the plain ACC
            observation without forecasts. Default: ``config["forecast"]`` when
            given, else the shipped Crossfusor checkpoint.
    """
    config = dict(config or {})
    given = config.get("forecast", {})
    if forecast is not SHIPPED:
        given = None if forecast is None else {**(given or {}), **forecast}
    config["forecast"] = None if given is None else dict(given)
    return CrossfusorHighwayEnv(config=config, render_mode=render_mode)


def register() -> None:
    """Register ``CrossfusorHighway-v0`` (once). No ``max_episode_steps``: the env
    ends its episodes itself at its config's ``duration``."""
    if ENV_ID in gym.registry:
        return
    gym.register(id=ENV_ID, entry_point="envs.registration:make_crossfusor_highway")
