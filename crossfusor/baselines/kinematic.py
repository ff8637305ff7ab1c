"""Kinematic baselines: constant velocity, a constant-velocity Kalman filter, and
constant acceleration. All vectorised over windows; positions in m, speeds m/s.
"""

from __future__ import annotations

import itertools

import numpy as np

from crossfusor.data.platoon import FRAME_DT
from crossfusor.data.windows import History, PlatoonWindows, future_times
from crossfusor.predictor import Predictor

STUDY = 1


class ConstantVelocity(Predictor):
    """x(t) = v_last * t, from the last recorded speed."""

    name = "cv"

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        v = history.v[:, STUDY, -1].astype(np.float64)
        return (v[:, None] * future_times()[None, :])[:, None, :]


class ConstantAcceleration(Predictor):
    """x(t) = v t + a t^2 / 2, a from the speed change over the last `window_s`;
    the vehicle stops rather than reverses."""

    name = "ca"

    def __init__(self, window_s: float = 1.0) -> None:
        self.lag = int(round(window_s / FRAME_DT))

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        v_hist = history.v[:, STUDY].astype(np.float64)
        v, a = v_hist[:, -1], (v_hist[:, -1] - v_hist[:, -1 - self.lag]) / (self.lag * FRAME_DT)
        return stop_aware_ca(v, a)[:, None, :]


def stop_aware_ca(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """[N] speed (m/s), [N] acceleration (m/s^2) -> [N, 50] positions (m), holding at v = 0."""
    t = future_times()[None, :]
    v, a = v[:, None], a[:, None]
    braking = a < 0
    safe_a = np.where(braking, a, -1.0)
    t_stop = np.where(braking, -v / safe_a, np.inf)
    x_stop = np.where(braking, v**2 / (-2.0 * safe_a), np.inf)  # distance to the stop
    return np.where(t < t_stop, v * t + 0.5 * a * t**2, x_stop)


class KalmanCV(Predictor):
    """A constant-velocity Kalman filter over the study vehicle's recorded position
    and speed, then constant-velocity extrapolation of the filtered state (the
    paper's "CV" row). Noise levels are chosen on the train split by `fit`.

    Attributes:
        q: white-acceleration process noise spectral density [m^2/s^3].
        r_x: position measurement variance [m^2].
        r_v: speed measurement variance [m^2/s^2].
    """

    name = "kf"
    needs_fit = True

    def __init__(self, q: float = 1.0, r_x: float = 0.1, r_v: float = 1.0) -> None:
        self.q, self.r_x, self.r_v = q, r_x, r_v

    def fit(self, train: PlatoonWindows, val: PlatoonWindows | None = None, seed: int = 0,
            progress: bool = True) -> KalmanCV:
        """Grid search of (q, r_x, r_v) for the lowest mean RMSE at 1..5 s on train."""
        rng = np.random.default_rng(seed)
        idx = rng.choice(len(train), size=min(len(train), 8000), replace=False)
        sub = train.subset(np.sort(idx))
        hist, truth = sub.history(), sub.future.astype(np.float64)
        best = (np.inf, None)
        for q, r_x, r_v in itertools.product([0.05, 0.2, 1.0, 5.0, 25.0, 100.0, 400.0], [0.01, 0.1, 1.0],
                                             [0.01, 0.1, 1.0, 10.0]):
            pred = self._filter(hist, q, r_x, r_v)
            rmse = np.sqrt(((pred - truth) ** 2).mean(axis=0))[9::10].mean()
            if rmse < best[0]:
                best = (rmse, (q, r_x, r_v))
        self.q, self.r_x, self.r_v = best[1]
        return self

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        return self._filter(history, self.q, self.r_x, self.r_v)[:, None, :]

    @staticmethod
    def _filter(history: History, q: float, r_x: float, r_v: float) -> np.ndarray:
        """[N, 50] CV extrapolation of the filtered [x, v] at the last frame.

        The gain sequence depends only on the noise levels, not the data, so it
        is computed once (2x2 algebra) and applied to all windows together.
        """
        dt = FRAME_DT
        F = np.array([[1.0, dt], [0.0, 1.0]])
        Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        R = np.diag([r_x, r_v])
        z = np.stack([history.x[:, STUDY], history.v[:, STUDY]], axis=-1).astype(np.float64)
        s = z[:, 0]  # [N, 2] initial state = first measurement
        P = R.copy()
        for k in range(1, z.shape[1]):
            s = s @ F.T
            P = F @ P @ F.T + Q
            K = P @ np.linalg.inv(P + R)
            s = s + (z[:, k] - s) @ K.T
            P = (np.eye(2) - K) @ P
        return s[:, :1] + s[:, 1:] * future_times()[None, :]
