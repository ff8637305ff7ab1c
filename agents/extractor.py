"""Features extractor for ``CrossfusorHighway-v0``'s Dict observation.

    >>> policy_kwargs = {"features_extractor_class": ForecastExtractor,
    ...                  "features_extractor_kwargs": {"hidden": 64}}
    >>> SAC("MultiInputPolicy", env, policy_kwargs=policy_kwargs)

Two branches: one for the base observation (the ACC state), one for the
forecast. The forecast's values (metres, m/s) are first mapped from their Box
bounds onto [-1, 1], so neither branch dwarfs the other.
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


class ForecastExtractor(BaseFeaturesExtractor):
    """{"base": Box(B), "forecast": Box(F)} -> [hidden (base) + hidden (forecast)] features."""

    def __init__(self, observation_space: spaces.Dict, hidden: int = 64) -> None:
        if not isinstance(observation_space, spaces.Dict) or set(observation_space.spaces) != {"base", "forecast"}:
            raise ValueError(f"ForecastExtractor needs Dict(base, forecast), got {observation_space}")
        super().__init__(observation_space, features_dim=2 * hidden)
        base, fc = observation_space["base"], observation_space["forecast"]
        self.base = nn.Sequential(nn.Linear(base.shape[0], hidden), nn.Tanh())
        self.forecast = nn.Sequential(nn.Linear(fc.shape[0], hidden), nn.Tanh(),
                                      nn.Linear(hidden, hidden), nn.Tanh())
        self.register_buffer("fc_low", torch.as_tensor(fc.low, dtype=torch.float32))
        self.register_buffer("fc_span", torch.as_tensor(fc.high - fc.low, dtype=torch.float32))

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        fc = 2 * (obs["forecast"] - self.fc_low) / self.fc_span - 1
        return torch.cat([self.base(obs["base"]), self.forecast(fc)], dim=1)


class StateExtractor(BaseFeaturesExtractor):
    """The no-forecast agent's extractor: `ForecastExtractor`'s base branch alone
    (Linear + Tanh on the ACC state), so an agent with and one without forecasts
    differ only in the forecast branch. (SB3's default for a Box, a plain
    flatten into the ReLU nets, is a different network.)"""

    def __init__(self, observation_space: spaces.Box, hidden: int = 64) -> None:
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(f"StateExtractor needs a flat Box, got {observation_space}")
        super().__init__(observation_space, features_dim=hidden)
        self.base = nn.Sequential(nn.Linear(observation_space.shape[0], hidden), nn.Tanh())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.base(obs)
