"""The ACC comparison table of RESULTS.md from `agents.evaluate --json` files.

    python benchmarks/acc_table.py benchmarks/results/acc-fresh-*.json

Groups the files by driver kind (the IDM ego; agents by their training
forecast and, where evaluation swapped it, the one they drove with; by
actuator lag, speed cap, TTC features, hard starts and reward in training;
and by shield where used), pools each group's episodes over its training
seeds (and by the traffic, where it had ramped brakes), and prints one row per group (mean and 95% interval over the pooled
episodes, Wilson for rates) and one row per file beneath it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from agents.evaluate import shield_label
from agents.metrics import EpisodeMetrics, summarise

COLUMNS = [("collision_rate", "collisions", "{:.3f}"),
           ("p5_headway_pooled_s", "p5 headway, pooled steps [s]", "{:.2f}"),
           ("p5_headway_s", "p5 headway, mean of episodes [s]", "{:.2f}"),
           ("share_episodes_p5_headway_below_1s", "episodes p5 < 1 s", "{:.2f}"),
           ("mean_headway_s", "mean headway [s]", "{:.2f}"), ("share_headway_below_1s", "time < 1 s headway", "{:.3f}"),
           ("share_episodes_min_ttc_below_3s", "episodes min TTC < 3 s", "{:.2f}"),
           ("rms_jerk", "RMS jerk [m/s^3]", "{:.2f}"), ("mean_speed", "speed [m/s]", "{:.2f}"),
           ("mean_reward", "reward/step", "{:.3f}")]


def cell(v: list[float], fmt: str) -> str:
    if v is None:
        return "-"
    m, lo, hi = v
    return fmt.format(m) if lo != lo else f"{fmt.format(m)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def read_results(paths: list[str]) -> list[dict]:
    """Every file's JSON, each with its "file" name; a DataError for a missing or unreadable one."""
    from crossfusor.errors import DataError

    out = []
    for p in paths:
        if not Path(p).is_file():
            raise DataError(f"{p}: no such file")
        try:
            r = json.loads(Path(p).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise DataError(f"{p}: not a readable JSON file ({exc})") from None
        if not isinstance(r, dict) or not {"agent", "forecast", "episodes", "summary"} <= set(r):
            raise DataError(f"{p}: not an agents.evaluate --json file")
        r["file"] = Path(p).name
        out.append(r)
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the table of the files in `argv`; a missing or unreadable file is one line, exit code 2."""
    from crossfusor.errors import DataError

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", metavar="FILE", help="agents.evaluate --json files")
    args = p.parse_args(argv)
    try:
        results = read_results(args.files)
    except DataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    groups: dict[str, list[dict]] = {}
    for r in results:
        key = {"idm": "IDM ego", "idm-lagged": "IDM ego on the agent's car"}.get(
            r["agent"], f"SAC, forecast {r['forecast']}")
        if r.get("trained_forecast", r["forecast"]) != r["forecast"]:  # driven with other forecasts than its own
            key = f"SAC trained on {r['trained_forecast']} forecasts, driven with {r['forecast']}"
        if r.get("forecast_leader"):
            key += " (the leader forecast too)"
        if r.get("action_smoothing"):
            key += f", actuator lag {r['action_smoothing']:g}"
        if r.get("speed_cap"):
            key += f", speed cap {r['speed_cap']:g} m/s"
        if r.get("brake_headroom"):
            key += f", brake headroom {r['brake_headroom']:g} m/s^2"
        if r.get("ttc_features"):
            key += ", TTC features"
        if r.get("trained_hard_starts"):
            key += f", hard starts {r['trained_hard_starts']:g}"
            if r.get("trained_hard_start_mix"):
                key += " (jam, open, close " + ":".join(f"{w:g}" for w in r["trained_hard_start_mix"]) + ")"
            key += " in training"
        if r.get("trained_reward"):
            key += ", trained on reward " + ", ".join(f"{k}={v:g}" for k, v in r["trained_reward"].items())
        if r.get("trained_demos"):
            key += f", {r['trained_demos']} IDM demonstration steps"
        if r.get("trained_brake_ramp"):
            key += f", trained on brakes ramped over {r['trained_brake_ramp']:g} s"
        if r.get("shield"):
            key += ", " + shield_label(r["shield"])
        if r.get("brake_ramp"):
            key += f"; traffic: brakes ramped over {r['brake_ramp']:g} s"
        groups.setdefault(key, []).append(r)
    seeds = {(r["seed"], len(r["episodes"]), r.get("duration")) for g in groups.values() for r in g}
    print(f"evaluation episodes (seed of the first, count, duration): {sorted(seeds, key=str)}\n")
    print("| driver | episodes | " + " | ".join(c[1] for c in COLUMNS) + " |")
    print("|---|---:|" + "---:|" * len(COLUMNS))
    for key, runs in groups.items():
        pooled = [EpisodeMetrics(**e) for r in runs for e in r["episodes"]]
        # one file: its own summary, which has the pooled-step p5 (per-step headways are not saved)
        s = runs[0]["summary"] if len(runs) == 1 else summarise(pooled)
        print(f"| **{key}** (all) | {len(pooled)} | " + " | ".join(cell(s.get(c), f) for c, _, f in COLUMNS) + " |")
        if len(runs) > 1:
            for r in runs:
                print(f"| {r['file']} | {len(r['episodes'])} | "
                      + " | ".join(cell(r["summary"].get(c), f) for c, _, f in COLUMNS) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
