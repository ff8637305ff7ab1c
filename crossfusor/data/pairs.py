"""Folders of leader-follower pair CSVs (like the reconstructed I-80 pairs),
joined on time into three-vehicle platoons (`read_pair_folder`), or each taken
alone with a virtual follower as extra training data (`read_leader_study_runs`).

File names: ``<period>_f<follower id>_l<leader id>.csv``; columns ``t`` [s],
``x_follower``, ``v_follower``, ``a_follower``, ``x_leader``, ``v_leader``,
``a_leader``, ``leader_length``, ``spacing``, ``dv`` in feet, ft/s, ft/s^2.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from crossfusor.data.ngsim import MIN_PLATOON_FRAMES
from crossfusor.data.platoon import FEET, VIRTUAL_GAP, Platoon, PlatoonSet
from crossfusor.data.textfile import load_numeric
from crossfusor.errors import DataError

PAIR_COLUMNS = ["t", "x_follower", "v_follower", "a_follower", "x_leader", "v_leader",
                "a_leader", "leader_length", "spacing", "dv"]
PAIR_NAME = re.compile(r"^(?P<period>.+)_f(?P<follower>\d+)_l(?P<leader>\d+)\.csv$")


@dataclass(frozen=True)
class Pair:
    """One leader-follower pair file, in SI. Arrays are [T]; `frame` = round(t / 0.1)."""

    path: Path
    period: str
    follower: int
    leader: int
    frame: np.ndarray
    x_follower: np.ndarray
    v_follower: np.ndarray
    x_leader: np.ndarray
    v_leader: np.ndarray
    leader_length: np.ndarray
    spacing: np.ndarray


def is_pair_folder(path: Path) -> bool:
    return path.is_dir() and any(PAIR_NAME.match(p.name) for p in path.iterdir())


def read_pair(path: Path) -> Pair:
    m = PAIR_NAME.match(path.name)
    if not m:
        raise DataError(f"{path}: name is not <period>_f<follower>_l<leader>.csv")
    with open(path, encoding="utf-8", errors="replace") as fh:
        header = [h.strip() for h in fh.readline().rstrip("\r\n").split(",")]
    if header != PAIR_COLUMNS:
        raise DataError(f"{path}:1: header is {header}; expected {PAIR_COLUMNS}")
    t = load_numeric(path, delimiter=",", skiprows=1, ncols=len(PAIR_COLUMNS),
                     colnames=PAIR_COLUMNS)
    frame = np.round(t[:, 0] / 0.1).astype(np.int64)
    if np.any(np.abs(frame * 0.1 - t[:, 0]) > 0.01):
        r = int(np.argmax(np.abs(frame * 0.1 - t[:, 0]) > 0.01))
        raise DataError(f"{path}:{r + 2}: t = {float(t[r, 0])} is not on the 0.1 s grid")
    if np.any(np.diff(frame) <= 0):
        r = int(np.argmax(np.diff(frame) <= 0)) + 1
        raise DataError(f"{path}:{r + 2}: t = {float(t[r, 0])} does not increase (duplicate or out of order)")
    col = {n: t[:, i] for i, n in enumerate(PAIR_COLUMNS)}
    return Pair(
        path=path, period=m["period"], follower=int(m["follower"]), leader=int(m["leader"]),
        frame=frame, x_follower=col["x_follower"] * FEET, v_follower=col["v_follower"] * FEET,
        x_leader=col["x_leader"] * FEET, v_leader=col["v_leader"] * FEET,
        leader_length=col["leader_length"] * FEET, spacing=col["spacing"] * FEET,
    )


def read_pair_folder(folder: str | Path, min_frames: int = MIN_PLATOON_FRAMES,
                     progress: bool = True) -> PlatoonSet:
    """Join pairs (study follows leader) and (follower follows study) of one period on time.

    Raises:
        DataError: if the folder holds no pair file, or a pair file is malformed.
    """
    folder = Path(folder)
    pairs = _read_folder(folder, progress)
    by_leader: dict[tuple[str, int], list[Pair]] = {}
    for p in pairs:
        by_leader.setdefault((p.period, p.leader), []).append(p)

    platoons, n_short, unmatched = [], 0, 0
    for front in pairs:  # front: study follows leader
        backs = by_leader.get((front.period, front.follower), [])
        unmatched += not backs
        for back in backs:  # back: follower follows study
            _, ia, ib = np.intersect1d(front.frame, back.frame, return_indices=True)
            for a, b in _runs(front.frame[ia]):
                if b - a < min_frames:
                    n_short += 1
                    continue
                fa, fb = ia[a:b], ib[a:b]
                platoons.append(Platoon(
                    x=np.stack([front.x_leader[fa], front.x_follower[fa], back.x_follower[fb]]),
                    v=np.stack([front.v_leader[fa], front.v_follower[fa], back.v_follower[fb]]),
                    gap=np.stack([front.spacing[fa], back.spacing[fb]]),
                    vehicle_ids=(front.leader, front.follower, back.follower),
                    lane=0, first_frame=int(front.frame[fa[0]]),
                    source=str(folder), location=front.period,
                ))
    dropped = {
        "pair files whose follower leads no other pair": unmatched,
        f"joined runs shorter than {min_frames} frames": n_short,
    }
    return PlatoonSet(platoons, dropped)


def read_leader_study_runs(folder: str | Path, min_frames: int = MIN_PLATOON_FRAMES,
                           exclude: set[tuple[str, int]] | frozenset = frozenset(),
                           progress: bool = True) -> PlatoonSet:
    """Every pair file as a platoon with a virtual follower: leader, study (the
    pair's follower), and a follower `VIRTUAL_GAP` m behind the study at its
    speed, the way `envs.ForecastObservation` fills a missing follower.

    Pairs hold far more car-following than the platoons joined from them (the
    I-80 folder: 140,000 windows against 16,000), so they are extra training
    data. A pair with either vehicle in `exclude` ((period, vehicle id), e.g. the
    vehicles of the val and test platoons) is left out and counted in `dropped`.
    The virtual follower's id is 0; the study's length (for its position) is its
    `leader_length` in the pair it leads, else the folder's median.

    Raises:
        DataError: if the folder holds no pair file, or a pair file is malformed.
    """
    folder = Path(folder)
    pairs = _read_folder(folder, progress)
    length = {(p.period, p.leader): float(np.median(p.leader_length)) for p in pairs}
    typical = float(np.median(list(length.values())))
    platoons, n_short, n_excluded = [], 0, 0
    for p in pairs:
        if (p.period, p.leader) in exclude or (p.period, p.follower) in exclude:
            n_excluded += 1
            continue
        back = VIRTUAL_GAP + length.get((p.period, p.follower), typical)
        for a, b in _runs(p.frame):
            if b - a < min_frames:
                n_short += 1
                continue
            x_s, v_s = p.x_follower[a:b], p.v_follower[a:b]
            platoons.append(Platoon(
                x=np.stack([p.x_leader[a:b], x_s, x_s - back]),
                v=np.stack([p.v_leader[a:b], v_s, v_s]),
                gap=np.stack([p.spacing[a:b], np.full(b - a, VIRTUAL_GAP)]),
                vehicle_ids=(p.leader, p.follower, 0), lane=0, first_frame=int(p.frame[a]),
                source=str(folder), location=p.period,
            ))
    dropped = {
        "pair files with a vehicle of a held-out platoon": n_excluded,
        f"pair runs shorter than {min_frames} frames": n_short,
    }
    return PlatoonSet(platoons, dropped)


def _read_folder(folder: Path, progress: bool) -> list[Pair]:
    if not folder.is_dir():
        raise DataError(f"{folder}: not a folder")
    files = sorted(p for p in folder.iterdir() if PAIR_NAME.match(p.name))
    if not files:
        raise DataError(f"{folder}: no pair files (<period>_f<follower>_l<leader>.csv) in the folder")
    return [read_pair(p) for p in tqdm(files, desc=f"pairs {folder.name}", disable=not progress,
                                       leave=False)]


def _runs(frame: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index ranges of consecutive frames."""
    if frame.size == 0:
        return []
    cut = np.flatnonzero(np.diff(frame) != 1) + 1
    edges = np.concatenate([[0], cut, [frame.size]])
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))
