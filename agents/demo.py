"""The project's main job: the shipped ACC agent drives ``CrossfusorHighway-v0``
with the shipped Crossfusor's forecasts, beside highway-env's IDM ego on the same traffic.

    python -m agents.demo --episodes 3 --seed 0 --out demo

Needs no data and no training. Episode i of every driver is
``reset(seed=seed + i)``, so both meet the same traffic. Prints the
evaluation figures (collisions, time headway, TTC, jerk, speed, reward, with
95% confidence intervals) of the agent and of the IDM ego; writes
``OUT/acc_episode.png``: speed, gap and time headway of both drivers over the
first episode, and the agent's forecast fans at a few moments. ``--gif`` adds
``OUT/acc_episode.gif``, the rendered first episode with the forecast drawn
ahead of the ego. Any other agent zip trained by `agents.train_acc` can be
given with ``--agent``. An agent trained with an actuator lag or a set speed
(``train_acc --action-smoothing``, ``--speed-cap``) drives with them, and the
IDM ego is then shown twice: as highway-env has it, and with the same lag and
set speed. ``--aeb T`` drives the agent with the emergency brake of
``agents.evaluate --aeb`` and says how often it acted. ``--mpc FUTURE`` adds
the model-predictive ACC of ``agents.mpc`` on the agent's car, with that
leader future (constant-speed, cv, crossfusor, scenario, oracle), to the
table and the figure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from agents.evaluate import (load_driver, make_agent_env, make_shield, metrics_of, shield_label,
                             trained_config, trained_forecast)
from agents.metrics import summarise
from crossfusor.errors import CheckpointError, ConfigError
from envs.episode import run_episode

COLUMNS = [("collision_rate", "collision rate", "{:.2f}"), ("p5_headway_s", "5th pct headway [s]", "{:.2f}"),
           ("mean_headway_s", "mean headway [s]", "{:.2f}"),
           ("share_headway_below_1s", "time below 1 s headway", "{:.3f}"), ("min_ttc_s", "min TTC [s]", "{:.1f}"),
           ("share_episodes_min_ttc_below_3s", "episodes with TTC < 3 s", "{:.2f}"),
           ("rms_jerk", "RMS jerk [m/s^3]", "{:.2f}"), ("mean_speed", "mean speed [m/s]", "{:.2f}"),
           ("mean_reward", "mean reward", "{:.3f}")]


def drive(agent: str, episodes: int, seed: int, forecast: dict | None, config: dict | None,
          gif: bool, progress: bool, aeb: float | None = None) -> tuple[list[dict[str, Any]], list, dict | None]:
    """The driver's episode logs, the first episode's frames (with `gif`) and, with
    `aeb` (a TTC in s), the emergency brake's `make_shield` dict with its counts."""
    env = make_agent_env(agent, forecast, config, render_mode="rgb_array" if gif else None)
    policy = load_driver(agent, env)
    shield = None if aeb is None else {"ttc": aeb}
    if shield is not None:
        policy = guard = make_shield(policy, env, shield)
    frames: list = []
    logs = [run_episode(env, policy, seed + i, frames if gif and i == 0 else None)
            for i in tqdm(range(episodes), desc=agent, disable=not progress)]
    if shield is not None:
        shield.update(interventions=guard.interventions, steps=guard.steps)
    env.close()
    return logs, frames, shield


