"""Draw the ego's forecast on highway-env's rendered frame: a dot at each
forecast horizon ahead of the ego (mean of samples), with a bar across the
samples' spread (one standard deviation either side)."""

from __future__ import annotations

from typing import Any

import numpy as np

DOT = np.array([220, 30, 30], dtype=np.uint8)  # forecast mean
BAR = np.array([255, 170, 0], dtype=np.uint8)  # +- one std


def _paint(frame: np.ndarray, px: int, py: int, half: int, colour: np.ndarray) -> None:
    h, w = frame.shape[:2]
    y0, y1, x0, x1 = max(py - half, 0), min(py + half + 1, h), max(px - half, 0), min(px + half + 1, w)
    if y0 < y1 and x0 < x1:
        frame[y0:y1, x0:x1] = colour


def draw_forecast(frame: np.ndarray, env: Any, samples: np.ndarray, horizon_index: np.ndarray) -> np.ndarray:
    """frame [H, W, 3] uint8 from ``env.render()``; samples [S, 50] (m) of the ego's
    displacement; returns the frame with the forecast drawn (a copy)."""
    viewer = getattr(env, "viewer", None)
    if viewer is None or frame is None:
        return frame
    out = np.array(frame, copy=True)
    ego = env.vehicle
    lane = env.road.network.get_lane(ego.lane_index)
    s0, lat = lane.local_coordinates(ego.position)
    surface = viewer.sim_surface
    mean, std = samples.mean(axis=0), samples.std(axis=0)
    for i in horizon_index:
        for d in np.linspace(mean[i] - std[i], mean[i] + std[i], 7) if std[i] > 0.05 else []:
            _paint(out, *surface.vec2pix(lane.position(s0 + d, lat)), 0, BAR)
        _paint(out, *surface.vec2pix(lane.position(s0 + mean[i], lat)), 2, DOT)
    return out


def with_forecast(frame: np.ndarray | None, env: Any, forecaster: Any) -> np.ndarray | None:
    """`frame` [H, W, 3] of `env` (the unwrapped env) with the last forecast of
    `forecaster` drawn on it (`draw_forecast`); the frame as it is when there is
    no frame, no forecaster or no forecast yet."""
    if frame is None or forecaster is None or "forecast_samples" not in forecaster.last_info:
        return frame
    return draw_forecast(frame, env, forecaster.last_info["forecast_samples"], forecaster.horizon_index)


def save_gif(path, frames: list, fps: int = 10) -> int:
    """Write rendered RGB frames (None entries skipped) as a looping GIF; returns the frame count."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames if f is not None]
    if not images:
        raise ValueError(f"{path}: no rendered frames to write")
    images[0].save(path, save_all=True, append_images=images[1:], duration=1000 // fps, loop=0)
    return len(images)
