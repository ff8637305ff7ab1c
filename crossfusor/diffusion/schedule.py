"""The diffusion noise schedule: pure math, float64 buffers, no network inside.

Crossfusor diffuses in whitened coordinates u = x / sigma (sigma the
history-derived per-frame noise scale), where the process is the standard one:

    u_k = sqrt(abar_k) u_0 + sqrt(1 - abar_k) eps,   eps ~ N(0, I)

which is x_k = sqrt(abar_k) x_0 + sqrt(1 - abar_k) eps' with eps' ~ N(0, sigma^2),
the paper's scaled forward process. Steps are 1-based as in the paper
(k = 1..K); arrays are indexed k - 1.
"""

from __future__ import annotations

import torch


class DiffusionSchedule:
    """Linear betas from `beta_start` to `beta_end` over `steps` steps."""

    def __init__(self, steps: int = 200, beta_start: float = 1e-4, beta_end: float = 0.02) -> None:
        assert steps >= 1, steps
        assert 0 < beta_start <= beta_end < 1, (beta_start, beta_end)
        self.steps = steps
        self.betas = torch.linspace(beta_start, beta_end, steps, dtype=torch.float64)
        self.alphas = 1.0 - self.betas
        self.alpha_bar = torch.cumprod(self.alphas, dim=0)
        prev = torch.cat([torch.ones(1, dtype=torch.float64), self.alpha_bar[:-1]])
        self.alpha_bar_prev = prev
        # Variance of q(u_{k-1} | u_k, u_0): beta_k (1 - abar_{k-1}) / (1 - abar_k).
        self.posterior_variance = self.betas * (1.0 - prev) / (1.0 - self.alpha_bar)
        self.posterior_coef_u0 = self.betas * prev.sqrt() / (1.0 - self.alpha_bar)
        self.posterior_coef_uk = (1.0 - prev) * self.alphas.sqrt() / (1.0 - self.alpha_bar)

    def _at(self, table: torch.Tensor, k: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        assert k.dtype in (torch.int64, torch.int32), k.dtype
        assert int(k.min()) >= 1 and int(k.max()) <= self.steps, (int(k.min()), int(k.max()))
        v = table.to(like.device)[k.long() - 1].to(like.dtype)
        return v.view(-1, *([1] * (like.dim() - 1)))

    def q_sample(self, u0: torch.Tensor, k: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """u_k given u_0: u0, noise [B, ...]; k [B] in 1..K."""
        assert u0.shape == noise.shape, (u0.shape, noise.shape)
        return self._at(self.alpha_bar.sqrt(), k, u0) * u0 + \
            self._at((1 - self.alpha_bar).sqrt(), k, u0) * noise

    def predict_u0(self, uk: torch.Tensor, k: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Invert q_sample for u_0 given a noise estimate."""
        return (uk - self._at((1 - self.alpha_bar).sqrt(), k, uk) * eps) / \
            self._at(self.alpha_bar.sqrt(), k, uk)

    def posterior(self, u0: torch.Tensor, uk: torch.Tensor, k: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and variance of q(u_{k-1} | u_k, u_0)."""
        mean = self._at(self.posterior_coef_u0, k, uk) * u0 + self._at(self.posterior_coef_uk, k, uk) * uk
        return mean, self._at(self.posterior_variance, k, uk)

    def ddim_steps(self, n: int) -> list[int]:
        """n descending steps from K to 1, evenly spaced (n <= K)."""
        assert 1 <= n <= self.steps, n
        return sorted({int(round(s)) for s in torch.linspace(self.steps, 1, n).tolist()},
                      reverse=True)
