"""Train a forecaster on platoon windows and save its checkpoint.

    crossfusor-train --data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt \
        --data ../shared/data/ngsim/i80-pairs --epochs 10 --batch-size 64 --lr 1e-3 --seed 0 \
        --out runs/crossfusor.pt

(``python train_predictor.py ...`` from the repository root runs the same command.) Under
torchrun it trains data-parallel, ``--batch-size`` being the global batch
(`crossfusor.training.distributed`):

    torchrun --standalone --nproc-per-node 2 train_predictor.py --data ... --out runs/cf.pt

Trains on the train part of the time-block split (per recording, the earliest
windows train, then val, then test: no vehicle in two parts at the same frames),
validates on its val part each epoch (RMSE at 5 s), keeps the best epoch, and
writes a CSV of the curves beside the checkpoint. Ablations are flags. The training
flags fill a `TrainConfig` (kept in the checkpoint), the network flags a
`CrossfusorConfig`; both check their values, and a bad one is reported by its flag.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from crossfusor import PlatoonSet, PlatoonWindows, load_platoons, make_windows, split_windows
from crossfusor.baselines import GRUConfig, LSTMConfig, PlainGRU, VanillaLSTM
from crossfusor.data.augment import RAW_NGSIM_NOISE_M, Augmentation
from crossfusor.data.loading import load_leader_study_runs, smooth_platoons
from crossfusor.data.ngsim import SPEEDS
from crossfusor.data.windows import SPLIT_SCHEME, extra_train_windows, time_blocks
from crossfusor.diffusion.calibration import (CALIBRATION_SAMPLES, CALIBRATION_WINDOWS, calibrate,
                                              calibration_record, check_steps, parse_spec)
from crossfusor.diffusion.config import ANCHORS, CrossfusorConfig
from crossfusor.diffusion.model import Crossfusor
from crossfusor.errors import CheckpointError, ConfigError, DataError, check_writable, flag_error
from crossfusor.training import LR_SCHEDULES, TrainConfig, check_device, distributed, resolve_device

DEFAULTS = TrainConfig()
MAX_WIDTH = 16


def add_model_flags(p: argparse.ArgumentParser) -> None:
    """The network's ablation and anchor flags, and the training perturbations."""
    p.add_argument("--no-noise-scaling", action="store_true", help="ablation: isotropic noise")
    p.add_argument("--no-history-encoding", action="store_true",
                   help="ablation: no GRU / location attention / FFT on the study history")
    p.add_argument("--no-cross-attention", action="store_true",
                   help="ablation: a linear layer instead of the cross-attention block")
    p.add_argument("--no-prior-mean", action="store_true",
                   help="the paper's zero-mean prior (no learned prior mean)")
    p.add_argument("--width", type=float, default=1.0, metavar="F",
                   help="scale the network's widths by F, 0 < F <= 16: the study-history GRU, the "
                        "embedding (rounded to a multiple of the heads), the feed-forward layer and "
                        "the U-Net channels (rounded to multiples of 8, its norm's groups); "
                        "Crossfusor and the regressor, new networks only (not with --resume); "
                        "1 = the paper's Table I")
    p.add_argument("--anchor", choices=ANCHORS, default="cv",
                   help="the physical forecast the model learns a residual over: cv (constant "
                        "velocity) or idm (IDM fitted on the train part, leader at its last speed)")
    p.add_argument("--augment-noise", type=float, default=0.0, metavar="M",
                   help="train on histories with position noise of M metres (the raw NGSIM rows' "
                        f"level is {RAW_NGSIM_NOISE_M}; crossfusor.data.augment), speeds and spacings "
                        "following; 0 = off")
    p.add_argument("--augment-noise-min", type=float, default=0.0, metavar="M",
                   help="draw each window's noise level log-uniformly from M to --augment-noise "
                        "(raw rows hold clean stretches and rough ones); 0 = every window at "
                        "--augment-noise")
    p.add_argument("--augment-length", type=float, default=0.0, metavar="M",
                   help="errors of M metres (standard deviation) in vehicle lengths, i.e. spacings")
    p.add_argument("--augment-drop-follower", type=float, default=0.0, metavar="P",
                   help="share of windows whose follower is replaced by a virtual one")
    p.add_argument("--augment-share", type=float, default=0.5, metavar="P",
                   help="share of windows given the noise and length errors, drawn per batch")
    speed = ("one extra speed from [-A, A] m/s for every vehicle of a share --augment-speed-share (default "
             "0.5) of the windows, history and future (crossfusor.data.augment); 0 = off")
    p.add_argument("--augment-speed-offset", type=float, default=0.0, metavar="A", help=speed)
    p.add_argument("--augment-speed-share", type=float, default=None, metavar="P", help="see --augment-speed-offset")
    p.add_argument("--val-perturb", default="none",
                   metavar="none|noise:M|noise:A-B|length:M|smooth:A|assume-length:L|no-follower|noisy-future",
                   help="choose the epoch on the val windows as recorded and with their histories "
                        "perturbed so, futures seen from the perturbed last position (the mean of the "
                        "two RMSEs at 5 s), e.g. noise:0.12 where the val part is a smoothed source and "
                        "raw data is the aim")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", action="append", required=True, metavar="PATH")
    p.add_argument("--model", choices=("crossfusor", "regressor", "lstm", "gru"), default="crossfusor",
                   help="regressor: Crossfusor's encoders with a deterministic head (no diffusion); "
                        "lstm: V-LSTM; gru: the plain GRU reference (crossfusor.baselines.gru)")
    p.add_argument("--split", choices=("test", "paper"), default="test",
                   help="test: time blocks per recording, 70/10/20, no vehicle in two parts at "
                        "the same frames; paper: random window split (leaky)")
    p.add_argument("--speed", choices=SPEEDS, default="causal",
                   help="NGSIM speeds: causal (v_Vel two frames earlier, known at its frame) or "
                        "published (v_Vel as released, which looks two frames ahead)")
    p.add_argument("--epochs", type=int, default=DEFAULTS.epochs)
    p.add_argument("--batch-size", type=int, default=DEFAULTS.batch_size)
    p.add_argument("--lr", type=float, default=DEFAULTS.lr)
    p.add_argument("--patience", type=int, default=DEFAULTS.patience, help="epochs without improvement before stopping")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split-seed", type=int, default=None,
                   help="seed of the paper's random window split (default: --seed); the time-block "
                        "split of --split test uses no seed")
    p.add_argument("--device", default="auto")
    p.add_argument("--threads", type=int, default=1,
                   help="CPU threads for torch (1 is fastest for these small sequential "
                        "networks on 2 cores, see benchmarks/RESULTS.md)")
    p.add_argument("--pair-data", action="append", default=[], metavar="PATH",
                   help="a folder of leader-follower pair CSVs or an NGSIM file whose every "
                        "leader-study run joins the train part as a platoon with a virtual follower "
                        "(crossfusor.data.loading.load_leader_study_runs); only windows inside their "
                        "recording's train block are kept. --split test only")
    p.add_argument("--pair-stride", type=int, default=None, metavar="N",
                   help="frames between the --pair-data windows' starts (default: --stride); "
                        "N > 1 thins the pairs' many overlapping windows")
    p.add_argument("--stride", type=int, default=1)
    p.add_argument("--smooth", type=int, default=0)
    p.add_argument("--max-train-windows", type=int, default=None,
                   help="train on a seeded random subset (for quick runs)")
    add_model_flags(p)
    p.add_argument("--val-windows", type=int, default=DEFAULTS.val_windows,
                   help="validation subset (seeded) scored each epoch")
    p.add_argument("--val-samples", type=int, default=DEFAULTS.val_samples, help="samples per validation window")
    p.add_argument("--calibrate-samplers", default="ddim10,ddim5,ddim2,ddim1",
                   help="samplers whose spread is calibrated on val after training")
    p.add_argument("--no-calibration", action="store_true")
    p.add_argument("--lr-schedule", choices=LR_SCHEDULES, default=DEFAULTS.lr_schedule,
                   help="cosine: the learning rate falls to 0 along half a cosine over --epochs")
    p.add_argument("--resume", type=Path, default=None,
                   help="continue this Crossfusor or regressor checkpoint (its own config); its "
                        "weights are validated first and kept unless an epoch beats them")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


