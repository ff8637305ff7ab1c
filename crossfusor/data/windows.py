"""Platoon windows (3 s history, 5 s future at 10 Hz) and the train/val/test splits.

A window is the unit every model, baseline and metric agrees on. Positions are
relative to the study vehicle's last observed position (frame 29), so the
target, ``future`` = study position over frames 30..79, starts near 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crossfusor.data.platoon import FRAME_DT, PlatoonSet
from crossfusor.errors import DataError

HIST = 30  # frames of history (3 s)
FUT = 50  # frames of future (5 s)
WINDOW = HIST + FUT
HORIZONS_S = (1, 2, 3, 4, 5)
SPLITS = ("test", "val", "all", "paper")
SPLIT_SCHEME = "time-blocks"  # recorded in checkpoints: what "test" meant when they trained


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
    counts = (lengths - WINDOW) // stride + 1
    platoon = np.repeat(np.arange(len(lengths)), counts)
    start = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)) * stride
    return windows_at(platoons, platoon, start)


def windows_at(platoons: PlatoonSet, platoon: np.ndarray, start: np.ndarray) -> PlatoonWindows:
    """The windows of `platoons` [platoon] starting at frame `start` (both [N]) of each."""
    platoon, start = np.asarray(platoon, np.int64), np.asarray(start, np.int64)
    if len(platoon) == 0:
        z = np.zeros((0, 3, WINDOW), np.float32)
        return PlatoonWindows(z, z.copy(), np.zeros((0, 2, WINDOW), np.float32), platoon, start)
    lengths = np.array([len(p) for p in platoons], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    cols = (offsets[platoon] + start)[:, None] + np.arange(WINDOW)

    def cut(name: str) -> np.ndarray:  # [C, F] -> [N, C, 80], gathered once, contiguous
        series = np.concatenate([getattr(p, name) for p in platoons], axis=1)
        return np.ascontiguousarray(series.T[cols].transpose(0, 2, 1))

    x = cut("x")
    x -= x[:, 1:2, HIST - 1: HIST]  # relative in float64, then stored as float32
    return PlatoonWindows(x.astype(np.float32), cut("v").astype(np.float32),
                          cut("gap").astype(np.float32), platoon, start)


SPLIT_NOTES = {
    "test": "time blocks per recording: its earliest windows train, the next val, the last "
            "test (70/10/20 of the kept windows); a window is kept only inside one block, so no "
            "vehicle is in two parts at the same frames",
    "val": "the val block of the time-block split (for choices; test untouched)",
    "all": "every window is test (data no model has seen)",
    "paper": "LEAKY: the paper's protocol splits overlapping windows at random, so test windows "
             "share up to 79 of 80 frames with training windows",
}
FRACTIONS = (0.7, 0.1, 0.2)
PARTS = ("train", "val", "test")


@dataclass(frozen=True)
class TimeBlocks:
    """Frame bounds of the time-block split, per recording (platoon `location`).

    Frames ``< f1`` are train, ``[f1, f2)`` val, ``>= f2`` test. The bounds of a
    recording depend on that recording's platoons alone, never on which other
    sources are loaded, and on no seed.
    """

    bounds: dict[str, tuple[int, int]]

    def parts_of(self, windows: PlatoonWindows, platoons: PlatoonSet,
                 default: str | None = None) -> np.ndarray:
        """[N] part of each window: 0 train, 1 val, 2 test, -1 across a bound.

        A window of a recording without bounds goes to `default` ('train'), or
        raises DataError when `default` is None.
        """
        first = np.array([p.first_frame for p in platoons], dtype=np.int64)
        loc = [p.location for p in platoons]
        lo = first[windows.platoon] + windows.start
        hi = lo + WINDOW  # exclusive
        f1 = np.empty(len(platoons), dtype=np.int64)
        f2 = np.empty(len(platoons), dtype=np.int64)
        for i, name in enumerate(loc):
            if name in self.bounds:
                f1[i], f2[i] = self.bounds[name]
            elif default is None:
                raise DataError(f"no time blocks for recording '{name}' (known: "
                                f"{', '.join(sorted(self.bounds)) or 'none'})")
            else:
                big = np.iinfo(np.int64).max // 4  # every frame before f1: train
                f1[i] = f2[i] = big
        a, b = f1[windows.platoon], f2[windows.platoon]
        part = np.full(len(windows), -1, dtype=np.int64)
        part[hi <= a] = 0
        part[(lo >= a) & (hi <= b)] = 1
        part[lo >= b] = 2
        return part


def time_blocks(platoons: PlatoonSet, fractions: tuple[float, float, float] = FRACTIONS,
                tolerance: float = 0.03) -> TimeBlocks:
    """Bounds per recording that keep the most windows (stride 1) while each part's
    share of the kept windows is within `tolerance` of `fractions`.

    The windows across a bound are lost: on a short recording (the shared US-101
    file holds 105 s) that is a real cost, and the part sizes say it. Where no
    bounds meet the tolerance, the ones closest to `fractions` (largest share
    error smallest) are taken.
    """
    if len(fractions) != 3 or not np.isclose(sum(fractions), 1.0) or min(fractions) <= 0:
        raise ValueError(f"fractions must be three positive shares adding up to 1, got {fractions}")
    starts: dict[str, list[np.ndarray]] = {}
    for p in platoons:
        if len(p) >= WINDOW:
            starts.setdefault(p.location, []).append(
                np.arange(p.first_frame, p.first_frame + len(p) - WINDOW + 1))
    return TimeBlocks({name: _best_bounds(np.concatenate(starts[name]), np.asarray(fractions),
                                          tolerance) for name in sorted(starts)})


def _best_bounds(starts: np.ndarray, fractions: np.ndarray, tolerance: float) -> tuple[int, int]:
    """(f1, f2) for windows starting at `starts` [N] frames: see `time_blocks`."""
    lo = int(starts.min())
    span = int(starts.max()) + WINDOW - lo + 1
    step = max(1, span // 600)  # a grid of at most ~600 x 600 bounds
    count = np.bincount(starts - lo, minlength=span + 1)
    before = np.concatenate([[0], np.cumsum(count)])  # before[k]: windows starting < lo + k
    grid = np.arange(0, span + 1, step)
    f1, f2 = grid[:, None], grid[None, :]
    n_train = np.broadcast_to(before[np.clip(f1 - WINDOW + 1, 0, span)], (grid.size, grid.size))
    n_val = np.where(f2 - WINDOW >= f1, before[np.clip(f2 - WINDOW + 1, 0, span)]
                     - before[np.clip(f1, 0, span)], 0)
    n_test = np.broadcast_to(before[-1] - before[np.clip(f2, 0, span)], (grid.size, grid.size))
    kept = n_train + n_val + n_test
    share = np.stack([n_train, n_val, n_test]) / np.maximum(kept, 1)
    err = np.abs(share - fractions[:, None, None]).max(axis=0)
    err = np.where((f2 >= f1) & (n_val > 0) & (n_test > 0) & (n_train > 0), err, np.inf)
    if np.isinf(err).all():
        raise DataError(f"a recording of {span} frames is too short for a train/val/test "
                        f"time split of {WINDOW}-frame windows; use --split all")
    ok = err <= tolerance
    score = np.where(ok, kept, -np.inf) if ok.any() else -err
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    return lo + int(grid[i]), lo + int(grid[j])


def split_windows(
    windows: PlatoonWindows,
    platoons: PlatoonSet,
    split: str,
    seed: int = 0,
    fractions: tuple[float, float, float] = FRACTIONS,
) -> dict[str, PlatoonWindows]:
    """Split into ``train``, ``val`` and ``test`` windows.

    * ``test`` / ``val``: contiguous time blocks per recording (`time_blocks`):
      the past predicts the future. A window is kept only if its 80 frames fall
      inside one block, so no (recording, vehicle, frame) is in two parts, in any
      slot. Deterministic: `seed` plays no part.
    * ``all``: every window is test (data no model has seen).
    * ``paper``: the paper's protocol, a seeded random 90/10 split of windows
      (train keeps 10% of its windows for validation). Windows overlap by up
      to 79 of 80 frames, so this split LEAKS: report it as such.

    Raises:
        DataError: if a part that the split needs ends up empty.
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    n = len(windows)
    if split == "all":
        parts = {"train": np.zeros(0, int), "val": np.zeros(0, int), "test": np.arange(n)}
    elif split == "paper":
        perm = np.random.default_rng(seed).permutation(n)
        n_test = int(round(0.1 * n))
        n_val = int(round(0.1 * (n - n_test)))
        parts = {"test": np.sort(perm[:n_test]), "val": np.sort(perm[n_test:n_test + n_val]),
                 "train": np.sort(perm[n_test + n_val:])}
    else:
        part_of = time_blocks(platoons, fractions).parts_of(windows, platoons)
        parts = {name: np.flatnonzero(part_of == i) for i, name in enumerate(PARTS)}
    for name in PARTS if split != "all" else ("test",):
        if parts[name].size == 0:
            raise DataError(
                f"split '{split}' leaves '{name}' empty ({len(platoons)} platoons, {n} windows): "
                f"give more data or use --split all"
            )
    return {k: windows.subset(v) for k, v in parts.items()}


