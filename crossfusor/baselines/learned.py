"""What the small learned baselines (V-LSTM, the plain GRU) share: a network from
standardised history features to a standardised 50-frame target, trained by
`crossfusor.training.train_loop` with early stopping on val RMSE at 5 s, saved
and loaded as a checkpoint of its own kind.

A subclass names its `kind` and config class and says what it reads
(`features`), what it predicts (`target`, and back to positions: `positions`)
and which network maps one to the other (`build_net`).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from crossfusor.checkpoint import load_checkpoint, load_state, save_checkpoint
from crossfusor.data.windows import History, PlatoonWindows
from crossfusor.evaluation.metrics import point_errors
from crossfusor.predictor import Predictor
from crossfusor.training import TrainConfig, TrainLog, resolve_device, seed_everything, train_loop


@dataclass(frozen=True)
class BaselineConfig:
    """The network size and training budget of a learned baseline (early stopping on val
    RMSE at 5 s after `patience` epochs without a gain)."""

    hidden: int = 64
    layers: int = 1
    epochs: int = 8
    batch_size: int = 128
    lr: float = 1e-3
    patience: int = 3

    def __post_init__(self) -> None:
        if self.hidden < 1 or self.layers < 1 or self.epochs < 1 or self.batch_size < 1:
            raise ValueError(f"{type(self).__name__} values must be positive: {self}")


class LearnedBaseline(Predictor):
    """A deterministic network baseline; `config` has epochs, batch_size, lr, patience."""

    needs_fit = True
    kind: ClassVar[str]
    config_class: ClassVar[type]

    def __init__(self, config: Any = None, device: str = "auto") -> None:
        self.config = config or self.config_class()
        self.device = resolve_device(device)
        self.net = self.build_net().to(self.device)
        self.stats: dict[str, list[float]] | None = None
        self.log: TrainLog | None = None

    @abstractmethod
    def build_net(self) -> nn.Module:
        """[B, 30, F] standardised features -> [B, 50] standardised target."""

    @staticmethod
    @abstractmethod
    def features(h: History) -> np.ndarray:
        """[N, 30, F] the raw input features."""

    @staticmethod
    @abstractmethod
    def target(windows: PlatoonWindows) -> np.ndarray:
        """[N, 50] what the network learns (before standardising)."""

    @staticmethod
    @abstractmethod
    def positions(y: np.ndarray, h: History) -> np.ndarray:
        """[N, 50] target values -> future positions (m)."""

    def _inputs(self, h: History) -> torch.Tensor:
        s = self.stats
        feats = (self.features(h) - np.array(s["in_mean"])) / np.array(s["in_std"])
        return torch.as_tensor(feats, dtype=torch.float32, device=self.device)

    def fit(self, train: PlatoonWindows, val: PlatoonWindows | None = None, seed: int = 0,
            progress: bool = True) -> LearnedBaseline:
        seed_everything(seed)
        self.net = self.build_net().to(self.device)
        h = train.history()
        feats = self.features(h)
        feats = feats.reshape(-1, feats.shape[-1])
        y = self.target(train)
        self.stats = {"in_mean": feats.mean(0).tolist(), "in_std": (feats.std(0) + 1e-6).tolist(),
                      "out_mean": y.mean(0).tolist(), "out_std": (y.std(0) + 1e-6).tolist()}
        out_mean = torch.tensor(self.stats["out_mean"], device=self.device)
        out_std = torch.tensor(self.stats["out_std"], device=self.device)
        x = self._inputs(h)
        y = (torch.as_tensor(y, dtype=torch.float32, device=self.device) - out_mean) / out_std
        val = val if val is not None and len(val) else train
        vh, vf = val.history(), val.future

        def loss_fn(batch, gen):
            return ((self.net(batch[0]) - batch[1]) ** 2).mean()

        def validate() -> float:
            return point_errors(self._predict(vh, 1, seed)[:, 0], vf)["rmse"][-1]

        c = self.config
        run = TrainConfig(epochs=c.epochs, batch_size=c.batch_size, lr=c.lr, patience=c.patience,
                          seed=seed)
        self.log = train_loop(self.net, loss_fn, (x, y), validate, run, progress=progress,
                              desc=self.name, verbose=progress)
        return self

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        if self.stats is None:
            raise RuntimeError(f"{type(self).__name__} must be fitted or loaded before predict")
        self.net.eval()
        out = []
        with torch.inference_mode():
            x = self._inputs(history)
            for i in tqdm(range(0, len(x), 4096), desc=f"{self.name} predict", leave=False,
                          disable=not self.show_progress, unit="batch"):
                out.append(self.net(x[i:i + 4096]).cpu().numpy())
        y = np.concatenate(out) * np.array(self.stats["out_std"]) + np.array(self.stats["out_mean"])
        return self.positions(y, history)[:, None, :]

    def save(self, path: str | Path, **extra) -> Path:
        return save_checkpoint(path, self.kind, asdict(self.config), self.net.state_dict(),
                               stats=self.stats, **extra)

    @classmethod
    def load(cls, path: str | Path, device: str = "auto") -> LearnedBaseline:
        payload = load_checkpoint(path, cls.kind)
        model = cls(cls.config_class(**payload["config"]), device=device)
        load_state(model.net, payload["state_dict"], path)
        model.net.to(model.device)
        model.stats = payload["stats"]
        return model
