"""Checks of the env's settings: the config keys of ``CrossfusorHighway-v0`` and
the `Forecaster`'s (the config's ``forecast`` dict), each refused with an
`EnvConfigError` that names the key, the value and what is allowed (for an
unknown key, the nearest known one)."""

from __future__ import annotations

import difflib
import math
import numbers
from dataclasses import dataclass, fields
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from crossfusor.data.platoon import FRAME_DT, VIRTUAL_GAP
from crossfusor.diffusion.online import LEVEL, check_settings
from envs.errors import EnvConfigError

DEFAULT_HORIZONS = tuple(round(0.5 * i, 1) for i in range(1, 11))  # [s]
DEFAULT_VIRTUAL_GAP = VIRTUAL_GAP  # [m] where the virtual leader / follower drives when there is none
FORECAST_FRAMES = 50  # frames of 0.1 s in a forecast (5 s)


def check_keys(given: Iterable[str], known: Iterable[str], label: str) -> None:
    """Refuse a key of `given` that is not in `known`, naming the nearest known one.

    Args:
        given: the keys passed.
        known: the keys allowed.
        label: how the dict reads in the message, e.g. "config" or "config['forecast']".

    Raises:
        EnvConfigError: for the first unknown key.
    """
    known = sorted(known)
    for key in given:
        if key in known:
            continue
        near = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
        hint = f"did you mean '{near[0]}'?" if near else f"the known keys are {', '.join(known)}"
        raise EnvConfigError(f"{label}[{key!r}] is not a setting; {hint}")


def is_number(value: Any) -> bool:
    """A finite real number (a bool is not one)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def is_integer(value: Any) -> bool:
    """An integer (a bool is not one)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def valid_hard_start_mix(mix: Any) -> bool:
    """Whether `mix` is a ``hard_start_mix``: three weights >= 0 with a positive sum."""
    try:
        return len(mix) == 3 and all(is_number(m) for m in mix) and min(mix) >= 0 and sum(mix) > 0
    except TypeError:
        return False


