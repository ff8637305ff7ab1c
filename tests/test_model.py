from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from crossfusor import CheckpointError, History, make_windows, save_platoons, split_windows
from crossfusor.checkpoint import load_checkpoint
from crossfusor.diffusion.config import CrossfusorConfig
from crossfusor.diffusion.model import Crossfusor
from crossfusor.diffusion.network import CrossfusorNet, diffusion_loss, regression_loss
from crossfusor.errors import ConfigError
from crossfusor.training import TrainConfig
from tests.test_baselines import cv_platoons

TINY = dict(gru_hidden=8, gru_layers=1, embed=10, heads=2, ff=16, unet_channels=(8, 16), steps=20)


def tiny(**kw) -> CrossfusorConfig:
    return CrossfusorConfig(**{**TINY, **kw})


def _batch(n=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(n, 30, 2, generator=g), torch.randn(n, 30, 3, generator=g),
            torch.randn(n, 30, 3, generator=g), torch.randn(n, 50, generator=g))


def test_paper_defaults_and_unknown_keys():
    cfg = CrossfusorConfig()
    assert (cfg.gru_hidden, cfg.gru_layers, cfg.embed, cfg.heads, cfg.ff) == (50, 2, 50, 5, 100)
    assert cfg.unet_channels == (8, 16, 32, 64, 128) and cfg.steps == 200
    assert (cfg.beta_start, cfg.beta_end) == (1e-4, 0.02)
    with pytest.raises(ValueError, match="unknown CrossfusorConfig key"):
        CrossfusorConfig.from_dict({**cfg.to_dict(), "dropout": 0.1})
    with pytest.raises(ValueError, match="multiple of heads"):
        CrossfusorConfig(embed=50, heads=3)


@pytest.mark.parametrize("switch", [{}, {"prior_mean": False}, {"noise_scaling": False},
                                    {"history_encoding": False}, {"cross_attention": False},
                                    {"mode": "regressor"}])
def test_shapes_for_every_variant(switch):
    net = CrossfusorNet(tiny(**switch))
    stu, lea, fol, y = _batch()
    c, sigma = net.encode(stu, lea, fol)
    assert c.shape == (6, 10) and sigma.shape == (6, 50) and torch.all(sigma > 0)
    if net.cfg.mode == "diffusion":
        assert net.denoise(y, torch.full((6,), 3), c).shape == (6, 50)
    else:
        assert net.regress(c).shape == (6, 50)


