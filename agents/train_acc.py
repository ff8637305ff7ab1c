"""Train an ACC agent on ``CrossfusorHighway-v0`` with Stable-Baselines3.

    python -m agents.train_acc --algo sac --forecast crossfusor --timesteps 50000 --seed 0 --out runs/acc

``--forecast none`` trains on the plain ACC observation (MlpPolicy with
`StateExtractor`, the base branch of `ForecastExtractor`); ``cv`` and
``crossfusor`` add the forecast (MultiInputPolicy with `ForecastExtractor`).
With ``--n-envs`` > 1 the sub-envs run in subprocesses and one
`BatchedForecastVecEnv` call forecasts for all of them. An evaluation callback
keeps the best model (``OUT/best_model.zip``; a run shorter than ``--eval-every``
evaluates nothing and makes none, and says so); TensorBoard logs go to OUT/tb
when tensorboard is installed. ``--hard-starts P`` makes a share P of the
training episodes start in a jam, a jam with the lane empty ahead, or close
behind a braking leader (states the env's spawn almost never gives);
evaluation always uses the plain start. ``--speed-cap V`` gives the ego an ACC
set speed V [m/s] (its command is capped at (V - speed) / 1 s), in training and
evaluation alike: like the actuator lag it is part of the car the agent drives, and
`agents.evaluate` and the demo read it back from OUT/train_acc.json.
``--brake-headroom H`` maps the action onto [-6 - H, 3] m/s^2 with the car still
braking at most at -6 (read back the same way). ``--ttc-features`` adds time
headway and inverse TTC to the observation (read back the same way).
``--reward KEY=VALUE`` changes an `envs.ACCReward` field for
training (``w_impact=5``: a crash costs more the faster it is); it is recorded
too, but `agents.evaluate` scores every driver on the default reward.
``--demos N`` (SAC and TD3) puts N steps of the IDM ego driving emergency starts
(close behind a braking leader, 8 s each, through the training env's car, observation
and reward) into the replay buffer before training: transitions in which hard
braking saves the episode, which the agent's own exploration rarely finds.
``--forecast-leader``
makes the forecast gap row from a forecast of the leader as well (the leader's
own leader drives that forecast), instead of the leader at constant speed.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import sys
from pathlib import Path

import torch
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import SubprocVecEnv
from tqdm.auto import tqdm

import envs  # noqa: F401  (registers the env)
from agents.config import CONFIG_FILE, FORECASTS, AgentConfig, AgentConfigError
from agents.extractor import ForecastExtractor, StateExtractor
from crossfusor.errors import ConfigError
from crossfusor.training.loop import check_device
from envs.batched import BatchedForecastVecEnv
from envs.drivers import idm_action

ALGOS = {"sac": SAC, "ppo": PPO, "td3": TD3}


class ProgressCallback(BaseCallback):
    """A tqdm bar over timesteps showing the last evaluation's mean reward
    (SB3's own bar needs `rich`; tqdm is already a dependency)."""

    def __init__(self, total: int, evaluation: EvalCallback | None = None, disable: bool = False) -> None:
        super().__init__()
        self.total, self.evaluation, self.disable = total, evaluation, disable
        self.bar = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, unit="step", desc="training", disable=self.disable)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        if self.evaluation is not None and self.evaluation.evaluations_results:
            self.bar.set_postfix(eval_return=f"{self.evaluation.last_mean_reward:.1f}",
                                 best=f"{self.evaluation.best_mean_reward:.1f}", refresh=False)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


