"""Benchmark forecasters on NGSIM (or rollout) platoon windows.

    python -m crossfusor.benchmark --data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt \\
        --data ../shared/data/ngsim/i80-pairs --split test --models cv,kf,ca,idm,lstm \\
        --seed 0 --json out.json --plot out.png

Prints a markdown table (RMSE at 1-5 s, ADE, FDE in feet, the paper's unit;
ms per window) and, with --json, the full metrics in feet and metres.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from crossfusor.calibration import parse_spec
from crossfusor.errors import CheckpointError, DataError
from crossfusor.loading import load_platoons
from crossfusor.metrics import point_errors, sample_errors, to_feet
from crossfusor.platoon import PlatoonSet
from crossfusor.registry import available, make_predictor
from crossfusor.windows import HORIZONS_S, SPLITS, make_windows, split_windows

LEAK_NOTE = ("LEAKY: the paper's protocol splits overlapping windows at random, so test "
             "windows share up to 79 of 80 frames with training windows")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m crossfusor.benchmark", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", action="append", required=True, metavar="PATH",
                   help="NGSIM file, pair folder or platoon file (repeatable)")
    p.add_argument("--split", choices=SPLITS, default="test",
                   help="test: the test part of the platoon split 70/10/20; val: its val part "
                        "(for choosing models without touching test); all: every window is test; "
                        "paper: random 90/10 window split (leaky)")
    p.add_argument("--models", default="cv,kf,ca,idm,lstm",
                   help=f"comma-separated, from: {', '.join(available())}; a diffusion model "
                        f"takes a sampler after a colon: crossfusor:ddpm, crossfusor:ddim5, "
                        f"crossfusor:ddim10+mu (samples centred on the prior mean), "
                        f"crossfusor:ddim10+samples (on their own mean)")
    p.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH",
                   help="load a learned model instead of fitting it (repeatable)")
    p.add_argument("--samples", type=int, default=20, help="samples per window for sampling models")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split-seed", type=int, default=None,
                   help="seed of the platoon split (default: --seed); a checkpoint trained on "
                        "another split seed saw some of this split's test platoons, and is flagged")
    p.add_argument("--stride", type=int, default=1, help="frames between window starts")
    p.add_argument("--smooth", type=int, default=0,
                   help="centred moving-average window [frames] on raw values (0: raw)")
    p.add_argument("--location", default=None, help="for the NGSIM CSV export: one Location")
    p.add_argument("--max-test-windows", type=int, default=None,
                   help="score a seeded random subset of the test windows")
    p.add_argument("--device", default="auto")
    p.add_argument("--threads", type=int, default=1,
                   help="CPU threads for torch (1 is fastest for these small networks on 2 cores)")
    p.add_argument("--json", type=Path, default=None, metavar="OUT")
    p.add_argument("--plot", type=Path, default=None, metavar="OUT.png")
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def parse_checkpoints(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise SystemExit(f"--checkpoint takes NAME=PATH, got {item!r}")
        out[name] = path
    return out


def run(args: argparse.Namespace) -> dict:
    progress = not args.no_progress
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    ckpts = parse_checkpoints(args.checkpoint)
    for m in models:
        m = m.split(":")[0]
        if m not in available() and m not in ckpts:
            raise SystemExit(f"unknown model '{m}'; known: {', '.join(available())} "
                             f"(or any name given --checkpoint NAME=PATH)")

    t0 = time.perf_counter()
    sets = [load_platoons(d, location=args.location, smooth=args.smooth, progress=progress)
            for d in tqdm(args.data, desc="loading", disable=not progress, leave=False)]
    platoons = PlatoonSet.concat(sets)
    windows = make_windows(platoons, stride=args.stride)
    split_seed = args.seed if args.split_seed is None else args.split_seed
    parts = split_windows(windows, platoons, args.split, seed=split_seed)
    test = parts[scored_part(args.split)]  # the windows scored
    if args.max_test_windows and len(test) > args.max_test_windows:
        rng = np.random.default_rng(args.seed)
        test = test.subset(np.sort(rng.choice(len(test), args.max_test_windows, replace=False)))
    load_s = time.perf_counter() - t0

    result = {
        "unit": "ft", "horizons_s": list(HORIZONS_S), "split": args.split,
        "split_note": LEAK_NOTE if args.split == "paper" else
        ("platoon split 70/10/20 by platoon within each source, seeded"
         if args.split in ("test", "val") else "every window is test"),
        "data": [str(d) for d in args.data], "seed": args.seed, "split_seed": split_seed,
        "stride": args.stride,
        "smoothing": f"moving average {args.smooth} frames" if args.smooth > 1 else "none (raw values)",
        "n_platoons": int(len(np.unique(test.platoon))), "n_windows": int(len(test)),
        "n_platoons_total": len(platoons), "n_windows_train": int(len(parts["train"])),
        "dropped": platoons.dropped, "load_s": load_s, "machine": machine(args.device),
        "models": {},
    }
    forecasts = {}
    history, truth = test.history(), test.future
    source = np.array([platoons[i].source for i in test.platoon])
    in_source = {src: source == src for src in sorted(set(source))} if len(set(source)) > 1 else {}
    for name in tqdm(models, desc="models", disable=not progress, leave=False):
        base, _, sampler = name.partition(":")
        model = make_predictor(base, ckpts.get(base), args.device)
        if sampler:
            set_sampler(model, sampler)
        leak = next(filter(None, (split_leak(getattr(m, "meta", None), args.split, split_seed)
                                  for m in getattr(model, "members", [model]))), None)
        fit_s, fitted = 0.0, "checkpoint" if base in ckpts else "none"
        if base in ("crossfusor", "crossfusor-ngsim", "crossfusor-ngsim-s0") and base not in ckpts:
            fitted = "shipped checkpoint"
        if model.needs_fit and base not in ckpts:
            if len(parts["train"]) == 0:
                if name == "lstm":
                    raise SystemExit(f"{name} needs training windows: give --checkpoint "
                                     f"{name}=PATH or a split with a train part")
                fitted = "defaults (no train split)"
            else:
                t = time.perf_counter()
                model.fit(parts["train"], parts["val"], seed=args.seed, progress=progress)
                fit_s, fitted = time.perf_counter() - t, "train split"
        n_samples = args.samples if model.stochastic else 1
        t = time.perf_counter()
        samples = model.predict(history, num_samples=n_samples, seed=args.seed)
        ms = (time.perf_counter() - t) * 1000 / max(len(test), 1)
        metrics_m = sample_errors(samples, truth)
        entry = to_feet(metrics_m)
        entry.update(ms_per_window=ms, fit_s=fit_s, fitted_on=fitted, metres=metrics_m)
        if in_source:  # the point RMSE [ft] of each source's test windows
            entry["by_source"] = {
                src: {"n_windows": int(mask.sum()),
                      "rmse": to_feet(point_errors(samples[mask].mean(axis=1), truth[mask]))["rmse"]}
                for src, mask in in_source.items()}
        if leak:
            entry["split_warning"] = leak
            print(f"warning: {name}: {leak}", file=sys.stderr)
        if hasattr(model, "sampler") and model.stochastic:
            entry["sampler"] = (f"{model.sampler}, {model.sampler_steps if model.sampler == 'ddim' else model.config.steps} steps"
                                + (", centred on mu" if getattr(model, "centre", "samples") == "prior-mean" else ""))
        result["models"][name] = entry
        forecasts[name] = samples
    if "cv" in result["models"]:
        cv = np.array(result["models"]["cv"]["rmse"])
        for entry in result["models"].values():
            entry["rmse_ratio_cv"] = ratio(entry["rmse"], cv)
            for src, part in entry.get("by_source", {}).items():
                part["rmse_ratio_cv"] = ratio(part["rmse"], result["models"]["cv"]["by_source"][src]["rmse"])
    if args.plot:
        from crossfusor.plots import benchmark_figure

        benchmark_figure(args.plot, test, forecasts, _title(result), seed=args.seed)
    return result


def ratio(rmse: list[float], cv: list[float]) -> list[float | None]:
    return [float(a / b) if b > 0 else None for a, b in zip(rmse, cv)]


def split_leak(meta: dict | None, split: str, split_seed: int) -> str | None:
    """Why a checkpoint's scores on this split are not held-out ones, or None.

    A checkpoint records the split and split seed it trained on (older ones:
    the seed, which was the split seed); another seed of the same split puts
    other platoons in the train part, some of them in this test part."""
    if not meta or meta.get("split") != split or split not in ("test", "paper"):
        return None
    trained = meta.get("split_seed", meta.get("seed"))
    if trained is None or int(trained) == split_seed:
        return None
    return (f"trained on split '{split}' with split seed {trained}, scored on split seed "
            f"{split_seed}: some test windows were training windows (pass --split-seed {trained})")


def set_sampler(model, spec: str) -> None:
    """'ddpm' or 'ddimN' (N steps) on a diffusion model, optionally '+mu' (samples centred
    on the prior mean) or '+samples' (on their own mean); without either, the checkpoint's."""
    if not hasattr(model, "set_sampler"):
        raise SystemExit(f"{model.name} has no sampler to set (got ':{spec}')")
    try:
        sampler, steps, centre = parse_spec(spec, model.config.steps)
    except ValueError as exc:
        raise SystemExit(str(exc)) from exc
    model.set_sampler(sampler, steps)
    if centre:
        model.set_centre(centre)