def test_noise_loss_does_not_reach_the_scale_and_the_scale_fits_the_data():
    torch.manual_seed(0)
    net = CrossfusorNet(tiny(prior_mean=False))  # sigma alone must carry the spread
    from crossfusor.diffusion.schedule import DiffusionSchedule

    sched = DiffusionSchedule(20, 1e-4, 0.2)
    stu, lea, fol, _ = _batch(64)
    y = 2.0 * torch.randn(64, 50, generator=torch.Generator().manual_seed(1))  # std 2
    # 1) the noise-prediction part sends no gradient to the scale head
    no_fit = CrossfusorNet(tiny(sigma_weight=0.0, prior_mean=False))
    no_fit.load_state_dict(net.state_dict())
    diffusion_loss(no_fit, sched, stu, lea, fol, y).backward()
    assert float(no_fit.sigma_head.weight.grad.abs().sum()) == 0.0
    assert float(no_fit.sigma_head.bias.grad.abs().sum()) == 0.0
    # 2) training moves sigma towards the data's spread, not towards zero
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    g = torch.Generator().manual_seed(0)
    for _ in range(150):
        loss = diffusion_loss(net, sched, stu, lea, fol, y, generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    sigma = net.encode(stu, lea, fol)[1]
    assert 1.5 < float(sigma.mean().detach()) < 2.7


def test_regressor_overfits_one_batch():
    torch.manual_seed(0)
    net = CrossfusorNet(tiny(mode="regressor"))
    stu, lea, fol, y = _batch(8)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    first = float(regression_loss(net, stu, lea, fol, y).detach())
    for _ in range(300):
        loss = regression_loss(net, stu, lea, fol, y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < first / 10


def test_diffusion_overfits_one_batch_and_samples_approach_target():
    from crossfusor.diffusion.sampling import ddim_sample, ddpm_sample
    from crossfusor.diffusion.schedule import DiffusionSchedule

    torch.manual_seed(0)
    net = CrossfusorNet(tiny(sigma_weight=0.0, noise_scaling=False, prior_mean=False))
    sched = DiffusionSchedule(20, 1e-4, 0.2)
    stu, lea, fol, y = _batch(2)
    y = torch.sin(torch.linspace(0, 3, 50))[None] * torch.tensor([[1.5], [-1.0]])  # known targets
    batch = [t.repeat(16, *[1] * (t.dim() - 1)) for t in (stu, lea, fol, y)]  # 16 noise draws each
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    losses = []
    for _ in range(500):
        loss = diffusion_loss(net, sched, *batch, generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert np.mean(losses[-50:]) < np.mean(losses[:10]) / 10
    with torch.inference_mode():
        c = net.encode(stu, lea, fol)[0].repeat_interleave(8, 0)
        eps_fn = lambda u, k: net.denoise(u, k, c)  # noqa: E731
        for sample in (ddpm_sample, ddim_sample):
            u = sample(eps_fn, sched, (16, 50), torch.Generator().manual_seed(0), torch.device("cpu"))
            err = (u.view(2, 8, 50).mean(1) - y).pow(2).mean().sqrt()
            assert float(err) < 0.3 * float(y.pow(2).mean().sqrt()), sample.__name__


def _fitted(tmp_path=None, **kw):
    w = make_windows(cv_platoons(n=6))
    model = Crossfusor(tiny(**kw), device="cpu")
    model.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=20, val_samples=2),
              progress=False, verbose=False)
    return model, w


def test_same_seed_same_samples_and_checkpoint_round_trip(tmp_path):
    model, w = _fitted()
    h = w.history()
    a, b = model.predict(h, 4, seed=3), model.predict(h, 4, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, model.predict(h, 4, seed=4))
    assert a.shape == (len(w), 4, 50) and np.all(np.isfinite(a))
    path = model.save(tmp_path / "m.pt")
    assert path.stat().st_size < 10_000_000
    again = Crossfusor.load(path, device="cpu")
    np.testing.assert_array_equal(again.predict(h, 4, seed=3), a)
    # the run's TrainConfig comes back from the checkpoint as it was given
    assert TrainConfig.from_dict(again.meta["train"]) == TrainConfig(
        epochs=1, batch_size=64, val_windows=20, val_samples=2)
    model.set_sampler("ddpm")
    assert model.predict(h, 2, seed=0).shape == (len(w), 2, 50)


def test_the_same_seed_trains_the_same_weights_with_perturbed_histories():
    """Same data, config and seed: the same weights, perturbations (a noise range, length errors,
    a virtual follower) included, so a retrained model differs only where the code does."""
    from crossfusor.data.augment import Augmentation

    w = make_windows(cv_platoons(n=6))
    augment = Augmentation(noise_m=0.16, noise_min_m=0.04, length_m=0.5, drop_follower=0.1, share=0.5)
    weights = []
    for _ in range(2):
        model = Crossfusor(tiny(), device="cpu")
        model.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=20, val_samples=2, seed=5),
                  progress=False, verbose=False, augment=augment, val_perturb=Augmentation(noise_m=0.12))
        weights.append({k: v.clone() for k, v in model.net.state_dict().items()})
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    other = Crossfusor(tiny(), device="cpu")
    other.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=20, val_samples=2, seed=6),
              progress=False, verbose=False, augment=augment)
    assert not all(torch.equal(weights[0][k], v) for k, v in other.net.state_dict().items())


def test_a_progress_bar_over_prediction_batches_changes_no_sample(capsys):
    model, w = _fitted()
    h = w.history()
    quiet = model.predict(h, 3, seed=1)
    model.show_progress = True
    np.testing.assert_array_equal(model.predict(h, 3, seed=1), quiet)
    assert "crossfusor predict" in capsys.readouterr().err


def test_corrupt_and_mismatched_checkpoints(tmp_path):
    model, _ = _fitted()
    path = model.save(tmp_path / "m.pt")
    broken = tmp_path / "broken.pt"
    broken.write_bytes(path.read_bytes()[:2000])
    with pytest.raises(CheckpointError, match="broken.pt: not a readable checkpoint"):
        Crossfusor.load(broken)
    payload = load_checkpoint(path, "crossfusor")
    payload["config"]["gru_hidden"] = 9
    torch.save(payload, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="mismatch.pt: weights do not fit"):
        Crossfusor.load(tmp_path / "mismatch.pt")
    payload["config"]["gru_hidden"] = 8
    payload["config"]["colour"] = "red"
    torch.save(payload, tmp_path / "unknown.pt")
    with pytest.raises(CheckpointError, match="unknown CrossfusorConfig key"):
        Crossfusor.load(tmp_path / "unknown.pt")
    from crossfusor.baselines import VanillaLSTM

    with pytest.raises(CheckpointError, match="a 'crossfusor' checkpoint, expected 'vlstm'"):
        VanillaLSTM.load(path)


