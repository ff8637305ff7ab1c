"""Filters on a window's history, the future left as recorded.

Raw NGSIM positions are noisy. A filter can help a forecaster read them, but a
centred one (as reconstructions use) puts frames after the last observed one
into the history: a forecaster could not have had them. Two filters, named by a
spec string:

* ``causal:N``: at each frame, the end point of a least-squares line through
  the last N frames (a one-sided Savitzky-Golay filter of order 1). It uses no
  frame after its own and has no lag on a straight-line trend.
* ``centred:N``: a centred N-frame moving average over the whole record, the
  look-ahead a smoothed reconstruction carries (N//2 frames).

Positions and speeds are filtered alike; spacings follow the positions with the
lengths as recorded. The future is the raw one, relative to the last observed
*filtered* study position, which is what the forecaster sees.
"""

from __future__ import annotations

import numpy as np

from crossfusor.data.loading import moving_average
from crossfusor.data.platoon import PlatoonSet
from crossfusor.data.windows import HIST, PlatoonWindows, windows_at

KINDS = ("none", "causal", "centred")


def parse_filter(spec: str) -> tuple[str, int]:
    """'none', 'causal:N' or 'centred:N' (N >= 2 frames) -> (kind, N).

    Raises:
        ValueError: naming the spec and what is allowed.
    """
    kind, _, n = spec.partition(":")
    if kind == "none" and not n:
        return "none", 0
    if kind in ("causal", "centred") and n.isdigit() and int(n) >= 2:
        return kind, int(n)
    raise ValueError(f"input filter {spec!r}: give none, causal:N or centred:N with N >= 2 frames")


def causal_line(a: np.ndarray, n: int) -> np.ndarray:
    """a: [C, T] -> [C, T]: at each t, the least-squares line through a[:, t-n+1 .. t]
    evaluated at t; the first frames use the frames they have (one frame: itself)."""
    a = np.asarray(a, dtype=float)
    out = a.copy()
    for t in range(1, min(n - 1, a.shape[1])):  # the first frames: a shorter line
        out[:, t] = a[:, : t + 1] @ _end_weights(t + 1)
    if a.shape[1] >= n:  # every later frame: windows ending at t = n-1 .. T-1
        out[:, n - 1:] = np.lib.stride_tricks.sliding_window_view(a, n, axis=1) @ _end_weights(n)
    return out


def _end_weights(m: int) -> np.ndarray:
    """[m] weights of a[t-m+1 .. t] whose sum is the fitted line's value at t."""
    if m == 1:
        return np.ones(1)
    tau = np.arange(-m + 1, 1, dtype=float)
    dev = tau - tau.mean()
    return 1.0 / m + dev * (0.0 - tau.mean()) / np.sum(dev**2)


def filter_platoons(platoons: PlatoonSet, kind: str, n: int) -> PlatoonSet:
    """Every platoon's x and v filtered (`kind` of `KINDS`), spacings following x."""
    if kind == "none":
        return platoons
    return platoons.with_filtered_motion(
        (lambda a: causal_line(a, n)) if kind == "causal" else (lambda a: moving_average(a, n)))


def filter_history(windows: PlatoonWindows, platoons: PlatoonSet, spec: str) -> PlatoonWindows:
    """`windows` (cut from `platoons`) with a filtered history and the raw future,
    both relative to the filtered study position at the last observed frame."""
    kind, n = parse_filter(spec)
    if kind == "none" or len(windows) == 0:
        return windows
    filtered = filter_platoons(platoons, kind, n)
    fw = windows_at(filtered, windows.platoon, windows.start)
    last = windows.start + HIST - 1
    raw_x = np.array([platoons[int(i)].x[1, int(t)] for i, t in zip(windows.platoon, last)])
    filt_x = np.array([filtered[int(i)].x[1, int(t)] for i, t in zip(windows.platoon, last)])
    shift = (raw_x - filt_x).astype(np.float32)[:, None, None]
    x = np.concatenate([fw.x[:, :, :HIST], windows.x[:, :, HIST:] + shift], axis=2)
    v = np.concatenate([fw.v[:, :, :HIST], windows.v[:, :, HIST:]], axis=2)
    gap = np.concatenate([fw.gap[:, :, :HIST], windows.gap[:, :, HIST:]], axis=2)
    return PlatoonWindows(x, v, gap, windows.platoon, windows.start)
