from __future__ import annotations

import numpy as np
import pytest
import torch

from crossfusor import CheckpointError, History, PlatoonSet, make_windows
from crossfusor.baselines import (IDM, ConstantAcceleration, ConstantVelocity, KalmanCV, LSTMConfig,
                                  VanillaLSTM)
from crossfusor.baselines.idm import DEFAULTS, _state, leader_future, simulate_idm
from crossfusor.baselines.kinematic import stop_aware_ca
from crossfusor.data.platoon import Platoon
from crossfusor.evaluation.metrics import point_errors


def cv_platoons(n=12, frames=120, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        v = rng.uniform(5, 30, size=3)
        t = np.arange(frames) * 0.1
        x = np.stack([60 + v[0] * t, 30 + v[1] * t, v[2] * t])
        out.append(Platoon(x=x, v=np.repeat(v[:, None], frames, 1),
                           gap=np.stack([x[0] - x[1] - 4.5, x[1] - x[2] - 4.5]),
                           vehicle_ids=(3 * i, 3 * i + 1, 3 * i + 2), lane=1, first_frame=i * (frames // 4),
                           source="synthetic", location="test"))
    return PlatoonSet(out)


def test_cv_and_kf_are_exact_on_constant_velocity_data():
    w = make_windows(cv_platoons())
    for model in (ConstantVelocity(), KalmanCV().fit(w, progress=False)):
        pred = model.predict(w.history())
        assert pred.shape == (len(w), 1, 50)
        assert point_errors(pred[:, 0], w.future)["rmse"] == pytest.approx([0] * 5, abs=1e-3)


def test_ca_on_constant_acceleration_and_stops():
    v, a = np.array([10.0, 10.0]), np.array([1.0, -4.0])
    x = stop_aware_ca(v, a)
    t = np.arange(1, 51) * 0.1
    np.testing.assert_allclose(x[0], 10 * t + 0.5 * t**2)
    assert x[1].max() == pytest.approx(10**2 / 8) and np.all(np.diff(x[1]) >= -1e-12)
    w = make_windows(cv_platoons())
    assert point_errors(ConstantAcceleration().predict(w.history())[:, 0], w.future)["fde"] < 1e-4


def test_idm_calibration_reduces_error_and_stays_physical():
    w = make_windows(cv_platoons(n=6))
    model = IDM()
    before = point_errors(model.predict(w.history())[:, 0], w.future)["rmse"][-1]
    model.fit(w, steps=60, progress=False)
    after = point_errors(model.predict(w.history())[:, 0], w.future)["rmse"][-1]
    assert after < before
    assert all(p > 0 for p in model.params.values())
    pred = model.predict(w.history())[:, 0]
    assert np.all(np.diff(pred, axis=1) >= -1e-6)  # never reverses


def test_lstm_learns_and_round_trips(tmp_path):
    w = make_windows(cv_platoons(n=8))
    model = VanillaLSTM(LSTMConfig(hidden=16, epochs=3, batch_size=64), device="cpu")
    model.fit(w, w, seed=0, progress=False)
    pred = model.predict(w.history())
    path = model.save(tmp_path / "lstm.pt")
    again = VanillaLSTM.load(path, device="cpu").predict(w.history())
    np.testing.assert_array_equal(pred, again)
    assert model.log.rows[-1]["train_loss"] < model.log.rows[0]["train_loss"]


def test_plain_gru_regresses_the_residual_over_cv_and_round_trips(tmp_path):
    """On constant-speed platoons the residual over CV is 0, so the GRU is exact from the
    start of its training (its target is the residual, not the positions), and it loads
    back by the kind written in its checkpoint."""
    from crossfusor.baselines import GRUConfig, PlainGRU
    from crossfusor.registry import load_any

    w = make_windows(cv_platoons(n=8))
    model = PlainGRU(GRUConfig(hidden=8, epochs=1, batch_size=64), device="cpu").fit(w, w, progress=False)
    np.testing.assert_allclose(PlainGRU.target(w), 0, atol=1e-3)
    pred = model.predict(w.history())
    assert pred.shape == (len(w), 1, 50)
    assert point_errors(pred[:, 0], w.future)["rmse"] == pytest.approx([0] * 5, abs=0.05)
    path = model.save(tmp_path / "gru.pt")
    again = load_any(str(path), "cpu")
    assert isinstance(again, PlainGRU)
    np.testing.assert_array_equal(again.predict(w.history()), pred)
    with pytest.raises(CheckpointError, match="a 'gru' checkpoint, expected 'vlstm'"):
        VanillaLSTM.load(path)


def test_corrupt_and_wrong_checkpoints(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="bad.pt: not a readable checkpoint"):
        VanillaLSTM.load(bad)
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        VanillaLSTM.load(tmp_path / "missing.pt")


def test_predict_rejects_bad_history():
    h = History(np.zeros((2, 3, 30)), np.zeros((2, 3, 30)), np.zeros((2, 2, 30)))
    h.x[1, 1, 5] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        ConstantVelocity().predict(h)
    with pytest.raises(ValueError, match=r"History.v must be \(2, 3, 30\)"):
        History(np.zeros((2, 3, 30)), np.zeros((2, 3, 20)), np.zeros((2, 2, 30)))


def test_idm_given_the_leaders_constant_speed_future_is_the_default_rollout():
    w = make_windows(cv_platoons(n=3))
    v, gap, vl = (torch.as_tensor(a, dtype=torch.float32) for a in _state(w.history()))
    p = {k: torch.tensor(x) for k, x in DEFAULTS.items()}
    disp, speed = leader_future(w)
    np.testing.assert_allclose(disp.numpy(), w.v[:, 0, 30:] * np.arange(1, 51) * 0.1, atol=1e-3)
    assert torch.allclose(simulate_idm(v, gap, vl, p, lead_future=(disp, speed)),
                          simulate_idm(v, gap, vl, p), atol=1e-3)
    # a leader that stops at once: the study covers less ground when IDM knows it
    stop = (torch.zeros_like(disp), torch.zeros_like(speed))
    stopped, free = simulate_idm(v, gap, vl, p, lead_future=stop), simulate_idm(v, gap, vl, p)
    assert torch.all(stopped <= free + 1e-4) and float((free - stopped)[:, -1].mean()) > 5.0