def test_checkpoint_never_unpickles_objects(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    torch.save({"format": "crossfusor-checkpoint", "x": Evil()}, tmp_path / "evil.pt")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        Crossfusor.load(tmp_path / "evil.pt")


def test_a_checkpoint_holding_objects_is_refused_without_advice_to_load_it_unguarded(tmp_path):
    made = tmp_path / "made-by-the-payload"

    class Payload:
        def __reduce__(self):
            return (open, (str(made), "w"))

    for name, payload in (("dict.pt", {"format": "crossfusor-checkpoint", "x": Payload()}),
                          ("bare.pt", Payload())):
        torch.save(payload, tmp_path / name)
        with pytest.raises(CheckpointError) as refused:
            Crossfusor.load(tmp_path / name)
        text = str(refused.value)
        assert f"{name}: not a readable checkpoint: it holds non-tensor objects (one is io.open) " \
               "and was refused" in text
        assert "weights_only" not in text and "trust" not in text and len(text.splitlines()) == 1
    assert not made.exists()


def test_predict_rejects_bad_input():
    model, w = _fitted(mode="regressor")
    h = w.history()
    assert model.predict(h).shape == (len(w), 1, 50)
    bad = History(h.x.copy(), h.v.copy(), h.gap.copy())
    bad.v[0, 0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        model.predict(bad)
    with pytest.raises(ValueError, match="must be a History"):
        model.predict(h.x)


def test_spread_calibration_fits_coverage_and_keeps_the_mean(tmp_path):
    from crossfusor.diffusion.calibration import calibrate, fit_spread_scale

    rng = np.random.default_rng(0)
    truth = rng.normal(size=(4000, 50))
    samples = 0.5 * rng.normal(size=(4000, 20, 50))  # half as wide as the truth's spread
    s = fit_spread_scale(samples, truth)
    assert np.all((s > 1.6) & (s < 2.6))
    model, w = _fitted()
    h = w.history()
    before = model.predict(h, 6, seed=1)
    calibrate(model, w, ["ddim10", "ddim2"], seed=0, num_samples=6, max_windows=50)
    after = model.predict(h, 6, seed=1)
    np.testing.assert_allclose(after.mean(1), before.mean(1), atol=1e-4)
    path = model.save(tmp_path / "c.pt")
    again = Crossfusor.load(path, device="cpu")
    assert set(again.spread_scale) == {"ddim10", "ddim2"}
    np.testing.assert_array_equal(again.predict(h, 6, seed=1), after)


def test_a_calibration_that_also_sees_perturbed_histories_widens_the_band():
    from crossfusor.data.augment import Augmentation
    from crossfusor.diffusion.calibration import calibrate

    model, w = _fitted()
    plain = calibrate(model, w, ["ddim2"], seed=0, num_samples=6, max_windows=50)["ddim2"]
    model.spread_scale.pop("ddim2")
    both = calibrate(model, w, ["ddim2"], seed=0, num_samples=6, max_windows=50,
                     also=Augmentation(noise_m=2.0))["ddim2"]
    assert np.mean(both) > 1.1 * np.mean(plain)


def test_samples_centred_on_the_prior_mean(tmp_path):
    from crossfusor.diffusion.calibration import calibrate, parse_spec
    from crossfusor.diffusion.ensemble import Ensemble

    model, w = _fitted()
    h = w.history()
    with torch.inference_mode():
        c, _ = model.net.encode(*model._inputs(h))
        mu = model._positions(model.net.prior_mean(c).numpy()[:, None], h)[:, 0]
    plain = model.predict(h, 6, seed=1)
    assert model.centre == "samples" and np.abs(plain.mean(1) - mu).max() > 1e-3
    assert model.set_centre("prior-mean") is model and model.sampler_spec == "ddim10+mu"
    for n, seed in ((6, 1), (3, 7), (1, 0)):  # any count, any seed: the mean is mu
        np.testing.assert_allclose(model.predict(h, n, seed=seed).mean(1), mu, atol=1e-4)
    centred = model.predict(h, 6, seed=1)  # the same draws, shifted (uncalibrated here)
    np.testing.assert_allclose(centred - centred.mean(1, keepdims=True),
                               plain - plain.mean(1, keepdims=True), atol=1e-4)
    # calibrated apart from the plain sampler, under its own key; the centre is saved
    model.set_centre("samples")
    calibrate(model, w, ["ddim10", "ddim10+mu"], seed=0, num_samples=6, max_windows=50)
    assert set(model.spread_scale) == {"ddim10", "ddim10+mu"} and model.centre == "samples"
    seen, predict = [], model.predict  # ddpm, centred or not, on its own smaller subset
    model.predict = lambda hist, n, seed: seen.append(len(hist)) or predict(hist, n, seed)
    calibrate(model, w, ["ddpm+mu", "ddim2"], seed=0, num_samples=2, max_windows=40, ddpm_windows=7)
    del model.predict
    assert seen == [7, 40] and {"ddpm+mu", "ddim2"} <= set(model.spread_scale)
    again = Crossfusor.load(model.set_centre("prior-mean").save(tmp_path / "c.pt"), device="cpu")
    assert again.centre == "prior-mean"
    np.testing.assert_array_equal(again.predict(h, 6, seed=1), model.predict(h, 6, seed=1))
    with pytest.raises(ValueError, match="centre must be one of"):
        model.set_centre("median")
    assert parse_spec("ddim5+mu", 200) == ("ddim", 5, "prior-mean")
    assert parse_spec("ddpm", 200) == ("ddpm", 200, None)
    with pytest.raises(ValueError, match=r"\+mu or \+samples"):
        parse_spec("ddim10+median", 200)
    ens = Ensemble([Crossfusor.load(tmp_path / "c.pt", device="cpu"), again])
    assert ens.centre == "prior-mean" and ens.set_centre("samples").centre == "samples"
    # checkpoints written before the centre existed load as "samples"
    payload = torch.load(tmp_path / "c.pt", weights_only=True)
    del payload["centre"]
    torch.save(payload, tmp_path / "old.pt")
    assert Crossfusor.load(tmp_path / "old.pt", device="cpu").centre == "samples"
    payload["centre"] = "mode"
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="unknown sample centre"):
        Crossfusor.load(tmp_path / "bad.pt", device="cpu")


def test_the_shipped_checkpoints_default_ngsim_only_and_its_regressor():
    import crossfusor
    from crossfusor.data.augment import RAW_NGSIM_NOISE_M
    from crossfusor.data.windows import SPLIT_SCHEME
    from crossfusor.registry import make_predictor

    default = crossfusor.load_pretrained("cpu")
    assert isinstance(default, Crossfusor) and any("rollouts" in d for d in default.meta["data"])
    # the env's default: the time-block split too, calibrated for the env's sampler (DDIM-1, 8 samples)
    assert default.meta["split_scheme"] == SPLIT_SCHEME and default.meta["speed"] == "causal"
    assert default.centre == "prior-mean" and {"ddim1+mu", "ddim10+mu"} <= set(default.spread_scale)
    from crossfusor.diffusion.ensemble import Ensemble

    ngsim = make_predictor("crossfusor-ngsim", device="cpu")
    reg = make_predictor("regressor-ngsim", device="cpu")
    assert ngsim.name == "crossfusor-ngsim" and reg.name == "regressor-ngsim"
    assert ngsim.config.mode == "diffusion" and reg.config.mode == "regressor"
    assert isinstance(ngsim, Ensemble) and len(ngsim.members) == 6 and ngsim.centre == "prior-mean"
    for m in (*ngsim.members, reg):
        # NGSIM alone, time blocks, causal speeds, the leader-study runs of both sources
        assert m.meta["split"] == "test" and m.meta["split_scheme"] == SPLIT_SCHEME
        assert m.meta["speed"] == "causal" and not any("rollouts" in d for d in m.meta["data"])
        assert sorted(Path(d).name for d in m.meta["pair_data"]) == [
            "i80-pairs", "us101-0750am-0805am-first65535rows.txt"]
        # warm-started for 2 annealed epochs on perturbed histories (crossfusor.data.augment)
        assert m.meta["train"]["lr_schedule"] == "cosine" and m.meta["train"]["epochs"] == 2
        assert m.meta["augment"]["drop_follower"] > 0
    # two draws of the plain phase (seeds 0 and 1), each with three last phases from its weights: half
    # the windows at the raw level of noise, every window, and half the windows at a level drawn from
    # 0.04-0.16 m (RESULTS.md, "Generalisation")
    assert [(m.meta["augment"]["share"], m.meta["augment"]["noise_m"], m.meta["augment"].get("noise_min_m", 0.0))
            for m in ngsim.members] == 2 * [(0.5, RAW_NGSIM_NOISE_M, 0.0), (1.0, RAW_NGSIM_NOISE_M, 0.0), (0.5, 0.16, 0.04)]
    draws = [{repr(m.meta["resumed_from"]) for m in ngsim.members[k:k + 3]} for k in (0, 3)]
    assert [len(d) for d in draws] == [1, 1] and draws[0] != draws[1]
    assert [m.meta["train"]["seed"] for m in ngsim.members] == [0, 0, 0, 1, 1, 1]
    assert reg.meta["augment"]["share"] == 0.5 and reg.meta["augment"]["noise_m"] == RAW_NGSIM_NOISE_M
    # each member's band: a scale and a floor per roughness bin, fitted for two samplers; the
    # ensemble's pooled factors on top, for the same two
    for m in ngsim.members:
        assert set(m.spread_band) == {"ddim10+mu", "ddim1+mu"} and not m.spread_scale
        assert all(b.edges == (0.7,) and max(b.floor_m[1]) > 0 for b in m.spread_band.values())
        records = m.meta["calibration"]  # one per sampler
        assert {spec: (r["also_perturbed"], r["samples"]) for spec, r in records.items()} == {
            "ddim10+mu": ("noise:0.12", 20), "ddim1+mu": ("noise:0.12", 8)}
    assert set(ngsim.spread_scale) == {"ddim10+mu", "ddim1+mu"}
    assert (ngsim.sampler, ngsim.sampler_steps) == ("ddim", 10)
    h = make_windows(cv_platoons(n=2)).history()
    assert not np.array_equal(ngsim.predict(h, 6, seed=2), default.predict(h, 6, seed=2))
    with pytest.raises(ValueError, match="which must be one of"):
        crossfusor.load_pretrained("cpu", which="nope")


def test_an_ensemble_pools_its_members_samples(tmp_path):
    from crossfusor.diffusion.ensemble import Ensemble
    from crossfusor.registry import load_any

    w = make_windows(cv_platoons(n=4))
    h = w.history()
    paths = []
    for seed in (0, 1):
        m = Crossfusor(tiny(), device="cpu")
        m.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=10, val_samples=2, seed=seed),
              progress=False, verbose=False)
        paths.append(str(m.save(tmp_path / f"m{seed}.pt")))
    a, b = (Crossfusor.load(p, device="cpu") for p in paths)
    ens = load_any("+".join(paths), device="cpu", label="ens")
    assert isinstance(ens, Ensemble) and ens.name == "ens" and ens.stochastic
    from crossfusor.registry import make_predictor  # a shipped name given members instead
    named = make_predictor("crossfusor-ngsim", "+".join(paths), device="cpu")
    assert isinstance(named, Ensemble) and named.name == "crossfusor-ngsim"
    np.testing.assert_array_equal(named.predict(h, num_samples=5, seed=3), ens.predict(h, 5, seed=3))
    got = ens.predict(h, num_samples=5, seed=3)  # 3 from the first member, 2 from the second ...
    own_a, own_b = a.predict(h, 3, seed=3), b.predict(h, 2, seed=4)
    mean = (own_a.mean(axis=1, keepdims=True) + own_b.mean(axis=1, keepdims=True)) / 2
    # ... shifted so that each member weighs the same in the mean, their spread as drawn
    np.testing.assert_allclose(got.mean(axis=1, keepdims=True), mean, rtol=1e-6, atol=1e-5)
    shift = got[:, :1] - own_a[:, :1]
    np.testing.assert_allclose(got[:, :3], own_a + shift, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(got[:, 3:], own_b + shift, rtol=1e-6, atol=1e-5)
    assert np.abs(shift).max() > 1e-4  # the members differ, so the plain pooled mean would not do
    even = ens.predict(h, num_samples=4, seed=3)  # 2 each: nothing to shift
    np.testing.assert_allclose(even, np.concatenate([a.predict(h, 2, seed=3), b.predict(h, 2, seed=4)], axis=1),
                               atol=1e-5)
    np.testing.assert_array_equal(got, ens.predict(h, num_samples=5, seed=3))
    assert ens.least_samples == 2 and a.least_samples == 1
    with pytest.raises(ConfigError, match="num_samples 1: ens's samples are shared among its 2 members"):
        ens.predict(h, num_samples=1)
    with pytest.raises(ConfigError, match=r"sampler_steps must be in 1\.\.20"):
        a.set_sampler("ddim", 21)
    reg = Crossfusor(tiny(mode="regressor"), device="cpu")
    with pytest.raises(ValueError, match="all be stochastic or all deterministic"):
        Ensemble([a, reg])
    with pytest.raises(ValueError, match="at least 2 members"):
        Ensemble([a])
    # the sampler is set on every member, and read back only while they agree
    assert ens.set_sampler("ddim", 3) is ens and (ens.sampler, ens.sampler_steps) == ("ddim", 3)
    assert all(m.sampler_steps == 3 for m in ens.members)
    ens.members[1].set_sampler("ddim", 4)
    with pytest.raises(AttributeError, match="members differ in sampler_steps"):
        ens.sampler_steps
    assert len(ens.meta["seed"]) == 2 and ens.meta["members"] == 2


def test_an_ensemble_is_calibrated_as_one_predictor_and_keeps_it(tmp_path):
    """calibration on '+'-joined members fits the pooled band at the scored sample count,
    stores it in every member, and only the same set of members reads it back."""
    from crossfusor.diffusion.calibration import main as calibrate_main
    from crossfusor.evaluation.metrics import sample_errors
    from crossfusor.registry import load_any

    platoons = cv_platoons(n=30, frames=100)
    w = make_windows(platoons)
    data = save_platoons(platoons, tmp_path / "p.npz")
    paths = []
    for seed in (0, 1, 2):
        m = Crossfusor(tiny(), device="cpu")
        m.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=10, val_samples=2, seed=seed),
              progress=False, verbose=False)
        paths.append(str(m.save(tmp_path / f"m{seed}.pt")))
    joined = "+".join(paths)
    val = split_windows(w, platoons, "test")["val"]
    before = sample_errors(load_any(joined, "cpu").predict(val.history(), 6, seed=5), val.future)
    assert calibrate_main(["--checkpoint", joined, "--data", str(data), "--samplers", "ddim10",
                           "--samples", "6", "--seed", "5"]) == 0
    ens = load_any(joined, "cpu")
    assert set(ens.spread_scale) == {"ddim10"} and len(ens.spread_scale["ddim10"]) == 50
    after = sample_errors(ens.predict(val.history(), 6, seed=5), val.future)
    assert min(after["coverage90"]) >= 0.85 and before["coverage90"] != after["coverage90"]
    np.testing.assert_allclose(after["rmse"], before["rmse"], atol=1e-6)  # the mean is kept
    assert load_any("+".join(paths[:2]), "cpu").spread_scale == {}  # another member set
    assert Crossfusor.load(paths[0], "cpu").spread_scale == load_any(paths[0], "cpu").spread_scale
    # every member records how the pooled factors were fitted
    from crossfusor.diffusion.ensemble import ENSEMBLE_CALIBRATION_RECORDS, member_key

    assert calibrate_main(["--checkpoint", joined, "--data", str(data), "--samplers", "ddim2",
                           "--samples", "4", "--seed", "6"]) == 0  # another sampler later keeps the first's record
    for path in paths:
        records = Crossfusor.load(path, "cpu").meta[ENSEMBLE_CALIBRATION_RECORDS][member_key(paths)]
        assert {spec: (r["samples"], r["seed"], r["part"], r["data"]) for spec, r in records.items()} == {
            "ddim10": (6, 5, "val", [str(data)]), "ddim2": (4, 6, "val", [str(data)])}


