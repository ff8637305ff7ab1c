"""How well the forecast band in ``CrossfusorHighway-v0`` covers the ego's own future, as the
predictor gives it (offline) and recalibrated online on the ego's outcomes (``online_window``).

    python benchmarks/env_band.py --predictor crossfusor,crossfusor-ngsim --episodes 20 --seed 100 \
        --json benchmarks/results/env-band.json

The IDM reference driver drives the ego (`envs.drivers.idm_action`) through episodes
``reset(seed=seed + i)``, the same traffic for every predictor; one band per predictor, kept
across the episodes (`crossfusor.diffusion.online.TrackBand`). At 1-5 s it prints how often the
ego's position fell inside the central 90% band, over every outcome and over those of the
second half of the episodes (the band warm by then), beside the offline band on the same
forecasts, and the time the band's own work took per step.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

import envs  # noqa: F401  (registers CrossfusorHighway-v0)
from crossfusor.diffusion.online import LEVEL, check_settings
from envs.drivers import idm_action
from envs.errors import EnvConfigError

FRAMES = [9, 19, 29, 39, 49]  # 1-5 s
HORIZONS = ["1 s", "2 s", "3 s", "4 s", "5 s"]


def measure(predictor: str, episodes: int, seed: int, window: int, min_outcomes: int, samples: int,
            duration: float, progress: bool) -> dict:
    """One predictor's coverage record (see the module docstring)."""
    env = gym.make("CrossfusorHighway-v0", config={"duration": duration},
                   forecast={"predictor": predictor, "num_samples": samples, "online_window": window,
                             "online_min": min_outcomes, "seed": seed})
    track = env.unwrapped.forecaster.online
    spent = [0.0]  # s in the band's own work (its observe and shown)
    for name in ("observe", "shown"):
        def timed(*args, _call=getattr(track, name)):
            start = time.perf_counter()
            try:
                return _call(*args)
            finally:
                spent[0] += time.perf_counter() - start
        setattr(track, name, timed)
    half, t0, steps = None, time.perf_counter(), 0
    for i in tqdm(range(episodes), desc=predictor, disable=not progress, leave=False):
        if i == episodes // 2:
            half = {k: v.copy() for k, v in (("known", track.known), ("shown", track.inside_shown),
                                              ("offline", track.inside_offline))}
        env.reset(seed=seed + i)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(idm_action(env.unwrapped))
            done, steps = term or trunc, steps + 1
    report = track.report(FRAMES)
    idx = np.array(FRAMES)
    late_n = (track.known - half["known"])[idx]
    out = {"predictor": predictor, "episodes": episodes, "seeds": [seed, seed + episodes - 1], "steps": steps,
           "wall_s": time.perf_counter() - t0, "band_ms_per_step": 1e3 * spent[0] / steps, **report}
    for key, name in (("shown", "inside_shown"), ("offline", "inside_offline")):
        hits = (getattr(track, name) - half[key])[idx]
        out[f"{name}_second_half"] = [float(h / n) if n else None for h, n in zip(hits, late_n)]
    out["outcomes_second_half"] = late_n.tolist()
    return out


def table(records: list[dict]) -> str:
    def cells(xs: list) -> str:
        return " | ".join("-" if x is None else f"{x:.2f}" for x in xs)

    lines = [f"| predictor | band | covers at {' | '.join(HORIZONS)} | second half at {' | '.join(HORIZONS)} |",
             "|---|---|" + "---:|" * 10]
    for r in records:
        lines.append(f"| {r['predictor']} | offline | {cells(r['inside_offline'])} | "
                     f"{cells(r['inside_offline_second_half'])} |")
        lines.append(f"| {r['predictor']} | online | {cells(r['inside_shown'])} | "
                     f"{cells(r['inside_shown_second_half'])} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the coverage table (and write the JSON); a bad flag is one line, exit code 2."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--predictor", default="crossfusor,crossfusor-ngsim", help="sampling predictors, comma-separated")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=100, help="episode i is reset(seed=seed + i)")
    p.add_argument("--window", type=int, default=1000, help="outcomes kept per future frame")
    p.add_argument("--min-outcomes", type=int, default=100)
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--duration", type=float, default=40.0, help="episode length [s]")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    torch.manual_seed(args.seed)
    try:
        if args.episodes < 2:
            raise EnvConfigError(f"--episodes must be >= 2 (a first and a second half), got {args.episodes}")
        check_settings(LEVEL, args.window, args.min_outcomes, error=EnvConfigError,
                       names={"window": "--window", "min_outcomes": "--min-outcomes"})
        names = [n for n in args.predictor.split(",") if n]
        if not names:
            raise EnvConfigError(f"--predictor: no predictor in {args.predictor!r}")
        for name in names:  # every setting checked before the first episode
            gym.make("CrossfusorHighway-v0", config={"duration": args.duration},
                     forecast={"predictor": name, "num_samples": args.samples, "online_window": args.window,
                               "online_min": args.min_outcomes}).close()
    except (EnvConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    records = [measure(n, args.episodes, args.seed, args.window, args.min_outcomes, args.samples, args.duration,
                       not args.no_progress) for n in names]
    machine = f"{platform.machine()} {platform.system()}, {os.cpu_count()} cores, the forecaster on 1 torch thread"
    print(f"IDM ego, episodes {args.seed}-{args.seed + args.episodes - 1} ({args.duration:g} s), {args.samples} "
          f"samples, online window {args.window} (from {args.min_outcomes}); {machine}\n")
    print(table(records))
    print("\noutcomes per horizon: " + "; ".join(f"{r['predictor']} {r['outcomes'][0]}-{r['outcomes'][-1]}"
                                               for r in records))
    print("the band's own work per step: " + "; ".join(f"{r['predictor']} {r['band_ms_per_step']:.2f} ms, of "
                                                       f"{1e3 * r['wall_s'] / r['steps']:.1f} ms a step in all"
                                                       for r in records))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": {k: str(v) if isinstance(v, Path) else v
                                                  for k, v in vars(args).items()},
                                         "machine": machine, "records": records}, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
