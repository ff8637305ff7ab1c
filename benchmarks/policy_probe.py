"""What an agent commands in a few hand-made car-following states.

    python benchmarks/policy_probe.py runs/acc-30000-lag0.6/none-s0/best_model.zip pretrained

Each state (ego speed, gap, leader speed, or no leader) is turned into the
observation the agent was trained on: the ACC state with zero current
acceleration, and, for a forecast agent, the forecast rows a constant-speed
forecast would give (ego and leader at their speeds, no spread; no leader: the
virtual leader `DEFAULT_VIRTUAL_GAP` ahead at the ego's speed). It prints
one column per agent: the deterministic command in m/s^2 (the action mapped
onto the env's acceleration range). It reads the policy, not the traffic: a
state the agent never visited in training shows here as a command that makes
no sense (braking at a standstill on an open road, say).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

import envs
from agents.evaluate import load_agent, trained_config, trained_forecast
from envs.forecast import DEFAULT_HORIZONS, DEFAULT_VIRTUAL_GAP, FORECAST_HIGH, FORECAST_LOW
from envs.highway import FREE_GAP, ACCObservation, commanded_acceleration

#: (label, ego speed [m/s], gap [m] or None for no leader, leader speed [m/s])
STATES = [
    ("cruising at 1.5 s", 20.0, 30.0, 20.0),
    ("closing 5 m/s at 0.75 s", 20.0, 15.0, 15.0),
    ("closing 8 m/s at 0.5 s", 20.0, 10.0, 12.0),
    ("closing 10 m/s, 5 m", 15.0, 5.0, 5.0),
    ("closing 6 m/s, 3 m", 10.0, 3.0, 4.0),
    ("2 m, same speed", 10.0, 2.0, 10.0),
    ("queued 3 m behind a standing leader", 0.0, 3.0, 0.0),
    ("crawling, leader 20 m ahead pulling away", 2.0, 20.0, 10.0),
    ("standing, leader 50 m ahead at 10 m/s", 0.0, 50.0, 10.0),
    ("standing, no leader", 0.0, None, 0.0),
    ("crawling at 5 m/s, no leader", 5.0, None, 0.0),
    ("at 25 m/s, no leader", 25.0, None, 0.0),
]


def observation(speed: float, gap: float | None, v_lead: float, forecast: bool,
                virtual_gap: float = DEFAULT_VIRTUAL_GAP, ttc_features: bool = False):
    has = gap is not None
    g, vl = (gap, v_lead) if has else (FREE_GAP, speed)
    base = ACCObservation.features({"speed": speed, "gap": g, "leader_speed": vl, "acceleration": 0.0,
                                    "has_leader": has}, ttc_features)
    if not forecast:
        return base
    t = np.asarray(DEFAULT_HORIZONS, dtype=np.float32)
    gap_t = (g + (vl - speed) * t) if has else np.full_like(t, virtual_gap)
    rows = np.stack([speed * t, np.full_like(t, speed), gap_t, np.zeros_like(t)])
    rows = np.clip(rows, FORECAST_LOW[:, None], FORECAST_HIGH[:, None])
    return {"base": base, "forecast": rows.reshape(-1).astype(np.float32)}


def command(model, obs, config: dict | None = None) -> float:
    """The acceleration [m/s^2] the policy commands in `obs`, through the action map
    and brake limit of `config` (an agent's `trained_config`; the env's default)."""
    cfg = {**envs.CrossfusorHighwayEnv.default_config(), **(config or {})}
    return commanded_acceleration(model.predict(obs, deterministic=True)[0][0],
                                  cfg["action"]["acceleration_range"], cfg["max_brake"])


def label(agent: str) -> str:
    """runs/ROUND/RUN/best_model.zip -> ROUND/RUN (the model file's name if it is not best_model)."""
    path = Path(agent)
    if path.suffix != ".zip" or len(path.parts) < 3:
        return agent
    return "/".join(path.parts[-3:-1]) + ("" if path.name == "best_model.zip" else f" ({path.stem})")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("agents", nargs="+", help="agent zips (or 'pretrained')")
    p.add_argument("--seed", type=int, default=0, help="unused by the deterministic policies; for uniformity")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    models = [(a, load_agent(a), trained_forecast(a) != "none", trained_config(a)) for a in args.agents]
    print("| state | speed [m/s] | gap [m] | leader [m/s] | " + " | ".join(label(m[0]) for m in models) + " |")
    print("|---|---:|---:|---:|" + "---:|" * len(models))
    for state, v, gap, vl in STATES:
        cells = [f"{command(m, observation(v, gap, vl, fc, ttc_features=c['ttc_features']), c):+.2f}"
                 for _, m, fc, c in models]
        print(f"| {state} | {v:g} | {'none' if gap is None else f'{gap:g}'} | "
              f"{'-' if gap is None else f'{vl:g}'} | " + " | ".join(cells) + " |")
    print("\ncommanded acceleration [m/s^2], zero current acceleration, constant-speed forecasts")
    return 0


if __name__ == "__main__":
    sys.exit(main())
