"""How far a benchmark's ratios could move with other platoons: a cluster bootstrap.

Windows cut from one platoon overlap and share its vehicles, so they are not independent draws:
a recording of 20 platoons says less than its 10,000 windows suggest. The bootstrap here draws
whole platoons with replacement (every window of a drawn platoon, as often as it was drawn),
recomputes every model's RMSE at each horizon on the same draws, and reports the central
interval of each ratio of two models' RMSEs (the ratio to CV among them). The draws are shared
by all models, so an interval of a ratio between two models is a paired one.

Platoons are taken as independent. On US-101, platoons chain (one platoon's leader is the next
one's study vehicle) and platoons of one period share its traffic, so the intervals are, if
anything, too narrow.
"""

from __future__ import annotations

import numpy as np

from crossfusor.errors import ConfigError
from crossfusor.evaluation.metrics import HORIZON_INDEX

LEAST_RESAMPLES = 20


def cluster_intervals(points: dict[str, np.ndarray], truth: np.ndarray, clusters: np.ndarray,
                      resamples: int, seed: int = 0, level: float = 0.9) -> dict:
    """The `level` intervals of every ratio of two models' RMSEs at the horizons, over
    `resamples` draws of whole clusters with replacement.

    Args:
        points: {model: [N, 50] point forecasts} (m).
        truth: [N, 50] (m).
        clusters: [N] the cluster (platoon) of each window.
        resamples: how many draws; at least `LEAST_RESAMPLES`.
        seed: the draws' seed.

    Returns:
        {"resamples", "clusters", "level", "unit": "platoon",
         "versus": {model: {other: [[low, high] per horizon]}}}; with one cluster, no draw can
        differ from the data, and "versus" is empty with a "note" saying so.

    Raises:
        ConfigError: for fewer than `LEAST_RESAMPLES` draws, or a level outside (0, 1).
        ValueError: for shapes that do not match.
    """
    if resamples < LEAST_RESAMPLES:
        raise ConfigError(f"a bootstrap needs at least {LEAST_RESAMPLES} resamples, got {resamples}")
    if not 0 < level < 1:
        raise ConfigError(f"a bootstrap interval's level must be in (0, 1), got {level}")
    clusters = np.asarray(clusters)
    if clusters.shape != (len(truth),):
        raise ValueError(f"clusters must be [N] for the {len(truth)} windows, got {clusters.shape}")
    labels, index = np.unique(clusters, return_inverse=True)
    out = {"resamples": int(resamples), "clusters": int(len(labels)), "level": level, "unit": "platoon",
           "versus": {}}
    if len(labels) < 2:
        out["note"] = "one platoon: every draw is the data itself, so no interval"
        return out
    counts = np.bincount(index, minlength=len(labels)).astype(np.float64)  # windows per cluster
    sse = {}
    for name, pred in points.items():
        if pred.shape != truth.shape:
            raise ValueError(f"{name}: forecasts {pred.shape} do not match the truth {truth.shape}")
        sq = (pred[:, HORIZON_INDEX].astype(np.float64) - truth[:, HORIZON_INDEX]) ** 2
        sse[name] = np.stack([np.bincount(index, weights=sq[:, h], minlength=len(labels))
                              for h in range(len(HORIZON_INDEX))], axis=1)  # [clusters, horizons]
    rng = np.random.default_rng(seed)
    draws = rng.multinomial(len(labels), np.full(len(labels), 1 / len(labels)), size=resamples)
    n = draws @ counts  # [resamples] windows in each draw
    rmse = {name: np.sqrt((draws @ s) / n[:, None]) for name, s in sse.items()}  # [resamples, horizons]
    q = [(1 - level) / 2 * 100, (1 + level) / 2 * 100]
    for name, r in rmse.items():
        out["versus"][name] = {}
        for other, base in rmse.items():
            if other == name:
                continue
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(base > 0, r / np.where(base > 0, base, 1.0), np.nan)
            out["versus"][name][other] = [_interval(ratio[:, h], q) for h in range(ratio.shape[1])]
    return out


def _interval(ratios: np.ndarray, q: list[float]) -> list[float | None]:
    """[low, high] of the draws' ratios; [None, None] where the other model's RMSE was 0 in more
    than a tenth of the draws (no ratio to speak of)."""
    ok = ratios[np.isfinite(ratios)]
    if len(ok) < 0.9 * len(ratios):
        return [None, None]
    lo, hi = np.percentile(ok, q)
    return [float(lo), float(hi)]
