"""Per-vehicle state histories of a highway-env road, read at 10 Hz whatever the
env's simulation frequency.

`RoadRecorder` hooks the road's ``step`` so that every simulation step is
recorded (time, world position, speed) for every vehicle; `window` resamples a
vehicle's last 3 s onto the 10 Hz grid ending now by linear interpolation.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from crossfusor.data.platoon import FRAME_DT
from crossfusor.data.windows import HIST

HISTORY_S = HIST * FRAME_DT  # [s] 3 s of history


class RoadRecorder:
    """Records every vehicle of `road` at each simulation step.

    Args:
        road: a highway-env ``Road``; its ``step`` is wrapped (on this instance).
        keep_s: how much history to keep per vehicle [s].
    """

    def __init__(self, road: Any, keep_s: float = HISTORY_S + 0.5) -> None:
        self.road = road
        self.keep_s = keep_s
        self.time = 0.0  # [s] simulated time since the recorder started
        self._tracks: dict[int, deque] = {}
        self._inner_step = road.step
        road.step = self._step  # instance attribute: the class is untouched
        self.record()

    def _step(self, dt: float, *args: Any, **kwargs: Any) -> None:
        self._inner_step(dt, *args, **kwargs)
        self.time += dt
        self.record()

    def record(self) -> None:
        """Append (t, x, y, speed, length) of every vehicle; drop vehicles that left."""
        alive = set()
        for v in self.road.vehicles:
            key = id(v)
            alive.add(key)
            track = self._tracks.get(key)
            if track is None:
                track = self._tracks[key] = deque()
            track.append((self.time, float(v.position[0]), float(v.position[1]), float(v.speed)))
            while track and self.time - track[0][0] > self.keep_s:
                track.popleft()
        for key in list(self._tracks):
            if key not in alive:
                del self._tracks[key]

    def detach(self) -> None:
        self.road.step = self._inner_step

    def window(self, vehicle: Any, lane: Any) -> tuple[np.ndarray, np.ndarray, float]:
        """A vehicle's last 3 s at 10 Hz, projected on `lane`.

        Returns:
            s: [30] (m) longitudinal coordinate of the vehicle's front along `lane`.
            v: [30] (m/s) speed.
            filled: share of the 30 frames that were recorded rather than padded.
            Frames before the first record are padded by constant-speed
            back-extrapolation from the first recorded state (warm-up after
            reset), never left as garbage.
        """
        track = np.array(self._tracks[id(vehicle)])  # [n, 4]
        grid = self.time - FRAME_DT * np.arange(HIST - 1, -1, -1)  # [30] ascending
        t, v = track[:, 0], track[:, 3]
        s_rec = project(lane, track[:, 1:3]) + vehicle.LENGTH / 2
        s = np.interp(grid, t, s_rec)
        vel = np.interp(grid, t, v)
        early = grid < t[0] - 1e-9
        s[early] = s_rec[0] - v[0] * (t[0] - grid[early])
        vel[early] = v[0]
        return s, vel, float(1.0 - early.mean())


def project(lane: Any, xy: np.ndarray) -> np.ndarray:
    """Longitudinal coordinates of points xy [n, 2] along a highway-env lane."""
    if hasattr(lane, "direction") and hasattr(lane, "start"):  # StraightLane: vectorised
        return (xy - lane.start) @ lane.direction
    return np.array([lane.local_coordinates(p)[0] for p in xy])
