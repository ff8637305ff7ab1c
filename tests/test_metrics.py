from __future__ import annotations

import numpy as np
import pytest

from crossfusor.data.platoon import FEET
from crossfusor.errors import ConfigError
from crossfusor.evaluation.bootstrap import cluster_intervals, time_clusters
from crossfusor.evaluation.metrics import pair_errors, point_errors, sample_errors, to_feet


def test_point_errors_against_hand_computed_values():
    truth = np.zeros((2, 50))
    pred = np.zeros((2, 50))
    pred[0, :] = 1.0  # window 0 off by 1 m everywhere
    pred[1, 9] = 3.0  # window 1 off by 3 m at 1 s only
    m = point_errors(pred, truth)
    assert m["rmse"][0] == pytest.approx(np.sqrt((1 + 9) / 2))
    assert m["rmse"][1:] == pytest.approx([np.sqrt(0.5)] * 4)
    # up to 1 s: 10 frames of window 0 (1 m^2 each) + one frame of 9 m^2, over 20 values
    assert m["rmse_upto"][0] == pytest.approx(np.sqrt((10 + 9) / 20))
    assert m["ade"] == pytest.approx((50 + 3) / 100)
    assert m["fde"] == pytest.approx(0.5)


def test_pair_errors_correlate_the_two_errors_and_score_their_average():
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(400, 50))
    common, own = rng.normal(size=(400, 50)), rng.normal(size=(2, 400, 50))
    a, b = truth + common + own[0], truth + common + own[1]  # errors share half their variance
    p = pair_errors(a, b, truth)
    assert p["error_correlation"] == pytest.approx([0.5] * 5, abs=0.12)
    # the average's error is common + (own_a + own_b) / 2: variance 1.5 against each one's 2
    assert p["average_rmse"] == pytest.approx(point_errors((a + b) / 2, truth)["rmse"])
    assert np.mean(p["average_rmse"]) == pytest.approx(np.sqrt(1.5), rel=0.06)
    same = pair_errors(a, a, truth)
    assert same["error_correlation"] == pytest.approx([1.0] * 5)
    assert same["average_rmse"] == point_errors(a, truth)["rmse"]
    zero = np.zeros_like(truth)
    assert pair_errors(np.ones_like(truth), a - truth, zero)["error_correlation"] == [None] * 5  # a constant error
    assert pair_errors(a, -a + 2 * truth, truth)["error_correlation"] == pytest.approx([-1.0] * 5)
    with pytest.raises(ValueError, match="one shape"):
        pair_errors(a[:10], b, truth)
    a[0, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        pair_errors(a, b, truth)


def test_sample_metrics_min_and_coverage():
    truth = np.zeros((1, 50))
    samples = np.stack([np.full(50, -1.0), np.full(50, 2.0), np.full(50, 0.5)])[None]  # [1,3,50]
    m = sample_errors(samples, truth)
    assert m["ade"] == pytest.approx(0.5)  # mean of samples = 0.5
    assert m["min_ade"] == pytest.approx(0.5) and m["min_fde"] == pytest.approx(0.5)
    assert m["single_ade"] == pytest.approx(1.0)
    assert m["coverage90"] == [1.0] * 5
    m = sample_errors(samples + 5.0, truth)
    assert m["coverage90"] == [0.0] * 5


def test_deterministic_predictions_have_no_sample_metrics():
    m = sample_errors(np.zeros((3, 1, 50)), np.ones((3, 50)))
    assert m["min_ade"] is None and m["coverage90"] is None and m["rmse"] == [1.0] * 5


def test_to_feet_converts_lengths_only():
    m = to_feet({"rmse": [FEET] * 5, "ade": 2 * FEET, "coverage90": [0.9] * 5, "samples": 4,
                 "min_ade": None})
    assert m["rmse"] == pytest.approx([1.0] * 5) and m["ade"] == pytest.approx(2.0)
    assert m["coverage90"] == [0.9] * 5 and m["samples"] == 4 and m["min_ade"] is None


def test_bad_shapes():
    with pytest.raises(ValueError, match=r"\[N, 50\]"):
        point_errors(np.zeros((2, 40)), np.zeros((2, 40)))


def _two_models(clusters=20, seed=0):
    """Truth, each window's platoon (platoons of 5 to 29 windows) and unit noise."""
    rng = np.random.default_rng(seed)
    sizes = rng.integers(5, 30, size=clusters)
    truth = rng.normal(size=(sizes.sum(), 50))
    return truth, np.repeat(np.arange(clusters), sizes), rng.normal(size=truth.shape)


def test_a_bootstrap_draws_whole_platoons_and_pairs_the_models():
    truth, clusters, noise = _two_models()
    other = np.random.default_rng(9).normal(size=truth.shape) * np.linspace(0.5, 1.5, 50)
    points = {"a": truth + noise, "b": truth + 2 * noise, "c": truth + other, "cv": truth + 3 * other}
    r = cluster_intervals(points, truth, clusters, resamples=200, seed=0)
    assert r["clusters"] == 20 and r["resamples"] == 200 and r["unit"] == "platoon" and r["level"] == 0.9
    # the same resamples for every model: b's errors are a's doubled in every window, so in every one
    assert np.allclose(r["versus"]["a"]["b"], 0.5) and np.allclose(r["versus"]["b"]["a"], 2.0)
    assert set(r["versus"]["a"]) == {"b", "c", "cv"}
    # against a brute-force bootstrap: the same resamples, the drawn platoons' windows stacked
    draws = np.random.default_rng(0).multinomial(20, np.full(20, 1 / 20), size=200)
    for h, idx in enumerate((9, 19, 29, 39, 49)):
        ratios = []
        for d in draws:
            rows = np.concatenate([np.flatnonzero(clusters == k) for k in range(20) for _ in range(d[k])])
            rmse = {m: np.sqrt(((points[m][rows] - truth[rows])[:, idx] ** 2).mean()) for m in ("a", "c")}
            ratios.append(rmse["c"] / rmse["a"])
        np.testing.assert_allclose(r["versus"]["c"]["a"][h], np.percentile(ratios, [5, 95]), rtol=1e-9)
        point = np.sqrt(((points["c"] - truth)[:, idx] ** 2).mean() / ((points["a"] - truth)[:, idx] ** 2).mean())
        lo, hi = r["versus"]["c"]["a"][h]
        assert lo < point < hi
    # a narrower level lies inside; the mean over the horizons of the ratio to the reference (cv)
    half = cluster_intervals(points, truth, clusters, resamples=200, seed=0, level=0.5)
    for (lo, hi), (lo2, hi2) in zip(r["versus"]["c"]["a"], half["versus"]["c"]["a"]):
        assert lo < lo2 < hi2 < hi
    assert set(r["mean_versus_reference"]) == {"a", "b", "c"} and set(r["mean_difference"]["a"]) == {"b", "c"}
    lo, hi = r["mean_difference"]["a"]["b"]
    assert lo < 0 and hi < 0  # a is ahead of b in every resample
    assert r["mean_difference"]["b"]["a"] == pytest.approx([-hi, -lo])
    assert r == cluster_intervals(points, truth, clusters, resamples=200, seed=0)  # seeded
    assert r != cluster_intervals(points, truth, clusters, resamples=200, seed=1)


def test_a_bootstrap_over_platoons_is_wider_than_over_windows_when_platoons_differ():
    truth, clusters, noise = _two_models()
    scale = np.random.default_rng(5).uniform(0.3, 3.0, size=20)[clusters][:, None]  # a's error by platoon
    points = {"a": truth + scale * noise, "b": truth + noise}

    def width(labels):
        iv = np.array(cluster_intervals(points, truth, labels, resamples=300, seed=0)["versus"]["a"]["b"])
        return (iv[:, 1] - iv[:, 0]).mean()

    assert width(clusters) > 2 * width(np.arange(len(truth)))


def test_time_clusters_are_blocks_of_each_sources_clock():
    frame = np.array([0, 59, 60, 119, 120, 50, 70])
    stream = np.array(["a", "a", "a", "a", "a", "b", "b"])
    labels = time_clusters(frame, stream, seconds=6.0)  # 60 frames a block
    assert labels[0] == labels[1] != labels[2] == labels[3] != labels[4]
    assert len(set(labels[:5])) == 3 and not set(labels[:5]) & set(labels[5:])  # recordings never share
    assert labels[5] != labels[6]  # blocks start at frame 0 of the clock, not at a recording's first frame
    assert len(set(time_clusters(frame, stream, seconds=0.1))) == 7  # one frame a block
    for bad in (0.0, 0.05, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="at least one frame"):
            time_clusters(frame, stream, seconds=bad)


def test_a_bootstrap_over_time_blocks_is_wider_when_a_stretch_of_traffic_hits_every_platoon():
    """Ten platoons side by side in time: a's error is large in some stretches of the clock, for
    every platoon in them at once. Drawn by platoon, each draw holds every stretch; by time block,
    the stretches themselves are drawn."""
    rng = np.random.default_rng(0)
    frame = np.tile(np.arange(600), 10)  # 10 platoons, one window a frame, on one clock
    platoon = np.repeat(np.arange(10), 600)
    truth = rng.normal(size=(len(frame), 50))
    stretch = rng.uniform(0.3, 3.0, size=10)[frame // 60][:, None]  # a's error by 6 s stretch
    points = {"a": truth + stretch * rng.normal(size=truth.shape), "b": truth + rng.normal(size=truth.shape)}

    def width(labels):
        iv = np.array(cluster_intervals(points, truth, labels, resamples=300, seed=0)["versus"]["a"]["b"])
        return (iv[:, 1] - iv[:, 0]).mean()

    blocks = time_clusters(frame, np.zeros(len(frame)), seconds=6.0)
    assert len(np.unique(blocks)) == 10
    assert width(blocks) > 3 * width(platoon)


def test_a_bootstrap_of_one_platoon_says_it_has_no_interval_and_refuses_few_draws():
    truth, clusters, noise = _two_models(clusters=1)
    r = cluster_intervals({"a": truth + noise, "b": truth}, truth, clusters, resamples=50)
    assert r["versus"] == {} and "1 cluster (platoon)" in r["note"]
    # a model with no error at all: no ratio to it, and a ratio of 0 over it
    truth, clusters, noise = _two_models()
    r = cluster_intervals({"a": truth + noise, "exact": truth.copy()}, truth, clusters, resamples=50)
    assert r["versus"]["a"]["exact"] == [[None, None]] * 5 and r["versus"]["exact"]["a"] == [[0.0, 0.0]] * 5
    # exact on 19 of 20 platoons: a third of the resamples miss the 20th, no ratio; on 10 of 20, nearly all hit
    for exact_on, finite in ((19, False), (10, True)):
        b = truth + noise * (clusters >= exact_on)[:, None]
        iv = cluster_intervals({"a": truth + noise, "b": b}, truth, clusters, resamples=200)["versus"]["a"]["b"]
        assert all((lo is not None) == finite for lo, _ in iv)
    with pytest.raises(ConfigError, match="at least 20 resamples, got 5"):
        cluster_intervals({"a": truth}, truth, clusters, resamples=5)
    with pytest.raises(ValueError, match="clusters must be"):
        cluster_intervals({"a": truth}, truth, clusters[:-1], resamples=50)
    with pytest.raises(ValueError, match="do not match the truth"):
        cluster_intervals({"a": truth[:, :10]}, truth, clusters, resamples=50)