@pytest.mark.parametrize("flags, says", [
    (["--samplers", "ddim10,ddim0"], "error: --samplers: sampler spec ddimN needs N >= 1 steps"),
    (["--samplers", "ddim10+median"], "error: --samplers: sampler spec suffix must be +mu or +samples"),
    (["--samples", "1"], "error: --samples must be at least 2 (a spread needs samples), got 1"),
    (["--windows", "0"], "error: --windows must be at least 1, got 0"),
    (["--rough-edges", "0.7"], "error: --rough-edges needs --floor"),
    (["--rough-edges", "1,x", "--floor", ""], "error: --rough-edges: '1,x' is not a list of numbers"),
    (["--rough-edges", "1,0.5", "--floor", ""], "error: --rough-edges: '1,0.5' must be rising numbers >= 0"),
    (["--checkpoint", "a.pt+b.pt", "--floor", ""], "error: --floor fits single checkpoints"),
    (["--checkpoint", "a.pt+b.pt", "--out", "c.pt"], "error: --out takes one checkpoint"),
    (["--checkpoint", "missing.pt"], "missing.pt: no such checkpoint file"),
    (["--data", "missing.txt"], "missing.txt: no such file"),
    (["--also-perturbed", "noise:x"], "error: --also-perturbed: perturbation 'noise:x': 'x' is not a number"),
])
def test_calibration_refuses_bad_input_in_one_line_with_exit_code_2(flags, says, tmp_path, capsys, monkeypatch):
    """the flags are all checked before the checkpoint or the data is read; a missing
    file is one line too, and the checkpoint is left as it was."""
    from crossfusor.diffusion.calibration import main as calibrate_main

    monkeypatch.chdir(tmp_path)
    model, _ = _fitted()
    before = model.save(tmp_path / "m.pt").read_bytes()
    data = save_platoons(cv_platoons(n=6), tmp_path / "p.npz")
    argv = {"--checkpoint": "m.pt", "--data": str(data)}
    argv.update(dict(zip(flags[::2], flags[1::2])))
    if {"--samplers", "--samples", "--also-perturbed", "--windows", "--rough-edges"} & set(flags):
        argv["--checkpoint"] = "missing.pt"  # refused before it is looked for
    assert calibrate_main([x for kv in argv.items() for x in kv if x]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and says in err[0], err
    assert (tmp_path / "m.pt").read_bytes() == before and not (tmp_path / "c.pt").exists()


def test_calibration_refuses_a_sampler_past_the_models_steps_or_too_few_samples_for_an_ensemble(tmp_path, capsys):
    """checked once the checkpoint is read, before the data is: one line, nothing rewritten."""
    from crossfusor.diffusion.calibration import main as calibrate_main

    model, _ = _fitted()  # 20 diffusion steps
    paths = [model.save(tmp_path / f"m{k}.pt") for k in range(3)]
    before = paths[0].read_bytes()
    missing = str(tmp_path / "missing.txt")  # the data would be refused after these checks
    for argv, says in ((["--checkpoint", str(paths[0]), "--samplers", "ddim10,ddim25"],
                        "error: --samplers ddim25: the model has 20 diffusion steps"),
                       (["--checkpoint", "+".join(map(str, paths)), "--samples", "2"],
                        "error: --samples 2: the ensemble shares its samples among its 3 members; give 3 or more")):
        assert calibrate_main([*argv, "--data", missing]) == 2
        assert capsys.readouterr().err.strip() == says
    assert paths[0].read_bytes() == before


def test_an_idm_anchored_model_learns_the_residual_over_a_fitted_idm(tmp_path):
    """anchor="idm": the target is the future less an IDM rollout whose parameters are
    fitted on the train part and saved, so the forecast is that rollout plus what the
    network adds; a checkpoint without the parameters is refused."""
    from crossfusor.baselines import IDM
    from crossfusor.checkpoint import save_checkpoint

    w = make_windows(cv_platoons(n=6))
    model = Crossfusor(tiny(anchor="idm"), device="cpu")
    model.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=20, val_samples=2),
              progress=False, verbose=False)
    params = model.stats["idm_params"]
    assert sorted(params) == ["T", "a", "b", "s0", "v0"]
    idm = IDM(params).predict(w.history())[:, 0]
    np.testing.assert_allclose(model._anchor(w.history()), idm)
    resid = model._targets(w).numpy() * np.array(model.stats["resid_std"])
    np.testing.assert_allclose(resid, w.future - idm, atol=1e-3)
    path = model.save(tmp_path / "idm.pt")
    again = Crossfusor.load(path, device="cpu")
    assert again.config.anchor == "idm"
    np.testing.assert_array_equal(again.predict(w.history(), 2, seed=1), model.predict(w.history(), 2, seed=1))
    payload = load_checkpoint(path, "crossfusor")
    del payload["stats"]["idm_params"]
    save_checkpoint(tmp_path / "bad.pt", "crossfusor", payload["config"], payload["state_dict"],
                    stats=payload["stats"])
    with pytest.raises(CheckpointError, match="without its IDM parameters"):
        Crossfusor.load(tmp_path / "bad.pt", device="cpu")
    with pytest.raises(ValueError, match="anchor must be one of"):
        tiny(anchor="ca")


