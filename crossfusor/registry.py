"""Predictors by name, as the benchmark and the env wrapper ask for them, and the one list
of the forecasters shipped with the package (`SHIPPED`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crossfusor.baselines import IDM, ConstantAcceleration, ConstantVelocity, KalmanCV, PlainGRU, VanillaLSTM
from crossfusor.errors import CheckpointError, ConfigError
from crossfusor.predictor import Predictor

PRETRAINED_DIR = Path(__file__).parent / "pretrained"


@dataclass(frozen=True)
class ShippedModel:
    """A forecaster shipped in `PRETRAINED_DIR`: its registry name, its checkpoint files (more
    than one: an `Ensemble`), whether the env can drive with it, and what it was trained on."""

    name: str
    files: tuple[str, ...]
    env: bool
    about: str

    @property
    def paths(self) -> tuple[Path, ...]:
        return tuple(PRETRAINED_DIR / f for f in self.files)


#: The shipped forecasters by `load_pretrained` key (RESULTS.md, "Predictor accuracy").
SHIPPED = {
    "mixed": ShippedModel("crossfusor", ("crossfusor-mixed.pt",), env=True, about=(
        "the default and the env's: NGSIM (both shared sources, with their leader-study runs) "
        "plus highway-env rollout platoons, none perturbed; the shipped agent drives with it. Ahead "
        "of crossfusor-ngsim on the env's traffic, behind it on raw recordings (RESULTS.md section 2)")),
    "ngsim": ShippedModel("crossfusor-ngsim", (
        "crossfusor-ngsim.pt", "crossfusor-ngsim-every-window.pt", "crossfusor-ngsim-noise-range.pt",
        "crossfusor-ngsim-draw2.pt", "crossfusor-ngsim-every-window-draw2.pt",
        "crossfusor-ngsim-noise-range-draw2.pt"),
        env=True, about=(
            "NGSIM alone, on the time-block split with causal speeds: the platoons' train part plus "
            "every leader-study run of both shared sources in the train block; an ensemble of six: "
            "two draws of the plain phase (seeds 0 and 1), each with three last phases of two epochs "
            "on histories perturbed as raw sources are (crossfusor.data.augment): half the windows "
            "at 0.12 m of noise, every window, and half the windows at a noise level drawn from "
            "0.04-0.16 m")),
    "regressor-ngsim": ShippedModel("regressor-ngsim", ("regressor-ngsim.pt",), env=False, about=(
        "the deterministic regressor of the same data and recipe as crossfusor-ngsim")),
}
#: Registry names of the shipped forecasters, and of those the env can drive with.
SHIPPED_NAMES = tuple(m.name for m in SHIPPED.values())
ENV_FORECASTERS = tuple(m.name for m in SHIPPED.values() if m.env)


def checkpoint_paths(name: str, checkpoint: str | None = None) -> list[Path]:
    """The files `make_predictor(name, checkpoint)` loads: `checkpoint`'s ("+" joins an ensemble's
    members), else a shipped forecaster's own; none for a model that has no file."""
    if checkpoint:
        return [Path(p) for p in checkpoint.split("+")]
    return [p for m in SHIPPED.values() if m.name == name for p in m.paths]


def load_pretrained(device: str = "auto", which: str = "mixed", **kwargs: Any) -> Predictor:
    """A forecaster shipped with the package, by its `SHIPPED` key: ``"mixed"`` (default, the
    env's), ``"ngsim"`` (for raw recordings: trained on perturbed histories) or
    ``"regressor-ngsim"``. Keyword arguments go to every member's `Crossfusor.load`.

    Raises:
        ConfigError: an unknown key; CheckpointError: a file missing from this install.
    """
    from crossfusor.diffusion.model import Crossfusor

    if which not in SHIPPED:
        raise ConfigError(f"which must be one of {sorted(SHIPPED)}, got {which!r}", field="which")
    shipped = SHIPPED[which]
    for path in shipped.paths:
        if not path.is_file():
            raise CheckpointError(f"{path}: the shipped checkpoint is missing from this install")
    members = [Crossfusor.load(path, device=device, **kwargs) for path in shipped.paths]
    if len(members) == 1:
        model = members[0]
    else:
        from crossfusor.diffusion.ensemble import Ensemble

        model = Ensemble.from_files(members, [str(p) for p in shipped.paths], name=shipped.name)
    model.name = shipped.name
    return model


def _lstm(checkpoint: str | None, device: str) -> Predictor:
    return VanillaLSTM.load(checkpoint, device) if checkpoint else VanillaLSTM(device=device)


def _gru(checkpoint: str | None, device: str) -> Predictor:
    return PlainGRU.load(checkpoint, device) if checkpoint else PlainGRU(device=device)


def _shipped(which: str) -> Callable[[str | None, str], Predictor]:
    """The factory of a shipped forecaster: `checkpoint` instead of its files when given."""
    name = SHIPPED[which].name

    def make(checkpoint: str | None, device: str) -> Predictor:
        if not checkpoint:
            return load_pretrained(device, which=which)
        from crossfusor.diffusion.model import Crossfusor

        model = Crossfusor.load(checkpoint, device)
        model.name = name
        return model

    return make


FACTORIES: dict[str, Callable[[str | None, str], Predictor]] = {
    "cv": lambda ckpt, dev: ConstantVelocity(),
    "kf": lambda ckpt, dev: KalmanCV(),
    "ca": lambda ckpt, dev: ConstantAcceleration(),
    "idm": lambda ckpt, dev: IDM(),
    "lstm": _lstm,
    "gru": _gru,  # the plain GRU reference (crossfusor.baselines.gru)
    **{m.name: _shipped(which) for which, m in SHIPPED.items()},
}


def available() -> list[str]:
    return list(FACTORIES)


def make_predictor(name: str, checkpoint: str | None = None, device: str = "auto") -> Predictor:
    """A predictor by name; learned ones load `checkpoint` when given.

    Raises:
        ConfigError: for an unknown name (a ValueError), naming the known ones.
    """
    if checkpoint and (name not in FACTORIES or "+" in checkpoint):
        # any label for a checkpoint of a known kind (ablations, variants), or members joined
        # by "+" for an ensemble under any name, a shipped one included
        return load_any(checkpoint, device, label=name)
    if name not in FACTORIES:
        raise ConfigError(f"unknown model '{name}'; known: {', '.join(available())}", field="predictor")
    return FACTORIES[name](checkpoint, device)


def load_any(checkpoint: str, device: str = "auto", label: str | None = None) -> Predictor:
    """Load a Crossfusor, V-LSTM or plain-GRU checkpoint by the kind written in it; paths
    joined by "+" load an `Ensemble` of them."""
    from crossfusor.checkpoint import peek_kind
    from crossfusor.diffusion.model import Crossfusor

    if "+" in checkpoint:
        from crossfusor.diffusion.ensemble import Ensemble

        paths = [str(p) for p in checkpoint_paths(label or "ensemble", checkpoint)]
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
