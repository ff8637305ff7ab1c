"""The ACC highway scenario behind ``CrossfusorHighway-v0``.

A small subclass of highway-env's ``HighwayEnv``: IDM/MOBIL traffic, the ego
under continuous longitudinal control only (it keeps its lane), simulation and
policy at 10 Hz, and disturbances that stress car-following: vehicles that
brake hard for a few seconds (stop-and-go waves propagate through IDM traffic
behind them) and the traffic's own MOBIL lane changes, which cut in. All
randomness comes from the env's ``np_random``.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.observation import ObservationType
from highway_env.envs.highway_env import HighwayEnv
from highway_env.vehicle.kinematics import Vehicle

from envs.errors import ActionError, EnvConfigError
from envs.reward import ACCReward, time_headway, time_to_collision
from envs.settings import check_env_config
from envs.traffic import FREE_GAP, TrafficEvents


def commanded_acceleration(action, acceleration_range=(-6.0, 3.0), max_brake: float | None = None):
    """The acceleration [m/s^2] an action in [-1, 1] commands: highway-env's linear
    map onto `acceleration_range`, then the car's brake limit (before the set speed
    and the actuator lag act on it). A number gives a float, an array an array."""
    lo, hi = acceleration_range
    acc = lo + (np.clip(np.asarray(action, dtype=float), -1.0, 1.0) + 1.0) / 2.0 * (hi - lo)
    if max_brake is not None:
        acc = np.maximum(acc, -float(max_brake))
    return float(acc) if acc.ndim == 0 else acc


def action_for(acc, acceleration_range=(-6.0, 3.0)):
    """The action in [-1, 1] that commands `acc` [m/s^2] (a number or an array):
    the inverse of highway-env's map onto `acceleration_range`, unclipped."""
    lo, hi = acceleration_range
    return 2 * (np.asarray(acc, dtype=float) - lo) / (hi - lo) - 1


class ACCObservation(ObservationType):
    """The ego's car-following state, scaled to about [-1, 1] (finite bounds):
    [speed / 40 m/s, gap / 200 m, (leader - ego speed) / 20 m/s, leader speed / 40 m/s,
    acceleration / 6 m/s^2, leader present (0/1)], and with the env config
    ``ttc_features`` two more: [time headway / 5 s (clipped to [0, 1]; 1 with no
    leader), closing speed / gap in 1/s, the inverse TTC (clipped to [-2, 2]; 0 with
    no leader)]. The gap / 200 m column gives a 10 m and a 1 m gap as 0.05 and
    0.005; the two ratios spread the last metres before a collision over their
    whole range."""

    NAMES = ("speed", "gap", "relative speed", "leader speed", "acceleration", "leader present")
    TTC_NAMES = ("time headway", "inverse TTC")  # appended with ttc_features
    SCALE = np.array([40.0, FREE_GAP, 20.0, 40.0, 6.0, 1.0], dtype=np.float32)
    LOW = np.array([0.0, -0.1, -2.0, 0.0, -2.0, 0.0], dtype=np.float32)
    HIGH = np.array([1.5, 1.0, 2.0, 1.5, 2.0, 1.0], dtype=np.float32)
    TTC_LOW = np.array([0.0, -2.0], dtype=np.float32)
    TTC_HIGH = np.array([1.0, 2.0], dtype=np.float32)
    HEADWAY_SCALE = 5.0  # [s]
    MIN_GAP = 0.1  # [m] the inverse TTC's denominator at least (touching is gap 0)

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self.ttc_features = bool(env.config.get("ttc_features", False))

    def space(self) -> spaces.Space:
        if self.ttc_features:
            return spaces.Box(np.concatenate([self.LOW, self.TTC_LOW]),
                              np.concatenate([self.HIGH, self.TTC_HIGH]), dtype=np.float32)
        return spaces.Box(self.LOW, self.HIGH, dtype=np.float32)

    def observe(self) -> np.ndarray:
        return self.features(self.env.acc_state(), self.ttc_features)

    @classmethod
    def features(cls, state: dict[str, Any], ttc_features: bool = False) -> np.ndarray:
        """The observation of an `acc_state`-like dict (speed, gap, leader_speed,
        acceleration, has_leader)."""
        raw = np.array([state["speed"], state["gap"], state["leader_speed"] - state["speed"],
                        state["leader_speed"], state["acceleration"], float(state["has_leader"])],
                       dtype=np.float32)
        base = np.clip(raw / cls.SCALE, cls.LOW, cls.HIGH)
        if not ttc_features:
            return base
        if state["has_leader"]:
            headway = time_headway(state["gap"], state["speed"]) / cls.HEADWAY_SCALE
            inverse_ttc = (state["speed"] - state["leader_speed"]) / max(state["gap"], cls.MIN_GAP)
        else:
            headway, inverse_ttc = 1.0, 0.0
        extra = np.clip(np.array([headway, inverse_ttc], dtype=np.float32), cls.TTC_LOW, cls.TTC_HIGH)
        return np.concatenate([base, extra])


