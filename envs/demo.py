"""Drive ``CrossfusorHighway-v0`` with an IDM ego and score the shipped
predictor's live forecasts against what the ego then really did.

    python -m envs.demo --episodes 2 --seed 0 --out demo

Needs no data and no training: it uses the Crossfusor checkpoint shipped in
the package. Prints, per horizon, the RMSE of the forecast ego displacement
(Crossfusor and constant velocity, same steps) and the share of outcomes
inside the forecast's +-1.64 std band; writes ``OUT/episode.png`` (speed, gap,
time headway, and forecast fans at a few moments) and, with ``--gif``, an
animation of the rendered first episode with the forecast drawn on it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

import envs  # noqa: F401  (registers the env)
from crossfusor.errors import CheckpointError, ConfigError, DataError
from envs.drivers import idm_action
from envs.episode import run_episode, states_before_actions
from envs.errors import EnvConfigError


def demo_log(log: dict) -> dict[str, np.ndarray]:
    """A `run_episode` log as the scoring reads it: the state each action was
    chosen in (`states_before_actions`), with "gap" and "headway" NaN and
    "valid" False where there was no leader or the history was not full."""
    states = states_before_actions(log)
    led = np.array(states["has_leader"], bool)
    out = {k: np.array(states[k]) for k in ("t", "s", "speed", "forecast")}
    out.update(gap=np.where(led, states["gap"], np.nan), headway=np.where(led, states["time_headway"], np.nan),
               valid=np.array(states["history_filled"]) >= 1.0, samples=states["samples"])
    return out


def score(logs: list[dict], horizon_index: np.ndarray) -> dict[str, np.ndarray]:
    """Forecast errors at each horizon over steps whose future is recorded.

    Raises:
        EnvConfigError: when no step has a full history and a full 5 s future.
    """
    err_cf, err_cv, inside, spread = [], [], [], []
    for log in logs:
        n = len(log["t"])
        for k in range(n):
            last = k + horizon_index[-1] + 1
            if last >= n or not log["valid"][k]:
                continue
            truth = log["s"][k + horizon_index + 1] - log["s"][k]
            fc = log["forecast"][k]
            err_cf.append(fc[0] - truth)
            err_cv.append(log["speed"][k] * (horizon_index + 1) * 0.1 - truth)
            inside.append(np.abs(fc[0] - truth) <= 1.64 * fc[3])
            spread.append(fc[3])
    if not err_cf:
        raise EnvConfigError("episodes too short to score a 5 s forecast: raise --steps")
    e1, e2 = np.array(err_cf), np.array(err_cv)
    return {"rmse_crossfusor": np.sqrt((e1**2).mean(0)), "rmse_cv": np.sqrt((e2**2).mean(0)),
            "inside": np.array(inside).mean(0), "spread": np.array(spread).mean(0), "n": len(e1)}


def plot_fans(ax, t: np.ndarray, s: np.ndarray, speed: np.ndarray, samples: list, moments: int = 4) -> None:
    """Forecast fans (90% band and mean of the samples) at a few moments, against
    what the ego then did, all relative to constant velocity; `samples[k]` is
    the [N, 50] forecast made at step k (or None), `s` the ego's position [m]."""
    t, s, speed = np.asarray(t), np.asarray(s), np.asarray(speed)
    first = next((k for k, x in enumerate(samples) if x is not None), None)
    ks = np.linspace(max(first or 0, 30), len(t) - 52, moments).astype(int) \
        if first is not None and len(t) - 52 > max(first, 30) else []
    dt = np.arange(1, 51) * 0.1
    for n, k in enumerate(ks):
        if samples[k] is None:
            continue
        cv = speed[k] * dt  # both curves shown relative to constant velocity
        truth = s[k + 1:k + 51] - s[k]
        lo, hi = np.quantile(samples[k], [0.05, 0.95], axis=0)
        ax.fill_between(t[k] + dt, lo - cv, hi - cv, color="r", alpha=0.25, lw=0,
                        label="forecast 90% band" if n == 0 else None)
        ax.plot(t[k] + dt, samples[k].mean(0) - cv, "r--", lw=1, label="forecast mean" if n == 0 else None)
        ax.plot(t[k] + dt[:len(truth)], truth - cv[:len(truth)], "b-", lw=1.5,
                label="what the ego did" if n == 0 else None)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_ylabel("5 s ahead, minus const.\nvelocity [m]")
    if len(ks):
        ax.legend(loc="lower left", fontsize=8)