class SameTrafficEvalCallback(EvalCallback):
    """SB3's EvalCallback, except that every evaluation drives the same episodes
    (the eval env is reseeded before each one). Without it each evaluation meets
    the next episodes of the eval env's stream, and "best model" mostly picks
    the evaluation that drew the easiest traffic."""

    def __init__(self, *args, eval_seed: int = 0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.eval_seed = eval_seed

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


def make_env(forecast: str, n_envs: int, seed: int, config: dict | None = None,
             forecast_leader: bool = False):
    """A VecEnv of `n_envs` CrossfusorHighway envs with the chosen forecasts;
    `forecast_leader`: the gap row from a forecast of the leader too (one env only)."""
    if forecast == "none":
        return make_vec_env(envs.CrossfusorHighwayEnv, n_envs=n_envs, seed=seed,
                            env_kwargs={"config": config})
    if n_envs == 1:
        options = {"predictor": forecast, "seed": seed} | ({"forecast_leader": True} if forecast_leader else {})
        return make_vec_env("CrossfusorHighway-v0", n_envs=1, seed=seed,
                            env_kwargs={"config": config, "forecast": options})
    if forecast_leader:
        raise ValueError("forecast_leader runs in one env (the batched forecast wrapper does not forecast leaders)")
    venv = make_vec_env("CrossfusorHighway-v0", n_envs=n_envs, seed=seed, vec_env_cls=SubprocVecEnv,
                        env_kwargs={"config": config, "forecast": {"predictor": "defer", "seed": seed}})
    return BatchedForecastVecEnv(venv, predictor=forecast)


def reward_arg(value: str) -> tuple[str, float]:
    """``--reward KEY=VALUE``: one `ACCReward` field and its number."""
    key, sep, number = value.partition("=")
    try:
        if not sep:
            raise ValueError
        return key.strip(), float(number)
    except ValueError:
        raise argparse.ArgumentTypeError(f"KEY=VALUE with a number, e.g. w_impact=5, got {value!r}") from None


def mix_arg(value: str) -> tuple[float, ...]:
    """``--hard-start-mix JAM,OPEN,CLOSE``: the weights (`AgentConfig` checks them)."""
    try:
        return tuple(float(x) for x in value.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"three weights >= 0 with a positive sum, e.g. 1,1,4, got {value!r}") from None


#: The demonstrations' episodes: every one an emergency start, 8 s long (the IDM ego
#: survives such starts).
DEMO_CONFIG = {"hard_start_rate": 1.0, "hard_start_mix": (0.0, 0.0, 1.0), "duration": 8}


def add_demonstrations(model, venv, steps: int, progress: bool = True) -> dict[str, int]:
    """Drive the IDM ego in `venv` (a one-env VecEnv whose transitions match the
    training env's) for `steps` steps and add every transition to `model`'s replay
    buffer as SB3 would store its own (the true last observation of an episode,
    time-outs marked so that they bootstrap). Returns counts of the episodes
    finished, those that began with an emergency start and those that crashed."""
    if venv.num_envs != 1:
        raise ValueError(f"demonstrations are driven in one env, got a VecEnv of {venv.num_envs}")
    base = venv.envs[0].unwrapped
    counts = {"steps": steps, "episodes": 0, "close_starts": 0, "crashed": 0}
    obs = venv.reset()
    for _ in tqdm(range(steps), desc="IDM demonstrations", unit="step", disable=not progress):
        action = idm_action(base)[None]
        next_obs, reward, done, infos = venv.step(action)
        stored = {k: v.copy() for k, v in next_obs.items()} if isinstance(next_obs, dict) else next_obs.copy()
        if done[0]:
            last = infos[0]["terminal_observation"]
            if isinstance(stored, dict):
                for k in stored:
                    stored[k][0] = last[k]
            else:
                stored[0] = last
            counts["episodes"] += 1
            counts["close_starts"] += infos[0]["start"] == "close"  # the terminal step's info
            counts["crashed"] += bool(infos[0].get("crashed"))
        model.replay_buffer.add(obs, stored, action, reward, done, infos)
        obs = next_obs
    return counts


def build(algo: str, forecast: str, env, seed: int, tensorboard_log: str | None = None,
          net_arch: tuple[int, ...] = (64, 64), device: str = "cpu", **algo_kwargs):
    """An SB3 model; `net_arch` is the hidden layers of actor and critic (SB3's
    defaults, 256-256 for SAC/TD3, cost 1.5x the training time here and were
    not needed for a 6-number state)."""
    policy = "MlpPolicy" if forecast == "none" else "MultiInputPolicy"
    policy_kwargs: dict = {"net_arch": list(net_arch),
                           "features_extractor_class": StateExtractor if forecast == "none" else ForecastExtractor}
    return ALGOS[algo](policy, env, seed=seed, policy_kwargs=policy_kwargs, verbose=0,
                       tensorboard_log=tensorboard_log, device=device, **algo_kwargs)


def build_parser() -> argparse.ArgumentParser:
    """The command line of `main`; the defaults are `AgentConfig`'s."""
    d = AgentConfig()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=sorted(ALGOS), default=d.algo)
    p.add_argument("--forecast", choices=FORECASTS, default=d.forecast)
    p.add_argument("--timesteps", type=int, default=d.timesteps)
    p.add_argument("--n-envs", type=int, default=d.n_envs)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--eval-every", type=int, default=d.eval_every, help="timesteps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    p.add_argument("--net-arch", default=",".join(map(str, d.net_arch)), help="hidden layer sizes, comma-separated")
    p.add_argument("--device", default="cpu",
                   help="torch device for the networks: cpu (default: SB3 advises it for MLP policies; "
                        "the env and forecasts run on the CPU anyway), cuda or auto")
    p.add_argument("--action-smoothing", type=float, default=d.action_smoothing, metavar="S",
                   help="the ego's actuator lag, a = S a_prev + (1 - S) a_command per step (env config "
                        "action_smoothing; 0.6 at 10 Hz is a 0.2 s time constant); evaluation and the "
                        "demo read it back from OUT/train_acc.json")
    p.add_argument("--hard-starts", type=float, default=d.hard_starts, metavar="P",
                   help="share of training episodes that start in a jam, a jam with the lane empty ahead, "
                        "or close behind a braking leader (env config hard_start_rate); the "
                        "evaluation env never does")
    p.add_argument("--hard-start-mix", type=mix_arg, default=d.hard_start_mix, metavar="JAM,OPEN,CLOSE",
                   help="the odds of the three hard starts (env config hard_start_mix; default 1,1,1), "
                        "e.g. 1,1,4 for more emergency starts close behind a braking leader")
    p.add_argument("--speed-cap", type=float, default=d.speed_cap, metavar="V",
                   help="an ACC set speed [m/s]: the ego's command is capped at (V - speed) / 1 s, in "
                        "training and evaluation (env config speed_cap; the reward's desired speed is "
                        "25); evaluation and the demo read it back from OUT/train_acc.json")
    p.add_argument("--ttc-features", action="store_true",
                   help="two more observation entries, time headway and inverse TTC (env config "
                        "ttc_features; see envs.ACCObservation); evaluation and the demo read it back")
    p.add_argument("--brake-headroom", type=float, default=d.brake_headroom, metavar="H",
                   help="map the action onto [-6 - H, 3] m/s^2 with the car's braking still limited at "
                        "-6 (env configs acceleration_range and max_brake), so that full braking lies "
                        "inside the action range rather than at its tanh-squashed end; evaluation and "
                        "the demo read it back")
    p.add_argument("--forecast-leader", action="store_true",
                   help="the forecast gap row from a forecast of the leader too (the leader as the study "
                        "vehicle, its own leader and the ego around it) instead of the leader at constant "
                        "speed: what the leader's leader, out of the ego's sight, is doing reaches the "
                        "agent (needs --n-envs 1; evaluation and the demo read it back)")
    p.add_argument("--brake-ramp", type=float, default=d.brake_ramp, metavar="T",
                   help="traffic whose braking events build up over T s (env config brake_ramp; "
                        "default 0, at once), in training and the training-time evaluation; "
                        "agents.evaluate picks its own traffic (--brake-ramp there)")
    p.add_argument("--reward", type=reward_arg, action="append", default=[], metavar="KEY=VALUE",
                   help="an ACCReward field for training (repeatable), e.g. w_impact=5; the training-time "
                        "evaluation uses it too, agents.evaluate scores every driver on the default reward")
    p.add_argument("--demos", type=int, default=d.demos, metavar="N",
                   help="SAC/TD3: N replay-buffer steps of the IDM ego driving emergency starts, added "
                        "before training (default 0, none)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--no-progress", action="store_true", help="print evaluations as lines instead of a bar")
    return p


