"""A training loop shared by the learned predictors (V-LSTM, the GRU, Crossfusor, the
regressor), and `TrainConfig`, the settings of one training run.

The model's loss is passed in, as is the validation score, so this file knows
nothing of any one network: it shuffles, steps AdamW, validates each epoch,
keeps the best weights, logs a CSV of the curves and shows progress.
"""

from __future__ import annotations

import copy
import csv
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from crossfusor.dictconfig import DictConfig
from crossfusor.errors import ConfigError
from crossfusor.training import distributed


def resolve_device(device: str = "auto") -> torch.device:
    """'auto' takes CUDA when present, else the CPU."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def check_device(flag: str, value: str) -> None:
    """Refuse a device name torch does not know, or a CUDA device this machine lacks;
    'auto' always passes (`resolve_device`).

    Raises:
        ConfigError: naming `flag` (e.g. "--device") and the value.
    """
    if value == "auto":
        return
    try:
        device = torch.device(value)
    except (RuntimeError, TypeError, ValueError):
        raise ConfigError(f"{flag} must be auto, cpu, cuda or cuda:N, got {value!r}") from None
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"{flag} {value}: CUDA is not available on this machine")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise ConfigError(f"{flag} {value}: this machine has {torch.cuda.device_count()} CUDA device(s)")


def seed_everything(seed: int) -> None:
    np.random.seed(seed)
    torch.manual_seed(seed)


LR_SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True)
class TrainConfig(DictConfig):
    """The settings of one training run; a Crossfusor checkpoint keeps them (meta "train").

    Attributes:
        epochs: passes over the train windows (a resumed run counts its own).
        batch_size: windows per optimiser step.
        lr: AdamW's learning rate; weight_decay: its decoupled weight decay.
        patience: stop after this many epochs without a better val score (None: never).
        lr_schedule: "constant", or "cosine": the learning rate falls from `lr` to 0 along
            half a cosine over `epochs` (per optimiser step).
        seed: the shuffling, the noise draws and the validation subset.
        val_windows, val_samples: the seeded validation subset scored each epoch (RMSE at
            5 s) and the samples drawn per window there.
    """

    epochs: int = 10
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-2
    patience: int | None = 4
    lr_schedule: str = "constant"
    seed: int = 0
    val_windows: int = 1000
    val_samples: int = 4

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "val_windows", "val_samples"):
            _at_least(name, getattr(self, name), 1)
        if self.patience is not None:
            _at_least("patience", self.patience, 1)
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise ConfigError(f"lr must be a finite number > 0, got {self.lr}", field="lr")
        if not (isinstance(self.weight_decay, (int, float)) and self.weight_decay >= 0):
            raise ConfigError(f"weight_decay must be >= 0, got {self.weight_decay}", field="weight_decay")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ConfigError(f"lr_schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}",
                              field="lr_schedule")


def _at_least(name: str, value: Any, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ConfigError(f"{name} must be an integer >= {least}, got {value!r}", field=name)


@dataclass
class TrainLog:
    """Per-epoch curves and the best epoch."""

    rows: list[dict[str, float]] = field(default_factory=list)
    best_epoch: int = -1
    best_score: float = float("inf")

    def write_csv(self, path: str | Path) -> None:
        if not self.rows:
            return
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(self.rows[0]))
            w.writeheader()
            w.writerows(self.rows)


Loss = Callable[[tuple[torch.Tensor, ...], torch.Generator], torch.Tensor]


class _Loss(torch.nn.Module):
    """The loss as a module's forward, so that `DistributedDataParallel` can wrap it: the
    gradients of every parameter of `net` that the loss reaches are averaged over the ranks."""

    def __init__(self, net: torch.nn.Module, loss_fn: Loss) -> None:
        super().__init__()
        self.net, self.loss_fn = net, loss_fn

    def forward(self, batch: tuple[torch.Tensor, ...], gen: torch.Generator) -> torch.Tensor:
        return self.loss_fn(batch, gen)


class _Run:
    """One call of `train_loop`: the optimiser, the schedule and, under
    torchrun, this rank's share of each batch and the gradient averaging."""

    def __init__(self, module: torch.nn.Module, loss_fn: Loss, config: TrainConfig, n: int,
                 optimizer: torch.optim.Optimizer | None) -> None:
        self.module, self.config, self.world = module, config, distributed.current()
        if config.batch_size % self.world.size:
            raise ConfigError(f"batch_size {config.batch_size} is not a multiple of the {self.world.size} "
                              "ranks (each rank takes an equal share of a batch)", field="batch_size")
        self.local_batch = config.batch_size // self.world.size
        self.loss: torch.nn.Module = _Loss(module, loss_fn)
        if self.world.active:
            on_cuda = next(module.parameters()).is_cuda
            self.loss = torch.nn.parallel.DistributedDataParallel(
                self.loss, device_ids=[self.world.local_rank] if on_cuda else None,
                static_graph=True)  # the same parameters every step (the regressor leaves the U-Net out)
        self.opt = optimizer or torch.optim.AdamW(module.parameters(), lr=config.lr,
                                                  weight_decay=config.weight_decay)
        self.per_epoch = math.ceil(n // self.world.size / self.local_batch)
        self.base_lrs = [g.get("initial_lr", g["lr"]) for g in self.opt.param_groups]
        for g, base in zip(self.opt.param_groups, self.base_lrs):
            g["initial_lr"] = base

    def set_lr(self, epoch: int, step: int) -> None:
        if self.config.lr_schedule != "cosine":
            return
        frac = (epoch * self.per_epoch + step) / (self.config.epochs * self.per_epoch)
        for g, base in zip(self.opt.param_groups, self.base_lrs):
            g["lr"] = base * 0.5 * (1.0 + math.cos(math.pi * frac))

    def step(self, loss: torch.Tensor) -> None:
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.module.parameters(), 1.0)
        self.opt.step()

    def shard(self, perm: torch.Tensor) -> torch.Tensor:
        """This rank's windows of an epoch's shuffle: every `size`-th one from its rank on, so
        that each batch of `batch_size` windows is shared out evenly (a remainder of fewer
        windows than ranks is left out of the epoch)."""
        w = self.world
        return perm[: len(perm) // w.size * w.size][w.rank::w.size] if w.active else perm


def _epoch(run: _Run, data: tuple[torch.Tensor, ...], epoch: int,
           perm: torch.Tensor, gen: torch.Generator, bar_desc: str, progress: bool) -> tuple[float, int]:
    """One pass over this rank's share of `perm`; returns (summed loss, windows seen by
    this rank)."""
    run.module.train()
    total, count, t0 = 0.0, 0, time.perf_counter()
    bs, perm = run.local_batch, run.shard(perm)
    bar = tqdm(range(0, len(perm), bs), desc=bar_desc, disable=not progress, leave=False)
    for j, i in enumerate(bar):
        run.set_lr(epoch, j)
        batch = tuple(t[perm[i:i + bs]] for t in data)
        loss = run.loss(batch, gen)
        run.step(loss)
        total += float(loss.detach()) * len(batch[0])
        count += len(batch[0])
        bar.set_postfix(loss=f"{total / count:.4f}", samples_s=f"{count / (time.perf_counter() - t0):.0f}")
    return total, count


def train_loop(module: torch.nn.Module, loss_fn: Loss, data: tuple[torch.Tensor, ...],
               validate: Callable[[], float], config: TrainConfig, *, progress: bool = True,
               desc: str = "train", log_csv: str | Path | None = None,
               on_epoch: Callable[[int, TrainLog, bool], None] | None = None,
               optimizer: torch.optim.Optimizer | None = None, start_epoch: int = 0,
               log: TrainLog | None = None, verbose: bool = True) -> TrainLog:
    """Minimise `loss_fn` over mini-batches of `data`; keep the weights that score best.

    Args:
        module: the network; left holding the best weights on return.
        loss_fn: (batch tensors, generator) -> scalar loss.
        data: tensors sharing their first dimension, already on the device.
        validate: lower is better; called once per epoch in eval mode.
        config: epochs, batch size, learning rate and schedule, patience, seed.
        on_epoch: called (epoch, log, improved) after each epoch, e.g. to save.
        verbose: print one line per epoch (even without progress bars).
        optimizer, start_epoch, log: to resume a run.

    Under torchrun (`crossfusor.training.distributed`) every rank calls this with the same
    data: the shuffle is the same on every rank, each takes `batch_size / ranks` windows of
    every batch and draws its own noise (seed + rank), the gradients are averaged, and rank 0
    alone validates (its score reaches every rank), calls `on_epoch`, logs and writes the CSV.
    The samples/s in the log count every rank's windows; the loss is rank 0's.
    """
    world = distributed.current()
    gen = torch.Generator(device=data[0].device).manual_seed(config.seed + 7919 * world.rank)
    cpu_gen = torch.Generator().manual_seed(config.seed)
    n = data[0].shape[0]
    run, log = _Run(module, loss_fn, config, n, optimizer), log or TrainLog()
    progress, verbose = progress and world.main, verbose and world.main
    best_state = copy.deepcopy(module.state_dict())
    for epoch in range(start_epoch, config.epochs):
        perm = torch.randperm(n, generator=cpu_gen).to(data[0].device)
        t0 = time.perf_counter()
        total, count = _epoch(run, data, epoch, perm, gen, f"{desc} epoch {epoch + 1}/{config.epochs}",
                              progress)
        count *= world.size
        train_time = time.perf_counter() - t0
        distributed.check_in_step(module)
        module.eval()
        with torch.no_grad():
            score = distributed.on_main(validate)
        improved = score < log.best_score
        if improved:
            log.best_score, log.best_epoch = score, epoch
            best_state = copy.deepcopy(module.state_dict())
        log.rows.append({"epoch": epoch + 1, "train_loss": total * world.size / max(count, 1), "val_score": score,
                         "lr": run.opt.param_groups[0]["lr"],
                         "samples_per_s": count / max(train_time, 1e-9),
                         "epoch_s": time.perf_counter() - t0})
        if verbose:
            tqdm.write(f"{desc} epoch {epoch + 1}: loss {total * world.size / max(count, 1):.4f}  val {score:.4f}"
                       f"{'  (best)' if improved else ''}  {count / max(train_time, 1e-9):.0f} samples/s")
        if log_csv is not None and world.main:
            log.write_csv(log_csv)
        if on_epoch is not None and world.main:
            on_epoch(epoch, log, improved)
        if config.patience is not None and epoch - log.best_epoch >= config.patience:
            break
    module.load_state_dict(best_state)
    return log
