"""The episode loop of every driver of ``CrossfusorHighway-v0``: evaluation
(`agents.evaluate`), the demos (`agents.demo`, `envs.demo`) and the observation
sensitivity (`agents.sensitivity`) all log an episode here.

`run_episode` logs the state after each action (what the metrics score) and,
apart, the state at reset, so that a caller who wants the state each action was
chosen in (`states_before_actions`) has it too.
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import numpy as np

#: The info values logged at every state.
STEP_KEYS = ("time_headway", "ttc", "jerk", "speed", "gap", "acceleration")
#: Every key logged at every state (the reset's included); "reward" is per action only.
STATE_KEYS = (*STEP_KEYS, "has_leader", "history_filled", "t", "s", "forecast", "samples")
_OBJECT_KEYS = ("forecast", "samples")  # None without a forecaster: kept as lists


def _state(env: gym.Env, obs: Any, info: dict, lane: Any) -> dict[str, Any]:
    """The logged values of the env's state now (see `run_episode`)."""
    base = env.unwrapped
    fc = getattr(base, "forecaster", None)
    state = {k: info[k] for k in STEP_KEYS}
    state.update(has_leader=bool(info["has_leader"]), history_filled=float(info.get("history_filled", 0.0)),
                 t=base.time, s=lane.local_coordinates(base.vehicle.position)[0],
                 forecast=None if fc is None else fc.unflatten(obs["forecast"]),
                 samples=None if fc is None else fc.last_info.get("forecast_samples"))
    return state


def run_episode(env: gym.Env, drive: Callable[[Any], np.ndarray], seed: int, frames: list | None = None,
                max_steps: int | None = None) -> dict[str, Any]:
    """One episode from ``reset(seed=seed)``, `drive(obs)` choosing each action,
    until it ends or `max_steps` actions have been taken.

    Returns:
        per action, the state after it, as arrays [steps] (lists for
        "forecast" and "samples"): the info values of `STEP_KEYS`
        (time_headway [s], ttc [s], jerk [m/s^3], speed [m/s], gap [m],
        acceleration [m/s^2]), "has_leader", "history_filled" (the share of
        the forecast's history recorded; 0 without a forecaster), "t" [s],
        "s" (the ego's position along its lane at reset [m]), "forecast" (the
        rows [4, H] the next observation carries) and "samples" (the
        forecast samples [S, 50] in m; None without a forecaster); "reward"
        [steps]; "crashed"; and "start", the same state values at reset.
        With `frames`, the rendered frame of every state is appended to it,
        the reset's first.
    """
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    lane = base.road.network.get_lane(base.vehicle.lane_index)
    start = _state(env, obs, info, lane)
    log: dict[str, list] = {k: [] for k in (*STATE_KEYS, "reward")}
    if frames is not None:
        frames.append(env.render())
    done, steps = False, 0
    while not done and (max_steps is None or steps < max_steps):
        obs, reward, term, trunc, info = env.step(drive(obs))
        for k, v in _state(env, obs, info, lane).items():
            log[k].append(v)
        log["reward"].append(reward)
        if frames is not None:
            frames.append(env.render())
        done, steps = term or trunc, steps + 1
    out: dict[str, Any] = {k: v if k in _OBJECT_KEYS else np.asarray(v, bool if k == "has_leader" else float)
                           for k, v in log.items()}
    out.update(crashed=bool(info["crashed"]), start=start)
    return out


def states_before_actions(log: dict[str, Any]) -> dict[str, list]:
    """The state each action of a `run_episode` log was chosen in: the reset's,
    then the one after each action but the last (lists [steps] of `STATE_KEYS`)."""
    return {k: [log["start"][k], *list(log[k])[:-1]] for k in STATE_KEYS}