def test_the_fft_as_matrix_products_is_torchs_rfft():
    from crossfusor.diffusion.encoders import dft_matrices

    z = torch.randn(3, 30, 7, generator=torch.Generator().manual_seed(0))
    cos, sin = dft_matrices()
    spec = torch.fft.rfft(z, dim=1)
    torch.testing.assert_close(cos @ z, spec.real, atol=1e-5, rtol=0)
    torch.testing.assert_close(sin @ z, spec.imag, atol=1e-5, rtol=0)


@pytest.mark.parametrize("mode", ["diffusion", "regressor"])
def test_onnx_runtime_samples_what_torch_samples(mode):
    pytest.importorskip("onnxruntime")
    model, w = _fitted(mode=mode)
    h = w.history()
    model.set_sampler("ddim", 2)
    in_torch = model.predict(h, 4, seed=5)
    assert model.set_runtime("onnx").runtime == "onnx"
    np.testing.assert_allclose(model.predict(h, 4, seed=5), in_torch, atol=1e-3)
    if mode == "diffusion":
        np.testing.assert_allclose(model.noise_scale(h), model.set_runtime("torch").noise_scale(h), rtol=1e-4)
    with pytest.raises(ConfigError, match="runtime must be one of"):
        model.set_runtime("tensorrt")


