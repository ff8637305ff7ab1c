"""Three-vehicle platoons (leader, study, follower) and the project's platoon file.

A platoon is one unbroken run of frames at 10 Hz in which the study vehicle
follows the leader and is followed by the follower, all in one lane. Inside the
code everything is SI: positions in metres along the lane (front bumper),
speeds in m/s, spacings bumper to bumper in metres.

The platoon file (``.npz``, no pickled objects) holds a whole `PlatoonSet`:

=================  ===============  =============================================
key                shape / dtype    meaning
=================  ===============  =============================================
format             str              ``"crossfusor-platoons"``
format_version     int              `PLATOON_FORMAT_VERSION`
dt                 float            frame period [s] (0.1)
offsets            [P+1] int64      platoon p spans columns offsets[p]:offsets[p+1]
x                  [3, F] float64   leader/study/follower position [m]
v                  [3, F] float64   leader/study/follower speed [m/s]
gap                [2, F] float64   leader-study, study-follower spacing [m]
vehicle_ids        [P, 3] int64     leader, study, follower ids
lane               [P] int64        lane id
first_frame        [P] int64        frame id of the platoon's first frame
source             [P] str          file the platoon came from
location           [P] str          location and period, e.g. ``us-101 07:50``
dropped_reasons    [R] str          why input was left out (counted, not silent)
dropped_counts     [R] int64        how much, per reason
=================  ===============  =============================================
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crossfusor.errors import DataError

PLATOON_FORMAT = "crossfusor-platoons"
PLATOON_FORMAT_VERSION = 1
FRAME_DT = 0.1  # [s] NGSIM and the env both run at 10 Hz
FEET = 0.3048  # [m] per foot
VIRTUAL_GAP = 100.0  # [m] bumper to bumper: where a missing leader / follower is put, at the study's speed


@dataclass(frozen=True)
class Platoon:
    """One unbroken leader-study-follower run.

    Attributes:
        x: [3, T] (m) front positions of leader, study, follower along the lane.
        v: [3, T] (m/s) speeds.
        gap: [2, T] (m) bumper-to-bumper spacing leader-study and study-follower.
        vehicle_ids: (leader, study, follower) ids in the source.
        lane: lane id in the source.
        first_frame: frame id of the first frame in the source.
        source: the file it came from.
        location: location and period, for example ``"us-101 07:50"``.
    """

    x: np.ndarray
    v: np.ndarray
    gap: np.ndarray
    vehicle_ids: tuple[int, int, int]
    lane: int
    first_frame: int
    source: str
    location: str

    def __post_init__(self) -> None:
        n = self.x.shape[-1]
        if self.x.shape != (3, n) or self.v.shape != (3, n) or self.gap.shape != (2, n):
            raise ValueError(
                f"platoon arrays must be x,v: [3, T] and gap: [2, T]; got "
                f"{self.x.shape}, {self.v.shape}, {self.gap.shape}"
            )

    def __len__(self) -> int:
        return self.x.shape[1]


@dataclass
class PlatoonSet:
    """Platoons from one or more sources, with what was left out and why."""

    platoons: list[Platoon]
    dropped: dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.platoons)

    def __iter__(self):
        return iter(self.platoons)

    def __getitem__(self, i: int) -> Platoon:
        return self.platoons[i]

    @property
    def n_frames(self) -> int:
        return sum(len(p) for p in self.platoons)

    def vehicle_frames(self, indices) -> dict[tuple[str, int], list[tuple[int, int]]]:
        """(location, vehicle id) -> the [first, end) frames of each platoon among
        `indices` that the vehicle is in; virtual vehicles (id 0) are left out."""
        out: dict[tuple[str, int], list[tuple[int, int]]] = {}
        for i in indices:
            p = self.platoons[int(i)]
            for vid in p.vehicle_ids:
                if vid > 0:
                    out.setdefault((p.location, vid), []).append((p.first_frame, p.first_frame + len(p)))
        return out

    def with_filtered_motion(self, f) -> PlatoonSet:
        """Every platoon with `f` ([C, T] -> [C, T]) applied to its x and v; the spacings
        follow the positions, with the vehicle lengths as recorded."""
        out = []
        for p in self.platoons:
            lengths = np.stack([p.x[0] - p.gap[0] - p.x[1], p.x[1] - p.gap[1] - p.x[2]])
            x = f(p.x)
            out.append(Platoon(x=x, v=f(p.v), gap=np.stack([x[0] - x[1], x[1] - x[2]]) - lengths,
                               vehicle_ids=p.vehicle_ids, lane=p.lane, first_frame=p.first_frame,
                               source=p.source, location=p.location))
        return PlatoonSet(out, dict(self.dropped))

    @staticmethod
    def concat(sets: list[PlatoonSet]) -> PlatoonSet:
        dropped: dict[str, int] = {}
        for s in sets:
            for k, n in s.dropped.items():
                dropped[k] = dropped.get(k, 0) + n
        return PlatoonSet([p for s in sets for p in s.platoons], dropped)


def save_platoons(platoons: PlatoonSet, path: str | Path) -> Path:
    """Write `platoons` to the project's platoon file (see module docstring)."""
    path = Path(path)
    ps = platoons.platoons
    lengths = np.array([len(p) for p in ps], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    cat = lambda name, rows: (  # noqa: E731
        np.concatenate([getattr(p, name) for p in ps], axis=1) if ps else np.zeros((rows, 0))
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        np.savez_compressed(
            fh,
            format=np.array(PLATOON_FORMAT),
            format_version=np.array(PLATOON_FORMAT_VERSION),
            dt=np.array(FRAME_DT),
            offsets=offsets,
            x=cat("x", 3).astype(np.float64),
            v=cat("v", 3).astype(np.float64),
            gap=cat("gap", 2).astype(np.float64),
            vehicle_ids=np.array([p.vehicle_ids for p in ps], dtype=np.int64).reshape(-1, 3),
            lane=np.array([p.lane for p in ps], dtype=np.int64),
            first_frame=np.array([p.first_frame for p in ps], dtype=np.int64),
            source=np.array([p.source for p in ps], dtype=str),
            location=np.array([p.location for p in ps], dtype=str),
            dropped_reasons=np.array(list(platoons.dropped), dtype=str),
            dropped_counts=np.array(list(platoons.dropped.values()), dtype=np.int64),
        )
    return path


def is_platoon_file(path: Path) -> bool:
    """Whether `path` is a platoon file (a zip holding ``format.npy``)."""
    if not zipfile.is_zipfile(path):
        return False
    with zipfile.ZipFile(path) as zf:
        return "format.npy" in zf.namelist()


def load_platoon_file(path: str | Path) -> PlatoonSet:
    """Read a platoon file written by `save_platoons`.

    Raises:
        DataError: if the file is not a platoon file, has another version, or
            its arrays disagree with each other.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except Exception as exc:  # zip or npy corruption: name the file
        raise DataError(f"{path}: not a readable platoon file ({exc})") from exc
    if str(d.get("format", "")) != PLATOON_FORMAT:
        raise DataError(f"{path}: not a platoon file (no format '{PLATOON_FORMAT}')")
    version = int(d["format_version"])
    if version != PLATOON_FORMAT_VERSION:
        raise DataError(
            f"{path}: platoon file version {version}; this build reads version "
            f"{PLATOON_FORMAT_VERSION}"
        )
    if not np.isclose(float(d["dt"]), FRAME_DT):
        raise DataError(f"{path}: frame period {float(d['dt'])} s; expected {FRAME_DT} s")
    off = d["offsets"]
    n_frames = d["x"].shape[1]
    if off[0] != 0 or off[-1] != n_frames or np.any(np.diff(off) <= 0):
        raise DataError(f"{path}: offsets do not partition the {n_frames} frames")
    for key in ("x", "v", "gap"):
        if not np.all(np.isfinite(d[key])):
            raise DataError(f"{path}: non-finite values in '{key}'")
    platoons = [
        Platoon(
            x=d["x"][:, a:b],
            v=d["v"][:, a:b],
            gap=d["gap"][:, a:b],
            vehicle_ids=tuple(int(i) for i in d["vehicle_ids"][p]),
            lane=int(d["lane"][p]),
            first_frame=int(d["first_frame"][p]),
            source=str(d["source"][p]),
            location=str(d["location"][p]),
        )
        for p, (a, b) in enumerate(zip(off[:-1], off[1:]))
    ]
    dropped = {str(r): int(c) for r, c in zip(d["dropped_reasons"], d["dropped_counts"])}
    return PlatoonSet(platoons, dropped)
