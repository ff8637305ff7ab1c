"""The plain GRU: the bar a forecaster has to clear on raw data.

A two-layer GRU (64 units) reads six standardised history channels, the
positions and speeds of leader, study vehicle and follower, and regresses the
study's residual over constant velocity at each of the 50 future frames. No
spacing, no attention, no sampling: two epochs of it on raw windows generalise
to unseen raw recordings better than much larger models trained on smoothed
data did, so every benchmark table carries it (``--models gru``), fitted on the
same train windows as the models beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from crossfusor.baselines.learned import BaselineConfig, LearnedBaseline
from crossfusor.data.windows import FUT, HIST, History, PlatoonWindows, future_times


@dataclass(frozen=True)
class GRUConfig(BaselineConfig):
    """The plain GRU's size and budget: two layers of 64, two epochs."""

    layers: int = 2
    epochs: int = 2
    patience: int = 2


class GRURegressor(nn.Module):
    """[B, 30, 6] standardised history -> [B, 50] standardised residual over CV."""

    def __init__(self, hidden: int, layers: int) -> None:
        super().__init__()
        self.gru = nn.GRU(6, hidden, layers, batch_first=True)
        self.head = nn.Linear(hidden, FUT)

    def forward(self, hist: torch.Tensor) -> torch.Tensor:
        out, _ = self.gru(hist)
        return self.head(out[:, -1])


class PlainGRU(LearnedBaseline):
    name = "gru"
    kind = "gru"
    config_class = GRUConfig

    def build_net(self) -> nn.Module:
        return GRURegressor(self.config.hidden, self.config.layers)

    @staticmethod
    def features(h: History) -> np.ndarray:
        return np.concatenate([h.x, h.v], axis=1).transpose(0, 2, 1)  # [N, 30, 6]

    @staticmethod
    def _cv(h: History) -> np.ndarray:
        return h.v[:, 1, HIST - 1: HIST] * future_times()[None]  # [N, 50] (m)

    @classmethod
    def target(cls, windows: PlatoonWindows) -> np.ndarray:
        return windows.future - cls._cv(windows.history())

    @classmethod
    def positions(cls, y: np.ndarray, h: History) -> np.ndarray:
        return y + cls._cv(h)
