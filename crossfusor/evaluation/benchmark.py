"""Benchmark forecasters on NGSIM (or rollout) platoon windows.

    python -m crossfusor.evaluation.benchmark --data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt \\
        --data ../shared/data/ngsim/i80-pairs --split test --models cv,kf,ca,idm,lstm,gru \\
        --seed 0 --json out.json --plot out.png

Prints one section per source, raw NGSIM rows first (RMSE at 1-5 s, ADE, FDE in feet,
the paper's unit; RMSE / CV; the 90% band's coverage, as calibrated offline and as recalibrated
online on the outcomes known at each window's frame), then the pooled figure as a
secondary one; with --json, the full metrics in feet and metres. Learned baselines
(KF, IDM, V-LSTM, the plain GRU) are fitted on the same train windows as the models they meet:
give `--pair-data` as the model's training had it, or `--fit-data` for another
data set's train block (cross-dataset scoring with `--split all`). `--split dev` scores
the train and val blocks together, for choices on a recording no model trained on while its
test block stays untouched.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from crossfusor.baselines.learned import LearnedBaseline
from crossfusor.checkpoint import file_sha256, forecast_digest
from crossfusor.data.augment import Augmentation, perturb_windows
from crossfusor.data.filters import filter_history, parse_filter
from crossfusor.data.loading import describe_source, load_leader_study_runs, load_platoons
from crossfusor.data.ngsim import SPEEDS
from crossfusor.data.platoon import FRAME_DT, PlatoonSet
from crossfusor.data.windows import (HIST, HORIZONS_S, SPLIT_NOTES, SPLIT_SCHEME, SPLITS, PlatoonWindows,
                                     extra_train_windows, make_windows, shared_vehicle_frames, split_windows,
                                     time_blocks)
from crossfusor.dictconfig import parse_rising
from crossfusor.diffusion.bands import roughness
from crossfusor.diffusion.calibration import parse_spec
from crossfusor.diffusion.online import (LEVEL, MIN_OUTCOMES, WINDOW, inside, least_outcomes, replay_blend,
                                         replay_coverage)
from crossfusor.errors import CheckpointError, ConfigError, DataError, check_writable
from crossfusor.evaluation.bootstrap import LEAST_RESAMPLES, cluster_intervals, time_clusters
from crossfusor.evaluation.metrics import HORIZON_INDEX, pair_errors, sample_errors, to_feet
from crossfusor.registry import SHIPPED_NAMES, available, checkpoint_paths, make_predictor
from crossfusor.training.loop import check_device

PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
#: Samples a window for a sampling model whose calibration record names no count.
DEFAULT_SAMPLES = 20
#: The benchmark's splits: the time-block ones, "all", "paper", and "dev" (train and val blocks).
SCORED_SPLITS = (*SPLITS, "dev")
SCORED_NOTES = {**SPLIT_NOTES, "dev": "the train and val blocks of the time-block split, for choices on a "
                                      "recording no model trained on (its test block untouched)"}
#: The splits that score time blocks of --data.
TIME_BLOCK_SPLITS = ("test", "val", "dev")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", action="append", required=True, metavar="PATH",
                   help="NGSIM file, pair folder or platoon file (repeatable)")
    p.add_argument("--split", choices=SCORED_SPLITS, default="test",
                   help="test: the last time block of each recording (70/10/20, no vehicle in two "
                        "parts at the same frames); val: its val block (for choosing models "
                        "without touching test); dev: its train and val blocks (a recording held out "
                        "of training; needs --fit-data); all: every window is test; paper: random 90/10 "
                        "window split (leaky)")
    p.add_argument("--speed", choices=SPEEDS, default="causal",
                   help="NGSIM speeds: causal (v_Vel two frames earlier, known at its frame) or "
                        "published (v_Vel as released, which looks two frames ahead)")
    p.add_argument("--input-filter", default="none", metavar="none|causal:N|centred:N",
                   help="filter each window's history (the future stays raw): causal:N fits a line "
                        "through the last N frames; centred:N is an N-frame centred average, "
                        "which looks N//2 frames ahead (crossfusor.data.filters)")
    p.add_argument("--perturb", default="none",
                   metavar="none|noise:M|noise:A-B|length:M|smooth:A|assume-length:L|no-follower|noisy-future|"
                           "recorded-noise:FILE[@PART]",
                   help="perturb each scored history once (seeded; the future as recorded, seen from "
                        "the perturbed last position; the fit windows as they are): position noise of "
                        "M metres (the raw NGSIM rows' level is 0.12; A-B: each window's level drawn "
                        "between A and B), errors of M metres in vehicle "
                        "lengths, a tracker's smoothing (alpha from A to 0.5), every vehicle taken as L m "
                        "long (a source without lengths), or a virtual follower; several joined by '+' "
                        "(crossfusor.data.augment). With noise, noisy-future carries the noise on through "
                        "the scored future, as a raw source's recorded future has it; recorded-noise:FILE takes "
                        "each vehicle's noise from a raw NGSIM file's own instead (@PART: train, val, test or "
                        "held-out, that time block's rows; crossfusor.data.recorded_noise)")
    p.add_argument("--models", default="cv,kf,ca,idm,lstm,gru",
                   help=f"comma-separated, from: {', '.join(available())}; a diffusion model "
                        f"takes a sampler after a colon: crossfusor:ddpm, crossfusor:ddim5, "
                        f"crossfusor:ddim10+mu (samples centred on the prior mean), "
                        f"crossfusor:ddim10+samples (on their own mean)")
    p.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH",
                   help="load a learned model instead of fitting it (repeatable; a NAME given twice "
                        "takes the last)")
    p.add_argument("--pair-data", action="append", default=[], metavar="PATH",
                   help="extra training runs for the learned baselines, as train_predictor.py "
                        "takes them: every leader-study run, windows in their train block only")
    p.add_argument("--pair-stride", type=int, default=None, metavar="N",
                   help="frames between the --pair-data windows' starts (default: --stride)")
    p.add_argument("--fit-data", action="append", default=[], metavar="PATH",
                   help="fit the learned baselines on the train block of these files instead of "
                        "--data's (cross-dataset scoring: pair with --split all or dev)")
    p.add_argument("--samples", type=int, default=None,
                   help="samples per window for sampling models (default: the count each model's 90%% band "
                        f"was fitted at, as its calibration record names it; {DEFAULT_SAMPLES} for one without)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split-seed", type=int, default=None,
                   help="seed of the paper's random window split (default: --seed); the time "
                        "blocks of --split test and val use none")
    p.add_argument("--stride", type=int, default=1, help="frames between window starts")
    p.add_argument("--smooth", type=int, default=0,
                   help="centred moving-average window [frames] on whole records, future "
                        "included (0: raw); --input-filter filters the history alone")
    p.add_argument("--location", default=None, help="for the NGSIM CSV export: one Location")
    p.add_argument("--max-test-windows", type=int, default=None,
                   help="score a seeded random subset of the test windows")
    p.add_argument("--by-speed", default="", metavar="E[,E...]",
                   help="also report every model per bin of the study vehicle's speed at the last "
                        "observed frame, as the models see it (after --perturb), split at these "
                        "speeds [m/s] (e.g. 2,5,10)")
    p.add_argument("--online-window", default=str(WINDOW), metavar="N[,N...]",
                   help="also score each sampling model's 90%% band recalibrated online on its latest N "
                        "outcomes per future frame, per recording in time order, each forecast using only "
                        "the outcomes known at its frame (crossfusor.diffusion.online); several: one "
                        "score each; 0: none")
    p.add_argument("--online-min", type=int, default=MIN_OUTCOMES, metavar="M",
                   help="outcomes a frame needs before the online band leaves the offline one")
    p.add_argument("--online-blend", default="", metavar="MODEL",
                   help="also score every other model but cv leaned online toward MODEL's forecast (one of "
                        "--models, e.g. idm, fitted on the same data): per future frame, the least-squares "
                        "weight in [0, 1] over its latest outcomes (the first --online-window, "
                        "--online-min), each forecast using only the outcomes known at its frame "
                        "(crossfusor.diffusion.online.OnlineBlend)")
    p.add_argument("--online-blend-cold", type=float, default=0.0, metavar="W",
                   help="with --online-blend: the weight on MODEL before --online-min outcomes are in "
                        "(0: each forecast as it was; 1: MODEL's)")
    p.add_argument("--online-plot", type=Path, default=None, metavar="OUT.png",
                   help="a figure of the first sampling model's 90%% band coverage along each "
                        "recording's time, offline and recalibrated online (the first --online-window)")
    p.add_argument("--pair-errors", action="store_true",
                   help="also report, for every two models scored (cv aside), how their point forecasts' "
                        "errors go together: per horizon, their correlation over the windows and the RMSE "
                        "of the two forecasts' average (what a pool of the two scores), per source")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                   help="N resamples, each drawing as many clusters (platoons, or --bootstrap-by blocks) as "
                        "scored with replacement (seeded by --seed): the 90%% interval of every ratio of two models' RMSEs, paired, the ratio to "
                        "CV among them, leaned forecasts too, per source and pooled (0: none; at least "
                        f"{LEAST_RESAMPLES}; crossfusor.evaluation.bootstrap)")
    p.add_argument("--bootstrap-by", default="platoon", metavar="platoon|time:S",
                   help="what --bootstrap draws: whole platoons, or time:S, blocks of S seconds of each "
                        "recording (every window whose last observed frame falls in the block, whichever "
                        "platoon it is from: a stretch of traffic shared by its platoons)")
    p.add_argument("--device", default="auto")
    p.add_argument("--threads", type=int, default=1,
                   help="CPU threads for torch (1 is fastest for these small networks on 2 cores)")
    p.add_argument("--json", type=Path, default=None, metavar="OUT")
    p.add_argument("--plot", type=Path, default=None, metavar="OUT.png")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.split_seed is None:  # resolved once: the split, the header and the warnings read it
        args.split_seed = args.seed
    return args


def validate(args: argparse.Namespace) -> None:
    """Every flag within its range, before anything is loaded or written.

    Raises:
        ConfigError: naming the flag, the value and what is allowed.
    """
    for flag, value, least in (("--stride", args.stride, 1), ("--samples", args.samples, 1),
                               ("--smooth", args.smooth, 0), ("--threads", args.threads, 1),
                               ("--pair-stride", args.pair_stride, 1),
                               ("--max-test-windows", args.max_test_windows, 1)):
        if value is not None and value < least:
            raise ConfigError(f"{flag} must be >= {least}, got {value}")
    try:
        parse_filter(args.input_filter)
    except ValueError as exc:
        raise ConfigError(f"--input-filter: {exc}") from exc
    Augmentation.from_flag("--perturb", args.perturb).check_readable("--perturb")
    parse_rising("--by-speed", args.by_speed)
    least = least_outcomes(LEVEL)
    if args.online_min < least:
        raise ConfigError(f"--online-min {args.online_min}: a {LEVEL:g} band's conformal quantile needs at "
                          f"least {least} outcomes")
    for n in online_windows(args.online_window):
        if n < 1:
            raise ConfigError(f"--online-window {n}: window must be >= 1 outcome, got {n}")
        if n < least:
            raise ConfigError(f"--online-window {n} is below the {least} outcomes a {LEVEL:g} band needs")
        if n < args.online_min:
            raise ConfigError(f"--online-window {n} is below --online-min {args.online_min}: a band of the "
                              f"latest {n} outcomes needs --online-min {n} or less")
    if args.pair_errors and len([n for n in _model_names(args) if n != "cv"]) < 2:
        raise ConfigError(f"--pair-errors needs two models besides cv, got --models {args.models}")
    for flag, path in (("--plot", args.plot), ("--online-plot", args.online_plot)):
        if path and path.suffix.lower() not in PLOT_SUFFIXES:
            raise ConfigError(f"{flag} {path}: the file must end in one of {', '.join(PLOT_SUFFIXES)}")
    for flag, path in (("--json", args.json), ("--plot", args.plot), ("--online-plot", args.online_plot)):
        check_writable(flag, path)
    if args.online_plot and not online_windows(args.online_window):
        raise ConfigError("--online-plot draws the band recalibrated online: give --online-window N, not 0")
    if args.online_blend:
        names = [m.partition(":")[0] for m in _model_names(args)]
        if args.online_blend not in names:
            raise ConfigError(f"--online-blend {args.online_blend}: not among --models {args.models}")
        if not [n for n in names if n not in (args.online_blend, "cv")]:
            raise ConfigError(f"--online-blend {args.online_blend}: no other model but cv among --models "
                              f"{args.models} to lean toward it")
        if not online_windows(args.online_window):
            raise ConfigError("--online-blend fits its weights on the latest outcomes: give --online-window N, not 0")
    if not 0 <= args.online_blend_cold <= 1:
        raise ConfigError(f"--online-blend-cold {args.online_blend_cold:g}: a weight must be in [0, 1]")
    if args.online_blend_cold and not args.online_blend:
        raise ConfigError("--online-blend-cold sets the weight of --online-blend while cold: give --online-blend MODEL too")
    if args.online_plot and args.samples is not None and args.samples < 2:
        raise ConfigError(f"--online-plot draws a sampling model's band: give --samples 2 or more, got {args.samples}")
    if args.bootstrap and args.bootstrap < LEAST_RESAMPLES:
        raise ConfigError(f"--bootstrap {args.bootstrap}: give 0 (no bootstrap) or at least {LEAST_RESAMPLES} draws")
    bootstrap_block(args.bootstrap_by)
    if args.bootstrap_by != "platoon" and not args.bootstrap:
        raise ConfigError(f"--bootstrap-by {args.bootstrap_by} needs --bootstrap N (N >= {LEAST_RESAMPLES})")
    check_device("--device", args.device)
    if args.split == "dev" and not args.fit_data:
        raise ConfigError("--split dev scores the train block of --data: fit the learned baselines "
                          "on other data with --fit-data")
    if args.pair_data and args.split == "paper":
        raise ConfigError("--pair-data needs a time-block split (--split test, val or all): under "
                          "the paper's window split every vehicle is in the test part")
    ckpts = parse_checkpoints(args.checkpoint)
    for m in _model_names(args):
        base, _, spec = m.partition(":")
        if base not in available() and base not in ckpts:
            raise ConfigError(f"--models: unknown model '{base}'; known: {', '.join(available())} "
                              f"(or any name given --checkpoint NAME=PATH)")
        if base in SHIPPED_NAMES and base not in ckpts and args.samples is not None:  # a shipped ensemble
            check_samples(base, len(checkpoint_paths(base)), args.samples)  # samples; a '+'-joined one once loaded
        if spec:
            try:
                parse_spec(spec, 200)
            except ValueError as exc:
                raise ConfigError(f"--models {m}: {exc}") from exc


def sample_count(model, given: int | None) -> int:
    """--samples if given; else the count the model's band was fitted at (`fitted_samples`), or
    `DEFAULT_SAMPLES` (at least one a member) for a model whose record names none."""
    if given is not None:
        return given
    return getattr(model, "fitted_samples", None) or max(DEFAULT_SAMPLES, model.least_samples)


def check_samples(name: str, least: int, samples: int) -> None:
    """ConfigError for --samples below what model `name` takes (`Predictor.least_samples`: an
    ensemble shares its samples among its members)."""
    if samples < least:
        raise ConfigError(f"--samples {samples}: {name} shares its samples among its {least} members; "
                          f"give --samples {least} or more")


def online_windows(flag: str) -> list[int]:
    """The window sizes of --online-window ('0': none).

    Raises:
        ConfigError: naming the value that is not a whole number.
    """
    try:
        sizes = [int(x) for x in flag.split(",")]
    except ValueError:
        raise ConfigError(f"--online-window takes whole numbers joined by ',', got {flag!r}") from None
    if len(set(sizes)) < len(sizes):
        raise ConfigError(f"--online-window names a size twice: {flag!r}")
    return [] if sizes == [0] else sizes


def _model_names(args: argparse.Namespace) -> list[str]:
    return [m.strip() for m in args.models.split(",") if m.strip()]


def parse_checkpoints(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ConfigError(f"--checkpoint takes NAME=PATH, got {item!r}")
        out[name] = path
    return out


@dataclass
class Scoring:
    """What the models are scored on, and what learned baselines are fitted on."""

    platoons: PlatoonSet
    parts: dict[str, PlatoonWindows]
    test: PlatoonWindows
    source: np.ndarray  # [N] the source of each scored window (its platoons' `source`)
    sources: dict[str, dict]  # source -> `describe_source` of the --data path it came from
    fit_train: PlatoonWindows
    fit_val: PlatoonWindows
    fit_note: str
    shared: dict[str, int]  # vehicle-frames shared between fit windows and scored ones


def load_scoring(args: argparse.Namespace, progress: bool) -> Scoring:
    """The scored windows (`--data`, split, filter, subset) and the fit windows."""
    platoons, sources = _load_all(args.data, args, progress)
    parts = split_windows(make_windows(platoons, stride=args.stride), platoons,
                          "test" if args.split == "dev" else args.split, seed=args.split_seed)
    test = PlatoonWindows.concat([parts["train"], parts["val"]]) if args.split == "dev" \
        else parts[scored_part(args.split)]
    if args.max_test_windows and len(test) > args.max_test_windows:
        rng = np.random.default_rng(args.seed)
        test = test.subset(np.sort(rng.choice(len(test), args.max_test_windows, replace=False)))
    test = perturb_windows(filter_history(test, platoons, args.input_filter), Augmentation.from_flag("--perturb", args.perturb),
                           args.seed)
    source = np.array([platoons[i].source for i in test.platoon])
    if args.fit_data:
        fit_platoons, _ = _load_all(args.fit_data, args, progress)
        fit_parts = split_windows(make_windows(fit_platoons, args.stride), fit_platoons, "test")
        note = f"train block of --fit-data ({', '.join(map(str, args.fit_data))})"
    else:
        fit_platoons, fit_parts, note = platoons, parts, "train part of --data"
    fit_train = [(fit_parts["train"], fit_platoons)]
    if args.pair_data and args.split != "paper":
        extra = PlatoonSet.concat([load_leader_study_runs(d, speed=args.speed, progress=progress)
                                   for d in args.pair_data])
        windows, _ = extra_train_windows(extra, time_blocks(fit_platoons),
                                         args.pair_stride or args.stride)
        fit_train.append((windows, extra))
        note += f" + {len(windows)} --pair-data train-block windows"
    shared = shared_vehicle_frames({"fit": fit_train, "scored": [(test, platoons)]}) \
        if args.split != "paper" else {}
    # the learned baselines read histories filtered as the scored ones are
    train = PlatoonWindows.concat([filter_history(w, ps, args.input_filter) for w, ps in fit_train])
    val = filter_history(fit_parts["val"], fit_platoons, args.input_filter)
    return Scoring(platoons, parts, test, source, {s: sources[s] for s in sorted(set(source))},
                   train, val, note, shared)


def _load_all(paths: list, args: argparse.Namespace, progress: bool) -> tuple[PlatoonSet, dict]:
    """The platoons of `paths`, and what processing each platoon source carries."""
    sets, sources = [], {}
    for d in tqdm(paths, desc="loading", disable=not progress, leave=False):
        ps = load_platoons(d, location=args.location, smooth=args.smooth, speed=args.speed,
                           progress=progress)
        info = describe_source(d, args.speed)
        if args.smooth > 1:
            info = {**info, "raw": False, "processing": f"{info['processing']}, "
                                                         f"centred {args.smooth}-frame average"}
        sources.update({p.source: info for p in ps})
        sets.append(ps)
    return PlatoonSet.concat(sets), sources


def run(args: argparse.Namespace) -> dict:
    """Score every model of `args.models`; the result dict the JSON holds.

    Raises:
        ConfigError, DataError, CheckpointError: on a bad flag, file or checkpoint.
    """
    validate(args)
    progress = not args.no_progress
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    ckpts = parse_checkpoints(args.checkpoint)
    speed_edges = parse_rising("--by-speed", args.by_speed)
    t0 = time.perf_counter()
    data = load_scoring(args, progress)
    result = _header(args, data, time.perf_counter() - t0)
    forecasts, replays = {}, {}
    for name in tqdm(_model_names(args), desc="models", disable=not progress, leave=False):
        entry, samples, replay = score_model(name, args, ckpts, data, progress, speed_edges)
        result["models"][name] = entry
        forecasts[name] = samples
        if replay is not None:
            replays[name] = replay
    leaned = add_online_blend(result, args, data, forecasts, speed_edges) if args.online_blend else {}
    _add_ratios(result)
    if args.pair_errors:
        result["pair_errors"] = pairs_by_source(result, data, forecasts)
    if args.bootstrap:
        add_bootstrap(result, args, data, forecasts, leaned)
    if args.online_plot:
        online_plot(args, data, forecasts, replays)
    if args.plot:
        from crossfusor.evaluation.plots import benchmark_figure

        benchmark_figure(args.plot, data.test, forecasts, _title(result), seed=args.seed)
    return result


def _header(args: argparse.Namespace, data: Scoring, load_s: float) -> dict:
    return {
        "unit": "ft", "horizons_s": list(HORIZONS_S), "split": args.split,
        "split_note": SCORED_NOTES[args.split], "split_scheme": SPLIT_SCHEME,
        "data": [str(d) for d in args.data], "seed": args.seed, "split_seed": args.split_seed,
        "stride": args.stride, "speed": args.speed, "input_filter": args.input_filter,
        "perturb": args.perturb,
        "smoothing": f"moving average {args.smooth} frames" if args.smooth > 1 else "none (raw values)",
        "sources": data.sources, "roughness": history_roughness(data),
        "n_platoons": int(len(np.unique(data.test.platoon))), "n_windows": int(len(data.test)),
        "n_platoons_total": len(data.platoons), "n_windows_train": int(len(data.fit_train)),
        "fitted_on": data.fit_note, "shared_vehicle_frames": data.shared,
        "dropped": data.platoons.dropped, "load_s": load_s, "machine": machine(args.device),
        "models": {},
    }


def history_roughness(data: Scoring) -> dict[str, dict[str, float]]:
    """Per source, how raw the scored histories look, as the models see them (after --perturb):
    the 5th, 50th and 95th percentile of `roughness` [m/s^2]."""
    rough = roughness(data.test.history())
    out = {}
    for src in sorted(set(data.source)):
        p5, p50, p95 = np.percentile(rough[data.source == src], [5, 50, 95])
        out[src] = {"p5": float(p5), "median": float(p50), "p95": float(p95)}
    return out


def score_model(name: str, args: argparse.Namespace, ckpts: dict[str, str], data: Scoring,
                progress: bool, speed_edges: tuple[float, ...] = ()) -> tuple[dict, np.ndarray, dict | None]:
    """One model's metrics [ft, and m] on the scored windows, pooled and per source; its samples;
    and the replay of its online band at the first --online-window (None for a point forecaster)."""
    base, _, sampler = name.partition(":")
    model = make_predictor(base, ckpts.get(base), args.device)
    if sampler:
        set_sampler(model, sampler)
    n_samples = sample_count(model, args.samples)
    check_samples(name, model.least_samples, n_samples)
    members = getattr(model, "members", [model])
    warnings = [w for m in members for w in checkpoint_warnings(getattr(m, "meta", None), args)]
    raw = raw_warning([getattr(m, "meta", None) for m in members], data, args.input_filter)
    fit_s, fitted = 0.0, "checkpoint" if base in ckpts else "none"
    if base in SHIPPED_NAMES and base not in ckpts:
        fitted = "shipped checkpoint"
    files = checkpoint_paths(base, ckpts.get(base))
    if model.needs_fit and base not in ckpts:
        if len(data.fit_train) == 0:
            if isinstance(model, LearnedBaseline):
                raise ConfigError(f"{name} needs training windows: give --checkpoint "
                                  f"{name}=PATH, --fit-data, or a split with a train part")
            fitted = "defaults (no train split)"
        else:
            t = time.perf_counter()
            model.fit(data.fit_train, data.fit_val, seed=args.seed, progress=progress)
            fit_s, fitted = time.perf_counter() - t, data.fit_note
    n_samples = n_samples if model.stochastic else 1
    history, truth = data.test.history(), data.test.future
    for m in members:  # a bar over each model's prediction batches
        m.show_progress = progress
    t = time.perf_counter()
    samples = model.predict(history, num_samples=n_samples, seed=args.seed)
    ms = (time.perf_counter() - t) * 1000 / max(len(data.test), 1)
    metrics_m = sample_errors(samples, truth)
    entry = to_feet(metrics_m)
    entry.update(ms_per_window=ms, fit_s=fit_s, fitted_on=fitted, metres=metrics_m)
    if files:
        entry["checkpoints"] = [{"path": _shown(f), "sha256": file_sha256(f), "forecast_sha256": forecast_digest(f)}
                                for f in files]
    entry["by_source"] = {
        src: {"n_windows": int(mask.sum()), **to_feet(sample_errors(samples[mask], truth[mask]))}
        for src in sorted(set(data.source)) for mask in [data.source == src]}
    if speed_edges:  # every source pooled, and each source's own
        speed = history.v[:, 1, -1]
        entry["by_speed"] = by_speed(samples, truth, speed, speed_edges, data.test.platoon)
        for src, part in entry["by_source"].items():
            mask = data.source == src
            part["by_speed"] = by_speed(samples[mask], truth[mask], speed[mask], speed_edges, data.test.platoon[mask])
    replay = online_band(entry, samples, truth, data, online_windows(args.online_window),
                         args.online_min) if n_samples > 1 else None
    for w in dict.fromkeys(warnings):
        entry.setdefault("split_warning", []).append(w)
        print(f"warning: {name}: {w}", file=sys.stderr)
    if raw:
        entry["raw_warning"] = raw
        print(f"warning: {name}: {raw}", file=sys.stderr)
    band = []  # why the 90% band is not the one calibrated
    fitted_at = getattr(model, "fitted_samples", None) if model.stochastic else None
    if fitted_at is not None and n_samples < fitted_at:
        band.append(f"{n_samples} samples, fewer than the {fitted_at} its 90% band was fitted at: fewer "
                    f"samples make a narrower band than calibrated (ask for {fitted_at})")
    if model.stochastic and len(members) > 1 and n_samples < 2 * len(members):
        band.append(f"{n_samples} samples among {len(members)} members: under 2 a member, the members' bands "
                    f"do not apply and the 90% band is not calibrated (ask for at least {2 * len(members)})")
    for w in band:
        print(f"warning: {name}: {w}", file=sys.stderr)
    if band:
        entry["band_warning"] = "; ".join(band)
    if hasattr(model, "sampler") and model.stochastic:
        entry["sampler"] = (f"{model.sampler}, {model.sampler_steps if model.sampler == 'ddim' else model.diffusion_steps} steps"
                            + (", centred on mu" if getattr(model, "centre", "samples") == "prior-mean" else ""))
    return entry, samples, replay


def online_band(entry: dict, samples: np.ndarray, truth: np.ndarray, data: Scoring,
                sizes: list[int], min_outcomes: int) -> dict | None:
    """Add to `entry` (and each of its sources) the online band's coverage at the horizons, per
    window size: ``online_band``, a list of {window, min_outcomes, coverage90, factor (the mean
    stretch the windows got), warm (the share of windows past the offline band)}.

    Returns:
        the first size's `replay_coverage`, with the windows' ``stream`` and ``origin`` (None
        without sizes).
    """
    if not sizes:
        return None
    stream, origin = window_clock(data.test, data.platoons)
    first = None
    for n in sizes:
        r = replay_coverage(samples, truth, stream, origin, HORIZON_INDEX, window=n, min_outcomes=min_outcomes)
        if first is None:
            first = {**r, "stream": stream, "origin": origin, "window": n}

        def summary(mask: np.ndarray) -> dict:
            return {"window": n, "min_outcomes": min_outcomes,
                    **{k: [float(x) for x in r[key][mask].mean(axis=0)]
                       for k, key in (("coverage90", "inside"), ("factor", "factor"), ("warm", "warm"))}}

        entry.setdefault("online_band", []).append(summary(np.ones(len(truth), bool)))
        for src, part in entry["by_source"].items():
            part.setdefault("online_band", []).append(summary(data.source == src))
    return first


def add_online_blend(result: dict, args: argparse.Namespace, data: Scoring,
                     forecasts: dict[str, np.ndarray], speed_edges: tuple[float, ...] = ()) -> dict[str, np.ndarray]:
    """--online-blend: every other model but cv leaned toward the named one's mean forecast as an
    `OnlineBlend` would have done live (`replay_blend`), into each entry's ``online_blend`` (and
    each source's and, with --by-speed, each speed bin's): its errors [ft] and, per horizon, the
    mean weight and the share of windows past the start (--online-min outcomes); with samples,
    its 90% band recalibrated online on the blended samples. Returns {model: [N, 50] its leaned
    point forecast (m)}."""
    leaned = {}
    anchor_name = next(m for m in forecasts if m.partition(":")[0] == args.online_blend)
    anchor = forecasts[anchor_name].mean(axis=1)
    truth, window, least = data.test.future, online_windows(args.online_window)[0], args.online_min
    stream, origin = window_clock(data.test, data.platoons)
    for name, samples in forecasts.items():
        if name == anchor_name or name.partition(":")[0] == "cv":
            continue
        r = replay_blend(samples, anchor, truth, stream, origin, window=window, min_outcomes=least,
                         cold_weight=args.online_blend_cold)
        band = replay_coverage(r["samples"], truth, stream, origin, HORIZON_INDEX, window=window,
                               min_outcomes=least) if samples.shape[1] > 1 else None

        def summary(mask: np.ndarray) -> dict:
            out = {"with": args.online_blend, "window": window, "min_outcomes": least,
                   "cold_weight": args.online_blend_cold,
                   **to_feet(sample_errors(r["samples"][mask], truth[mask])),
                   "weight": [float(x) for x in r["weight"][mask][:, HORIZON_INDEX].mean(axis=0)],
                   "warm": [float(x) for x in r["warm"][mask][:, HORIZON_INDEX].mean(axis=0)]}
            if band is not None:
                out["online_coverage90"] = [float(x) for x in band["inside"][mask].mean(axis=0)]
            return out

        leaned[name] = r["samples"].mean(axis=1)
        entry = result["models"][name]
        entry["online_blend"] = summary(np.ones(len(truth), bool))
        for src, part in entry["by_source"].items():
            part["online_blend"] = summary(data.source == src)
        if speed_edges:  # the bins of by_speed, pooled and per source
            bins = speed_bins(data.test.history().v[:, 1, -1], speed_edges)
            for label, mask in bins.items():
                entry["by_speed"][label]["online_blend"] = summary(mask)
                for src, part in entry["by_source"].items():
                    if (mask & (data.source == src)).any():
                        part["by_speed"][label]["online_blend"] = summary(mask & (data.source == src))
    return leaned


def pairs_by_source(result: dict, data: Scoring, forecasts: dict[str, np.ndarray]) -> dict[str, dict]:
    """--pair-errors: per source, for every two models but cv ("A + B", in scoring order),
    `pair_errors` of their point forecasts (the mean of each one's samples), the average's RMSE
    in feet and, with cv scored, as a ratio to CV's."""
    names = [n for n in forecasts if n != "cv"]
    out = {}
    for src in sorted(set(data.source)):
        mask = data.source == src
        points = {n: forecasts[n][mask].mean(axis=1) for n in names}
        truth = data.test.future[mask]
        cv = result["models"].get("cv", {}).get("by_source", {}).get(src)
        part = {}
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pair = to_feet(pair_errors(points[a], points[b], truth))
                if cv is not None:
                    pair["average_rmse_ratio_cv"] = ratio(pair["average_rmse"], cv["rmse"])
                part[f"{a} + {b}"] = pair
        out[src] = part
    return out


def bootstrap_block(flag: str) -> float:
    """--bootstrap-by: 0 for whole platoons, else the time block's length [s].

    Raises:
        ConfigError: for anything but platoon or time:S with S of at least one frame (0.1 s).
    """
    if flag == "platoon":
        return 0.0
    kind, _, value = flag.partition(":")
    try:
        seconds = float(value) if kind == "time" else float("nan")
    except ValueError:
        seconds = float("nan")
    if not FRAME_DT <= seconds < np.inf:
        raise ConfigError(f"--bootstrap-by {flag}: give platoon, or time:S with S seconds of at least one frame "
                          f"({FRAME_DT:g} s; e.g. time:60)")
    return seconds


def add_bootstrap(result: dict, args: argparse.Namespace, data: Scoring, forecasts: dict[str, np.ndarray],
                  leaned: dict[str, np.ndarray]) -> None:
    """--bootstrap: into each entry's ``bootstrap`` (pooled, and each source's), the 90% intervals
    of its RMSE over every other model's at the horizons and of its mean RMSE / CV over them, whole
    platoons (or --bootstrap-by time blocks) drawn with replacement (`cluster_intervals`, the same
    resamples for every model); a leaned forecast's (--online-blend) into its ``online_blend``,
    compared with the others as "NAME leaned". With one source, its figures are the pooled ones."""
    points = {name: samples.mean(axis=1) for name, samples in forecasts.items()}
    homes = {name: (name, False) for name in forecasts}  # {key in points: (model, leaned?)}
    for name, p in leaned.items():
        points[f"{name} leaned"], homes[f"{name} leaned"] = p, (name, True)
    truth = data.test.future
    sources = sorted(set(data.source))
    seconds = bootstrap_block(args.bootstrap_by)
    if seconds:
        stream, last_seen = window_clock(data.test, data.platoons)
        clusters, unit = time_clusters(last_seen, stream, seconds), f"block of {seconds:g} s"
    else:
        clusters, unit = data.test.platoon, "platoon"
    draw = partial(cluster_intervals, resamples=args.bootstrap, seed=args.seed, unit=unit)
    pooled = draw(points, truth, clusters)
    for src in [None, *sources]:
        if src is None or len(sources) == 1:
            boot = pooled
        else:
            mask = data.source == src
            boot = draw({n: p[mask] for n, p in points.items()}, truth[mask], clusters[mask])
        shared = {k: v for k, v in boot.items() if k not in ("versus", "mean_versus_reference", "mean_difference")}
        for key, (base, is_leaned) in homes.items():
            entry = result["models"][base] if src is None else result["models"][base]["by_source"][src]
            home = entry["online_blend"] if is_leaned else entry
            home["bootstrap"] = {**shared, "versus": boot["versus"].get(key, {})}
            if key in boot.get("mean_versus_reference", {}):
                home["bootstrap"]["mean_ratio_cv"] = boot["mean_versus_reference"][key]
                home["bootstrap"]["mean_ratio_cv_less"] = boot["mean_difference"][key]


def online_plot(args: argparse.Namespace, data: Scoring, forecasts: dict[str, np.ndarray],
                replays: dict[str, dict]) -> None:
    """--online-plot: the first sampling model's band along each recording's time, from the
    replay its scoring made.

    Raises:
        ConfigError: if no model of --models samples.
    """
    from crossfusor.evaluation.plots import online_band_figure

    if not replays:
        raise ConfigError(f"--online-plot needs a sampling model among --models {args.models} (and --samples 2 or more)")
    name, r = next(iter(replays.items()))
    truth = data.test.future
    offline = inside(forecasts[name], truth, np.ones(truth.shape[1]))[:, HORIZON_INDEX]
    online_band_figure(args.online_plot, name, r["stream"], r["origin"], offline, r["inside"], r["factor"],
                       r["window"])


def window_clock(windows: PlatoonWindows, platoons: PlatoonSet) -> tuple[np.ndarray, np.ndarray]:
    """([N] the stream of each window, [N] its last observed frame): a stream is one recording
    of one source file, on whose frame clock the window's future comes true."""
    first = np.array([p.first_frame for p in platoons], np.int64)
    stream = np.array([f"{p.source}\x1f{p.location}" for p in platoons])[windows.platoon]
    return stream, first[windows.platoon] + windows.start + HIST - 1


def _shown(path: Path) -> str:
    """`path` as a record shows it: relative to the working directory when inside it (a shipped
    checkpoint from the repository root), so that files scored on other machines compare."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def speed_bins(speed: np.ndarray, edges: tuple[float, ...]) -> dict[str, np.ndarray]:
    """{label: mask} of the windows in each bin of the study vehicle's last observed speed (m/s,
    bins split at `edges`); an empty bin is left out."""
    b = np.searchsorted(np.asarray(edges), speed, side="right")
    bounds = (0.0, *edges, float("inf"))
    return {f"[{bounds[k]:g}, {bounds[k + 1]:g}) m/s": mask
            for k in range(len(edges) + 1) for mask in [b == k] if mask.any()}


def by_speed(samples: np.ndarray, truth: np.ndarray, speed: np.ndarray, edges: tuple[float, ...],
             platoon: np.ndarray) -> dict:
    """The errors of the windows in each of the `speed_bins`, in feet, with how many windows and
    how many platoons (`platoon` [N], each window's) the bin holds."""
    return {label: {"n_windows": int(mask.sum()), "n_platoons": int(len(np.unique(platoon[mask]))),
                    **to_feet(sample_errors(samples[mask], truth[mask]))}
            for label, mask in speed_bins(speed, edges).items()}


def _add_ratios(result: dict) -> None:
    if "cv" not in result["models"]:
        return
    cv = result["models"]["cv"]
    for entry in result["models"].values():
        entry["rmse_ratio_cv"] = ratio(entry["rmse"], cv["rmse"])
        if "online_blend" in entry:
            entry["online_blend"]["rmse_ratio_cv"] = ratio(entry["online_blend"]["rmse"], cv["rmse"])
        for key in ("by_source", "by_speed"):
            for part_name, part in entry.get(key, {}).items():
                part["rmse_ratio_cv"] = ratio(part["rmse"], cv[key][part_name]["rmse"])
                if "online_blend" in part:
                    part["online_blend"]["rmse_ratio_cv"] = ratio(part["online_blend"]["rmse"],
                                                                  cv[key][part_name]["rmse"])
        for src, part in entry.get("by_source", {}).items():
            for bin_name, piece in part.get("by_speed", {}).items():
                cv_rmse = cv["by_source"][src]["by_speed"][bin_name]["rmse"]
                piece["rmse_ratio_cv"] = ratio(piece["rmse"], cv_rmse)
                if "online_blend" in piece:
                    piece["online_blend"]["rmse_ratio_cv"] = ratio(piece["online_blend"]["rmse"], cv_rmse)


def ratio(rmse: list[float], cv: list[float]) -> list[float | None]:
    return [float(a / b) if b > 0 else None for a, b in zip(rmse, cv)]


def checkpoint_warnings(meta: dict | None, args: argparse.Namespace) -> list[str]:
    """Why a checkpoint's scores here are not held-out ones, or not like for like.

    * Trained on the time-block split and scored on its val or test part: fine.
    * Trained on a by-platoon split (any checkpoint without ``split_scheme``): its
      train part holds vehicles of this test part at the same frames.
    * Trained on the paper's window split with another seed: other windows were train.
    * Trained on other NGSIM speeds (causal or published) than those scored.
    """
    if not meta:
        return []
    out = []
    split, scheme = meta.get("split"), meta.get("split_scheme")
    if args.split in TIME_BLOCK_SPLITS and split == "test" and scheme != SPLIT_SCHEME:
        out.append("trained on a by-platoon split, whose train part holds vehicles of this "
                   f"{scored_part(args.split)} part at the same frames: its scores here are not held out")
    if args.split == "paper" and split == "paper":
        trained = meta.get("split_seed", meta.get("seed"))
        if trained is not None and int(trained) != args.split_seed:
            out.append(f"trained on split 'paper' with split seed {trained}, scored on split seed "
                       f"{args.split_seed}: some test windows were training windows (pass --split-seed {trained})")
    if args.split == "dev" and (seen := sorted(_file_names(meta.get("data", []) + meta.get("pair_data", []))
                                               & _file_names(args.data))):
        out.append(f"trained on {len(seen)} of the scored files ({', '.join(seen[:3])}"
                   f"{', ...' if len(seen) > 3 else ''}): --split dev scores their train block, "
                   "so its scores here are not held out")
    trained_speed = meta.get("speed", "published")
    if trained_speed != args.speed:
        out.append(f"trained on {trained_speed} NGSIM speeds, scored on {args.speed} ones")
    return out


def raw_warning(metas: list[dict | None], data: Scoring, input_filter: str = "none") -> str | None:
    """Why a Crossfusor checkpoint's forecasts on raw rows are not what it was built for: the
    record of every member's training (its `meta`) names no histories perturbed as raw sources
    are (`meta["augment"]` with noise), and a scored source is raw NGSIM rows, unfiltered
    (`input_filter`, as --input-filter, is "none"). Such models break down on noisier histories
    than their training's (RESULTS.md section 4); the env's default `crossfusor` is one (section
    2): raw rows were among its sources, none perturbed. The record is of the last phase: a model
    resumed from a perturbed checkpoint and trained on without noise is named too. A checkpoint
    without a record, or a baseline fitted here, is not judged."""
    if input_filter != "none" or not metas or not all(isinstance(m, dict) and m for m in metas):
        return None
    augments = [m.get("augment") or {} for m in metas]
    if any(a.get("noise_m", 0) > 0 or a.get("recorded_noise") for a in augments):
        return None
    raw = [s for s, info in data.sources.items() if info.get("raw")]
    if not raw:
        return None
    return (f"its training record names no histories perturbed as raw sources are (no --augment-noise), "
            f"scored on raw NGSIM rows ({', '.join(map(str, raw[:3]))}{', ...' if len(raw) > 3 else ''}): "
            "it was not trained for their noise; crossfusor-ngsim, trained on perturbed histories, is the "
            "shipped forecaster for raw recordings (RESULTS.md section 2)")


def set_sampler(model, spec: str) -> None:
    """'ddpm' or 'ddimN' (N steps) on a diffusion model, optionally '+mu' (samples centred
    on the prior mean) or '+samples' (on their own mean); without either, the checkpoint's."""
    if not hasattr(model, "set_sampler"):
        raise ConfigError(f"{model.name} has no sampler to set (got ':{spec}')")
    try:
        sampler, steps, centre = parse_spec(spec, model.diffusion_steps)
        model.set_sampler(sampler, steps)  # more steps than the model was trained with are refused here
    except ValueError as exc:
        raise ConfigError(f"--models {model.name}:{spec}: {exc}") from exc
    if centre:
        model.set_centre(centre)


def machine(device: str) -> str:
    from crossfusor.training import resolve_device

    dev = resolve_device(device)
    gpu = f", {torch.cuda.get_device_name(dev)}" if dev.type == "cuda" else ""
    return (f"{platform.machine()} {platform.processor() or platform.system()}, "
            f"{torch.get_num_threads()} torch threads, device {dev}{gpu}")


def _title(r: dict) -> str:
    split = f"split {r['split']}" + (" (LEAKY window split)" if r["split"] == "paper" else
                                     " (time blocks)" if r["split"] in TIME_BLOCK_SPLITS else "")
    return (f"{split}, {r['n_windows']} {scored_part(r['split'])} windows from "
            f"{r['n_platoons']} platoons, seed {r['seed']}")


def _file_names(paths: list) -> set[str]:
    """The names of the files `paths` name (a folder: the files in it), as far as they exist here."""
    names = set()
    for p in map(Path, paths):
        if p.is_dir():
            names.update(f.name for f in p.iterdir() if f.is_file())
        else:
            names.add(p.name)
    return names


def scored_part(split: str) -> str:
    """Which part of the windows a split scores: 'val' for --split val, 'train+val' for --split
    dev, else 'test'."""
    return {"val": "val", "dev": "train+val"}.get(split, "test")


def markdown_table(models: dict[str, dict], horizons: list, timing: bool = True) -> list[str]:
    """RMSE [ft] per horizon, ADE, FDE (and ms/window); then RMSE / CV and the 90% band's
    coverage where the models have them."""
    hs = " | ".join(f"{h} s" for h in horizons)
    lines = [f"| model | {hs} | ADE | FDE |" + (" ms/window |" if timing else ""),
             "|---|" + "---:|" * (len(horizons) + 2 + timing)]
    for name, m in models.items():
        cells = " | ".join(f"{x:.2f}" for x in m["rmse"])
        lines.append(f"| {name} | {cells} | {m['ade']:.2f} | {m['fde']:.2f} |"
                     + (f" {m['ms_per_window']:.3f} |" if timing else ""))
    if any("rmse_ratio_cv" in m for m in models.values()):
        lines += ["", f"| RMSE / CV | {hs} |", "|---|" + "---:|" * len(horizons)]
        lines += [f"| {name} | " + " | ".join("n/a" if x is None else f"{x:.3f}"
                                              for x in m.get("rmse_ratio_cv", [None] * len(horizons))) + " |"
                  for name, m in models.items()]
    lines += _interval_table(models, hs)
    sampled = {n: m for n, m in models.items() if m.get("min_ade") is not None}
    if sampled:
        lines += ["", f"| sampling model | samples | minADE | minFDE | 90% band covers at {hs} |",
                  "|---|---:|---:|---:|" + "---:|" * len(horizons)]
        lines += [f"| {name} | {m['samples']} | {m['min_ade']:.2f} | {m['min_fde']:.2f} | "
                  + " | ".join(f"{c:.2f}" for c in m["coverage90"]) + " |" for name, m in sampled.items()]
    online = {n: m["online_band"] for n, m in sampled.items() if m.get("online_band")}
    if online:
        lines += ["", f"| the band recalibrated online | last outcomes kept | 90% band covers at {hs} | "
                      f"mean stretch at {hs} |", "|---|---:|" + "---:|" * 2 * len(horizons)]
        lines += [f"| {name} | {o['window']} | " + " | ".join(f"{c:.2f}" for c in o["coverage90"]) + " | "
                  + " | ".join(f"{f:.2f}" for f in o["factor"]) + " |"
                  for name, runs in online.items() for o in runs]
    blended = {n: m["online_blend"] for n, m in models.items() if m.get("online_blend")}
    if blended:
        b = next(iter(blended.values()))
        cold = f", weight {b['cold_weight']:g} while cold" if b.get("cold_weight") else ""
        lines += ["", f"| leaning on {b['with']} online (latest {b['window']}{cold}) | RMSE [ft] at {hs} | RMSE / CV at {hs} | "
                      f"mean weight at {hs} | band covers online at {hs} |",
                  "|---|" + "---:|" * 4 * len(horizons)]
        for name, o in blended.items():
            cover = o.get("online_coverage90")
            cells = ([f"{x:.2f}" for x in o["rmse"]]
                     + ["n/a" if x is None else f"{x:.3f}" for x in o.get("rmse_ratio_cv", [None] * len(horizons))]
                     + [f"{w:.2f}" for w in o["weight"]]
                     + (["-"] * len(horizons) if cover is None else [f"{c:.2f}" for c in cover]))
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _interval_table(models: dict[str, dict], hs: str) -> list[str]:
    """--bootstrap: each model's RMSE / CV as an interval over clusters drawn (its leaned forecast's
    too); then, paired, the last model's RMSE over each other's and each leaned forecast's over its
    own; or the note of why there is none."""
    boots = [(name, m["bootstrap"]) for name, m in models.items() if "bootstrap" in m]
    if not boots:
        return []
    b = boots[0][1]
    if "note" in b:
        return ["", f"no bootstrap interval: {b['note']}"]
    cells = lambda iv: " | ".join("n/a" if lo is None else f"{lo:.3f}-{hi:.3f}" for lo, hi in iv)  # noqa: E731
    units = _plural(b["unit"])
    head = f"{b['level']:.0%} interval, {b['clusters']} {units} drawn {b['resamples']} times"
    leaned = [(name, m["online_blend"]) for name, m in models.items() if "bootstrap" in m.get("online_blend", {})]
    rows = [(name, bs["versus"]["cv"]) for name, bs in boots if "cv" in bs["versus"]]
    rows += [(f"{name}, leaned on {o['with']}", o["bootstrap"]["versus"]["cv"]) for name, o in leaned
             if "cv" in o["bootstrap"]["versus"]]
    lines = []
    if rows:
        lines += ["", f"| RMSE / CV, {head} | {hs} |", "|---|" + "---:|" * len(rows[0][1])]
        lines += [f"| {name} | {cells(iv)} |" for name, iv in rows]
    last, last_boot = boots[-1]
    paired = [(f"{last} / {other}", iv) for other, iv in last_boot["versus"].items()
              if other != "cv" and not other.endswith(" leaned")]
    paired += [(f"{name} leaned / {name}", o["bootstrap"]["versus"][name]) for name, o in leaned]
    if paired:
        lines += ["", f"| paired RMSE ratio, {head} | {hs} |", "|---|" + "---:|" * len(paired[0][1])]
        lines += [f"| {name} | {cells(iv)} |" for name, iv in paired]
        lines += ["", "Two intervals against CV may overlap while the paired one excludes 1: the same "
                      f"{units} are drawn for every model. Every pair is in the JSON."]
    return lines


def _plural(unit: str) -> str:
    """A bootstrap's cluster, plural: "platoon" -> "platoons", "block of 60 s" -> "blocks of 60 s"."""
    head, _, tail = unit.partition(" ")
    return f"{head}s {tail}".rstrip()


def source_order(r: dict) -> list[str]:
    """The scored sources, raw NGSIM rows first."""
    return sorted(r["sources"], key=lambda s: (not r["sources"][s]["raw"], Path(s).name))


def report(r: dict) -> str:
    """The printed report: one section per source, raw rows first; the pooled figure
    after them, as a secondary one, when there are several sources."""
    part = scored_part(r["split"])
    lines = [
        f"data: {', '.join(r['data'])}",
        f"split: {r['split']} ({r['split_note']}), seed {r['seed']}, stride {r['stride']} frames",
        f"{part}: {r['n_windows']} windows from {r['n_platoons']} platoons "
        f"({r['n_platoons_total']} platoons in all); speeds: {r['speed']}; input filter: "
        f"{r['input_filter']}; perturbed: {r.get('perturb', 'none')}; smoothing: {r['smoothing']}",
        f"learned baselines fitted on: {r['fitted_on']} ({r['n_windows_train']} windows); "
        f"vehicle-frames shared with the {part} windows: "
        + (", ".join(f"{v}" for v in r["shared_vehicle_frames"].values()) or "not checked (leaky split)"),
        f"machine: {r['machine']}",
        f"RMSE per horizon over {part} windows, ADE/FDE over 5 s, all in feet",
    ]
    single = len(r["sources"]) == 1
    for src in source_order(r):
        info = r["sources"][src]
        models = r["models"] if single else {n: m["by_source"][src] for n, m in r["models"].items()}
        n = r["models"][next(iter(r["models"]))]["by_source"][src]["n_windows"] if r["models"] else 0
        lines += ["", f"### {Path(src).name}: {info['processing']}, {n} windows", ""]
        if src in r.get("roughness", {}):
            q = r["roughness"][src]
            lines += [f"history roughness (mean |second difference| of the study vehicle's positions, "
                      f"as scored): median {q['median']:.2f} m/s^2, 5-95% {q['p5']:.2f}-{q['p95']:.2f}", ""]
        lines += markdown_table(models, r["horizons_s"], timing=single)
        lines += _speed_tables(models, r["horizons_s"], Path(src).name)
        lines += _pair_table(r.get("pair_errors", {}).get(src, {}), r["horizons_s"])
    if not single:
        lines += ["", "### pooled over all sources (secondary: the sources differ in processing)", ""]
        lines += markdown_table(r["models"], r["horizons_s"])
    return "\n".join(lines)


def _pair_table(pairs: dict[str, dict], horizons: list) -> list[str]:
    """The report's --pair-errors table of one source: each pair's error correlation and its
    average's RMSE (/ CV where cv was scored) per horizon."""
    if not pairs:
        return []
    as_ratio = all("average_rmse_ratio_cv" in p for p in pairs.values())
    unit = "RMSE / CV" if as_ratio else "RMSE [ft]"
    lines = ["", "two models' point forecasts: their errors' correlation over the windows, and the "
                 f"{unit} of their average", "",
             "| pair | | " + " | ".join(f"{h:g} s" for h in horizons) + " |", "|---|---|" + "---:|" * len(horizons)]
    fmt = lambda v: "n/a" if v is None else f"{v:.3f}"  # noqa: E731
    for name, p in pairs.items():
        avg = p["average_rmse_ratio_cv"] if as_ratio else p["average_rmse"]
        lines.append(f"| {name} | correlation | " + " | ".join(map(fmt, p["error_correlation"])) + " |")
        lines.append(f"| | average, {unit} | " + " | ".join(map(fmt, avg)) + " |")
    return lines


def _speed_tables(models: dict, horizons: list, source: str) -> list[str]:
    """The report's tables per bin of the study vehicle's speed (`--by-speed`), of one source."""
    lines = []
    for label, part in next(iter(models.values()), {}).get("by_speed", {}).items():
        platoons = f" from {part['n_platoons']} platoons" if "n_platoons" in part else ""  # older files lack it
        lines += ["", f"#### {source}, study vehicle's speed {label} at the last observed frame: "
                      f"{part['n_windows']} windows{platoons}", ""]
        lines += markdown_table({n: m["by_speed"][label] for n, m in models.items()}, horizons, timing=False)
    return lines


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        result = run(args)
    except (ConfigError, DataError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(report(result))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
