"""The noise predictor: a 1-D U-Net over the 50 future frames, conditioned on
the interaction context c and the diffusion step k (FiLM in every block).

50 frames do not halve four times, so the input is padded to the next multiple
of 2^(levels-1) (64 for five levels) and the output cropped back.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def step_embedding(k: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of diffusion steps k [B] -> [B, dim]."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=k.device) / max(half - 1, 1))
    arg = k.float()[:, None] * freqs[None]
    return torch.cat([arg.sin(), arg.cos()], dim=-1)


def _groups(ch: int) -> int:
    return math.gcd(ch, 8)


class ResBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, cond: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv1d(c_in, c_out, 3, padding=1)
        self.norm1 = nn.GroupNorm(_groups(c_out), c_out)
        self.film = nn.Linear(cond, 2 * c_out)
        self.conv2 = nn.Conv1d(c_out, c_out, 3, padding=1)
        self.norm2 = nn.GroupNorm(_groups(c_out), c_out)
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        h = F.silu(self.norm1(self.conv1(x)))
        scale, shift = self.film(cond).unsqueeze(-1).chunk(2, dim=1)
        h = h * (1 + scale) + shift
        h = F.silu(self.norm2(self.conv2(h)))
        return h + self.skip(x)


class UNet1D(nn.Module):
    """eps_hat = UNet(u_k [B, C_in, 50], k [B], c [B, cond_dim]) -> [B, 1, 50]."""

    def __init__(self, channels: tuple[int, ...], cond_dim: int, in_channels: int = 1,
                 length: int = 50) -> None:
        super().__init__()
        self.length = length
        self.multiple = 2 ** (len(channels) - 1)
        self.padded = -(-length // self.multiple) * self.multiple
        assert self.padded % self.multiple == 0 and self.padded >= length, (self.padded, length)
        emb = 4 * channels[0]
        self.step_dim = emb
        self.cond = nn.Sequential(nn.Linear(emb + cond_dim, 64), nn.SiLU(), nn.Linear(64, 64))
        self.stem = nn.Conv1d(in_channels, channels[0], 3, padding=1)
        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        prev = channels[0]
        for i, ch in enumerate(channels):
            self.down.append(ResBlock(prev, ch, 64))
            self.downsample.append(nn.Conv1d(ch, ch, 3, stride=2, padding=1)
                                   if i < len(channels) - 1 else nn.Identity())
            prev = ch
        self.mid = ResBlock(prev, prev, 64)
        self.up = nn.ModuleList()
        for ch in reversed(channels):
            self.up.append(ResBlock(prev + ch, ch, 64))
            prev = ch
        self.head = nn.Conv1d(prev, 1, 3, padding=1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, u: torch.Tensor, k: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        assert u.dim() == 3 and u.shape[-1] == self.length, (u.shape, self.length)
        cond = self.cond(torch.cat([step_embedding(k, self.step_dim), c], dim=-1))
        h = self.stem(F.pad(u, (0, self.padded - self.length)))
        skips = []
        for block, down in zip(self.down, self.downsample):
            h = block(h, cond)
            skips.append(h)
            h = down(h)
        h = self.mid(h, cond)
        for block in self.up:
            skip = skips.pop()
            if h.shape[-1] != skip.shape[-1]:
                h = F.interpolate(h, size=skip.shape[-1], mode="nearest")
            h = block(torch.cat([h, skip], dim=1), cond)
        return self.head(h)[..., : self.length]
