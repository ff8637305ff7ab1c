"""What an ACC agent reads: permutation importance of its observation.

    python -m agents.sensitivity --agent pretrained --episodes 3 --seed 100 --out runs/sens

Drives `episodes` episodes with the agent (episode i is ``reset(seed=seed + i)``),
keeps every observation, then shuffles one feature (or one group of features)
across the kept observations and measures how far the agent's deterministic
acceleration command moves: the RMS change in m/s^2, averaged over `repeats`
seeded shuffles. A feature the policy ignores scores 0. Groups: each base
feature; each forecast row (all horizons); each forecast horizon (all rows);
and, for the heatmap, each row at each horizon. Reported for all steps and
for the steps where the ego closes in on its leader (leader slower by more
than 1 m/s), where a forecast should matter most.

Read the groups before the cells: the forecast's cells are strongly
correlated (the gap at 1 s and at 1.5 s say nearly the same), so shuffling a
whole row or horizon measures what the policy takes from it, while shuffling
one cell alone also builds forecasts that never occur (a speed at 0.5 s that
contradicts the one at 1 s) and measures how the policy reacts to those.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from agents.config import FORECASTS
from agents.evaluate import SCRIPTED, load_agent_for, make_agent_env, trained_forecast
from crossfusor.errors import CheckpointError, ConfigError
from envs.episode import run_episode
from envs.highway import ACCObservation, commanded_acceleration

BASE_NAMES, TTC_NAMES = ACCObservation.NAMES, ACCObservation.TTC_NAMES
ROW_NAMES = ("displacement", "speed", "gap", "spread")


def collect(model, env, episodes: int, seed: int, progress: bool = True) -> list[Any]:
    """The observations the agent meets driving `episodes` episodes."""
    seen = []

    def watched(obs):
        seen.append(obs)
        return model.predict(obs, deterministic=True)[0]

    for i in tqdm(range(episodes), desc="driving", disable=not progress):
        run_episode(env, watched, seed + i)
    return seen


def stack(seen: list[Any]) -> dict[str, np.ndarray] | np.ndarray:
    if isinstance(seen[0], dict):
        return {k: np.stack([o[k] for o in seen]) for k in seen[0]}
    return np.stack(seen)


def groups(obs, horizons: int) -> dict[str, tuple[str, np.ndarray]]:
    """name -> (observation key or None, column indices)."""
    base_key = "base" if isinstance(obs, dict) else None
    width = (obs["base"] if isinstance(obs, dict) else obs).shape[-1]
    known = BASE_NAMES + TTC_NAMES
    if width not in (len(BASE_NAMES), len(known)):
        raise ValueError(f"a base observation of {width} features; this module names {len(BASE_NAMES)} "
                         f"(or {len(known)} with ttc_features)")
    out = {f"base: {n}": (base_key, np.array([i])) for i, n in enumerate(known[:width])}
    if isinstance(obs, dict):
        for r, n in enumerate(ROW_NAMES):
            out[f"forecast row: {n}"] = ("forecast", np.arange(r * horizons, (r + 1) * horizons))
        for h in range(horizons):
            out[f"forecast horizon {h}"] = ("forecast", np.arange(h, 4 * horizons, horizons))
            for r, n in enumerate(ROW_NAMES):
                out[f"cell {r} {h}"] = ("forecast", np.array([r * horizons + h]))
    return out


def acceleration(model, obs, action_map: dict) -> np.ndarray:
    """[N] the deterministic command in m/s^2: the env's map of SB3's actions in
    [-1, 1] (`action_map`: ``acceleration_range`` and ``max_brake``), so that two
    commands below an agent's brake limit count as the same command."""
    n = len(obs["base"]) if isinstance(obs, dict) else len(obs)
    a = np.asarray(model.predict(obs, deterministic=True)[0]).reshape(n, -1)[:, 0]
    return commanded_acceleration(a, action_map["acceleration_range"], action_map["max_brake"])


def importance(model, obs, rows: np.ndarray, names: dict, action_map, repeats: int,
               seed: int) -> dict[str, float]:
    """RMS change [m/s^2] of the command when each group is shuffled over `rows`."""
    sub = {k: v[rows] for k, v in obs.items()} if isinstance(obs, dict) else obs[rows]
    ref = acceleration(model, sub, action_map)
    rng = np.random.default_rng(seed)
    out = {}
    for name, (key, cols) in names.items():
        moved = []
        for _ in range(repeats):
            perm = rng.permutation(len(ref))
            shuffled = {k: v.copy() for k, v in sub.items()} if isinstance(sub, dict) else sub.copy()
            arr = shuffled[key] if key is not None else shuffled
            arr[:, cols] = arr[perm][:, cols]
            moved.append(np.sqrt(np.mean((acceleration(model, shuffled, action_map) - ref) ** 2)))
        out[name] = float(np.mean(moved))
    return out


