"""Platoon windows (3 s history, 5 s future at 10 Hz) and the train/val/test splits.

A window is the unit every model, baseline and metric agrees on. Positions are
relative to the study vehicle's last observed position (frame 29), so the
target, ``future`` = study position over frames 30..79, starts near 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crossfusor.errors import DataError
from crossfusor.platoon import FRAME_DT, PlatoonSet

HIST = 30  # frames of history (3 s)
FUT = 50  # frames of future (5 s)
WINDOW = HIST + FUT
HORIZONS_S = (1, 2, 3, 4, 5)
SPLITS = ("test", "val", "all", "paper")


def future_times() -> np.ndarray:
    """[50] (s) time of each future frame after the last observed one: 0.1 .. 5.0."""
    return np.arange(1, FUT + 1) * FRAME_DT


@dataclass(frozen=True)
class History:
    """What a predictor may see: the 30 observed frames of N windows.

    Attributes:
        x: [N, 3, 30] (m) leader, study, follower positions, relative to the
            study vehicle's position at the last observed frame.
        v: [N, 3, 30] (m/s) speeds.
        gap: [N, 2, 30] (m) spacing leader-study and study-follower.
    """

    x: np.ndarray
    v: np.ndarray
    gap: np.ndarray

    def __post_init__(self) -> None:
        n = self.x.shape[0]
        expect = {"x": (n, 3, HIST), "v": (n, 3, HIST), "gap": (n, 2, HIST)}
        for name, shape in expect.items():
            a = getattr(self, name)
            if a.shape != shape:
                raise ValueError(f"History.{name} must be {shape}, got {a.shape}")

    def __len__(self) -> int:
        return self.x.shape[0]

    def check_finite(self) -> None:
        for name in ("x", "v", "gap"):
            a = getattr(self, name)
            if not np.all(np.isfinite(a)):
                bad = int(np.argwhere(~np.isfinite(a))[0][0])
                raise ValueError(f"History.{name} has non-finite values (first in window {bad})")


@dataclass(frozen=True)
class PlatoonWindows:
    """N windows of 80 frames.

    Attributes:
        x: [N, 3, 80] (m) positions relative to the study's position at frame 29.
        v: [N, 3, 80] (m/s).
        gap: [N, 2, 80] (m).
        platoon: [N] index of the platoon in the `PlatoonSet` it was cut from.
        start: [N] first frame of the window within its platoon.
    """

    x: np.ndarray
    v: np.ndarray
    gap: np.ndarray
    platoon: np.ndarray
    start: np.ndarray

    def __len__(self) -> int:
        return self.x.shape[0]

    def history(self) -> History:
        return History(self.x[:, :, :HIST], self.v[:, :, :HIST], self.gap[:, :, :HIST])

    @property
    def future(self) -> np.ndarray:
        """[N, 50] (m) the study vehicle's future positions, the target."""
        return self.x[:, 1, HIST:]

    def subset(self, idx: np.ndarray) -> PlatoonWindows:
        return PlatoonWindows(self.x[idx], self.v[idx], self.gap[idx], self.platoon[idx],
                              self.start[idx])

    @staticmethod
    def concat(parts: list[PlatoonWindows]) -> PlatoonWindows:
        return PlatoonWindows(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                                ("x", "v", "gap", "platoon", "start")))


