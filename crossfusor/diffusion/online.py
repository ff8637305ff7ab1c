"""Forecasts that recalibrate themselves as the truth comes in, from a sliding window of the
latest outcomes: a 90% band (conformal prediction) and a lean toward a physics model (a
combination of forecasts).

A band fitted offline holds where the errors look like those of its calibration windows and
nowhere else: the shipped ensemble's covers 80-85% of the later US-101 test block at 3-5 s and
95-97% of a recording period its members never saw (benchmarks/RESULTS.md, "Samplers and
calibration"). In use, a forecast's truth at future frame t is known t + 1 frames after it was
made. `OnlineBand` keeps, per future frame, the latest `window` of those outcomes as the
stretch each would have needed (`needed_stretch`: the least factor by which the forecast's own
central band, stretched about the samples' mean, holds the truth) and stretches new forecasts
by the conformal quantile of them, the ceil((n + 1) * level)-th smallest of the n kept. Where
the kept outcomes and the new one are exchangeable, that covers `level`; a sliding window lets
it follow a source that drifts (Barber, Candès, Ramdas and Tibshirani, "Conformal prediction
beyond exchangeability", Annals of Statistics 51, 2023, with equal weights on the latest
outcomes). Until `min_outcomes` outcomes of a frame are in, that frame keeps the offline band
(factor 1). The point forecast, the samples' mean, never moves.

    >>> band = OnlineBand()                              # 90%, the latest 1000 outcomes a frame
    >>> samples = model.predict(history, num_samples=21)  # [N, 21, 50] (m)
    >>> shown = band.apply(samples)                      # the band to act on; the mean as it was
    >>> band.observe(samples, truth)  # later: [N, 50] what came true, NaN where not yet known

A model trained on one source leans on what it learned there; on another its point forecast
can fall behind a physics model fitted on the same data (a model trained on the I-80 pairs
alone trails IDM on the raw US-101 rows at 4-5 s). `OnlineBlend` moves the forecast toward such
an anchor, per future frame by the least-squares weight in [0, 1] of its latest outcomes,
`cold_weight` (0 by default) until `min_outcomes` are in: where the model is right it stays as
it was, where the anchor is it follows the anchor.

    >>> blend = OnlineBlend()
    >>> anchor = idm.predict(history)[:, 0]           # [N, 50] (m), IDM fitted on the same data
    >>> blended = blend.apply(samples, anchor)        # every sample moved alike
    >>> shown = band.apply(blended)                   # a band about the blended mean
    >>> blend.observe(samples, anchor, truth)         # later, and band.observe(blended, truth)

Feed `observe` each frame's truth once (outcomes already taken in count again otherwise).
`replay_coverage` and `replay_blend` score them on recorded windows as they would have run: per
recording, in the order of the windows' last observed frames, each forecast using only the
outcomes known at its frame (the benchmark's ``--online-window`` and ``--online-blend``).
"""

from __future__ import annotations

import math

import numpy as np

from crossfusor.data.platoon import FRAME_DT
from crossfusor.data.windows import FUT
from crossfusor.errors import ConfigError

LEVEL = 0.9
#: Offsets from the samples' mean below this [m] count as none (a band of no width).
EPS = 1e-6
#: The defaults of `OnlineBand` and of the benchmark's online band (chosen on val, RESULTS.md).
WINDOW = 1000
MIN_OUTCOMES = 100
#: Times closer than this [s] are the same moment (a track's clock sums its steps in floats).
TIME_EPS = 1e-6


def _central(samples: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, lo, hi), each [N, 50]: the samples' mean and central `level` band."""
    if samples.ndim != 3 or samples.shape[2] != FUT or samples.shape[1] < 2:
        raise ValueError(f"samples must be [N, S >= 2, {FUT}], got {samples.shape}")
    if not np.isfinite(samples).all():
        bad = int(np.argwhere(~np.isfinite(samples))[0][0])
        raise ValueError(f"samples hold non-finite values (first in window {bad})")
    lo, hi = np.quantile(samples, [(1 - level) / 2, (1 + level) / 2], axis=1)
    return samples.mean(axis=1), lo, hi