class ForecastACCObservation(ObservationType):
    """``{"base": ACCObservation, "forecast": the Forecaster's rows}`` (a Dict space)."""

    def __init__(self, env: Any, forecaster: Any) -> None:
        super().__init__(env)
        self.acc = ACCObservation(env)
        self.forecaster = forecaster

    def space(self) -> spaces.Space:
        return spaces.Dict({"base": self.acc.space(), "forecast": self.forecaster.space})

    def observe(self) -> dict[str, np.ndarray]:
        return {"base": self.acc.observe(), "forecast": self.forecaster.forecast_now()}


class ACCEgoVehicle(Vehicle):
    """highway-env's kinematic vehicle, except that braking stops it rather than
    driving it backwards (a plain `Vehicle` reverses down to -40 m/s under a
    negative acceleration, which an ACC car cannot do), and that with
    `smoothing` s > 0 the commanded acceleration reaches the wheels through a
    first-order lag, ``a = s * a_previous + (1 - s) * a_command`` per action
    (an actuator with time constant ``-dt / ln s``; s = 0 applies it at once)."""

    smoothing: float = 0.0
    #: [m/s] an ACC's set speed, or None: a command is capped at
    #: (speed_cap - speed) / CAP_TIME, so the ego settles at the set speed and
    #: never accelerates past it (braking is never limited).
    speed_cap: float | None = None
    CAP_TIME = 1.0  # [s]
    #: [m/s^2] the hardest braking the car gives, or None: a command below
    #: -max_brake is applied as -max_brake (env config ``max_brake``).
    max_brake: float | None = None

    def act(self, action: dict | str | None = None) -> None:
        previous = float(self.action.get("acceleration", 0.0))
        super().act(action)
        if action and self.max_brake is not None:
            self.action["acceleration"] = max(float(self.action["acceleration"]), -self.max_brake)
        if action and self.speed_cap is not None:
            self.action["acceleration"] = min(float(self.action["acceleration"]),
                                              (self.speed_cap - self.speed) / self.CAP_TIME)
        if action and self.smoothing > 0:
            self.action["acceleration"] = (self.smoothing * previous
                                           + (1 - self.smoothing) * float(self.action["acceleration"]))

    def step(self, dt: float) -> None:
        self.clip_actions()
        self.action["acceleration"] = max(self.action["acceleration"], -self.speed / dt)
        super().step(dt)


