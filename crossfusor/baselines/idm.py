"""The Intelligent Driver Model, calibrated on the train split; the leader is
extrapolated at its last recorded speed.

Calibration runs the 5 s simulation in torch and fits the five parameters by
gradient descent on the mean squared position error (they live in log space so
they stay positive).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from tqdm.auto import tqdm

from crossfusor.platoon import FRAME_DT
from crossfusor.predictor import Predictor
from crossfusor.windows import FUT, History, PlatoonWindows

LEADER, STUDY = 0, 1
PARAMS = ("v0", "T", "s0", "a", "b")
DEFAULTS = {"v0": 30.0, "T": 1.2, "s0": 2.0, "a": 1.0, "b": 1.5}  # [m/s, s, m, m/s^2, m/s^2]
MIN_GAP = 0.5  # [m] keeps (s*/s)^2 finite when noisy data shows near-zero gaps
ACC_BOUNDS = (-9.0, 4.0)  # [m/s^2] physical limits on the simulated acceleration


def simulate_idm(v: torch.Tensor, gap: torch.Tensor, v_lead: torch.Tensor,
                 params: dict[str, torch.Tensor], delta: float = 4.0) -> torch.Tensor:
    """Roll IDM forward 50 frames.

    Args:
        v: [N] (m/s) study speed at the last observed frame.
        gap: [N] (m) bumper-to-bumper gap to the leader then.
        v_lead: [N] (m/s) leader speed, held constant.
        params: v0, T, s0, a, b as 0-d tensors.

    Returns:
        [N, 50] (m) study positions relative to its last observed position.
    """
    x = torch.zeros_like(v)
    xs = []
    for k in range(1, FUT + 1):
        s = torch.clamp(gap + v_lead * (k - 1) * FRAME_DT - x, min=MIN_GAP)
        s_star = params["s0"] + torch.clamp(
            v * params["T"] + v * (v - v_lead) / (2 * torch.sqrt(params["a"] * params["b"])), min=0)
        acc = params["a"] * (1 - (torch.clamp(v, min=0) / params["v0"]) ** delta - (s_star / s) ** 2)
        acc = torch.clamp(acc, *ACC_BOUNDS)
        v_new = torch.clamp(v + acc * FRAME_DT, min=0)
        x = x + 0.5 * (v + v_new) * FRAME_DT
        v = v_new
        xs.append(x)
    return torch.stack(xs, dim=1)


class IDM(Predictor):
    """IDM car-following forecast with parameters fitted by `fit`."""

    name = "idm"
    needs_fit = True

    def __init__(self, params: dict[str, float] | None = None) -> None:
        self.params = dict(DEFAULTS if params is None else params)

    def fit(self, train: PlatoonWindows, val: PlatoonWindows | None = None, seed: int = 0,
            progress: bool = True, steps: int = 200, batch: int = 2048) -> IDM:
        gen = torch.Generator().manual_seed(seed)
        hist = train.history()
        v, gap, vl = (torch.as_tensor(a, dtype=torch.float32) for a in _state(hist))
        truth = torch.as_tensor(train.future, dtype=torch.float32)
        logp = torch.tensor([math.log(self.params[k]) for k in PARAMS], requires_grad=True)
        opt = torch.optim.Adam([logp], lr=0.03)
        for _ in tqdm(range(steps), desc="calibrating idm", disable=not progress, leave=False):
            idx = torch.randint(0, len(truth), (min(batch, len(truth)),), generator=gen)
            p = dict(zip(PARAMS, logp.exp()))
            loss = ((simulate_idm(v[idx], gap[idx], vl[idx], p) - truth[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        self.params = {k: float(x) for k, x in zip(PARAMS, logp.detach().exp())}
        return self

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        v, gap, vl = (torch.as_tensor(a, dtype=torch.float32) for a in _state(history))
        p = {k: torch.tensor(x) for k, x in self.params.items()}
        with torch.inference_mode():
            return simulate_idm(v, gap, vl, p).numpy()[:, None, :]


def _state(h: History) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return h.v[:, STUDY, -1], h.gap[:, 0, -1], h.v[:, LEADER, -1]
