"""Post-hoc calibration of Crossfusor's sample spread on the validation split.

Diffusion samples here come out under-dispersed (the central 90% band of the
raw samples covers the truth about half the time; benchmarks/RESULTS.md).
Calibration widens (or narrows) the samples around their mean, per future
frame: x' = mean + s_t (x - mean), with s_t the smallest factor that makes the
central 90% band cover 90% of the validation windows. It changes no point
forecast (the mean), only the spread. The factors depend on the sampler and on
where the samples are centred, so one set is fitted per sampler spec ("ddim10",
"ddpm", "ddim10+mu" for samples centred on the prior mean, ...) and stored in the
checkpoint; a sampler without factors is left as it samples. `--centre` also
stores the centre the checkpoint samples with by default.

    python -m crossfusor.diffusion.calibration --checkpoint runs/crossfusor.pt --seed 0 \\
        --data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt \\
        --data ../shared/data/ngsim/i80-pairs
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from crossfusor.data.augment import Augmentation, perturb_scored
from crossfusor.data.windows import PlatoonWindows
from crossfusor.dictconfig import parse_rising
from crossfusor.diffusion.bands import BAND, fit_band, roughness
from crossfusor.errors import CheckpointError, ConfigError, DataError


def fit_spread_scale(samples: np.ndarray, truth: np.ndarray, band: float = BAND) -> np.ndarray:
    """samples [N, S, 50], truth [N, 50] -> s [50], per frame.

    For each window the smallest s putting the truth inside the scaled band is
    closed-form; s_t is the `band` quantile of those over windows.
    """
    mean = samples.mean(axis=1)
    lo, hi = np.quantile(samples, [(1 - band) / 2, (1 + band) / 2], axis=1)
    d = truth - mean
    width = np.where(d >= 0, hi - mean, mean - lo)
    need = np.abs(d) / np.maximum(width, 1e-6)
    return np.quantile(need, band, axis=0).clip(0.05, 50.0)


#: What a calibration uses unless told: samples per window, and the most val windows.
CALIBRATION_SAMPLES, CALIBRATION_WINDOWS = 10, 1000


def calibrate(model, val: PlatoonWindows, specs: list[str], seed: int = 0, num_samples: int = CALIBRATION_SAMPLES,
              max_windows: int = CALIBRATION_WINDOWS, ddpm_windows: int = 300, also: Augmentation | None = None,
              band: Band | None = None) -> dict[str, list[float]]:
    """Fit factors for each sampler spec on (a seeded subset of) `val`; store them in `model`.
    With `also`, the subset counts twice, as recorded and with its histories
    perturbed once (`crossfusor.data.augment.perturb_scored`, seeded; their futures seen
    from the perturbed last position), so the band is wide enough for both. With `band`, a `SpreadBand` (a scale and a floor per
    roughness bin, covering each group) is fitted and stored instead; the returned factors
    are then its mean stretch of the samples, per frame."""
    rng = np.random.default_rng(seed)
    saved = (model.sampler, model.sampler_steps, model.centre)
    out, bands = {}, {}
    for spec in specs:
        sampler, steps, centre = parse_spec(spec, model.diffusion_steps)
        n = min(len(val), ddpm_windows if sampler == "ddpm" else max_windows)
        pick = np.sort(rng.choice(len(val), n, replace=False))
        sub = val.subset(pick)
        model.set_sampler(sampler, steps)
        model.set_centre(centre or "samples")
        model.spread_scale.pop(model.sampler_spec, None)
        if hasattr(model, "spread_band"):
            model.spread_band.pop(model.sampler_spec, None)
        histories, futures = [sub.history()], [sub.future]
        if also is not None and also.active:
            seen, future = perturb_scored(sub.history(), sub.future, also, seed)
            histories.append(seen)
            futures.append(future)
        raw = np.concatenate([model.predict(h, num_samples, seed) for h in histories])
        truth = np.concatenate(futures)
        if band is None:
            out[model.sampler_spec] = fit_spread_scale(raw, truth).tolist()
            continue
        groups = np.concatenate([band.groups[pick] + k * len(band.names) for k in range(len(histories))])
        names = [f"{name}{' (perturbed)' if k else ''}" for k in range(len(histories)) for name in band.names]
        rough = np.concatenate([roughness(h) for h in histories])
        fitted = fit_band(raw, truth, rough, groups, names, band.edges)
        bands[model.sampler_spec] = fitted
        out[model.sampler_spec] = np.median(fitted.stretch(raw, rough), axis=0).tolist()
    model.set_sampler(*saved[:2])
    model.set_centre(saved[2])
    if band is None:
        model.spread_scale.update(out)
    else:
        model.spread_band.update(bands)
    return out


def calibration_record(split: str, seed: int, samples: int, windows: int, also_perturbed: str = "none",
                       spread_band: dict | None = None, **more: Any) -> dict:
    """How a sampler's factors or band were fitted, as a checkpoint's meta keeps it."""
    return {"split": split, "part": "val", "seed": seed, "samples": samples, "band": BAND, "windows": windows,
            "also_perturbed": also_perturbed, "spread_band": spread_band, **more}


def calibration_records(meta: dict) -> dict[str, dict]:
    """A checkpoint meta's calibration records, one per sampler spec ("ddim10+mu": how its
    factors or band were fitted). A record of the older single kind, which did not say which
    samplers it was for, is not returned: the next calibration replaces it."""
    records = meta.get("calibration") or {}
    return dict(records) if all(isinstance(r, dict) for r in records.values()) else {}


@dataclass(frozen=True)
class Band:
    """What a `SpreadBand` is fitted to: each val window's group (index into `names`, e.g.
    its source) and the roughness bin edges [m/s^2]."""

    groups: np.ndarray
    names: list[str]
    edges: tuple[float, ...]


def parse_spec(spec: str, k_steps: int) -> tuple[str, int, str | None]:
    """"ddpm" or "ddimN", optionally "+mu" (centred on the prior mean) or "+samples" ->
    (sampler, steps, centre); centre is None when the spec names none."""
    base, plus, suffix = spec.partition("+")
    centre = {"mu": "prior-mean", "samples": "samples"}.get(suffix) if plus else None
    if plus and centre is None:
        raise ConfigError(f"sampler spec suffix must be +mu or +samples, got {spec!r}")
    if base == "ddpm":
        return "ddpm", k_steps, centre
    if base.startswith("ddim") and base[4:].isdigit():
        if int(base[4:]) < 1:
            raise ConfigError(f"sampler spec ddimN needs N >= 1 steps, got {spec!r}")
        return "ddim", int(base[4:]), centre
    raise ConfigError(f"sampler spec must be ddpm or ddimN (optionally +mu or +samples), got {spec!r}")


def check_steps(flag: str, specs: list[str], k_steps: int) -> None:
    """ConfigError, naming `flag`, for a sampler spec asking for more steps than a model of
    `k_steps` diffusion steps has (`parse_spec` checks the spec's form only)."""
    for spec in specs:
        if parse_spec(spec, k_steps)[1] > k_steps:
            raise ConfigError(f"{flag} {spec}: the model has {k_steps} diffusion steps")


def main(argv: list[str] | None = None) -> int:
    from crossfusor.diffusion.model import CENTRES

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True,
                   help="rewritten in place (or --out); members joined by '+' are calibrated as "
                        "one ensemble, its factors stored in every member")
    p.add_argument("--data", action="append", required=True)
    p.add_argument("--split", choices=("test", "paper"), default="test")
    p.add_argument("--samplers", default="ddim10,ddim5,ddim2,ddim1,ddpm",
                   help="sampler specs to calibrate: ddpm, ddimN, optionally +mu (centred on "
                        "the prior mean)")
    p.add_argument("--centre", choices=CENTRES, default=None,
                   help="store this as the checkpoint's default centre (default: keep its own)")
    p.add_argument("--samples", type=int, default=CALIBRATION_SAMPLES)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split-seed", type=int, default=None,
                   help="seed of the paper's window split whose val part calibrates (default: "
                        "the checkpoint's own, else --seed); the time-block split uses none")
    p.add_argument("--also-perturbed", default="none", metavar="none|noise:M|length:M|smooth:A|assume-length:L|no-follower",
                   help="fit on the val windows twice, as recorded and with their histories perturbed "
                        "so, futures seen from the perturbed last position (the benchmark's --perturb; "
                        "e.g. noise:0.12, the raw NGSIM rows' level), for a band that holds on raw data too")
    p.add_argument("--floor", action="store_true",
                   help="fit a scale and a floor [m] on each window's own band instead of a factor "
                        "alone, wide enough for each --data source (and each one's --also-perturbed "
                        "copy) on its own (crossfusor.diffusion.bands); single checkpoints only")
    p.add_argument("--rough-edges", default="", metavar="E[,E...]",
                   help="with --floor: one band per bin of the history's roughness, split at these "
                        "values [m/s^2] (raw NGSIM rows about 1.25, smoothed pairs about 0.28)")
    p.add_argument("--windows", type=int, default=CALIBRATION_WINDOWS,
                   help="val windows to fit on (seeded subset; 300 for ddpm)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    try:
        return _run(args)
    except (ConfigError, DataError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    import torch

    from crossfusor import PlatoonSet, load_platoons, make_windows, split_windows
    from crossfusor.diffusion.model import Crossfusor

    paths = args.checkpoint.split("+")
    if len(paths) > 1 and args.out:
        raise ConfigError("--out takes one checkpoint; an ensemble's factors go into its members")
    if args.samples < 2:
        raise ConfigError(f"--samples must be at least 2 (a spread needs samples), got {args.samples}")
    if args.windows < 1:
        raise ConfigError(f"--windows must be at least 1, got {args.windows}")
    edges = parse_rising("--rough-edges", args.rough_edges)
    if edges and not args.floor:
        raise ConfigError("--rough-edges needs --floor")
    if args.floor and len(paths) > 1:
        raise ConfigError("--floor fits single checkpoints; an ensemble is calibrated with factors alone")
    also = Augmentation.from_flag("--also-perturbed", args.also_perturbed)
    also.check_readable("--also-perturbed")
    specs = args.samplers.split(",")
    for spec in specs:  # every spec, before anything is loaded
        try:
            parse_spec(spec, 1)
        except ConfigError as exc:
            raise ConfigError(f"--samplers: {exc}") from None
    torch.set_num_threads(1)
    if len(paths) > 1:
        from crossfusor.diffusion.ensemble import Ensemble

        model = Ensemble.from_files([Crossfusor.load(p, device="cpu") for p in paths], paths)
    else:
        model = Crossfusor.load(args.checkpoint, device="cpu")
    if not model.stochastic:
        raise ConfigError(f"--checkpoint {args.checkpoint}: a deterministic model has no spread to calibrate")
    first = model.members[0] if len(paths) > 1 else model
    check_steps("--samplers", specs, model.diffusion_steps)
    if args.samples < model.least_samples:
        raise ConfigError(f"--samples {args.samples}: the ensemble shares its samples among its "
                          f"{model.least_samples} members; give {model.least_samples} or more")
    meta = first.meta  # how it was trained
    speed = meta.get("speed", "published")  # the NGSIM speeds it was trained on
    sources = [load_platoons(d, speed=speed, progress=False) for d in args.data]
    platoons = PlatoonSet.concat(sources)
    split_seed = args.split_seed if args.split_seed is not None else int(
        meta.get("split_seed", meta.get("seed", args.seed)))
    val = split_windows(make_windows(platoons), platoons, args.split, split_seed)["val"]
    band = None
    if args.floor:  # each window's group: the --data source its platoon came from
        ends = np.cumsum([len(ps) for ps in sources])
        band = Band(np.searchsorted(ends, val.platoon, side="right"), [Path(d).name for d in args.data], edges)
    scales = calibrate(model, val, specs, args.seed, args.samples, max_windows=args.windows, also=also,
                       band=band)
    if args.centre:
        model.set_centre(args.centre)
    record = calibration_record(args.split, args.seed, args.samples, args.windows, args.also_perturbed,
                                {"rough_edges": list(edges)} if args.floor else None,
                                split_seed=split_seed, data=list(args.data))
    if len(paths) > 1:
        model.save_calibration(paths, record, list(scales))
    else:
        model.meta["calibration"] = {**calibration_records(model.meta), **{spec: record for spec in scales}}
        model.save(args.out or args.checkpoint)
    for spec, s in scales.items():
        print(f"{spec}: spread x{np.mean(s):.2f} on average (1 s {s[9]:.2f}, 5 s {s[49]:.2f})"
              + (" (median stretch of a scale and a floor)" if args.floor else ""))
        fitted = getattr(model, "spread_band", {}).get(spec)
        for k, names in enumerate(fitted.groups if args.floor and fitted else ()):
            print(f"  bin {k}: scale 1 s {fitted.scale[k][9]:.2f}, 5 s {fitted.scale[k][49]:.2f}; floor 1 s "
                  f"{fitted.floor_m[k][9]:.2f} m, 5 s {fitted.floor_m[k][49]:.2f} m; covering {', '.join(names)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