#: (flag, attribute, least value) of the data flags; None (where allowed) means "not given".
#: The training flags are checked by `TrainConfig`.
AT_LEAST = (("--threads", "threads", 1), ("--stride", "stride", 1), ("--pair-stride", "pair_stride", 1),
            ("--smooth", "smooth", 0), ("--max-train-windows", "max_train_windows", 1))


def train_config(args: argparse.Namespace) -> TrainConfig:
    """The run's `TrainConfig` from its flags (ConfigError naming the flag)."""
    try:
        return TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                           patience=args.patience, lr_schedule=args.lr_schedule,
                           seed=args.seed, val_windows=args.val_windows, val_samples=args.val_samples)
    except ConfigError as exc:
        raise flag_error(exc) from None


AUGMENT_FLAGS = {"noise_m": "--augment-noise", "noise_min_m": "--augment-noise-min",
                 "length_m": "--augment-length", "drop_follower": "--augment-drop-follower",
                 "share": "--augment-share", "speed_offset": "--augment-speed-offset",
                 "speed_share": "--augment-speed-share"}


def augmentation(args: argparse.Namespace) -> Augmentation:
    """The training perturbations from their flags (ConfigError naming the flag)."""
    speed_share = args.augment_speed_share
    if speed_share is None:  # half the windows with an offset, none without
        speed_share = 0.5 if args.augment_speed_offset > 0 else 0.0
    elif not args.augment_speed_offset > 0:
        raise ConfigError("--augment-speed-share: needs --augment-speed-offset A > 0")
    try:
        return Augmentation(noise_m=args.augment_noise, noise_min_m=args.augment_noise_min,
                            length_m=args.augment_length, drop_follower=args.augment_drop_follower,
                            share=args.augment_share, speed_offset=args.augment_speed_offset,
                            speed_share=speed_share)
    except ConfigError as exc:
        raise flag_error(exc, AUGMENT_FLAGS) from None


