"""`AgentConfig`: everything an ACC agent was trained with, in one checked record.

`agents.train_acc` maps its flags onto the fields, checks them here before
anything is written, and saves the record beside the agent
(``OUT/train_acc.json``; the shipped agent's is ``acc-sac-crossfusor.json``).
`AgentConfig.for_agent` reads it back for `agents.evaluate`, `agents.demo`,
`agents.sensitivity` and `benchmarks/ship_agent.py`, and `AgentConfig.env_config`
gives the env config the agent drove under.

The JSON holds every field, and may hold one more key, ``provenance``: facts
about the agent that are not settings (how it was picked, the command that
made it), kept apart from them and never read as settings.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from crossfusor.errors import ConfigError
from crossfusor.registry import ENV_FORECASTERS
from envs.highway import headroom_config
from envs.reward import ACCReward
from envs.settings import is_integer, is_number, valid_hard_start_mix

#: The forecasts an agent can be trained with: a shipped forecaster the env drives with
#: (`crossfusor.registry.ENV_FORECASTERS`: crossfusor, the default, and crossfusor-ngsim),
#: constant velocity, or none.
FORECASTS = (*ENV_FORECASTERS, "cv", "none")
#: The Stable-Baselines3 algorithms an agent can be trained with.
ALGO_NAMES = ("ppo", "sac", "td3")
#: The config's file name in a training run's folder.
CONFIG_FILE = "train_acc.json"
#: The JSON key of the facts that are not settings.
PROVENANCE = "provenance"


class AgentConfigError(ConfigError):
    """An `AgentConfig` field outside what it allows: `field` names it, `problem`
    says what is allowed and what was given."""

    def __init__(self, name: str, problem: str) -> None:
        super().__init__(f"{name} {problem}")
        self.field, self.problem = name, problem

    def as_flag(self) -> str:
        """The message with the field named as its command-line flag (``--hard-starts``)."""
        return f"--{self.field.replace('_', '-')} {self.problem}"


def _positive_int(v: Any) -> bool:
    return is_integer(v) and v >= 1


#: (field, check, what is allowed) of the fields checked one by one.
CHECKS = (
    ("forecast", lambda v: v in FORECASTS, f"one of {', '.join(FORECASTS)}"),
    ("algo", lambda v: v in ALGO_NAMES, f"one of {', '.join(ALGO_NAMES)}"),
    ("timesteps", _positive_int, "at least 1"),
    ("seed", is_integer, "an integer"),
    ("n_envs", _positive_int, "at least 1"),
    ("eval_every", _positive_int, "at least 1 timestep"),
    ("eval_episodes", _positive_int, "at least 1"),
    ("net_arch", lambda v: len(v) > 0 and all(_positive_int(n) for n in v), "hidden layer sizes >= 1"),
    ("action_smoothing", lambda v: is_number(v) and 0 <= v < 1, "in [0, 1) (0.6 at 10 Hz: a 0.2 s lag)"),
    ("speed_cap", lambda v: v is None or (is_number(v) and v > 0), "a set speed > 0 m/s"),
    ("ttc_features", lambda v: isinstance(v, bool), "True or False"),
    ("brake_headroom", lambda v: is_number(v) and v >= 0, ">= 0 m/s^2"),
    ("hard_starts", lambda v: is_number(v) and 0 <= v <= 1, "a share in [0, 1]"),
    ("hard_start_mix", lambda v: v is None or valid_hard_start_mix(v),
     "three weights >= 0 (jam, open, close) with a positive sum, e.g. 1,1,4"),
    ("demos", lambda v: is_integer(v) and v >= 0, "a number of steps >= 0"),
    ("brake_ramp", lambda v: is_number(v) and v >= 0, ">= 0 s"),
    ("forecast_leader", lambda v: isinstance(v, bool), "True or False"),
)


@dataclass(frozen=True)
class AgentConfig:
    """How an ACC agent was trained (`agents.train_acc`'s flag of the same name,
    with ``_`` for ``-``, says more of each).

    Attributes:
        forecast: one of `FORECASTS`; "none" trains on the plain observation.
        algo: one of `ALGO_NAMES`.
        timesteps: env steps of training.
        seed: seed of the networks, the training envs (seed, seed + 1, ...),
            the training-time evaluation env (seed + 10000) and the demonstrations' (seed + 20000).
        n_envs: training sub-envs.
        eval_every, eval_episodes: timesteps between training-time evaluations, and their episodes.
        net_arch: hidden layer sizes of actor and critic.
        action_smoothing: the ego's actuator lag s in [0, 1) per 0.1 s step.
        speed_cap: the ACC set speed [m/s], or None.
        ttc_features: time headway and inverse TTC in the observation.
        brake_headroom: [m/s^2] how far the action map goes below the car's
            hardest braking (-6 m/s^2, which stays the limit).
        hard_starts: share of training episodes that start hard.
        hard_start_mix: odds (jam, open, close) of the hard starts, or None (equal).
        reward: `ACCReward` fields of the training reward (any subset; {} is the default reward).
        demos: replay-buffer steps of IDM emergency-start demonstrations (SAC, TD3).
        brake_ramp: [s] the training traffic's braking events build up over this long.
        forecast_leader: the forecast gap row from a forecast of the leader too.

    Raises:
        AgentConfigError: naming the first field outside what it allows.
    """

    forecast: str = "crossfusor"
    algo: str = "sac"
    timesteps: int = 50_000
    seed: int = 0
    n_envs: int = 1
    eval_every: int = 5_000
    eval_episodes: int = 5
    net_arch: tuple[int, ...] = (64, 64)
    action_smoothing: float = 0.0
    speed_cap: float | None = None
    ttc_features: bool = False
    brake_headroom: float = 0.0
    hard_starts: float = 0.0
    hard_start_mix: tuple[float, float, float] | None = None
    reward: Mapping[str, float] = field(default_factory=dict)
    demos: int = 0
    brake_ramp: float = 0.0
    forecast_leader: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "net_arch", tuple(self.net_arch))
        if self.hard_start_mix is not None:
            object.__setattr__(self, "hard_start_mix", tuple(self.hard_start_mix))
        object.__setattr__(self, "reward", dict(self.reward))
        for name, ok, allowed in CHECKS:
            value = getattr(self, name)
            if not ok(value):
                raise AgentConfigError(name, f"must be {allowed}, got {value!r}")
        self._check_combinations()

    def _check_combinations(self) -> None:
        """The checks that read more than one field (and the reward's own)."""
        try:
            ACCReward.from_dict(self.reward)
        except ValueError as e:
            raise AgentConfigError("reward", f"is not an ACCReward: {e}") from None
        if self.demos and self.algo == "ppo":
            raise AgentConfigError("demos", f"needs an off-policy algorithm (sac, td3), got {self.demos} "
                                            f"with {self.algo}")
        if self.forecast_leader and (self.forecast == "none" or self.n_envs != 1):
            raise AgentConfigError("forecast_leader", f"needs a forecast and n_envs 1, got forecast "
                                                      f"{self.forecast!r}, n_envs {self.n_envs}")

    # -- the env the agent drove ------------------------------------------------------------

    def car_config(self) -> dict[str, Any]:
        """The env config of the car and observation (actuator lag, set speed, TTC
        features and, with brake headroom, the action map ``action`` and ``max_brake``):
        what the agent drives with wherever it drives."""
        return {"action_smoothing": self.action_smoothing, "speed_cap": self.speed_cap,
                "ttc_features": self.ttc_features, **headroom_config(self.brake_headroom)}

    def env_config(self, training: bool = False) -> dict[str, Any]:
        """The env config of training (`training`) or of its training-time
        evaluation: the car (`car_config`), the training reward (``acc_reward``,
        when it has fields) and traffic (``brake_ramp``, when > 0); training also
        starts a share ``hard_start_rate`` of its episodes hard, with the odds
        ``hard_start_mix`` when given."""
        config = self.car_config()
        if self.brake_ramp:
            config["brake_ramp"] = float(self.brake_ramp)
        if self.reward:
            config["acc_reward"] = dict(self.reward)
        if not training:
            return config
        config["hard_start_rate"] = self.hard_starts
        if self.hard_start_mix is not None:
            config["hard_start_mix"] = tuple(self.hard_start_mix)
        return config

    def forecast_options(self) -> dict[str, Any]:
        """The `Forecaster` settings beyond the predictor: ``{"forecast_leader": True}`` or {}."""
        return {"forecast_leader": True} if self.forecast_leader else {}

    def reward_overrides(self) -> dict[str, Any]:
        """The training reward's fields that differ from `ACCReward`'s defaults."""
        default = ACCReward().to_dict()
        return {k: v for k, v in self.reward.items() if _listed(v) != _listed(default[k])}

    # -- the file beside the agent ----------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """Every field, as JSON values (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def save(self, path: str | Path, provenance: Mapping[str, Any] | None = None) -> None:
        """Write `to_json` (and `provenance` under its own key, when given) to `path`."""
        record = self.to_json() | ({PROVENANCE: dict(provenance)} if provenance else {})
        Path(path).write_text(json.dumps(record, indent=2))

    @classmethod
    def from_json(cls, record: Mapping[str, Any]) -> AgentConfig:
        """The config of a `to_json` record (its ``provenance`` left out).

        Raises:
            AgentConfigError: for a missing field, an unknown key (naming the
                nearest field) or a value outside what its field allows.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        for key in record:
            if key not in names and key != PROVENANCE:
                near = difflib.get_close_matches(str(key), names, n=1)
                raise AgentConfigError(str(key), "is not an agent setting" + (f"; did you mean {near[0]!r}?"
                                                                               if near else ""))
        missing = [n for n in names if n not in record]
        if missing:
            raise AgentConfigError(missing[0], "is missing (every field is recorded)")
        return cls(**{n: record[n] for n in names})

    @classmethod
    def for_agent(cls, path: str | Path) -> AgentConfig:
        """The config of the agent at `path`: a run folder (its `CONFIG_FILE`) or an
        agent zip (the JSON of the same name beside it, else its folder's `CONFIG_FILE`).

        Raises:
            ConfigError: when there is no such file, or it is not JSON or not a
                valid config (the message names the file).
        """
        path = Path(path)
        options = [path / CONFIG_FILE] if path.is_dir() else [path.with_suffix(".json"), path.parent / CONFIG_FILE]
        file = next((p for p in options if p.is_file()), None)
        if file is None:
            raise ConfigError(f"{path}: no {CONFIG_FILE} beside it to say how it was trained")
        try:
            record = json.loads(file.read_text())
            if not isinstance(record, dict):
                raise ValueError("not a JSON object")
            return cls.from_json(record)
        except (ValueError, ConfigError) as e:
            raise ConfigError(f"{file}: {e}") from None

    def command(self, out: str | Path) -> str:
        """The `agents.train_acc` command line that trains this config into `out`."""
        flags = [f"--algo {self.algo}", f"--forecast {self.forecast}", f"--timesteps {self.timesteps}",
                 f"--eval-every {self.eval_every}", f"--eval-episodes {self.eval_episodes}",
                 f"--action-smoothing {self.action_smoothing}", f"--hard-starts {self.hard_starts}"]
        flags += [f"--n-envs {self.n_envs}"] * (self.n_envs != 1)
        flags += [f"--net-arch {','.join(map(str, self.net_arch))}"] * (self.net_arch != (64, 64))
        flags += [f"--speed-cap {self.speed_cap}"] * (self.speed_cap is not None)
        flags += ["--ttc-features"] * self.ttc_features
        flags += [f"--brake-headroom {self.brake_headroom:g}"] * bool(self.brake_headroom)
        if self.hard_start_mix is not None:
            flags.append("--hard-start-mix " + ",".join(f"{w:g}" for w in self.hard_start_mix))
        flags += [f"--reward {k}={v:g}" for k, v in self.reward_overrides().items()]
        flags += [f"--demos {self.demos}"] * bool(self.demos)
        flags += [f"--brake-ramp {self.brake_ramp:g}"] * bool(self.brake_ramp)
        flags += ["--forecast-leader"] * self.forecast_leader
        return " ".join(["python -m agents.train_acc", *flags, f"--seed {self.seed}", f"--out {out}"])


def _listed(value: Any) -> list:
    """A number or a sequence of numbers as a list, to compare reward fields."""
    return list(value) if isinstance(value, (list, tuple)) else [value]


#: The config of a driver that was not trained (idm, idm-lagged): no forecast, the default car.
UNTRAINED = AgentConfig(forecast="none")
