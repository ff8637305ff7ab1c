"""Benchmark figures: error against horizon, and example windows with forecasts."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no screen needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from crossfusor.data.platoon import FEET, FRAME_DT  # noqa: E402
from crossfusor.data.windows import HIST, PlatoonWindows, future_times  # noqa: E402


def benchmark_figure(path: str | Path, windows: PlatoonWindows, forecasts: dict[str, np.ndarray],
                     title: str, n_examples: int = 4, seed: int = 0) -> Path:
    """Left: RMSE [ft] per future frame for every model. Right: example windows.

    Args:
        windows: the test windows.
        forecasts: model name -> [N, S, 50] (m) samples.
    """
    rng = np.random.default_rng(seed)
    picks = rng.choice(len(windows), size=min(n_examples, len(windows)), replace=False)
    fig = plt.figure(figsize=(14, 7), constrained_layout=True)
    grid = fig.add_gridspec(2, 1 + (n_examples + 1) // 2, width_ratios=[1.6] + [1] * ((n_examples + 1) // 2))
    ax = fig.add_subplot(grid[:, 0])
    t = future_times()
    truth = windows.future.astype(np.float64)
    colours = {name: f"C{i}" for i, name in enumerate(forecasts)}
    for name, s in forecasts.items():
        rmse = np.sqrt(((s.mean(axis=1) - truth) ** 2).mean(axis=0)) / FEET
        ax.plot(t, rmse, label=name, color=colours[name])
    ax.set_xlabel("horizon [s]")
    ax.set_ylabel("RMSE of study position [ft]")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    t_all = (np.arange(windows.x.shape[2]) - (HIST - 1)) * FRAME_DT
    for k, i in enumerate(picks):
        a = fig.add_subplot(grid[k % 2, 1 + k // 2])
        for role, style in ((0, "g-"), (1, "b-"), (2, "k-")):
            a.plot(t_all[:HIST], windows.x[i, role, :HIST] / FEET, style, lw=1)
            a.plot(t_all[HIST:], windows.x[i, role, HIST:] / FEET, style, lw=1, alpha=0.35)
        for name, s in forecasts.items():
            if s.shape[1] > 1:
                lo, hi = np.quantile(s[i], [0.05, 0.95], axis=0)
                a.fill_between(t, lo / FEET, hi / FEET, color=colours[name], alpha=0.15, lw=0)
            a.plot(t, s[i].mean(axis=0) / FEET, "--", color=colours[name], lw=1)
        a.set_title(f"window {i} (leader g, study b, follower k)", fontsize=8)
        a.set_xlabel("t [s]", fontsize=8)
        a.set_ylabel("position [ft]", fontsize=8)
        a.tick_params(labelsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
