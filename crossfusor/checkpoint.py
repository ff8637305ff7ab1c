"""Checkpoint files: tensors and plain data only, loaded with ``weights_only=True``.

A checkpoint from someone else must not be able to run code, so nothing in it
is an arbitrary pickled object: the state dict holds tensors, and everything
else (config, normalisation statistics, provenance, metrics) is plain
dicts/lists/strings/numbers.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from crossfusor.errors import CheckpointError

CHECKPOINT_FORMAT = "crossfusor-checkpoint"
CHECKPOINT_VERSION = 1


def save_checkpoint(path: str | Path, kind: str, config: dict[str, Any],
                    state_dict: dict[str, torch.Tensor], **extra: Any) -> Path:
    """Write a checkpoint; `extra` values must be plain data (checked by a JSON round trip)."""
    path = Path(path)
    try:
        json.dumps({"config": config, **extra})
    except TypeError as exc:
        raise TypeError(f"checkpoint metadata must be plain data: {exc}") from exc
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "kind": kind,
        "config": config, "state_dict": {k: v.detach().cpu() for k, v in state_dict.items()},
        **extra,
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def peek_kind(path: str | Path) -> str:
    """The kind written in a checkpoint (CheckpointError if unreadable)."""
    return str(load_checkpoint(path, kind=None)["kind"])


def load_checkpoint(path: str | Path, kind: str | None) -> dict[str, Any]:
    """Read a checkpoint of `kind`.

    Raises:
        CheckpointError: if the file is missing, corrupt, not a checkpoint,
            of another kind or version.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupt zip, truncated file, or a pickled object
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0][:200]})") from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a {CHECKPOINT_FORMAT} file")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path}: checkpoint version {payload.get('version')}; "
                              f"this build reads {CHECKPOINT_VERSION}")
    if kind is not None and payload.get("kind") != kind:
        raise CheckpointError(f"{path}: a '{payload.get('kind')}' checkpoint, expected '{kind}'")
    return payload


def load_state(module: torch.nn.Module, state: dict[str, torch.Tensor], path: str | Path) -> None:
    """load_state_dict with a CheckpointError naming the file on any mismatch."""
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit the model its config builds "
                              f"({str(exc).splitlines()[0][:300]})") from exc