def model_config(args: argparse.Namespace) -> CrossfusorConfig:
    """The network's config from the model, width and ablation flags."""
    if not 0 < args.width <= MAX_WIDTH:
        raise ConfigError(f"--width must be a factor in (0, {MAX_WIDTH}], got {args.width:g}")
    base = CrossfusorConfig()

    def wide(n: int, multiple: int = 1) -> int:
        return max(multiple, round(n * args.width / multiple) * multiple)

    return CrossfusorConfig(
        mode="regressor" if args.model == "regressor" else "diffusion",
        gru_hidden=wide(base.gru_hidden), embed=wide(base.embed, base.heads), ff=wide(base.ff),
        unet_channels=tuple(wide(c, 8) for c in base.unet_channels),
        noise_scaling=not args.no_noise_scaling, history_encoding=not args.no_history_encoding,
        cross_attention=not args.no_cross_attention, prior_mean=not args.no_prior_mean,
        anchor=args.anchor)


def validate(args: argparse.Namespace) -> TrainConfig:
    """Every flag within its range, before anything is loaded or written; returns the
    run's `TrainConfig`.

    Raises:
        ConfigError: naming the flag, the value and what is allowed.
    """
    config = train_config(args)
    augment = augmentation(args)
    if augment.active and args.model in ("lstm", "gru"):
        raise ConfigError(f"--augment-* flags train Crossfusor or the regressor, not --model {args.model}")
    val_perturb = Augmentation.from_flag("--val-perturb", args.val_perturb)
    if val_perturb.active and args.model in ("lstm", "gru"):
        raise ConfigError(f"--val-perturb chooses epochs of Crossfusor or the regressor, not --model {args.model}")
    val_perturb.check_readable("--val-perturb")
    if args.width != 1 and args.model in ("lstm", "gru"):
        raise ConfigError(f"--width scales Crossfusor or the regressor, not --model {args.model}")
    if args.width != 1 and args.resume:
        raise ConfigError("--width sizes a new network; --resume continues the checkpoint's own")
    model_config(args)
    check_writable("--out", args.out)
    for flag, name, least in AT_LEAST:
        value = getattr(args, name)
        if value is not None and value < least:
            raise ConfigError(f"{flag} must be >= {least}, got {value}")
    for spec in args.calibrate_samplers.split(","):
        try:
            parse_spec(spec, 1)
        except ValueError as exc:
            raise ConfigError(f"--calibrate-samplers: {exc}") from None
    if args.resume and args.model in ("lstm", "gru"):
        raise ConfigError(f"--resume continues Crossfusor or regressor checkpoints, not --model {args.model}")
    if args.pair_data and args.split != "test":
        raise ConfigError("--pair-data needs --split test: under the paper's window split every "
                          "vehicle is in the test part")
    check_device("--device", args.device)
    return config