def vehicle_frame_keys(windows: PlatoonWindows, platoons: PlatoonSet,
                       recordings: dict[str, int]) -> np.ndarray:
    """Unique int64 keys of every (recording, vehicle, frame) the windows hold, in any
    slot; virtual vehicles (id 0) are left out. `recordings` numbers the recordings
    (platoon `location`s) and grows as new ones are met, so keys of several calls compare."""
    if len(windows) == 0:
        return np.zeros(0, np.int64)
    rec = np.array([recordings.setdefault(p.location, len(recordings)) for p in platoons], np.int64)
    ids = np.array([p.vehicle_ids for p in platoons], np.int64)  # [P, 3]
    first = np.array([p.first_frame for p in platoons], np.int64)
    keys = []
    for lo in np.unique(windows.start // WINDOW):  # bounded memory on big window sets
        sel = windows.start // WINDOW == lo
        pl, st = windows.platoon[sel], windows.start[sel]
        frames = (first[pl] + st)[:, None] + np.arange(WINDOW)  # [n, 80]
        for slot in range(3):
            vid = ids[pl, slot]
            real = vid > 0
            k = (rec[pl][real, None] * 10_000_000 + vid[real, None]) * 10_000_000 + frames[real]
            keys.append(np.unique(k))
    return np.unique(np.concatenate(keys)) if keys else np.zeros(0, np.int64)


def shared_vehicle_frames(parts: dict[str, list[tuple[PlatoonWindows, PlatoonSet]]]) -> dict[str, int]:
    """How many (recording, vehicle, frame) each pair of parts shares, e.g.
    ``{"train~test": 0, ...}``. Each part is a list of (windows, the platoons they index),
    so extra training windows from other platoon sets join their part."""
    recordings: dict[str, int] = {}
    keys = {name: np.unique(np.concatenate([vehicle_frame_keys(w, ps, recordings) for w, ps in items]))
            for name, items in parts.items()}
    names = list(keys)
    return {f"{a}~{b}": int(np.intersect1d(keys[a], keys[b], assume_unique=True).size)
            for i, a in enumerate(names) for b in names[i + 1:]}


def extra_train_windows(extra: PlatoonSet, blocks: TimeBlocks, stride: int = 1
                        ) -> tuple[PlatoonWindows, dict[str, int]]:
    """The windows of extra training runs (`crossfusor.data.loading.load_leader_study_runs`)
    that lie wholly in their recording's train block; a recording with no blocks
    (not among the split's sources) is wholly train.

    Returns:
        the windows (indexing `extra`), and counts of the windows left out and why.
    """
    windows = make_windows(extra, stride)
    part = blocks.parts_of(windows, extra, default="train")
    keep = part == 0
    dropped = {"extra windows in the val or test block": int((part > 0).sum()),
               "extra windows across a block bound": int((part < 0).sum())}
    return windows.subset(np.flatnonzero(keep)), dropped
