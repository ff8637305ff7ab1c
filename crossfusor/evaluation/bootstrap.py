"""How far a benchmark's ratios could move with other platoons: a cluster bootstrap.

Windows cut from one platoon overlap and share its vehicles, so they are not independent draws:
a recording of 20 platoons says less than its 10,000 windows suggest. Each resample here draws as
many clusters (platoons, or blocks of time: below) as were scored, with replacement (every window
of a drawn cluster, as often as it was drawn), recomputes every model's RMSE at each horizon on
that draw, and the central interval of each ratio of two models' RMSEs over the resamples is
reported (the ratio to CV among them).
The resamples are shared by all models, so an interval of a ratio between two models is a paired
one: two models' intervals against CV may overlap while their paired interval excludes 1.

Read the intervals as a lower bound of the spread:

* platoons are taken as independent, but in raw NGSIM rows platoons chain (one platoon's leader
  is the next one's study vehicle) and the platoons of one period share its traffic. The other
  cluster, `time_clusters`, draws stretches of the recording's time instead: every window whose
  last observed frame falls in one block of S seconds of one recording, whichever platoon it is
  from. It keeps together what a stretch of traffic (a jam wave, a stop) does to every platoon in
  it, and leaves the dependence between neighbouring blocks (a platoon that spans two);
* a forecast leaned online (`--online-blend`) has weights fitted on earlier outcomes of the same
  recording, other platoons' among them, and is resampled as it was scored;
* with a few dozen clusters or fewer, a percentile interval covers less than its level.
"""

from __future__ import annotations

import numpy as np

from crossfusor.data.platoon import FRAME_DT
from crossfusor.errors import ConfigError
from crossfusor.evaluation.metrics import HORIZON_INDEX

LEAST_RESAMPLES = 20
UNUSABLE = 0.1  # the share of resamples without a ratio (the other model's RMSE 0) past which none is given


def time_clusters(frame: np.ndarray, stream: np.ndarray, seconds: float) -> np.ndarray:
    """[N] cluster labels for `cluster_intervals`: windows share one where their last observed
    frames (`frame` [N], frame ids of a 10 Hz clock) fall in one block of `seconds` of one
    recording (`stream` [N], a label per recording: each has its own clock); blocks start at
    frame 0 of each recording's clock.

    Raises:
        ConfigError: for a block shorter than one frame (0.1 s), or not finite.
    """
    if not FRAME_DT <= seconds < np.inf:
        raise ConfigError(f"a time block must be at least one frame ({FRAME_DT:g} s) and finite, got {seconds:g} s")
    frame, stream = np.asarray(frame), np.asarray(stream)
    if frame.shape != stream.shape or frame.ndim != 1:
        raise ValueError(f"frame and stream must be two [N] arrays, got {frame.shape} and {stream.shape}")
    block = np.floor(frame / round(seconds / FRAME_DT, 9)).astype(np.int64)
    _, rec = np.unique(stream, return_inverse=True)
    return rec.astype(np.int64) * (int(block.max(initial=0)) + 1) + block


