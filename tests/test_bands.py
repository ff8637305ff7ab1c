"""The band with a floor, per roughness bin: its fit, its use in Crossfusor, its command."""

from __future__ import annotations

import numpy as np
import pytest

from crossfusor import History, save_platoons
from crossfusor.diffusion.bands import SpreadBand, fit_band, roughness
from crossfusor.diffusion.calibration import fit_spread_scale
from crossfusor.errors import ConfigError
from tests.test_model import _fitted


def coverage(samples, truth):
    """[50] share of windows whose truth is inside the samples' central 90% band."""
    lo, hi = np.quantile(samples, [0.05, 0.95], axis=1)
    return ((truth >= lo) & (truth <= hi)).mean(axis=0)


def _two_kinds(n, rng):
    """Wide samples whose truth is 1.6x as spread (kind 0), their spread varying from window to
    window, and narrow samples (0.05 m) whose truth misses by 0.5 m (kind 1): the second kind's
    spread foretells nothing of its error."""
    kind = np.repeat([0, 1], n)
    spread = np.where(kind == 0, np.exp(rng.normal(0, 0.7, 2 * n)), 0.05)[:, None]
    samples = spread[:, None] * rng.normal(size=(2 * n, 20, 50))
    truth = np.where(kind[:, None] == 0, 1.6, 0.0) * spread * rng.normal(size=(2 * n, 50))
    truth = truth + np.where(kind[:, None] == 1, 0.5, 0.0) * rng.normal(size=(2 * n, 50))
    return samples, truth, kind


def test_a_floor_covers_both_kinds_where_one_factor_cannot():
    rng = np.random.default_rng(0)
    samples, truth, kind = _two_kinds(1500, rng)
    rough = np.full(len(kind), 2.0)
    band = fit_band(samples, truth, rough, kind, ["wide", "narrow"])
    assert band.groups == (("wide", "narrow"),)
    assert np.all(np.asarray(band.floor_m) > 0.2)  # the narrow kind's error, as a floor
    fresh, truth2, kind2 = _two_kinds(1500, rng)
    for name, calibrated in (("band", band.apply(fresh, _rough_history(np.full(len(kind2), 2.0)))),
                             ("factor", fresh.mean(1, keepdims=True) + fit_spread_scale(samples, truth)
                              * (fresh - fresh.mean(1, keepdims=True)))):
        cover = [coverage(calibrated[kind2 == k], truth2[kind2 == k]) for k in (0, 1)]
        if name == "band":
            assert all(np.all((c > 0.86) & (c < 0.94)) for c in cover), cover
            np.testing.assert_allclose(calibrated.mean(1), fresh.mean(1), atol=1e-9)  # the mean is kept
        else:  # one factor for both: the wide kind over-covered, the narrow one under
            assert cover[0].mean() > 0.95 and cover[1].mean() < 0.85, cover


def _rough_history(level):
    """Histories whose study vehicle's roughness is `level` [m/s^2] per window: a steady
    20 m/s with a zigzag of +-level/4 * 0.01 m."""
    n, t = len(level), np.arange(30) * 0.1
    x = np.stack([20 * t + 30, 20 * t, 20 * t - 30], axis=0)[None].repeat(n, 0)
    x = x - x[:, 1:2, -1:]
    x[:, 1] += 0.25 * level[:, None] * 0.01 * (-1.0) ** np.arange(30)[None]
    return History(x, np.full((n, 3, 30), 20.0), np.full((n, 2, 30), 25.0))


def test_roughness_bins_route_windows_and_an_empty_bin_is_refused():
    rng = np.random.default_rng(1)
    samples, truth, kind = _two_kinds(600, rng)
    rough = np.where(kind == 0, 0.2, 2.0)  # the narrow kind is the rough one here
    h = _rough_history(rough)
    np.testing.assert_allclose(roughness(h), rough, rtol=1e-6)
    band = fit_band(samples, truth, roughness(h), kind, ["smooth", "rough"], edges=(0.7,))
    assert band.groups == (("smooth",), ("rough",))
    np.testing.assert_array_equal(band.bins_of(h), (kind == 1).astype(int))
    assert np.median(band.floor_m[0]) < 0.05  # the spread foretells the error there
    fresh, truth2, kind2 = _two_kinds(600, rng)
    calibrated = band.apply(fresh, _rough_history(np.where(kind2 == 0, 0.2, 2.0)))
    for k in (0, 1):
        c = coverage(calibrated[kind2 == k], truth2[kind2 == k])
        assert 0.85 < c.mean() < 0.95 and c.min() > 0.8, (k, c)
    with pytest.raises(ConfigError, match=r"roughness bin \[5.0, inf\) m/s\^2 holds 0"):
        fit_band(samples, truth, roughness(h), kind, ["smooth", "rough"], edges=(0.7, 5.0))


