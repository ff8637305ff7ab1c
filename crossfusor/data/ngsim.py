"""NGSIM vehicle rows: the original release files, the single-CSV export, and
the extraction of three-vehicle platoons from them.

Feet are converted to metres here, on the way in, and nowhere else.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crossfusor.data.platoon import FEET, VIRTUAL_GAP, Platoon, PlatoonSet
from crossfusor.data.textfile import load_numeric
from crossfusor.errors import DataError

RELEASE_COLUMNS = [
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
    "Global_X", "Global_Y", "v_Length", "v_Width", "v_Class", "v_Vel", "v_Acc",
    "Lane_ID", "Preceding", "Following", "Space_Headway", "Time_Headway",
]
# What a platoon needs, in this order, from either layout.
NEEDED = ["Vehicle_ID", "Frame_ID", "Global_Time", "Local_Y", "v_Length", "v_Vel",
          "Lane_ID", "Preceding", "Following"]
MIN_PLATOON_FRAMES = 80  # 3 s history + 5 s future at 10 Hz
# NGSIM's v_Vel at frame t matches (Local_Y[t+2] - Local_Y[t-2]) / 0.4 s: it looks two
# frames ahead. "causal" reads v_Vel two frames earlier, (Local_Y[t] - Local_Y[t-4]) / 0.4 s,
# which a forecaster could have known at frame t; "published" keeps the column as released.
SPEEDS = ("causal", "published")
SPEED_LOOKAHEAD = 2  # [frames]


@dataclass(frozen=True)
class VehicleRows:
    """NGSIM rows in SI, one per (vehicle, frame), grouped by location and period.

    Attributes:
        vehicle, frame, lane, preceding, following: [R] int64 (0 = none).
        y: [R] (m) longitudinal position of the front centre.
        v: [R] (m/s) speed.
        length: [R] (m) vehicle length.
        group: [R] int64 index into `group_names` (location and period).
        line: [R] int64 line number in the source file, for messages.
        group_names: one name per group, e.g. ``"us-101 2005-06-15T14:49Z"``.
        source: the file.
    """

    vehicle: np.ndarray
    frame: np.ndarray
    y: np.ndarray
    v: np.ndarray
    length: np.ndarray
    lane: np.ndarray
    preceding: np.ndarray
    following: np.ndarray
    group: np.ndarray
    line: np.ndarray
    group_names: list[str]
    source: str


def read_release_file(path: str | Path, speed: str = "causal") -> VehicleRows:
    """Read an original NGSIM release file (18 whitespace-separated columns, no header).

    `speed`: one of `SPEEDS` (see there).
    """
    path = Path(path)
    table = load_numeric(path, delimiter=None, skiprows=0, ncols=18, colnames=RELEASE_COLUMNS)
    cols = [RELEASE_COLUMNS.index(n) for n in NEEDED]
    lines = np.arange(1, table.shape[0] + 1)  # no header, no blank lines expected
    return _rows_from_table(path, table[:, cols], lines, np.full(len(table), path.stem), speed)


def read_csv_export(path: str | Path, location: str | None = None,
                    speed: str = "causal") -> VehicleRows:
    """Read the later single-CSV NGSIM export (header line, Location and other extra columns).

    Args:
        path: the CSV file.
        location: keep only rows whose Location equals this (case-insensitive,
            e.g. ``"us-101"``); None keeps every location.
        speed: one of `SPEEDS` (see there).
    """
    path = Path(path)
    with open(path, encoding="utf-8", errors="replace") as fh:
        header = [h.strip().strip('"') for h in fh.readline().rstrip("\r\n").split(",")]
    lower = [h.lower() for h in header]
    missing = [n for n in NEEDED if n.lower() not in lower]
    if missing:
        raise DataError(f"{path}:1: header lacks column(s) {', '.join(missing)}")
    cols = [lower.index(n.lower()) for n in NEEDED]
    table = load_numeric(path, delimiter=",", skiprows=1, ncols=len(header), usecols=cols,
                         colnames=header)
    if "location" in lower:
        names = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[lower.index("location")],
                           dtype=str, comments=None, ndmin=1)
        names = np.char.lower(np.char.strip(np.char.strip(names), '"'))
    else:
        names = np.full(len(table), path.stem)
    lines = np.arange(2, table.shape[0] + 2)
    if location is not None:
        keep = names == location.lower()
        if not keep.any():
            raise DataError(
                f"{path}: no rows with Location '{location}'; present: "
                f"{', '.join(sorted(set(names.tolist())))}"
            )
        table, lines, names = table[keep], lines[keep], names[keep]
    return _rows_from_table(path, table, lines, names, speed)


def _rows_from_table(path: Path, t: np.ndarray, lines: np.ndarray, place: np.ndarray,
                     speed: str) -> VehicleRows:
    """`t`: [R, len(NEEDED)] in NGSIM units; periods told apart by Global_Time."""
    if speed not in SPEEDS:
        raise ValueError(f"speed must be one of {SPEEDS}, got {speed!r}")
    vid, frame, gtime = t[:, 0], t[:, 1], t[:, 2]
    ints = t[:, [0, 1, 6, 7, 8]]
    if np.any(ints != np.round(ints)) or np.any(ints < 0):
        r, c = np.argwhere((ints != np.round(ints)) | (ints < 0))[0]
        name = ["Vehicle_ID", "Frame_ID", "Lane_ID", "Preceding", "Following"][c]
        raise DataError(f"{path}:{lines[r]}: {name} is {ints[r, c]!r}, not a whole number >= 0")
    # Frames of one recording period share t0 = Global_Time - 100 ms * Frame_ID.
    t0_min = np.round((gtime - 100.0 * frame) / 60000.0).astype(np.int64)
    keys, group = np.unique(np.stack([place, t0_min.astype(str)], axis=1), axis=0,
                            return_inverse=True)
    group = group.reshape(-1)
    names = [f"{p} {_utc_minute(int(m))}" for p, m in keys]
    rows = VehicleRows(
        vehicle=vid.astype(np.int64), frame=frame.astype(np.int64),
        y=t[:, 3] * FEET, v=t[:, 5] * FEET, length=t[:, 4] * FEET,
        lane=t[:, 6].astype(np.int64), preceding=t[:, 7].astype(np.int64),
        following=t[:, 8].astype(np.int64), group=group.astype(np.int64),
        line=lines.astype(np.int64), group_names=names, source=str(path),
    )
    _check_unique(rows)
    if speed == "causal":
        rows = _causal_speed(rows)
    return rows


def _causal_speed(rows: VehicleRows) -> VehicleRows:
    """v at frame t := the published v at frame t - 2 of the same vehicle; NaN where the
    vehicle has no row two frames earlier (its first frames), which platoons leave out."""
    _, lookup = _row_index(rows)
    idx = np.arange(len(rows.frame))
    earlier = lookup(rows.vehicle, idx, frame_offset=-SPEED_LOOKAHEAD)
    v = np.where(earlier >= 0, rows.v[np.maximum(earlier, 0)], np.nan)
    return dataclasses.replace(rows, v=v)


def _utc_minute(minutes: int) -> str:
    return dt.datetime.fromtimestamp(minutes * 60, dt.timezone.utc).strftime("%Y-%m-%dT%H:%MZ")


def _row_keys(group: np.ndarray, vehicle: np.ndarray, frame: np.ndarray) -> np.ndarray:
    return (group * 1_000_000 + vehicle) * 1_000_000 + frame


def _check_unique(rows: VehicleRows) -> None:
    keys = _row_keys(rows.group, rows.vehicle, rows.frame)
    order = np.argsort(keys, kind="stable")
    dup = np.flatnonzero(np.diff(keys[order]) == 0)
    if dup.size:
        a, b = rows.line[order[dup[0]]], rows.line[order[dup[0] + 1]]
        i = order[dup[0]]
        raise DataError(
            f"{rows.source}:{b}: duplicate row for vehicle {rows.vehicle[i]} at frame "
            f"{rows.frame[i]} (first at line {a}); {dup.size} duplicate row(s) in all"
        )


def extract_platoons(rows: VehicleRows, min_frames: int = MIN_PLATOON_FRAMES) -> PlatoonSet:
    """Find every unbroken leader-study-follower run of at least `min_frames` frames.

    A frame of a study vehicle S counts when S.Preceding = L and S.Following = F
    are both present at that frame, F.Preceding = S, and L, S, F share a lane.
    A run ends where the triple or the lane changes or a frame is missing.
    """
    order, lookup = _row_index(rows)
    s = order[(rows.preceding[order] > 0) & (rows.following[order] > 0)]  # sorted by key
    lead, foll = lookup(rows.preceding[s], s), lookup(rows.following[s], s)
    ok = (lead >= 0) & (foll >= 0)
    s, lead, foll = s[ok], lead[ok], foll[ok]
    ok = (rows.preceding[foll] == rows.vehicle[s]) & (rows.lane[lead] == rows.lane[s]) \
        & (rows.lane[foll] == rows.lane[s])
    s, lead, foll = s[ok], lead[ok], foll[ok]
    known = np.isfinite(rows.v[s]) & np.isfinite(rows.v[lead]) & np.isfinite(rows.v[foll])
    n_unknown = int((~known).sum())
    s, lead, foll = s[known], lead[known], foll[known]

    ident = np.stack([rows.group[s], rows.vehicle[s], rows.vehicle[lead], rows.vehicle[foll],
                      rows.lane[s]], axis=1)
    starts, ends, long = _unbroken_runs(ident, rows.frame[s], min_frames)

    platoons = []
    for a, b in zip(starts[long], ends[long]):
        si, li, fi = s[a:b], lead[a:b], foll[a:b]
        x = np.stack([rows.y[li], rows.y[si], rows.y[fi]])
        gap = np.stack([x[0] - rows.length[li] - x[1], x[1] - rows.length[si] - x[2]])
        platoons.append(Platoon(
            x=x, v=np.stack([rows.v[li], rows.v[si], rows.v[fi]]), gap=gap,
            vehicle_ids=(int(rows.vehicle[li[0]]), int(rows.vehicle[si[0]]),
                         int(rows.vehicle[fi[0]])),
            lane=int(rows.lane[si[0]]), first_frame=int(rows.frame[si[0]]),
            source=rows.source, location=rows.group_names[int(rows.group[si[0]])],
        ))
    return PlatoonSet(platoons, {**_short_runs(starts, ends, long, min_frames),
                                 **_unknown_speed(n_unknown)})


def extract_leader_study_runs(rows: VehicleRows, min_frames: int = MIN_PLATOON_FRAMES,
                              held_out: dict[tuple[str, int], list[tuple[int, int]]] | None = None,
                              ) -> PlatoonSet:
    """Every unbroken leader-study run, each as a platoon with a virtual follower.

    A frame of a study vehicle S counts when S.Preceding = L is present at that
    frame in S's lane; S's follower, if any, is ignored. The follower is put
    `VIRTUAL_GAP` m behind S at S's speed, the way `envs.ForecastObservation`
    fills a missing follower, and has id 0. These runs hold more car-following
    than the three-vehicle platoons (every platoon's front pair is one, and so
    is every pair with no follower), so they are extra training data, like
    `crossfusor.data.pairs.read_leader_study_runs` for pair folders.

    `held_out` maps (group name, vehicle id) to [first, end) frame ranges in
    which that vehicle belongs to a held-out (val or test) platoon. A run loses
    every frame where S or L is held out, and what is left is split into
    unbroken runs; frames lost and runs left too short are counted in `dropped`.
    """
    held_out = held_out or {}
    order, lookup = _row_index(rows)
    s = order[rows.preceding[order] > 0]  # sorted by key
    lead = lookup(rows.preceding[s], s)
    ok = lead >= 0
    s, lead = s[ok], lead[ok]
    ok = rows.lane[lead] == rows.lane[s]
    s, lead = s[ok], lead[ok]
    known = np.isfinite(rows.v[s]) & np.isfinite(rows.v[lead])
    n_unknown = int((~known).sum())
    s, lead = s[known], lead[known]
    held = np.zeros(len(s), dtype=bool)
    for (location, vid), ranges in held_out.items():
        if location not in rows.group_names:
            continue
        g = rows.group_names.index(location)
        mine = (rows.group[s] == g) & ((rows.vehicle[s] == vid) | (rows.vehicle[lead] == vid))
        for a, b in ranges:
            held |= mine & (rows.frame[s] >= a) & (rows.frame[s] < b)
    n_held = int(held.sum())
    s, lead = s[~held], lead[~held]

    ident = np.stack([rows.group[s], rows.vehicle[s], rows.vehicle[lead], rows.lane[s]], axis=1)
    starts, ends, long = _unbroken_runs(ident, rows.frame[s], min_frames)
    platoons = []
    for a, b in zip(starts[long], ends[long]):
        si, li = s[a:b], lead[a:b]
        x_s, v_s = rows.y[si], rows.v[si]
        platoons.append(Platoon(
            x=np.stack([rows.y[li], x_s, x_s - rows.length[si] - VIRTUAL_GAP]),
            v=np.stack([rows.v[li], v_s, v_s]),
            gap=np.stack([rows.y[li] - rows.length[li] - x_s, np.full(b - a, VIRTUAL_GAP)]),
            vehicle_ids=(int(rows.vehicle[li[0]]), int(rows.vehicle[si[0]]), 0),
            lane=int(rows.lane[si[0]]), first_frame=int(rows.frame[si[0]]),
            source=rows.source, location=rows.group_names[int(rows.group[si[0]])],
        ))
    dropped = {"frames with a vehicle of a held-out platoon": n_held,
               **_short_runs(starts, ends, long, min_frames), **_unknown_speed(n_unknown)}
    return PlatoonSet(platoons, dropped)


def _row_index(rows: VehicleRows):
    """The rows' order by (group, vehicle, frame), and `lookup(vehicle, idx)`: the row
    of `vehicle` [N] at the group and frame (+ `frame_offset`) of rows `idx` [N], or -1
    where there is none."""
    keys = _row_keys(rows.group, rows.vehicle, rows.frame)
    order = np.argsort(keys, kind="stable")
    skeys = keys[order]

    def lookup(vehicle: np.ndarray, idx: np.ndarray, frame_offset: int = 0) -> np.ndarray:
        k = _row_keys(rows.group[idx], vehicle, rows.frame[idx] + frame_offset)
        pos = np.minimum(np.searchsorted(skeys, k), len(skeys) - 1)
        return np.where((skeys[pos] == k) & (vehicle > 0), order[pos], -1)

    return order, lookup


def _unbroken_runs(ident: np.ndarray, frame: np.ndarray, min_frames: int):
    """Rows sorted by (group, vehicle, frame), `ident` [N, k] what must stay equal:
    [start, end) of each run of equal `ident` on consecutive frames, and whether
    it is at least `min_frames` long."""
    brk = np.ones(len(frame), dtype=bool)
    if len(frame) > 1:
        brk[1:] = np.any(ident[1:] != ident[:-1], axis=1) | (np.diff(frame) != 1)
    starts = np.flatnonzero(brk)
    ends = np.append(starts[1:], len(frame)).astype(np.int64)
    return starts, ends, (ends - starts) >= min_frames


def _short_runs(starts: np.ndarray, ends: np.ndarray, long: np.ndarray, min_frames: int) -> dict:
    short = ~long
    return {
        f"runs shorter than {min_frames} frames": int(short.sum()),
        f"frames in runs shorter than {min_frames} frames": int((ends - starts)[short].sum()),
    }


def _unknown_speed(n: int) -> dict:
    return {"frames without a causal speed (a vehicle's first 2 frames)": n} if n else {}
