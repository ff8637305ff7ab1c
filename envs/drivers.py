"""Scripted drivers of the ego: the IDM reference driver every agent is compared with."""

from __future__ import annotations

import numpy as np

from envs.highway import CrossfusorHighwayEnv, action_for


def idm_action(env: CrossfusorHighwayEnv) -> np.ndarray:
    """IDM acceleration for the ego (v0 25 m/s, T 1.5 s, s0 2 m, a 1.5 m/s^2, b 2 m/s^2),
    as an action [1] in [-1, 1] on the env's ``acceleration_range``."""
    s = env.acc_state()
    v, gap, dv = s["speed"], max(s["gap"], 0.5), s["speed"] - s["leader_speed"]
    s_star = 2.0 + max(0.0, v * 1.5 + v * dv / (2 * np.sqrt(1.5 * 2.0)))
    acc = 1.5 * (1 - (v / 25.0) ** 4 - (s_star / gap) ** 2)
    return np.array([np.clip(action_for(acc, env.config["action"]["acceleration_range"]), -1, 1)],
                    dtype=np.float32)