def plot(result: dict, horizons_s: list[float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.2), constrained_layout=True)
    for ax, part in zip(axes, ("all", "closing")):
        imp = result[part]
        grid = np.array([[imp[f"cell {r} {h}"] for h in range(len(horizons_s))] for r in range(4)])
        im = ax.imshow(grid, aspect="auto", cmap="viridis", vmin=0)
        ax.set_xticks(range(len(horizons_s)), [f"{h:g}" for h in horizons_s])
        ax.set_yticks(range(4), ROW_NAMES)
        ax.set_xlabel("forecast horizon [s]")
        ax.set_title(f"{part} steps (n={result['n_' + part]})")
        fig.colorbar(im, ax=ax, label="RMS change of command [m/s$^2$]")
    fig.suptitle(f"{result['agent']}: permutation importance of each forecast cell")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agent", required=True, help="pretrained (the shipped agent) or an SB3 .zip")
    p.add_argument("--forecast", choices=FORECASTS, default=None,
                   help="the forecasts the agent was trained with (default: read from its json)")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--repeats", type=int, default=5, help="shuffles per feature")
    p.add_argument("--duration", type=int, default=None, help="episode length [s]")
    p.add_argument("--out", type=Path, required=True, help="folder for sensitivity.json and .png")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.agent in SCRIPTED:
        raise ConfigError(f"--agent {args.agent} has no observation to read: pass a trained agent")
    torch.set_num_threads(1)
    kind = args.forecast or trained_forecast(args.agent)
    forecast = None if kind == "none" else {"predictor": kind, "seed": args.seed}
    env = make_agent_env(args.agent, forecast, {"duration": args.duration} if args.duration else None)
    model = load_agent_for(args.agent, env)
    obs = stack(collect(model, env, args.episodes, args.seed, not args.no_progress))
    base = obs["base"] if isinstance(obs, dict) else obs
    fc = getattr(env.unwrapped, "forecaster", None)
    horizons_s = [] if fc is None else [float(h) for h in fc.horizons_s]
    action_map = {"acceleration_range": tuple(env.unwrapped.config["action"]["acceleration_range"]),
                  "max_brake": env.unwrapped.config["max_brake"]}
    env.close()
    rel_speed = base[:, 2] * 20.0  # (leader - ego) [m/s], see ACCObservation
    closing = np.flatnonzero((base[:, 5] > 0.5) & (rel_speed < -1.0))
    names = groups(obs, len(horizons_s))
    result: dict[str, Any] = {"agent": args.agent, "forecast": kind, "episodes": args.episodes,
                              "seed": args.seed, "repeats": args.repeats, "horizons_s": horizons_s,
                              "unit": "RMS change of the acceleration command [m/s^2]",
                              "n_all": int(len(base)), "n_closing": int(len(closing))}
    result["all"] = importance(model, obs, np.arange(len(base)), names, action_map, args.repeats, args.seed)
    result["closing"] = (importance(model, obs, closing, names, action_map, args.repeats, args.seed)
                         if len(closing) > 1 else {n: float("nan") for n in names})
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sensitivity.json").write_text(json.dumps(result, indent=2))
    print(f"{args.agent} (forecast {kind}), {args.episodes} episodes from seed {args.seed}: "
          f"{result['n_all']} steps, {result['n_closing']} closing in; {result['unit']}")
    print("| feature | all steps | closing in |\n|---|---:|---:|")
    for n in names:
        if not n.startswith("cell"):
            label = n
            if n.startswith("forecast horizon"):
                label = f"forecast at {horizons_s[int(n.split()[-1])]:g} s (all rows)"
            print(f"| {label} | {result['all'][n]:.3f} | {result['closing'][n]:.3f} |")
    if horizons_s:
        plot(result, horizons_s, args.out / "sensitivity.png")
        print(f"wrote {args.out / 'sensitivity.json'} and {args.out / 'sensitivity.png'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """`_main`, with a missing or refused agent file or a bad setting as one line, exit code 2."""
    try:
        return _main(argv)
    except (ConfigError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
