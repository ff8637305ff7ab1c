"""Crossfusor's configuration: the paper's Table I as defaults, plus switches for
the ablations of its Table III and for the deterministic regressor."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from crossfusor.dictconfig import DictConfig
from crossfusor.errors import ConfigError

MODES = ("diffusion", "regressor")
ANCHORS = ("cv", "idm")


@dataclass(frozen=True)
class CrossfusorConfig(DictConfig):
    """Network and diffusion settings; saved with every checkpoint.

    Attributes:
        gru_hidden, gru_layers: study-history GRU (Table I: 50, 2).
        embed: cross-attention embedding size (50); heads (5); ff (100).
        unet_channels: U-Net channels per level, down and back up (8..128).
        steps: diffusion steps K (200); beta_start, beta_end: linear betas.
        noise_scaling: history-derived per-frame noise scale (off: the
            "w/o noise scaling" ablation, isotropic noise).
        history_encoding: GRU + location attention + FFT (off: the "w/o
            location attention and FFT" ablation, a per-frame linear embedding).
        cross_attention: the transformer block (off: the "w/o cross-attention"
            ablation, a linear layer over the pooled encodings).
        mode: "diffusion", or "regressor" (same encoders, one deterministic
            forecast, trained on MSE; the strong ablation).
        prior_mean: also learn a history-derived prior mean mu (an MSE head on
            the context), so the diffusion runs on (y - mu) / sigma and starts
            from N(mu, sigma^2); off is the paper's zero-mean prior.
        sigma_weight: weight of the noise-scale fit (Gaussian NLL of the
            target under the prior N(0, sigma^2)).
        anchor: the physical forecast the model learns a residual over: "cv"
            (constant velocity) or "idm" (an IDM rollout with the leader at its
            last speed, IDM's five parameters fitted on the train part and kept
            in the checkpoint). The network then learns what the anchor misses,
            as in physics-informed car-following models (Mo, Shi and Di, "A
            physics-informed deep learning paradigm for car-following models",
            Transportation Research Part C 130, 2021); IDM is Treiber, Hennecke
            and Helbing, Physical Review E 62, 1805 (2000).
    """

    gru_hidden: int = 50
    gru_layers: int = 2
    embed: int = 50
    heads: int = 5
    ff: int = 100
    unet_channels: tuple[int, ...] = (8, 16, 32, 64, 128)
    steps: int = 200
    beta_start: float = 1e-4
    beta_end: float = 0.02
    noise_scaling: bool = True
    history_encoding: bool = True
    cross_attention: bool = True
    mode: str = "diffusion"
    prior_mean: bool = True
    sigma_weight: float = 0.1
    anchor: str = "cv"

    def __post_init__(self) -> None:
        object.__setattr__(self, "unet_channels", tuple(int(c) for c in self.unet_channels))
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.anchor not in ANCHORS:
            raise ConfigError(f"anchor must be one of {ANCHORS}, got {self.anchor!r}")
        if self.embed % self.heads:
            raise ConfigError(f"embed ({self.embed}) must be a multiple of heads ({self.heads})")
        if not 0 < self.beta_start < self.beta_end < 1:
            raise ConfigError(f"need 0 < beta_start < beta_end < 1, got {self.beta_start}, {self.beta_end}")
        positive = ("gru_hidden", "gru_layers", "embed", "heads", "ff", "steps")
        for name in positive:
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if len(self.unet_channels) < 1 or min(self.unet_channels) < 1:
            raise ConfigError(f"unet_channels must be positive, got {self.unet_channels}")
        if self.sigma_weight < 0:
            raise ConfigError(f"sigma_weight must be >= 0, got {self.sigma_weight}")

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        d["unet_channels"] = list(self.unet_channels)
        return d