class CrossfusorHighwayEnv(HighwayEnv):
    """IDM highway traffic for adaptive cruise control (see module docstring).

    Config keys beyond highway-env's (all in ``config``; nested dicts are
    merged key by key, never replaced whole). An unknown key, or a value
    outside what its key allows, is an `EnvConfigError` (`envs.settings`), and
    an action of another shape than the action space's an `ActionError`:
        acc_reward: dict of `ACCReward` fields.
        brake_rate: braking events per vehicle per second [1/s].
        brake_decel_speed: (lo, hi) share of its speed a braking vehicle slows to.
        brake_duration: (lo, hi) [s] how long it holds the lower speed.
        brake_ramp: 0 (default) drops a braking vehicle's target speed at
            once (IDM then brakes hard at once); T > 0 [s] lowers it along a
            straight line over T s, so the braking builds up over seconds, and
            the hold begins after the ramp. The ramp starts from the lower of
            the vehicle's target speed and its speed, so braking begins at
            once. It draws no random number of its own, so at 0 a seed's
            traffic is the unramped one; events last longer by T, so later
            events of a seed fall otherwise.
        action_smoothing: s in [0, 1), the ego's actuator lag (see
            `ACCEgoVehicle`): 0 (default) applies each command at once; 0.6 at
            10 Hz is a time constant of 0.2 s. It applies to whatever drives
            the ego (an agent, the IDM driver, a shield).
        speed_cap: None (default) or an ACC set speed [m/s] that caps the
            ego's command (see `ACCEgoVehicle.speed_cap`), for any driver.
        max_brake: None (default: the low end of the action's
            ``acceleration_range``) or the hardest braking [m/s^2] the ego's car
            gives, for any driver. With an ``acceleration_range`` that goes
            below -max_brake the agent has headroom: it reaches full braking
            before the end of its action range (`commanded_acceleration`).
        ttc_features: False (default) or True for two more observation
            entries, time headway and inverse TTC (see `ACCObservation`).
        forecast: None for the plain ACC observation, or a dict of `Forecaster`
            arguments (predictor, num_samples, threads, ...; `ForecastSettings`)
            for the Dict observation with forecasts, built in (what
            ``CrossfusorHighway-v0`` uses). A change by ``configure`` takes
            effect at the next reset.
        duration: the episode length [s]; the env truncates its episodes there.
        hard_start_rate: share of episodes (0 by default) that start in one of
            three states the spawn of highway-env almost never gives, drawn
            with the odds ``hard_start_mix`` (jam, open, close; equal by
            default) (``info["start"]`` says which); training uses them,
            evaluation does not:
            "jam": every vehicle, the ego included, starts at a share
                ``hard_start_jam_speed`` (lo, hi) of its speed, the others
                holding it for a braking event's duration before they pull
                away (the ego must learn to start from a crawl);
            "open": the same jam with the ego's lane empty for 200 m ahead
                (as if its leader had just changed lane);
            "close": the ego's leader is moved to a time headway
                ``hard_start_headway`` (lo, hi) [s] ahead, at a share
                ``hard_start_leader_speed`` (lo, hi) of the ego's speed, and
                starts a braking event at once (an emergency stop that
                braking in time survives).
            With the rate at 0 no random number is drawn for it, so a seed's
            traffic does not depend on the other hard-start keys.
    """

    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update({
            "observation": {"type": "Kinematics"},  # replaced by ACCObservation in define_spaces
            "action": {"type": "ContinuousAction", "longitudinal": True, "lateral": False,
                       "acceleration_range": [-6.0, 3.0]},
            "simulation_frequency": 10,  # [Hz]
            "policy_frequency": 10,  # [Hz]
            "lanes_count": 3,
            "vehicles_count": 20,
            "vehicles_density": 1.5,
            "duration": 40,  # [s]
            "initial_lane_id": None,
            "acc_reward": {},
            "brake_rate": 0.02,  # [1/s] per vehicle
            "brake_decel_speed": (0.2, 0.6),
            "brake_duration": (2.0, 6.0),  # [s]
            "brake_ramp": 0.0,  # [s]
            "action_smoothing": 0.0,
            "speed_cap": None,
            "max_brake": None,
            "ttc_features": False,
            "hard_start_rate": 0.0,
            "hard_start_mix": (1.0, 1.0, 1.0),
            "hard_start_jam_speed": (0.0, 0.3),
            "hard_start_headway": (0.4, 1.0),  # [s]
            "hard_start_leader_speed": (0.9, 1.0),
            "offroad_terminal": True,
            "forecast": None,
        })
        return config

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise EnvConfigError(f"render_mode must be None or one of {', '.join(map(repr, modes))}, "
                                 f"got {render_mode!r}")
        super().__init__(config, render_mode)

    def configure(self, config: dict | None) -> None:
        """Merge nested dicts key by key (highway-env's shallow update would drop keys),
        then check the whole config.

        A change of ``forecast`` takes effect at the next ``reset()``, which
        builds the new `Forecaster` (None turns the forecasts off).

        Raises:
            EnvConfigError: on an unknown key (naming the nearest known one) or a
                value outside what its key allows; the config is then left as it was.
        """
        if not config:
            return
        merged = dict(self.config)
        for key, value in config.items():
            if isinstance(value, dict) and isinstance(merged.get(key), dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = value
        check_env_config(merged, self.default_config())
        ACCReward.from_config(merged["acc_reward"])  # unknown keys and bad values fail here, early
        self.config = merged

    def define_spaces(self) -> None:
        super().define_spaces()
        forecaster = self.forecaster
        self.observation_type = ACCObservation(self) if forecaster is None else \
            ForecastACCObservation(self, forecaster)
        self.observation_space = self.observation_type.space()

    @property
    def forecaster(self):
        """The built-in `Forecaster` (None without config["forecast"]), as of the
        last reset: `sync_forecaster` makes it again there when config["forecast"]
        has changed."""
        if not hasattr(self, "_forecaster"):
            self.sync_forecaster()
        return self._forecaster

    def sync_forecaster(self) -> None:
        """Make the `Forecaster` of config["forecast"] unless the one made last
        has the same settings (``reset`` calls it first)."""
        settings = self.config.get("forecast")
        built = getattr(self, "_forecaster", None)
        if built is not None and settings == self._forecaster_settings:
            return
        if built is not None:
            built.detach()
        from envs.forecast import Forecaster

        self._forecaster = None if settings is None else Forecaster(**settings)
        self._forecaster_settings = None if settings is None else dict(settings)

    def step(self, action):
        """highway-env's step, after checking that the action fits the action space.

        Raises:
            ActionError: for None, or an array of another shape than the action
                space's, or one with a value that is not finite.
        """
        check_action(self.action_space, action)
        return super().step(action)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.sync_forecaster()
        if self.forecaster is not None:
            self.forecaster.reseed(seed)
        return super().reset(seed=seed, options=options)

    @property
    def reward_config(self) -> ACCReward:
        return ACCReward.from_config(self.config["acc_reward"])

    # -- scenario -------------------------------------------------------------------------

    def _reset(self) -> None:
        super()._reset()
        self.traffic = TrafficEvents(self)
        self._last_acc = 0.0
        self._jerk = 0.0
        self._step_cache = {}
        self._start = self.traffic.hard_start()
        if self.forecaster is not None:
            self.forecaster.attach(self)

    def _create_vehicles(self) -> None:
        super()._create_vehicles()
        old = self.controlled_vehicles[0]
        ego = ACCEgoVehicle(self.road, old.position, old.heading, old.speed)
        ego.smoothing = float(self.config["action_smoothing"])
        ego.speed_cap = None if self.config["speed_cap"] is None else float(self.config["speed_cap"])
        ego.max_brake = None if self.config["max_brake"] is None else float(self.config["max_brake"])
        self.road.vehicles[self.road.vehicles.index(old)] = ego
        self.controlled_vehicles[0] = ego

    def _simulate(self, action=None) -> None:
        self.traffic.step()
        before = float(getattr(self.vehicle, "action", {}).get("acceleration", 0.0))
        super()._simulate(action)
        acc = float(self.vehicle.action.get("acceleration", 0.0))
        dt = 1.0 / self.config["policy_frequency"]
        self._jerk = (acc - before) / dt
        self._last_acc = acc

    def is_braking(self, v: Any) -> bool:
        """Whether vehicle `v` is in one of the traffic's braking events now."""
        return self.traffic.is_braking(v)

    # -- car-following state, reward, info -------------------------------------------------

    def _once_per_step(self, key: str, compute: Callable[[], Any]) -> Any:
        """`compute()`, worked out once per simulation step (cached on ``self.steps``, cleared at
        reset): observation, reward and info each ask for the same state within a step."""
        cache = getattr(self, "_step_cache", None)  # asked for before the first reset, too
        if cache is None:
            cache = self._step_cache = {}
        hit = cache.get(key)
        if hit is None or hit[0] != self.steps:
            hit = cache[key] = (self.steps, compute())
        return hit[1]

    def acc_state(self) -> dict[str, Any]:
        """Speed, gap, leader speed, acceleration, jerk of the ego now (the neighbour search
        runs once per simulation step)."""
        return self._once_per_step("acc_state", self._compute_acc_state)

    def _compute_acc_state(self) -> dict[str, Any]:
        ego = self.vehicle
        lead, _ = self.road.neighbour_vehicles(ego, ego.lane_index)
        speed = float(ego.speed)
        if lead is None:
            gap, v_lead = FREE_GAP, speed
        else:
            lane = self.road.network.get_lane(ego.lane_index)
            gap = lane.local_coordinates(lead.position)[0] - lane.local_coordinates(ego.position)[0] \
                - (lead.LENGTH + ego.LENGTH) / 2
            v_lead = float(lead.speed)
        return {"speed": speed, "gap": float(gap), "leader_speed": v_lead,
                "has_leader": lead is not None, "acceleration": float(getattr(self, "_last_acc", 0.0)),
                "jerk": float(getattr(self, "_jerk", 0.0))}

    def _reward_terms(self) -> tuple[ACCReward, dict[str, float]]:
        """The reward config and its terms now, once per simulation step: highway-env's step asks
        for them twice (``_reward``, then ``_info``'s ``rewards``); a config edited between steps
        counts from the next."""
        return self._once_per_step("reward_terms", self._compute_reward_terms)

    def _compute_reward_terms(self) -> tuple[ACCReward, dict[str, float]]:
        config, s = self.reward_config, self.acc_state()
        return config, config.terms(s["speed"], s["gap"], s["leader_speed"] if s["has_leader"] else None,
                                    s["jerk"], bool(self.vehicle.crashed))

    def _rewards(self, action) -> dict[str, float]:
        return dict(self._reward_terms()[1])

    def _reward(self, action) -> float:
        config, terms = self._reward_terms()
        return float(config.total(terms))

    def render(self):
        """highway-env's frame, with the ego's forecast drawn on it when there is one."""
        from envs.render import with_forecast

        return with_forecast(super().render(), self, self.forecaster)

    def _is_terminated(self) -> bool:
        return bool(self.vehicle.crashed or (self.config["offroad_terminal"] and not self.vehicle.on_road))

    def _info(self, obs, action=None) -> dict:
        info = super()._info(obs, action)
        s = self.acc_state()
        info.update(speed=s["speed"], gap=s["gap"], has_leader=s["has_leader"],
                    time_headway=time_headway(s["gap"], s["speed"]) if s["has_leader"] else float("inf"),
                    ttc=time_to_collision(s["gap"], s["speed"], s["leader_speed"]) if s["has_leader"] else float("inf"),
                    acceleration=s["acceleration"], jerk=s["jerk"], start=getattr(self, "_start", "normal"))
        if self.forecaster is not None:
            info.update(self.forecaster.last_info)
        return info


def check_action(space: spaces.Space, action: Any) -> None:
    """Refuse an action `space` does not hold; for a Box, only its shape and
    finiteness are checked (values beyond its bounds are clipped, as highway-env does).

    Raises:
        ActionError: naming what was given and what the space wants.
    """
    if not isinstance(space, spaces.Box):
        if not space.contains(action):
            raise ActionError(f"the action must be an element of {space}, got {action!r}")
        return
    wanted = f"an array of shape {space.shape} (values in [{space.low.min():g}, {space.high.max():g}])"
    try:
        array = None if action is None else np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None:
        raise ActionError(f"the action must be {wanted}, got {action!r}")
    if array.shape != space.shape or not np.all(np.isfinite(array)):
        raise ActionError(f"the action must be {wanted} with finite values, got shape {array.shape}: "
                          f"{np.array2string(array.reshape(-1)[:8], precision=3)}")


def headroom_config(brake_headroom: float) -> dict:
    """The env config of an action map that goes `brake_headroom` [m/s^2] below the
    car's hardest braking (the default range's low end, -6), which stays the limit
    (env config ``max_brake``); {} for none."""
    if not brake_headroom:
        return {}
    lo, hi = CrossfusorHighwayEnv.default_config()["action"]["acceleration_range"]
    return {"action": {"acceleration_range": [lo - brake_headroom, hi]}, "max_brake": -lo}
