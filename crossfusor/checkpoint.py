"""Checkpoint files: tensors and plain data only, loaded with ``weights_only=True``.

A checkpoint from someone else must not be able to run code, so nothing in it
is an arbitrary pickled object: the state dict holds tensors, and everything
else (config, normalisation statistics, provenance, metrics) is plain
dicts/lists/strings/numbers.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import re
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
    except pickle.UnpicklingError as exc:  # torch's weights_only guard, or not a pickle at all
        raise CheckpointError(refusal(path, exc)) from None
    except Exception as exc:  # corrupt zip, truncated file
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


def file_sha256(path: str | Path) -> str:
    """sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def forecast_digest(path: str | Path) -> str:
    """sha256 of what a checkpoint's point forecasts depend on: its kind, config, weights,
    normalisation statistics and sample centre; not its spread calibration or provenance, so a
    copy that was only calibrated has the digest of the file it was copied from.

    Raises:
        CheckpointError: as `load_checkpoint`.
    """
    payload = load_checkpoint(path, kind=None)
    if not isinstance(payload.get("state_dict"), dict):
        raise CheckpointError(f"{path}: no weights (state_dict) in the checkpoint")
    h = hashlib.sha256(json.dumps({k: payload.get(k) for k in ("kind", "config", "stats", "centre")},
                                  sort_keys=True).encode())
    for name, tensor in sorted(payload["state_dict"].items()):
        h.update(f"{name}:{tensor.dtype}:{tuple(tensor.shape)}".encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def refusal(path: str | Path, exc: pickle.UnpicklingError) -> str:
    """The message for a file that ``torch.load(weights_only=True)`` would not read:
    what it holds and that it was refused, naming the object's type when torch
    does (torch's own advice, to load it without the guard, is the unsafe step)."""
    text = str(exc)
    if not text.startswith("Weights only load failed"):
        return f"{path}: not a readable checkpoint (UnpicklingError: {text.splitlines()[0][:200]})"
    found = re.search(r"Unsupported global: GLOBAL (\S+)", text)
    held = (f"it holds non-tensor objects (one is {found.group(1)})" if found
            else "it is not a file of tensors and plain data (it may hold non-tensor objects)")
    return (f"{path}: not a readable checkpoint: {held} and was refused (a checkpoint holds tensors "
            "and plain data only; loading other objects could run code)")


def load_state(module: torch.nn.Module, state: dict[str, torch.Tensor], path: str | Path) -> None:
    """load_state_dict with a CheckpointError naming the file on any mismatch."""
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit the model its config builds "
                              f"({str(exc).splitlines()[0][:300]})") from exc
