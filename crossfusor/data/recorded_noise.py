"""Position noise as a raw recording has it: each vehicle's recorded positions less a smooth
fit of them, kept as stretches of consecutive frames to draw from.

The synthetic noise of `crossfusor.data.augment` is Gaussian and of one level a window. The
raw NGSIM rows' is not: less their Savitzky-Golay fit (`RESIDUAL_FRAMES` frames, a quadratic)
the raw US-101 positions keep 0.057 m of standard deviation, 2.24 m/s^2 in their second
difference (the data folder's README gives 2.27 for the raw rows, the median over vehicles) and a
kurtosis near 90 (3 for Gaussian noise): long clean stretches and short jumps. The same fit
leaves 0.003 m on the smoothed I-80 pair files, so what it takes from raw rows is the noise, not
the motion.

A `NoiseBank` holds those residuals of one file, or of one time block of it (``@train``,
``@val``, ``@test``, ``@held-out``: its val and test blocks; the split's bounds,
`crossfusor.data.windows.time_blocks`), and draws stretches of them as recorded, one vehicle
and stretch per slot: ``recorded-noise:FILE[@PART]`` in `Augmentation.parse`.
``python -m crossfusor.data.recorded_noise FILE[@PART] ...`` prints each bank's level and tails.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from scipy.signal import savgol_filter

from crossfusor.data.ngsim import VehicleRows, read_csv_export, read_release_file
from crossfusor.data.platoon import FRAME_DT
from crossfusor.errors import ConfigError, DataError

#: The smooth fit's window [frames] and polynomial order.
RESIDUAL_FRAMES = 21
RESIDUAL_ORDER = 2
#: Which frames of the file the bank keeps (`crossfusor.data.windows.time_blocks`' parts).
PARTS = ("all", "train", "val", "test", "held-out")


@dataclass(frozen=True)
class NoiseBank:
    """Residual positions [m] of one file's vehicles, run after run (`residual`), and where
    each stretch of `length` frames inside one run starts (`starts`).

    Attributes:
        residual: [K] float64, every run's residuals end to end.
        run_starts: [R] the first index of each run in `residual`; `run_lengths` [R] its length.
        source: the file and part it came from, for messages.
    """

    residual: np.ndarray
    run_starts: np.ndarray
    run_lengths: np.ndarray
    source: str
    _on: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # (length, device, dtype)

    def starts(self, length: int) -> np.ndarray:
        """[S] every index of `residual` where `length` frames of one run begin.

        Raises:
            DataError: if no run is that long.
        """
        ok = self.run_lengths >= length
        if not ok.any():
            raise DataError(f"{self.source}: no vehicle has {length} consecutive frames of residuals "
                            f"(longest {int(self.run_lengths.max(initial=0))})")
        return np.concatenate([s + np.arange(n - length + 1) for s, n in
                               zip(self.run_starts[ok], self.run_lengths[ok])])

    def draw(self, shape: tuple[int, ...], length: int, gen: torch.Generator,
             device: torch.device, dtype: torch.dtype) -> torch.Tensor:
        """[*shape, length] stretches of residuals, each from one run, drawn uniformly over
        the stretches with `gen` (on `device`)."""
        key = (length, str(device), dtype)
        if key not in self._on:
            self._on[key] = (torch.as_tensor(self.starts(length), device=device),
                             torch.as_tensor(self.residual, device=device, dtype=dtype))
        starts, residual = self._on[key]
        pick = torch.randint(len(starts), shape, generator=gen, device=device)
        return residual[starts[pick][..., None] + torch.arange(length, device=device)]

    def stats(self, length: int = 0) -> dict[str, float]:
        """The residuals' standard deviation [m], kurtosis, and the standard deviation of their
        second difference [m/s^2] within runs: over every run (`length` 0), or as draws of
        `length` frames read them (each frame weighted by the stretches that hold it).

        Raises:
            DataError: if no run is `length` frames long.
        """
        if length:
            cover = np.zeros(self.residual.size + 1)
            starts = self.starts(length)
            np.add.at(cover, starts, 1.0)
            np.add.at(cover, starts + length, -1.0)
            weight = np.cumsum(cover)[:-1]
        else:
            weight = np.ones(self.residual.size)
        inner = np.zeros(self.residual.size, bool)  # frames with a neighbour on both sides in their run
        for s, n in zip(self.run_starts, self.run_lengths):
            inner[s + 1:s + n - 1] = True
        e, w = self.residual, weight / weight.sum()
        mean = float(np.sum(w * e))
        var = float(np.sum(w * (e - mean) ** 2))
        d2 = np.zeros_like(e)
        d2[1:-1] = (e[2:] - 2 * e[1:-1] + e[:-2]) / FRAME_DT**2
        wi = weight * inner
        d2_mean = np.sum(wi * d2) / wi.sum()
        return {"std_m": var**0.5, "kurtosis": float(np.sum(w * (e - mean) ** 4) / var**2),
                "second_difference_std": float(np.sqrt(np.sum(wi * (d2 - d2_mean) ** 2) / wi.sum())),
                "frames": int(np.count_nonzero(weight))}


def residuals(rows: VehicleRows, keep: np.ndarray | None = None, source: str = "") -> NoiseBank:
    """The bank of `rows`' residual positions: each vehicle's runs of consecutive frames (of
    a recording, among the rows where `keep` is true) less their Savitzky-Golay fit, the fit's
    half-window cut from each end of a run. Runs of the fit's window or fewer frames are left out."""
    keep = np.ones(len(rows.y), bool) if keep is None else keep
    order = np.lexsort((rows.frame[keep], rows.vehicle[keep], rows.group[keep]))
    vehicle, frame, group = (a[keep][order] for a in (rows.vehicle, rows.frame, rows.group))
    y = rows.y[keep][order]
    breaks = np.flatnonzero((np.diff(frame) != 1) | (np.diff(vehicle) != 0) | (np.diff(group) != 0)) + 1
    half = RESIDUAL_FRAMES // 2
    parts, lengths = [], []
    for run in np.split(y, breaks):
        if len(run) < RESIDUAL_FRAMES + 1:
            continue
        parts.append((run - savgol_filter(run, RESIDUAL_FRAMES, RESIDUAL_ORDER))[half:-half])
        lengths.append(len(parts[-1]))
    lengths = np.asarray(lengths, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if len(lengths) else lengths
    residual = np.concatenate(parts) if parts else np.zeros(0)
    return NoiseBank(residual, starts, lengths, source or rows.source)


def parse_spec(spec: str) -> tuple[Path, str]:
    """"FILE" or "FILE@PART" -> (file, part).

    Raises:
        ConfigError: for a part outside `PARTS`.
    """
    path, at, part = spec.rpartition("@")
    if not at:
        path, part = spec, "all"
    if part not in PARTS:
        raise ConfigError(f"recorded noise {spec!r}: part {part!r} is not one of {', '.join(PARTS)}")
    if not path:
        raise ConfigError(f"recorded noise {spec!r}: give the file of raw rows (FILE or FILE@PART)")
    return Path(path), part


@functools.lru_cache(maxsize=8)
def load_bank(spec: str) -> NoiseBank:
    """The bank of a raw NGSIM file (release layout or the CSV export), or of one time block
    of it: ``FILE`` or ``FILE@PART`` (`PARTS`). Read once a process.

    Raises:
        ConfigError: for an unknown part.
        DataError: for a file that is not raw NGSIM rows, or a part with no residuals.
    """
    from crossfusor.data.loading import detect_kind, load_platoons
    from crossfusor.data.windows import time_blocks

    path, part = parse_spec(spec)
    kind = detect_kind(path)
    if kind not in ("release", "csv-export"):
        raise DataError(f"{path}: recorded noise needs raw NGSIM rows (a release file or the CSV "
                        f"export), not {kind} (smoothed or reconstructed positions carry no sensor noise)")
    rows = read_release_file(path) if kind == "release" else read_csv_export(path)
    keep = None
    if part != "all":
        bounds = time_blocks(load_platoons(path, progress=False)).bounds
        if not any(name in bounds for name in rows.group_names):
            raise DataError(f"{spec}: no recording of {path} has time blocks (no platoon of 80 frames), so "
                            f"it has no {part} block; give the whole file")
        keep = np.zeros(len(rows.y), bool)
        for g, name in enumerate(rows.group_names):
            if name not in bounds:
                continue  # a recording without platoons has no blocks
            f1, f2 = bounds[name]
            lo, hi = {"train": (None, f1), "val": (f1, f2), "test": (f2, None), "held-out": (f1, None)}[part]
            here = rows.group == g
            if lo is not None:
                here &= rows.frame >= lo
            if hi is not None:
                here &= rows.frame < hi
            keep |= here
    bank = residuals(rows, keep, source=spec)
    if bank.residual.size == 0:
        raise DataError(f"{spec}: no vehicle has {RESIDUAL_FRAMES + 1} consecutive frames to take residuals from")
    return bank


def main(argv: list[str] | None = None) -> int:
    """``python -m crossfusor.data.recorded_noise FILE[@PART] ...``: each bank's residuals, a line each."""
    import argparse
    import sys

    p = argparse.ArgumentParser(prog="python -m crossfusor.data.recorded_noise",
                                description="The position noise of raw NGSIM rows (their positions less a "
                                            f"{RESIDUAL_FRAMES}-frame quadratic fit): its level, tails and "
                                            "roughness, per file or time block (@train, @val, @test, @held-out)")
    p.add_argument("spec", nargs="+", metavar="FILE[@PART]")
    args = p.parse_args(argv)
    try:
        banks = [(spec, load_bank(spec)) for spec in args.spec]
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from crossfusor.data.augment import WINDOW_NOISE_FRAMES as window  # augment imports this module

    for spec, bank in banks:
        for label, s in (("every run", bank.stats()), (f"as draws of a window's {window} frames read it",
                                                       bank.stats(window))):
            print(f"{spec}, {label}: {s['frames']} frames; standard deviation {s['std_m']:.3f} m, kurtosis "
                  f"{s['kurtosis']:.1f} (Gaussian: 3), second difference {s['second_difference_std']:.2f} m/s^2")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
