"""Predictors by name, as the benchmark and the env wrapper ask for them."""

from __future__ import annotations

from collections.abc import Callable

from crossfusor.baselines import IDM, ConstantAcceleration, ConstantVelocity, KalmanCV, VanillaLSTM
from crossfusor.predictor import Predictor


def _lstm(checkpoint: str | None, device: str) -> Predictor:
    return VanillaLSTM.load(checkpoint, device) if checkpoint else VanillaLSTM(device=device)


FACTORIES: dict[str, Callable[[str | None, str], Predictor]] = {
    "cv": lambda ckpt, dev: ConstantVelocity(),
    "kf": lambda ckpt, dev: KalmanCV(),
    "ca": lambda ckpt, dev: ConstantAcceleration(),
    "idm": lambda ckpt, dev: IDM(),
    "lstm": _lstm,
}


def available() -> list[str]:
    return list(FACTORIES)


def make_predictor(name: str, checkpoint: str | None = None, device: str = "auto") -> Predictor:
    """A predictor by name; learned ones load `checkpoint` when given.

    Raises:
        ValueError: for an unknown name.
    """
    if name not in FACTORIES:
        raise ValueError(f"unknown model '{name}'; known: {', '.join(available())}")
    return FACTORIES[name](checkpoint, device)


def register(name: str, factory: Callable[[str | None, str], Predictor]) -> None:
    """Add a predictor factory (used by the Crossfusor model module)."""
    FACTORIES[name] = factory
