"""One entry point for every data source: `load_platoons(path)`.

The reader is chosen by content, not by name:

1. a folder of leader-follower pair CSVs (``*_f<id>_l<id>.csv``);
2. the project's platoon file (``.npz`` with a ``format`` entry);
3. a text file whose first line has letters and commas: the NGSIM CSV export;
4. a text file of 18 whitespace-separated numbers a line: an NGSIM release file.

`load_leader_study_runs(path)` reads the same sources (not platoon files) for
every leader-study run, with a virtual follower: extra training data.

Parsed platoons are cached under ``$CROSSFUSOR_CACHE`` (default
``~/.cache/crossfusor``), keyed by the bytes of every input file and the
settings, so a second load skips parsing. ``cache=False`` turns it off.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from crossfusor.data.ngsim import (MIN_PLATOON_FRAMES, SPEEDS, extract_leader_study_runs, extract_platoons,
                                   read_csv_export, read_release_file)
from crossfusor.data.pairs import PAIR_NAME, is_pair_folder, read_leader_study_runs, read_pair_folder
from crossfusor.data.platoon import PlatoonSet, is_platoon_file, load_platoon_file, save_platoons
from crossfusor.errors import DataError

CACHE_VERSION = "2"


def cache_dir() -> Path:
    return Path(os.environ.get("CROSSFUSOR_CACHE", Path.home() / ".cache" / "crossfusor"))


def detect_kind(path: Path) -> str:
    """'pairs', 'platoons', 'csv-export' or 'release'; DataError if none fits."""
    if not path.exists():
        raise DataError(f"{path}: no such file or folder")
    if path.is_dir():
        if is_pair_folder(path):
            return "pairs"
        raise DataError(f"{path}: a folder with no pair files (<period>_f<follower>_l<leader>.csv)")
    if is_platoon_file(path):
        return "platoons"
    with open(path, "rb") as fh:
        head = fh.read(4096)
    first = head.split(b"\n", 1)[0].decode("utf-8", errors="replace").strip()
    if not first:
        raise DataError(f"{path}: empty first line; not an NGSIM file")
    if "," in first and any(c.isalpha() for c in first):
        return "csv-export"
    if len(first.split()) == 18:
        return "release"
    raise DataError(
        f"{path}:1: neither an NGSIM release line (18 whitespace-separated numbers, found "
        f"{len(first.split())} fields) nor a CSV header: {first[:80]!r}"
    )


def load_platoons(
    path: str | Path,
    *,
    location: str | None = None,
    smooth: int = 0,
    speed: str = "causal",
    min_frames: int = MIN_PLATOON_FRAMES,
    cache: bool = True,
    progress: bool = True,
) -> PlatoonSet:
    """Read platoons from any supported source (see module docstring).

    Args:
        path: a file or a pair folder.
        location: for the CSV export, keep this Location only (None: all).
        smooth: centred moving-average window [frames] applied to each
            platoon's positions and speeds, spacings recomputed from them; 0 or
            1 leaves the values as recorded (the default: raw NGSIM values).
        speed: for NGSIM rows, "causal" (the default: v_Vel two frames earlier, so every
            speed is known at its frame) or "published" (v_Vel as released, which looks
            two frames ahead); see `crossfusor.data.ngsim.SPEEDS`. Pair folders and platoon
            files keep the speeds they hold (the I-80 pairs' are a smoothed reconstruction).
        min_frames: the shortest platoon kept.
        cache: read and write the parsed-platoon cache.
        progress: show progress bars.
    """
    path = Path(path)
    if speed not in SPEEDS:
        raise ValueError(f"speed must be one of {SPEEDS}, got {speed!r}")
    kind = detect_kind(path)
    if kind == "platoons":
        return smooth_platoons(load_platoon_file(path), smooth)
    key = _cache_key(path, kind, location, min_frames, speed)
    cached = cache_dir() / f"platoons-{key}.npz"
    if cache and cached.exists():
        try:
            return smooth_platoons(load_platoon_file(cached), smooth)
        except DataError:
            cached.unlink(missing_ok=True)  # a stale or broken cache entry is rebuilt
    if kind == "pairs":
        platoons = read_pair_folder(path, min_frames=min_frames, progress=progress)
    elif kind == "csv-export":
        platoons = extract_platoons(read_csv_export(path, location, speed), min_frames)
    else:
        platoons = extract_platoons(read_release_file(path, speed), min_frames)
    if cache:
        tmp = cached.with_suffix(f".{os.getpid()}.tmp")
        try:
            save_platoons(platoons, tmp)
            tmp.replace(cached)
        except OSError:
            tmp.unlink(missing_ok=True)  # a read-only cache must not stop the load
    return smooth_platoons(platoons, smooth)


def load_leader_study_runs(
    path: str | Path,
    *,
    held_out: dict[tuple[str, int], list[tuple[int, int]]] | None = None,
    location: str | None = None,
    speed: str = "causal",
    min_frames: int = MIN_PLATOON_FRAMES,
    progress: bool = True,
) -> PlatoonSet:
    """Every leader-study run of a pair folder or an NGSIM file, each as a platoon with a
    virtual follower: extra training data.

    `held_out` maps (location, vehicle id) to the [first, end) frames in which the
    vehicle belongs to a held-out platoon (`location` as in `load_platoons`' platoons
    of the same source). The two kinds of source keep them out differently:

    * a pair folder (`crossfusor.data.pairs.read_leader_study_runs`) leaves out every pair
      file with a held-out vehicle, whatever the frames: one file is one pair's whole
      trip, and most I-80 vehicles belong to no platoon at all;
    * an NGSIM file (`crossfusor.data.ngsim.extract_leader_study_runs`) drops the frames in
      which either vehicle of a run is in a held-out platoon. In the raw rows platoons
      chain (a study vehicle is another platoon's leader or follower), so leaving out
      whole vehicles would leave almost nothing: on the shared US-101 file, 26 of 213
      runs under the default split.

    Raises:
        DataError: for a platoon file (it holds platoons, not the rows behind them),
            or a malformed source.
    """
    path = Path(path)
    kind = detect_kind(path)
    held_out = held_out or {}
    if kind == "pairs":
        return read_leader_study_runs(path, min_frames=min_frames, exclude=set(held_out),
                                      progress=progress)
    if kind == "platoons":
        raise DataError(f"{path}: a platoon file has no leader-study runs beyond its platoons; "
                        "give the pair folder or NGSIM file it came from")
    rows = read_csv_export(path, location, speed) if kind == "csv-export" else \
        read_release_file(path, speed)
    return extract_leader_study_runs(rows, min_frames, held_out)


def _cache_key(path: Path, kind: str, location: str | None, min_frames: int, speed: str) -> str:
    speed = speed if kind in ("release", "csv-export") else "as-recorded"
    h = hashlib.sha256(f"{CACHE_VERSION}|{kind}|{location}|{min_frames}|{speed}".encode())
    files = sorted(p for p in path.iterdir() if PAIR_NAME.match(p.name)) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode())
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()[:24]


def smooth_platoons(platoons: PlatoonSet, window: int) -> PlatoonSet:
    """Centred moving average of `window` frames on x and v; spacings follow x.

    Near the ends the window shrinks to the frames available, so no frame is
    lost. Note that a centred window uses up to window//2 frames ahead: it is
    preprocessing of the whole record, as NGSIM reconstructions are.
    """
    if window <= 1:
        return platoons
    return platoons.with_filtered_motion(lambda a: moving_average(a, window))


def moving_average(a: np.ndarray, window: int) -> np.ndarray:
    """a: [C, T] -> [C, T], centred, shrinking at the edges."""
    half = window // 2
    c = np.concatenate([np.zeros((a.shape[0], 1)), np.cumsum(a, axis=1)], axis=1)
    idx = np.arange(a.shape[1])
    lo, hi = np.maximum(idx - half, 0), np.minimum(idx + half + 1, a.shape[1])
    return (c[:, hi] - c[:, lo]) / (hi - lo)


def describe_source(path: str | Path, speed: str = "causal") -> dict[str, str | bool]:
    """What processing a source's values carry, for reports: ``{"kind", "raw", "processing"}``.

    Raw NGSIM rows are reported first and apart from smoothed reconstructions, whose
    centred smoothing can put a little of the future into the last observed frames.
    """
    kind = detect_kind(Path(path))
    if kind in ("release", "csv-export"):
        how = ("causal speeds (v_Vel two frames earlier)" if speed == "causal" else
               "published v_Vel (looks two frames ahead)")
        return {"kind": kind, "raw": True, "processing": f"raw NGSIM rows, {how}"}
    if kind == "pairs":
        return {"kind": kind, "raw": False,
                "processing": "smoothed reconstruction (pair files; speeds as reconstructed)"}
    return {"kind": kind, "raw": False, "processing": "platoon file (as saved)"}
