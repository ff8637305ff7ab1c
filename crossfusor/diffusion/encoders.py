"""Crossfusor's encoders: the study vehicle's history (GRU, location-based
attention, FFT) and the platoon interaction (leader and follower GRUs fused by
cross-attention). All inputs are standardised features, never raw metres.
"""

from __future__ import annotations

import torch
from torch import nn

from crossfusor.data.windows import HIST
from crossfusor.diffusion.config import CrossfusorConfig

N_FREQ = HIST // 2 + 1  # rfft bins of a 30-frame sequence


def dft_matrices(n: int = HIST) -> tuple[torch.Tensor, torch.Tensor]:
    """[n // 2 + 1, n] cos and -sin of the real DFT: ``rfft(z)`` along time is ``cos @ z +
    1j * (-sin) @ z``. As two matrix products the FFT runs in any runtime (ONNX has none of
    torch's FFT operator) and gives what ``torch.fft.rfft`` gives, to float rounding."""
    k = torch.arange(n // 2 + 1, dtype=torch.float64)[:, None]
    t = torch.arange(n, dtype=torch.float64)[None]
    angle = 2 * torch.pi * k * t / n
    return torch.cos(angle).float(), (-torch.sin(angle)).float()


class LocationAttention(nn.Module):
    """w1 = softmax_t(W (z ⊙ w0) + b); out = w1 ⊙ z (the paper's eqs. 2-3)."""

    def __init__(self, length: int, dim: int) -> None:
        super().__init__()
        self.w0 = nn.Parameter(torch.ones(length, dim))
        self.proj = nn.Linear(dim, dim)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """z: [B, T, D] -> [B, T, D]."""
        w1 = torch.softmax(self.proj(z * self.w0), dim=1)
        return w1 * z


class HistoryEncoder(nn.Module):
    """Study history [B, 30, 2] (position, speed) -> z_stu [B, L, embed].

    With `history_encoding` (the paper): GRU -> location attention -> linear ->
    FFT along time (real and imaginary parts) -> linear, L = 16 frequency bins.
    Without (the ablation): a per-frame linear embedding, L = 30.
    """

    def __init__(self, cfg: CrossfusorConfig) -> None:
        super().__init__()
        self.full = cfg.history_encoding
        if self.full:
            self.gru = nn.GRU(2, cfg.gru_hidden, cfg.gru_layers, batch_first=True)
            self.attn = LocationAttention(HIST, cfg.gru_hidden)
            self.weighted = nn.Linear(cfg.gru_hidden, cfg.gru_hidden)
            self.out = nn.Linear(2 * cfg.gru_hidden, cfg.embed)
            cos, sin = dft_matrices()
            self.register_buffer("dft_real", cos, persistent=False)  # not in checkpoints
            self.register_buffer("dft_imag", sin, persistent=False)
        else:
            self.out = nn.Linear(2, cfg.embed)

    def forward(self, hist: torch.Tensor) -> torch.Tensor:
        assert hist.dim() == 3 and hist.shape[1:] == (HIST, 2), hist.shape
        if not self.full:
            return self.out(hist)
        z, _ = self.gru(hist)
        z = self.weighted(self.attn(z))
        real, imag = self.dft_real @ z, self.dft_imag @ z  # [B, 16, H]: rfft along time
        return self.out(torch.cat([real, imag], dim=-1) / HIST**0.5)


class SeriesEncoder(nn.Module):
    """One scalar series [B, 30] -> GRU -> linear -> [B, 30, embed]."""

    def __init__(self, hidden: int, embed: int) -> None:
        super().__init__()
        self.gru = nn.GRU(1, hidden, 1, batch_first=True)
        self.out = nn.Linear(hidden, embed)

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        z, _ = self.gru(s.unsqueeze(-1))
        return self.out(z)


class VehicleEncoder(nn.Module):
    """A neighbour's position, speed, spacing [B, 30, 3] -> tokens [B, 15, embed].

    Each series has its own GRU and linear layer; the three are concatenated
    and pooled (linear over features, average over pairs of frames).
    """

    def __init__(self, hidden: int, embed: int) -> None:
        super().__init__()
        self.series = nn.ModuleList(SeriesEncoder(hidden, embed) for _ in range(3))
        self.fuse = nn.Linear(3 * embed, embed)
        self.pool = nn.AvgPool1d(2)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        z = torch.cat([enc(feats[..., i]) for i, enc in enumerate(self.series)], dim=-1)
        return self.pool(self.fuse(z).transpose(1, 2)).transpose(1, 2)


class InteractionEncoder(nn.Module):
    """Cross-attention of the study's z_stu (queries) over leader (keys) and
    follower (values): one transformer block -> context c [B, embed]."""

    def __init__(self, cfg: CrossfusorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.leader = VehicleEncoder(cfg.gru_hidden, cfg.embed)
        self.follower = VehicleEncoder(cfg.gru_hidden, cfg.embed)
        if cfg.cross_attention:
            self.attn = nn.MultiheadAttention(cfg.embed, cfg.heads, batch_first=True)
            self.norm1 = nn.LayerNorm(cfg.embed)
            self.ff = nn.Sequential(nn.Linear(cfg.embed, cfg.ff), nn.GELU(), nn.Linear(cfg.ff, cfg.embed))
            self.norm2 = nn.LayerNorm(cfg.embed)
        else:
            self.linear = nn.Linear(3 * cfg.embed, cfg.embed)

    def forward(self, z_stu: torch.Tensor, leader: torch.Tensor, follower: torch.Tensor) -> torch.Tensor:
        """z_stu [B, L, E]; leader, follower [B, 30, 3] -> c [B, E]."""
        k, v = self.leader(leader), self.follower(follower)
        if not self.cfg.cross_attention:
            return self.linear(torch.cat([z_stu.mean(1), k.mean(1), v.mean(1)], dim=-1))
        h = self.norm1(z_stu + self.attn(z_stu, k, v, need_weights=False)[0])
        h = self.norm2(h + self.ff(h))
        return h.mean(dim=1)