def make_windows(platoons: PlatoonSet, stride: int = 1) -> PlatoonWindows:
    """Cut every platoon into 80-frame windows every `stride` frames (vectorised)."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1 frame, got {stride}")
    lengths = np.array([len(p) for p in platoons], dtype=np.int64)
    if np.any(lengths < WINDOW):
        raise DataError(f"platoons shorter than {WINDOW} frames cannot be cut into windows")
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    counts = (lengths - WINDOW) // stride + 1
    platoon = np.repeat(np.arange(len(lengths)), counts)
    start = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)) * stride
    if len(platoons) == 0:
        z = np.zeros((0, 3, WINDOW), np.float32)
        return PlatoonWindows(z, z.copy(), np.zeros((0, 2, WINDOW), np.float32),
                              platoon, start)
    cols = (offsets[platoon] + start)[:, None] + np.arange(WINDOW)

    def cut(name: str) -> np.ndarray:  # [C, F] -> [N, C, 80], gathered once, contiguous
        series = np.concatenate([getattr(p, name) for p in platoons], axis=1)
        return np.ascontiguousarray(series.T[cols].transpose(0, 2, 1))

    x = cut("x")
    x -= x[:, 1:2, HIST - 1: HIST]  # relative in float64, then stored as float32
    return PlatoonWindows(x.astype(np.float32), cut("v").astype(np.float32),
                          cut("gap").astype(np.float32), platoon, start)


def split_windows(
    windows: PlatoonWindows,
    platoons: PlatoonSet,
    split: str,
    seed: int = 0,
    fractions: tuple[float, float, float] = (0.7, 0.1, 0.2),
) -> dict[str, PlatoonWindows]:
    """Split into ``train``, ``val`` and ``test`` windows.

    * ``test`` / ``val``: by platoon, never by window, seeded, within each
      source file (so every source is in every part); a study vehicle's runs
      stay in one part. Parts get about `fractions` of the windows.
    * ``all``: every window is test (data no model has seen).
    * ``paper``: the paper's protocol, a seeded random 90/10 split of windows
      (train keeps 10% of its windows for validation). Windows overlap by up
      to 79 of 80 frames, so this split LEAKS: report it as such.

    Raises:
        DataError: if a part that the split needs ends up empty.
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    rng = np.random.default_rng(seed)
    n = len(windows)
    if split == "all":
        parts = {"train": np.zeros(0, int), "val": np.zeros(0, int), "test": np.arange(n)}
    elif split == "paper":
        perm = rng.permutation(n)
        n_test = int(round(0.1 * n))
        n_val = int(round(0.1 * (n - n_test)))
        parts = {"test": np.sort(perm[:n_test]), "val": np.sort(perm[n_test:n_test + n_val]),
                 "train": np.sort(perm[n_test + n_val:])}
    else:
        part_of = platoon_parts(platoons, windows, rng, fractions)
        parts = {name: np.flatnonzero(part_of[windows.platoon] == i)
                 for i, name in enumerate(("train", "val", "test"))}
    for name in ("train", "val", "test") if split != "all" else ("test",):
        if parts[name].size == 0:
            raise DataError(
                f"split '{split}' leaves '{name}' empty ({len(platoons)} platoons, {n} windows): "
                f"give more data or use --split all"
            )
    return {k: windows.subset(v) for k, v in parts.items()}


def platoon_parts(platoons: PlatoonSet, windows: PlatoonWindows, rng: np.random.Generator,
                  fractions: tuple[float, float, float]) -> np.ndarray:
    """[P] part (0 train, 1 val, 2 test) of each platoon."""
    if not np.isclose(sum(fractions), 1.0):
        raise ValueError(f"fractions must add up to 1, got {fractions}")
    n_win = np.bincount(windows.platoon, minlength=len(platoons))
    part = np.full(len(platoons), -1)
    group_of: dict[tuple[str, str, int], list[int]] = {}
    for i, p in enumerate(platoons):
        group_of.setdefault((p.source, p.location, p.vehicle_ids[1]), []).append(i)
    by_source: dict[str, list[list[int]]] = {}
    for (src, _, _), members in sorted(group_of.items()):
        by_source.setdefault(src, []).append(members)
    bounds = np.cumsum(fractions)[:2]
    for src in sorted(by_source):
        groups = by_source[src]
        order = rng.permutation(len(groups))
        sizes = np.array([n_win[groups[g]].sum() for g in order], dtype=float)
        # Each group goes to the part that holds the middle of its windows.
        mid = (np.cumsum(sizes) - sizes / 2) / max(sizes.sum(), 1.0)
        for g, m in zip(order, mid):
            part[groups[g]] = int(np.searchsorted(bounds, m))
    return part

