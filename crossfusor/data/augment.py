"""Perturbations of a history that real sources make: sensor noise on positions (and the
speeds derived from them), a tracker's causal smoothing, errors in vehicle lengths, and a
missing follower; and, for training only, a common speed offset of the whole platoon.

Used two ways with one implementation:

* in training (`Crossfusor.fit(..., augment=...)`, ``train_predictor.py --augment-*``: the
  noise, length errors, a missing follower and the speed offset): each batch's histories are
  perturbed afresh, a random share of windows each time, so that a model trained on smoothed
  reconstructions also meets raw-looking inputs;
* in evaluation (``crossfusor-benchmark --perturb ...``): every scored history is
  perturbed once (seeded), to measure how a model degrades under each perturbation.

A future is not perturbed unless asked: a forecast is scored against what happened. A raw
source's recorded future is noisy too, though, and that noise is in every error measured there:
``noisy-future`` (evaluation only) continues each vehicle's noise process through the future
(`Perturbed.future_noise`). The history's draws are the same with it as without, so a model's
forecasts are too, and only the targets move.

Every window is scored in the frame its model sees. On any source the study vehicle's last
observed position is the future's origin by construction; a perturbation that moves that
position (noise, a tracker) would leave it off 0, a tell that no real window has. So every
position of the window, the future's too, is shifted alike to put the perturbed last position
back at the origin (`Perturbed.shift`): the target becomes the recorded future seen from the
perturbed origin, what a real noisy source's future is apart from its own noise.

**The noise model.** On the raw US-101 rows a study vehicle's speed departs from its own
11-frame moving average by 0.27 m/s (standard deviation), and the second difference of its
positions is 2.3 m/s^2; on the smoothed I-80 pair files the same figures are 0.022 m/s and
0.55 m/s^2. White position noise cannot give both (0.27 m/s of speed noise would come with
about 15 m/s^2 of acceleration noise): raw NGSIM positions wander over a few frames. Noise
drawn white and smoothed by a Gaussian kernel of 2 frames (standard deviation), scaled to
0.12 m, gives 0.27 m/s and 2.4 m/s^2: `RAW_NGSIM_NOISE_M` with `noise_frames=2`. Speeds get
the noise's causal 4-frame difference, (n[t] - n[t-4]) / 0.4 s, as the causal speeds are
built (`crossfusor.data.ngsim`), and the spacings the difference of the two vehicles' noise.
The raw rows' own noise is not Gaussian, though (a kurtosis near 90: clean stretches and
jumps): ``recorded-noise:FILE`` draws each vehicle's noise from a raw file's residuals instead,
stretches as recorded (`crossfusor.data.recorded_noise`), and goes through the same speeds
and spacings.

**The smoothing.** A source smoothed by a tracker (a radar's filter, a causal reconstruction)
looks the other way: less rough than the raw rows. A smoothed window's positions go through an
alpha-beta filter (the steady-state Kalman filter of a constant-velocity model, with the
Benedict-Bordner gain beta = alpha^2 / (2 - alpha)), started at the window's first position and
speed; its speeds become the filter's. It looks at no frame after its own and has no lag on a
straight-line trend. Alpha is drawn per window from `smooth_alpha` to 0.5: at 0.1 the second
difference of raw-level noisy positions falls from 2.4 to 0.44 m/s^2, below the I-80 pair files'
0.55; at 0.5 to 2.2.
The spacings follow the positions.

**The speed offset** (training only). Every vehicle of a window, history and future alike, gets
the same extra speed c (positions move by c t, t counted from the last observed frame, so the
origin stays): spacings and relative speeds are unchanged, and so is the future's residual over
constant velocity. It shows a model its sources' car following at speeds they were not recorded
at, so that it does not extrapolate in speed alone (a model trained on fast traffic reading slow
traffic). Not a physical symmetry (the gap a driver keeps grows with speed), hence a share of the
windows. c is drawn uniformly from [-A, A] and raised where needed so that no observed speed
falls below 0. It moves the future by frame (c t), not by a constant, so `perturb_history` refuses
it; `perturb_scored` and `perturb_windows` carry it into the future.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch

from crossfusor.data.platoon import FRAME_DT as DT
from crossfusor.data.platoon import VIRTUAL_GAP
from crossfusor.data.recorded_noise import load_bank
from crossfusor.data.windows import FUT, HIST, History, PlatoonWindows, future_times
from crossfusor.dictconfig import DictConfig
from crossfusor.errors import ConfigError, DataError

#: Position noise [m] that makes smoothed histories look like the raw US-101 rows (see above).
RAW_NGSIM_NOISE_M = 0.12
#: Frames between a speed's two positions (the causal speed is a 4-frame difference).
SPEED_LAG = 4
#: Frames of position noise one window takes: the speeds' lag before its history, the history
#: and the future (a noisy future is the same process carried on).
WINDOW_NOISE_FRAMES = SPEED_LAG + HIST + FUT
#: The lightest smoothing a smoothed window gets (the tracker's largest alpha).
MAX_SMOOTH_ALPHA = 0.5


@dataclass(frozen=True)
class Augmentation(DictConfig):
    """What to perturb, and how much.

    Attributes:
        noise_m: standard deviation [m] of each vehicle's position noise (0: none);
            `RAW_NGSIM_NOISE_M` is the raw rows' level.
        noise_min_m: with it, each window's noise level is drawn log-uniformly from this to
            `noise_m` (raw rows hold clean stretches and rough ones); 0: every window at
            `noise_m`.
        noise_frames: the noise's correlation length, the Gaussian kernel's standard
            deviation in frames.
        length_m: standard deviation [m] of an error in each vehicle's length, one draw per
            window and vehicle; it shifts the spacings (a leader taken as longer than it is
            leaves a smaller gap).
        drop_follower: share of windows whose follower is replaced by the virtual follower
            the readers give a platoon without one (`VIRTUAL_GAP` behind, at the study
            vehicle's speed).
        share: share of windows that get the noise and the length errors (each window
            drawn afresh every time).
        smooth: share of windows smoothed by a tracker (after any noise), drawn apart from
            `share`.
        smooth_alpha: the strongest such smoothing: each smoothed window draws the tracker's
            alpha from this to `MAX_SMOOTH_ALPHA` (smaller is smoother).
        assumed_length: every window's vehicles taken as this long [m], their spacings
            recomputed from the positions, as the reader of a source without lengths must
            (a radar track; NGSIM-layout files whose `v_Length` is a placeholder); 0 keeps the
            lengths as recorded. A virtual follower keeps its spacing.
        speed_offset: the largest common speed offset A [m/s] (the module's docstring; 0:
            none), drawn from [-A, A] for a share `speed_share` of the windows, apart from
            `share`.
        speed_share: share of windows that get the speed offset.
        noisy_future: evaluation only: the position noise goes on through the future (the
            module's docstring), as a raw source's recorded future carries it.
        recorded_noise: in place of the synthetic noise, each vehicle's position noise is a
            stretch of a raw recording's own (`crossfusor.data.recorded_noise`: ``FILE`` or
            ``FILE@PART``), as recorded; "" for none.
    """

    noise_m: float = 0.0
    noise_min_m: float = 0.0
    noise_frames: float = 2.0
    length_m: float = 0.0
    drop_follower: float = 0.0
    share: float = 1.0
    smooth: float = 0.0
    smooth_alpha: float = 0.1
    assumed_length: float = 0.0
    speed_offset: float = 0.0
    speed_share: float = 0.0
    noisy_future: bool = False
    recorded_noise: str = ""

    def __post_init__(self) -> None:
        for name in ("noise_m", "noise_min_m", "noise_frames", "length_m", "assumed_length", "speed_offset"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}", field=name)
        if self.noise_min_m > self.noise_m:
            raise ConfigError(f"noise_min_m must be at most the top noise level ({self.noise_m} m), "
                              f"got {self.noise_min_m}", field="noise_min_m")
        if not (isinstance(self.smooth_alpha, (int, float)) and 0 < self.smooth_alpha <= MAX_SMOOTH_ALPHA):
            raise ConfigError(f"smooth_alpha must be in (0, {MAX_SMOOTH_ALPHA}], got {self.smooth_alpha!r}",
                              field="smooth_alpha")
        for name in ("drop_follower", "share", "smooth", "speed_share"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ConfigError(f"{name} must be a share in [0, 1], got {value!r}", field=name)
        if not isinstance(self.noisy_future, bool):
            raise ConfigError(f"noisy_future must be true or false, got {self.noisy_future!r}", field="noisy_future")
        if self.noisy_future and self.smooth > 0:
            raise ConfigError("noisy-future is a raw source's future: it does not go with smooth:A (a "
                              "tracker's future is its own output)", field="noisy_future")
        if not isinstance(self.recorded_noise, str):
            raise ConfigError(f"recorded_noise must be a file (FILE or FILE@PART), got {self.recorded_noise!r}",
                              field="recorded_noise")
        if self.recorded_noise and self.noise_m > 0:
            raise ConfigError("recorded noise takes the place of the synthetic noise: give one of them, "
                              f"not both (noise {self.noise_m} m)", field="recorded_noise")
        if self.noisy_future and self.noise_m == 0 and not self.recorded_noise:
            raise ConfigError("noisy-future continues the position noise into the future: give its "
                              "level too (noise:M) or recorded noise (recorded-noise:FILE)", field="noisy_future")

    @property
    def active(self) -> bool:
        noisy = self.noise_m > 0 or self.length_m > 0 or bool(self.recorded_noise)
        return (noisy and self.share > 0 or self.drop_follower > 0
                or self.smooth > 0 or self.assumed_length > 0 or self.moves_speed)

    def check_readable(self, flag: str) -> None:
        """Read the recorded noise's file now (once a process), so that a command names a bad
        one before it writes anything.

        Raises:
            ConfigError: naming `flag`, the file and what is wrong with it.
        """
        if self.recorded_noise:
            try:
                load_bank(self.recorded_noise).starts(WINDOW_NOISE_FRAMES)
            except (ConfigError, DataError) as exc:
                raise ConfigError(f"{flag}: {exc}") from None

    @property
    def moves_speed(self) -> bool:
        """Whether it gives windows a speed offset (which moves their future by frame)."""
        return self.speed_offset > 0 and self.speed_share > 0

    @classmethod
    def parse(cls, spec: str) -> Augmentation:
        """A command-line spec: "noise:0.12", "noise:0.04-0.16" (each window's level drawn
        log-uniformly between the two), "length:0.5", "smooth:A" (a tracker, alpha drawn
        from A to 0.5), "no-follower", "assume-length:L" (every vehicle taken as L m long),
        "noisy-future" (with noise:M or recorded noise, the noise goes on through the scored future),
        "recorded-noise:FILE" or "recorded-noise:FILE@PART" (a raw recording's own noise in
        place of noise:M; `crossfusor.data.recorded_noise`), or several joined by "+"
        ("noise:0.12+smooth:0.1"); every window is perturbed.

        Raises:
            ConfigError: naming the part that is not understood.
        """
        kw: dict[str, float] = {}
        for part in spec.split("+"):
            name, _, value = part.partition(":")
            key = {"noise": "noise_m", "length": "length_m", "assume-length": "assumed_length"}.get(name)
            if part == "no-follower":
                kw["drop_follower"] = 1.0
            elif part == "noisy-future":
                kw["noisy_future"] = True
            elif name == "recorded-noise" and value:
                kw["recorded_noise"] = value
            elif name == "smooth" and value:
                try:
                    kw["smooth"], kw["smooth_alpha"] = 1.0, float(value)
                except ValueError:
                    raise ConfigError(f"perturbation {part!r}: {value!r} is not a number") from None
            elif name == "noise" and "-" in value and not _is_number(value):  # a range A-B
                low, _, high = value.partition("-")
                try:
                    kw["noise_min_m"], kw["noise_m"] = float(low), float(high)
                except ValueError:
                    raise ConfigError(f"perturbation {part!r}: {value!r} is not a range A-B of numbers") from None
                if not (0 < kw["noise_min_m"] <= kw["noise_m"] and math.isfinite(kw["noise_m"])):
                    raise ConfigError(f"perturbation {part!r}: a noise range needs 0 < A <= B")
            elif key is not None and value:
                try:
                    kw[key] = float(value)
                except ValueError:
                    raise ConfigError(f"perturbation {part!r}: {value!r} is not a number") from None
                if not (math.isfinite(kw[key]) and kw[key] > 0):
                    raise ConfigError(f"perturbation {part!r}: {name} must be a finite number > 0")
            else:
                raise ConfigError(f"perturbation {part!r}: expected noise:M, noise:A-B, length:M, smooth:A, "
                                  "assume-length:L, no-follower, noisy-future or recorded-noise:FILE")
        return cls(**kw)

    @classmethod
    def from_flag(cls, flag: str, spec: str) -> Augmentation:
        """A command line's perturbation: "none" (none, inactive) or a `parse` spec.

        Raises:
            ConfigError: as `parse`, naming `flag`.
        """
        try:
            return cls() if spec == "none" else cls.parse(spec)
        except ConfigError as exc:
            raise ConfigError(f"{flag}: {exc}") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _smooth_noise(shape: tuple[int, ...], aug: Augmentation, gen: torch.Generator,
                  device: torch.device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """[..., HIST + SPEED_LAG] noise of standard deviation `aug.noise_m` (or, with
    `aug.noise_min_m`, a level per window drawn log-uniformly between the two), smoothed over
    `aug.noise_frames` frames; and the white draws [..., HIST + SPEED_LAG + 2 half] and the
    level [B, 1, ...] it was made from, for `_future_noise`."""
    n = HIST + SPEED_LAG
    half = int(math.ceil(3 * aug.noise_frames))
    white = torch.randn((*shape, n + 2 * half), generator=gen, device=device)
    if aug.noise_min_m > 0:
        lo, hi = math.log(aug.noise_min_m), math.log(aug.noise_m)
        u = torch.rand((shape[0], *(1,) * len(shape)), generator=gen, device=device, dtype=white.dtype)
        level = torch.exp(lo + (hi - lo) * u)
    else:
        level = torch.full((shape[0], *(1,) * len(shape)), aug.noise_m, device=device, dtype=white.dtype)
    return level * _smoothed(white, aug), white, level


def _smoothed(white: torch.Tensor, aug: Augmentation) -> torch.Tensor:
    """White draws [..., T] through the noise's Gaussian kernel (unit variance out for unit
    variance in): [..., T - 2 half]."""
    if aug.noise_frames <= 0:
        return white
    half = int(math.ceil(3 * aug.noise_frames))
    t = torch.arange(-half, half + 1, device=white.device, dtype=white.dtype)
    kernel = torch.exp(-0.5 * (t / aug.noise_frames) ** 2)
    kernel = kernel / kernel.norm()
    out = torch.nn.functional.conv1d(white.reshape(-1, 1, white.shape[-1]), kernel.view(1, 1, -1))
    return out.reshape(*white.shape[:-1], out.shape[-1])


def _future_noise(white: torch.Tensor, level: torch.Tensor, aug: Augmentation,
                  gen: torch.Generator) -> torch.Tensor:
    """[..., SPEED_LAG + FUT] the history's noise process (`_smooth_noise`'s white draws and
    level) carried on over the future's frames, from SPEED_LAG frames before the first: drawn
    after everything else, so that the history's perturbation is the same with it as without."""
    extra = torch.randn((*white.shape[:-1], FUT), generator=gen, device=white.device, dtype=white.dtype)
    n = level * _smoothed(torch.cat([white, extra], dim=-1), aug)
    return n[..., HIST:]


