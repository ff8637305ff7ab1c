"""Perturbations of histories: the noise model, length errors, a missing follower, and
their use in training and in the benchmark."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crossfusor import History, make_windows, save_platoons
from crossfusor.data.augment import RAW_NGSIM_NOISE_M, Augmentation, perturb, perturb_history
from crossfusor.data.platoon import VIRTUAL_GAP
from crossfusor.errors import ConfigError
from tests.test_baselines import cv_platoons


def _history(n=12):
    return make_windows(cv_platoons(n=n, frames=120)).history()


def test_the_noise_has_the_raw_rows_speed_and_acceleration_levels():
    h = _history()
    p, shift = perturb_history(h, Augmentation(noise_m=RAW_NGSIM_NOISE_M), seed=0)
    np.testing.assert_allclose(p.x[:, 1, -1], h.x[:, 1, -1], atol=1e-12)  # the future's origin is kept ...
    assert np.abs(shift).max() > 0.05  # ... by shifting every position alike
    dx, dv = p.x - shift[:, None, None] - h.x, p.v - h.v
    assert dx.std() == pytest.approx(RAW_NGSIM_NOISE_M, rel=0.1)
    # speeds move by the noise's causal 4-frame difference where both frames are seen
    np.testing.assert_allclose(dv[..., 4:], (dx[..., 4:] - dx[..., :-4]) / 0.4, atol=1e-9)
    ma = np.apply_along_axis(lambda a: np.convolve(a, np.ones(11) / 11, mode="valid"), -1, dv)
    assert (dv[..., 5:-5] - ma).std() == pytest.approx(0.27, rel=0.2)  # the raw US-101 level
    assert (np.diff(dx, 2, axis=-1) / 0.01).std() == pytest.approx(2.4, rel=0.25)
    # spacings move by the difference of the two vehicles' noise
    np.testing.assert_allclose(p.gap[:, 0] - h.gap[:, 0], dx[:, 0] - dx[:, 1], atol=1e-9)
    np.testing.assert_allclose(p.gap[:, 1] - h.gap[:, 1], dx[:, 1] - dx[:, 2], atol=1e-9)


def test_length_errors_shift_each_windows_spacings_by_a_constant():
    h = _history()
    p, shift = perturb_history(h, Augmentation(length_m=0.5), seed=1)
    np.testing.assert_array_equal(shift, 0)
    np.testing.assert_array_equal(p.x, h.x)
    np.testing.assert_array_equal(p.v, h.v)
    shift = p.gap - h.gap
    np.testing.assert_allclose(shift, shift[..., :1].repeat(shift.shape[-1], -1), atol=1e-9)
    assert 0.3 < shift[..., 0].std() < 0.7


def test_an_assumed_length_recomputes_every_spacing_from_the_positions():
    h = _history()
    h.gap[0, 1] = VIRTUAL_GAP  # one window with a virtual follower
    p, shift = perturb_history(h, Augmentation.parse("assume-length:4.572"), seed=0)
    np.testing.assert_array_equal(shift, 0)
    np.testing.assert_array_equal(p.x[:, :2], h.x[:, :2])
    np.testing.assert_array_equal(p.v, h.v)
    np.testing.assert_allclose(p.gap[:, 0], h.x[:, 0] - h.x[:, 1] - 4.572, atol=1e-5)
    np.testing.assert_allclose(p.gap[1:, 1], h.x[1:, 1] - h.x[1:, 2] - 4.572, atol=1e-5)
    np.testing.assert_array_equal(p.gap[0, 1], VIRTUAL_GAP)  # the virtual follower keeps its spacing,
    np.testing.assert_allclose(p.x[0, 2], h.x[0, 1] - 4.572 - VIRTUAL_GAP, atol=1e-5)  # behind a 4.572 m study
    assert not np.allclose(p.gap, h.gap)  # the recorded lengths were not 4.572 m
    # with noise too, the spacings follow the noisy positions
    q, _ = perturb_history(h, Augmentation.parse("noise:0.12+assume-length:4.572"), seed=0)
    np.testing.assert_allclose(q.gap[:, 0], q.x[:, 0] - q.x[:, 1] - 4.572, atol=1e-5)


def test_a_dropped_follower_is_the_readers_virtual_follower():
    h = _history()
    p, _ = perturb_history(h, Augmentation(drop_follower=1.0), seed=0)
    np.testing.assert_array_equal(p.x[:, :2], h.x[:, :2])
    np.testing.assert_allclose(p.gap[:, 1], VIRTUAL_GAP)
    np.testing.assert_allclose(p.v[:, 2], h.v[:, 1])
    study_length = h.x[:, 1, -1] - h.x[:, 2, -1] - h.gap[:, 1, -1]
    np.testing.assert_allclose(p.x[:, 1] - p.x[:, 2] - p.gap[:, 1], study_length[:, None].repeat(30, 1),
                               atol=1e-9)
    assert not np.allclose(p.x[:, 2], h.x[:, 2])


def _tracked(x, v, alpha):
    """The alpha-beta tracker of `crossfusor.data.augment`, written out frame by frame."""
    beta = alpha**2 / (2 - alpha)
    xs, vs = np.empty_like(x), np.empty_like(v)
    level, step = x[..., 0], v[..., 0] * 0.1
    xs[..., 0], vs[..., 0] = level, v[..., 0]
    for t in range(1, x.shape[-1]):
        guess = level + step
        level, step = guess + alpha * (x[..., t] - guess), step + beta * (x[..., t] - guess)
        xs[..., t], vs[..., t] = level, step / 0.1
    return xs, vs


def test_smoothing_is_a_tracker_that_keeps_the_futures_origin():
    h, _ = perturb_history(_history(), Augmentation(noise_m=RAW_NGSIM_NOISE_M), seed=0)  # a rough one
    p, shift = perturb_history(h, Augmentation(smooth=1.0, smooth_alpha=0.1), seed=1)
    np.testing.assert_allclose(p.x[:, 1, -1], h.x[:, 1, -1], atol=1e-9)  # the future's origin
    alphas = []
    for i in range(len(h)):  # each window is the tracker at some alpha in [0.1, 0.5], shifted
        miss = h.x[i, 1, 1] - h.x[i, 1, 0] - h.v[i, 1, 0] * 0.1  # the tracker's first step ...
        beta = (p.v[i, 1, 1] - h.v[i, 1, 0]) * 0.1 / miss  # ... gives its gains
        a = (-beta + np.sqrt(beta**2 + 8 * beta)) / 2
        xs, vs = _tracked(h.x[i], h.v[i], a)
        np.testing.assert_allclose(p.v[i], vs, atol=1e-6)
        np.testing.assert_allclose(p.x[i], xs - (xs[1, -1] - h.x[i, 1, -1]), atol=1e-6)
        assert shift[i] == pytest.approx(h.x[i, 1, -1] - xs[1, -1], abs=1e-6)
        alphas.append(a)
    assert min(alphas) < 0.2 and max(alphas) > 0.4
    # the spacings follow the positions: the vehicles' lengths are as they were
    np.testing.assert_allclose(p.x[:, 0] - p.x[:, 1] - p.gap[:, 0], h.x[:, 0] - h.x[:, 1] - h.gap[:, 0], atol=1e-9)
    np.testing.assert_allclose(p.x[:, 1] - p.x[:, 2] - p.gap[:, 1], h.x[:, 1] - h.x[:, 2] - h.gap[:, 1], atol=1e-9)
    rough = lambda a: (np.diff(a.x[:, 1, 10:], 2, axis=-1) / 0.01).std()  # noqa: E731
    assert rough(h) == pytest.approx(2.4, rel=0.25)
    assert rough(p) < 0.65 * rough(h)
    for alpha, level in ((0.1, 0.44), (0.5, 2.2)):  # the docstring's figures, at the two ends
        tracked = History(_tracked(h.x, h.v, alpha)[0], h.v, h.gap)
        assert rough(tracked) == pytest.approx(level, rel=0.15)
    # a constant speed passes unchanged
    clean = _history()
    np.testing.assert_allclose(perturb_history(clean, Augmentation(smooth=1.0), seed=0)[0].x, clean.x, atol=1e-4)
    some, _ = perturb_history(h, Augmentation(smooth=0.5), seed=2)
    kept = np.all(some.x == h.x, axis=(1, 2))
    assert 0 < kept.mean() < 1


def test_perturbed_windows_keep_their_futures_in_the_frame_the_model_sees():
    from crossfusor.data.augment import perturb_windows

    w = make_windows(cv_platoons(n=6, frames=120))
    for aug in (Augmentation(noise_m=RAW_NGSIM_NOISE_M), Augmentation(smooth=1.0, smooth_alpha=0.1),
                Augmentation(noise_m=0.3, length_m=0.5, drop_follower=0.5)):
        p = perturb_windows(w, aug, seed=0)
        np.testing.assert_allclose(p.x[:, 1, 29], w.x[:, 1, 29], atol=1e-5)  # no tell: the origin is kept
        h, shift = perturb_history(w.history(), aug, seed=0)
        np.testing.assert_allclose(p.x[:, :, :30], h.x, atol=1e-5)
        # every future position moves with the history's frame; future speeds and spacings do not
        np.testing.assert_allclose(p.x[:, :, 30:] - w.x[:, :, 30:], shift[:, None, None].repeat(3, 1).repeat(50, 2),
                                   atol=1e-4)  # float32 windows
        np.testing.assert_array_equal(p.v[:, :, 30:], w.v[:, :, 30:])
        np.testing.assert_array_equal(p.gap[:, :, 30:], w.gap[:, :, 30:])
    assert np.abs(perturb_history(w.history(), Augmentation(noise_m=0.3), seed=0)[1]).max() > 0.1


def test_a_speed_offset_moves_the_whole_platoon_and_its_future_by_frame():
    from crossfusor.data.augment import perturb_scored, perturb_windows

    w = make_windows(cv_platoons(n=6, frames=120))
    aug = Augmentation(speed_offset=8.0, speed_share=0.5)
    p = perturb_windows(w, aug, seed=0)
    c = p.v[:, 1, -1] - w.v[:, 1, -1]  # each window's offset, read off its last study speed
    assert 0 < np.mean(c != 0) < 1 and np.abs(c).max() <= 8.0 + 1e-4  # a share of the windows
    t = (np.arange(80) - 29) * 0.1  # s from the last observed frame, the future's too
    np.testing.assert_allclose(p.v - w.v, np.broadcast_to(c[:, None, None], w.v.shape), atol=1e-4)
    np.testing.assert_allclose(p.x - w.x, np.broadcast_to(c[:, None, None] * t, w.x.shape), atol=1e-4)  # origin kept
    np.testing.assert_array_equal(p.gap, w.gap)  # spacings and relative speeds as recorded
    assert p.v[:, :, :30].min() >= -1e-5  # raised where it would have made an observed speed negative
    assert (c < -1).any() and (c > 1).any()
    seen, future = perturb_scored(w.history(), w.future, aug, seed=0)
    np.testing.assert_allclose(future, p.x[:, 1, 30:], atol=1e-4)
    np.testing.assert_allclose(seen.x, p.x[:, :, :30], atol=1e-4)
    with pytest.raises(ConfigError, match="moves the future by frame"):
        perturb_history(w.history(), aug, seed=0)
    for bad in ({"speed_offset": -1.0}, {"speed_share": 1.5}, {"speed_offset": float("nan")}):
        with pytest.raises(ConfigError):
            Augmentation(**bad)
    assert not Augmentation(speed_offset=5.0).active and Augmentation(speed_offset=5.0, speed_share=0.1).active


def test_a_speed_offset_with_noise_keeps_the_future_in_the_frame_the_model_sees():
    """The recipe as trained: noise (a shift of the origin) and a speed offset together."""
    from crossfusor.data.augment import perturb_scored, perturb_windows

    w = make_windows(cv_platoons(n=6, frames=120))
    w.v[:3, :, :30] = np.linspace(0.3, 0.05, 30)  # three slow windows: an offset below -0.05 m/s is raised
    aug = Augmentation(noise_m=0.3, speed_offset=10.0, speed_share=1.0)
    h = w.history()
    p = perturb(*(torch.as_tensor(a, dtype=torch.float64) for a in (h.x, h.v, h.gap)), aug,
                torch.Generator().manual_seed(0))
    c, shift = p.speed_offset.numpy(), p.shift.numpy()
    assert np.abs(shift).max() > 0.05 and (c[:3] >= -h.v[:3].min(axis=(1, 2)) - 1e-12).all()
    assert np.isclose(c[:3], -h.v[:3].min(axis=(1, 2))).any()  # a draw was raised to the floor
    expect = w.future + shift[:, None] + c[:, None] * np.arange(1, 51) * 0.1
    np.testing.assert_allclose(p.seen_future(torch.as_tensor(w.future, dtype=torch.float64)).numpy(), expect,
                               atol=1e-9)
    seen, future = perturb_scored(h, w.future, aug, seed=0)
    np.testing.assert_allclose(future, expect, atol=1e-9)
    np.testing.assert_allclose(seen.x[:, 1, -1], h.x[:, 1, -1], atol=1e-9)  # the origin kept
    windows = perturb_windows(w, aug, seed=0)
    np.testing.assert_allclose(windows.x[:, 1, 30:], expect, atol=1e-3)  # float32 windows


def test_share_and_seed():
    h = _history()
    untouched, shift = perturb_history(h, Augmentation(noise_m=0.5, length_m=0.5, share=0.0), seed=0)
    np.testing.assert_array_equal(untouched.gap, h.gap)
    np.testing.assert_array_equal(shift, 0)
    a, b = (perturb_history(h, Augmentation(noise_m=0.1, share=0.5), seed=3)[0] for _ in range(2))
    np.testing.assert_array_equal(a.x, b.x)
    moved = np.abs(a.x - h.x).max(axis=(1, 2)) > 0
    assert 0 < moved.mean() < 1
    assert not np.array_equal(perturb_history(h, Augmentation(noise_m=0.1), seed=4)[0].x, a.x)


def test_a_noise_range_draws_each_windows_level_log_uniformly():
    """noise:A-B gives each window its own level, from A to B, as raw rows mix clean and rough
    stretches; a single level stays the draw it was."""
    h = _history(200)
    aug = Augmentation.parse("noise:0.02-0.2")
    assert aug == Augmentation(noise_m=0.2, noise_min_m=0.02)
    p, shift = perturb_history(h, aug, seed=0)
    level = (p.x - shift[:, None, None] - h.x).std(axis=(1, 2))  # per window
    assert level.min() > 0.005 and level.max() < 0.4  # per-window estimates of a smoothed noise
    assert np.median(level) == pytest.approx(np.sqrt(0.02 * 0.2), rel=0.3)  # the log-uniform median
    assert np.mean(level < 0.04) == pytest.approx(np.log(2) / np.log(10), abs=0.12)
    fixed, _ = perturb_history(h, Augmentation(noise_m=0.12), seed=0)  # a range of one level: the same draws
    np.testing.assert_allclose(fixed.x, perturb_history(h, Augmentation.parse("noise:0.12-0.12"), seed=0)[0].x,
                               rtol=1e-6, atol=1e-6)
    assert Augmentation.parse("noise:1e-3") == Augmentation(noise_m=0.001)  # an exponent is no range
    for bad in ("noise:0.2-0.02", "noise:0-0.1", "noise:a-b"):
        with pytest.raises(ConfigError, match="perturbation"):
            Augmentation.parse(bad)
    with pytest.raises(ConfigError, match=r"noise_min_m must be at most the top noise level \(0.1 m\)"):
        Augmentation(noise_m=0.1, noise_min_m=0.2)


def test_specs_and_bad_values():
    assert Augmentation.parse("noise:0.12+length:0.5") == Augmentation(noise_m=0.12, length_m=0.5)
    assert Augmentation.parse("no-follower") == Augmentation(drop_follower=1.0)
    assert Augmentation.parse("noise:0.1+smooth:0.2") == Augmentation(noise_m=0.1, smooth=1.0, smooth_alpha=0.2)
    assert Augmentation.parse("assume-length:4.5").active
    for bad in ("noise", "noise:x", "blur:3", "", "smooth", "smooth:x", "assume-length", "assume-length:0",
                "noise:-1", "length:nan"):
        with pytest.raises(ConfigError, match="perturbation"):
            Augmentation.parse(bad)
    with pytest.raises(ConfigError, match="share must be"):
        Augmentation(share=1.5)
    with pytest.raises(ConfigError, match="noise_m must be"):
        Augmentation(noise_m=-0.1)
    for alpha in (0, 0.6, "0.2"):
        with pytest.raises(ConfigError, match="smooth_alpha must be"):
            Augmentation(smooth=0.5, smooth_alpha=alpha)
    assert Augmentation(smooth=0.2).active
    assert not Augmentation().active and Augmentation(drop_follower=0.1).active
    assert Augmentation.from_dict(Augmentation(noise_m=0.1).to_dict()) == Augmentation(noise_m=0.1)


def test_perturb_runs_on_float32_batches_in_place_of_the_inputs():
    h = _history(3)
    x, v, gap = (torch.as_tensor(a, dtype=torch.float32) for a in (h.x, h.v, h.gap))
    keep = x.clone()
    out = perturb(x, v, gap, Augmentation(noise_m=0.1, length_m=0.2, drop_follower=0.5),
                  torch.Generator().manual_seed(0))
    assert all(t.dtype == torch.float32 and t.shape == s.shape for t, s in zip(out, (x, v, gap)))
    assert out.shift.shape == (len(x),) and out.shift.dtype == torch.float32
    torch.testing.assert_close(x, keep)  # the batch itself is not changed


def test_training_with_augmentation_records_it_and_the_command_takes_its_flags(tmp_path):
    from crossfusor.diffusion.model import Crossfusor
    from train_predictor import main

    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    out = tmp_path / "cf.pt"
    assert main(["--data", str(data), "--epochs", "1", "--max-train-windows", "64", "--val-windows", "8",
                 "--val-samples", "1", "--no-calibration", "--augment-noise", "0.12",
                 "--augment-length", "0.3", "--augment-drop-follower", "0.1", "--val-perturb", "noise:0.12",
                 "--seed", "0", "--no-progress", "--out", str(out)]) == 0
    meta = Crossfusor.load(out, device="cpu").meta
    assert Augmentation.from_dict(meta["augment"]) == Augmentation(
        noise_m=0.12, length_m=0.3, drop_follower=0.1, share=0.5)
    assert Augmentation.from_dict(meta["val_perturb"]) == Augmentation(noise_m=0.12)
    plain = tmp_path / "plain.pt"  # the same run, chosen on val as recorded alone, scores otherwise
    assert main(["--data", str(data), "--epochs", "1", "--max-train-windows", "64", "--val-windows", "8",
                 "--val-samples", "1", "--no-calibration", "--augment-noise", "0.12", "--augment-length", "0.3",
                 "--augment-drop-follower", "0.1", "--seed", "0", "--no-progress", "--out", str(plain)]) == 0
    chosen = Crossfusor.load(plain, device="cpu").meta
    assert chosen["val_perturb"] is None and chosen["val_rmse_5s_m"] != meta["val_rmse_5s_m"]
    for bad in (["--augment-share", "2"], ["--augment-noise", "-1"], ["--val-perturb", "blur:1"],
                ["--augment-noise-min", "0.5"], ["--augment-speed-offset", "-2"], ["--augment-speed-share", "0.3"],
                ["--augment-speed-offset", "5", "--augment-speed-share", "1.5"]):
        assert main(["--data", str(data), *bad, "--out", str(tmp_path / "x.pt")]) == 2
        assert not (tmp_path / "x.pt").exists()
    shifted = tmp_path / "shifted.pt"
    assert main(["--data", str(data), "--epochs", "1", "--max-train-windows", "64", "--val-windows", "8",
                 "--val-samples", "1", "--no-calibration", "--augment-speed-offset", "5", "--seed", "0",
                 "--no-progress", "--out", str(shifted)]) == 0
    assert Augmentation.from_dict(Crossfusor.load(shifted, device="cpu").meta["augment"]) == Augmentation(
        speed_offset=5.0, speed_share=0.5, share=0.5)


def test_training_from_scratch_on_perturbed_windows_standardises_by_their_spread():
    from crossfusor.diffusion.model import Crossfusor
    from crossfusor.training import TrainConfig
    from tests.test_model import tiny

    w = make_windows(cv_platoons(n=8, frames=120))
    cfg = TrainConfig(epochs=1, batch_size=64, val_windows=8, val_samples=1)
    spread = {}
    for aug in (None, Augmentation(noise_m=RAW_NGSIM_NOISE_M)):
        m = Crossfusor(tiny(), device="cpu").fit(w, w, cfg, progress=False, verbose=False, augment=aug)
        spread[aug is None] = np.array(m.stats["resid_std"])
    # exact constant speeds: clean residuals are 0 (the 1 mm floor); the perturbed ones carry the
    # speed noise times t and the origin's shift
    assert spread[True][0] == pytest.approx(1e-3, abs=1e-6)
    assert spread[False][0] > 0.03 and np.all(spread[False] > spread[True])


def test_a_noisy_future_carries_the_historys_noise_on_and_leaves_the_history_as_it_was():
    from crossfusor.data.augment import SPEED_LAG, _perturb_once, perturb_scored, perturb_windows

    w = make_windows(cv_platoons(n=40, frames=120))
    h = w.history()
    for spec in ("noise:0.1", "noise:0.04-0.16"):
        plain, noisy = (Augmentation.parse(s) for s in (spec, spec + "+noisy-future"))
        a, b = perturb_windows(w, plain, seed=2), perturb_windows(w, noisy, seed=2)
        # the same history draws, so a model's forecasts are the same: only the future moves
        for old, new in ((a.x, b.x), (a.v, b.v), (a.gap, b.gap)):
            np.testing.assert_array_equal(old[:, :, :30], new[:, :, :30])
        n = b.x[:, :, 30:] - a.x[:, :, 30:]
        assert 0.05 < n.std() < 0.2
        np.testing.assert_allclose(b.gap[:, 0, 30:] - a.gap[:, 0, 30:], n[:, 0] - n[:, 1], atol=1e-4)
        np.testing.assert_allclose((b.v - a.v)[:, :, 34:], (n[..., 4:] - n[..., :-4]) / 0.4, atol=1e-3)
        # the first four future speeds reach back into the history's own noise
        _, p = _perturb_once(h, noisy, seed=2)
        fn = p.future_noise.numpy()
        np.testing.assert_allclose((b.v - a.v)[:, :, 30:34], (fn[..., 4:8] - fn[..., 0:4]) / 0.4, atol=1e-3)
        seen, future = perturb_scored(h, w.future, noisy, seed=2)
        np.testing.assert_allclose(future, b.x[:, 1, 30:], atol=1e-3)
        np.testing.assert_array_equal(seen.x, perturb_scored(h, w.future, plain, seed=2)[0].x)
    # one process through the last observed frame: the future's noise starts SPEED_LAG frames
    # before its first frame, on the history's own noise there
    aug = Augmentation(noise_m=0.1, noisy_future=True)
    x, v, gap = (torch.as_tensor(a, dtype=torch.float64) for a in (h.x, h.v, h.gap))
    p = perturb(x, v, gap, aug, torch.Generator().manual_seed(0))
    seen_noise = p.x - x - p.shift[:, None, None]
    np.testing.assert_allclose(p.future_noise[..., :SPEED_LAG].numpy(), seen_noise[..., -SPEED_LAG:].numpy(),
                               atol=1e-12)
    lag1 = np.corrcoef(p.future_noise[..., SPEED_LAG - 1].ravel(), p.future_noise[..., SPEED_LAG].ravel())[0, 1]
    assert lag1 > 0.8  # the 2-frame kernel: exp(-1/16) = 0.94 between neighbouring frames


def test_a_noisy_future_is_refused_where_it_cannot_apply():
    with pytest.raises(ConfigError, match="give its level too"):
        Augmentation.parse("noisy-future")
    with pytest.raises(ConfigError, match="tracker"):
        Augmentation.parse("noise:0.1+smooth:0.2+noisy-future")
    with pytest.raises(ConfigError, match="moves the future by frame"):
        perturb_history(_history(), Augmentation.parse("noise:0.1+noisy-future"), seed=0)
    with pytest.raises(ConfigError, match="true or false"):
        Augmentation(noise_m=0.1, noisy_future=1)
    assert not Augmentation.parse("noise:0.1").noisy_future


def test_training_refuses_a_noisy_future():
    from crossfusor.diffusion.model import Crossfusor
    from crossfusor.training import TrainConfig
    from tests.test_model import tiny

    w = make_windows(cv_platoons(n=4, frames=120))
    with pytest.raises(ConfigError, match="not a training input"):
        Crossfusor(tiny(), device="cpu").fit(w, w, TrainConfig(epochs=1), progress=False, verbose=False,
                                             augment=Augmentation(noise_m=0.1, noisy_future=True))
