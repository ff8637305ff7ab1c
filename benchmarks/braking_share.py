"""How many forecast windows of a platoon source hold a braking event?

    python benchmarks/braking_share.py ../shared/data/ngsim/i80-pairs runs/rollouts-brake.npz

For each source (an NGSIM file or folder, or a rollout platoon file) it cuts the
80-frame windows (stride 1) and counts those in which the leader's, and the
study vehicle's, speed falls by at least 3 m/s (and 5 m/s) below its last
observed speed within the 5 s forecast: the events that `gap_forecast.py`'s
"braking ahead" rows are about. Nothing here is random; `--seed` is taken for
the project's uniform command line and recorded.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from crossfusor import load_platoons, make_windows
from crossfusor.data.windows import HIST, PlatoonWindows

ROLES = {"leader": 0, "study": 1}
DROPS = (3.0, 5.0)  # [m/s]


def braking_share(windows: PlatoonWindows, role: str, drop: float) -> float:
    """Share of windows whose `role` vehicle is `drop` m/s or more below its last
    observed speed at some frame of the forecast."""
    if len(windows) == 0:
        return float("nan")
    v = windows.v[:, ROLES[role]]
    fall = v[:, HIST - 1] - v[:, HIST:].min(axis=1)
    return float(np.mean(fall >= drop))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sources", nargs="+", type=Path, help="NGSIM files or folders, or rollout .npz files")
    ap.add_argument("--seed", type=int, default=0, help="recorded only: nothing here is random")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rows = {}
    print("| source | windows | leader -3 m/s | leader -5 m/s | study -3 m/s | study -5 m/s |")
    print("|---|---:|---:|---:|---:|---:|")
    for src in args.sources:
        if not src.exists():
            raise SystemExit(f"{src}: no such file or folder")
        w = make_windows(load_platoons(src, progress=False))
        rows[str(src)] = {"windows": len(w), **{f"{role}_drop{d:g}": braking_share(w, role, d)
                                                 for role in ROLES for d in DROPS}}
        r = rows[str(src)]
        print(f"| {src.name} | {len(w)} | " + " | ".join(f"{r[f'{role}_drop{d:g}']:.3f}" for role in ROLES
                                                        for d in DROPS) + " |")
    if args.json:
        args.json.write_text(json.dumps({"seed": args.seed, "sources": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
