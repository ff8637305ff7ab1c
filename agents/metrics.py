"""ACC driving metrics per episode and over episodes, with 95% confidence intervals.

Per-step inputs are the env's ``info`` values: time headway [s], TTC [s] (inf
without a leader, 60 s when not closing in), jerk [m/s^3], speed [m/s], and
the reward; ``crashed`` at the end.

Time headway (`envs.reward.time_headway`, as ``info["time_headway"]`` gives it)
is the bumper-to-bumper gap [m] over the ego's speed [m/s], capped at 60 s:

* no leader in the ego's lane: the info value is inf, and the step is left out
  of every headway statistic (an episode with no leader at any step has mean
  and p5 headway inf, which the means over episodes skip, and a share below
  1 s of 0);
* standstill (ego speed <= 0.1 m/s, a leader present): the env gives
  `STANDSTILL_HEADWAY_S` (60 s), neither inf nor gap / eps, and the step is
  kept at that value: standing behind a leader counts as a long headway, so it
  never counts below 1 s and it raises the mean headway;
* a negative gap (the two cars overlapping at a crash) gives a negative
  headway, kept as it is.

Over episodes, the per-episode p5 headway is summarised by its mean over
episodes (``p5_headway_s``), which can hide the few worst episodes; beside it
``p5_headway_pooled_s`` is the 5th percentile of the headways of all steps with
a leader, pooled over all episodes, and ``share_episodes_p5_headway_below_1s``
the share of the episodes with a leader whose own p5 is below 1 s.

Intervals (95%, see `INTERVALS`): Student t over episodes for means (NaN
bounds below two episodes), Wilson for rates, a seeded bootstrap over whole
episodes for the pooled p5 (its steps are correlated within an episode; NaN
bounds below `MIN_BOOTSTRAP_EPISODES` episodes with a leader); each
clipped to its metric's range (`UNIT` for rates and shares, `NON_NEGATIVE` for
headway, TTC, jerk and speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from scipy import stats

from envs.reward import time_headway

CONFIDENCE = 0.95
Z95 = float(stats.norm.ppf(0.5 + CONFIDENCE / 2))  # 1.96: Wilson's z
UNIT = (0.0, 1.0)  # range of rates and shares
NON_NEGATIVE = (0.0, math.inf)  # range of headway [s], TTC [s], RMS jerk [m/s^3], speed [m/s]
UNBOUNDED = (-math.inf, math.inf)
STANDSTILL_HEADWAY_S = time_headway(1.0, 0.0)  # [s] the env's headway of a standing ego (60)
BOOTSTRAP_SAMPLES = 2000  # resamples of the episodes for the pooled percentile's interval
BOOTSTRAP_SEED = 0
#: Fewest episodes with a leader for the pooled percentile's bootstrap interval: over fewer, resampling
#: episodes sees too few distinct resamples (3 at 2 episodes) and the interval comes out too narrow.
MIN_BOOTSTRAP_EPISODES = 20
HEADWAY_DEFINITION = (
    f"time headway = bumper-to-bumper gap / ego speed [s], capped at {STANDSTILL_HEADWAY_S:g} s; "
    "steps without a leader (info value inf) are left out; at standstill (ego speed <= 0.1 m/s) "
    f"the env gives {STANDSTILL_HEADWAY_S:g} s and the step is kept at that value")
INTERVALS = ("95%: Student t over episodes for means (NaN bounds below 2 episodes), Wilson for rates, "
             f"a percentile bootstrap over whole episodes ({BOOTSTRAP_SAMPLES} resamples, seed "
             f"{BOOTSTRAP_SEED}; NaN bounds below {MIN_BOOTSTRAP_EPISODES} episodes with a leader) for the "
             "pooled-step p5 headway; each clipped to its metric's range")


@dataclass(frozen=True)
class EpisodeMetrics:
    """One episode's figures. `headways` holds its per-step headways for the
    pooled percentile; it is not part of the scalar record (`record`), so
    episodes read back from JSON have None there."""

    collision: bool
    mean_headway: float  # [s] over steps with a leader
    p5_headway: float  # [s]
    share_headway_below_1s: float
    min_ttc: float  # [s]
    rms_jerk: float  # [m/s^3]
    mean_speed: float  # [m/s]
    mean_reward: float
    steps: int
    headways: np.ndarray | None = field(default=None, repr=False, compare=False)  # [s], steps with a leader

    def record(self) -> dict[str, float | int | bool]:
        """The scalar fields (what an evaluation's JSON keeps per episode)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "headways"}


def episode_metrics(headway: np.ndarray, ttc: np.ndarray, jerk: np.ndarray, speed: np.ndarray,
                    reward: np.ndarray, crashed: bool) -> EpisodeMetrics:
    """The metrics of one episode from its per-step values.

    Args:
        headway: [T] time headway [s], inf at steps without a leader.
        ttc: [T] time to collision [s].
        jerk: [T] [m/s^3].
        speed: [T] ego speed [m/s].
        reward: [T] per-step reward.
        crashed: whether the episode ended in a collision.

    Raises:
        ValueError: for an episode with no steps.
    """
    headway, ttc = np.asarray(headway, float), np.asarray(ttc, float)
    if len(speed) == 0:
        raise ValueError("an episode with no steps")
    hw = headway[np.isfinite(headway)]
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
        headways=hw.copy(),
    )


