"""What a leader forecast is worth to the MPC ACC, from `agents.evaluate --json` files.

    python benchmarks/mpc_value.py benchmarks/results/mpc-fresh-*.json \
        benchmarks/results/acc-fresh-{idm-lagged,pretrained,idm}.json \
        --figure benchmarks/results/mpc-value.png

For every ``mpc:<future>`` file: the leader future's RMSE at 1-5 s (scored
against what the leader then did) beside each control metric; the share of
the oracle's gain over constant speed that each other future gets
((constant-speed - future) / (constant-speed - oracle), per metric); and a
figure of each metric (y, with its 95% interval) against the future's RMSE
averaged over 1-5 s (x), the other drivers as horizontal lines.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

METRICS = [("collision_rate", "collisions"), ("p5_headway_pooled_s", "p5 headway, pooled [s]"),
           ("share_headway_below_1s", "time < 1 s headway"),
           ("share_episodes_min_ttc_below_3s", "episodes min TTC < 3 s"),
           ("rms_jerk", "RMS jerk [m/s^3]"), ("mean_speed", "speed [m/s]")]
MPC = "mpc:"
NAMES = {"idm-lagged": "IDM ego, same car", "idm": "IDM ego, no lag", "pretrained": "shipped SAC agent"}


def future_of(record: dict) -> str | None:
    """The leader future of an MPC driver's record (None for another driver)."""
    agent = record["agent"]
    return agent[len(MPC):] if agent.startswith(MPC) else None


def mean_rmse(record: dict) -> float:
    """The leader future's RMSE [m] averaged over its horizons (1-5 s)."""
    return float(np.mean(list(record["mpc"]["leader_forecast_rmse_m"].values())))


def gap_shares(records: dict[str, dict]) -> dict[str, dict[str, float]]:
    """Per future other than constant-speed and oracle, per metric, the share
    of the oracle's change over constant speed that the future makes (NaN
    where the oracle changes nothing); {} without those two futures."""
    if not {"constant-speed", "oracle"} <= set(records):
        return {}
    cs, oracle = records["constant-speed"]["summary"], records["oracle"]["summary"]
    out = {}
    for name, r in records.items():
        if name in ("constant-speed", "oracle"):
            continue
        shares = {}
        for key, _ in METRICS:
            gain = oracle[key][0] - cs[key][0]
            shares[key] = float("nan") if gain == 0 else (r["summary"][key][0] - cs[key][0]) / gain
        out[name] = shares
    return out


def table(mpcs: dict[str, dict], others: list[dict]) -> str:
    """The markdown table: one row per driver, MPC futures first by RMSE."""
    head = ["driver", "episodes", "leader RMSE 1 / 2 / 3 / 4 / 5 s [m]"] + [label for _, label in METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def row(name: str, r: dict, rmse: str) -> str:
        cells = [name, str(len(r["episodes"])), rmse]
        for key, _ in METRICS:
            m, lo, hi = r["summary"][key]
            fmt = "{:.3f}" if key.startswith(("collision", "share")) else "{:.2f}"
            cells.append(f"{fmt.format(m)} [{fmt.format(lo)}, {fmt.format(hi)}]")
        return "| " + " | ".join(cells) + " |"

    for name, r in sorted(mpcs.items(), key=lambda kv: -mean_rmse(kv[1])):
        rmse = " / ".join(f"{v:.2f}" for v in r["mpc"]["leader_forecast_rmse_m"].values())
        lines.append(row(f"MPC, {name}", r, rmse))
    for r in others:
        lines.append(row(NAMES.get(r["agent"], r["agent"]), r, "-"))
    return "\n".join(lines)


def figure(path: Path, mpcs: dict[str, dict], others: list[dict]) -> None:
    """Each metric against the MPC futures' mean leader RMSE over 1-5 s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    same: dict[str, list[str]] = {}  # futures that drove the same run share one point
    for name, r in mpcs.items():
        same.setdefault(repr((r["summary"], r["mpc"]["leader_forecast_rmse_m"])), []).append(name)
    points = {" = ".join(names): mpcs[names[0]] for names in same.values()}
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    for ax, (key, label) in zip(axes.flat, METRICS):
        for name, r in points.items():
            m, lo, hi = r["summary"][key]
            x = mean_rmse(r)
            ax.errorbar([x], [m], yerr=[[m - lo], [hi - m]], fmt="o", capsize=3)
            ax.annotate(name, (x, m), textcoords="offset points", xytext=(5, 4), fontsize=8)
        for i, r in enumerate(others):
            ax.axhline(r["summary"][key][0], ls="--", lw=1, color=f"C{i + 5}",
                       label=NAMES.get(r["agent"], r["agent"]))
        ax.set_xlabel("leader future's RMSE, mean of 1-5 s [m]")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    if others:
        axes.flat[0].legend(fontsize=8, loc="best")
    n = {len(r["episodes"]) for r in [*mpcs.values(), *others]}
    fig.suptitle(f"What a leader forecast buys the MPC ACC ({'/'.join(map(str, sorted(n)))} episodes; "
                 "95% intervals)", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Print the table and the gap shares; a bad file is one line, exit code 2."""
    from acc_table import read_results  # benchmarks/, the script's own folder

    from crossfusor.errors import DataError

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+")
    p.add_argument("--figure", type=Path, default=None, help="write the figure here (.png)")
    args = p.parse_args(argv)
    try:
        records = read_results(args.files)
        mpcs = {future_of(r): r for r in records if future_of(r) is not None}
        for name, r in mpcs.items():
            if "leader_forecast_rmse_m" not in r.get("mpc", {}):
                raise DataError(f"{r['file']}: mpc:{name} without the leader future's RMSE (rerun agents.evaluate)")
        if not mpcs:
            raise DataError("no mpc:<future> file among them")
    except DataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    others = [r for r in records if future_of(r) is None]
    print(table(mpcs, others))
    shares = gap_shares(mpcs)
    if shares:
        print("\nshare of the oracle's change over constant speed: "
              + "; ".join(f"{name}: " + ", ".join(f"{label} {v:.2f}" for (_, label), v in zip(METRICS, s.values()))
                          for name, s in shares.items()))
    if args.figure:
        figure(args.figure, mpcs, others)
        print(f"wrote {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
