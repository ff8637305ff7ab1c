"""The traffic's scripted events in ``CrossfusorHighway-v0``: braking events of the other
vehicles (Poisson in time) and the hard starts that training episodes may begin with.

Every random number comes from the env's ``np_random``, in the order the env has always
drawn them, so a seed gives the same traffic.
"""

from __future__ import annotations

from typing import Any

import numpy as np

FREE_GAP = 200.0  # [m] gap reported when no leader is in the lane ahead


class TrafficEvents:
    """The braking events under way and the episode's hard start, for one env episode.

    Attributes:
        brakes: vehicle id -> (end time [s], target speed to restore [m/s], ramp: (start
            time, from, to) or None) of each braking event under way.
    """

    def __init__(self, env: Any) -> None:
        self.env = env
        self.brakes: dict[int, tuple[float, float, tuple[float, float, float] | None]] = {}

    def step(self) -> None:
        """Start and end braking events of other vehicles (Poisson in time)."""
        dt = 1.0 / self.env.config["policy_frequency"]
        rng = self.env.np_random
        for v in self.env.road.vehicles:
            if v is self.env.vehicle or not hasattr(v, "target_speed"):
                continue
            key = id(v)
            if key in self.brakes:
                end, restore, ramp = self.brakes[key]
                if self.env.time >= end:
                    v.target_speed = restore
                    del self.brakes[key]
                elif ramp is not None:
                    start, high, low = ramp
                    frac = min(1.0, (self.env.time - start) / self.env.config["brake_ramp"])
                    v.target_speed = float(high + (low - high) * frac)
            elif rng.random() < self.env.config["brake_rate"] * dt:
                self.start_brake(v)

    def is_braking(self, v: Any) -> bool:
        """Whether vehicle `v` is in one of the traffic's braking events now."""
        return id(v) in self.brakes

    def start_brake(self, v: Any, share: float | None = None) -> None:
        """A braking event of `v`: its target speed drops to `share` of its
        speed (drawn from ``brake_decel_speed`` if None) for a duration drawn
        from ``brake_duration``, then the old target comes back (`step`).
        With ``brake_ramp`` > 0 a drawn drop (`share` None) is reached along a
        ramp of that many seconds, the hold after it; a given `share` (holding
        a crawl) is set at once."""
        rng = self.env.np_random
        end, restore = self.env.time + rng.uniform(*self.env.config["brake_duration"]), v.target_speed
        ramp_s = float(self.env.config["brake_ramp"])
        ramped = share is None and ramp_s > 0
        if share is None:
            share = rng.uniform(*self.env.config["brake_decel_speed"])
        low = float(v.speed * share)
        if ramped:
            high = float(min(v.target_speed, v.speed))
            self.brakes[id(v)] = (end + ramp_s, restore, (self.env.time, high, low))
        else:
            self.brakes[id(v)] = (end, restore, None)
            v.target_speed = low

    def hard_start(self) -> str:
        """Maybe turn this episode's start into a "jam", "open" or "close" one
        (config ``hard_start_rate``); returns the kind, "normal" if none."""
        rate = self.env.config["hard_start_rate"]
        if rate <= 0:
            return "normal"
        rng = self.env.np_random
        if rng.random() >= rate:
            return "normal"
        ego = self.env.vehicle
        mix = np.asarray(self.env.config["hard_start_mix"], dtype=float)
        # equal odds: one integer draw (a weighted choice would draw another number and other traffic)
        pick = rng.integers(3) if np.all(mix == mix[0]) else rng.choice(3, p=mix / mix.sum())
        kind = ("jam", "open", "close")[int(pick)]
        if kind in ("jam", "open"):
            share = float(rng.uniform(*self.env.config["hard_start_jam_speed"]))
            for v in self.env.road.vehicles:
                v.speed *= share
                if v is not ego and hasattr(v, "target_speed"):
                    self.start_brake(v, share=1.0)  # hold the crawl
            if kind == "open":  # as if the leader had just left the lane
                lane = self.env.road.network.get_lane(ego.lane_index)
                s_ego = lane.local_coordinates(ego.position)[0]
                self.env.road.vehicles = [v for v in self.env.road.vehicles if v is ego or v.lane_index != ego.lane_index
                                      or not 0 < lane.local_coordinates(v.position)[0] - s_ego < FREE_GAP]
            return kind
        lead, _ = self.env.road.neighbour_vehicles(ego, ego.lane_index)
        if lead is None or not hasattr(lead, "target_speed"):
            return "normal"
        lane = self.env.road.network.get_lane(ego.lane_index)
        s_ego = lane.local_coordinates(ego.position)[0]
        s_lead, lateral = lane.local_coordinates(lead.position)
        offset = float(rng.uniform(*self.env.config["hard_start_headway"])) * max(ego.speed, 1.0) \
            + (lead.LENGTH + ego.LENGTH) / 2
        if offset < s_lead - s_ego:  # only ever closer: the leader stays the vehicle ahead
            lead.position = lane.position(s_ego + offset, lateral)
        # at most a little slower than the ego: much slower and this close, no brake avoids the crash
        lead.speed = float(ego.speed * rng.uniform(*self.env.config["hard_start_leader_speed"]))
        self.start_brake(lead)
        return "close"
