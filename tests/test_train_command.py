from __future__ import annotations

import csv
import json

import numpy as np
import torch

from crossfusor import save_platoons
from crossfusor.model import Crossfusor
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


def test_train_command_lstm(tmp_path):
    from crossfusor.baselines import VanillaLSTM

    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "lstm.pt"
    assert main(["--data", str(data), "--model", "lstm", "--epochs", "1", "--max-train-windows",
                 "64", "--out", str(out), "--no-progress"]) == 0
    pred = VanillaLSTM.load(out, device="cpu").predict(
        __import__("crossfusor").make_windows(cv_platoons(n=2)).history())
    assert pred.shape[1:] == (1, 50) and np.all(np.isfinite(pred))


def test_split_seed_keeps_the_split_and_the_benchmark_flags_another(tmp_path, capsys):
    """--seed 1 --split-seed 0 trains on split seed 0's train part; a model from
    split seed 1 scored on split seed 0 is flagged as not held out."""
    from crossfusor.benchmark import main as bench

    from dataclasses import replace

    from crossfusor import PlatoonSet

    ragged = PlatoonSet([replace(p, x=p.x[:, :80 + 3 * i], v=p.v[:, :80 + 3 * i], gap=p.gap[:, :80 + 3 * i])
                         for i, p in enumerate(cv_platoons(n=30, frames=300))])
    data = save_platoons(ragged, tmp_path / "p.npz")
    base = ["--data", str(data), "--model", "regressor", "--epochs", "1", "--val-windows", "8",
            "--no-progress"]
    meta = {}
    for name, seeds in (("a", ["--seed", "0"]), ("b", ["--seed", "1", "--split-seed", "0"]),
                        ("c", ["--seed", "1"])):
        assert main(base + seeds + ["--out", str(tmp_path / f"{name}.pt")]) == 0
        meta[name] = Crossfusor.load(tmp_path / f"{name}.pt", device="cpu").meta
    assert meta["b"]["split_seed"] == 0 and meta["b"]["seed"] == 1
    assert meta["b"]["n_train_windows"] == meta["a"]["n_train_windows"]
    assert meta["c"]["split_seed"] == 1 and meta["c"]["n_train_windows"] != meta["a"]["n_train_windows"]
    capsys.readouterr()
    out = tmp_path / "r.json"
    assert bench(["--data", str(data), "--models", "cv,b,c", "--checkpoint", f"b={tmp_path / 'b.pt'}",
                  "--checkpoint", f"c={tmp_path / 'c.pt'}", "--seed", "0", "--json", str(out),
                  "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning: c: trained on split 'test' with split seed 1" in err and "warning: b" not in err
    r = json.loads(out.read_text())
    assert "split_warning" in r["models"]["c"] and "split_warning" not in r["models"]["b"]
    assert r["split_seed"] == 0


def test_calibration_uses_the_checkpoints_own_split_seed(tmp_path):
    from crossfusor.calibration import main as calibrate_main

    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "cf.pt"
    assert main(["--data", str(data), "--epochs", "1", "--max-train-windows", "32", "--val-windows", "8",
                 "--val-samples", "2", "--seed", "1", "--split-seed", "0", "--no-calibration",
                 "--out", str(out), "--no-progress"]) == 0
    for extra, expect in (([], 0), (["--split-seed", "2"], 2)):
        assert calibrate_main(["--checkpoint", str(out), "--data", str(data), "--samplers", "ddim1",
                               "--samples", "2", "--seed", "5", *extra]) == 0
        assert Crossfusor.load(out, device="cpu").meta["calibration"]["split_seed"] == expect


def test_pair_data_joins_the_train_part_without_held_out_vehicles(tmp_path, capsys):
    """--pair-data adds each pair as a platoon with a virtual follower, but no
    pair that shares a vehicle with a val or test platoon."""
    from crossfusor import load_platoons, make_windows, split_windows
    from tests.synth import write_pair

    t = np.round(np.arange(100, 110, 0.1), 1)  # 100 frames: 21 windows a run
    for k in range(12):  # one platoon (1, 2, 3) per period, from two pairs
        x_s = 100 + 30 * (t - t[0]) + k
        write_pair(tmp_path / "pairs", f"p{k:02d}", follower=2, leader=1, t=t, x_f=x_s, v_f=30,
                   x_l=x_s + 60, v_l=30)
        write_pair(tmp_path / "pairs", f"p{k:02d}", follower=3, leader=2, t=t, x_f=x_s - 50,
                   v_f=30, x_l=x_s, v_l=30)
    folder = str(tmp_path / "pairs")
    platoons = load_platoons(folder, cache=False, progress=False)
    parts = split_windows(make_windows(platoons), platoons, "test", 0)
    n_train = len(np.unique(parts["train"].platoon))
    assert 0 < n_train < len(platoons)
    out = tmp_path / "r.pt"
    base = ["--data", folder, "--model", "regressor", "--epochs", "1", "--val-windows", "8",
            "--seed", "0", "--no-progress"]
    assert main(base + ["--pair-data", folder, "--out", str(out)]) == 0
    meta = Crossfusor.load(out, device="cpu").meta
    # the train platoons' windows, plus both pairs of every train platoon's period
    assert meta["n_train_windows"] == 21 * n_train + 2 * 21 * n_train
    assert meta["pair_data"] == [folder]
    printed = capsys.readouterr().out
    assert f"'pair files with a vehicle of a held-out platoon': {2 * (len(platoons) - n_train)}" in printed
    assert main(base + ["--pair-data", folder, "--pair-stride", "4", "--out", str(out)]) == 0
    meta = Crossfusor.load(out, device="cpu").meta
    assert meta["n_train_windows"] == 21 * n_train + 2 * 6 * n_train and meta["pair_stride"] == 4
    assert main(base + ["--pair-data", folder, "--split", "paper", "--out", str(out)]) == 2
    assert "--pair-data needs --split test" in capsys.readouterr().err


def test_pair_data_takes_an_ngsim_file_and_drops_its_held_out_frames(tmp_path, capsys):
    """An NGSIM file as --pair-data: every leader-study run joins the train part,
    less the frames in which either vehicle is in a val or test platoon."""
    from crossfusor import load_platoons, make_windows, split_windows
    from tests.synth import platoon_rows, write_release

    rows = [platoon_rows(n_frames=100, first_frame=1 + 150 * k, ids=(3 * k + 1, 3 * k + 2, 3 * k + 3))
            for k in range(12)]
    path = str(write_release(tmp_path / "rows.txt", np.concatenate(rows)))
    platoons = load_platoons(path, cache=False, progress=False)
    parts = split_windows(make_windows(platoons), platoons, "test", 0)
    n_train = len(np.unique(parts["train"].platoon))
    assert len(platoons) == 12 and 0 < n_train < 12
    out = tmp_path / "r.pt"
    assert main(["--data", path, "--pair-data", path, "--model", "regressor", "--epochs", "1",
                 "--val-windows", "8", "--seed", "0", "--no-progress", "--out", str(out)]) == 0
    # each platoon gives 21 windows, and its two leader-study runs 21 more each
    assert Crossfusor.load(out, device="cpu").meta["n_train_windows"] == 3 * 21 * n_train
    held_frames = 2 * 100 * (12 - n_train)
    assert f"'frames with a vehicle of a held-out platoon': {held_frames}" in capsys.readouterr().out
