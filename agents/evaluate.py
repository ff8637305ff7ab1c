"""Evaluate an ACC driver on ``CrossfusorHighway-v0``: a trained SB3 agent or the IDM ego.

    python -m agents.evaluate --agent pretrained --episodes 500 --seed 5000 --json acc/agent-fresh.json
    python -m agents.evaluate --agent idm-lagged --episodes 500 --seed 5000 --json acc/idm-lagged-fresh.json
    python -m agents.evaluate --agent idm --episodes 500 --seed 5000 --json acc/idm-fresh.json

Drivers (``--agent``):
    pretrained: the shipped agent (``agents/pretrained/acc-sac-crossfusor.zip``),
        on the car it was trained with (its JSON: actuator lag, set speed,
        brake limit).
    an SB3 zip: likewise, from the ``train_acc.json`` beside it, which also
        names its algorithm; nothing pickled in the zip is unpickled
        (`agents.loading`), so a zip carrying code is refused, not run.
    idm: the IDM ego on the env's default car (no actuator lag, no set speed).
    idm-lagged: the same IDM ego on the shipped agent's car: its actuator lag
        (``action_smoothing``), set speed (``speed_cap``) and brake limit, read
        from the agent's JSON (`idm_lagged_config`), so that IDM and the agent
        are compared through one actuator.
    mpc:<future>: the model-predictive controller of `agents.mpc` on the same
        car as idm-lagged, against a leader future: constant-speed, cv,
        crossfusor, scenario, scenario-<share> (e.g. scenario-0.9) or oracle;
        ``--mpc KEY=VALUE`` sets its weights. Its QP solve and leader-future
        times per step, and the leader future's RMSE at 1-5 s against what
        the leader then did, are printed and written to ``--json`` (key "mpc").

Every driver meets the same traffic: episode i is ``reset(seed=seed + i)``.
The seeds are labelled (`episode_range`): 100-299 is the development range
(replayed to design the safety margins and the shipping rule, so its figures
are not fresh), 5000-5999 the fresh evaluation range, anything else "other".
Prints per-metric values with 95% intervals (Student t for means, Wilson for
rates, an episode bootstrap for the pooled-step p5 headway; see
`agents.metrics`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

import envs  # noqa: F401  (registers the env)
from agents.config import FORECASTS, UNTRAINED, AgentConfig
from agents.loading import load_agent_zip
from agents.metrics import (HEADWAY_DEFINITION, INTERVALS, STANDSTILL_HEADWAY_S, EpisodeMetrics, counts,
                            episode_metrics, summarise)
from crossfusor.errors import CheckpointError, ConfigError
from envs.drivers import idm_action
from envs.episode import run_episode
from envs.reward import time_to_collision

PRETRAINED = Path(__file__).resolve().parent / "pretrained" / "acc-sac-crossfusor.zip"  # + .json: how it was made
IDM = "idm"  # the IDM ego on the env's default car
IDM_LAGGED = "idm-lagged"  # the IDM ego on the car of IDM_LAGGED_CAR_OF
IDM_LAGGED_CAR_OF = "pretrained"  # the agent whose car (actuator lag, set speed, brake limit) idm-lagged drives
SCRIPTED = (IDM, IDM_LAGGED)  # drivers that are not a trained agent
MPC_PREFIX = "mpc:"  # mpc:<future>: agents.mpc on the car of IDM_LAGGED_CAR_OF
#: Episode seeds replayed to design the safety margins and the shipping rule: not fresh.
DEVELOPMENT_SEEDS = range(100, 300)
#: Episode seeds kept for evaluation only.
FRESH_SEEDS = range(5000, 6000)


def episode_range(first: int, last: int) -> str:
    """The label of the episode seeds `first`..`last` (inclusive).

    Returns:
        "development" when any of them is in `DEVELOPMENT_SEEDS` (the figures
        are then not fresh), "fresh" when all are in `FRESH_SEEDS`, else "other".

    Raises:
        ValueError: when `last` < `first`.
    """
    if last < first:
        raise ValueError(f"an episode range needs first <= last, got {first}..{last}")
    if first <= DEVELOPMENT_SEEDS[-1] and last >= DEVELOPMENT_SEEDS[0]:
        return "development"
    if first >= FRESH_SEEDS[0] and last <= FRESH_SEEDS[-1]:
        return "fresh"
    return "other"


def load_agent(path: str | Path):
    """An SB3 SAC, TD3 or PPO model from its zip, by the algorithm recorded in the
    JSON beside it, on the spaces of the env it was trained on; nothing in the
    zip is unpickled (`agents.loading`).

    Raises:
        CheckpointError: for a missing or refused file (the message says why).
    """
    agent = "pretrained" if str(path) == "pretrained" else str(path)
    file = PRETRAINED if agent == "pretrained" else Path(agent)
    if not file.is_file():
        raise CheckpointError(f"{file}: no such agent file")
    observation_space, action_space = trained_spaces(agent)
    return load_agent_zip(file, agent_config(agent), observation_space, action_space)


def trained_spaces(agent: str) -> tuple[gym.Space, gym.Space]:
    """The observation and action spaces of the env `agent` was trained on: its
    recorded observation (`trained_config`) with or without forecasts."""
    forecast = None if trained_forecast(agent) == "none" else {"predictor": "defer"}
    env = envs.CrossfusorHighwayEnv(config={**trained_config(agent), "vehicles_count": 0, "forecast": forecast})
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def load_agent_for(agent: str, env: gym.Env):
    """`load_agent`, refusing an agent trained on another observation space than `env`'s.

    Raises:
        ConfigError: when the spaces differ (the forecast given is not the one it was trained with).
    """
    model = load_agent(agent)
    if model.observation_space != env.observation_space:
        raise ConfigError(f"{agent}: trained on observations {model.observation_space}, but this env gives "
                         f"{env.observation_space}: pass the --forecast it was trained with")
    return model


def is_scripted(agent: str) -> bool:
    """Whether `agent` is a driver that was not trained (idm, idm-lagged, mpc:<future>)."""
    return agent in SCRIPTED or agent.startswith(MPC_PREFIX)


def load_driver(agent: str, env: gym.Env, mpc: dict | None = None, runtime: str = "torch"
                ) -> Callable[[Any], np.ndarray]:
    """'idm' or 'idm-lagged' (the IDM ego; the car is the env's), 'mpc:<future>'
    (an `agents.mpc.MPCDriver` of the env's car, `mpc` overriding its settings,
    its forecasts in `runtime`), 'pretrained' (the shipped agent) or an SB3 zip.

    Raises:
        ConfigError: for an unknown MPC future or setting.
    """
    if agent.startswith(MPC_PREFIX):
        from agents.mpc import make_mpc_driver

        return make_mpc_driver(env, agent[len(MPC_PREFIX):], runtime=runtime, **(mpc or {}))
    if agent in SCRIPTED:
        return lambda obs: idm_action(env.unwrapped)
    model = load_agent_for(agent, env)
    return lambda obs: model.predict(obs, deterministic=True)[0]


class Shield:
    """A safety layer over a driver: when `triggered` says so, the command
    becomes the smaller (harder braking) of the driver's and the IDM driver's;
    otherwise the driver's own. Counts its interventions and steps."""

    def __init__(self, drive: Callable[[Any], np.ndarray], env: gym.Env) -> None:
        self.drive, self.env = drive, env
        self.steps = self.interventions = 0

    def triggered(self, obs: Any) -> bool:
        raise NotImplementedError

    def __call__(self, obs: Any) -> np.ndarray:
        action = self.drive(obs)
        self.steps += 1
        if self.triggered(obs):
            self.interventions += 1
            return np.minimum(action, idm_action(self.env.unwrapped))
        return action


class ForecastShield(Shield):
    """Triggered when the forecast gap to the current leader at `horizon_s`
    falls below `min_gap` metres (needs a driver that sees forecasts).

    Raises:
        ConfigError: for an env without forecasts, or a horizon it does not forecast.
    """

    def __init__(self, drive: Callable[[Any], np.ndarray], env: gym.Env, min_gap: float = 2.0,
                 horizon_s: float = 1.0) -> None:
        super().__init__(drive, env)
        fc = getattr(env.unwrapped, "forecaster", None)
        if fc is None:
            raise ConfigError("--shield needs an agent that sees forecasts (its trigger is the forecast gap)")
        if not np.any(np.isclose(fc.horizons_s, horizon_s)):
            raise ConfigError(f"--shield horizon {horizon_s} s is not one of the forecast's horizons "
                             f"{list(fc.horizons_s)}")
        self.min_gap = float(min_gap)
        self.column = int(np.flatnonzero(np.isclose(fc.horizons_s, horizon_s))[0])
        self.forecaster = fc

    def triggered(self, obs: Any) -> bool:
        return bool(self.forecaster.unflatten(obs["forecast"])[2][self.column] < self.min_gap)


class TTCShield(Shield):
    """An emergency brake (AEB-like) for any driver, forecasts or not: triggered
    while the time to collision with the current leader (gap over closing
    speed, now) is below `ttc` seconds.

    Raises:
        ConfigError: for a `ttc` that is not > 0.
    """

    def __init__(self, drive: Callable[[Any], np.ndarray], env: gym.Env, ttc: float = 3.0) -> None:
        super().__init__(drive, env)
        if not ttc > 0:
            raise ConfigError(f"--aeb needs a time to collision > 0 s, got {ttc}")
        self.ttc = float(ttc)

    def triggered(self, obs: Any) -> bool:
        s = self.env.unwrapped.acc_state()
        return bool(s["has_leader"]) and time_to_collision(s["gap"], s["speed"], s["leader_speed"]) < self.ttc


def make_shield(drive: Callable[[Any], np.ndarray], env: gym.Env, shield: dict) -> Shield:
    """A `TTCShield` for {"ttc": T}, else a `ForecastShield` for {"min_gap", "horizon_s"}."""
    if "ttc" in shield:
        return TTCShield(drive, env, ttc=shield["ttc"])
    return ForecastShield(drive, env, min_gap=shield["min_gap"], horizon_s=shield["horizon_s"])


def make_eval_env(forecast: dict | None, config: dict | None = None, render_mode: str | None = None) -> gym.Env:
    """The plain ACC env (forecast None) or ``CrossfusorHighway-v0`` with forecasts."""
    if forecast is None:
        return envs.CrossfusorHighwayEnv(config=config, render_mode=render_mode)
    return gym.make("CrossfusorHighway-v0", config=config, forecast=forecast, render_mode=render_mode)


def make_agent_env(agent: str, forecast: dict | None, config: dict | None = None,
                   render_mode: str | None = None) -> gym.Env:
    """`make_eval_env` under the env config `agent` was trained with
    (`trained_config`: its actuator lag, set speed and observation) and, for a
    forecast, its forecast options (`trained_forecast_options`); keys of `config`
    and `forecast` override them."""
    if forecast is not None:
        forecast = trained_forecast_options(agent) | forecast
    return make_eval_env(forecast, trained_config(agent) | (config or {}), render_mode)


def trained_forecast_options(agent: str) -> dict:
    """The `Forecaster` options an agent was trained with beyond the predictor
    (`AgentConfig.forecast_options`); {} for idm and idm-lagged."""
    return agent_config(agent).forecast_options()


def metrics_of(log: dict[str, Any]) -> EpisodeMetrics:
    return episode_metrics(log["time_headway"], log["ttc"], log["jerk"], log["speed"], log["reward"],
                           log["crashed"])


def agent_config(agent: str) -> AgentConfig:
    """How `agent` was trained (`AgentConfig.for_agent`: the shipped agent's JSON,
    or the one beside an agent zip); `UNTRAINED` for idm and idm-lagged.

    Raises:
        ConfigError: when an agent zip has no valid config beside it.
    """
    if is_scripted(agent):
        return UNTRAINED
    return AgentConfig.for_agent(PRETRAINED if agent == "pretrained" else Path(agent))


def trained_forecast(agent: str) -> str:
    """The forecast an agent was trained with ('none' for idm and idm-lagged)."""
    return agent_config(agent).forecast


def trained_config(agent: str) -> dict:
    """The env config of the car an agent drives with (`AgentConfig.car_config`:
    actuator lag, set speed, TTC features and action map); for idm the env's
    default car, for idm-lagged and mpc:<future> `idm_lagged_config`."""
    if agent == IDM_LAGGED or agent.startswith(MPC_PREFIX):
        return idm_lagged_config()
    return agent_config(agent).car_config()


def idm_lagged_config() -> dict:
    """The env config of idm-lagged: `trained_config` of `IDM_LAGGED_CAR_OF`
    (its actuator lag, set speed, and brake limit with its action map, which
    IDM's command goes through unchanged: `idm_action` maps an acceleration
    onto whatever range the action has), without TTC features (IDM reads the
    car's state, not the observation)."""
    return trained_config(IDM_LAGGED_CAR_OF) | {"ttc_features": False}


def run(agent: str, episodes: int, seed: int, forecast: dict | None, config: dict | None = None,
        progress: bool = True, shield: dict | None = None, timing: dict | None = None,
        mpc: dict | None = None, runtime: str = "torch") -> list[EpisodeMetrics]:
    """Metrics of `episodes` episodes; episode i is ``reset(seed=seed + i)``.
    `forecast`: None for the plain ACC observation, else the Forecaster's arguments.
    `shield`: `make_shield` arguments ({"ttc": T}, or {"min_gap", "horizon_s"}), or
    None; its intervention count is then written into the dict (keys
    "interventions", "steps"). `timing`: a dict into which an MPC driver writes
    its per-step times (`agents.mpc.MPCDriver.timing`, ms) and its leader
    futures' errors. `mpc`, `runtime`: as `load_driver`."""
    env = make_agent_env(agent, forecast, config)
    drive = driver = load_driver(agent, env, mpc, runtime)
    if shield is not None:
        drive = guard = make_shield(driver, env, shield)
    out = [metrics_of(run_episode(env, drive, seed + i))
           for i in tqdm(range(episodes), desc=f"evaluating {agent}", disable=not progress)]
    if shield is not None:
        shield.update(interventions=guard.interventions, steps=guard.steps)
    if timing is not None and hasattr(driver, "timing"):
        timing.update(driver.timing())
    env.close()
    return out


def speed_cap_arg(value: str) -> dict:
    """``--speed-cap``: the env config it sets, a set speed [m/s] or, for off
    (none), no set speed (to drive an agent trained with one without it)."""
    if value.lower() in ("off", "none"):
        return {"speed_cap": None}
    try:
        return {"speed_cap": float(value)}
    except ValueError:
        raise argparse.ArgumentTypeError(f"a speed in m/s or off, got {value!r}") from None


def shield_label(shield: dict) -> str:
    """How a run's safety layer reads in tables: its trigger and how often it acted."""
    trigger = (f"emergency brake (TTC < {shield['ttc']:g} s" if "ttc" in shield
               else f"shield (gap at {shield['horizon_s']:g} s < {shield['min_gap']:g} m")
    return f"{trigger}; took over {shield['interventions']} of {shield['steps']} steps)"


AGENT_HELP = ("idm (the IDM ego, the env's default car: no actuator lag, no set speed), idm-lagged (the IDM "
              "ego on the shipped agent's car: its actuator lag, set speed and brake limit, from its JSON), "
              "mpc:<future> (agents.mpc on idm-lagged's car; future constant-speed, cv, crossfusor, "
              "scenario, scenario-<share> or oracle), pretrained (the shipped agent) or an SB3 .zip")


def build_parser() -> argparse.ArgumentParser:
    """The command line of `main`."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agent", required=True, help=AGENT_HELP)
    p.add_argument("--episodes", type=int, default=20, help="episodes, at least 1 (default 20)")
    p.add_argument("--seed", type=int, default=100,
                   help=f"seed of the first episode (default 100); seeds {DEVELOPMENT_SEEDS[0]}-"
                        f"{DEVELOPMENT_SEEDS[-1]} are the development range, {FRESH_SEEDS[0]}-{FRESH_SEEDS[-1]} "
                        "the fresh one")
    p.add_argument("--forecast", choices=FORECASTS, default=None,
                   help="the forecasts the agent was trained with (default: read from its train_acc.json)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--duration", type=int, default=None, help="episode length [s]")
    p.add_argument("--shield", type=float, default=None, metavar="MIN_GAP",
                   help="wrap the agent in a ForecastShield: brake at least as hard as IDM whenever the "
                        "forecast gap at 1 s is below MIN_GAP metres")
    p.add_argument("--aeb", type=float, default=None, metavar="TTC",
                   help="wrap the driver in an emergency brake (TTCShield): brake at least as hard as IDM "
                        "whenever the time to collision with the leader is below TTC seconds; for any "
                        "driver, forecasts or not")
    p.add_argument("--action-smoothing", type=float, default=None, metavar="S",
                   help="the ego's actuator lag (env config action_smoothing; default: the agent's "
                        "own, 0 for idm, the shipped agent's for idm-lagged)")
    p.add_argument("--speed-cap", type=speed_cap_arg, default={}, metavar="V|off",
                   help="an ACC set speed [m/s] over whatever drives: the command is capped at "
                        "(V - speed) / 1 s (env config speed_cap; default: the agent's own set speed "
                        "from its train_acc.json, none for idm, the shipped agent's for idm-lagged); "
                        "off drives without one")
    p.add_argument("--brake-ramp", type=float, default=0.0, metavar="T",
                   help="the traffic: braking events that build up over T s (env config brake_ramp; "
                        "default 0, at once, whatever the agent was trained on)")
    p.add_argument("--mpc", action="append", default=[], metavar="KEY=VALUE",
                   help="an MPC driver's setting (agents.mpc.MPCSettings, e.g. w_jerk=16), repeatable")
    p.add_argument("--runtime", choices=("torch", "onnx"), default="torch",
                   help="where an MPC driver's Crossfusor futures run (onnx: ONNX Runtime, the same "
                        "samples to float tolerance, about twice as fast on one thread)")
    p.add_argument("--json", type=Path, default=None)
    return p


def env_config(args: argparse.Namespace) -> dict:
    """The env config of a run: the driver's (`trained_config`) under the
    command line's overrides."""
    config = trained_config(args.agent)
    if args.action_smoothing is not None:
        config["action_smoothing"] = args.action_smoothing
    config.update(args.speed_cap)
    if args.duration is not None:
        config["duration"] = args.duration
    if args.brake_ramp:
        config["brake_ramp"] = args.brake_ramp
    return config


def print_report(args: argparse.Namespace, kind: str, config: dict, shield: dict | None, wall: float,
                 summary: dict[str, list[float]], tally: dict[str, int]) -> None:
    """The text report: what drove where, then each metric with its interval."""
    last = args.seed + args.episodes - 1
    print(f"{args.agent} (forecast {kind}, action smoothing {config['action_smoothing']}, "
          f"speed cap {config['speed_cap']}): {args.episodes} episodes, seeds {args.seed}-{last} "
          f"({episode_range(args.seed, last)} range), in {wall:.0f} s")
    if shield is not None:
        print(f"  {shield_label(shield)}")
    for name, (m, lo, hi) in summary.items():
        print(f"  {name:36s} {m:8.3f}  [{lo:.3f}, {hi:.3f}]")
    print(f"  episodes with a per-episode p5 headway below 1 s: {tally['episodes_p5_headway_below_1s']} of "
          f"{tally['episodes_with_leader']} with a leader ({tally['episodes']} in all)")
    print(f"  headway: steps without a leader left out; at standstill {STANDSTILL_HEADWAY_S:g} s (kept)")


def json_record(args: argparse.Namespace, kind: str, config: dict, shield: dict | None, wall: float,
                episodes: list[EpisodeMetrics], summary: dict[str, list[float]]) -> dict:
    """What ``--json`` writes: the run, how its driver was made, each episode's
    scalars, the summary and the definitions behind it."""
    trained = agent_config(args.agent)  # how it was trained, for the tables
    last = args.seed + args.episodes - 1
    return {"agent": args.agent, "forecast": kind, "trained_forecast": trained.forecast,
            "seed": args.seed, "seed_range": [args.seed, last], "episode_range": episode_range(args.seed, last),
            "car_of": IDM_LAGGED_CAR_OF if args.agent == IDM_LAGGED or args.agent.startswith(MPC_PREFIX) else None,
            "duration": args.duration, "wall_s": wall, "shield": shield,
            "action_smoothing": config["action_smoothing"], "speed_cap": config["speed_cap"],
            "max_brake": config.get("max_brake"), "ttc_features": config["ttc_features"],
            "forecast_leader": kind != "none" and bool(trained_forecast_options(args.agent)),
            **trained_record(trained), "brake_ramp": args.brake_ramp,
            "headway_definition": HEADWAY_DEFINITION, "standstill_headway_s": STANDSTILL_HEADWAY_S,
            "intervals": INTERVALS, "counts": counts(episodes),
            "episodes": [e.record() for e in episodes], "summary": summary}


def trained_record(trained: AgentConfig) -> dict:
    """The ``trained_*`` keys of the ``--json`` record (and ``brake_headroom``)."""
    return {"trained_hard_starts": float(trained.hard_starts), "trained_reward": trained.reward_overrides(),
            "trained_hard_start_mix": None if trained.hard_start_mix is None else list(trained.hard_start_mix),
            "brake_headroom": float(trained.brake_headroom), "trained_demos": int(trained.demos),
            "trained_brake_ramp": float(trained.brake_ramp)}


def validate(args: argparse.Namespace) -> None:
    """Every flag within its range, before any env is made or anything written.

    Raises:
        ConfigError: naming the flag, the value and what is allowed.
    """
    if args.agent.startswith(MPC_PREFIX):
        from agents.mpc import MPCSettings, check_future_name, parse_settings

        check_future_name(args.agent[len(MPC_PREFIX):])
        MPCSettings(**parse_settings(args.mpc))
    elif args.mpc:
        raise ConfigError(f"--mpc sets an MPC driver's weights; --agent {args.agent} is not one (mpc:<future>)")
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be at least 1, got {args.episodes}")
    cap = args.speed_cap.get("speed_cap")
    if cap is not None and not (math.isfinite(cap) and cap > 0):
        raise ConfigError(f"--speed-cap must be a set speed > 0 m/s or off, got {cap:g}")
    if args.duration is not None and args.duration < 1:
        raise ConfigError(f"--duration must be at least 1 s, got {args.duration}")
    if args.action_smoothing is not None and not 0 <= args.action_smoothing < 1:
        raise ConfigError(f"--action-smoothing must be in [0, 1), got {args.action_smoothing:g}")
    if not args.brake_ramp >= 0:
        raise ConfigError(f"--brake-ramp must be >= 0 s, got {args.brake_ramp:g}")
    if args.aeb is not None and not args.aeb > 0:
        raise ConfigError(f"--aeb needs a time to collision > 0 s, got {args.aeb:g}")
    if args.shield is not None and not math.isfinite(args.shield):
        raise ConfigError(f"--shield needs a finite gap in metres, got {args.shield:g}")
    if args.shield is not None and args.aeb is not None:
        raise ConfigError("--shield and --aeb are two safety layers: pass one")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        validate(args)
        torch.set_num_threads(1)
        kind = args.forecast or trained_forecast(args.agent)
        forecast = None if kind == "none" else {"predictor": kind, "seed": args.seed}
        config = env_config(args)
        shield = ({"min_gap": args.shield, "horizon_s": 1.0} if args.shield is not None
                  else {"ttc": args.aeb} if args.aeb is not None else None)
        timing = {} if args.agent.startswith(MPC_PREFIX) else None
        t0 = time.perf_counter()
        mpc = None
        if args.agent.startswith(MPC_PREFIX):
            from agents.mpc import parse_settings

            mpc = parse_settings(args.mpc)
        episodes = run(args.agent, args.episodes, args.seed, forecast, config, progress=not args.no_progress,
                       shield=shield, timing=timing, mpc=mpc, runtime=args.runtime)
    except (ConfigError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    summary = summarise(episodes)
    print_report(args, kind, config, shield, wall, summary, counts(episodes))
    if timing:
        print(f"  MPC per step over {timing['steps']} steps: QP solve {timing['solve_ms_mean']:.2f} ms mean, "
              f"{timing['solve_ms_max']:.2f} ms max; leader future {timing['future_ms_mean']:.2f} ms mean, "
              f"{timing['future_ms_max']:.2f} ms max")
        rmse = timing["leader_forecast_rmse_m"]
        print("  leader future's RMSE at " + " / ".join(rmse) + " s: "
              + " / ".join(f"{v:.2f}" for v in rmse.values()) + " m")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        record = json_record(args, kind, config, shield, wall, episodes, summary)
        if timing is not None:
            record["mpc"] = timing | {"runtime": args.runtime}
        args.json.write_text(json.dumps(record, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