def _noise_moves(n: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """What position noise [B, 3, SPEED_LAG + T] (m) adds to T frames of positions, speeds (the
    causal 4-frame difference) and the two spacings: [B, 3, T], [B, 3, T], [B, 2, T]."""
    return (n[..., SPEED_LAG:], (n[..., SPEED_LAG:] - n[..., :-SPEED_LAG]) / (SPEED_LAG * DT),
            torch.stack([n[:, 0] - n[:, 1], n[:, 1] - n[:, 2]], dim=1)[..., SPEED_LAG:])


class Perturbed(NamedTuple):
    """Perturbed histories in `History`'s layout; `shift` [B] (m): what was added to every
    position so that the study vehicle's last observed position is what it was (0, the future's
    origin, in every window); `speed_offset` [B] (m/s), the common speed offset (0 without
    one); and, with `Augmentation.noisy_future`, `future_noise` [B, 3, SPEED_LAG + FUT] (m), each
    vehicle's position noise over the future's frames and the SPEED_LAG frames before them (None
    without). A window's future must get them all, ``future + shift + speed_offset * t + noise``
    at t s after the last observed frame (`seen_future`), to stay in the frame the model sees."""

    x: torch.Tensor
    v: torch.Tensor
    gap: torch.Tensor
    shift: torch.Tensor
    speed_offset: torch.Tensor
    future_noise: torch.Tensor | None = None

    def seen_future(self, future: torch.Tensor) -> torch.Tensor:
        """[B, 50] the study vehicle's `future` positions (m) in the perturbed window's frame."""
        t = torch.as_tensor(future_times(), dtype=future.dtype, device=future.device)
        seen = (future + self.shift[:, None].to(future.dtype)
                + self.speed_offset[:, None].to(future.dtype) * t[None])
        if self.future_noise is not None:
            seen = seen + self.future_noise[:, 1, SPEED_LAG:].to(future.dtype)
        return seen


def perturb(x: torch.Tensor, v: torch.Tensor, gap: torch.Tensor, aug: Augmentation,
            gen: torch.Generator) -> Perturbed:
    """Perturbed copies of histories in `History`'s layout: x, v [B, 3, 30] (leader, study,
    follower; m, m/s), gap [B, 2, 30] (m), every position shifted so that the study vehicle's
    last one is as it was in `x` (`Perturbed.shift`). Draws from `gen` only."""
    b, device = x.shape[0], x.device
    origin = x[:, 1, -1].clone()
    x, v, gap = x.clone(), v.clone(), gap.clone()
    offset = torch.zeros(b, dtype=x.dtype, device=device)
    if aug.moves_speed:
        offset = _speed_offset(v, aug, gen)
        t = (torch.arange(x.shape[-1], device=device, dtype=x.dtype) - (x.shape[-1] - 1)) * DT
        x = x + offset[:, None, None] * t
        v = v + offset[:, None, None]
    if aug.drop_follower > 0:
        drop = torch.rand(b, generator=gen, device=device) < aug.drop_follower
        study_length = (x[:, 1, -1] - x[:, 2, -1] - gap[:, 1, -1])[:, None]
        x[drop, 2] = (x[:, 1] - study_length - VIRTUAL_GAP)[drop]
        v[drop, 2] = v[drop, 1]
        gap[drop, 1] = VIRTUAL_GAP
    if aug.assumed_length > 0:
        virtual = torch.all(gap[:, 1] == VIRTUAL_GAP, dim=-1)
        x[virtual, 2] = x[virtual, 1] - aug.assumed_length - VIRTUAL_GAP
        gap = torch.stack([x[:, 0] - x[:, 1], x[:, 1] - x[:, 2]], dim=1) - aug.assumed_length
        gap[virtual, 1] = VIRTUAL_GAP
    hit = (torch.rand(b, generator=gen, device=device) < aug.share).to(x.dtype)[:, None, None]
    future_noise = None
    if aug.recorded_noise:  # history and future in one draw, so a noisy future moves no history
        recorded = load_bank(aug.recorded_noise).draw((b, 3), WINDOW_NOISE_FRAMES, gen, device, x.dtype)
        dx, dv, dgap = _noise_moves(recorded[..., :SPEED_LAG + HIST] * hit)
        x, v, gap = x + dx, v + dv, gap + dgap
    elif aug.noise_m > 0:
        n, white, level = _smooth_noise((b, 3), aug, gen, device)
        dx, dv, dgap = _noise_moves(n * hit)
        x, v, gap = x + dx, v + dv, gap + dgap
    if aug.length_m > 0:
        err = aug.length_m * torch.randn((b, 2, 1), generator=gen, device=device) * hit
        gap = gap - err  # err[:, 0]: the leader's length, err[:, 1]: the study vehicle's
    if aug.smooth > 0:
        x, v, gap = _smooth(x, v, gap, aug, gen)
    if aug.noisy_future:
        future_noise = (recorded[..., HIST:] if aug.recorded_noise else _future_noise(white, level, aug, gen)) * hit
    shift = origin - x[:, 1, -1]  # the spacings and speeds are unchanged by a common shift
    return Perturbed(x + shift[:, None, None], v, gap, shift, offset, future_noise)


def _speed_offset(v: torch.Tensor, aug: Augmentation, gen: torch.Generator) -> torch.Tensor:
    """[B] (m/s) a share `aug.speed_share` of the windows get an offset drawn from
    [-aug.speed_offset, aug.speed_offset], raised to keep every observed speed at 0 or more."""
    b, device = v.shape[0], v.device
    draw = (2 * torch.rand(b, generator=gen, device=device, dtype=v.dtype) - 1) * aug.speed_offset
    hit = torch.rand(b, generator=gen, device=device) < aug.speed_share
    floor = -v.amin(dim=(1, 2)).clamp(min=0)
    return torch.where(hit, torch.maximum(draw, floor), torch.zeros_like(draw))


def _smooth(x: torch.Tensor, v: torch.Tensor, gap: torch.Tensor, aug: Augmentation,
            gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A share `aug.smooth` of the windows through an alpha-beta tracker (the module's
    docstring); the others as they are."""
    b, device = x.shape[0], x.device
    alpha = aug.smooth_alpha + (MAX_SMOOTH_ALPHA - aug.smooth_alpha) * torch.rand(
        (b, 1), generator=gen, device=device, dtype=x.dtype)
    beta = alpha**2 / (2 - alpha)
    level, step = x[..., 0], v[..., 0] * DT
    xs, vs = [level], [v[..., 0]]
    for t in range(1, x.shape[-1]):
        guess = level + step
        miss = x[..., t] - guess
        level, step = guess + alpha * miss, step + beta * miss
        xs.append(level)
        vs.append(step / DT)
    hit = (torch.rand(b, generator=gen, device=device) < aug.smooth)[:, None, None]
    xs = torch.where(hit, torch.stack(xs, dim=-1), x)
    vs = torch.where(hit, torch.stack(vs, dim=-1), v)
    dx = xs - x
    gap = gap + torch.stack([dx[:, 0] - dx[:, 1], dx[:, 1] - dx[:, 2]], dim=1)
    return xs, vs, gap


def _perturb_once(h: History, aug: Augmentation, seed: int) -> tuple[History, Perturbed]:
    """`h` perturbed once (seeded, in float64), and the `Perturbed` its futures are moved by."""
    gen = torch.Generator().manual_seed(seed)
    p = perturb(*(torch.as_tensor(a, dtype=torch.float64) for a in (h.x, h.v, h.gap)), aug, gen)
    return History(*(np.ascontiguousarray(a.numpy()) for a in (p.x, p.v, p.gap))), p


def perturb_history(h: History, aug: Augmentation, seed: int) -> tuple[History, np.ndarray]:
    """`h` perturbed once (seeded), the evaluation side of `perturb`, and its `shift` [N] (m):
    a future in the frame of the perturbed history is ``future + shift[:, None]``.

    Raises:
        ConfigError: for a speed offset or a noisy future, which move a future by frame
            (`perturb_scored`).
    """
    if aug.moves_speed:
        raise ConfigError("a speed offset moves the future by frame, not by a shift: perturb the "
                          "history with its future (perturb_scored, perturb_windows)", field="speed_offset")
    if aug.noisy_future:
        raise ConfigError("a noisy future moves the future by frame, not by a shift: perturb the "
                          "history with its future (perturb_scored, perturb_windows)", field="noisy_future")
    seen, p = _perturb_once(h, aug, seed)
    return seen, p.shift.numpy()


def perturb_scored(h: History, future: np.ndarray, aug: Augmentation, seed: int) -> tuple[History, np.ndarray]:
    """`h` perturbed once (seeded) and the study vehicle's `future` [N, 50] (m) seen from it."""
    seen, p = _perturb_once(h, aug, seed)
    return seen, p.seen_future(torch.as_tensor(future, dtype=torch.float64)).numpy()


def perturb_windows(windows: PlatoonWindows, aug: Augmentation, seed: int) -> PlatoonWindows:
    """`windows` with perturbed histories (`perturb_scored`), every vehicle's future positions
    moved with them (`Perturbed.shift`, and ``speed_offset * t``), the future's speeds by the
    speed offset, its spacings as recorded; with `Augmentation.noisy_future`, the future's
    positions, speeds and spacings get the noise as the history's do (length errors stay in the
    history: the future's spacings keep the recorded lengths)."""
    if len(windows) == 0 or not aug.active:
        return windows
    seen, p = _perturb_once(windows.history(), aug, seed)
    dtype = windows.x.dtype
    joined = [np.concatenate([new.astype(dtype), old[:, :, HIST:]], axis=2)
              for new, old in ((seen.x, windows.x), (seen.v, windows.v), (seen.gap, windows.gap))]
    offset = p.speed_offset.numpy()[:, None, None]
    joined[0][:, :, HIST:] += (p.shift.numpy()[:, None, None] + offset * future_times()[None, None]).astype(dtype)
    joined[1][:, :, HIST:] += offset.astype(dtype)
    if p.future_noise is not None:
        for part, moved in zip(joined, _noise_moves(p.future_noise)):
            part[:, :, HIST:] += moved.numpy().astype(dtype)
    return PlatoonWindows(*joined, windows.platoon, windows.start)
