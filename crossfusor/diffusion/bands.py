"""A 90% band that holds on rough and smooth sources alike: a scale and a floor, per roughness bin.

The plain calibration (`crossfusor.diffusion.calibration`) widens every window's samples by
one factor per future frame. That cannot serve two kinds of window at once: on a smoothed
source with raw-level noise added, Crossfusor's own spread is about a quarter of what it is on
the raw US-101 rows (it reads a smooth road) while its errors are about as large, so a factor
wide enough there is far too wide on the raw rows (benchmarks/RESULTS.md, "Samplers and
calibration"). Errors on raw data have a part no spread foretells: the sensor's own noise.

`SpreadBand` gives each window a band half-width of

    scale[b, t] * w[i, t] + floor[b, t]   (metres)

where w[i, t] is half the width of the window's own central 90% band at frame t and b the
window's roughness bin (`roughness`: how much its study vehicle's observed positions jitter).
The samples are stretched about their mean to that width, so the point forecast (the mean) is
unchanged. Fitting (`fit_band`) is group-robust: per bin and frame, of every (scale, floor) that
gives each group of calibration windows (a source as recorded, the same with perturbed
histories) at least 90% coverage, the narrowest in geometric mean over the windows (the least
floor among those within 1% of it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crossfusor.data.platoon import FRAME_DT
from crossfusor.data.windows import FUT, History
from crossfusor.dictconfig import DictConfig
from crossfusor.errors import ConfigError

BAND = 0.9
#: A group with fewer windows in a bin does not constrain that bin's band (its 90% quantile
#: would be noise); its windows still count in the width.
MIN_GROUP = 50
#: Floors tried per frame, from 0 to the bin's 90% quantile of the effective error.
FLOOR_GRID = 101
#: Widths within this share of the narrowest count as equal; the least floor among them wins.
TIE = 0.01
#: Half-widths below this [m] count as this much; samples all alike get a band laid out anew.
EPS = 1e-6


def roughness(history: History) -> np.ndarray:
    """[N] mean absolute second difference of the study vehicle's observed positions [m/s^2].

    On the val windows: 1.25 on the raw US-101 rows (median), 0.28 in the smoothed I-80 pair
    files, about 2 with raw-level position noise on either."""
    return np.abs(np.diff(history.x[:, 1], 2, axis=-1)).mean(axis=-1) / FRAME_DT**2


@dataclass(frozen=True)
class SpreadBand(DictConfig):
    """Attributes:
        edges: roughness bin edges [m/s^2], ascending ([]: one bin).
        scale: [bins][50] factor on the window's own 90% half-width.
        floor_m: [bins][50] metres added to it.
        groups: what each bin's band was fitted to cover: {bin: [group names]} as a list.
    """

    edges: tuple[float, ...]
    scale: tuple[tuple[float, ...], ...]
    floor_m: tuple[tuple[float, ...], ...]
    groups: tuple[tuple[str, ...], ...] = ()

    def __post_init__(self) -> None:
        bins = len(self.edges) + 1
        if list(self.edges) != sorted(self.edges) or len(set(self.edges)) != len(self.edges):
            raise ConfigError(f"roughness edges must rise, got {list(self.edges)}", field="edges")
        for name in ("scale", "floor_m"):
            rows = getattr(self, name)
            if len(rows) != bins or any(len(r) != FUT for r in rows):
                raise ConfigError(f"{name} must be {bins} rows of {FUT} frames", field=name)
            if not np.all(np.isfinite(rows)) or np.min(rows) < 0:
                raise ConfigError(f"{name} must be finite and >= 0", field=name)

    @classmethod
    def from_dict(cls, d: dict) -> SpreadBand:
        d = dict(d)
        d["edges"] = tuple(float(x) for x in d.get("edges", ()))
        for key in ("scale", "floor_m"):
            d[key] = tuple(tuple(float(x) for x in row) for row in d.get(key, ()))
        d["groups"] = tuple(tuple(str(g) for g in row) for row in d.get("groups", ()))
        return super().from_dict(d)

    def bins_of(self, history: History) -> np.ndarray:
        return self._bins(roughness(history))

    def _bins(self, rough: np.ndarray) -> np.ndarray:
        return np.searchsorted(np.asarray(self.edges), rough, side="right")

    def stretch(self, samples: np.ndarray, rough: np.ndarray) -> np.ndarray:
        """[N, 50] the factor the band stretches samples [N, S, 50] of windows this rough by:
        its half-width over each window's own (as the fit counts it)."""
        own = own_half_width(samples)
        return self._target(own, self._bins(rough)) / np.maximum(own, EPS)

    def _target(self, own: np.ndarray, bins: np.ndarray) -> np.ndarray:
        w = np.maximum(own, EPS)  # as the fit counts it
        return np.asarray(self.scale)[bins] * w + np.asarray(self.floor_m)[bins]

    def apply(self, samples: np.ndarray, history: History) -> np.ndarray:
        """samples [N, S, 50] (m) -> the same stretched about their mean to the band."""
        mean = samples.mean(axis=1, keepdims=True)
        own = own_half_width(samples)
        target = self._target(own, self.bins_of(history))
        out = mean + (target / np.maximum(own, EPS))[:, None] * (samples - mean)
        flat = own < EPS  # samples all alike: no spread to stretch, so the
        if flat.any():  # band is laid out symmetrically about the mean
            z = _unit_spread(samples.shape[1])[None, :, None]
            out = np.where(flat[:, None], mean + target[:, None] * z, out)
        return out.astype(samples.dtype)