def test_a_band_is_checked_and_round_trips():
    ok = SpreadBand((0.7,), ((1.0,) * 50, (2.0,) * 50), ((0.0,) * 50, (0.3,) * 50), (("a",), ("b",)))
    assert SpreadBand.from_dict(ok.to_dict()) == ok
    for bad in (dict(edges=(1.0, 0.5)), dict(scale=((1.0,) * 50,)), dict(floor_m=((0.0,) * 50, (-1.0,) * 50))):
        with pytest.raises(ConfigError):
            SpreadBand(**{**ok.to_dict(), **bad})


def test_crossfusor_calibrated_with_a_band_keeps_its_mean_and_saves_it(tmp_path):
    from crossfusor.diffusion.calibration import Band, calibrate
    from crossfusor.diffusion.model import Crossfusor

    model, w = _fitted()
    h = w.history()
    before = model.predict(h, 6, seed=1)
    groups = (w.platoon % 2).astype(int)
    calibrate(model, w, ["ddim2"], seed=0, num_samples=6, max_windows=len(w),
              band=Band(groups, ["even", "odd"], ()))
    assert set(model.spread_band) == {"ddim2"} and "ddim2" not in model.spread_scale
    model.set_sampler("ddim", 2)
    after = model.predict(h, 6, seed=1)
    np.testing.assert_allclose(after.mean(1), before.mean(1), atol=1e-4)
    assert not np.allclose(after, before)
    again = Crossfusor.load(model.save(tmp_path / "b.pt"), device="cpu")
    again.set_sampler("ddim", 2)
    assert again.spread_band == model.spread_band
    np.testing.assert_array_equal(again.predict(h, 6, seed=1), after)


def test_the_command_fits_a_band_per_source_and_refuses_a_bin_without_windows(tmp_path, capsys):
    from crossfusor.diffusion.calibration import main as calibrate_main
    from crossfusor.diffusion.model import Crossfusor
    from tests.test_baselines import cv_platoons

    model, _ = _fitted()
    path = model.save(tmp_path / "m.pt")
    data = save_platoons(cv_platoons(n=40, frames=120), tmp_path / "p.npz")
    base = ["--checkpoint", str(path), "--data", str(data), "--samplers", "ddim2", "--samples", "4"]
    assert calibrate_main(base + ["--floor"]) == 0
    out = capsys.readouterr().out
    assert "bin 0:" in out and "covering p.npz" in out
    saved = Crossfusor.load(path, device="cpu")
    assert set(saved.spread_band) == {"ddim2"} and saved.meta["calibration"]["ddim2"]["spread_band"] == {"rough_edges": []}
    before = path.read_bytes()
    assert calibrate_main(base + ["--floor", "--rough-edges", "0.7"]) == 2  # constant speeds: nothing rough
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "roughness bin [0.7, inf) m/s^2 holds 0 calibration windows" in err[0]
    assert path.read_bytes() == before


def test_samples_all_alike_still_get_their_band_and_a_regressor_is_refused(tmp_path, capsys):
    from crossfusor.diffusion.calibration import main as calibrate_main
    from crossfusor.diffusion.model import Crossfusor
    from crossfusor.training import TrainConfig
    from tests.test_baselines import cv_platoons
    from tests.test_model import tiny

    band = SpreadBand((), ((1.0,) * 50,), ((0.5,) * 50,))
    flat = np.zeros((3, 20, 50))  # no spread at all: the floor alone
    out = band.apply(flat, _rough_history(np.full(3, 1.0)))
    lo, hi = np.quantile(out, [0.05, 0.95], axis=1)
    np.testing.assert_allclose((hi - lo) / 2, 0.5, rtol=1e-5)
    np.testing.assert_allclose(out.mean(1), 0.0, atol=1e-9)
    from crossfusor import make_windows
    w = make_windows(cv_platoons(n=6))
    reg = Crossfusor(tiny(mode="regressor"), device="cpu")
    reg.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=8, val_samples=1), progress=False, verbose=False)
    path = reg.save(tmp_path / "r.pt")
    before = path.read_bytes()
    data = save_platoons(cv_platoons(n=6), tmp_path / "p.npz")
    assert calibrate_main(["--checkpoint", str(path), "--data", str(data), "--floor"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a deterministic model has no spread to calibrate" in err[0]
    assert path.read_bytes() == before