def test_an_ensemble_runs_every_member_on_onnx_runtime():
    pytest.importorskip("onnxruntime")
    from crossfusor.diffusion.ensemble import Ensemble

    (a, w), (b, _) = _fitted(), _fitted(embed=8)
    ens = Ensemble([a.set_sampler("ddim", 2), b.set_sampler("ddim", 2)])
    in_torch = ens.predict(w.history(), 4, seed=3)
    assert ens.set_runtime("onnx").runtime == "onnx" and a.runtime == b.runtime == "onnx"
    np.testing.assert_allclose(ens.predict(w.history(), 4, seed=3), in_torch, atol=1e-3)


def test_training_on_perturbed_histories_targets_the_anchor_the_model_will_see():
    from crossfusor.data.augment import Augmentation, perturb

    model, w = _fitted()
    h = w.history()
    before = tuple(torch.as_tensor(a, dtype=torch.float32) for a in (h.x, h.v, h.gap))
    after = perturb(*before, Augmentation(noise_m=0.3), torch.Generator().manual_seed(0))
    y = model._targets(w)
    recorded = model._future_tensor(w)
    seen = History(*(a.numpy().astype(np.float64) for a in after[:3]))
    future = w.future + after.shift.numpy()[:, None]  # the recorded future in the frame the model sees
    for target, exact in ((model._target_batch(*after[:3], after.seen_future(recorded)), True), (y, False)):
        back = model._positions(target.numpy()[:, None].astype(np.float64), seen)[:, 0]
        assert np.allclose(back, future, atol=1e-4) == exact  # the old target missed by the speed noise
    # a perturbation that keeps the study vehicle's positions keeps its target's frame
    lengths = perturb(*before, Augmentation(length_m=0.3), torch.Generator().manual_seed(0))
    torch.testing.assert_close(model._target_batch(*lengths[:3], lengths.seen_future(recorded)), y)