def load_resumed(args: argparse.Namespace) -> Crossfusor | None:
    """The model that ``--resume`` continues (None without it).

    Raises:
        CheckpointError: naming the flag, for a missing, corrupt or foreign file.
    """
    if args.resume is None:
        return None
    try:
        return Crossfusor.load(args.resume, args.device)
    except CheckpointError as exc:
        raise CheckpointError(f"--resume {exc}") from None


def load_split(args: argparse.Namespace):
    sets = [load_platoons(d, smooth=args.smooth, speed=args.speed, progress=not args.no_progress)
            for d in args.data]
    platoons = PlatoonSet.concat(sets)
    parts = split_windows(make_windows(platoons, args.stride), platoons, args.split, args.split_seed)
    train = parts["train"]
    if args.pair_data:
        extra = pair_windows(args, platoons)
        train = PlatoonWindows.concat([train, extra])
    if args.max_train_windows and len(train) > args.max_train_windows:
        rng = np.random.default_rng(args.seed)
        train = train.subset(np.sort(rng.choice(len(train), args.max_train_windows, replace=False)))
    return platoons, train, parts["val"]


def pair_windows(args: argparse.Namespace, platoons: PlatoonSet) -> PlatoonWindows:
    """Windows of the `--pair-data` runs that lie in their recording's train block
    (`crossfusor.data.windows.extra_train_windows`), so they share no vehicle-frame with val
    or test. Their `platoon` indices count on from the last of `platoons`.
    """
    extra = PlatoonSet.concat([
        smooth_platoons(load_leader_study_runs(d, speed=args.speed, progress=not args.no_progress),
                        args.smooth) for d in args.pair_data])
    windows, left_out = extra_train_windows(extra, time_blocks(platoons), args.pair_stride or args.stride)
    print(f"pair data: {len(extra)} leader-study runs, {len(windows)} train-block windows "
          f"(left out: {extra.dropped | left_out})")
    return PlatoonWindows(windows.x, windows.v, windows.gap, windows.platoon + len(platoons),
                          windows.start)


def run_meta(args: argparse.Namespace, platoons: PlatoonSet, train: PlatoonWindows,
             val: PlatoonWindows) -> dict:
    """What the checkpoint records of its training run (plain data)."""
    return {"data": [str(d) for d in args.data], "pair_data": [str(d) for d in args.pair_data],
            "pair_stride": args.pair_stride or args.stride,
            "split": args.split, "split_scheme": SPLIT_SCHEME if args.split == "test" else "paper",
            "speed": args.speed, "seed": args.seed,
            "split_seed": args.split_seed,
            "n_train_windows": len(train), "n_val_windows": len(val),
            "n_platoons": len(platoons), "smooth": args.smooth, "stride": args.stride}


def train_baseline(args: argparse.Namespace, train: PlatoonWindows, val: PlatoonWindows, meta: dict):
    """Fit and save a V-LSTM or plain GRU (``--model lstm|gru``); returns its training log."""
    kind, config = (VanillaLSTM, LSTMConfig) if args.model == "lstm" else (PlainGRU, GRUConfig)
    model = kind(config(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                        patience=args.patience), device=args.device)
    model.fit(train, val, seed=args.seed, progress=not args.no_progress)
    meta.update(finish_ranks(model.net))
    if distributed.current().main:
        model.log.write_csv(args.out.with_suffix(".csv"))
        model.save(args.out, meta=meta)
    return model.log