def cluster_intervals(points: dict[str, np.ndarray], truth: np.ndarray, clusters: np.ndarray,
                      resamples: int, seed: int = 0, level: float = 0.9, reference: str = "cv",
                      unit: str = "platoon") -> dict:
    """The `level` intervals of every ratio of two models' RMSEs at the horizons, over
    `resamples` resamples of whole clusters with replacement.

    Args:
        points: {model: [N, 50] point forecasts} (m).
        truth: [N, 50] (m).
        clusters: [N] the cluster of each window (its platoon, or its `time_clusters` block).
        resamples: how many resamples; at least `LEAST_RESAMPLES`.
        seed: the resamples' seed.
        level: the central share of the resamples an interval spans, in (0, 1).
        reference: the model whose ratios are averaged over the horizons (a shipping rule's mean
            RMSE / CV over 1-5 s), if it is among `points`.
        unit: what a cluster is, for the output ("platoon", "block of 60 s").

    Returns:
        {"resamples", "clusters", "level", "unit", "versus", and with `reference`
        among `points`, "mean_versus_reference" and "mean_difference"}:

        * ``versus[a][b]``: [low, high] of RMSE(a) / RMSE(b) per horizon; [None, None] where
          RMSE(b) is 0 (or a forecast not finite) in more than a tenth of the resamples (with
          fewer, the interval is taken over the other resamples);
        * ``mean_versus_reference[a]``: [low, high] of a's RMSE / the reference's averaged over the
          horizons;
        * ``mean_difference[a][b]``: [low, high] of that mean of a's less b's.

        With fewer than two clusters no resample can differ from the data: "versus" is empty and
        a "note" says so.

    Raises:
        ConfigError: for fewer than `LEAST_RESAMPLES` resamples, or a level outside (0, 1).
        ValueError: for shapes that do not match.
    """
    if resamples < LEAST_RESAMPLES:
        raise ConfigError(f"a bootstrap needs at least {LEAST_RESAMPLES} resamples, got {resamples}")
    if not 0 < level < 1:
        raise ConfigError(f"a bootstrap interval's level must be in (0, 1), got {level}")
    clusters = np.asarray(clusters)
    if clusters.shape != (len(truth),):
        raise ValueError(f"clusters must be [N] for the {len(truth)} windows, got {clusters.shape}")
    for name, pred in points.items():
        if pred.shape != truth.shape:
            raise ValueError(f"{name}: forecasts {pred.shape} do not match the truth {truth.shape}")
    labels, index = np.unique(clusters, return_inverse=True)
    out = {"resamples": int(resamples), "clusters": int(len(labels)), "level": level, "unit": unit,
           "versus": {}}
    if len(labels) < 2:
        out["note"] = f"{len(labels)} cluster ({unit}): every resample is the data itself, so no interval"
        return out
    counts = np.bincount(index, minlength=len(labels)).astype(np.float64)  # windows per cluster
    rng = np.random.default_rng(seed)
    draws = rng.multinomial(len(labels), np.full(len(labels), 1 / len(labels)), size=resamples)
    n = draws @ counts  # [resamples] windows in each resample
    rmse = {}  # {model: [resamples, horizons]}
    for name, pred in points.items():
        sq = (pred[:, HORIZON_INDEX].astype(np.float64) - truth[:, HORIZON_INDEX]) ** 2
        sse = np.stack([np.bincount(index, weights=sq[:, h], minlength=len(labels))
                        for h in range(len(HORIZON_INDEX))], axis=1)  # [clusters, horizons]
        rmse[name] = np.sqrt((draws @ sse) / n[:, None])
    q = [(1 - level) / 2 * 100, (1 + level) / 2 * 100]
    for name, r in rmse.items():
        out["versus"][name] = {other: [_interval(ratio[:, h], q) for h in range(ratio.shape[1])]
                               for other, base in rmse.items() if other != name
                               for ratio in [_ratio(r, base)]}
    if reference in rmse:
        mean = {name: _ratio(r, rmse[reference]).mean(axis=1) for name, r in rmse.items()}
        out["mean_versus_reference"] = {name: _interval(m, q) for name, m in mean.items() if name != reference}
        out["mean_difference"] = {name: {other: _interval(m - mean[other], q) for other in mean
                                         if other not in (name, reference)}
                                  for name, m in mean.items() if name != reference}
    return out


def _ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a / b, NaN where b is 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0, a / np.where(b > 0, b, 1.0), np.nan)


def _interval(values: np.ndarray, q: list[float]) -> list[float | None]:
    """[low, high] of the resamples' finite values; [None, None] where more than `UNUSABLE` of
    them are not finite (no ratio to speak of)."""
    ok = values[np.isfinite(values)]
    if len(ok) < (1 - UNUSABLE) * len(values):
        return [None, None]
    lo, hi = np.percentile(ok, q)
    return [float(lo), float(hi)]
