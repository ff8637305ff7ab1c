"""Samplers on whitened coordinates u = y / sigma: 200-step ancestral DDPM and a
few-step deterministic DDIM, on the same trained noise predictor.

Both take the network's `eps` function and the schedule as arguments, and a
`torch.Generator`, so the same seed gives the same samples.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from crossfusor.diffusion.schedule import DiffusionSchedule

EpsFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (u_k [B, D], k [B]) -> eps [B, D]


def ddpm_sample(eps_fn: EpsFn, schedule: DiffusionSchedule, shape: tuple[int, int],
                generator: torch.Generator, device: torch.device,
                clip: float | None = 6.0) -> torch.Tensor:
    """Ancestral sampling over all K steps -> u_0 [B, D].

    `clip` bounds the intermediate u_0 estimate (|u_0| <= clip), as image
    diffusion clips to the data range; u is whitened, so 6 is far in the tails.
    """
    u = torch.randn(shape, generator=generator, device=device)
    for step in range(schedule.steps, 0, -1):
        k = torch.full((shape[0],), step, device=device, dtype=torch.long)
        u0 = schedule.predict_u0(u, k, eps_fn(u, k))
        if clip is not None:
            u0 = u0.clamp(-clip, clip)
        mean, var = schedule.posterior(u0, u, k)
        if step > 1:
            u = mean + var.sqrt() * torch.randn(shape, generator=generator, device=device)
        else:
            u = mean
    return u


def ddim_sample(eps_fn: EpsFn, schedule: DiffusionSchedule, shape: tuple[int, int],
                generator: torch.Generator, device: torch.device, n_steps: int = 10,
                clip: float | None = 6.0) -> torch.Tensor:
    """Deterministic DDIM (eta = 0) over `n_steps` of the K steps -> u_0 [B, D].

    Only the starting noise is random, so one seed gives one set of samples.
    """
    u = torch.randn(shape, generator=generator, device=device)
    steps = schedule.ddim_steps(n_steps)
    abar = schedule.alpha_bar.to(device)
    for i, step in enumerate(steps):
        k = torch.full((shape[0],), step, device=device, dtype=torch.long)
        eps = eps_fn(u, k)
        u0 = schedule.predict_u0(u, k, eps)
        if clip is not None:
            u0 = u0.clamp(-clip, clip)
            eps = (u - abar[step - 1].sqrt().to(u.dtype) * u0) / (1 - abar[step - 1]).sqrt().to(u.dtype)
        if i + 1 < len(steps):
            a_prev = abar[steps[i + 1] - 1].to(u.dtype)
            u = a_prev.sqrt() * u0 + (1 - a_prev).sqrt() * eps
        else:
            u = u0
    return u
