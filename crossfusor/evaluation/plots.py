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


def online_band_figure(path: str | Path, model: str, stream: np.ndarray, origin: np.ndarray,
                       offline: np.ndarray, online: np.ndarray, factor: np.ndarray, window: int,
                       horizons: tuple[int, ...] = (1, 3, 5), columns: tuple[int, ...] = (0, 2, 4)) -> Path:
    """The 90% band's coverage along each recording's time, offline and recalibrated online.

    Args:
        stream, origin: [N] each window's recording and last observed frame.
        offline, online: [N, H] whether the truth lay in the band at each horizon; factor [N, H]
            the online stretch each window got; `columns` pick the horizons shown.
    """
    names = sorted(set(stream))
    fig, axes = plt.subplots(2, len(columns), figsize=(5 * len(columns), 7), sharex=True, squeeze=False,
                             constrained_layout=True)
    for s_i, s in enumerate(names):
        idx = np.flatnonzero(stream == s)
        idx = idx[np.argsort(origin[idx], kind="stable")]
        t = (origin[idx] - origin[idx][0]) * FRAME_DT
        k = min(max(20, len(idx) // 20), len(idx))  # a trailing mean over this many windows
        label = s.split("\x1f")[-1]
        for c, col in enumerate(columns):
            for held, style, what in ((offline, ":", "offline"), (online, "-", "online")):
                run = np.convolve(held[idx, col].astype(float), np.ones(k) / k, mode="valid")
                axes[0, c].plot(t[k - 1:], run, style, color=f"C{s_i}", label=f"{label}, {what}")
            axes[1, c].plot(t, factor[idx, col], color=f"C{s_i}", label=label)
    for c, h in enumerate(horizons):
        axes[0, c].axhspan(0.85, 0.95, color="g", alpha=0.1)
        axes[0, c].axhline(0.9, color="g", lw=0.8)
        axes[0, c].set_title(f"{h} s ahead")
        axes[0, c].set_ylim(0, 1)
        axes[1, c].axhline(1.0, color="k", lw=0.8)
        axes[1, c].set_xlabel("time since the recording's first scored window [s]")
    axes[0, 0].set_ylabel("90% band covers (trailing mean over windows)")
    axes[1, 0].set_ylabel(f"online stretch (latest {window} outcomes)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{model}: the band calibrated offline (dotted) and recalibrated online (solid)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
