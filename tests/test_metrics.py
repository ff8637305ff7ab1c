from __future__ import annotations

import numpy as np
import pytest

from crossfusor.data.platoon import FEET
from crossfusor.evaluation.metrics import point_errors, sample_errors, to_feet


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