def is_range(value: Any) -> bool:
    """A (lo, hi) pair of numbers with 0 <= lo <= hi."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        return False
    return is_number(lo) and is_number(hi) and 0 <= lo <= hi


#: (key, check, what is allowed) for the env config's values; keys not here are
#: highway-env's own or checked elsewhere (acc_reward by `ACCReward`, forecast
#: by `ForecastSettings`).
ENV_CHECKS: tuple[tuple[str, Callable[[Any], bool], str], ...] = (
    ("duration", lambda v: is_number(v) and v > 0, "a number of seconds > 0"),
    ("vehicles_count", lambda v: is_integer(v) and v >= 0, "an integer >= 0"),
    ("lanes_count", lambda v: is_integer(v) and v >= 1, "an integer >= 1"),
    ("vehicles_density", lambda v: is_number(v) and v > 0, "a number > 0"),
    ("action_smoothing", lambda v: is_number(v) and 0 <= v < 1, "in [0, 1)"),
    ("speed_cap", lambda v: v is None or (is_number(v) and v > 0), "None or > 0 m/s"),
    ("max_brake", lambda v: v is None or (is_number(v) and v > 0), "None or > 0 m/s^2"),
    ("brake_ramp", lambda v: is_number(v) and v >= 0, ">= 0 s"),
    # a negative rate would silently mean no braking events
    ("brake_rate", lambda v: is_number(v) and v >= 0, ">= 0 per vehicle per s"),
    ("brake_decel_speed", is_range, "(lo, hi) with 0 <= lo <= hi"),
    ("brake_duration", is_range, "(lo, hi) [s] with 0 <= lo <= hi"),
    ("ttc_features", lambda v: isinstance(v, bool), "True or False"),
    ("hard_start_rate", lambda v: is_number(v) and 0 <= v <= 1, "in [0, 1]"),
    ("hard_start_mix", valid_hard_start_mix, "three weights >= 0 (jam, open, close) with a positive sum"),
    ("hard_start_jam_speed", is_range, "(lo, hi) with 0 <= lo <= hi"),
    ("hard_start_headway", is_range, "(lo, hi) [s] with 0 <= lo <= hi"),
    ("hard_start_leader_speed", is_range, "(lo, hi) with 0 <= lo <= hi"),
    ("forecast", lambda v: v is None or isinstance(v, Mapping), "None (no forecasts) or a dict of Forecaster settings"),
)


def check_env_config(config: Mapping[str, Any], known: Iterable[str]) -> None:
    """Refuse an unknown key or a value outside what its key allows.

    Args:
        config: the env's whole config (defaults merged with the overrides).
        known: the keys the env has (its ``default_config()``).

    Raises:
        EnvConfigError: naming the key, the value and what is allowed.
    """
    check_keys(config, known, "config")
    for key, ok, allowed in ENV_CHECKS:
        if key in config and not ok(config[key]):
            raise EnvConfigError(f"config['{key}'] must be {allowed}, got {config[key]!r}")
    lane = config.get("initial_lane_id")
    if lane is not None and not (is_integer(lane) and 0 <= lane < config["lanes_count"]):
        raise EnvConfigError(f"config['initial_lane_id'] must be None or a lane 0-{config['lanes_count'] - 1} "
                             f"(lanes_count {config['lanes_count']}), got {lane!r}")
    if config.get("forecast") is not None:
        ForecastSettings.from_dict(config["forecast"])


@dataclass(frozen=True)
class ForecastSettings:
    """The `Forecaster`'s settings, checked when made (see `ForecastObservation`
    for each; ``threads`` in the `envs.forecast` module docstring).

    Raises:
        EnvConfigError: on a value outside what its setting allows.
    """

    predictor: Any = "crossfusor"
    horizons_s: tuple[float, ...] = DEFAULT_HORIZONS
    num_samples: int = 8
    sampler_steps: int | None = 1
    forecast_leader: bool = False
    virtual_gap: float = DEFAULT_VIRTUAL_GAP
    device: str = "cpu"
    seed: int | None = None
    refresh_every: int = 3
    threads: int | None = 1
    runtime: str = "torch"
    online_window: int | None = None
    online_min: int = 100

    def __post_init__(self) -> None:
        idx = self.horizon_index  # raises on bad horizons
        object.__setattr__(self, "horizons_s", tuple(float(h) for h in np.round((idx + 1) * FRAME_DT, 1)))
        for name, ok, allowed in (
                ("num_samples", is_integer(self.num_samples) and self.num_samples >= 1, "an integer >= 1"),
                ("sampler_steps", self.sampler_steps is None
                 or (is_integer(self.sampler_steps) and self.sampler_steps >= 1), "None or an integer >= 1"),
                ("virtual_gap", is_number(self.virtual_gap) and self.virtual_gap > 0, "> 0 m"),
                ("seed", self.seed is None or is_integer(self.seed), "None or an integer"),
                ("refresh_every", is_integer(self.refresh_every) and self.refresh_every >= 1, "an integer >= 1"),
                ("threads", self.threads is None or (is_integer(self.threads) and self.threads >= 1),
                 "None (torch's own setting) or an integer >= 1"),
                ("forecast_leader", isinstance(self.forecast_leader, bool), "True or False"),
                ("runtime", self.runtime in ("torch", "onnx"), "'torch' or 'onnx' (ONNX Runtime, CPU)"),
                ("online_window", self.online_window is None
                 or (is_integer(self.online_window) and self.online_window >= 1),
                 "None (no online band) or an integer >= 1 outcome"),
                ("online_min", is_integer(self.online_min) and self.online_min >= 1, "an integer >= 1")):
            if not ok:
                raise EnvConfigError(f"{name} must be {allowed}, got {getattr(self, name)!r}")
        if self.deferred and self.refresh_every != ForecastSettings.refresh_every:
            raise EnvConfigError("refresh_every is not read with predictor='defer' (batched): give it to "
                                 "BatchedForecastVecEnv")
        if self.deferred and self.forecast_leader:
            raise EnvConfigError("forecast_leader is not available with predictor='defer' (batched)")
        if self.online_window is not None:
            if self.deferred:
                raise EnvConfigError("online_window is not available with predictor='defer' (batched)")
            if self.num_samples < 2:
                raise EnvConfigError(f"online_window needs num_samples >= 2 (a band), got {self.num_samples}")
            check_settings(LEVEL, self.online_window, self.online_min, error=EnvConfigError,
                           names={"window": "online_window", "min_outcomes": "online_min"})

    @property
    def horizon_index(self) -> np.ndarray:
        """Frame indices of the horizons into the 50-frame forecast."""
        try:
            h = np.asarray(self.horizons_s, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            h = np.array([np.nan])
        idx = np.round(np.nan_to_num(h, nan=-1.0) / FRAME_DT).astype(int) - 1
        if (h.size == 0 or np.any(idx < 0) or np.any(idx >= FORECAST_FRAMES)
                or not np.allclose((idx + 1) * FRAME_DT, h)):
            raise EnvConfigError(f"horizons_s must be multiples of 0.1 s in (0, 5], got {self.horizons_s}")
        return idx

    @property
    def deferred(self) -> bool:
        """Whether the forecast is left to `BatchedForecastVecEnv` (predictor "defer")."""
        return isinstance(self.predictor, str) and self.predictor == "defer"

    @classmethod
    def from_dict(cls, settings: Mapping[str, Any]) -> ForecastSettings:
        """The settings of the env config's ``forecast`` dict.

        Raises:
            EnvConfigError: on an unknown key (naming the nearest known one) or a bad value.
        """
        check_keys(settings, [f.name for f in fields(cls)], "config['forecast']")
        try:
            return cls(**settings)
        except EnvConfigError as exc:
            raise EnvConfigError(f"config['forecast']: {exc}") from exc
