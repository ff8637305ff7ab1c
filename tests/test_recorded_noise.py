"""A raw recording's own position noise: the residuals, the bank's draws, and their use as a
perturbation in evaluation and in training."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crossfusor import make_windows, save_platoons
from crossfusor.data.augment import (SPEED_LAG, WINDOW_NOISE_FRAMES, Augmentation, _perturb_once, perturb,
                                     perturb_windows)
from crossfusor.data.recorded_noise import RESIDUAL_FRAMES, NoiseBank, load_bank, parse_spec, residuals
from crossfusor.data.windows import HIST
from crossfusor.errors import ConfigError, DataError
from tests.conftest import US101, needs_ngsim
from tests.synth import FT, platoon_rows, write_release
from tests.test_baselines import cv_platoons

LENGTH = WINDOW_NOISE_FRAMES


def noisy_release(path, frames=160, level_ft=0.2, seed=0):
    """A release file of one platoon at constant speed with white noise on Local_Y, and that
    noise per row [ft]."""
    rows = platoon_rows(n_frames=frames)
    noise = level_ft * np.random.default_rng(seed).standard_normal(len(rows))
    rows[:, 5] += noise
    return write_release(path, rows), noise


def test_the_residuals_are_the_noise_and_not_the_motion(tmp_path):
    from crossfusor.data.ngsim import read_release_file

    clean = read_release_file(write_release(tmp_path / "clean.txt", platoon_rows(n_frames=120)))
    assert np.abs(residuals(clean).residual).max() < 1e-3  # a straight line leaves rounding only
    path, _ = noisy_release(tmp_path / "raw.txt")
    bank = residuals(read_release_file(path))
    # white noise less its 21-frame quadratic fit: most of it stays (1 - 3/21 of the variance, about)
    assert bank.residual.std() == pytest.approx(0.2 * FT * np.sqrt(1 - 3 / RESIDUAL_FRAMES), rel=0.1)
    # three vehicles, one run each, the fit's half-window cut from both ends
    assert list(bank.run_lengths) == [160 - 2 * (RESIDUAL_FRAMES // 2)] * 3
    assert list(bank.run_starts) == [0, 140, 280]


def test_a_run_breaks_at_a_missing_frame_and_short_runs_are_left_out(tmp_path):
    from crossfusor.data.ngsim import read_release_file

    rows = platoon_rows(n_frames=120)
    rows = rows[~np.isin(rows[:, 1], np.arange(40, 45)) | (rows[:, 0] != 2)]  # vehicle 2 misses 5 frames
    rows = rows[~((rows[:, 0] == 3) & (rows[:, 1] > 20))]  # vehicle 3 has 20 frames: too few for the fit
    bank = residuals(read_release_file(write_release(tmp_path / "gap.txt", rows)))
    half = RESIDUAL_FRAMES // 2
    assert sorted(bank.run_lengths) == [39 - 2 * half, 76 - 2 * half, 120 - 2 * half]


def test_every_draw_is_one_stretch_of_one_run():
    bank = NoiseBank(residual=np.arange(300.0), run_starts=np.array([0, 100, 190]),
                     run_lengths=np.array([100, 90, 110]), source="test")
    starts = bank.starts(LENGTH)
    assert len(starts) == (100 - LENGTH + 1) + (90 - LENGTH + 1) + (110 - LENGTH + 1)
    d = bank.draw((64, 3), LENGTH, torch.Generator().manual_seed(0), torch.device("cpu"), torch.float64).numpy()
    assert d.shape == (64, 3, LENGTH)
    np.testing.assert_array_equal(np.diff(d, axis=-1), 1.0)  # consecutive frames ...
    first, last = d[..., 0], d[..., -1]
    run = np.searchsorted([100, 190], first, side="right")
    assert np.array_equal(run, np.searchsorted([100, 190], last, side="right"))  # ... of one run
    again = bank.draw((64, 3), LENGTH, torch.Generator().manual_seed(0), torch.device("cpu"), torch.float64)
    np.testing.assert_array_equal(d, again.numpy())  # seeded
    with pytest.raises(DataError, match="no vehicle has 120 consecutive frames"):
        bank.starts(120)


def test_the_stats_weigh_each_frame_by_the_draws_that_read_it():
    e = np.random.default_rng(0).standard_normal(100)
    bank = NoiseBank(residual=e, run_starts=np.array([0]), run_lengths=np.array([100]), source="test")
    assert bank.stats()["std_m"] == pytest.approx(e.std())
    j = np.arange(100)
    w = np.minimum.reduce([j + 1, np.full(100, 100 - LENGTH + 1), 100 - j, np.full(100, LENGTH)]).astype(float)
    mean = np.sum(w * e) / w.sum()
    assert bank.stats(LENGTH)["std_m"] == pytest.approx(np.sqrt(np.sum(w * (e - mean) ** 2) / w.sum()))
    assert bank.stats(LENGTH)["frames"] == 100
    with pytest.raises(DataError, match="consecutive frames"):
        bank.stats(101)


def test_recorded_noise_perturbs_as_the_synthetic_noise_does(tmp_path):
    path, _ = noisy_release(tmp_path / "raw.txt")
    w = make_windows(cv_platoons(n=20, frames=120))
    h = w.history()
    aug = Augmentation.parse(f"recorded-noise:{path}")
    assert aug.active and aug == Augmentation(recorded_noise=str(path))
    seen, p = _perturb_once(h, aug, seed=3)
    np.testing.assert_allclose(seen.x[:, 1, -1], h.x[:, 1, -1], atol=1e-12)  # the future's origin is kept
    dx = seen.x - p.shift.numpy()[:, None, None] - h.x
    assert dx.std() == pytest.approx(load_bank(str(path)).residual.std(), rel=0.3)
    np.testing.assert_allclose((seen.v - h.v)[..., 4:], (dx[..., 4:] - dx[..., :-4]) / 0.4, atol=1e-9)
    np.testing.assert_allclose(seen.gap[:, 0] - h.gap[:, 0], dx[:, 0] - dx[:, 1], atol=1e-9)
    # with the future: the same history draws, and the stretch goes on through the future
    noisy = Augmentation.parse(f"recorded-noise:{path}+noisy-future")
    a, b = perturb_windows(w, aug, seed=2), perturb_windows(w, noisy, seed=2)
    for old, new in ((a.x, b.x), (a.v, b.v), (a.gap, b.gap)):
        np.testing.assert_array_equal(old[:, :, :HIST], new[:, :, :HIST])
    assert (b.x[:, :, HIST:] - a.x[:, :, HIST:]).std() > 0.01
    x, v, gap = (torch.as_tensor(t, dtype=torch.float64) for t in (h.x, h.v, h.gap))
    q = perturb(x, v, gap, noisy, torch.Generator().manual_seed(0))
    own = q.x - x - q.shift[:, None, None]
    np.testing.assert_allclose(q.future_noise[..., :SPEED_LAG].numpy(), own[..., -SPEED_LAG:].numpy(), atol=1e-12)
    none = perturb(x, v, gap, Augmentation(recorded_noise=str(path), share=0.0), torch.Generator().manual_seed(0))
    torch.testing.assert_close(none.x, x)


def test_recorded_noise_specs_and_bad_input(tmp_path):
    path, _ = noisy_release(tmp_path / "raw.txt")
    assert parse_spec(f"{path}@train") == (path, "train") and parse_spec(str(path)) == (path, "all")
    assert Augmentation.from_dict(Augmentation(recorded_noise="f@val").to_dict()) == Augmentation(recorded_noise="f@val")
    with pytest.raises(ConfigError, match="part 'trian' is not one of"):
        load_bank(f"{path}@trian")
    with pytest.raises(ConfigError, match="not both"):
        Augmentation.parse(f"noise:0.1+recorded-noise:{path}")
    with pytest.raises(ConfigError, match="perturbation 'recorded-noise'"):
        Augmentation.parse("recorded-noise")
    with pytest.raises(DataError, match="no such file"):
        load_bank(str(tmp_path / "absent.txt"))
    platoons = save_platoons(cv_platoons(n=2), tmp_path / "p.npz")
    with pytest.raises(DataError, match="needs raw NGSIM rows"):
        load_bank(str(platoons))
    short = write_release(tmp_path / "short.txt", platoon_rows(n_frames=20))
    with pytest.raises(DataError, match="consecutive frames"):
        load_bank(str(short))


def test_training_names_a_bad_recorded_noise_file_for_its_val_view(tmp_path):
    from train_predictor import main

    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    for bad in (f"recorded-noise:{tmp_path / 'absent.txt'}", f"recorded-noise:{data}"):
        assert main(["--data", str(data), "--val-perturb", bad, "--out", str(tmp_path / "x.pt")]) == 2
        assert not (tmp_path / "x.pt").exists()


@needs_ngsim
def test_the_raw_us101_rows_noise_is_heavy_tailed_and_the_blocks_keep_apart():
    whole = load_bank(str(US101))
    s = whole.stats()
    assert 0.04 < s["std_m"] < 0.08  # a typical raw window, 0.06-0.08 m of synthetic noise
    assert 2.0 < s["second_difference_std"] < 2.6  # the raw rows' own 2.27 m/s^2
    assert s["kurtosis"] > 20  # Gaussian noise has 3
    train, later = load_bank(f"{US101}@train"), load_bank(f"{US101}@held-out")
    assert train.residual.size + later.residual.size <= whole.residual.size  # runs cut at the bound
    assert train.residual.size > 0.5 * whole.residual.size and later.residual.size > 0.3 * whole.residual.size
    from crossfusor import load_platoons
    from crossfusor.data.windows import time_blocks

    (f1, f2), = time_blocks(load_platoons(US101, progress=False)).bounds.values()
    val = load_bank(f"{US101}@val")  # no run is longer than the block, less the fit's two half-windows
    assert 0 < val.run_lengths.max() <= f2 - f1 - 2 * (RESIDUAL_FRAMES // 2)


def test_the_benchmark_scores_histories_with_recorded_noise_and_names_a_bad_file(tmp_path, capsys):
    import json

    from crossfusor.evaluation.benchmark import main

    path, _ = noisy_release(tmp_path / "raw.txt")
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    runs = {}
    for spec in ("none", f"recorded-noise:{path}", f"recorded-noise:{path}+noisy-future"):
        out = tmp_path / f"{len(runs)}.json"
        assert main(["--data", str(data), "--models", "cv", "--perturb", spec, "--seed", "0",
                     "--json", str(out), "--no-progress"]) == 0
        runs[spec] = np.array(json.loads(out.read_text())["models"]["cv"]["rmse"])
    assert np.allclose(runs["none"], 0, atol=1e-2)  # exact CV data ...
    assert np.all(runs[f"recorded-noise:{path}"] > 0.05)  # ... read through noisy last speeds
    assert runs[f"recorded-noise:{path}+noisy-future"][0] > runs[f"recorded-noise:{path}"][0]
    out = tmp_path / "bad.json"
    assert main(["--data", str(data), "--models", "cv", "--perturb", f"recorded-noise:{tmp_path}/absent.txt",
                 "--json", str(out), "--no-progress"]) == 2
    assert "--perturb: " in capsys.readouterr().err and not out.exists()


def test_the_command_prints_each_banks_noise_and_names_a_bad_part(tmp_path, capsys):
    from crossfusor.data.recorded_noise import main

    path, _ = noisy_release(tmp_path / "raw.txt")
    assert main([str(path)]) == 0
    out = capsys.readouterr().out
    assert "every run: 420 frames" in out and "as draws of a window's 84 frames read it: 420 frames" in out
    assert main([str(path), f"{path}@soon"]) == 2
    assert "part 'soon' is not one of" in capsys.readouterr().err


def test_calibration_names_a_bad_recorded_noise_file_before_loading_anything(tmp_path, capsys):
    from crossfusor.diffusion.calibration import main

    ckpt = tmp_path / "absent.pt"  # not read: the flag is checked first
    assert main(["--checkpoint", str(ckpt), "--data", str(tmp_path),
                 "--also-perturbed", f"recorded-noise:{tmp_path / 'absent.txt'}"]) == 2
    err = capsys.readouterr().err
    assert "--also-perturbed: " in err and "absent.txt: no such file" in err
