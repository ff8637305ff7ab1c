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

from crossfusor.data.platoon import FRAME_DT
from crossfusor.data.windows import FUT, HIST, History, PlatoonWindows
from crossfusor.predictor import Predictor

LEADER, STUDY = 0, 1
PARAMS = ("v0", "T", "s0", "a", "b")
DEFAULTS = {"v0": 30.0, "T": 1.2, "s0": 2.0, "a": 1.0, "b": 1.5}  # [m/s, s, m, m/s^2, m/s^2]
MIN_GAP = 0.5  # [m] keeps (s*/s)^2 finite when noisy data shows near-zero gaps
ACC_BOUNDS = (-9.0, 4.0)  # [m/s^2] physical limits on the simulated acceleration


def simulate_idm(v: torch.Tensor, gap: torch.Tensor, v_lead: torch.Tensor,
                 params: dict[str, torch.Tensor], delta: float = 4.0,
                 lead_future: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
    """Roll IDM forward 50 frames.

    Args:
        v: [N] (m/s) study speed at the last observed frame.
        gap: [N] (m) bumper-to-bumper gap to the leader then.
        v_lead: [N] (m/s) leader speed then, held constant unless `lead_future`.
        params: v0, T, s0, a, b as 0-d tensors.
        lead_future: the leader's actual future, ([N, 50] displacement (m) from
            its last observed position, [N, 50] speed (m/s)), for an oracle
            that knows what the leader will do; None: constant speed.

    Returns:
        [N, 50] (m) study positions relative to its last observed position.
    """
    x = torch.zeros_like(v)
    v_lead_now, xs = v_lead, []
    for k in range(1, FUT + 1):
        if lead_future is None or k == 1:
            lead_disp = v_lead * (k - 1) * FRAME_DT
        else:
            lead_disp, v_lead_now = lead_future[0][:, k - 2], lead_future[1][:, k - 2]
        s = torch.clamp(gap + lead_disp - x, min=MIN_GAP)
        s_star = params["s0"] + torch.clamp(
            v * params["T"] + v * (v - v_lead_now) / (2 * torch.sqrt(params["a"] * params["b"])), min=0)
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
        self.params = fit_params(train, self.params, seed=seed, progress=progress, steps=steps,
                                 batch=batch)
        return self

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        v, gap, vl = (torch.as_tensor(a, dtype=torch.float32) for a in _state(history))
        p = {k: torch.tensor(x) for k, x in self.params.items()}
        with torch.inference_mode():
            return simulate_idm(v, gap, vl, p).numpy()[:, None, :]


def fit_params(train: PlatoonWindows, start: dict[str, float] | None = None, seed: int = 0,
               progress: bool = True, steps: int = 200, batch: int = 2048,
               true_leader: bool = False) -> dict[str, float]:
    """IDM's five parameters fitted by Adam on the mean squared position error
    over `train`; `true_leader` drives the simulation with the leader's actual
    future (an oracle's calibration) instead of its last speed."""
    gen = torch.Generator().manual_seed(seed)
    v, gap, vl = (torch.as_tensor(a, dtype=torch.float32) for a in _state(train.history()))
    truth = torch.as_tensor(train.future, dtype=torch.float32)
    future = leader_future(train) if true_leader else None
    start = dict(DEFAULTS if start is None else start)
    logp = torch.tensor([math.log(start[k]) for k in PARAMS], requires_grad=True)
    opt = torch.optim.Adam([logp], lr=0.03)
    for _ in tqdm(range(steps), desc="calibrating idm", disable=not progress, leave=False):
        idx = torch.randint(0, len(truth), (min(batch, len(truth)),), generator=gen)
        p = dict(zip(PARAMS, logp.exp()))
        lf = None if future is None else (future[0][idx], future[1][idx])
        loss = ((simulate_idm(v[idx], gap[idx], vl[idx], p, lead_future=lf) - truth[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return {k: float(x) for k, x in zip(PARAMS, logp.detach().exp())}


def leader_future(w: PlatoonWindows) -> tuple[torch.Tensor, torch.Tensor]:
    """The leader's actual [N, 50] displacement (m) from its last observed
    position, and its [N, 50] speed (m/s): what no forecast may see."""
    disp = w.x[:, LEADER, HIST:] - w.x[:, LEADER, HIST - 1:HIST]
    return (torch.as_tensor(disp, dtype=torch.float32),
            torch.as_tensor(w.v[:, LEADER, HIST:], dtype=torch.float32))


def _state(h: History) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return h.v[:, STUDY, -1], h.gap[:, 0, -1], h.v[:, LEADER, -1]
