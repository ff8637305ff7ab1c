from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from crossfusor import save_platoons
from crossfusor.diffusion.config import CrossfusorConfig
from crossfusor.diffusion.model import Crossfusor
from tests.test_baselines import cv_platoons
from train_predictor import main


def test_train_command_writes_checkpoint_log_and_resumes(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "cf.pt"
    args = ["--data", str(data), "--epochs", "2", "--max-train-windows", "64", "--val-windows", "16",
            "--val-samples", "2", "--seed", "0", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "epoch 1:" in printed and "epoch 2:" in printed  # one line per epoch, even without bars
    assert "split test (time blocks, no seed), seed 0" in printed  # the time blocks take no seed
    summary = json.loads(printed[printed.index("\n{") + 1:])
    assert summary["epochs_run"] == 2 and summary["size_bytes"] < 10_000_000
    rows = list(csv.DictReader(open(out.with_suffix(".csv"))))
    assert [r["epoch"] for r in rows] == ["1", "2"] and all(float(r["val_score"]) > 0 for r in rows)
    model = Crossfusor.load(out, device="cpu")
    assert model.meta["split"] == "test" and model.meta["n_train_windows"] == 64
    assert model.meta["best_epoch"] in (1, 2)
    resumed = tmp_path / "cf2.pt"
    assert main(args[:-3] + ["--out", str(resumed), "--resume", str(out), "--no-progress"]) == 0
    again = Crossfusor.load(resumed, device="cpu")
    assert again.config == model.config
    assert again.meta["resumed_from"]["path"] == str(out)
    assert again.meta["resumed_from"]["best_epoch"] == model.meta["best_epoch"]


def test_resume_keeps_the_starting_weights_when_no_epoch_beats_them(tmp_path, capsys):
    """A warm start is validated first: epochs that score worse (here a learning rate
    that wrecks the weights) do not replace it, and the meta says best epoch 0."""
    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "cf.pt"
    args = ["--data", str(data), "--epochs", "2", "--max-train-windows", "64", "--val-windows", "16",
            "--val-samples", "2", "--seed", "0", "--no-progress", "--no-calibration"]
    assert main(args + ["--out", str(out)]) == 0
    start = Crossfusor.load(out, device="cpu")
    wrecked = tmp_path / "wrecked.pt"
    assert main(args + ["--out", str(wrecked), "--resume", str(out), "--lr", "1",
                        "--epochs", "1"]) == 0
    printed = capsys.readouterr().out
    kept = Crossfusor.load(wrecked, device="cpu")
    after = printed.split("training crossfusor")[-1]
    assert "(best)" not in after
    assert f"starting weights: val {kept.meta['val_rmse_5s_m']:.4f}" in after
    rows = list(csv.DictReader(open(wrecked.with_suffix(".csv"))))
    assert float(rows[0]["val_score"]) > kept.meta["val_rmse_5s_m"]
    assert kept.meta["best_epoch"] == 0
    assert main(["--data", str(data), "--model", "lstm", "--resume", str(out), "--out",
                 str(tmp_path / "l.pt")]) == 2
    assert "not --model lstm" in capsys.readouterr().err
    for name, tensor in start.net.state_dict().items():
        assert torch.equal(tensor, kept.net.state_dict()[name]), name


def test_train_command_ablation_flags_reach_the_config(tmp_path):
    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "abl.pt"
    assert main(["--data", str(data), "--epochs", "1", "--max-train-windows", "32",
                 "--val-windows", "8", "--val-samples", "2", "--no-noise-scaling",
                 "--no-cross-attention", "--out", str(out), "--no-progress"]) == 0
    cfg = Crossfusor.load(out, device="cpu").config
    assert not cfg.noise_scaling and not cfg.cross_attention and cfg.history_encoding


def test_width_scales_every_layer_and_reaches_the_checkpoint(tmp_path):
    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "wide.pt"
    assert main(["--data", str(data), "--epochs", "1", "--max-train-windows", "32", "--val-windows", "8",
                 "--val-samples", "2", "--width", "1.5", "--out", str(out), "--no-progress"]) == 0
    model = Crossfusor.load(out, device="cpu")
    cfg = model.config
    assert (cfg.gru_hidden, cfg.embed, cfg.ff, cfg.unet_channels) == (75, 75, 150, (16, 24, 48, 96, 192))
    assert cfg.embed % cfg.heads == 0
    norms = [m for m in model.net.modules() if isinstance(m, torch.nn.GroupNorm)]
    assert norms and all(m.num_groups == 8 for m in norms)
    narrow = Crossfusor(CrossfusorConfig(), device="cpu")
    count = lambda m: sum(p.numel() for p in m.net.parameters())  # noqa: E731
    assert count(model) > 1.5 * count(narrow)


def test_train_command_lstm_and_gru(tmp_path):
    from crossfusor.baselines import PlainGRU, VanillaLSTM

    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    for name, kind in (("lstm", VanillaLSTM), ("gru", PlainGRU)):
        out = tmp_path / f"{name}.pt"
        assert main(["--data", str(data), "--model", name, "--epochs", "1", "--max-train-windows",
                     "64", "--out", str(out), "--no-progress"]) == 0
        pred = kind.load(out, device="cpu").predict(
            __import__("crossfusor").make_windows(cv_platoons(n=2)).history())
        assert pred.shape[1:] == (1, 50) and np.all(np.isfinite(pred))


def test_the_benchmark_flags_checkpoints_whose_training_overlaps_the_scored_part(tmp_path, capsys):
    """A checkpoint of the time-block split scored on its test part is held out; one that
    records no split scheme (a by-platoon split) or other NGSIM speeds is flagged."""
    from crossfusor.evaluation.benchmark import main as bench

    data = save_platoons(cv_platoons(n=30, frames=120), tmp_path / "p.npz")
    ckpt = tmp_path / "m.pt"
    assert main(["--data", str(data), "--model", "regressor", "--epochs", "1", "--val-windows", "8",
                 "--seed", "1", "--no-progress", "--out", str(ckpt)]) == 0
    model = Crossfusor.load(ckpt, device="cpu")
    assert model.meta["split_scheme"] == "time-blocks" and model.meta["speed"] == "causal"
    old = tmp_path / "old.pt"
    model.meta = {k: v for k, v in model.meta.items() if k not in ("split_scheme", "speed")}
    model.save(old)
    capsys.readouterr()
    out = tmp_path / "r.json"
    assert bench(["--data", str(data), "--models", "cv,m,old", "--checkpoint", f"m={ckpt}",
                  "--checkpoint", f"old={old}", "--seed", "0", "--json", str(out),
                  "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning: m:" not in err
    assert "warning: old: trained on a by-platoon split" in err
    assert "warning: old: trained on published NGSIM speeds, scored on causal ones" in err
    r = json.loads(out.read_text())
    assert "split_warning" in r["models"]["old"] and "split_warning" not in r["models"]["m"]


def test_calibration_uses_the_checkpoints_own_split_seed(tmp_path, capsys):
    from crossfusor.diffusion.calibration import main as calibrate_main

    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "cf.pt"
    assert main(["--data", str(data), "--split", "paper", "--epochs", "1", "--max-train-windows",
                 "32", "--val-windows", "8", "--val-samples", "2", "--seed", "1", "--split-seed", "0",
                 "--no-calibration", "--out", str(out), "--no-progress"]) == 0
    assert "split paper, split seed 0, seed 1" in capsys.readouterr().out  # the random split's own seed
    for extra, expect in (([], 0), (["--split-seed", "2"], 2)):
        assert calibrate_main(["--checkpoint", str(out), "--data", str(data), "--split", "paper",
                               "--samplers", "ddim1", "--samples", "2", "--seed", "5", *extra]) == 0
        assert Crossfusor.load(out, device="cpu").meta["calibration"]["ddim1"]["split_seed"] == expect


def _expected_train_windows(data: str, pair_data: str, stride: int = 1) -> tuple[int, int]:
    """(platoon train windows, pair-data windows in the train block), from the library."""
    from crossfusor import load_platoons, make_windows, split_windows
    from crossfusor.data.loading import load_leader_study_runs
    from crossfusor.data.windows import extra_train_windows, time_blocks

    platoons = load_platoons(data, cache=False, progress=False)
    parts = split_windows(make_windows(platoons), platoons, "test")
    extra, _ = extra_train_windows(load_leader_study_runs(pair_data, progress=False),
                                   time_blocks(platoons), stride)
    return len(parts["train"]), len(extra)


def test_pair_data_joins_the_train_part_in_the_train_block_only(tmp_path, capsys):
    """--pair-data adds each pair as a platoon with a virtual follower, only the windows
    that lie in their recording's train block."""
    from tests.synth import write_pair

    for k in range(12):  # platoon (3k+1, 3k+2, 3k+3) from two pairs, 5 s after the last
        t = np.round(np.arange(5 * k, 5 * k + 10, 0.1), 1)  # 100 frames: 21 windows a run
        x_s = 100 + 30 * (t - t[0]) + k
        write_pair(tmp_path / "pairs", "p", follower=3 * k + 2, leader=3 * k + 1, t=t, x_f=x_s,
                   v_f=30, x_l=x_s + 60, v_l=30)
        write_pair(tmp_path / "pairs", "p", follower=3 * k + 3, leader=3 * k + 2, t=t,
                   x_f=x_s - 50, v_f=30, x_l=x_s, v_l=30)
    folder = str(tmp_path / "pairs")
    n_platoon, n_extra = _expected_train_windows(folder, folder)
    assert 0 < n_extra < 2 * 21 * 12
    out = tmp_path / "r.pt"
    base = ["--data", folder, "--model", "regressor", "--epochs", "1", "--val-windows", "8",
            "--seed", "0", "--no-progress"]
    assert main(base + ["--pair-data", folder, "--out", str(out)]) == 0
    meta = Crossfusor.load(out, device="cpu").meta
    assert meta["n_train_windows"] == n_platoon + n_extra
    assert meta["pair_data"] == [folder]
    assert "'extra windows in the val or test block': " in capsys.readouterr().out
    assert main(base + ["--pair-data", folder, "--pair-stride", "4", "--out", str(out)]) == 0
    meta = Crossfusor.load(out, device="cpu").meta
    assert meta["n_train_windows"] == n_platoon + _expected_train_windows(folder, folder, 4)[1]
    assert meta["pair_stride"] == 4


def test_pair_data_takes_an_ngsim_file(tmp_path, capsys):
    """An NGSIM file as --pair-data: its leader-study runs join the train part, in the
    train block only."""
    from tests.synth import platoon_rows, write_release

    rows = [platoon_rows(n_frames=100, first_frame=1 + 40 * k, ids=(3 * k + 1, 3 * k + 2, 3 * k + 3))
            for k in range(12)]
    path = str(write_release(tmp_path / "rows.txt", np.concatenate(rows)))
    n_platoon, n_extra = _expected_train_windows(path, path)
    assert n_platoon > 0 and n_extra > n_platoon  # each platoon is two leader-study runs
    out = tmp_path / "r.pt"
    assert main(["--data", path, "--pair-data", path, "--model", "regressor", "--epochs", "1",
                 "--val-windows", "8", "--seed", "0", "--no-progress", "--out", str(out)]) == 0
    assert Crossfusor.load(out, device="cpu").meta["n_train_windows"] == n_platoon + n_extra


@pytest.mark.parametrize("flags, fragment", [
    (["--resume", "{tmp}/missing.pt"], "--resume {tmp}/missing.pt: no such checkpoint file"),
    (["--resume", "{tmp}/corrupt.pt"], "--resume {tmp}/corrupt.pt: not a readable checkpoint"),
    (["--batch-size", "0"], "--batch-size must be an integer >= 1, got 0"),
    (["--lr", "-1"], "--lr must be a finite number > 0, got -1.0"),
    (["--lr", "nan"], "--lr must be a finite number > 0, got nan"),
    (["--epochs", "0"], "--epochs must be an integer >= 1, got 0"),
    (["--patience", "0"], "--patience must be an integer >= 1, got 0"),
    (["--stride", "0"], "--stride must be >= 1, got 0"),
    (["--smooth", "-3"], "--smooth must be >= 0, got -3"),
    (["--val-samples", "0"], "--val-samples must be an integer >= 1, got 0"),
    (["--calibrate-samplers", "ddim0x"], "--calibrate-samplers: sampler spec must be ddpm or ddimN"),
    (["--model", "gru", "--resume", "{tmp}/missing.pt"], "--resume continues Crossfusor or regressor "
                                                         "checkpoints, not --model gru"),
    (["--width", "0"], "--width must be a factor in (0, 16], got 0"),
    (["--width", "nan"], "--width must be a factor in (0, 16], got nan"),
    (["--width", "1e20"], "--width must be a factor in (0, 16], got 1e+20"),
    (["--width", "2", "--resume", "{tmp}/corrupt.pt"], "--width sizes a new network; --resume continues "
                                                       "the checkpoint's own"),
    (["--model", "lstm", "--width", "2"], "--width scales Crossfusor or the regressor, not --model lstm"),
])
def test_a_bad_flag_is_one_line_with_exit_code_2_and_nothing_written(tmp_path, capsys, flags, fragment):
    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    (tmp_path / "corrupt.pt").write_bytes(b"PK not a checkpoint")
    out = tmp_path / "out" / "cf.pt"
    flags = [f.format(tmp=tmp_path) for f in flags]
    short = ["--epochs", "1", "--max-train-windows", "16", "--val-windows", "8", "--val-samples", "1",
             "--no-calibration"]  # a short run, were it to start
    assert main(["--data", str(data), *short, *flags, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert fragment.format(tmp=tmp_path) in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_an_output_it_cannot_write_is_refused_before_the_data_is_read(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "cf.pt"
    assert main(["--data", str(tmp_path / "missing.txt"), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --out {out}: cannot write under {tmp_path / 'file'} ({tmp_path / 'file'} is not a folder)"]


def test_a_calibration_sampler_past_the_models_steps_is_refused_before_training(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "out" / "cf.pt"
    assert main(["--data", str(data), "--epochs", "1", "--max-train-windows", "16", "--val-windows", "8",
                 "--val-samples", "1", "--calibrate-samplers", "ddim10,ddim500", "--out", str(out),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "error: --calibrate-samplers ddim500: the model has 200 diffusion steps", err
    assert not out.parent.exists()


@pytest.mark.parametrize("flags, says", [
    (["--device", "bogus"], "error: --device must be auto, cpu, cuda or cuda:N, got 'bogus'"),
    (["--pair-data", "{tmp}/pairs", "--split", "paper"], "error: --pair-data needs --split test"),
])
def test_a_bad_flag_is_refused_before_the_data_is_read(tmp_path, capsys, flags, says):
    """The data file is missing: a flag refused before it is looked for names the flag."""
    flags = [f.format(tmp=tmp_path) for f in flags]
    assert main(["--data", str(tmp_path / "missing.txt"), *flags, "--out", str(tmp_path / "out" / "cf.pt"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(says), err
    assert not (tmp_path / "out").exists()