def parse_net_arch(value: str) -> tuple[int, ...]:
    """``--net-arch 64,64`` -> (64, 64).

    Raises:
        ConfigError: unless it is a comma-separated list of integers >= 1.
    """
    try:
        sizes = tuple(int(n) for n in value.split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1:
        raise ConfigError(f"--net-arch must be hidden layer sizes >= 1, comma-separated (e.g. 64,64), "
                          f"got {value!r}")
    return sizes


def config_of(args: argparse.Namespace) -> AgentConfig:
    """The `AgentConfig` the command line asks for.

    Raises:
        ConfigError: naming the flag, the value and what is allowed.
    """
    settings = {f.name: getattr(args, f.name) for f in dataclasses.fields(AgentConfig)
                if f.name not in ("net_arch", "reward")}
    try:
        return AgentConfig(**settings, net_arch=parse_net_arch(args.net_arch), reward=dict(args.reward))
    except AgentConfigError as exc:
        raise ConfigError(exc.as_flag()) from None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        config = config_of(args)
        check_device("--device", args.device)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    set_random_seed(config.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    config.save(args.out / CONFIG_FILE)
    train(config, args.out, device=args.device, progress=not args.no_progress)
    return 0


def demonstrate(model, config: AgentConfig, out: Path, progress: bool) -> None:
    """`add_demonstrations` of ``config.demos`` steps in an env like the training
    env's but for `DEMO_CONFIG`; their counts go to OUT/demos.json and a line."""
    demo_env = make_env(config.forecast, 1, config.seed + 20_000,
                        {**config.env_config(training=True), **DEMO_CONFIG}, config.forecast_leader)
    counts = add_demonstrations(model, demo_env, config.demos, progress=progress)
    demo_env.close()
    (out / "demos.json").write_text(json.dumps(counts, indent=2))
    print(f"IDM demonstrations: {counts['steps']} steps, {counts['episodes']} episodes finished "
          f"({counts['close_starts']} emergency starts), {counts['crashed']} crashed")


def train(config: AgentConfig, out: Path, device: str = "cpu", progress: bool = True) -> None:
    """Train the (checked) `config` and save the models into `out`."""
    env = make_env(config.forecast, config.n_envs, config.seed, config.env_config(training=True),
                   config.forecast_leader)
    eval_env = make_env(config.forecast, 1, config.seed + 10_000, config.env_config(), config.forecast_leader)
    tb = str(out / "tb") if importlib.util.find_spec("tensorboard") else None
    model = build(config.algo, config.forecast, env, config.seed, tensorboard_log=tb, net_arch=config.net_arch,
                  device=device)
    if config.demos:
        demonstrate(model, config, out, progress)
    evaluation = SameTrafficEvalCallback(eval_env, eval_seed=config.seed + 10_000,
                                          best_model_save_path=str(out), log_path=str(out / "eval"),
                                          eval_freq=max(config.eval_every // config.n_envs, 1),
                                          n_eval_episodes=config.eval_episodes, deterministic=True,
                                          verbose=0 if progress else 1)
    progress_bar = ProgressCallback(config.timesteps, evaluation, not progress)
    model.learn(total_timesteps=config.timesteps, callback=CallbackList([evaluation, progress_bar]))
    model.save(out / "final_model")
    print(saved_note(out, config, evaluated=bool(evaluation.evaluations_timesteps)))


def saved_note(out: Path, config: AgentConfig, evaluated: bool) -> str:
    """What the run saved: the final model, and the best evaluated one when an
    evaluation fell within the run (else it says plainly that there is none)."""
    final, best = out / "final_model.zip", out / "best_model.zip"
    if evaluated:
        return f"saved {final} and the best evaluated model, {best}"
    stale = f" ({best} is from an earlier run)" if best.is_file() else ""
    return (f"saved {final}; no evaluation fell within --timesteps {config.timesteps} (one every --eval-every "
            f"{config.eval_every}), so this run made no best_model.zip{stale}: evaluate {final}")


if __name__ == "__main__":
    sys.exit(main())