def clip_interval(lo: float, hi: float, bounds: tuple[float, float]) -> tuple[float, float]:
    """An interval's bounds, each clipped into a metric's range `bounds` (NaN stays NaN)."""
    return tuple(x if math.isnan(x) else min(max(x, bounds[0]), bounds[1]) for x in (lo, hi))


def mean_ci(x: np.ndarray, bounds: tuple[float, float] = UNBOUNDED) -> tuple[float, float, float]:
    """The mean over episodes and its Student-t 95% interval (finite values only).

    Args:
        x: one value per episode; inf and NaN are left out.
        bounds: the metric's range, which the interval is clipped to.

    Returns:
        (mean, low, high): all NaN with no finite value; low and high NaN with
        one (a t interval needs two).
    """
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size < 2:
        return m, math.nan, math.nan
    t = float(stats.t.ppf(0.5 + CONFIDENCE / 2, df=x.size - 1))
    half = t * float(x.std(ddof=1)) / math.sqrt(x.size)
    return (m, *clip_interval(m - half, m + half, bounds))


def rate_ci(k: int, n: int) -> tuple[float, float, float]:
    """A rate k / n and its Wilson 95% interval (sound at 0 of n, unlike the
    normal one: there [0, z^2 / (n + z^2)]); all NaN for n = 0."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = k / n
    denom = 1 + Z95**2 / n
    centre = (p + Z95**2 / (2 * n)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else centre - half  # exact at the ends (rounding leaves ~1e-18 otherwise)
    hi = 1.0 if k == n else centre + half
    return (p, *clip_interval(lo, hi, UNIT))


def _sorted_percentile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """The inverted-CDF `q`-th percentile of ascending `values` with integer
    `weights` (a value some step had); NaN when all weights are 0."""
    cum = np.cumsum(weights)
    if cum[-1] == 0:
        return math.nan
    return float(values[np.searchsorted(cum, q / 100 * cum[-1], side="left")])


def pooled_percentile(arrays: list[np.ndarray], q: float = 5.0, bounds: tuple[float, float] = NON_NEGATIVE,
                      samples: int = BOOTSTRAP_SAMPLES, seed: int = BOOTSTRAP_SEED) -> tuple[float, float, float]:
    """The `q`-th percentile of all episodes' steps pooled, with a 95% interval.

    The percentile is the inverted-CDF one (``np.percentile(...,
    method="inverted_cdf")``). The interval is a percentile bootstrap that
    resamples whole episodes (steps within an episode are correlated), seeded
    by `seed`, clipped to `bounds`; NaN below `MIN_BOOTSTRAP_EPISODES`
    non-empty episodes.

    Args:
        arrays: one array of per-step values per episode (empty ones are left out).
        q: the percentile, in [0, 100].
        bounds: the metric's range.
        samples: bootstrap resamples.
        seed: the bootstrap's random seed.

    Returns:
        (percentile, low, high): all NaN with no step; low and high NaN with
        steps from fewer than `MIN_BOOTSTRAP_EPISODES` episodes.
    """
    arrays = [np.asarray(a, float) for a in arrays if len(a)]
    if not arrays:
        return math.nan, math.nan, math.nan
    values = np.concatenate(arrays)
    episode = np.repeat(np.arange(len(arrays)), [len(a) for a in arrays])
    order = np.argsort(values, kind="stable")
    values, episode = values[order], episode[order]
    point = _sorted_percentile(values, np.ones(len(values), np.int64), q)
    n = len(arrays)
    if n < MIN_BOOTSTRAP_EPISODES:
        return point, math.nan, math.nan
    rng = np.random.default_rng(seed)
    draws = [_sorted_percentile(values, np.bincount(rng.integers(n, size=n), minlength=n)[episode], q)
             for _ in range(samples)]
    lo, hi = np.percentile(draws, [50 * (1 - CONFIDENCE), 50 * (1 + CONFIDENCE)])
    return (point, *clip_interval(float(lo), float(hi), bounds))


def pooled_p5_headway(episodes: list[EpisodeMetrics]) -> tuple[float, float, float]:
    """The 5th percentile [s] of the headways of all steps with a leader, pooled
    over `episodes`, with its bootstrap interval (`pooled_percentile`); all NaN
    when an episode has no per-step headways (read back from JSON)."""
    if any(e.headways is None for e in episodes):
        return math.nan, math.nan, math.nan
    return pooled_percentile([e.headways for e in episodes], 5.0, NON_NEGATIVE)


def counts(episodes: list[EpisodeMetrics]) -> dict[str, int]:
    """Episode counts behind the shares: all episodes, those with a leader at
    some step, and those of them whose per-episode p5 headway is below 1 s."""
    p5 = np.array([e.p5_headway for e in episodes], float)
    led = np.isfinite(p5)
    return {"episodes": len(episodes), "episodes_with_leader": int(led.sum()),
            "episodes_p5_headway_below_1s": int((p5[led] < 1.0).sum())}


def summarise(episodes: list[EpisodeMetrics]) -> dict[str, list[float]]:
    """{metric: [value, ci_low, ci_high]} over episodes (see the module docstring)."""
    n = len(episodes)
    col = lambda name: np.array([getattr(e, name) for e in episodes], float)  # noqa: E731
    c = counts(episodes)
    return {
        "collision_rate": list(rate_ci(sum(e.collision for e in episodes), n)),
        "mean_headway_s": list(mean_ci(col("mean_headway"), NON_NEGATIVE)),
        "p5_headway_s": list(mean_ci(col("p5_headway"), NON_NEGATIVE)),  # mean of per-episode p5
        "p5_headway_pooled_s": list(pooled_p5_headway(episodes)),
        "share_episodes_p5_headway_below_1s": list(rate_ci(c["episodes_p5_headway_below_1s"],
                                                           c["episodes_with_leader"])),
        "share_headway_below_1s": list(mean_ci(col("share_headway_below_1s"), UNIT)),
        "min_ttc_s": list(mean_ci(col("min_ttc"), NON_NEGATIVE)),
        "share_episodes_min_ttc_below_3s": list(rate_ci(int((col("min_ttc") < 3.0).sum()), n)),
        "rms_jerk": list(mean_ci(col("rms_jerk"), NON_NEGATIVE)),
        "mean_speed": list(mean_ci(col("mean_speed"), NON_NEGATIVE)),
        "mean_reward": list(mean_ci(col("mean_reward"))),
    }
