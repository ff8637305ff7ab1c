"""Does the forecast's step-to-step jitter make a forecast agent's ride rough?

    python benchmarks/forecast_jitter.py --agent pretrained --episodes 20 --seed 200 \
        --json benchmarks/acc-shipped/forecast-jitter.json

Drives one trained forecast agent over the same episodes (episode i is
``reset(seed=seed + i)``) with its forecasts made three ways:

- trained: as it was trained (fresh sample noise for every forecast, the
  predictor run every 3 steps and re-based in between);
- refresh-1: the predictor run at every step, nothing re-based;
- cv: constant-velocity forecasts in place of the agent's own kind (no noise
  at all; a different forecast, so it also says how much the agent needs its
  predictor).

For each it prints the step-to-step change of the forecast gap row (median of
|change| over all steps, in m, at a few horizons: a leader change makes a jump
at every horizon, which the median passes over), and the agent's RMS jerk and
collisions, with each episode's jerk paired against the trained way (mean
difference and its normal 95% interval over episodes).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from agents.evaluate import load_driver, make_agent_env, metrics_of, trained_forecast
from agents.metrics import mean_ci
from envs.episode import run_episode

VARIANTS = {"trained": {}, "refresh-1": {"refresh_every": 1}, "cv": {"predictor": "cv"}}
SHOWN_HORIZONS_S = (1.0, 3.0, 5.0)


def drive(agent: str, kind: str, variant: str, episodes: int, seed: int, progress: bool,
          duration: float | None = None) -> dict:
    forecast = {"predictor": kind, "seed": seed} | VARIANTS[variant]
    env = make_agent_env(agent, forecast, {"duration": duration} if duration else None)
    fc = env.unwrapped.forecaster
    policy = load_driver(agent, env)
    gap_rows, jerk, collisions = [], [], 0
    for i in tqdm(range(episodes), desc=variant, disable=not progress):
        seen = []

        def watched(obs):
            seen.append(fc.unflatten(obs["forecast"])[2])  # the gap row [H]
            return policy(obs)

        m = metrics_of(run_episode(env, watched, seed + i))
        gap_rows.append(np.abs(np.diff(np.array(seen), axis=0)))
        jerk.append(m.rms_jerk)
        collisions += m.collision
    env.close()
    change = np.concatenate(gap_rows)  # [steps, H]
    shown = shown_horizons(fc.horizons_s)
    return {"forecast": forecast, "collisions": collisions, "rms_jerk": jerk,
            "median_gap_change_m": {f"{h:g}": float(np.median(change[:, c])) for h, c in shown.items()}}


def shown_horizons(horizons_s) -> dict[float, int]:
    """The forecaster's horizons nearest to SHOWN_HORIZONS_S -> their column (a
    forecaster with other horizons than the default's is shown at its own)."""
    h = np.asarray(horizons_s, dtype=float)
    cols = sorted({int(np.argmin(np.abs(h - want))) for want in SHOWN_HORIZONS_S})
    return {float(h[c]): c for c in cols}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--agent", default="pretrained", help="a forecast agent: pretrained or an SB3 .zip")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=200, help="the first episode's seed")
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, of {', '.join(VARIANTS)}")
    ap.add_argument("--duration", type=float, help="episode length [s] (default: the env's)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    kind = trained_forecast(args.agent)
    if kind == "none":
        raise SystemExit(f"{args.agent}: trained without forecasts; there is no forecast to vary")
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown or "trained" not in variants:
        raise SystemExit(f"--variants {args.variants}: pick from {', '.join(VARIANTS)}, 'trained' among them")
    t0 = time.perf_counter()
    out = {v: drive(args.agent, kind, v, args.episodes, args.seed, not args.no_progress, args.duration)
           for v in variants}
    base = np.array(out["trained"]["rms_jerk"])
    print(f"{args.agent} (trained with {kind} forecasts), episodes {args.seed}-{args.seed + args.episodes - 1}\n")
    shown = next(iter(out.values()))["median_gap_change_m"]
    print("| forecasts | median gap-row change per step at " + " / ".join(shown)
          + " s [m] | collisions | RMS jerk [m/s^3] | jerk minus trained's, paired |")
    print("|---|---:|---:|---:|---:|")
    for v, r in out.items():
        j = np.array(r["rms_jerk"])
        d = mean_ci(j - base)
        r["jerk_minus_trained"] = list(d)
        paired = "-" if v == "trained" else f"{d[0]:+.3f} [{d[1]:+.3f}, {d[2]:+.3f}]"
        print(f"| {v} | " + " / ".join(f"{x:.3f}" for x in r["median_gap_change_m"].values())
              + f" | {r['collisions']} | {j.mean():.3f} | {paired} |")
    if args.json:
        args.json.write_text(json.dumps({"agent": args.agent, "forecast": kind, "seed": args.seed,
                                         "episodes": args.episodes, "wall_s": time.perf_counter() - t0,
                                         "variants": out}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
