from __future__ import annotations

import pytest
import torch

from crossfusor.diffusion.schedule import DiffusionSchedule
from crossfusor.diffusion.unet import UNet1D


def test_q_sample_with_zero_noise_is_scaled_signal():
    s = DiffusionSchedule(200, 1e-4, 0.02)
    u0 = torch.randn(5, 50, dtype=torch.float64)
    k = torch.tensor([1, 50, 100, 150, 200])
    out = s.q_sample(u0, k, torch.zeros_like(u0))
    expect = torch.cumprod(1 - torch.linspace(1e-4, 0.02, 200, dtype=torch.float64), 0)[k - 1].sqrt()
    torch.testing.assert_close(out, u0 * expect[:, None])


def test_alpha_bar_monotone_and_posterior_variance_closed_form():
    s = DiffusionSchedule(200, 1e-4, 0.02)
    assert torch.all(torch.diff(s.alpha_bar) < 0) and 0 < s.alpha_bar[-1] < s.alpha_bar[0] < 1
    k = 120
    b, ab, ab_prev = s.betas[k - 1], s.alpha_bar[k - 1], s.alpha_bar[k - 2]
    assert float(s.posterior_variance[k - 1]) == pytest.approx(float(b * (1 - ab_prev) / (1 - ab)))
    assert float(s.posterior_variance[0]) == 0.0  # k = 1: q(u_0 | u_1, u_0) is exact
    # the posterior mean of u_{k-1} given the true u_0 and noise-free u_k is sqrt(abar_{k-1}) u_0
    u0 = torch.randn(3, 50, dtype=torch.float64)
    kk = torch.full((3,), k)
    mean, _ = s.posterior(u0, s.q_sample(u0, kk, torch.zeros_like(u0)), kk)
    torch.testing.assert_close(mean, ab_prev.sqrt() * u0)


def test_predict_u0_inverts_q_sample():
    s = DiffusionSchedule(50, 1e-4, 0.05)
    u0, eps = torch.randn(4, 50), torch.randn(4, 50)
    k = torch.tensor([1, 10, 30, 50])
    torch.testing.assert_close(s.predict_u0(s.q_sample(u0, k, eps), k, eps), u0, atol=1e-4, rtol=1e-4)


def test_schedule_rejects_bad_input():
    with pytest.raises(AssertionError):
        DiffusionSchedule(10, 0.5, 0.1)
    s = DiffusionSchedule(10)
    with pytest.raises(AssertionError):
        s.q_sample(torch.zeros(2, 50), torch.tensor([0, 11]), torch.zeros(2, 50))
    assert s.ddim_steps(4)[0] == 10 and s.ddim_steps(4)[-1] == 1


def test_unet_pads_50_frames_and_checks_length():
    net = UNet1D((8, 16, 32, 64, 128), cond_dim=6)
    assert net.padded == 64
    out = net(torch.randn(3, 1, 50), torch.tensor([1, 2, 3]), torch.randn(3, 6))
    assert out.shape == (3, 1, 50)
    with pytest.raises(AssertionError):
        net(torch.randn(3, 1, 49), torch.tensor([1, 2, 3]), torch.randn(3, 6))
