"""The ACC (adaptive cruise control) reward: speed tracking, a time-headway band,
time to collision, jerk and collision, each term documented and weighted by a
frozen dataclass."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from crossfusor.dictconfig import DictConfig
from envs.errors import EnvConfigError
from envs.settings import check_keys, is_number


@dataclass(frozen=True)
class ACCReward(DictConfig):
    """Weights and thresholds of the per-step ACC reward.

    Terms (each in [-1, 1] or [0, 1] before weighting):
        speed: 1 - |v - v_desired| / v_desired, clipped to [0, 1].
        headway: +1 inside [headway_min, headway_max] s; outside it falls
            linearly to -1 at 0 s (too close) or at headway_max + headway_slack
            s (too far, so crawling far behind the leader or standing still
            does not pay); queued behind a stopped leader, +1 for a gap in
            `standstill_gap`, else -0.5.
        ttc: 0 when not closing in or TTC >= ttc_threshold; else -(1 - TTC / threshold).
        jerk: -(jerk / jerk_scale)^2, clipped to [-jerk_cap, 0]. (Tuned: with scale 10 m/s^3, weight 0.1 and
            a floor of -1, SAC agents drove with 2.2x the IDM ego's RMS jerk, and
            with the floor at -1 any jerk above the scale costs the same, so
            agents trained longer learnt bang-bang control at 11-12 m/s^3.)
        collision: -1 on a crash (the episode terminates).
        impact: on a crash, -(closing speed on the leader) / impact_speed_scale,
            clipped to [-1, 0]; 0 otherwise. Off by default (w_impact 0). With
            the collision term alone, a crash costs the same however fast it
            is, so an agent that sees one coming has no reason left to brake
            (and the jerk term a reason not to); trained critics were seen to
            value braking and not braking alike in the steps before a crash.
    """

    desired_speed: float = 25.0  # [m/s]
    headway_min: float = 1.0  # [s]
    headway_max: float = 2.5  # [s]
    headway_slack: float = 2.5  # [s] beyond headway_max until the term reaches -1
    ttc_threshold: float = 4.0  # [s]
    jerk_scale: float = 5.0  # [m/s^3]
    jerk_cap: float = 4.0  # the jerk term's floor, in units of w_jerk
    standstill_gap: tuple[float, float] = (2.0, 10.0)  # [m] good gap when both stand
    impact_speed_scale: float = 10.0  # [m/s] closing speed at which the impact term reaches -1
    w_speed: float = 0.4
    w_headway: float = 0.4
    w_ttc: float = 0.5
    w_jerk: float = 0.3
    w_collision: float = 5.0
    w_impact: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            ok = (isinstance(value, (tuple, list, np.ndarray)) and len(value) == 2
                  and all(is_number(v) for v in value)
                  and 0 <= value[0] <= value[1] if f.name == "standstill_gap" else is_number(value))
            if not ok:
                allowed = "a pair of gaps 0 <= low <= high (m)" if f.name == "standstill_gap" else "a finite number"
                raise EnvConfigError(f"acc_reward.{f.name} must be {allowed}, got {value!r}")
        object.__setattr__(self, "standstill_gap", tuple(float(v) for v in self.standstill_gap))
        if not 0 < self.headway_min < self.headway_max:
            raise EnvConfigError(f"acc_reward: need 0 < headway_min < headway_max, got {self.headway_min}, "
                                 f"{self.headway_max}")
        for f in fields(self):
            if f.name != "standstill_gap" and getattr(self, f.name) < 0:
                raise EnvConfigError(f"acc_reward.{f.name} must be >= 0, got {getattr(self, f.name)!r}")
        if (self.desired_speed <= 0 or self.ttc_threshold <= 0 or self.jerk_scale <= 0
                or self.impact_speed_scale <= 0):
            raise EnvConfigError("acc_reward: desired_speed, ttc_threshold, jerk_scale and impact_speed_scale must be > 0")

    @classmethod
    def from_config(cls, config: Any) -> ACCReward:
        """The reward of the env config's ``acc_reward`` dict.

        Raises:
            EnvConfigError: on a config that is not a dict, an unknown key (naming the nearest
                known one) or a bad value.
        """
        if not isinstance(config, dict):
            raise EnvConfigError(f"config['acc_reward'] must be a dict of ACCReward fields, got {config!r}")
        check_keys(config, [f.name for f in fields(cls)], "config['acc_reward']")
        return cls(**config)

    def terms(self, speed: float, gap: float, leader_speed: float | None, jerk: float,
              crashed: bool) -> dict[str, float]:
        """Per-term rewards; `gap` [m] bumper to bumper, None leader = free road."""
        r_speed = float(np.clip(1 - abs(speed - self.desired_speed) / self.desired_speed, 0, 1))
        if leader_speed is None:
            r_headway, r_ttc = 1.0, 0.0
        elif speed < 1.0 and leader_speed < 1.0:  # queued behind a stopped leader
            r_headway = 1.0 if self.standstill_gap[0] <= gap <= self.standstill_gap[1] else -0.5
            r_ttc = 0.0
        else:
            th = time_headway(gap, speed)
            if th < self.headway_min:
                r_headway = -1 + 2 * th / self.headway_min
            elif th <= self.headway_max:
                r_headway = 1.0
            else:
                r_headway = 1 - 2 * min((th - self.headway_max) / self.headway_slack, 1.0)
            ttc = time_to_collision(gap, speed, leader_speed)
            r_ttc = -(1 - ttc / self.ttc_threshold) if ttc < self.ttc_threshold else 0.0
        r_jerk = -min((jerk / self.jerk_scale) ** 2, self.jerk_cap)
        closing = max(speed - leader_speed, 0.0) if crashed and leader_speed is not None else 0.0
        r_impact = -min(closing / self.impact_speed_scale, 1.0)
        return {"speed": r_speed, "headway": float(r_headway), "ttc": float(r_ttc),
                "jerk": float(r_jerk), "collision": -1.0 if crashed else 0.0, "impact": float(r_impact)}

    def total(self, terms: dict[str, float]) -> float:
        return (self.w_speed * terms["speed"] + self.w_headway * terms["headway"]
                + self.w_ttc * terms["ttc"] + self.w_jerk * terms["jerk"]
                + self.w_collision * terms["collision"] + self.w_impact * terms["impact"])


def time_headway(gap: float, speed: float) -> float:
    """[s] gap / speed; 60 s (a long way) when standing."""
    return float(min(gap / speed, 60.0)) if speed > 0.1 else 60.0


def time_to_collision(gap: float, speed: float, leader_speed: float) -> float:
    """[s] gap / closing speed; 60 s when not closing in."""
    closing = speed - leader_speed
    return float(min(max(gap, 0.0) / closing, 60.0)) if closing > 1e-3 else 60.0