def test_an_idm_anchored_target_follows_the_perturbed_history_too():
    from crossfusor.data.augment import Augmentation, perturb

    w = make_windows(cv_platoons(n=6))
    model = Crossfusor(tiny(anchor="idm"), device="cpu")
    model.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=20, val_samples=2), progress=False,
              verbose=False)
    h = w.history()
    before = tuple(torch.as_tensor(a, dtype=torch.float32) for a in (h.x, h.v, h.gap))
    after = perturb(*before, Augmentation(noise_m=0.3, length_m=0.5), torch.Generator().manual_seed(1))
    seen = History(*(a.numpy().astype(np.float64) for a in after[:3]))
    target = model._target_batch(*after[:3], after.seen_future(model._future_tensor(w)))
    back = model._positions(target.numpy()[:, None].astype(np.float64), seen)[:, 0]
    np.testing.assert_allclose(back, w.future + after.shift.numpy()[:, None], atol=1e-3)


def test_a_speed_offset_leaves_the_target_over_constant_velocity_as_it_was():
    from crossfusor.data.augment import Augmentation, perturb

    model, w = _fitted()
    h = w.history()
    before = tuple(torch.as_tensor(a, dtype=torch.float32) for a in (h.x, h.v, h.gap))
    after = perturb(*before, Augmentation(speed_offset=5.0, speed_share=1.0), torch.Generator().manual_seed(0))
    assert after.speed_offset.abs().min() > 0 and torch.allclose(after.v - before[1], after.speed_offset[:, None, None].expand_as(after.v), atol=1e-5)
    recorded = model._future_tensor(w)
    std = torch.as_tensor(model.stats["resid_std"])  # compared in metres: float32 positions of 100 m and more
    torch.testing.assert_close(model._target_batch(*after[:3], after.seen_future(recorded)) * std,
                               model._targets(w) * std, atol=1e-4, rtol=0)


