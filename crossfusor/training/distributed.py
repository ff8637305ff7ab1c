"""Data-parallel training under ``torchrun``: the process group, which rank does what, and
the checks that keep the ranks in step.

    torchrun --standalone --nproc-per-node 2 train_predictor.py --data ... --out runs/cf.pt

torchrun starts one process per rank and sets ``RANK``, ``WORLD_SIZE`` and ``LOCAL_RANK``;
`init_from_env` joins them into a process group (gloo on CPU, NCCL on CUDA). Every rank
loads the same windows and draws the same shuffle each epoch, then trains on its own share
of each global batch (`train_loop` wraps the loss in `DistributedDataParallel`, which
averages the gradients). Rank 0 alone validates (the score is broadcast, so every rank keeps
the same best weights and stops at the same epoch), logs and writes files. Across machines,
torchrun's own rendezvous flags do the rest (``--nnodes``, ``--node-rank``,
``--rdzv-backend c10d --rdzv-endpoint HOST:PORT``); nothing here depends on the node count.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class World:
    """This process's place among the ranks (one rank, 0 of 1, when not distributed)."""

    rank: int = 0
    size: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        """Rank 0: the one that validates, logs and writes."""
        return self.rank == 0

    @property
    def active(self) -> bool:
        return self.size > 1


def current() -> World:
    """The world of the process group this process is in (a single rank outside one)."""
    if not (dist.is_available() and dist.is_initialized()):
        return World()
    return World(dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", 0)))


def launched() -> bool:
    """Whether torchrun (or another launcher) started this process as one of several ranks."""
    return int(os.environ.get("WORLD_SIZE", "1")) > 1


def init_from_env(device: torch.device) -> World:
    """Join the process group torchrun describes in the environment (gloo on CPU, NCCL on
    CUDA); a process started alone stays a single rank."""
    if not launched():
        return World()
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
    return current()


def shutdown() -> None:
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def on_main(fn: Callable[[], float]) -> float:
    """`fn()` on rank 0, its value given to every rank (other ranks do not run it)."""
    world = current()
    if not world.active:
        return float(fn())
    value = [float(fn()) if world.main else 0.0]
    dist.broadcast_object_list(value, src=0)
    return value[0]


def parameter_checksum(module: torch.nn.Module) -> float:
    """A sum over every parameter, weighted so that swapped or shifted entries show."""
    total = 0.0
    for k, p in enumerate(module.parameters()):
        flat = p.detach().double().flatten()
        total += float((flat * torch.arange(1, flat.numel() + 1, dtype=torch.float64,
                                            device=flat.device)).sum()) * (k + 1)
    return total


def check_in_step(module: torch.nn.Module) -> None:
    """Raise RuntimeError unless every rank holds the same parameters."""
    world = current()
    if not world.active:
        return
    sums: list[float | None] = [None] * world.size
    dist.all_gather_object(sums, parameter_checksum(module))
    if len(set(sums)) != 1:
        raise RuntimeError(f"the ranks' parameters differ after an epoch (checksums {sums})")
