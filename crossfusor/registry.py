"""Predictors by name, as the benchmark and the env wrapper ask for them."""

from __future__ import annotations

from collections.abc import Callable

from crossfusor.baselines import (IDM, ConstantAcceleration, ConstantVelocity, KalmanCV, PlainGRU,
                                  VanillaLSTM)
from crossfusor.errors import CheckpointError
from crossfusor.predictor import Predictor


def _lstm(checkpoint: str | None, device: str) -> Predictor:
    return VanillaLSTM.load(checkpoint, device) if checkpoint else VanillaLSTM(device=device)


def _gru(checkpoint: str | None, device: str) -> Predictor:
    return PlainGRU.load(checkpoint, device) if checkpoint else PlainGRU(device=device)


def _crossfusor(checkpoint: str | None, device: str, which: str = "mixed") -> Predictor:
    """`checkpoint` if given, else the shipped forecaster `which` (see `crossfusor.model.SHIPPED`)."""
    from crossfusor.model import Crossfusor, load_pretrained

    return Crossfusor.load(checkpoint, device) if checkpoint else load_pretrained(device, which=which)


def _crossfusor_ngsim(checkpoint: str | None, device: str, which: str = "ngsim") -> Predictor:
    return _shipped_as(checkpoint, device, which, name=f"crossfusor-{which}")


def _shipped_as(checkpoint: str | None, device: str, which: str, name: str | None = None) -> Predictor:
    model = _crossfusor(checkpoint, device, which=which)
    model.name = name or which
    return model


FACTORIES: dict[str, Callable[[str | None, str], Predictor]] = {
    "cv": lambda ckpt, dev: ConstantVelocity(),
    "kf": lambda ckpt, dev: KalmanCV(),
    "ca": lambda ckpt, dev: ConstantAcceleration(),
    "idm": lambda ckpt, dev: IDM(),
    "lstm": _lstm,
    "gru": _gru,  # the plain GRU reference (crossfusor.baselines.gru)
    "crossfusor": _crossfusor,  # the shipped default: NGSIM + rollouts
    "crossfusor-ngsim": _crossfusor_ngsim,  # the shipped NGSIM-only forecaster
    "regressor-ngsim": lambda ckpt, dev: _shipped_as(ckpt, dev, "regressor-ngsim"),  # its regressor
}


def available() -> list[str]:
    return list(FACTORIES)


def make_predictor(name: str, checkpoint: str | None = None, device: str = "auto") -> Predictor:
    """A predictor by name; learned ones load `checkpoint` when given.

    Raises:
        ValueError: for an unknown name.
    """
    if checkpoint and (name not in FACTORIES or "+" in checkpoint):
        # any label for a checkpoint of a known kind (ablations, variants), or members joined
        # by "+" for an ensemble under any name, a shipped one included
        return load_any(checkpoint, device, label=name)
    if name not in FACTORIES:
        raise ValueError(f"unknown model '{name}'; known: {', '.join(available())} "
                         f"(or any name with --checkpoint NAME=PATH)")
    return FACTORIES[name](checkpoint, device)


def load_any(checkpoint: str, device: str = "auto", label: str | None = None) -> Predictor:
    """Load a Crossfusor, V-LSTM or plain-GRU checkpoint by the kind written in it; paths
    joined by "+" load an `Ensemble` of them."""
    from crossfusor.checkpoint import peek_kind
    from crossfusor.model import Crossfusor

    if "+" in checkpoint:
        from crossfusor.ensemble import Ensemble

        paths = checkpoint.split("+")
        return Ensemble.from_files([load_any(p, device) for p in paths], paths,
                                   name=label or "ensemble")

    kind = peek_kind(checkpoint)
    loaders = {"crossfusor": Crossfusor.load, VanillaLSTM.kind: VanillaLSTM.load,
               PlainGRU.kind: PlainGRU.load}
    if kind not in loaders:
        raise CheckpointError(f"{checkpoint}: a '{kind}' checkpoint; known kinds: {', '.join(loaders)}")
    model = loaders[kind](checkpoint, device)
    if label:
        model.name = label
    return model


def register(name: str, factory: Callable[[str | None, str], Predictor]) -> None:
    """Add a predictor factory (used by the Crossfusor model module)."""
    FACTORIES[name] = factory