def machine(device: str) -> str:
    from crossfusor.training import resolve_device

    dev = resolve_device(device)
    gpu = f", {torch.cuda.get_device_name(dev)}" if dev.type == "cuda" else ""
    return (f"{platform.machine()} {platform.processor() or platform.system()}, "
            f"{torch.get_num_threads()} torch threads, device {dev}{gpu}")


def _title(r: dict) -> str:
    split = f"split {r['split']}" + (" (LEAKY window split)" if r["split"] == "paper" else "")
    return (f"{split}, {r['n_windows']} {scored_part(r['split'])} windows from "
            f"{r['n_platoons']} platoons, seed {r['seed']}")


def scored_part(split: str) -> str:
    """Which part of the windows a split scores: 'val' for --split val, else 'test'."""
    return "val" if split == "val" else "test"


def markdown_table(r: dict) -> str:
    hs = " | ".join(f"{h} s" for h in r["horizons_s"])
    lines = [f"| model | {hs} | ADE | FDE | ms/window |",
             "|---|" + "---:|" * (len(r["horizons_s"]) + 3)]
    for name, m in r["models"].items():
        cells = " | ".join(f"{x:.2f}" for x in m["rmse"])
        lines.append(f"| {name} | {cells} | {m['ade']:.2f} | {m['fde']:.2f} | "
                     f"{m['ms_per_window']:.3f} |")
    if any("rmse_ratio_cv" in m for m in r["models"].values()):
        lines += ["", f"| RMSE / CV | {hs} |", "|---|" + "---:|" * len(r["horizons_s"])]
        for name, m in r["models"].items():
            lines.append(f"| {name} | " + " | ".join(
                "n/a" if x is None else f"{x:.3f}" for x in m["rmse_ratio_cv"]) + " |")
        lines += by_source_table(r)
    sampled = {n: m for n, m in r["models"].items() if m.get("min_ade") is not None}
    if sampled:
        at = " / ".join(f"{h:g}" for h in r["horizons_s"])
        lines += ["", f"| sampling model | samples | minADE | minFDE | coverage90 at {at} s |",
                  "|---|---:|---:|---:|---|"]
        for name, m in sampled.items():
            cov = " / ".join(f"{c:.2f}" for c in m["coverage90"])
            lines.append(f"| {name} | {m['samples']} | {m['min_ade']:.2f} | {m['min_fde']:.2f} | {cov} |")
    return "\n".join(lines)


