"""A training loop shared by the learned predictors (V-LSTM, Crossfusor, regressor).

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

import numpy as np
import torch
from tqdm.auto import tqdm


def resolve_device(device: str = "auto") -> torch.device:
    """'auto' takes CUDA when present, else the CPU."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def seed_everything(seed: int) -> None:
    np.random.seed(seed)
    torch.manual_seed(seed)


LR_SCHEDULES = ("constant", "cosine")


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


def train_loop(
    module: torch.nn.Module,
    loss_fn: Callable[[tuple[torch.Tensor, ...], torch.Generator], torch.Tensor],
    data: tuple[torch.Tensor, ...],
    validate: Callable[[], float],
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    weight_decay: float = 1e-2,
    seed: int = 0,
    patience: int | None = None,
    progress: bool = True,
    desc: str = "train",
    log_csv: str | Path | None = None,
    on_epoch: Callable[[int, TrainLog, bool], None] | None = None,
    optimizer: torch.optim.Optimizer | None = None,
    start_epoch: int = 0,
    log: TrainLog | None = None,
    verbose: bool = True,
    ema: float = 0.0,
    lr_schedule: str = "constant",
) -> TrainLog:
    """Minimise `loss_fn` over mini-batches of `data`; keep the weights that score best.

    Args:
        module: the network; left holding the best weights on return.
        loss_fn: (batch tensors, generator) -> scalar loss.
        data: tensors sharing their first dimension, already on the device.
        validate: lower is better; called once per epoch in eval mode.
        patience: stop after this many epochs without a better score.
        on_epoch: called (epoch, log, improved) after each epoch, e.g. to save.
        verbose: print one line per epoch (even without progress bars).
        optimizer, start_epoch, log: to resume a run.
        ema: when > 0, also keep an exponential moving average of the weights
            with this decay per optimiser step (torch's `AveragedModel`);
            validation, `on_epoch` (so a checkpoint saved there) and the
            returned module then use the averaged weights, the optimiser goes
            on with the raw ones.
        lr_schedule: "constant", or "cosine": the learning rate falls from `lr`
            to 0 along half a cosine over the run's `epochs` (per optimiser
            step, so a resumed run picks it up where it left off).
    """
    if not 0.0 <= ema < 1.0:
        raise ValueError(f"ema decay must be in [0, 1), got {ema}")
    if lr_schedule not in LR_SCHEDULES:
        raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}, got {lr_schedule!r}")
    gen = torch.Generator(device=data[0].device).manual_seed(seed)
    cpu_gen = torch.Generator().manual_seed(seed)
    opt = optimizer or torch.optim.AdamW(module.parameters(), lr=lr, weight_decay=weight_decay)
    log = log or TrainLog()
    averaged = (torch.optim.swa_utils.AveragedModel(
        module, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(ema), use_buffers=True)
        if ema > 0 else None)
    best_state = copy.deepcopy(module.state_dict())
    n = data[0].shape[0]
    per_epoch = math.ceil(n / batch_size)
    base_lrs = [g.get("initial_lr", g["lr"]) for g in opt.param_groups]
    for g, base in zip(opt.param_groups, base_lrs):
        g["initial_lr"] = base
    for epoch in range(start_epoch, epochs):
        module.train()
        perm = torch.randperm(n, generator=cpu_gen).to(data[0].device)
        total, count, t0 = 0.0, 0, time.perf_counter()
        bar = tqdm(range(0, n, batch_size), desc=f"{desc} epoch {epoch + 1}/{epochs}",
                   disable=not progress, leave=False)
        for j, i in enumerate(bar):
            if lr_schedule == "cosine":
                frac = (epoch * per_epoch + j) / (epochs * per_epoch)
                for g, base in zip(opt.param_groups, base_lrs):
                    g["lr"] = base * 0.5 * (1.0 + math.cos(math.pi * frac))
            batch = tuple(t[perm[i:i + batch_size]] for t in data)
            loss = loss_fn(batch, gen)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(module.parameters(), 1.0)
            opt.step()
            if averaged is not None:
                averaged.update_parameters(module)
            total += float(loss.detach()) * len(batch[0])
            count += len(batch[0])
            bar.set_postfix(loss=f"{total / count:.4f}",
                            samples_s=f"{count / (time.perf_counter() - t0):.0f}")
        train_time = time.perf_counter() - t0
        raw_state = None
        if averaged is not None:  # validate (and let on_epoch save) the averaged weights
            raw_state = copy.deepcopy(module.state_dict())
            module.load_state_dict(averaged.module.state_dict())
        module.eval()
        with torch.no_grad():
            score = float(validate())
        improved = score < log.best_score
        if improved:
            log.best_score, log.best_epoch = score, epoch
            best_state = copy.deepcopy(module.state_dict())
        log.rows.append({"epoch": epoch + 1, "train_loss": total / max(count, 1),
                         "val_score": score, "lr": opt.param_groups[0]["lr"],
                         "samples_per_s": count / max(train_time, 1e-9),
                         "epoch_s": time.perf_counter() - t0})
        if verbose:
            tqdm.write(f"{desc} epoch {epoch + 1}: loss {total / max(count, 1):.4f}  "
                       f"val {score:.4f}{'  (best)' if improved else ''}  "
                       f"{count / max(train_time, 1e-9):.0f} samples/s")
        if log_csv is not None:
            log.write_csv(log_csv)
        if on_epoch is not None:
            on_epoch(epoch, log, improved)
        if raw_state is not None:
            module.load_state_dict(raw_state)
        if patience is not None and epoch - log.best_epoch >= patience:
            break
    module.load_state_dict(best_state)
    return log
