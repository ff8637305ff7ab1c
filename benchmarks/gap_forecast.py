"""How well does the forecast gap row foretell the gap an agent will have?

    python benchmarks/gap_forecast.py --episodes 10 --seed 200 --json benchmarks/acc-shipped/gap-forecast.json

Drives the IDM ego over the same episodes (episode i is ``reset(seed=seed + i)``)
in one env per forecast kind, in lock step (the forecasts do not touch the
traffic, and the ego's positions are checked to stay equal), and scores the
forecast gap row (row 2: the gap to the current leader h seconds ahead) against
the gap the ego then had to that same leader, at each horizon:

- cv: the ego and the leader at constant speed (what the state already says);
- crossfusor: the ego forecast by Crossfusor, the leader at constant speed
  (how every forecast agent so far was trained);
- crossfusor-leader: both forecast by Crossfusor (``forecast_leader``): the
  leader's forecast conditions on the leader's own leader, whom the ego's state
  does not see.

Steps count where the forecast was valid with a full recorded history and, at
t + h, the ego was in the same lane behind the same leader. The same scores
are also given over the steps with braking ahead alone (``braking``: the
leader, still the ego's leader 3 s later, is then at least 3 m/s slower),
the few steps that collisions and near-misses come from, and over those split
by whether a braking event of the env's traffic was already under way at the
forecast (``under_way``: the leader or the leader's own leader was braking;
what a forecast could have seen) or was still to come (``to_come``: braking
events start at random, so no history foretells them). Prints the RMSE [m]
and the mean error (forecast minus outcome) per horizon, and how much of it the
leader's part explains: the RMSE of the leader's forecast displacement alone
(the leader's own future, whatever the ego does).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

import envs  # noqa: F401  (registers the env)
from envs.drivers import idm_action

BRAKE_WITHIN, BRAKE_DROP = 30, 3.0  # "braking ahead": the leader >= 3 m/s slower 30 steps (3 s) later
KINDS = {"cv": {"predictor": "cv"}, "crossfusor": {"predictor": "crossfusor"},
         "crossfusor-leader": {"predictor": "crossfusor", "forecast_leader": True}}


def brake_under_way(env) -> bool:
    """Whether the ego's leader, or that leader's own leader, is in a braking event now."""
    road = env.road
    lead = road.neighbour_vehicles(env.vehicle, env.vehicle.lane_index)[0]
    if lead is None:
        return False
    if env.is_braking(lead):
        return True
    ahead = road.neighbour_vehicles(lead, lead.lane_index)[0] if lead.lane_index else None
    return ahead is not None and env.is_braking(ahead)


def drive(kinds: list[str], episodes: int, seed: int, config: dict | None = None,
          progress: bool = True, predictor: str = "crossfusor") -> dict:
    """Per kind, per horizon: forecast and outcome of the gap [m] and of the
    leader's displacement [m], over the steps that count. `predictor` (a registry
    name or a checkpoint) is the one the crossfusor kinds forecast with."""
    def forecast(k: str) -> dict:
        f = {**KINDS[k], "seed": seed}
        return f | {"predictor": predictor} if f["predictor"] == "crossfusor" else f

    made = {k: gym.make("CrossfusorHighway-v0", config=config, forecast=forecast(k)) for k in kinds}
    fc0 = made[kinds[0]].unwrapped.forecaster
    horizons = fc0.horizon_index + 1  # [frames]
    pairs = {k: {"gap": [], "gap_true": [], "lead": [], "lead_true": [], "braking": [], "under_way": []}
             for k in kinds}
    for i in tqdm(range(episodes), desc="episodes", disable=not progress):
        logs = {k: [] for k in kinds}
        under_way: list[bool] = []  # a brake under way at the ego's leader or its leader, per step
        obs = {k: e.reset(seed=seed + i)[0] for k, e in made.items()}
        done = False
        while not done:
            ref = made[kinds[0]].unwrapped
            action = idm_action(ref)
            under_way.append(brake_under_way(ref))
            for k, e in made.items():
                base = e.unwrapped
                if not np.allclose(base.vehicle.position, ref.vehicle.position):
                    raise RuntimeError(f"episode {seed + i}: the {k} env's traffic parted from the "
                                       f"{kinds[0]} env's; the comparison needs the same traffic")
                got = base.forecaster.last_platoon  # what obs[k]'s forecast was made from
                facts = None if got is None else got[1]
                row = base.forecaster.unflatten(obs[k]["forecast"])
                ok = facts is not None and facts["has_leader"] and facts["history_filled"] >= 1.0
                # the leader's displacement forecast: row 2 gap = gap + lead - ego displacement
                logs[k].append(None if not ok else {
                    "key": facts["key"], "gap": facts["gap"], "lead_s": facts["s_now"] + facts["gap"],
                    "lead_v": facts["leader_speed"],
                    "gap_row": row[2].copy(), "lead_row": row[2] - facts["gap"] + row[0]})
            stepped = {k: e.step(action) for k, e in made.items()}
            obs = {k: r[0] for k, r in stepped.items()}
            done = any(r[2] or r[3] for r in stepped.values())
        for k in kinds:
            log = logs[k]
            for t, now in enumerate(log):
                if now is None:
                    continue
                ahead = log[t + BRAKE_WITHIN] if t + BRAKE_WITHIN < len(log) else None
                braking = bool(ahead is not None and ahead["key"] == now["key"]
                               and now["lead_v"] - ahead["lead_v"] >= BRAKE_DROP)
                for j, h in enumerate(horizons):
                    later = log[t + h] if t + h < len(log) else None
                    if later is None or later["key"] != now["key"]:
                        continue
                    p = pairs[k]
                    p["gap"].append((j, now["gap_row"][j]))
                    p["gap_true"].append(later["gap"])
                    p["lead"].append((j, now["lead_row"][j]))
                    p["lead_true"].append(later["lead_s"] - now["lead_s"])
                    p["braking"].append(braking)
                    p["under_way"].append(under_way[t])
    for e in made.values():
        e.close()
    horizons_s = [float(h) for h in fc0.horizons_s]
    out = {}
    for k, p in pairs.items():
        idx = np.array([j for j, _ in p["gap"]], dtype=int)
        brake = np.array(p["braking"], dtype=bool)
        seen = np.array(p["under_way"], dtype=bool)
        parts = {"": np.ones_like(brake), "_braking": brake, "_braking_under_way": brake & seen,
                 "_braking_to_come": brake & ~seen}
        rows = {}
        for name in ("gap", "lead"):
            err = np.array([v for _, v in p[name]]) - np.array(p[name + "_true"])
            for suffix, keep in parts.items():
                sel = [keep & (idx == j) for j in range(len(horizons_s))]
                rows[name + suffix] = {
                    "rmse_m": [float(np.sqrt(np.mean(err[m] ** 2))) if m.any() else None for m in sel],
                    "bias_m": [float(np.mean(err[m])) if m.any() else None for m in sel]}
        for suffix, keep in parts.items():  # steps scored: n, n_braking, ...
            rows["n" + suffix] = [int(np.sum(keep & (idx == j))) for j in range(len(horizons_s))]
        out[k] = rows
    return {"horizons_s": horizons_s, "kinds": out}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=200, help="the first episode's seed")
    ap.add_argument("--kinds", default=",".join(KINDS), help=f"comma-separated, of {', '.join(KINDS)}")
    ap.add_argument("--duration", type=float, help="episode length [s] (default: the env's)")
    ap.add_argument("--brake-ramp", type=float, default=0.0, metavar="T",
                    help="traffic whose braking events build up over T s (env config brake_ramp)")
    ap.add_argument("--predictor", default="crossfusor",
                    help="what the crossfusor kinds forecast with: a model name or a checkpoint "
                         "(default: the shipped default checkpoint)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    kinds = args.kinds.split(",")
    if not kinds or any(k not in KINDS for k in kinds):
        raise SystemExit(f"--kinds {args.kinds}: pick from {', '.join(KINDS)}")
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    config = ({"duration": args.duration} if args.duration else {}) | (
        {"brake_ramp": args.brake_ramp} if args.brake_ramp else {})
    res = drive(kinds, args.episodes, args.seed, config or None, not args.no_progress, args.predictor)
    res.update(predictor=args.predictor, seed=args.seed, episodes=args.episodes, duration=args.duration,
               brake_ramp=args.brake_ramp, wall_s=time.perf_counter() - t0)
    hs = res["horizons_s"]
    shown = [j for j, h in enumerate(hs) if h in (1.0, 2.0, 3.0, 4.0, 5.0)] or list(range(len(hs)))
    print(f"IDM ego, episodes {args.seed}-{args.seed + args.episodes - 1}"
          + (f", brakes ramped over {args.brake_ramp:g} s" if args.brake_ramp else "")
          + (f", crossfusor kinds forecast with {args.predictor}" if args.predictor != "crossfusor" else "")
          + ": the forecast gap row against the gap then had to the same leader\n")
    head = " | ".join(f"{hs[j]:g} s" for j in shown)
    def fmt(r: dict, j: int) -> str:
        return "-" if r["rmse_m"][j] is None else f"{r['rmse_m'][j]:.2f} ({r['bias_m'][j]:+.2f})"

    for name, what in (("gap", "gap row"), ("lead", "the leader's displacement"),
                       ("gap_braking", "gap row, braking ahead"),
                       ("lead_braking", "the leader's displacement, braking ahead")):
        print(f"| {what}: RMSE [m] (mean error) | {head} |\n|---|" + "---:|" * len(shown))
        for k, r in res["kinds"].items():
            print(f"| {k} | " + " | ".join(fmt(r[name], j) for j in shown) + " |")
        print()
    j5 = shown[-1]
    print(f"| braking ahead at {hs[j5]:g} s: RMSE [m] (mean error) | gap row, brake under way | "
          "gap row, brake to come | leader, brake under way | leader, brake to come |\n"
          "|---|---:|---:|---:|---:|")
    for k, r in res["kinds"].items():
        print(f"| {k} | " + " | ".join(fmt(r[f"{n}_braking_{w}"], j5) for n in ("gap", "lead")
                                      for w in ("under_way", "to_come")) + " |")
    print()
    print("steps scored per horizon: " + ", ".join(f"{k} {r['n'][shown[0]]}-{r['n'][shown[-1]]}"
                                                    for k, r in res["kinds"].items())
          + "; with braking ahead: " + ", ".join(f"{k} {r['n_braking'][shown[0]]}-{r['n_braking'][shown[-1]]}"
                                                  for k, r in res["kinds"].items())
          + f"; of those at {hs[shown[-1]]:g} s, a brake under way ahead at the forecast: "
          + ", ".join(f"{k} {r['n_braking_under_way'][shown[-1]]}" for k, r in res["kinds"].items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