def needed_stretch(samples: np.ndarray, truth: np.ndarray, level: float = LEVEL) -> np.ndarray:
    """[N, 50] the least factor by which each window's central band, stretched about the
    samples' mean, holds the truth (exact where the mean lies inside the band; inf where the
    band has no width on the truth's side). NaN in `truth` (a frame not yet known) stays NaN."""
    mean, lo, hi = _central(samples, level)
    if truth.shape != mean.shape:
        raise ValueError(f"truth must be {mean.shape}, got {truth.shape}")
    return _need(mean, lo, hi, truth)


def _need(mean: np.ndarray, lo: np.ndarray, hi: np.ndarray, truth: np.ndarray) -> np.ndarray:
    d = truth - mean
    side = np.where(d >= 0, hi - mean, mean - lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(side > EPS, np.abs(d) / np.where(side > EPS, side, 1.0),
                        np.where(np.abs(d) <= EPS, 0.0, np.inf))
    return np.where(np.isnan(truth), np.nan, need)


def _scaled(factor: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """factor * offset, 0 where the offset is under `EPS` (an infinite factor stretches no sample
    that sits on the mean)."""
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(offset) <= EPS, 0.0, factor * offset)


def stretch(samples: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """samples [N, S, 50] stretched about their mean by `factor` ([50] or [N, 50])."""
    factor = np.asarray(factor, dtype=np.float64)
    mean = samples.mean(axis=1, keepdims=True)
    f = factor[None, None, :] if factor.ndim == 1 else factor[:, None, :]
    return (mean + _scaled(f, samples - mean)).astype(samples.dtype)


def inside(samples: np.ndarray, truth: np.ndarray, factor: np.ndarray, level: float = LEVEL) -> np.ndarray:
    """[N, 50] whether the truth lies in each window's central band stretched by `factor`
    ([50] or [N, 50]), as `stretch` would give it (a stretch keeps the samples' order)."""
    return _held(*_central(samples, level), truth, factor)


def _held(mean: np.ndarray, lo: np.ndarray, hi: np.ndarray, truth: np.ndarray, factor: np.ndarray) -> np.ndarray:
    return (truth >= mean + _scaled(factor, lo - mean)) & (truth <= mean + _scaled(factor, hi - mean))


def conformal_rank(n: int, level: float) -> int:
    """The rank, from 1, of the conformal quantile of n outcomes: ceil((n + 1) * level), with
    no float rounding past a whole number (0.9 * 110 is 99.00000000000001)."""
    return math.ceil((n + 1) * level - 1e-9)


def least_outcomes(level: float) -> int:
    """The fewest outcomes whose conformal quantile at `level` exists (9 for 0.9)."""
    return math.ceil(level / (1 - level) - 1e-9)


def check_settings(level: float, window: int, min_outcomes: int, names: dict[str, str] | None = None,
                   error: type[ConfigError] = ConfigError) -> None:
    """Raises `error` (a ConfigError) naming the setting out of range.

    `names` renames the settings in the message and the error's field, as a caller's own flags or
    keys are spelled (e.g. {"window": "--window"}).
    """
    name = {"level": "level", "window": "window", "min_outcomes": "min_outcomes", **(names or {})}
    if not 0 < level < 1:
        raise error(f"{name['level']} must be in (0, 1), got {level}", field=name["level"])
    if window < 1:
        raise error(f"{name['window']} must be >= 1 outcome, got {window}", field=name["window"])
    if not 1 <= min_outcomes <= window:
        raise error(f"{name['min_outcomes']} must be from 1 to {name['window']} ({window}), got "
                    f"{min_outcomes}", field=name["min_outcomes"])
    if conformal_rank(min_outcomes, level) > min_outcomes:
        raise error(f"{name['min_outcomes']} {min_outcomes} is too few for a {level:g} band: its "
                    f"conformal quantile needs at least {least_outcomes(level)}", field=name["min_outcomes"])


def _ring_slots(known: np.ndarray, count: np.ndarray, window: int) -> tuple[np.ndarray, ...]:
    """Where new outcomes go in rings of the latest `window` per future frame, `count` [50]
    taken in before: (rows, frames, slots) of the outcomes kept, in the order they came (more than
    a window at once: the latest), and `total` [50] the new outcomes per frame (`known` [N, 50])."""
    order = np.cumsum(known, axis=0) - 1  # each outcome's place among its frame's new ones
    total = known.sum(axis=0)
    rows, frames = np.nonzero(known & (order >= total - window))
    return rows, frames, (count[frames] + order[rows, frames]) % window, total


class OnlineBand:
    """The band of a sampling forecaster, recalibrated on its latest outcomes (module docstring).

    Args:
        level: the band's coverage (0.9: the central 90% of the samples).
        window: outcomes kept per future frame, the latest.
        min_outcomes: a frame keeps the offline band (factor 1) until this many are in.

    Raises:
        ConfigError: on a setting out of range.
    """

    def __init__(self, level: float = LEVEL, window: int = WINDOW, min_outcomes: int = MIN_OUTCOMES) -> None:
        check_settings(level, window, min_outcomes)
        self.level, self.window, self.min_outcomes = level, window, min_outcomes
        self._kept = np.full((FUT, window), np.inf)  # per future frame, a ring of the latest
        self._count = np.zeros(FUT, np.int64)  # outcomes taken in so far, per future frame
        self._factors: np.ndarray | None = None  # factors() of every frame, until new outcomes

    def observe(self, samples: np.ndarray, truth: np.ndarray) -> None:
        """Take in outcomes: forecasts `samples` [N, S, 50] as they were made (before `apply`)
        and what came true, `truth` [N, 50] (m), NaN where a frame is not yet known."""
        self.observe_stretch(needed_stretch(samples, truth, self.level))

    def observe_stretch(self, need: np.ndarray) -> None:
        """Take in outcomes as `needed_stretch` gives them, [N, 50], NaN where not yet known."""
        if need.ndim != 2 or need.shape[1] != FUT:
            raise ValueError(f"outcomes must be [N, {FUT}], got {need.shape}")
        known = ~np.isnan(need)
        if not known.any():
            return
        rows, frames, slot, total = _ring_slots(known, self._count, self.window)
        self._kept[frames, slot] = need[rows, frames]
        self._count += total
        self._factors = None

    def counts(self) -> np.ndarray:
        """[50] outcomes kept per future frame."""
        return np.minimum(self._count, self.window)

    def factors(self, frames: list[int] | None = None) -> np.ndarray:
        """The stretch per future frame (`frames`: only those, in that order): the conformal
        quantile of the kept outcomes, 1 (the offline band) where fewer than `min_outcomes`."""
        if frames is None:
            if self._factors is None:
                self._factors = self.factors(list(range(FUT)))
            return self._factors.copy()
        idx = np.asarray(frames, dtype=int)
        n = self.counts()[idx]
        out = np.ones(len(idx))
        warm = n >= self.min_outcomes
        if warm.any():
            rank = np.ceil((n[warm] + 1) * self.level - 1e-9).astype(int)  # conformal_rank; <= n: check_settings
            # the empty slots hold inf, past every outcome: the rank-th smallest is the outcomes' own
            kept = np.partition(self._kept[idx[warm]], np.unique(rank - 1), axis=1)
            out[warm] = kept[np.arange(len(rank)), rank - 1]
        return out

    def apply(self, samples: np.ndarray) -> np.ndarray:
        """samples [N, S, 50] stretched about their mean by the current `factors`."""
        return stretch(samples, self.factors())


class TrackBand:
    """An `OnlineBand` on one vehicle's live track: forecasts of its displacement at the 50
    future frames (0.1 s apart) of the moment they are made, and its position seen at each
    step, whatever the step's length. A forecast's truth at a future frame comes in once the
    track has passed that moment: the position there, interpolated linearly between the steps
    on either side (exact at 10 Hz, where the steps fall on the frames), taken in once. It also
    counts how often the truth fell inside the band as shown and inside the offline one
    (`report`), so a live user sees how well calibrated the forecasts have been. The driving
    env's ``online_window`` runs one on the ego (`envs.ForecastObservation`).

        >>> track = TrackBand()
        >>> track.observe(time, position)                 # every step, first [s], [m]
        >>> shown = track.shown(time, position, samples)  # a new forecast [S, 50] (m from position)
        >>> track.report([9, 19, 29, 39, 49])             # coverage so far, per future frame
        >>> track.new_track()                             # a new episode: the band kept, the track not

    A track ends with `new_track`; the outcomes of its last forecasts that had not come in by
    then are never counted (at an episode's end, a crash's, its longest horizons).

    Raises:
        ConfigError: on a setting out of range.
    """

    def __init__(self, window: int = WINDOW, min_outcomes: int = MIN_OUTCOMES, level: float = LEVEL) -> None:
        self.band = OnlineBand(level, window, min_outcomes)
        self.known = np.zeros(FUT, np.int64)  # outcomes in, per future frame
        self.inside_shown = np.zeros(FUT, np.int64)  # of them, inside the band as shown
        self.inside_offline = np.zeros(FUT, np.int64)  # inside the offline band (factor 1)
        self.new_track()

    def new_track(self) -> None:
        """Forget the track (a new episode); the band and the counts are kept. A forecast whose
        future had not all come in keeps only the outcomes it had."""
        self._times: list[float] = []  # the track's steps [s], rising
        self._positions: list[float] = []  # [m]
        self._made = np.zeros(0)  # per pending forecast: when made [s]
        self._x0 = np.zeros(0)  # its position then [m]
        self._central = np.zeros((3, 0, FUT))  # its mean, lo, hi [m]
        self._factor = np.zeros((0, FUT))  # the stretch it was shown with
        self._known = np.zeros((0, FUT), bool)  # its outcomes in so far

    def observe(self, time: float, position: float) -> None:
        """The vehicle's `position` (m, along its lane) at `time` (s; a second call at the same
        time replaces the first): every pending forecast's outcomes known by now go into the
        band and the counts.

        Raises:
            ValueError: on a non-finite position, or a time before the last one.
        """
        time, position = float(time), float(position)
        if not (math.isfinite(position) and math.isfinite(time)):
            raise ValueError(f"position {position} at time {time} s is not finite")
        if self._times and time < self._times[-1]:
            raise ValueError(f"time {time} s is before the track's last step ({self._times[-1]} s): "
                             "a new track needs new_track()")
        if self._times and time == self._times[-1]:
            self._positions[-1] = position
        else:
            self._times.append(time)
            self._positions.append(position)
        if not len(self._made):
            del self._times[:-1], self._positions[:-1]
            return
        due_at = self._made[:, None] + FRAME_DT * np.arange(1, FUT + 1)  # [P, 50]
        new = ~self._known & (due_at <= time + TIME_EPS)
        if new.any():
            truth = np.full(due_at.shape, np.nan)
            truth[new] = np.interp(due_at[new], self._times, self._positions) - np.broadcast_to(
                self._x0[:, None], due_at.shape)[new]
            mean, lo, hi = self._central
            self.band.observe_stretch(_need(mean, lo, hi, truth))
            self.known += new.sum(axis=0)
            self.inside_shown += (new & _held(mean, lo, hi, truth, self._factor)).sum(axis=0)
            self.inside_offline += (new & _held(mean, lo, hi, truth, np.ones(FUT))).sum(axis=0)
            self._known |= new
        keep = ~self._known.all(axis=1)
        self._made, self._x0, self._factor, self._known = (
            self._made[keep], self._x0[keep], self._factor[keep], self._known[keep])
        self._central = self._central[:, keep]
        oldest = self._made.min() if len(self._made) else time  # steps before it are needed no more
        first = max(0, int(np.searchsorted(self._times, oldest + TIME_EPS, side="right")) - 1)
        del self._times[:first], self._positions[:first]

    @property
    def pending(self) -> int:
        """Forecasts of this track whose future has not all come in."""
        return len(self._made)

    def shown(self, time: float, position: float, samples: np.ndarray) -> np.ndarray:
        """samples [S, 50] of a forecast made at `time` (displacements from `position`, m; the
        track observed at `time` first), stretched by the band as it stands; remembered, to be
        scored as its future comes in.

        Raises:
            ValueError: before the track was observed at `time`, or on samples not [S >= 2, 50].
        """
        if not self._times or abs(float(time) - self._times[-1]) > TIME_EPS:
            raise ValueError(f"a forecast made at {time} s needs the track observed then first")
        samples = np.asarray(samples)[None]
        central = np.stack(_central(samples, self.band.level))  # [3, 1, 50]
        factor = self.band.factors()
        self._made = np.append(self._made, float(time))
        self._x0 = np.append(self._x0, float(position))
        self._central = np.concatenate([self._central, central], axis=1)
        self._factor = np.vstack([self._factor, factor])
        self._known = np.vstack([self._known, np.zeros(FUT, bool)])
        return stretch(samples, factor)[0]

    def report(self, frames: list[int] | None = None) -> dict[str, list]:
        """Per future frame (`frames`, 0-49: only those): ``outcomes`` in, the share
        ``inside_shown`` of them inside the band as shown and ``inside_offline`` inside the
        offline band (None before any outcome), and the ``factor`` the band stands at now.

        Raises:
            ValueError: on a frame outside 0-49.
        """
        idx = np.arange(FUT) if frames is None else np.asarray(frames, dtype=int)
        bad = [int(f) for f in idx if not 0 <= f < FUT]
        if bad:
            raise ValueError(f"frames must be future frames 0-{FUT - 1}, got {bad}")

        def share(hits: np.ndarray) -> list:
            return [float(h / n) if n else None for h, n in zip(hits[idx], self.known[idx])]

        return {"outcomes": self.known[idx].tolist(), "inside_shown": share(self.inside_shown),
                "inside_offline": share(self.inside_offline), "factor": self.band.factors(list(idx)).tolist()}


class OnlineBlend:
    """A forecast leaned toward a second forecaster's (a physics model's, IDM fitted on the same
    data) by as much as the latest outcomes say it should.

    Per future frame, the weight is the least-squares one of ``truth - mean`` on ``anchor -
    mean`` over the latest `window` outcomes, clipped to [0, 1]: the combination
    ``mean + w (anchor - mean)`` of two forecasts with the least squared error on them (Bates and
    Granger, "The combination of forecasts", Operational Research Quarterly 20, 1969; the weight
    from a regression on past outcomes, Granger and Ramanathan, Journal of Forecasting 3, 1984).
    Until `min_outcomes` outcomes of a frame are in, its weight is `cold_weight`: 0, the
    forecast as it was; 1, the anchor's. Every sample moves by the same ``w (anchor - mean)``, so
    the band keeps its width.

        >>> blend = OnlineBlend()
        >>> shown = blend.apply(samples, anchor)         # [N, S, 50], anchor [N, 50] (m)
        >>> blend.observe(samples, anchor, truth)        # later, NaN where not yet known

    Args:
        window: outcomes kept per future frame, the latest.
        min_outcomes: a frame's weight is `cold_weight` until this many are in.
        cold_weight: the weight until then (0: the forecast as it was; 1: the anchor's).

    Raises:
        ConfigError: on a setting out of range.
    """

    def __init__(self, window: int = WINDOW, min_outcomes: int = MIN_OUTCOMES, cold_weight: float = 0.0) -> None:
        if window < 1:
            raise ConfigError(f"window must be >= 1 outcome, got {window}", field="window")
        if not 1 <= min_outcomes <= window:
            raise ConfigError(f"min_outcomes must be from 1 to window ({window}), got {min_outcomes}",
                              field="min_outcomes")
        if not 0 <= cold_weight <= 1:
            raise ConfigError(f"cold_weight must be in [0, 1], got {cold_weight}", field="cold_weight")
        self.window, self.min_outcomes, self.cold_weight = window, min_outcomes, float(cold_weight)
        # per future frame, a ring of the latest (anchor - mean, truth - mean); an empty slot
        # holds 0 and adds nothing to the fit's sums
        self._gap = np.zeros((FUT, window))
        self._miss = np.zeros((FUT, window))
        self._count = np.zeros(FUT, np.int64)  # outcomes taken in so far, per future frame

    def observe(self, samples: np.ndarray, anchor: np.ndarray, truth: np.ndarray) -> None:
        """Take in outcomes: forecasts `samples` [N, S, 50] as they were made (before `apply`), the
        anchor's [N, 50] and what came true, `truth` [N, 50] (m), NaN where a frame is not yet known."""
        mean = _mean(samples, anchor)
        self.observe_offsets(anchor - mean, truth - mean)

    def observe_offsets(self, gap: np.ndarray, miss: np.ndarray) -> None:
        """Take in outcomes as offsets from the forecast's mean: the anchor's `gap` and the
        truth's `miss`, each [N, 50] (m), `miss` NaN where not yet known."""
        if gap.shape != miss.shape or gap.ndim != 2 or gap.shape[1] != FUT:
            raise ValueError(f"offsets must be two [N, {FUT}] arrays, got {gap.shape} and {miss.shape}")
        _check_finite("the anchor's offsets", gap)
        _check_finite("the outcomes", np.where(np.isnan(miss), 0.0, miss))
        known = ~np.isnan(miss)
        if not known.any():
            return
        rows, frames, slot, total = _ring_slots(known, self._count, self.window)
        self._gap[frames, slot] = gap[rows, frames]
        self._miss[frames, slot] = miss[rows, frames]
        self._count += total

    def counts(self) -> np.ndarray:
        """[50] outcomes kept per future frame."""
        return np.minimum(self._count, self.window)

    def weights(self, frames: list[int] | None = None) -> np.ndarray:
        """The weight on the anchor per future frame (`frames`: only those, in that order):
        `cold_weight` where fewer than `min_outcomes` outcomes, 0 where the anchor never left the
        mean."""
        n = self.counts()
        energy = np.einsum("tk,tk->t", self._gap, self._gap)
        fit = np.einsum("tk,tk->t", self._gap, self._miss) / np.where(energy > 0, energy, 1.0)
        weight = np.where(n >= self.min_outcomes,
                          np.where(energy > EPS ** 2 * n, np.clip(fit, 0.0, 1.0), 0.0), self.cold_weight)
        return weight if frames is None else weight[np.asarray(frames, dtype=int)]

    def apply(self, samples: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        """samples [N, S, 50] moved toward `anchor` [N, 50] by the current `weights`."""
        return shifted(samples, anchor, self.weights())


def _mean(samples: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    if samples.ndim != 3 or samples.shape[2] != FUT or anchor.shape != (samples.shape[0], FUT):
        raise ValueError(f"samples must be [N, S, {FUT}] and the anchor [N, {FUT}], got {samples.shape} "
                         f"and {anchor.shape}")
    _check_finite("samples", samples)
    _check_finite("the anchor", anchor)
    return samples.mean(axis=1)


def _check_finite(what: str, a: np.ndarray) -> None:
    """Raises ValueError naming the first window of `a` [N, ...] with a non-finite value (none
    for N = 0)."""
    bad = ~np.isfinite(a).all(axis=tuple(range(1, a.ndim)))
    if bad.any():
        raise ValueError(f"{what} hold non-finite values (first in window {int(np.flatnonzero(bad)[0])})")


def shifted(samples: np.ndarray, anchor: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """samples [N, S, 50] moved by ``weight (anchor - mean)`` (`weight` [50] or [N, 50])."""
    w = np.asarray(weight, dtype=np.float64)
    w = w[None, :] if w.ndim == 1 else w
    return (samples + (w * (anchor - _mean(samples, anchor)))[:, None, :]).astype(samples.dtype)


def _replay(stream: np.ndarray, origin: np.ndarray):
    """Recorded windows as they would have come live: per stream (a recording), in the order of
    `origin`, their last observed frame, where window j's truth at future frame t becomes known
    at frame origin[j] + t + 1.

    Yields:
        (first, j, new, now) per distinct frame of a stream: `first` whether it opens a stream (a
        fresh state), `j` the windows with outcomes that became known since the stream's previous
        frame, `new` [len(j), 50] which of their frames did, and `now` the windows made at this one.
    """
    origin = np.asarray(origin, np.int64)
    for s in np.unique(stream):
        idx = np.flatnonzero(stream == s)
        idx = idx[np.argsort(origin[idx], kind="stable")]
        order = origin[idx]
        shown = order[0] - FUT - 1  # every outcome known at frames <= shown is in
        for t in np.unique(order):
            # what became known in (shown, t]: frame k of window j at origin[j] + k + 1
            lo = np.searchsorted(order, shown - FUT, side="left")
            before = np.searchsorted(order, t, side="left")  # the windows made before t
            j = idx[lo:before]
            known_at = origin[j][:, None] + np.arange(1, FUT + 1)[None]
            new = (known_at > shown) & (known_at <= t)
            yield shown == order[0] - FUT - 1, j, new, idx[before:np.searchsorted(order, t, side="right")]
            shown = t


def replay_coverage(samples: np.ndarray, truth: np.ndarray, stream: np.ndarray, origin: np.ndarray,
                    frames: list[int], level: float = LEVEL, window: int = WINDOW,
                    min_outcomes: int = MIN_OUTCOMES) -> dict[str, np.ndarray]:
    """An `OnlineBand` run over recorded windows as it would have run live.

    Each stream (a recording) gets a band of its own; its windows are taken in the order of
    `origin`, their last observed frame, and window j's truth at future frame t becomes known
    at frame origin[j] + t + 1, so each forecast uses only the outcomes known at its own frame.

    Args:
        samples: [N, S, 50] the forecasts (m); truth [N, 50].
        stream: [N] the recording of each window; origin: [N] its last observed frame.
        frames: the future frames to score (e.g. the horizons' 9, 19, 29, 39, 49).

    Returns:
        ``inside`` [N, F] bool, ``factor`` [N, F] the stretch each window got, and ``warm``
        [N, F] whether it came from at least `min_outcomes` outcomes (else the offline band's 1).
    """
    check_settings(level, window, min_outcomes)
    n = len(truth)
    need = needed_stretch(samples, truth, level)
    factor = np.ones((n, len(frames)))
    warm = np.zeros((n, len(frames)), bool)
    band = None
    for first, j, new, now in _replay(stream, origin):
        if first:
            band = OnlineBand(level, window, min_outcomes)
        if len(j):
            band.observe_stretch(np.where(new, need[j], np.nan))
        factor[now] = band.factors(frames)[None]
        warm[now] = (band.counts()[frames] >= min_outcomes)[None]
    mean, lo, hi = (a[:, frames] for a in _central(samples, level))
    return {"inside": _held(mean, lo, hi, truth[:, frames], factor), "factor": factor, "warm": warm}


def replay_blend(samples: np.ndarray, anchor: np.ndarray, truth: np.ndarray, stream: np.ndarray,
                 origin: np.ndarray, window: int = WINDOW, min_outcomes: int = MIN_OUTCOMES,
                 cold_weight: float = 0.0) -> dict[str, np.ndarray]:
    """An `OnlineBlend` run over recorded windows as it would have run live (as `replay_coverage`:
    a blend per stream, each window using only the outcomes known at its own frame).

    Returns:
        ``samples`` [N, S, 50] as blended, ``weight`` [N, 50] the weight each window got and
        ``warm`` [N, 50] whether it came from at least `min_outcomes` outcomes (else the weight is
        `cold_weight`).
    """
    n = len(truth)
    mean = _mean(samples, anchor)
    gap, miss = anchor - mean, truth - mean
    weight = np.zeros((n, FUT))
    warm = np.zeros((n, FUT), bool)
    blend = OnlineBlend(window, min_outcomes, cold_weight)  # settings checked before the replay
    for first, j, new, now in _replay(stream, origin):
        if first:
            blend = OnlineBlend(window, min_outcomes, cold_weight)
        if len(j):
            blend.observe_offsets(gap[j], np.where(new, miss[j], np.nan))
        weight[now] = blend.weights()[None]
        warm[now] = (blend.counts() >= min_outcomes)[None]
    return {"samples": shifted(samples, anchor, weight), "weight": weight, "warm": warm}
