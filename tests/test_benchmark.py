from __future__ import annotations

import dataclasses
import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from crossfusor import save_platoons
from crossfusor.data.platoon import PlatoonSet
from crossfusor.evaluation.benchmark import main
from tests.test_baselines import cv_platoons


def test_benchmark_writes_table_json_and_plot(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    code = main(["--data", str(data), "--models", "cv,kf,idm", "--split", "test", "--seed", "1",
                 "--json", str(out), "--plot", str(png), "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    assert "| cv |" in text and "| idm |" in text and "feet" in text and "history roughness" in text
    r = json.loads(out.read_text())
    assert r["unit"] == "ft" and r["horizons_s"] == [1, 2, 3, 4, 5] and r["split"] == "test"
    assert r["n_windows"] > 0 and r["n_platoons"] > 0
    for name in ("cv", "kf", "idm"):
        m = r["models"][name]
        assert len(m["rmse"]) == 5 and len(m["rmse_upto"]) == 5 and m["samples"] == 1
        assert m["min_ade"] is None and m["coverage90"] is None and m["ms_per_window"] >= 0
    assert np.allclose(r["models"]["cv"]["rmse"], 0, atol=1e-2)  # exact CV data
    assert png.stat().st_size > 10_000


def test_perturbed_histories_are_scored_against_the_recorded_futures(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    runs = {}
    for spec in ("none", "noise:0.3", "length:1.0", "noise:0.3+noisy-future"):
        out = tmp_path / f"{spec.replace(':', '')}.json"
        assert main(["--data", str(data), "--models", "cv", "--perturb", spec, "--seed", "0",
                     "--json", str(out), "--no-progress"]) == 0
        runs[spec] = json.loads(out.read_text())
    assert "perturbed: noise:0.3" in capsys.readouterr().out
    # the report says how raw the histories look as scored: exact CV data is smooth, the noise is not
    (src,) = runs["none"]["roughness"]
    smooth, noisy = runs["none"]["roughness"][src], runs["noise:0.3"]["roughness"][src]
    assert smooth["p95"] < 0.01 and noisy["p5"] > 1.0 and noisy["p5"] <= noisy["median"] <= noisy["p95"]
    assert runs["length:1.0"]["roughness"] == runs["none"]["roughness"]
    rmse = {k: np.array(r["models"]["cv"]["rmse"]) for k, r in runs.items()}
    assert np.allclose(rmse["none"], 0, atol=1e-2) and np.all(rmse["noise:0.3"] > 0.1)  # noisy last speeds
    assert np.allclose(rmse["length:1.0"], 0, atol=1e-2)  # CV reads no spacing
    assert runs["noise:0.3"]["perturb"] == "noise:0.3" and runs["noise:0.3"]["n_windows"] == runs["none"]["n_windows"]
    # a noisy future: the same histories, and the future's own noise (0.3 m, in feet) added to the
    # errors' variance (at 1 s, where CV's own error is small beside it)
    assert runs["noise:0.3+noisy-future"]["roughness"] == runs["noise:0.3"]["roughness"]
    added = rmse["noise:0.3+noisy-future"][0] ** 2 - rmse["noise:0.3"][0] ** 2
    assert added == pytest.approx((0.3 / 0.3048) ** 2, rel=0.25)


def test_benchmark_breaks_rmse_down_by_the_study_vehicles_speed(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")  # speeds 5-30 m/s
    out = tmp_path / "r.json"
    assert main(["--data", str(data), "--models", "cv,ca", "--split", "all", "--perturb", "noise:0.3",
                 "--by-speed", "2,15", "--seed", "0", "--json", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "#### synthetic, study vehicle's speed [2, 15) m/s at the last observed frame" in text
    assert "[0, 2) m/s" not in text  # an empty bin is left out
    r = json.loads(out.read_text())
    parts = r["models"]["ca"]["by_speed"]
    assert list(parts) == ["[2, 15) m/s", "[15, inf) m/s"]
    assert sum(p["n_windows"] for p in parts.values()) == r["n_windows"]
    assert all(len(p["rmse_ratio_cv"]) == 5 for p in parts.values())
    pooled = np.sqrt(sum(p["n_windows"] * np.square(p["rmse"]) for p in parts.values()) / r["n_windows"])
    np.testing.assert_allclose(pooled, r["models"]["ca"]["rmse"], rtol=1e-6)  # the bins add up
    # as recorded, each platoon's study speed is one constant: a bin holds the platoons whose speed is in it
    assert main(["--data", str(data), "--models", "cv,ca", "--split", "all", "--by-speed", "2,15", "--seed", "0",
                 "--json", str(out), "--no-progress"]) == 0
    slow = sum(p.v[1, 0] < 15 for p in cv_platoons(n=30))
    parts = json.loads(out.read_text())["models"]["ca"]["by_speed"]
    assert 0 < slow < 30 and [p["n_platoons"] for p in parts.values()] == [slow, 30 - slow]
    assert f"[2, 15) m/s at the last observed frame: {parts['[2, 15) m/s']['n_windows']} windows from {slow} platoons" \
        in capsys.readouterr().out
    # with two sources, each source is broken down on its own too
    other = save_platoons(PlatoonSet([dataclasses.replace(p, source="other") for p in cv_platoons(n=10, seed=3)]),
                          tmp_path / "q.npz")
    assert main(["--data", str(data), "--data", str(other), "--models", "cv,ca", "--split", "all",
                 "--perturb", "noise:0.3", "--by-speed", "2,15", "--seed", "0", "--json", str(out),
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    r = json.loads(out.read_text())
    assert sorted(r["models"]["ca"]["by_source"]) == ["other", "synthetic"]
    for src, part in r["models"]["ca"]["by_source"].items():
        assert sum(b["n_windows"] for b in part["by_speed"].values()) == part["n_windows"]
        assert all(len(b["rmse_ratio_cv"]) == 5 for b in part["by_speed"].values())
        assert f"#### {Path(src).name}, study vehicle's speed [15, inf) m/s" in text


def test_pair_errors_report_how_two_models_errors_go_together_per_source(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=20), tmp_path / "p.npz")
    other = save_platoons(PlatoonSet([dataclasses.replace(p, source="other") for p in cv_platoons(n=10, seed=3)]),
                          tmp_path / "q.npz")
    out = tmp_path / "r.json"
    assert main(["--data", str(data), "--data", str(other), "--models", "cv,ca,kf", "--split", "all",
                 "--perturb", "noise:0.3", "--pair-errors", "--seed", "0", "--json", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    r = json.loads(out.read_text())
    assert sorted(r["pair_errors"]) == ["other", "synthetic"]
    for src, pairs in r["pair_errors"].items():
        assert list(pairs) == ["ca + kf"]  # cv is the reference, not a pair
        pair = pairs["ca + kf"]
        assert all(-1 <= c <= 1 for c in pair["error_correlation"])
        cv = r["models"]["cv"]["by_source"][src]["rmse"]
        np.testing.assert_allclose(pair["average_rmse_ratio_cv"], np.divide(pair["average_rmse"], cv))
        # averaging can only help as much as the errors differ: no worse than the worse of the two
        worse = np.maximum(r["models"]["ca"]["by_source"][src]["rmse"], r["models"]["kf"]["by_source"][src]["rmse"])
        assert np.all(np.asarray(pair["average_rmse"]) <= worse + 1e-9)
    assert text.count("| ca + kf | correlation |") == 2 and "the RMSE / CV of their average" in text
    assert main(["--data", str(data), "--models", "cv,ca", "--split", "all", "--seed", "0", "--json", str(out),
                 "--no-progress"]) == 0
    assert "pair_errors" not in json.loads(out.read_text()) and "correlation |" not in capsys.readouterr().out
    assert main(["--data", str(data), "--models", "cv,ca,kf", "--split", "all", "--pair-errors", "--seed", "0",
                 "--no-progress"]) == 0  # one source: its table once
    assert capsys.readouterr().out.count("| ca + kf | correlation |") == 1
    assert main(["--data", str(data), "--models", "cv,ca", "--pair-errors", "--json", str(tmp_path / "no.json"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --pair-errors needs two models besides cv, got --models cv,ca"] and not (tmp_path / "no.json").exists()


def test_a_checkpoint_named_twice_takes_the_last():
    """The benchmark scripts pin a default for a name and let a command's own --checkpoint replace it."""
    from crossfusor.evaluation.benchmark import parse_checkpoints

    assert parse_checkpoints(["m=a.pt", "other=b.pt", "m=c.pt+d.pt"]) == {"m": "c.pt+d.pt", "other": "b.pt"}


def test_benchmark_labels_the_leaky_paper_split(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=5), tmp_path / "p.npz")
    assert main(["--data", str(data), "--models", "cv", "--split", "paper", "--no-progress"]) == 0
    assert "LEAKY" in capsys.readouterr().out


def test_benchmark_reports_data_errors(tmp_path, capsys):
    assert main(["--data", str(tmp_path / "missing.txt"), "--models", "cv", "--no-progress"]) == 2
    assert "missing.txt: no such file" in capsys.readouterr().err
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    assert main(["--data", str(data), "--models", "cv,m", "--checkpoint", f"m={tmp_path / 'gone.pt'}",
                 "--no-progress"]) == 2
    assert "gone.pt: no such checkpoint file" in capsys.readouterr().err


def test_benchmark_breaks_rmse_down_by_source(tmp_path, capsys):
    """With two sources, each model's RMSE per source: CV is exact on the
    constant-speed source only, and the sources' squared errors add up to the whole."""
    from dataclasses import replace

    from crossfusor import PlatoonSet

    t = np.arange(120) * 0.1
    accel = PlatoonSet([replace(p, x=p.x + np.array([[0.0], [0.5], [0.0]]) * t**2, source="accel")
                        for p in cv_platoons(n=30, seed=1)])
    a = save_platoons(cv_platoons(n=30), tmp_path / "a.npz")
    b = save_platoons(accel, tmp_path / "b.npz")
    out = tmp_path / "r.json"
    assert main(["--data", str(a), "--data", str(b), "--models", "cv,kf", "--seed", "0",
                 "--json", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "### synthetic: platoon file (as saved)" in printed and "### accel:" in printed
    assert printed.index("### synthetic") < printed.index("### pooled over all sources")
    r = json.loads(out.read_text())
    parts = r["models"]["cv"]["by_source"]
    assert set(parts) == {"synthetic", "accel"}
    assert sum(p["n_windows"] for p in parts.values()) == r["n_windows"]
    assert np.allclose(parts["synthetic"]["rmse"], 0, atol=1e-2)
    assert parts["accel"]["rmse"][-1] > 10  # 0.5 m/s^2 over 5 s: 12.5 m off, in feet
    whole = sum(p["n_windows"] * np.square(p["rmse"]) for p in parts.values()) / r["n_windows"]
    np.testing.assert_allclose(np.sqrt(whole), r["models"]["cv"]["rmse"], rtol=1e-5)
    assert parts["accel"]["rmse_ratio_cv"] == [1.0] * 5
    from benchmarks.tables import table

    remade = table(out)
    assert "### accel" in remade and "| kf | " in remade


def test_benchmark_val_split_scores_the_val_part(tmp_path):
    """--split val scores the val windows of the platoon split, not the test ones."""
    from crossfusor import make_windows, split_windows

    platoons = cv_platoons(n=30, frames=100)
    data = save_platoons(platoons, tmp_path / "p.npz")
    parts = split_windows(make_windows(platoons), platoons, "test", 0)
    assert len(parts["val"]) != len(parts["test"])
    for split in ("val", "test"):
        out = tmp_path / f"{split}.json"
        assert main(["--data", str(data), "--models", "cv", "--split", split, "--seed", "0",
                     "--json", str(out), "--no-progress"]) == 0
        r = json.loads(out.read_text())
        assert r["n_windows"] == len(parts[split]) and r["split"] == split
        assert r["n_platoons"] == len(np.unique(parts[split].platoon))


def test_benchmark_dev_split_scores_train_and_val_and_warns_of_a_model_trained_there(tmp_path, capsys):
    """--split dev scores the train and val blocks of a recording, never its test block; the
    learned baselines must be fitted elsewhere, and a checkpoint trained on a scored file is
    named as not held out."""
    from crossfusor import make_windows, split_windows
    from tests.test_model import _fitted

    platoons = cv_platoons(n=30, frames=100)
    data = save_platoons(platoons, tmp_path / "p.npz")
    other = save_platoons(cv_platoons(n=10, frames=100, seed=5), tmp_path / "other.npz")
    parts = split_windows(make_windows(platoons), platoons, "test", 0)
    model, _ = _fitted()
    model.meta = {"data": [str(data)], "pair_data": [], "split": "test", "split_scheme": "time-blocks",
                  "speed": "causal"}
    trained_here = model.save(tmp_path / "here.pt")
    model.meta = {**model.meta, "data": [str(other)]}
    trained_elsewhere = model.save(tmp_path / "elsewhere.pt")
    out = tmp_path / "dev.json"
    assert main(["--data", str(data), "--fit-data", str(other), "--split", "dev", "--models", "cv,kf,here,away",
                 "--checkpoint", f"here={trained_here}", "--checkpoint", f"away={trained_elsewhere}",
                 "--samples", "2", "--seed", "0", "--json", str(out), "--no-progress"]) == 0
    r = json.loads(out.read_text())
    assert r["split"] == "dev" and "test block untouched" in r["split_note"]
    assert r["n_windows"] == len(parts["train"]) + len(parts["val"])
    assert "not held out" in " ".join(r["models"]["here"]["split_warning"]) and "p.npz" in r["models"]["here"]["split_warning"][0]
    assert "split_warning" not in r["models"]["away"]
    assert "train+val: " in capsys.readouterr().out


def test_too_few_samples_for_an_ensemble_or_an_unwritable_json_is_one_line_and_nothing_written(tmp_path, capsys):
    from tests.test_model import _fitted

    data = save_platoons(cv_platoons(n=6, frames=100), tmp_path / "p.npz")
    model, _ = _fitted()
    a, b = model.save(tmp_path / "a.pt"), model.save(tmp_path / "b.pt")
    out = tmp_path / "out" / "r.json"
    base = ["--data", str(data), "--split", "all", "--models", "cv,ens", "--checkpoint", f"ens={a}+{b}", "--no-progress"]
    assert main([*base, "--samples", "1", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --samples 1: ens shares its samples among its 2 members; give --samples 2 or more"]
    assert not out.parent.exists()
    (tmp_path / "file").write_text("")
    assert main([*base, "--samples", "2", "--json", str(tmp_path / "file" / "r.json")]) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == (f"error: --json {tmp_path / 'file' / 'r.json'}: cannot write under "
                                    f"{tmp_path / 'file'} ({tmp_path / 'file'} is not a folder)")
    assert captured.out == ""  # refused before anything was loaded or scored
    assert main(["--data", str(data), "--split", "all", "--models", "cv,crossfusor-ngsim", "--samples", "2",
                 "--no-progress"]) == 2  # a shipped ensemble: refused before the data is read
    captured = capsys.readouterr()
    assert captured.err.strip() == ("error: --samples 2: crossfusor-ngsim shares its samples among its 6 members; "
                                    "give --samples 6 or more") and captured.out == ""


def test_a_model_trained_on_no_perturbed_histories_is_named_when_scored_on_raw_rows(tmp_path, capsys):
    """On raw NGSIM rows, a checkpoint none of whose members' training record names perturbed
    histories (the env's default) is named as reading their noise as motion; one trained with
    noise is not, nor an ensemble with such a member, nor any model on a source that is not raw
    rows, or on raw rows filtered."""
    from tests.synth import platoon_rows, write_release
    from tests.test_model import _fitted

    raw = write_release(tmp_path / "raw.txt", platoon_rows(120))
    smooth = save_platoons(cv_platoons(n=6, frames=100), tmp_path / "p.npz")
    model, _ = _fitted()
    base = {"split": "test", "split_scheme": "time-blocks", "speed": "causal"}
    model.meta = base
    clean = model.save(tmp_path / "clean.pt")
    model.meta = {**base, "augment": {"noise_m": 0.12, "share": 0.5}}
    noisy = model.save(tmp_path / "noisy.pt")
    model.meta = {**base, "augment": {"recorded_noise": str(raw), "share": 0.5}}
    recorded = model.save(tmp_path / "recorded.pt")
    ckpts = ["--checkpoint", f"clean={clean}", "--checkpoint", f"noisy={noisy}", "--checkpoint", f"rec={recorded}",
             "--checkpoint", f"mixed={clean}+{noisy}", "--checkpoint", f"cleans={clean}+{clean}"]
    for data, flags, warned in ((raw, [], True), (smooth, [], False), (raw, ["--input-filter", "causal:5"], False)):
        out = tmp_path / f"{data.stem}{len(flags)}.json"
        assert main(["--data", str(data), "--split", "all", "--models", "cv,clean,noisy,rec,mixed,cleans", *ckpts,
                     *flags, "--samples", "4", "--seed", "0", "--json", str(out), "--no-progress"]) == 0
        models = json.loads(out.read_text())["models"]
        assert ("raw_warning" in models["clean"]) == warned and ("raw_warning" in models["cleans"]) == warned
        assert not any("raw_warning" in models[m] for m in ("noisy", "rec", "mixed", "cv"))
        err = capsys.readouterr().err
        assert ("clean: its training record names no histories perturbed" in err) == warned
        if warned:
            assert "raw.txt" in models["clean"]["raw_warning"]


def test_of_the_shipped_forecasters_only_the_envs_default_is_named_on_raw_rows():
    """The env's default was trained on no perturbed histories; every member of crossfusor-ngsim
    and the regressor was."""
    from types import SimpleNamespace

    import torch

    from crossfusor.evaluation.benchmark import raw_warning
    from crossfusor.registry import SHIPPED

    raw = SimpleNamespace(sources={"us101.txt": {"raw": True}})
    for key, shipped in SHIPPED.items():
        metas = [torch.load(p, map_location="cpu", weights_only=True)["meta"] for p in shipped.paths]
        assert (raw_warning(metas, raw) is not None) == (key == "mixed"), key


def test_benchmark_sampler_spec_with_a_centre(tmp_path, capsys):
    """`NAME:ddimN+mu` centres the samples on the prior mean, and the output says so."""
    from tests.test_model import _fitted

    model, _ = _fitted()
    ckpt = model.save(tmp_path / "m.pt")
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    out = tmp_path / "r.json"
    assert main(["--data", str(data), "--models", "m:ddim2+mu,m:ddim2", "--checkpoint", f"m={ckpt}",
                 "--samples", "3", "--json", str(out), "--no-progress"]) == 0
    r = json.loads(out.read_text())["models"]
    assert r["m:ddim2+mu"]["sampler"] == "ddim, 2 steps, centred on mu"
    assert r["m:ddim2"]["sampler"] == "ddim, 2 steps"
    assert r["m:ddim2+mu"]["rmse"] != r["m:ddim2"]["rmse"]
    assert main(["--data", str(data), "--models", "m:ddim2+mean", "--checkpoint", f"m={ckpt}",
                 "--no-progress"]) == 2
    assert "+mu or +samples" in capsys.readouterr().err


@pytest.mark.parametrize("flags, fragment", [
    (["--stride", "0"], "--stride must be >= 1, got 0"),
    (["--samples", "0"], "--samples must be >= 1, got 0"),
    (["--models", "crossfusor:ddim0"], "--models crossfusor:ddim0: sampler spec ddimN needs N >= 1 steps"),
    (["--models", "crossfusor:ddim500"], "--models crossfusor:ddim500: sampler_steps must be in 1..200, got 500"),
    (["--plot", "{out}/r.jpgx"], "--plot {out}/r.jpgx: the file must end in one of .png, .pdf, .svg, .jpg"),
    (["--max-test-windows", "0"], "--max-test-windows must be >= 1, got 0"),
    (["--smooth", "-3"], "--smooth must be >= 0, got -3"),
    (["--perturb", "blur:3"], "--perturb: perturbation 'blur:3': expected noise:M, noise:A-B, length:M, smooth:A, assume-length:L, no-follower, noisy-future or recorded-noise:FILE"),
    (["--device", "bogus"], "--device must be auto, cpu, cuda or cuda:N, got 'bogus'"),
    (["--by-speed", "5,2"], "--by-speed: '5,2' must be rising numbers >= 0"),
    (["--online-window", "100,many"], "--online-window takes whole numbers joined by ',', got '100,many'"),
    (["--online-window", "50", "--online-min", "60"], "--online-window 50 is below --online-min 60: a band of the latest 50 outcomes needs --online-min 50 or less"),
    (["--online-window", "50"], "--online-window 50 is below --online-min 100"),
    (["--online-window", "300,300"], "--online-window names a size twice: '300,300'"),
    (["--online-window", "0,300"], "--online-window 0: window must be >= 1 outcome, got 0"),
    (["--online-min", "5"], "--online-min 5: a 0.9 band's conformal quantile needs at least 9 outcomes"),
    (["--online-window", "0", "--online-min", "5"], "--online-min 5: a 0.9 band's conformal quantile needs at least 9"),
    (["--online-window", "5"], "--online-window 5 is below the 9 outcomes a 0.9 band needs"),
    (["--online-plot", "{out}/o.png", "--samples", "1"], "--online-plot draws a sampling model's band: give --samples 2 or more, got 1"),
    (["--online-plot", "{out}/o.txt"], "--online-plot {out}/o.txt: the file must end in one of .png"),
    (["--online-plot", "{out}/o.png", "--online-window", "0"], "--online-plot draws the band recalibrated online: give --online-window N, not 0"),
    (["--models", "cv", "--online-plot", "{out}/o.png"], "--online-plot needs a sampling model among --models cv"),
    (["--models", "cv,ca", "--online-blend", "idm"], "--online-blend idm: not among --models cv,ca"),
    (["--models", "cv,idm", "--online-blend", "idm"], "--online-blend idm: no other model but cv among --models cv,idm to lean toward it"),
    (["--models", "ca,idm", "--online-blend", "idm", "--online-window", "0"], "--online-blend fits its weights on the latest outcomes: give --online-window N, not 0"),
    (["--models", "ca,idm", "--online-blend", "idm", "--online-blend-cold", "1.5"], "--online-blend-cold 1.5: a weight must be in [0, 1]"),
    (["--models", "ca,idm", "--online-blend", "idm", "--online-blend-cold", "nan"], "--online-blend-cold nan: a weight must be in [0, 1]"),
    (["--models", "ca,idm", "--online-blend-cold", "1"], "--online-blend-cold sets the weight of --online-blend while cold: give --online-blend MODEL too"),
    (["--bootstrap", "5"], "--bootstrap 5: give 0 (no bootstrap) or at least 20 draws"),
    (["--bootstrap", "20", "--bootstrap-by", "time:0"], "--bootstrap-by time:0: give platoon, or time:S with S seconds of at least one frame (0.1 s"),
    (["--bootstrap", "20", "--bootstrap-by", "time:0.05"], "--bootstrap-by time:0.05: give platoon, or time:S"),
    (["--bootstrap", "20", "--bootstrap-by", "lane"], "--bootstrap-by lane: give platoon, or time:S"),
    (["--bootstrap", "20", "--bootstrap-by", "time:inf"], "--bootstrap-by time:inf: give platoon, or time:S"),
    (["--bootstrap-by", "time:60"], "--bootstrap-by time:60 needs --bootstrap N (N >= 20)"),
    (["--split", "dev"], "--split dev scores the train block of --data: fit the learned baselines on other data with --fit-data"),
])
def test_a_bad_flag_is_one_line_with_exit_code_2_and_nothing_written(tmp_path, capsys, flags, fragment):
    data = save_platoons(cv_platoons(n=5), tmp_path / "p.npz")
    out = tmp_path / "out"
    flags = [f.format(out=out) for f in flags]
    assert main(["--data", str(data), *flags, "--json", str(out / "r.json"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert fragment.format(out=out) in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: ") and not out.exists()


def test_the_help_names_the_command_it_was_run_as(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["crossfusor-benchmark"])
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0 and capsys.readouterr().out.startswith("usage: crossfusor-benchmark ")


@pytest.mark.parametrize("script", ["tables", "acc_table", "online_rule"])
def test_the_table_scripts_print_usage_and_refuse_a_missing_file_in_one_line(script, tmp_path, capsys,
                                                                            monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    main = importlib.import_module(script).main
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0 and "usage:" in capsys.readouterr().out
    assert main([str(tmp_path / "gone.json")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == [f"error: {tmp_path / 'gone.json'}: no such file"]
    (tmp_path / "bad.json").write_text("{not json")
    assert main([str(tmp_path / "bad.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {tmp_path / 'bad.json'}: not a readable JSON file"), err


def _rule_file(path, ratios, split="val", checkpoints=None):
    """A benchmark --json file with one source, "src-a", and the models' RMSE / CV there
    (`checkpoints`: the files each model was scored from, as the benchmark records them)."""
    models = {m: {"by_source": {"data/src-a": {"rmse_ratio_cv": r}, "data/src-b": {"rmse_ratio_cv": [1.0] * len(r)}}}
              for m, r in ratios.items()}
    for m, entries in (checkpoints or {}).items():
        models[m]["checkpoints"] = entries
    path.write_text(json.dumps({"split": split, "models": models}))
    return path


def _scored(path, digest=True):
    import hashlib

    from crossfusor.checkpoint import forecast_digest

    entry = {"path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    return [{**entry, "forecast_sha256": forecast_digest(path)} if digest else entry]


def test_the_forecaster_shipping_rule_averages_views_and_copies_only_a_winner(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    main = importlib.import_module("ship_forecaster").main
    from tests.test_model import _fitted

    model, _ = _fitted()
    ckpt, dest = model.save(tmp_path / "new.pt"), tmp_path / "shipped.pt"
    scored = {"new": _scored(ckpt)}
    one = _rule_file(tmp_path / "one.json", {"new": [0.5, 0.7], "old": [0.6, 0.6]}, checkpoints=scored)  # 0.6, 0.6
    two = _rule_file(tmp_path / "two.json", {"new": [0.8, 0.8], "old": [0.9, 0.7]}, checkpoints=scored)  # 0.8, 0.8
    dest.write_bytes(b"old")
    views = ["--view", f"{one}:src-a", "--view", f"{two}:src-a", "--candidate", "new", "--incumbent", "old"]
    assert main(views + ["--ship", str(ckpt), str(dest)]) == 0  # a tie: the incumbent stays
    assert "old stays (new does not beat it)" in capsys.readouterr().out and dest.read_bytes() == b"old"
    _rule_file(two, {"new": [0.8, 0.78], "old": [0.9, 0.7]}, checkpoints=scored)
    # what ships must make the forecasts the views scored: another model is refused ...
    other = _fitted(embed=8)[0].save(tmp_path / "other.pt")
    assert main(views + ["--ship", str(other), str(dest)]) == 2
    assert "does not make the forecasts the views scored" in capsys.readouterr().err and dest.read_bytes() == b"old"
    # ... a copy given only a spread calibration is not
    model.spread_scale = {"ddim10": [2.0] * 50}
    banded = model.save(tmp_path / "banded.pt")
    assert main(views + ["--ship", str(banded), str(dest)]) == 0
    out = capsys.readouterr().out
    assert "rule score (mean RMSE / CV over horizons and views): new 0.695, old 0.700: new replaces old" in out
    assert "| new | two.json:src-a | 0.800 | 0.780 | 0.790 |" in out
    assert dest.read_bytes() == banded.read_bytes()
    # a view that records no digest is checked through the file it names, while that is unchanged
    _rule_file(one, {"new": [0.5, 0.7], "old": [0.6, 0.6]}, checkpoints={"new": _scored(ckpt, digest=False)})
    assert main(views + ["--ship", str(banded), str(dest)]) == 0
    capsys.readouterr()
    model.save(ckpt)  # the same forecasts, other bytes
    assert main(views + ["--ship", str(banded), str(dest)]) == 2
    assert "gone or has changed since" in capsys.readouterr().err
    _rule_file(one, {"new": [0.5, 0.7], "old": [0.6, 0.6]})  # nothing recorded
    assert main(views + ["--ship", str(banded), str(dest)]) == 2
    assert "was not scored from a checkpoint file (none recorded)" in capsys.readouterr().err
    # an ensemble ships as its members, in any order, each onto the file in its place
    ens = {"new": _scored(ckpt) + _scored(other)}
    _rule_file(one, {"new": [0.5, 0.7], "old": [0.6, 0.6]}, checkpoints=ens)
    _rule_file(two, {"new": [0.8, 0.78], "old": [0.9, 0.7]}, checkpoints=ens)
    dest_b = tmp_path / "shipped-b.pt"
    assert main(views + ["--ship", f"{other}+{banded}", f"{dest}+{dest_b}"]) == 0
    assert f"copied {other} -> {dest}" in capsys.readouterr().out
    assert dest.read_bytes() == other.read_bytes() and dest_b.read_bytes() == banded.read_bytes()
    dest.write_bytes(b"old")
    twin = tmp_path / "twin.pt"  # the other member twice over: not the members scored
    twin.write_bytes(other.read_bytes())
    assert main(views + ["--ship", f"{other}+{twin}", f"{dest}+{dest_b}"]) == 2
    assert "other weights, statistics, centre or members" in capsys.readouterr().err and dest.read_bytes() == b"old"
    assert main(views + ["--ship", f"{other}+{banded}", str(dest)]) == 2
    assert "--ship: 2 files to copy" in capsys.readouterr().err and dest.read_bytes() == b"old"
    for bad in (f"{dest}+{dest}", f"{dest}+"):
        assert main(views + ["--ship", f"{other}+{banded}", bad]) == 2
        assert "every file named once, none empty" in capsys.readouterr().err and dest.read_bytes() == b"old"
    for flags, fragment in ((["--view", f"{one}:src"], "'src' names 2 of its sources"),
                            (["--view", f"{one}:src-c"], "'src-c' names 0 of its sources"),
                            (["--view", str(one)], "expected FILE:SOURCE"),
                            (["--view", f"{tmp_path / 'gone.json'}:src-a"], "gone.json: no such file")):
        assert main(flags + ["--candidate", "new", "--incumbent", "old"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and fragment in err[0], err
    assert main(["--view", f"{one}:src-a", "--candidate", "newer", "--incumbent", "old"]) == 2
    assert "no model 'newer' (it has new, old)" in capsys.readouterr().err
    assert main(views + ["--ship", str(tmp_path / "none.pt"), str(dest)]) == 2
    assert "--ship:" in capsys.readouterr().err and dest.read_bytes() == b"old"
    assert main(views + ["--ship", str(ckpt), str(tmp_path / "gone" / "x.pt")]) == 2
    assert "no folder" in capsys.readouterr().err
    test = _rule_file(tmp_path / "test.json", {"new": [0.1, 0.1], "old": [0.9, 0.9]}, split="test")
    assert main(["--view", f"{test}:src-a", "--candidate", "new", "--incumbent", "old"]) == 2
    assert "scored on the 'test' part; a rule reads val" in capsys.readouterr().err
    _rule_file(two, {"new": [0.8, None], "old": [0.9, 0.7]})  # CV exact at a horizon
    assert main(views) == 2 and "not a number at some horizon" in capsys.readouterr().err
    _rule_file(two, {"new": [0.8, 0.8, 0.8], "old": [0.9, 0.7, 0.7]})
    assert main(views) == 2 and "different horizons" in capsys.readouterr().err


def test_the_shipping_rule_can_also_ask_the_candidate_to_lead_a_baseline_at_every_horizon(tmp_path, capsys,
                                                                                         monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    main = importlib.import_module("ship_forecaster").main
    one = _rule_file(tmp_path / "one.json", {"new": [0.5, 0.7], "old": [0.6, 0.8], "base": [0.6, 0.65]})
    rule = ["--view", f"{one}:src-a", "--candidate", "new", "--incumbent", "old"]
    assert main(rule) == 0 and "new replaces old" in capsys.readouterr().out  # the score alone: it wins
    assert main(rule + ["--ahead-of", f"{one}:src-a:base"]) == 0  # behind base at h2: it does not
    out = capsys.readouterr().out
    assert "ahead of base on one.json:src-a at every horizon: no, not at h2 (0.500 / 0.600, 0.700 / 0.650)" in out
    assert "(and the conditions above): old stays (new does not beat it)" in out
    assert main(rule + ["--ahead-of", f"{one}:src-b:base"]) == 0  # on src-b every model is 1.0: a tie is not ahead
    assert "no, not at h1, h2" in capsys.readouterr().out
    _rule_file(one, {"new": [0.5, 0.6], "old": [0.6, 0.8], "base": [0.6, 0.65]})
    assert main(rule + ["--ahead-of", f"{one}:src-a:base"]) == 0
    out = capsys.readouterr().out
    assert "at every horizon: yes" in out and "new replaces old" in out
    # a model named with its sampler, as the benchmark names it
    _rule_file(one, {"new": [0.5, 0.6], "old": [0.6, 0.8], "base:ddim10+mu": [0.4, 0.9]})
    assert main(rule + ["--ahead-of", f"{one}:src-a:base:ddim10+mu"]) == 0
    assert "ahead of base:ddim10+mu on one.json:src-a at every horizon: no, not at h1" in capsys.readouterr().out
    three = _rule_file(tmp_path / "three.json", {"new": [0.5, 0.6, 0.6], "base": [0.9, 0.9, 0.9]})
    for flag, fragment in ((f"{one}:src-a", "expected FILE.json:SOURCE:MODEL"), (f"{one}::base", "expected"),
                           (f"{one}:src-a:gru", "no model 'gru'"),
                           (f"{three}:src-a:base", "other horizons than the views'")):
        assert main(rule + ["--ahead-of", flag]) == 2
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and fragment in err, err


def test_the_horizon_rule_compares_seed_means_view_by_view(tmp_path, capsys, monkeypatch):
    """Each recipe is its seeds' mean; --lower counts horizons, --mean-lower bounds the mean over them,
    --within bounds the worst one."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    main = importlib.import_module("horizon_rule").main
    _rule_file(tmp_path / "new-far.json", {"s0": [0.5, 0.9, 0.7], "s1": [0.7, 0.9, 0.9]})  # mean 0.6 0.9 0.8
    _rule_file(tmp_path / "old-far.json", {"i0": [0.7, 0.8, 0.9], "i1": [0.7, 0.8, 0.9]})
    _rule_file(tmp_path / "new-near.json", {"s0": [0.5, 0.5, 0.5], "s1": [0.54, 0.5, 0.5]})  # 0.52 at 1 s
    _rule_file(tmp_path / "old-near.json", {"i0": [0.5, 0.5, 0.5], "i1": [0.5, 0.5, 0.5]})
    new, old = str(tmp_path / "new-VIEW.json"), str(tmp_path / "old-VIEW.json")
    sides = ["--candidate", f"{new}:s0", "--candidate", f"{new}:s1",
             "--incumbent", f"{old}:i0", "--incumbent", f"{old}:i1"]
    assert main(sides + ["--lower", "2", "far:src-a", "--within", "0.03", "near:src-a"]) == 0
    out = capsys.readouterr().out
    assert "| **candidate, mean of 2** | 0.600 | 0.900 | 0.800 |" in out
    assert "| candidate - incumbent | -0.100 | +0.100 | -0.100 |" in out
    assert "lower at 2 of 3 horizons, 2 needed: met" in out
    assert "most above the incumbent: +0.020 of CV, 0.03 allowed: met" in out
    assert out.rstrip().endswith("the candidate passes: it replaces the incumbent")
    # seed 0 alone is within 0.01 near; the mean of both is not
    assert main(sides[:2] + sides[4:] + ["--within", "0.01", "near:src-a"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("the candidate passes: it replaces the incumbent")
    assert main(sides + ["--lower", "2", "far:src-a", "--within", "0.01", "near:src-a"]) == 0
    out = capsys.readouterr().out
    assert "0.01 allowed: not met" in out and out.rstrip().endswith("the candidate fails: the incumbent stays")
    assert main(sides + ["--lower", "3", "far:src-a"]) == 0
    assert "lower at 2 of 3 horizons, 3 needed: not met" in capsys.readouterr().out
    # --mean-lower: far's means are 0.7667 against 0.8000 (0.0333 lower), near's 0.5067 against 0.5
    assert main(sides + ["--mean-lower", "0.03", "far:src-a"]) == 0
    out = capsys.readouterr().out
    assert "mean over the horizons 0.7667 against 0.8000, lower by +0.0333, 0.03 needed: met" in out
    assert out.rstrip().endswith("the candidate passes: it replaces the incumbent")
    assert main(sides + ["--mean-lower", "0.04", "far:src-a"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("the candidate fails: the incumbent stays")
    assert main(sides + ["--mean-lower", "0", "near:src-a"]) == 0
    out = capsys.readouterr().out
    assert "lower by -0.0067, 0 needed: not met" in out and out.rstrip().endswith("the incumbent stays")
    # a model named with its sampler keeps its colon
    _rule_file(tmp_path / "new-samp.json", {"s0:ddim10+mu": [0.5, 0.5, 0.5]})
    _rule_file(tmp_path / "old-samp.json", {"i0:ddim10+mu": [0.6, 0.6, 0.6]})
    assert main(["--candidate", f"{new}:s0:ddim10+mu", "--incumbent", f"{old}:i0:ddim10+mu",
                 "--lower", "3", "samp:src-a"]) == 0
    out = capsys.readouterr().out
    assert "| candidate: new-samp.json:s0:ddim10+mu | 0.500 | 0.500 | 0.500 |" in out
    assert out.rstrip().endswith("the candidate passes: it replaces the incumbent")
    # what it refuses, each in one line before printing anything
    bad = tmp_path / "old-odd.json"
    _rule_file(bad, {"i0": [0.5] * 3, "i1": [0.5] * 3})
    bad.write_text(json.dumps({**json.loads(bad.read_text()), "n_windows": 7}))
    _rule_file(tmp_path / "new-odd.json", {"s0": [0.5] * 3, "s1": [0.5] * 3})
    for args, says in [
        (["--lower", "2", "odd:src-a"], f"{bad}: scored other windows than {tmp_path / 'new-odd.json'} "
                                        "(n_windows None against 7)"),
        (["--lower", "4", "far:src-a"], "--lower 4: more than the 3 horizons"),
        (["--lower", "0", "far:src-a"], "--lower '0': must be 1 or more"),
        (["--within", "x", "far:src-a"], "--within 'x': not a number"),
        (["--lower", "2", "far"], "--lower 'far': expected NAME:SOURCE"),
        (["--lower", "2", "gone:src-a"], f"{tmp_path / 'new-gone.json'}: no such file"),
        (["--lower", "2", "far:src-c"], "'src-c' names 0 of its sources"),
        (["--mean-lower", "-0.1", "far:src-a"], "--mean-lower '-0.1': must be 0 or more"),
        ([], "no rule: give --lower K NAME:SOURCE, --mean-lower M NAME:SOURCE or --within M NAME:SOURCE"),
    ]:
        assert main(sides + args) == 2, args
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and says in err, (args, err)
    for member, says in [(f"{tmp_path / 'new-far.json'}:s0", "the file's name must hold VIEW"),
                         (f"{new}:s9", "no model 's9'"), (f"{new}:s1", "a member is named twice"),
                         (f"{new}", "expected FILE.json:MODEL"), (f"{new}:", "expected FILE.json:MODEL")]:
        given = ["--candidate", f"{new}:s1", "--candidate", member] + sides[4:]
        assert main(given + ["--lower", "1", "far:src-a"]) == 2
        assert says in capsys.readouterr().err, member


def test_the_json_names_each_checkpoint_it_scored_and_its_hash(tmp_path):
    import hashlib

    from crossfusor.checkpoint import forecast_digest
    from crossfusor.registry import PRETRAINED_DIR
    from tests.test_model import _fitted

    model, _ = _fitted()
    ckpt = model.save(tmp_path / "m.pt")
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    out = tmp_path / "r.json"
    assert main(["--data", str(data), "--models", "cv,mine,regressor-ngsim", "--checkpoint", f"mine={ckpt}",
                 "--split", "all", "--samples", "2", "--seed", "0", "--json", str(out), "--no-progress"]) == 0
    models = json.loads(out.read_text())["models"]
    assert "checkpoints" not in models["cv"]
    shipped = PRETRAINED_DIR / "regressor-ngsim.pt"
    here = Path.cwd().resolve()  # a file under the working directory is recorded relative to it
    for name, path, shown in (("mine", ckpt, str(ckpt)), ("regressor-ngsim", shipped, str(
            shipped.resolve().relative_to(here)) if shipped.resolve().is_relative_to(here) else str(shipped))):
        assert models[name]["checkpoints"] == [{"path": shown,
                                                "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                                                "forecast_sha256": forecast_digest(path)}]
    # the digest follows the forecasts: the weights and the statistics, not a spread calibration
    model.spread_scale = {"ddim10": [2.0] * 50}
    assert forecast_digest(model.save(tmp_path / "banded.pt")) == forecast_digest(ckpt)
    model.stats = {**model.stats, "resid_std": [2 * s for s in model.stats["resid_std"]]}
    assert forecast_digest(model.save(tmp_path / "rescaled.pt")) != forecast_digest(ckpt)


def test_an_ensemble_scored_with_too_few_samples_for_its_bands_says_so(tmp_path, capsys):
    from tests.test_model import _fitted

    paths = [_fitted()[0].save(tmp_path / f"m{k}.pt") for k in range(2)]
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    run = ["--data", str(data), "--models", "cv,ens", "--checkpoint", f"ens={paths[0]}+{paths[1]}",
           "--split", "all", "--seed", "0", "--no-progress"]
    for samples, warned in (("3", True), ("4", False)):
        out = tmp_path / f"r{samples}.json"
        assert main(run + ["--samples", samples, "--json", str(out)]) == 0
        err = capsys.readouterr().err
        entry = json.loads(out.read_text())["models"]["ens"]
        assert ("band_warning" in entry) == warned
        assert ("warning: ens: 3 samples among 2 members: under 2 a member" in err) == warned


def test_a_band_scored_with_fewer_samples_than_it_was_fitted_at_says_so(tmp_path, capsys):
    """a model, or an ensemble's pool, whose band was fitted at 6 samples warns when scored
    at fewer (its band is narrower than calibrated), and not at 6 or more; without --samples
    it is scored at 6, and a sampler it has no band for at 20."""
    from crossfusor.diffusion.calibration import main as calibrate_main
    from tests.test_model import _fitted

    paths = [_fitted()[0].save(tmp_path / f"m{k}.pt") for k in range(2)]
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    for ckpt in (str(paths[0]), f"{paths[0]}+{paths[1]}"):
        assert calibrate_main(["--checkpoint", ckpt, "--data", str(data), "--samplers", "ddim10",
                               "--samples", "6", "--windows", "50"]) == 0
        capsys.readouterr()
        for samples, warned in (("4", True), ("6", False)):
            out = tmp_path / "r.json"
            assert main(["--data", str(data), "--models", "cv,mine:ddim10", "--checkpoint", f"mine={ckpt}",
                         "--split", "all", "--seed", "0", "--no-progress", "--samples", samples,
                         "--json", str(out)]) == 0
            err = capsys.readouterr().err
            entry = json.loads(out.read_text())["models"]["mine:ddim10"]
            assert ("band_warning" in entry) == warned, (ckpt, samples)
            assert ("warning: mine:ddim10: 4 samples, fewer than the 6 its 90% band was fitted at" in err) == warned
        out = tmp_path / "d.json"  # without --samples: the count the band was fitted at
        assert main(["--data", str(data), "--models", "cv,mine:ddim10,mine:ddim2", "--checkpoint", f"mine={ckpt}",
                     "--split", "all", "--seed", "0", "--no-progress", "--json", str(out)]) == 0
        models = json.loads(out.read_text())["models"]
        assert models["mine:ddim10"]["samples"] == 6 and "band_warning" not in models["mine:ddim10"]
        assert models["mine:ddim2"]["samples"] == 20  # a sampler without a record of its own
    # the pool at 3: fewer than fitted and under 2 a member, both said in one entry
    assert main(["--data", str(data), "--models", "cv,mine:ddim10", "--checkpoint", f"mine={ckpt}", "--split", "all",
                 "--seed", "0", "--no-progress", "--samples", "3", "--json", str(out)]) == 0
    said = json.loads(out.read_text())["models"]["mine:ddim10"]["band_warning"].split("; ")
    assert [s.split(":")[0] for s in said] == ["3 samples, fewer than the 6 its 90% band was fitted at",
                                               "3 samples among 2 members"]
    err = capsys.readouterr().err.splitlines()
    assert len([line for line in err if line.startswith("warning: mine:ddim10: 3 samples")]) == 2


def test_a_sampling_model_gets_its_band_recalibrated_online_per_window_size(tmp_path, capsys):
    from tests.test_model import _fitted

    ckpt = _fitted()[0].save(tmp_path / "m.pt")
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    run = ["--data", str(data), "--models", "cv,m", "--checkpoint", f"m={ckpt}", "--split", "all",
           "--samples", "4", "--seed", "0", "--no-progress"]
    out = tmp_path / "r.json"
    png = tmp_path / "online.png"
    assert main(run + ["--online-window", "10,40", "--online-min", "10", "--json", str(out),
                       "--online-plot", str(png)]) == 0
    assert "| m | 10 |" in capsys.readouterr().out and png.stat().st_size > 10_000
    few = save_platoons(cv_platoons(n=5), tmp_path / "few.npz")  # a stream shorter than the trailing mean
    assert main([*run[:1], str(few), *run[2:], "--online-window", "10", "--online-min", "10",
                 "--online-plot", str(tmp_path / "few.png")]) == 0
    assert (tmp_path / "few.png").stat().st_size > 10_000
    r = json.loads(out.read_text())["models"]
    assert "online_band" not in r["cv"]
    sizes = r["m"]["online_band"]
    assert [o["window"] for o in sizes] == [10, 40] and all(o["min_outcomes"] == 10 for o in sizes)
    for o in sizes + r["m"]["by_source"]["synthetic"]["online_band"]:
        assert all(0 <= c <= 1 for c in o["coverage90"]) and all(0 < w <= 1 for w in o["warm"])
        assert o["factor"] != [1.0] * 5  # past the offline band
    assert main(run + ["--online-window", "0", "--json", str(out)]) == 0
    assert "online_band" not in json.loads(out.read_text())["models"]["m"]


def test_every_other_model_is_leaned_online_toward_the_named_one(tmp_path, capsys):
    from tests.test_model import _fitted

    ckpt = _fitted()[0].save(tmp_path / "m.pt")
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    out = tmp_path / "r.json"
    run = ["--data", str(data), "--models", "cv,ca,m,kf", "--checkpoint", f"m={ckpt}", "--split", "all",
           "--samples", "4", "--seed", "0", "--no-progress", "--online-blend", "kf", "--json", str(out)]
    assert main(run + ["--online-window", "10", "--online-min", "10"]) == 0
    assert "| leaning on kf online (latest 10) |" in capsys.readouterr().out
    r = json.loads(out.read_text())["models"]
    assert not {"cv", "kf"} & {n for n, e in r.items() if "online_blend" in e}
    for name in ("ca", "m"):
        for o in (r[name]["online_blend"], r[name]["by_source"]["synthetic"]["online_blend"]):
            assert o["with"] == "kf" and o["window"] == 10 and o["min_outcomes"] == 10 and o["cold_weight"] == 0.0
            assert all(0 <= w <= 1 for w in o["weight"]) and all(0 < w <= 1 for w in o["warm"])
            assert len(o["rmse_ratio_cv"]) == 5
    # on constant-velocity platoons the Kalman filter is exact: a warm blend leans on it and gains
    blend = r["m"]["online_blend"]
    assert all(w > 0.8 * warm for w, warm in zip(blend["weight"], blend["warm"]))
    assert all(b < 0.5 * a for a, b in zip(r["m"]["rmse"], blend["rmse"]))
    assert "online_coverage90" in r["m"]["online_blend"] and "online_coverage90" not in r["ca"]["online_blend"]
    # with two sources and --by-speed, the blend is split per source and per speed bin: the parts add
    # up to the whole, in errors and in weights, and each part's ratio is to CV's on the same windows
    other = save_platoons(PlatoonSet([dataclasses.replace(p, source="other") for p in cv_platoons(n=20, seed=3)]),
                          tmp_path / "q.npz")
    assert main(run + ["--data", str(other), "--online-window", "10", "--online-min", "10", "--by-speed", "15",
                       "--perturb", "noise:0.3"]) == 0  # noisy histories: CV is no longer exact
    assert "| leaning on kf online (latest 10) |" in capsys.readouterr().out.split("study vehicle's speed [15, inf)")[1]
    res = json.loads(out.read_text())
    m, cv = res["models"]["m"], res["models"]["cv"]
    views = [(m, cv, res["n_windows"], m["by_source"])]
    views += [(m, cv, res["n_windows"], m["by_speed"])]
    views += [(m["by_source"][src], cv["by_source"][src], m["by_source"][src]["n_windows"],
               m["by_source"][src]["by_speed"]) for src in ("other", "synthetic")]
    for whole, cv_whole, total, parts in views:
        n = np.array([p["n_windows"] for p in parts.values()])
        assert n.sum() == total and len(parts) == 2
        pieces = [p["online_blend"] for p in parts.values()]
        pooled = np.sqrt(sum(k * np.square(o["rmse"]) for k, o in zip(n, pieces)) / n.sum())
        np.testing.assert_allclose(pooled, whole["online_blend"]["rmse"], rtol=1e-6)
        np.testing.assert_allclose(sum(k * np.array(o["weight"]) for k, o in zip(n, pieces)) / n.sum(),
                                   whole["online_blend"]["weight"], rtol=1e-6)
        cv_parts = cv_whole["by_speed"] if parts is whole.get("by_speed") else cv_whole["by_source"]
        for label, o in zip(parts, pieces):
            assert min(cv_parts[label]["rmse"]) > 0
            np.testing.assert_allclose(o["rmse_ratio_cv"], np.divide(o["rmse"], cv_parts[label]["rmse"]), rtol=1e-6)
            assert "online_coverage90" in o
    # never warm: every forecast as it was
    assert main(run + ["--online-window", "5000", "--online-min", "5000"]) == 0
    cold = json.loads(out.read_text())["models"]["m"]
    assert cold["online_blend"]["weight"] == [0.0] * 5
    assert cold["online_blend"]["rmse"] == pytest.approx(cold["rmse"], rel=1e-6)
    assert cold["online_blend"]["online_coverage90"] == pytest.approx(cold["online_band"][0]["coverage90"])
    # never warm, the anchor's weight while cold: every forecast is the anchor's
    assert main(run + ["--online-window", "5000", "--online-min", "5000", "--online-blend-cold", "1",
                       "--perturb", "noise:0.3"]) == 0
    assert "| leaning on kf online (latest 5000, weight 1 while cold) |" in capsys.readouterr().out
    res = json.loads(out.read_text())["models"]
    anchored = res["m"]["online_blend"]
    assert anchored["weight"] == [1.0] * 5 and anchored["cold_weight"] == 1.0 and anchored["warm"] == [0.0] * 5
    assert min(res["kf"]["rmse"]) > 0.01 and anchored["rmse"] == pytest.approx(res["kf"]["rmse"], rel=1e-5)


def test_the_bootstrap_gives_every_ratio_an_interval_over_platoons_per_source_and_leaned(tmp_path, capsys):
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")
    other = save_platoons(PlatoonSet([dataclasses.replace(p, source="other") for p in cv_platoons(n=20, seed=3)]),
                          tmp_path / "q.npz")
    out = tmp_path / "r.json"
    run = ["--data", str(data), "--data", str(other), "--models", "cv,ca,kf", "--split", "all", "--seed", "0",
           "--perturb", "noise:0.3", "--no-progress", "--online-blend", "kf", "--online-window", "10",
           "--online-min", "10", "--json", str(out)]
    assert main(run + ["--bootstrap", "100"]) == 0
    text = capsys.readouterr().out
    assert text.count("| RMSE / CV, 90% interval, ") == 3 and "| ca, leaned on kf |" in text
    assert text.count("| paired RMSE ratio, 90% interval, ") == 3 and "| kf / ca |" in text
    assert "| ca leaned / ca |" in text
    r = json.loads(out.read_text())
    for name, m in r["models"].items():
        for part, n in [(m, r["n_platoons"]), (m["by_source"]["synthetic"], 30), (m["by_source"]["other"], 20)]:
            b = part["bootstrap"]
            assert b["resamples"] == 100 and b["unit"] == "platoon" and b["clusters"] == n
            assert name not in b["versus"] and len(b["versus"]) == 3  # every other model, ca leaned among them
            if name != "cv":  # each interval holds the ratio to CV on every window (noisy CV: no zero)
                for (lo, hi), x in zip(b["versus"]["cv"], part["rmse_ratio_cv"]):
                    assert lo <= x <= hi
                lo, hi = b["mean_ratio_cv"]  # the mean over the horizons, as a shipping rule averages them
                assert lo <= np.mean(part["rmse_ratio_cv"]) <= hi and set(b["mean_ratio_cv_less"]) == {
                    "ca", "kf", "ca leaned"} - {name}
    leaned = r["models"]["ca"]["online_blend"]
    for (lo, hi), x in zip(leaned["bootstrap"]["versus"]["cv"], leaned["rmse_ratio_cv"]):
        assert lo <= x <= hi  # the leaned forecast's own interval, not the unleaned one's
    assert all(hi < 1 for _, hi in leaned["bootstrap"]["versus"]["ca"][:2])  # leaning on kf gains here
    assert r["models"]["cv"]["bootstrap"]["versus"]["ca leaned"]
    boots = lambda res: [(m["bootstrap"], m["by_source"]) for m in res["models"].values()]  # noqa: E731
    assert main(run + ["--bootstrap", "100"]) == 0 and boots(json.loads(out.read_text())) == boots(r)  # seeded
    assert main(run) == 0 and "bootstrap" not in json.loads(out.read_text())["models"]["ca"]  # off by default
    assert main(run[2:] + ["--bootstrap", "100"]) == 0  # one source: its figures are the pooled ones
    ca = json.loads(out.read_text())["models"]["ca"]
    assert ca["by_source"]["other"]["bootstrap"] == ca["bootstrap"] and ca["bootstrap"]["clusters"] == 20


def test_the_bootstrap_by_time_draws_blocks_of_each_recordings_clock(tmp_path, capsys):
    """--bootstrap-by time:S: a cluster is every window whose last observed frame falls in one
    S-second block of one recording, whichever platoon it is from; each source keeps its own."""
    data = save_platoons(cv_platoons(n=30), tmp_path / "p.npz")  # platoon i starts at frame 30 i
    other = save_platoons(PlatoonSet([dataclasses.replace(p, source="other") for p in cv_platoons(n=20, seed=3)]),
                          tmp_path / "q.npz")
    out = tmp_path / "r.json"
    run = ["--data", str(data), "--models", "cv,idm,ca", "--split", "all", "--seed", "0", "--perturb", "noise:0.3",
           "--no-progress", "--bootstrap", "100", "--json", str(out)]
    assert main(run + ["--bootstrap-by", "time:3"]) == 0
    text = capsys.readouterr().out
    assert "| RMSE / CV, 90% interval, 32 blocks of 3 s drawn 100 times |" in text
    assert "the same blocks of 3 s are drawn for every model" in text
    b = json.loads(out.read_text())["models"]["ca"]["bootstrap"]
    # last observed frames 30 i + 29 .. 30 i + 69 for i < 30: frames 29 .. 939, blocks of 30 frames
    # from frame 0 (the windows' first frames, 0 .. 910, would make 31)
    assert b["unit"] == "block of 3 s" and b["clusters"] == 939 // 30 + 1
    assert main(run + ["--bootstrap-by", "platoon"]) == 0
    assert json.loads(out.read_text())["models"]["ca"]["bootstrap"]["clusters"] == 30
    assert main(run + ["--bootstrap-by", "time:1000"]) == 0  # one block: the note, no interval
    assert "no bootstrap interval: 1 cluster (block of 1000 s)" in capsys.readouterr().out
    # two sources: each is drawn by its own blocks, and pooled they never share one
    assert main(run[:2] + ["--data", str(other)] + run[2:] + ["--bootstrap-by", "time:3"]) == 0
    ca = json.loads(out.read_text())["models"]["ca"]
    mine, theirs = ca["by_source"]["synthetic"]["bootstrap"], ca["by_source"]["other"]["bootstrap"]
    assert mine["clusters"] == 32 and theirs["clusters"] == (19 * 30 + 69) // 30 + 1
    assert ca["bootstrap"]["clusters"] == 32 + theirs["clusters"] and theirs["unit"] == "block of 3 s"


def test_the_online_band_runs_on_each_windows_own_clock():
    """A window's stream is its source and recording; its origin the recording's frame of its last
    observed position, so its future's first frame is the next one of that clock."""
    import dataclasses

    from crossfusor.data.windows import HIST, make_windows
    from crossfusor.evaluation.benchmark import window_clock

    a = cv_platoons(n=6, seed=1)
    b = PlatoonSet([dataclasses.replace(p, source="other") for p in cv_platoons(n=4, seed=2)])
    c = PlatoonSet([dataclasses.replace(p, location="later") for p in cv_platoons(n=4, seed=3)])
    platoons = PlatoonSet.concat([a, b, c])
    w = make_windows(platoons, stride=7)
    stream, origin = window_clock(w, platoons)
    # a source's two recordings, and one recording's name in two sources: three streams
    assert len(set(stream)) == 3
    for i in range(0, len(w), 5):
        p = platoons[w.platoon[i]]
        k = origin[i] - p.first_frame  # the platoon's own index of the last observed frame
        assert k == w.start[i] + HIST - 1
        assert w.future[i, 0] == pytest.approx(p.x[1, k + 1] - p.x[1, k], abs=1e-4)


def test_the_online_band_rule_counts_pairs_in_range_and_breaks_a_tie_by_the_distance(tmp_path, capsys,
                                                                                 monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    rule = importlib.import_module("online_rule").main

    def scored(path, online, offline=(0.8,) * 5):
        part = {"coverage90": list(offline),
                "online_band": [{"window": n, "coverage90": c} for n, c in online.items()]}
        path.write_text(json.dumps({"models": {"cv": {"coverage90": None}, "m": {
            "online_band": [{"window": n} for n in online], "by_source": {"data/src-a": part}}}}))
        return path

    a = scored(tmp_path / "a.json", {10: [0.9, 0.9, 0.9, 0.96, 0.96], 20: [0.86, 0.86, 0.86, 0.86, 0.86]})
    b = scored(tmp_path / "b.json", {10: [0.9] * 5, 20: [0.91] * 5}, offline=(0.9,) * 5)
    assert rule([str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "offline band 5; online, last 10: 8 (" in out and "online, last 20: 10 (" in out
    assert out.strip().endswith("chosen: the latest 20 outcomes")
    tie = scored(tmp_path / "t.json", {10: [0.9] * 5, 20: [0.94] * 5})
    assert rule([str(tie)]) == 0 and capsys.readouterr().out.strip().endswith("the latest 10 outcomes")
    other = scored(tmp_path / "o.json", {10: [0.9] * 5})
    assert rule([str(a), str(other)]) == 2
    assert "online band sizes [10], where the others have [10, 20]" in capsys.readouterr().err


def test_target_spread_reports_what_a_frame_shift_weighs(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    main = importlib.import_module("target_spread").main
    from tests.test_model import _fitted

    model, _ = _fitted()
    rs = np.array(model.stats["resid_std"])
    path = model.save(tmp_path / "m.pt")
    assert main([str(path), "--shift-m", "0.2", "--share", "0.25"]) == 0
    out = capsys.readouterr().out
    assert f"adds {0.25 * np.mean((0.2 / rs) ** 2):.2f} to the mean squared standardised target" in out
    assert f"target spread {rs[0] * 1000:.1f} mm at 0.1 s" in out
    assert main([str(tmp_path / "gone.pt")]) == 2
    assert capsys.readouterr().err.strip() == f"error: {tmp_path / 'gone.pt'}: no such file"


def test_the_env_band_script_counts_the_egos_outcomes_and_refuses_bad_flags_before_writing(tmp_path, capsys,
                                                                                          monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    main = importlib.import_module("env_band").main
    out = tmp_path / "band.json"
    for flags, fragment in ((["--predictor", "cv"], "online_window: cv gives one forecast"),
                            (["--episodes", "1"], "--episodes must be >= 2"),
                            (["--min-outcomes", "5"], "--min-outcomes 5 is too few")):
        assert main(flags + ["--json", str(out), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and fragment in err[0], err
        assert not out.exists()
    flags = ["--predictor", "crossfusor", "--episodes", "2", "--duration", "3", "--samples", "4", "--window", "30",
             "--min-outcomes", "10", "--seed", "3", "--json", str(out), "--no-progress"]
    assert main(flags) == 0
    (record,) = json.loads(out.read_text())["records"]
    n, late = record["outcomes"], record["outcomes_second_half"]
    # 3 s episodes: the 1 s outcomes of both come in, none at 5 s, each once
    assert n[0] > late[0] > 0 and n[-1] == 0 and record["inside_shown"][-1] is None
    assert all(0 <= x <= 1 for x in record["inside_shown"][:1] + record["inside_offline"][:1])
    assert record["steps"] == 60 and record["seeds"] == [3, 4]
    assert 0 < record["band_ms_per_step"] < 1e3 * record["wall_s"] / 60  # a part of each step's time
    assert "| crossfusor | online |" in capsys.readouterr().out


def test_the_band_rule_takes_the_band_nearer_85_to_95_percent(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    main = importlib.import_module("band_rule").main

    def result(path, covers, perturb="none", samples=24):
        models = {m: {"samples": samples, "by_source": {"data/src-a": {"coverage90": c},
                                                        "data/src-b": {"coverage90": [0.5] * len(c)}}}
                  for m, c in covers.items()}
        path.write_text(json.dumps({"split": "val", "perturb": perturb, "n_windows": 10, "models": models}))
        return path

    f = result(tmp_path / "r.json", {"band:ddim10+mu": [0.86, 0.88, 0.90], "factors": [0.84, 0.96, 0.90],
                                     "tie": [0.84, 0.90, 0.90]})
    args = ["--candidate", f"{f}:src-a:band:ddim10+mu", "--incumbent", f"{f}:src-a:factors"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "furthest outside 0.85-0.95: 0.000" in out and "furthest outside 0.85-0.95: 0.010" in out
    assert out.strip().endswith("the candidate's band replaces the incumbent's")
    assert main(["--candidate", f"{f}:src-a:tie", "--incumbent", f"{f}:src-a:factors"]) == 0  # 0.010 each
    assert capsys.readouterr().out.strip().endswith("the incumbent's band stays")
    assert main(args + ["--low", "0.80"]) == 0  # inside 0.80-0.95 is 0.86..0.90; factors 0.96 misses by 0.010
    assert capsys.readouterr().out.strip().endswith("the candidate's band replaces the incumbent's")
    other = result(tmp_path / "o.json", {"factors": [0.9] * 3}, perturb="noise:0.12")
    fewer = result(tmp_path / "s.json", {"factors": [0.9] * 3}, samples=12)
    for given, says in (
            (["--candidate", f"{f}:src-a:band:ddim10+mu", "--incumbent", f"{fewer}:src-a:factors"],
             "the two bands were scored at other sample counts (24 against 12)"),
            (["--candidate", f"{f}:src-a:band:ddim10+mu", "--incumbent", f"{other}:src-a:factors"],
             "the two bands scored other windows (perturb: 'none' against 'noise:0.12')"),
            (["--candidate", f"{f}:src:band:ddim10+mu", "--incumbent", f"{f}:src-a:factors"], "'src' names 2 of its sources"),
            (["--candidate", f"{f}:src-a:gone", "--incumbent", f"{f}:src-a:factors"], "no model 'gone'"),
            (["--candidate", f"{f}:src-a", "--incumbent", f"{f}:src-a:factors"], "expected FILE.json:SOURCE:MODEL"),
            (args + ["--low", "0.96"], "need 0 <= low < high <= 1"),
            (["--candidate", f"{tmp_path / 'gone.json'}:src-a:band", "--incumbent", f"{f}:src-a:factors"], "no such file")):
        assert main(given) == 2, given
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and says in err, (given, err)
