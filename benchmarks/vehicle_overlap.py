"""How often a test window's vehicles drive, at the same moment, in a train platoon,
and whether models score differently on the windows that do.

    python benchmarks/vehicle_overlap.py --models cv,regressor-ens4 \\
        --checkpoint regressor-ens4=runs/regressor-pairs.pt+runs/regressor-pairs-s1.pt \\
        --seed 0 --json benchmarks/vehicle-overlap.json

The platoon split keeps every window of a platoon on one side, but the raw rows
chain platoons: a test platoon's study vehicle can be, at the same frames, the
leader or follower of a train platoon. It is never a train platoon's study vehicle
at those frames (a vehicle has one leader at a time), so no training target is a
test target; but its positions are training *inputs*. This splits the test windows
into those none of whose three vehicles is in a train platoon at any of the
window's 80 frames ("clean") and the rest ("touched"), and scores each model on
both; `--split`, `--split-seed` and the data are the benchmark's (platoon split,
seed 0, both shared sources, raw values).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from crossfusor import PlatoonSet, load_platoons, make_windows, split_windows  # noqa: E402
from crossfusor.benchmark import parse_checkpoints, ratio  # noqa: E402
from crossfusor.metrics import point_errors, to_feet  # noqa: E402
from crossfusor.registry import make_predictor  # noqa: E402
from crossfusor.windows import HORIZONS_S, WINDOW  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "ngsim"
DATA = [SHARED / "us101-0750am-0805am-first65535rows.txt", SHARED / "i80-pairs"]


def touched_windows(platoons: PlatoonSet, windows, train_platoons: np.ndarray) -> np.ndarray:
    """[N] bool: a vehicle of the window is in a train platoon at one of its frames."""
    busy = platoons.vehicle_frames(train_platoons)
    out = np.zeros(len(windows), dtype=bool)
    for k, (i, s) in enumerate(zip(windows.platoon, windows.start)):
        p = platoons[int(i)]
        a, b = p.first_frame + int(s), p.first_frame + int(s) + WINDOW
        out[k] = any(lo < b and a < hi for vid in p.vehicle_ids
                     for lo, hi in busy.get((p.location, vid), []))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", action="append", default=None, metavar="PATH",
                   help="NGSIM file or pair folder (repeatable; default: both shared sources)")
    p.add_argument("--split", choices=("test", "val"), default="test")
    p.add_argument("--split-seed", type=int, default=0)
    p.add_argument("--models", default="cv")
    p.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH")
    p.add_argument("--samples", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)

    data = args.data or [str(d) for d in DATA]
    platoons = PlatoonSet.concat([load_platoons(d, progress=False) for d in data])
    parts = split_windows(make_windows(platoons), platoons, "test", args.split_seed)
    test = parts[args.split]
    touched = touched_windows(platoons, test, np.unique(parts["train"].platoon))
    source = np.array([Path(platoons[int(i)].source).name for i in test.platoon])
    groups = {"all": np.ones(len(test), bool), "clean": ~touched, "touched": touched}
    for src in sorted(set(source.tolist())):  # the sources differ in kind: compare within one
        groups[f"{src} clean"] = ~touched & (source == src)
        groups[f"{src} touched"] = touched & (source == src)
    counts = {g: int(m.sum()) for g, m in groups.items()}
    print(f"{args.split} windows: {len(test)}; touched by a train platoon's vehicle: "
          f"{int(touched.sum())} ({touched.mean():.1%}); {counts}")

    ckpts = parse_checkpoints(args.checkpoint)
    history, truth = test.history(), test.future
    rmse: dict[str, dict[str, list[float]]] = {}
    for name in [m.strip() for m in args.models.split(",") if m.strip()]:
        model = make_predictor(name, ckpts.get(name), "cpu")
        if model.needs_fit and name not in ckpts:
            model.fit(parts["train"], parts["val"], seed=args.seed, progress=False)
        n = args.samples if model.stochastic else 1
        point = model.predict(history, num_samples=n, seed=args.seed).mean(axis=1)
        rmse[name] = {g: to_feet(point_errors(point[m], truth[m]))["rmse"] for g, m in groups.items()
                      if m.any()}
        print(f"{name}: done", file=sys.stderr)
    hs = " | ".join(f"{h} s" for h in HORIZONS_S)
    print(f"\n| model, windows | n | {hs} |\n|---|---:|" + "---:|" * len(HORIZONS_S))
    ratios = {}
    for name, by in rmse.items():
        for g, r in by.items():
            ratios.setdefault(name, {})[g] = ratio(r, rmse["cv"][g]) if "cv" in rmse else None
            cells = " | ".join(f"{x:.3f}" for x in ratios[name][g]) if "cv" in rmse else \
                " | ".join(f"{x:.2f} ft" for x in r)
            print(f"| {name}, {g} | {int(groups[g].sum())} | {cells} |")
    print("\n(ratios of RMSE to CV's on the same windows)" if "cv" in rmse else "")
    if args.json:
        args.json.write_text(json.dumps({
            "data": data, "split": args.split, "split_seed": args.split_seed, "seed": args.seed,
            "samples": args.samples, "n_windows": len(test), "n_touched": int(touched.sum()),
            "counts": counts, "rmse_ft": rmse, "rmse_ratio_cv": ratios,
            "horizons_s": list(HORIZONS_S)}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
