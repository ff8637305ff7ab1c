"""ACC driving metrics per episode and over episodes, with 95% confidence intervals.

Per-step inputs are the env's ``info`` values: time headway [s] (inf without
a leader), TTC [s] (inf when not closing in), jerk [m/s^3], speed [m/s], and
the reward; ``crashed`` at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Z95 = 1.959963984540054


@dataclass(frozen=True)
class EpisodeMetrics:
    collision: bool
    mean_headway: float  # [s] over steps with a leader
    p5_headway: float  # [s]
    share_headway_below_1s: float
    min_ttc: float  # [s]
    rms_jerk: float  # [m/s^3]
    mean_speed: float  # [m/s]
    mean_reward: float
    steps: int


def episode_metrics(headway: np.ndarray, ttc: np.ndarray, jerk: np.ndarray, speed: np.ndarray,
                    reward: np.ndarray, crashed: bool) -> EpisodeMetrics:
    """Arrays [T] of one episode's per-step values."""
    headway, ttc = np.asarray(headway, float), np.asarray(ttc, float)
    if len(speed) == 0:
        raise ValueError("an episode with no steps")
    led = np.isfinite(headway)
    hw = headway[led]
    return EpisodeMetrics(
        collision=bool(crashed),
        mean_headway=float(hw.mean()) if hw.size else math.inf,
        p5_headway=float(np.percentile(hw, 5)) if hw.size else math.inf,
        share_headway_below_1s=float((hw < 1.0).mean()) if hw.size else 0.0,
        min_ttc=float(ttc.min()),
        rms_jerk=float(np.sqrt(np.mean(np.square(jerk)))),
        mean_speed=float(np.mean(speed)),
        mean_reward=float(np.mean(reward)),
        steps=int(len(speed)),
    )


def mean_ci(x: np.ndarray) -> tuple[float, float, float]:
    """Mean and normal-approximation 95% interval over episodes (finite values only)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    half = Z95 * float(x.std(ddof=1)) / math.sqrt(x.size) if x.size > 1 else math.nan
    return m, m - half, m + half


def rate_ci(k: int, n: int) -> tuple[float, float, float]:
    """A rate and its Wilson 95% interval (sound at 0 of n, unlike the normal one)."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = k / n
    denom = 1 + Z95**2 / n
    centre = (p + Z95**2 / (2 * n)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / denom
    return p, max(0.0, centre - half), min(1.0, centre + half)


def summarise(episodes: list[EpisodeMetrics]) -> dict[str, list[float]]:
    """{metric: [value, ci_low, ci_high]} over episodes."""
    n = len(episodes)
    col = lambda name: np.array([getattr(e, name) for e in episodes], float)  # noqa: E731
    return {
        "collision_rate": list(rate_ci(sum(e.collision for e in episodes), n)),
        "mean_headway_s": list(mean_ci(col("mean_headway"))),
        "p5_headway_s": list(mean_ci(col("p5_headway"))),
        "share_headway_below_1s": list(mean_ci(col("share_headway_below_1s"))),
        "min_ttc_s": list(mean_ci(col("min_ttc"))),
        "share_episodes_min_ttc_below_3s": list(rate_ci(int((col("min_ttc") < 3.0).sum()), n)),
        "rms_jerk": list(mean_ci(col("rms_jerk"))),
        "mean_speed": list(mean_ci(col("mean_speed"))),
        "mean_reward": list(mean_ci(col("mean_reward"))),
    }
