"""Paired comparison of two ACC drivers on the same evaluation episodes.

    python benchmarks/acc_paired.py \
        --a benchmarks/acc-shipped/crossfusor-headroom-s{0,1,2}-200.json \
        --b benchmarks/acc-shipped/none-headroom-s{0,1,2}-200.json --seed 0

`acc_table.py` gives each driver its own interval, pooling its seeds' episodes
as if they were independent. They are not: every driver meets the same
traffic (episode i is ``reset(seed=seed + i)``), and the seeds of one kind
share it too. This script compares A with B episode by episode, which removes
the traffic's own spread from the difference, and says how much of what is
left is the training seed's.

For each metric it prints mean(A) - mean(B) over all seeds and episodes, and
two 95% percentile bootstrap intervals of that difference:
- over episodes: the episodes are resampled (the same ones for A and B), the
  trained agents held fixed. Says whether these agents differ on this traffic.
- over episodes and seeds: the seeds of A and of B are resampled as well, each
  on its own. Says whether the training recipes differ; with 3 seeds a side it
  is coarse, and it is the one to quote for "A's recipe beats B's".

Rates (collision, minimum TTC under 3 s) are differences of shares of
episodes. Episodes where a metric is not finite (no leader all episode:
infinite headway) are left out of that metric's means, and counted.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

METRICS = [  # (label, from one episode's dict, format)
    ("collision", lambda e: float(e["collision"]), "{:+.3f}"),
    ("episodes min TTC < 3 s", lambda e: float(e["min_ttc"] < 3.0), "{:+.3f}"),
    ("time < 1 s headway", lambda e: e["share_headway_below_1s"], "{:+.4f}"),
    ("p5 headway [s]", lambda e: e["p5_headway"], "{:+.3f}"),
    ("mean headway [s]", lambda e: e["mean_headway"], "{:+.3f}"),
    ("RMS jerk [m/s^3]", lambda e: e["rms_jerk"], "{:+.3f}"),
    ("speed [m/s]", lambda e: e["mean_speed"], "{:+.3f}"),
    ("reward/step", lambda e: e["mean_reward"], "{:+.4f}"),
]


def load(paths: list[str]) -> tuple[list[dict], tuple]:
    """The runs, and the evaluation episodes they share (first seed, count, duration)."""
    runs, shared = [], None
    for p in paths:
        try:
            r = json.loads(Path(p).read_text())
            episodes = (r["seed"], len(r["episodes"]), r.get("duration"))
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise SystemExit(f"{p}: not an agents.evaluate --json file ({err})")
        if shared is None:
            shared = (episodes, p)
        elif episodes != shared[0]:
            raise SystemExit(f"{p}: evaluation episodes (first seed, count, duration) {episodes} differ from "
                             f"{shared[1]}'s {shared[0]}; a paired comparison needs the same traffic")
        runs.append(r)
    return runs, shared


def table(runs: list[dict], metric) -> np.ndarray:
    """[seeds, episodes] of one metric; NaN where it is not finite."""
    x = np.array([[metric(e) for e in r["episodes"]] for r in runs], float)
    x[~np.isfinite(x)] = np.nan
    return x


def paired(a: np.ndarray, b: np.ndarray, resamples: int, rng: np.random.Generator) -> dict:
    """mean(a) - mean(b) and its two bootstrap intervals; a, b are [seeds, episodes]."""
    n = a.shape[1]
    diff = float(np.nanmean(a) - np.nanmean(b))
    ep = rng.integers(n, size=(resamples, n))
    sa = rng.integers(a.shape[0], size=(resamples, a.shape[0]))
    sb = rng.integers(b.shape[0], size=(resamples, b.shape[0]))
    with warnings.catch_warnings():  # an all-NaN resample warns; nanpercentile leaves it out
        warnings.simplefilter("ignore", RuntimeWarning)
        # over episodes: every seed kept, the episodes resampled alike for A and B
        d_ep = np.nanmean(a[:, ep], axis=(0, 2)) - np.nanmean(b[:, ep], axis=(0, 2))
        # over episodes and seeds: each side's seeds resampled as well
        a_s = a[sa[:, :, None], ep[:, None, :]]  # [resamples, seeds, episodes]
        b_s = b[sb[:, :, None], ep[:, None, :]]
        d_both = np.nanmean(a_s, axis=(1, 2)) - np.nanmean(b_s, axis=(1, 2))
    lo_e, hi_e = np.nanpercentile(d_ep, [2.5, 97.5])
    lo_b, hi_b = np.nanpercentile(d_both, [2.5, 97.5])
    return {"diff": diff, "episodes": (float(lo_e), float(hi_e)), "episodes_and_seeds": (float(lo_b), float(hi_b)),
            "left_out": int(np.isnan(a).sum() + np.isnan(b).sum())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", nargs="+", required=True, help="agents.evaluate --json files of driver A, one per seed")
    ap.add_argument("--b", nargs="+", required=True, help="the same for driver B, on the same episodes")
    ap.add_argument("--resamples", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0, help="the bootstrap's seed")
    args = ap.parse_args(argv)
    a_runs, a_shared = load(args.a)
    b_runs, b_shared = load(args.b)
    if a_shared[0] != b_shared[0]:
        raise SystemExit(f"{b_shared[1]}: evaluation episodes {b_shared[0]} differ from {a_shared[1]}'s "
                         f"{a_shared[0]}; a paired comparison needs the same traffic")
    rng = np.random.default_rng(args.seed)
    first, count, _ = a_shared[0]
    print(f"A: {', '.join(Path(p).name for p in args.a)}\nB: {', '.join(Path(p).name for p in args.b)}")
    print(f"episodes {first}-{first + count - 1}, {len(a_runs)} seeds of A and {len(b_runs)} of B; "
          f"{args.resamples} bootstrap resamples, seed {args.seed}\n")
    print("| metric | A - B | 95% over episodes | 95% over episodes and seeds |")
    print("|---|---:|---:|---:|")
    for label, metric, fmt in METRICS:
        r = paired(table(a_runs, metric), table(b_runs, metric), args.resamples, rng)
        iv = lambda lo_hi: f"[{fmt.format(lo_hi[0])}, {fmt.format(lo_hi[1])}]"  # noqa: E731
        note = f" ({r['left_out']} not finite, left out)" if r["left_out"] else ""
        print(f"| {label}{note} | {fmt.format(r['diff'])} | {iv(r['episodes'])} | {iv(r['episodes_and_seeds'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