def figure(path: Path, log: dict, horizons: np.ndarray, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["t"]
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    axes[0].plot(t, log["speed"], "b-")
    axes[0].set_ylabel("ego speed [m/s]")
    axes[1].plot(t, log["gap"], "k-")
    axes[1].set_ylabel("gap to leader [m]")
    axes[2].plot(t, log["headway"], "g-")
    axes[2].axhspan(1.0, 2.5, color="g", alpha=0.1, label="ACC headway band")
    axes[2].set_ylim(0, 6)
    axes[2].set_ylabel("time headway [s]")
    axes[2].legend(loc="upper right")
    plot_fans(axes[3], t, log["s"], log["speed"], log["samples"])
    axes[3].set_xlabel("time [s]")
    fig.suptitle(f"CrossfusorHighway-v0, IDM ego, seed {seed}: forecasts of the shipped Crossfusor")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    """The command line of `main`."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--steps", type=int, default=300, help="steps per episode at most (10 Hz)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--predictor", default="crossfusor", help="crossfusor, crossfusor-ngsim, cv, idm or a checkpoint path")
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--sampler-steps", type=int, default=None, help="DDIM steps (default: the env's)")
    p.add_argument("--refresh-every", type=int, default=None, help="steps between predictor runs")
    p.add_argument("--out", type=Path, default=Path("demo"))
    p.add_argument("--gif", action="store_true", help="also write OUT/episode.gif (slower)")
    p.add_argument("--no-progress", action="store_true")
    return p


def validate(args: argparse.Namespace) -> None:
    """The counts at least 1, before any env is made.

    Raises:
        EnvConfigError: naming the flag and the value.
    """
    for flag in ("episodes", "steps", "samples"):
        if getattr(args, flag) < 1:
            raise EnvConfigError(f"--{flag} must be at least 1, got {getattr(args, flag)}")


def main(argv: list[str] | None = None) -> int:
    """`_main`, with a bad flag, a predictor file that cannot be read (or episodes too
    short to score) as one line, exit code 2."""
    args = build_parser().parse_args(argv)
    try:
        validate(args)
        return _main(args)
    except (ConfigError, DataError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _main(args: argparse.Namespace) -> int:
    torch.set_num_threads(1)
    forecast = {"predictor": args.predictor, "num_samples": args.samples, "seed": args.seed}
    if args.sampler_steps is not None:
        forecast["sampler_steps"] = args.sampler_steps
    if args.refresh_every is not None:
        forecast["refresh_every"] = args.refresh_every
    env = gym.make("CrossfusorHighway-v0", render_mode="rgb_array" if args.gif else None,
                   forecast=forecast)
    fc = env.unwrapped.forecaster
    logs, frames = [], [] if args.gif else None
    t0 = time.perf_counter()
    steps = 0
    for ep in tqdm(range(args.episodes), desc="episodes", disable=args.no_progress):
        idm = lambda obs: idm_action(env.unwrapped)  # noqa: E731
        logs.append(demo_log(run_episode(env, idm, args.seed + ep, frames if ep == 0 else None, args.steps)))
        steps += len(logs[-1]["t"])
    wall = time.perf_counter() - t0
    horizons = fc.horizons_s
    s = score(logs, fc.horizon_index)
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"{args.episodes} episodes, {steps} steps in {wall:.1f} s ({steps / wall:.1f} steps/s), "
          f"seed {args.seed}, predictor {args.predictor} ({args.samples} samples)")
    print(f"forecast of the ego's displacement over {s['n']} steps with a full 5 s future:\n")
    print("| horizon [s] | " + " | ".join(f"{h:.1f}" for h in horizons) + " |")
    print("|---|" + "---:|" * len(horizons))
    print("| RMSE predictor [m] | " + " | ".join(f"{x:.2f}" for x in s["rmse_crossfusor"]) + " |")
    print("| RMSE const. velocity [m] | " + " | ".join(f"{x:.2f}" for x in s["rmse_cv"]) + " |")
    print("| mean spread (std) [m] | " + " | ".join(f"{x:.2f}" for x in s["spread"]) + " |")
    print("| inside +-1.64 std | " + " | ".join(f"{x:.2f}" for x in s["inside"]) + " |")
    figure(args.out / "episode.png", logs[0], horizons, args.seed)
    print(f"\nwrote {args.out / 'episode.png'}")
    if frames:
        from envs.render import save_gif

        n = save_gif(args.out / "episode.gif", frames)
        print(f"wrote {args.out / 'episode.gif'} ({n} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
