"""Forecast errors over test windows, in metres (convert at the edge with `to_feet`).

Conventions (the paper's, see DESIGN.md):

* ``rmse``: per-horizon RMSE at 1..5 s, over the test windows at that frame
  (the baseline table's convention; the headline).
* ``rmse_upto``: RMSE over all frames from 0.1 s up to each horizon (the
  paper's own formula).
* ``ade`` / ``fde``: mean absolute error over the 50 frames / at 5 s (1-D, so
  the L2 norm is the absolute value).
* For sampling models, the point forecast is the mean of the samples; ``min_ade``
  and ``min_fde`` take the best of N samples per window, ``coverage90`` is how
  often the truth lies in the samples' central 90% band, ``single_*`` scores
  the first sample alone.
"""

from __future__ import annotations

import numpy as np

from crossfusor.data.platoon import FEET, FRAME_DT
from crossfusor.data.windows import FUT, HORIZONS_S

HORIZON_INDEX = [int(round(h / FRAME_DT)) - 1 for h in HORIZONS_S]  # 9, 19, 29, 39, 49


def point_errors(pred: np.ndarray, truth: np.ndarray) -> dict[str, object]:
    """pred, truth: [N, 50] (m) -> rmse [5], rmse_upto [5], ade, fde (m)."""
    if pred.shape != truth.shape or pred.ndim != 2 or pred.shape[1] != FUT:
        raise ValueError(f"pred and truth must both be [N, {FUT}], got {pred.shape}, {truth.shape}")
    if len(truth) == 0:
        raise ValueError("no windows to score")
    err = pred.astype(np.float64) - truth
    sq = err**2
    mse_t = sq.mean(axis=0)  # [50]
    upto = np.cumsum(mse_t) / np.arange(1, FUT + 1)
    return {
        "rmse": [float(np.sqrt(mse_t[i])) for i in HORIZON_INDEX],
        "rmse_upto": [float(np.sqrt(upto[i])) for i in HORIZON_INDEX],
        "ade": float(np.abs(err).mean()),
        "fde": float(np.abs(err[:, -1]).mean()),
    }


def sample_errors(samples: np.ndarray, truth: np.ndarray, band: float = 0.9) -> dict[str, object]:
    """samples: [N, S, 50], truth: [N, 50] (m).

    Returns point errors of the mean of samples plus min_ade, min_fde,
    coverage90 [5] and the first sample's rmse/ade/fde as single_*.
    Deterministic predictors (S = 1) get None for the sample-only fields.
    """
    if samples.ndim != 3 or samples.shape[0] != truth.shape[0] or samples.shape[2] != FUT:
        raise ValueError(f"samples must be [N, S, {FUT}] matching truth {truth.shape}, got {samples.shape}")
    out = point_errors(samples.mean(axis=1), truth)
    s = samples.shape[1]
    out["samples"] = int(s)
    if s == 1:
        out.update(min_ade=None, min_fde=None, coverage90=None)
        return out
    abs_err = np.abs(samples.astype(np.float64) - truth[:, None, :])  # [N, S, 50]
    out["min_ade"] = float(abs_err.mean(axis=2).min(axis=1).mean())
    out["min_fde"] = float(abs_err[:, :, -1].min(axis=1).mean())
    lo, hi = np.quantile(samples, [(1 - band) / 2, (1 + band) / 2], axis=1)  # [N, 50]
    inside = (truth >= lo) & (truth <= hi)
    out["coverage90"] = [float(inside[:, i].mean()) for i in HORIZON_INDEX]
    single = point_errors(samples[:, 0], truth)
    out.update({f"single_{k}": single[k] for k in ("rmse", "ade", "fde")})
    return out


def pair_errors(a: np.ndarray, b: np.ndarray, truth: np.ndarray) -> dict[str, list]:
    """Two point forecasts a, b and truth: [N, 50] (m) -> per horizon, ``error_correlation``
    (Pearson's, over the windows, of a - truth and b - truth; None where either error is
    constant) and ``average_rmse``, the RMSE of (a + b) / 2 (m): what pooling the two can gain,
    and why (errors that go together average to themselves)."""
    if a.shape != truth.shape or b.shape != truth.shape:
        raise ValueError(f"a, b and truth must have one shape, got {a.shape}, {b.shape}, {truth.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(truth))):
        raise ValueError("a, b and truth must be finite")
    ea, eb = a.astype(np.float64) - truth, b.astype(np.float64) - truth
    corr = []
    for i in HORIZON_INDEX:
        x, y = ea[:, i] - ea[:, i].mean(), eb[:, i] - eb[:, i].mean()
        norm = np.sqrt(np.sum(x**2) * np.sum(y**2))
        corr.append(float(np.sum(x * y) / norm) if norm > 0 else None)
    return {"error_correlation": corr, "average_rmse": point_errors((a + b) / 2, truth)["rmse"]}


LENGTH_FIELDS = ("rmse", "rmse_upto", "ade", "fde", "min_ade", "min_fde",
                 "single_rmse", "single_ade", "single_fde", "average_rmse")


def to_feet(metrics: dict[str, object]) -> dict[str, object]:
    """The same metrics with every length field in feet (coverage, counts unchanged)."""
    conv = lambda v: None if v is None else (  # noqa: E731
        [x / FEET for x in v] if isinstance(v, list) else v / FEET)
    return {k: conv(v) if k in LENGTH_FIELDS else v for k, v in metrics.items()}
