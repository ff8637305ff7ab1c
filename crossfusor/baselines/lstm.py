"""V-LSTM: an encoder-decoder LSTM on the study vehicle's own history (position
and speed), no neighbours. Trained by `fit` (or ``train_predictor.py --model
lstm``), saved and loaded as a checkpoint.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from crossfusor.checkpoint import load_checkpoint, load_state, save_checkpoint
from crossfusor.metrics import point_errors
from crossfusor.predictor import Predictor
from crossfusor.training import TrainLog, resolve_device, seed_everything, train_loop
from crossfusor.windows import FUT, History, PlatoonWindows

STUDY = 1


@dataclass(frozen=True)
class LSTMConfig:
    hidden: int = 64
    layers: int = 1
    epochs: int = 8
    batch_size: int = 128
    lr: float = 1e-3
    patience: int = 3

    def __post_init__(self) -> None:
        if self.hidden < 1 or self.layers < 1 or self.epochs < 1 or self.batch_size < 1:
            raise ValueError(f"LSTMConfig values must be positive: {self}")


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


class VanillaLSTM(Predictor):
    name = "lstm"
    needs_fit = True

    def __init__(self, config: LSTMConfig | None = None, device: str = "auto") -> None:
        self.config = config or LSTMConfig()
        self.device = resolve_device(device)
        self.net = Seq2SeqLSTM(self.config.hidden, self.config.layers).to(self.device)
        self.stats: dict[str, list[float]] | None = None
        self.log: TrainLog | None = None

    def _inputs(self, h: History) -> torch.Tensor:
        s = self.stats
        feats = np.stack([h.x[:, STUDY], h.v[:, STUDY]], axis=-1)  # [N, 30, 2]
        feats = (feats - np.array(s["in_mean"])) / np.array(s["in_std"])
        return torch.as_tensor(feats, dtype=torch.float32, device=self.device)

    def fit(self, train: PlatoonWindows, val: PlatoonWindows | None = None, seed: int = 0,
            progress: bool = True) -> VanillaLSTM:
        seed_everything(seed)
        self.net = Seq2SeqLSTM(self.config.hidden, self.config.layers).to(self.device)
        h = train.history()
        feats = np.stack([h.x[:, STUDY], h.v[:, STUDY]], axis=-1).reshape(-1, 2)
        fut = train.future
        self.stats = {"in_mean": feats.mean(0).tolist(), "in_std": (feats.std(0) + 1e-6).tolist(),
                      "out_mean": fut.mean(0).tolist(), "out_std": (fut.std(0) + 1e-6).tolist()}
        out_mean = torch.tensor(self.stats["out_mean"], device=self.device)
        out_std = torch.tensor(self.stats["out_std"], device=self.device)
        x = self._inputs(h)
        y = (torch.as_tensor(fut, device=self.device) - out_mean) / out_std
        val = val if val is not None and len(val) else train
        vh, vf = val.history(), val.future

        def loss_fn(batch, gen):
            return ((self.net(batch[0]) - batch[1]) ** 2).mean()

        def validate() -> float:
            return point_errors(self._predict(vh, 1, seed)[:, 0], vf)["rmse"][-1]

        c = self.config
        self.log = train_loop(self.net, loss_fn, (x, y), validate, epochs=c.epochs,
                              batch_size=c.batch_size, lr=c.lr, seed=seed, patience=c.patience,
                              progress=progress, desc="lstm", verbose=progress)
        return self

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        if self.stats is None:
            raise RuntimeError("VanillaLSTM must be fitted or loaded before predict")
        self.net.eval()
        out = []
        with torch.inference_mode():
            x = self._inputs(history)
            for i in range(0, len(x), 4096):
                out.append(self.net(x[i:i + 4096]).cpu().numpy())
        y = np.concatenate(out) * np.array(self.stats["out_std"]) + np.array(self.stats["out_mean"])
        return y[:, None, :]

    def save(self, path: str | Path, **extra) -> Path:
        return save_checkpoint(path, "vlstm", asdict(self.config), self.net.state_dict(),
                               stats=self.stats, **extra)

    @classmethod
    def load(cls, path: str | Path, device: str = "auto") -> VanillaLSTM:
        payload = load_checkpoint(path, "vlstm")
        model = cls(LSTMConfig(**payload["config"]), device=device)
        load_state(model.net, payload["state_dict"], path)
        model.net.to(model.device)
        model.stats = payload["stats"]
        return model
