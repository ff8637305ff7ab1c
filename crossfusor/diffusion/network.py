"""CrossfusorNet: encoders, the history-derived noise scale, and the U-Net
noise predictor (or, in regressor mode, a deterministic head), with the losses.

Targets are standardised residuals y [B, 50] (see `crossfusor.diffusion.model`); the
diffusion runs on u = (y - mu) / sigma, mu the learned prior mean (zero when
`prior_mean` is off, as in the paper) and sigma the noise scale.

The noise scale cannot collapse (DESIGN.md): the noise-prediction loss regresses
the unit-variance noise of u and sees sigma only as a constant (detached), so
shrinking or growing sigma cannot lower it; sigma itself is fitted by the
Gaussian negative log-likelihood of y - mu under N(0, sigma^2) -- the ELBO's
prior-matching term -- whose optimum is sigma^2 = E[(y - mu)^2 | history].
mu is trained by its own MSE and enters the diffusion detached, likewise.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from crossfusor.data.windows import FUT
from crossfusor.diffusion.config import CrossfusorConfig
from crossfusor.diffusion.encoders import HistoryEncoder, InteractionEncoder
from crossfusor.diffusion.schedule import DiffusionSchedule
from crossfusor.diffusion.unet import UNet1D

SIGMA_FLOOR = 1e-2  # keeps 1/sigma finite


class CrossfusorNet(nn.Module):
    """stu [B, 30, 2], lea [B, 30, 3], fol [B, 30, 3] (standardised) -> context and sigma."""

    def __init__(self, cfg: CrossfusorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.history = HistoryEncoder(cfg)
        self.interaction = InteractionEncoder(cfg)
        if cfg.noise_scaling:
            self.sigma_head = nn.Linear(cfg.embed, FUT)
            nn.init.zeros_(self.sigma_head.weight)
            nn.init.constant_(self.sigma_head.bias, math.log(math.e - 1))  # softplus = 1
        if cfg.mode == "diffusion":
            self.unet = UNet1D(cfg.unet_channels, cond_dim=cfg.embed, length=FUT)
        if cfg.mode == "regressor" or cfg.prior_mean:
            self.head = nn.Sequential(nn.Linear(cfg.embed, 128), nn.SiLU(), nn.Linear(128, FUT))

    def encode(self, stu: torch.Tensor, lea: torch.Tensor, fol: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """-> context c [B, embed], sigma [B, 50] (standard deviation of the prior)."""
        z_stu = self.history(stu)
        c = self.interaction(z_stu, lea, fol)
        if self.cfg.noise_scaling:
            var = F.softplus(self.sigma_head(z_stu.mean(dim=1)))
            sigma = torch.sqrt(var + SIGMA_FLOOR**2)
        else:
            sigma = torch.ones(stu.shape[0], FUT, device=stu.device, dtype=stu.dtype)
        return c, sigma

    def denoise(self, u_k: torch.Tensor, k: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        """The U-Net's noise estimate for u_k [B, 50] at steps k [B]."""
        return self.unet(u_k.unsqueeze(1), k, c).squeeze(1)

    def regress(self, c: torch.Tensor) -> torch.Tensor:
        """The deterministic forecast (regressor mode) or the prior mean mu [B, 50]."""
        return self.head(c)

    def prior_mean(self, c: torch.Tensor) -> torch.Tensor:
        return self.head(c) if self.cfg.prior_mean else torch.zeros(
            c.shape[0], FUT, device=c.device, dtype=c.dtype)


def sigma_nll(y: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
    """Mean Gaussian NLL (without constants) of y under N(0, sigma^2)."""
    return (2 * torch.log(sigma) + (y / sigma) ** 2).mean()


def diffusion_loss(net: CrossfusorNet, schedule: DiffusionSchedule, stu, lea, fol, y,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """Denoising MSE on the noise of u = y / sigma (sigma detached) + the sigma fit."""
    cfg = net.cfg
    c, sigma = net.encode(stu, lea, fol)
    mu = net.prior_mean(c)
    resid = y - mu.detach()
    u0 = resid / sigma.detach()
    k = torch.randint(1, schedule.steps + 1, (u0.shape[0],), generator=generator,
                      device=y.device)
    noise = torch.randn(u0.shape, generator=generator, device=y.device, dtype=y.dtype)
    u_k = schedule.q_sample(u0, k, noise)
    loss = F.mse_loss(net.denoise(u_k, k, c), noise)
    if cfg.prior_mean:
        loss = loss + F.mse_loss(mu, y)
    if cfg.noise_scaling:
        loss = loss + cfg.sigma_weight * sigma_nll(resid, sigma)
    return loss


def regression_loss(net: CrossfusorNet, stu, lea, fol, y) -> torch.Tensor:
    c, _ = net.encode(stu, lea, fol)
    return F.mse_loss(net.regress(c), y)