def test_calibration_and_epoch_choice_score_perturbed_copies_against_futures_in_their_frame(monkeypatch):
    import crossfusor.diffusion.calibration as calibration
    import crossfusor.diffusion.model as model_module
    from crossfusor.data.augment import Augmentation, perturb_history

    model, w = _fitted()
    aug = Augmentation(noise_m=0.3)
    seen = {}
    real_fit = calibration.fit_spread_scale

    def fit_and_keep_truth(raw, truth):
        seen["truth"] = truth
        return real_fit(raw, truth)

    monkeypatch.setattr(calibration, "fit_spread_scale", fit_and_keep_truth)
    calibration.calibrate(model, w, ["ddim2"], seed=0, num_samples=2, max_windows=len(w), also=aug)
    _, shift = perturb_history(w.history(), aug, 0)
    np.testing.assert_allclose(seen["truth"], np.concatenate([w.future, w.future + shift[:, None]]), atol=1e-9)

    futures = []
    real_errors = model_module.point_errors

    def errors_and_keep_truth(pred, truth):
        futures.append(truth)
        return real_errors(pred, truth)

    monkeypatch.setattr(model_module, "point_errors", errors_and_keep_truth)
    model.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=len(w), val_samples=1), progress=False,
              verbose=False, warm_start=True, val_perturb=aug)
    _, shift = perturb_history(w.history(), aug, 0)
    np.testing.assert_allclose(futures[0], w.future)
    np.testing.assert_allclose(futures[1], w.future + shift[:, None])


def test_each_sampler_keeps_its_own_calibration_record(tmp_path):
    from crossfusor.diffusion.calibration import calibration_records
    from crossfusor.diffusion.calibration import main as calibrate_main

    model, _ = _fitted()
    model.meta["calibration"] = {"split": "test", "part": "val", "seed": 0}  # the older single kind
    assert calibration_records(model.meta) == {}
    path = model.save(tmp_path / "m.pt")
    data = save_platoons(cv_platoons(n=30, frames=100), tmp_path / "p.npz")
    base = ["--checkpoint", str(path), "--data", str(data)]
    assert calibrate_main(base + ["--samplers", "ddim2", "--samples", "4"]) == 0
    assert calibrate_main(base + ["--samplers", "ddim1", "--samples", "3", "--also-perturbed", "noise:0.1"]) == 0
    records = Crossfusor.load(path, device="cpu").meta["calibration"]
    assert {s: (r["samples"], r["also_perturbed"]) for s, r in records.items()} == {
        "ddim2": (4, "none"), "ddim1": (3, "noise:0.1")}


def test_members_of_other_widths_share_a_sampler_and_other_steps_are_refused():
    """an ensemble of a narrow and a wide member (the same diffusion steps) takes a sampler
    spec as one model; members trained with other step counts have no one count to check."""
    from crossfusor.diffusion.ensemble import Ensemble
    from crossfusor.evaluation.benchmark import set_sampler

    w = make_windows(cv_platoons(n=6))
    narrow = Crossfusor(tiny(), device="cpu")
    wide = Crossfusor(tiny(gru_hidden=2 * TINY["gru_hidden"], embed=2 * TINY["embed"]), device="cpu")
    for m in (narrow, wide):
        m.fit(w, w, TrainConfig(epochs=1, batch_size=64, val_windows=8, val_samples=2), progress=False, verbose=False)
    ens = Ensemble([narrow, wide])
    assert ens.diffusion_steps == TINY["steps"]
    set_sampler(ens, "ddim2+mu")
    assert ens.sampler_spec == "ddim2+mu" and ens.predict(w.history(), 4).shape == (len(w), 4, 50)
    with pytest.raises(AttributeError, match="members differ in config"):
        ens.config  # noqa: B018
    other = Ensemble([narrow, Crossfusor(tiny(steps=TINY["steps"] + 5), device="cpu")])
    with pytest.raises(ConfigError, match=r"its members were trained with other diffusion steps \(20, 25\)"):
        other.diffusion_steps  # noqa: B018


def test_the_commands_refuse_members_of_other_diffusion_steps_in_one_line(tmp_path, capsys):
    from crossfusor.diffusion.calibration import main as calibrate_main
    from crossfusor.evaluation.benchmark import main as benchmark_main

    paths = [str(_fitted(steps=s)[0].save(tmp_path / f"m{s}.pt")) for s in (20, 25)]
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    joined = "+".join(paths)
    for run in (lambda: calibrate_main(["--checkpoint", joined, "--data", str(data), "--samplers", "ddim2"]),
                lambda: benchmark_main(["--data", str(data), "--models", "cv,ens:ddim2", "--checkpoint",
                                        f"ens={joined}", "--split", "all", "--no-progress"])):
        assert run() == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "its members were trained with other diffusion steps (20, 25)" in err[0], err