def train_crossfusor(args: argparse.Namespace, run: TrainConfig, resumed: Crossfusor | None,
                     train: PlatoonWindows, val: PlatoonWindows, meta: dict):
    """Fit (or continue `resumed`), calibrate and save a Crossfusor or regressor; returns its log."""
    config = model_config(args)
    model = resumed if resumed is not None else Crossfusor(config, device=args.device)
    if args.resume:
        if model.config != config:
            print(f"note: resuming from {args.resume}: its own config is used "
                  f"(mode {model.config.mode}); the model flags given here are ignored")
        prior = model.meta
        meta["resumed_from"] = {"path": str(args.resume), **{
            k: prior[k] for k in ("train", "best_epoch", "val_rmse_5s_m", "resumed_from") if k in prior}}
    model.fit(train, val, run, progress=not args.no_progress, log_csv=args.out.with_suffix(".csv"),
              checkpoint=args.out, meta=meta, warm_start=args.resume is not None,
              augment=augmentation(args), val_perturb=Augmentation.from_flag("--val-perturb", args.val_perturb))
    meta_out = finish_ranks(model.net)
    if not distributed.current().main:
        return model.log
    if model.stochastic and not args.no_calibration:
        factors = calibrate(model, val, args.calibrate_samplers.split(","), args.seed,
                            num_samples=CALIBRATION_SAMPLES, max_windows=CALIBRATION_WINDOWS)
        record = calibration_record(args.split, args.seed, CALIBRATION_SAMPLES, CALIBRATION_WINDOWS)
        model.meta["calibration"] = {spec: record for spec in factors}
    model.meta.update(meta_out)
    model.save(args.out)
    return model.log


def finish_ranks(net: torch.nn.Module) -> dict:
    """Under torchrun: every rank's parameter checksum, gathered on every rank (they must be
    equal: the ranks trained in step), for the checkpoint's meta; nothing on one rank."""
    world = distributed.current()
    if not world.active:
        return {}
    sums: list = [None] * world.size
    torch.distributed.all_gather_object(sums, distributed.parameter_checksum(net))
    return {"world_size": world.size, "rank_parameter_checksums": sums}


def join_ranks(args: argparse.Namespace) -> distributed.World:
    """Under torchrun, join the process group (each rank on its own GPU where there are GPUs);
    a plain run is one rank. ConfigError for a batch the ranks cannot share evenly."""
    world = distributed.init_from_env(resolve_device(args.device))
    if world.active and resolve_device(args.device).type == "cuda":
        args.device = f"cuda:{world.local_rank}"
    if args.batch_size % world.size:
        raise ConfigError(f"--batch-size {args.batch_size} is not a multiple of the {world.size} ranks "
                          "(the batch is the global one, shared out evenly)")
    return world


def check_calibration_steps(args: argparse.Namespace, resumed: Crossfusor | None) -> None:
    """ConfigError for a --calibrate-samplers spec with more steps than the model to be trained
    has (its own config when resumed), before the data is read or anything trained."""
    if args.model in ("lstm", "gru") or args.no_calibration:
        return
    config = resumed.config if resumed is not None else model_config(args)
    if config.mode != "diffusion":
        return
    check_steps("--calibrate-samplers", args.calibrate_samplers.split(","), config.steps)


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    finally:
        distributed.shutdown()


def _main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.split_seed is None:
        args.split_seed = args.seed
    try:
        run = validate(args)
        world = join_ranks(args)
        if resolve_device(args.device).type == "cpu":
            torch.set_num_threads(args.threads)
        resumed = load_resumed(args)
        check_calibration_steps(args, resumed)
        platoons, train, val = load_split(args)
    except (ConfigError, DataError, CheckpointError) as exc:
        if distributed.current().main:
            print(f"error: {exc}", file=sys.stderr)
        return 2
    if world.main:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        print(f"training {args.model} on {len(train)} windows, validating on {len(val)} "
              f"({len(platoons)} platoons; split {args.split}"
              + (f", split seed {args.split_seed}" if args.split == "paper" else " (time blocks, no seed)")
              + f", seed {args.seed}"
              + (f"; {world.size} ranks" if world.active else "") + ")")
    meta = run_meta(args, platoons, train, val)
    t0 = time.perf_counter()
    if args.model in ("lstm", "gru"):
        log = train_baseline(args, train, val, meta)
    else:
        log = train_crossfusor(args, run, resumed, train, val, meta)
    wall = time.perf_counter() - t0
    if not world.main:
        return 0
    rows = log.rows
    summary = {"out": str(args.out), "wall_s": round(wall, 1), "epochs_run": len(rows),
               "best_epoch": log.best_epoch + 1, "best_val_rmse_5s_m": log.best_score,
               "train_samples_per_s": float(np.mean([r["samples_per_s"] for r in rows])),
               "size_bytes": args.out.stat().st_size}
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