def table(rows: dict[str, dict[str, list[float]]]) -> str:
    names = list(rows)
    out = ["| metric | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for key, label, fmt in COLUMNS:
        cells = []
        for n in names:
            m, lo, hi = rows[n][key]
            cells.append(fmt.format(m) + ("" if np.isnan(lo) else f" [{fmt.format(lo)}, {fmt.format(hi)}]"))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def figure(path: Path, agent_log: dict, idm_log: dict, seed: int, agent_name: str,
           extra: tuple[dict, str] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from envs.demo import plot_fans

    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    lines = [(agent_log, "r-", agent_name), (idm_log, "k--", "IDM ego")]
    if extra is not None:
        lines.append((extra[0], "b-.", extra[1]))
    for log, style, label in lines:
        led = np.isfinite(log["time_headway"])  # steps with a leader
        axes[0].plot(log["t"], log["speed"], style, lw=1.2, label=label)
        axes[1].plot(log["t"], np.where(led, log["gap"], np.nan), style, lw=1.2, label=label)
        axes[2].plot(log["t"], np.where(led, log["time_headway"], np.nan), style, lw=1.2, label=label)
    axes[0].set_ylabel("ego speed [m/s]")
    axes[0].legend(loc="lower right")
    axes[1].set_ylabel("gap to leader [m]")
    axes[2].axhspan(1.0, 2.5, color="g", alpha=0.1, label="reward's headway band")
    axes[2].set_ylim(0, 6)
    axes[2].set_ylabel("time headway [s]")
    axes[2].legend(loc="upper right", fontsize=8)
    if any(x is not None for x in agent_log["samples"]):
        plot_fans(axes[3], agent_log["t"], agent_log["s"], agent_log["speed"], agent_log["samples"])
        axes[3].set_title("the agent's observed forecasts of its own motion", fontsize=9)
    else:
        axes[3].text(0.5, 0.5, "this agent drives without forecasts", ha="center", transform=axes[3].transAxes)
    axes[3].set_xlabel("time [s]")
    end = " (crashed)" if agent_log["crashed"] else ""
    others = "the IDM ego" if extra is None else f"the IDM ego and {extra[1]}"
    fig.suptitle(f"CrossfusorHighway-v0, episode seed {seed}: {agent_name}{end} and {others}, same traffic")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def validate(args: argparse.Namespace) -> None:
    """The flags' values, before any agent file is read or anything written.

    Raises:
        ConfigError: naming the flag and the value.
    """
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be at least 1, got {args.episodes}")
    if args.duration is not None and args.duration < 1:
        raise ConfigError(f"--duration must be at least 1 s, got {args.duration}")
    if args.aeb is not None and not args.aeb > 0:
        raise ConfigError(f"--aeb needs a time to collision > 0 s, got {args.aeb:g}")
    if args.mpc is not None:
        from agents.mpc import check_future_name

        try:
            check_future_name(args.mpc)
        except ConfigError as exc:
            raise ConfigError(f"--mpc: {exc}") from None


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agent", default="pretrained", help="pretrained (the shipped agent) or an SB3 zip")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=int, default=None, help="episode length [s] (default: the env's 40)")
    p.add_argument("--out", type=Path, default=Path("demo"))
    p.add_argument("--gif", action="store_true", help="also write OUT/acc_episode.gif (slower)")
    p.add_argument("--json", type=Path, default=None, help="write both drivers' figures here")
    p.add_argument("--aeb", type=float, default=None, metavar="TTC",
                   help="drive the agent with the emergency brake of agents.evaluate --aeb: while the TTC "
                        "to the leader is below TTC s, brake at least as hard as IDM")
    p.add_argument("--mpc", default=None, metavar="FUTURE",
                   help="also drive the MPC ACC (agents.mpc) on the agent's car with this leader future: "
                        "constant-speed, cv, crossfusor, scenario, scenario-<share> or oracle")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    validate(args)
    torch.set_num_threads(1)
    config = {"duration": args.duration} if args.duration else {}
    actuator = trained_config(args.agent)  # the lag and set speed the agent was trained with
    kind = trained_forecast(args.agent)
    forecast = None if kind == "none" else {"predictor": kind, "seed": args.seed}
    t0 = time.perf_counter()
    agent_logs, frames, shield = drive(args.agent, args.episodes, args.seed, forecast, config, args.gif,
                                       not args.no_progress, args.aeb)
    idm_logs, _, _ = drive("idm", args.episodes, args.seed, None, config, False, not args.no_progress)
    name = "shipped agent" if args.agent == "pretrained" else Path(args.agent).name
    name = f"{name} ({kind} forecasts)" + ("" if shield is None else " + emergency brake")
    rows = {name: summarise([metrics_of(g) for g in agent_logs]),
            "IDM ego": summarise([metrics_of(g) for g in idm_logs])}
    all_logs = agent_logs + idm_logs
    lag, cap = actuator["action_smoothing"], actuator["speed_cap"]
    if lag > 0 or cap:  # show IDM on the agent's actuator too
        lagged, _, _ = drive("idm", args.episodes, args.seed, None, config | actuator, False, not args.no_progress)
        same = ", ".join(([f"lag {lag}"] if lag > 0 else []) + ([f"set speed {cap:g} m/s"] if cap else []))
        rows[f"IDM ego, same actuator ({same})"] = summarise([metrics_of(g) for g in lagged])
        all_logs += lagged
    extra = None
    if args.mpc is not None:
        agent = f"mpc:{args.mpc}"
        mpc_logs, _, _ = drive(agent, args.episodes, args.seed, None, config | trained_config(agent), False,
                               not args.no_progress)
        label = f"MPC, {args.mpc} leader"
        rows[label] = summarise([metrics_of(g) for g in mpc_logs])
        all_logs += mpc_logs
        extra = (mpc_logs[0], label)
    wall = time.perf_counter() - t0
    steps = sum(len(g["t"]) for g in all_logs)
    print(f"{args.episodes} episodes per driver from seed {args.seed}, same traffic; "
          f"{steps} steps in {wall:.0f} s\n")
    print(table(rows))
    if shield is not None:
        print(f"\n{name}: {shield_label(shield)}")
    args.out.mkdir(parents=True, exist_ok=True)  # only once the agent has been read and driven
    figure(args.out / "acc_episode.png", agent_logs[0], idm_logs[0], args.seed, name, extra)
    print(f"\nwrote {args.out / 'acc_episode.png'}")
    if frames:
        from envs.render import save_gif

        n = save_gif(args.out / "acc_episode.gif", frames)
        print(f"wrote {args.out / 'acc_episode.gif'} ({n} frames)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"agent": args.agent, "forecast": kind, "seed": args.seed,
                                         "episodes": args.episodes, "shield": shield, "summary": rows}, indent=2, default=float))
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