def by_source_table(r: dict) -> list[str]:
    """The lines of the RMSE / CV table per source (after a blank line), grouped by
    source in model order; none when the result has no `by_source` ratios."""
    rows = sorted(((Path(src).name, name, part) for name, m in r["models"].items()
                   for src, part in m.get("by_source", {}).items() if "rmse_ratio_cv" in part),
                  key=lambda t: t[0])
    if not rows:
        return []
    hs = " | ".join(f"{h} s" for h in r["horizons_s"])
    lines = ["", f"| RMSE / CV, by source | windows | {hs} |",
             "|---|---:|" + "---:|" * len(r["horizons_s"])]
    for src, name, part in rows:
        lines.append(f"| {name}, {src} | {part['n_windows']} | " + " | ".join(
            "n/a" if x is None else f"{x:.3f}" for x in part["rmse_ratio_cv"]) + " |")
    return lines


def report(r: dict) -> str:
    head = [
        f"data: {', '.join(r['data'])}",
        f"split: {r['split']} ({r['split_note']}), seed {r['seed']}, stride {r['stride']} frames",
        f"{scored_part(r['split'])}: {r['n_windows']} windows from {r['n_platoons']} platoons "
        f"({r['n_platoons_total']} platoons in all, {r['n_windows_train']} train windows); "
        f"smoothing: {r['smoothing']}",
        f"machine: {r['machine']}",
        f"RMSE per horizon over {scored_part(r['split'])} windows, ADE/FDE over 5 s, all in feet",
        "",
    ]
    return "\n".join(head) + markdown_table(r)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        result = run(args)
    except (DataError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(report(result))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