def _unit_spread(s: int) -> np.ndarray:
    """[s] evenly spaced normal quantiles whose central 90% half-width is 1."""
    from statistics import NormalDist

    z = np.array([NormalDist().inv_cdf((k + 0.5) / s) for k in range(s)])
    lo, hi = np.quantile(z, [(1 - BAND) / 2, (1 + BAND) / 2])
    return z / max((hi - lo) / 2, 1e-12)


def own_half_width(samples: np.ndarray) -> np.ndarray:
    """[N, 50] half the width of each window's own central 90% band of samples [N, S, 50]."""
    lo, hi = np.quantile(samples, [(1 - BAND) / 2, (1 + BAND) / 2], axis=1)
    return (hi - lo) / 2


def effective_error(samples: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a, w) [N, 50]: the truth is inside a band stretched to half-width h iff h >= a; w is
    the window's own half-width. With a skewed band a side's width counts, as the plain fit's."""
    mean = samples.mean(axis=1)
    lo, hi = np.quantile(samples, [(1 - BAND) / 2, (1 + BAND) / 2], axis=1)
    d = truth - mean
    side = np.maximum(np.where(d >= 0, hi - mean, mean - lo), EPS)
    w = np.maximum((hi - lo) / 2, EPS)
    return np.abs(d) / side * w, w


def fit_band(samples: np.ndarray, truth: np.ndarray, rough: np.ndarray, groups: np.ndarray,
             names: list[str], edges: tuple[float, ...] = ()) -> SpreadBand:
    """Fit a `SpreadBand` (the module's docstring).

    Args:
        samples: [N, S, 50] uncalibrated samples (m), S > 1; truth [N, 50].
        rough: [N] each window's `roughness`.
        groups: [N] group index of each window into `names`.

    Raises:
        ConfigError: if a bin holds no group of `MIN_GROUP` windows.
    """
    a, w = effective_error(samples, truth)
    b = np.searchsorted(np.asarray(edges), rough, side="right")
    scale, floor, used = [], [], []
    for k in range(len(edges) + 1):
        inside = b == k
        members = [g for g in range(len(names)) if np.sum(inside & (groups == g)) >= MIN_GROUP]
        if not members:
            lo = edges[k - 1] if k > 0 else 0.0
            hi = edges[k] if k < len(edges) else float("inf")
            raise ConfigError(f"roughness bin [{lo}, {hi}) m/s^2 holds {int(inside.sum())} calibration "
                              f"windows, no group of {MIN_GROUP}: choose other edges")
        s, f = _fit_bin(a[inside], w[inside], groups[inside], members)
        scale.append(tuple(float(x) for x in s))
        floor.append(tuple(float(x) for x in f))
        used.append(tuple(names[g] for g in members))
    return SpreadBand(tuple(float(e) for e in edges), tuple(scale), tuple(floor), tuple(used))


def _fit_bin(a: np.ndarray, w: np.ndarray, groups: np.ndarray, members: list[int]
             ) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the narrowest (scale, floor) covering `BAND` of each member group."""
    top = np.quantile(a, BAND, axis=0)  # [50]: a floor above this alone would cover 90%
    floors = np.linspace(0.0, 1.0, FLOOR_GRID)[:, None] * top[None]  # [F, 50]
    need = np.zeros_like(floors)
    for g in members:
        ag, wg = a[groups == g], w[groups == g]
        q = np.quantile((ag[None] - floors[:, None]) / wg[None], BAND, axis=1)  # [F, 50]
        need = np.maximum(need, q)
    need = np.maximum(need, 0.0)
    # the geometric mean half-width over the bin's windows: a band as wide in proportion on
    # every window counts alike, so a floor wins only where the spread fails to foretell
    width = np.exp(np.mean(np.log(need[:, None] * w[None] + floors[:, None] + 1e-9), axis=1))
    # the least floor within TIE of the narrowest: where the spread foretells the error as
    # well, it is left to do so
    best = np.argmax(width <= (1 + TIE) * width.min(axis=0)[None], axis=0)
    frames = np.arange(a.shape[1])
    return need[best, frames], floors[best, frames]

