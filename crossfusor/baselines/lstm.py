"""V-LSTM: an encoder-decoder LSTM on the study vehicle's own history (position
and speed), no neighbours. Trained by `fit` (or ``train_predictor.py --model
lstm``), saved and loaded as a checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from crossfusor.baselines.learned import BaselineConfig, LearnedBaseline
from crossfusor.data.windows import FUT, History, PlatoonWindows

STUDY = 1


@dataclass(frozen=True)
class LSTMConfig(BaselineConfig):
    """V-LSTM's size and budget: one layer of 64, up to 8 epochs."""


class Seq2SeqLSTM(nn.Module):
    """[B, 30, 2] standardised (x, v) history -> [B, 50] standardised future positions."""

    def __init__(self, hidden: int, layers: int) -> None:
        super().__init__()
        self.encoder = nn.LSTM(2, hidden, layers, batch_first=True)
        self.decoder = nn.LSTM(1, hidden, layers, batch_first=True)
        self.head = nn.Linear(hidden, 1)
        self.register_buffer("steps", torch.linspace(0, 1, FUT).view(1, FUT, 1))

    def forward(self, hist: torch.Tensor) -> torch.Tensor:
        _, state = self.encoder(hist)
        out, _ = self.decoder(self.steps.expand(hist.shape[0], -1, -1), state)
        return self.head(out).squeeze(-1)


class VanillaLSTM(LearnedBaseline):
    name = "lstm"
    kind = "vlstm"
    config_class = LSTMConfig

    def build_net(self) -> nn.Module:
        return Seq2SeqLSTM(self.config.hidden, self.config.layers)

    @staticmethod
    def features(h: History) -> np.ndarray:
        return np.stack([h.x[:, STUDY], h.v[:, STUDY]], axis=-1)  # [N, 30, 2]

    @staticmethod
    def target(windows: PlatoonWindows) -> np.ndarray:
        return windows.future

    @staticmethod
    def positions(y: np.ndarray, h: History) -> np.ndarray:
        return y
