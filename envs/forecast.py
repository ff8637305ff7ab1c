"""`ForecastObservation`: adds a predictor's 5 s forecast of the ego's
car-following state to any highway-env observation.

    >>> import gymnasium as gym, envs
    >>> env = envs.ForecastObservation(gym.make("highway-fast-v0"), predictor="cv")
    >>> obs, info = env.reset(seed=0)
    >>> obs["forecast"].shape        # 4 quantities at 0.5, 1.0, ... 5.0 s, flattened
    (40,)
    >>> env.forecaster.unflatten(obs["forecast"]).shape
    (4, 10)

The forecast rows, each at the configured horizons (default every 0.5 s to 5 s),
flattened quantity-major (the 10 displacements first, then the 10 speeds, ...):

====  ==============================================================  ======  ==============
row   quantity                                                        unit    bounds (clip)
====  ==============================================================  ======  ==============
0     ego's predicted displacement from its current position          m       [-10, 250]
1     ego's predicted speed (finite difference of the mean forecast)  m/s     [0, 60]
2     predicted bumper-to-bumper gap to the current leader            m       [-50, 300]
3     spread: std of the ego's displacement across samples            m       [0, 100]
====  ==============================================================  ======  ==============

The leader's future in row 2 is its own forecast when ``forecast_leader=True``
(the leader as study vehicle, the ego as its follower), else constant speed.

No leader (follower): a virtual vehicle `virtual_gap` m ahead (behind), bumper
to bumper, driving at the ego's speed throughout the history. Right after
reset (less than 3 s recorded), the missing frames are filled by constant-speed
back-extrapolation of each vehicle's first recorded state; ``info["history_filled"]``
says which share of the window was recorded.

Threads: ``threads`` (default 1) is torch's CPU thread count while the
predictor runs (and loads); it is set for each call and put back after it
(`torch_threads`), so the caller's own ``torch.set_num_threads`` stays as it
was. These networks are small and run one window at a time, so one thread is
the fastest on CPU; more threads only contend, much more so on a busy machine.
``threads=None`` runs under torch's global setting instead (choose it with
``torch.set_num_threads``). In the env config: ``{"forecast": {"threads": 1}}``.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from crossfusor.data.platoon import FRAME_DT
from crossfusor.data.windows import History
from crossfusor.diffusion.online import TrackBand
from crossfusor.errors import ConfigError
from crossfusor.predictor import Predictor
from crossfusor.registry import available, make_predictor
from envs.errors import EnvConfigError
from envs.history import RoadRecorder
from envs.settings import DEFAULT_HORIZONS, DEFAULT_VIRTUAL_GAP, ForecastSettings

FORECAST_LOW = np.array([-10.0, 0.0, -50.0, 0.0], dtype=np.float32)
FORECAST_HIGH = np.array([250.0, 60.0, 300.0, 100.0], dtype=np.float32)
__all__ = ["DEFAULT_HORIZONS", "DEFAULT_VIRTUAL_GAP", "FORECAST_HIGH", "FORECAST_LOW", "ForecastObservation",
           "ForecastSettings", "Forecaster", "resolve_predictor", "torch_threads"]


@contextmanager
def torch_threads(threads: int | None) -> Iterator[None]:
    """Run the block with torch's intra-op CPU thread count at `threads`, then
    put back what it was (None: leave torch's own setting alone)."""
    before = torch.get_num_threads()
    if threads is None or threads == before:
        yield
        return
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def resolve_predictor(predictor: str | Path | Predictor, device: str = "cpu") -> Predictor:
    """A Predictor, a registry name ("crossfusor", "cv", "idm", ...) or a checkpoint path.

    Raises:
        EnvConfigError: for a name that is neither known nor a file.
    """
    if isinstance(predictor, Predictor):
        return predictor
    name = str(predictor)
    if name.endswith(".pt") or Path(name).is_file():
        from crossfusor.registry import load_any

        return load_any(name, device)
    if name not in available():
        raise EnvConfigError(f"predictor {name!r} is neither a known name ({', '.join(available())}) "
                             "nor a checkpoint file", field="predictor")
    return make_predictor(name, None, device)


class Forecaster:
    """The forecasting core shared by `ForecastObservation` (any highway-env env)
    and ``CrossfusorHighway-v0`` (built in): records the road at 10 Hz, builds
    the ego's platoon window, runs the predictor, and returns the forecast rows.

    Args: see `ForecastObservation`; ``predictor="defer"`` leaves the forecast
    to `BatchedForecastVecEnv`, which reads the window from ``info``.
    """

    def __init__(self, predictor: str | Path | Predictor = "crossfusor",
                 horizons_s: tuple[float, ...] = DEFAULT_HORIZONS, num_samples: int = 8,
                 sampler_steps: int | None = 1, forecast_leader: bool = False,
                 virtual_gap: float = DEFAULT_VIRTUAL_GAP, device: str = "cpu", seed: int | None = None,
                 refresh_every: int = 3, threads: int | None = 1, runtime: str = "torch",
                 online_window: int | None = None, online_min: int = 100) -> None:
        self.settings = ForecastSettings(predictor, horizons_s, num_samples, sampler_steps, forecast_leader,
                                         virtual_gap, device, seed, refresh_every, threads, runtime,
                                         online_window, online_min)
        self.refresh_every = refresh_every
        self.threads = threads
        self._cache: dict[str, Any] | None = None
        idx = self.settings.horizon_index
        self.horizon_index = idx  # frame indices into the 50-frame forecast
        self.horizons_s = np.round((idx + 1) * FRAME_DT, 1)  # [s] the same horizons
        self.deferred = self.settings.deferred
        with torch_threads(threads):
            self.predictor = None if self.deferred else resolve_predictor(predictor, device)
        if sampler_steps is not None and hasattr(self.predictor, "set_sampler"):
            try:
                self.predictor.set_sampler("ddim", sampler_steps)
            except ConfigError as exc:
                raise EnvConfigError(str(exc), field="sampler_steps") from None
        if self.predictor is not None and num_samples < self.predictor.least_samples:
            raise EnvConfigError(f"num_samples {num_samples}: {getattr(self.predictor, 'name', predictor)} shares "
                                 f"its samples among its {self.predictor.least_samples} members; give "
                                 f"{self.predictor.least_samples} or more")
        fitted_at = getattr(self.predictor, "fitted_samples", None) if self.predictor is not None else None
        if fitted_at is not None and num_samples < fitted_at:
            gym.logger.warn("%s", f"num_samples {num_samples}: {getattr(self.predictor, 'name', predictor)}'s 90% "
                            f"band was fitted at {fitted_at} samples; fewer make a narrower band than calibrated")
        if runtime != "torch":
            if not hasattr(self.predictor, "set_runtime"):
                raise EnvConfigError(f"runtime {runtime!r}: {getattr(self.predictor, 'name', predictor)} "
                                     "runs in torch only")
            self.predictor.set_runtime(runtime, threads or 1)
        if online_window is not None and not self.predictor.stochastic:
            raise EnvConfigError(f"online_window: {getattr(self.predictor, 'name', predictor)} gives one forecast, "
                                 "no band to recalibrate")
        # the band recalibrated on the ego's own outcomes (kept across episodes), and its record
        self.online = None if online_window is None else TrackBand(online_window, online_min)
        self._track_segment, self._track_lane = None, None
        self.num_samples = num_samples
        self.forecast_leader = forecast_leader
        self.virtual_gap = float(virtual_gap)
        # None until seeded: by `seed`, by reset(seed=...), or else at the first attach() from the env's np_random
        self._rng = None if seed is None else np.random.default_rng(seed)
        self._recorder: RoadRecorder | None = None
        self.base: Any = None
        self.last_info: dict[str, Any] = {}
        # what the last forecast_now forecast from: (history, facts), or None (no platoon yet)
        self.last_platoon: tuple[History, dict[str, Any]] | None = None
        h = len(idx)
        # Flat [4 * H], quantity-major (all displacements, then speeds, ...): SB3
        # wants 1-D vectors; `unflatten` gives back [4, H].
        self.space = spaces.Box(np.repeat(FORECAST_LOW, h), np.repeat(FORECAST_HIGH, h),
                                dtype=np.float32)

    def predict(self, hist: History, seed: int) -> np.ndarray:
        """The predictor's samples [N, S, 50] (m) for `hist`, under this forecaster's `threads`."""
        with torch_threads(self.threads):
            return self.predictor.predict(hist, num_samples=self.num_samples, seed=seed)

    def unflatten(self, forecast: np.ndarray) -> np.ndarray:
        """[..., 4 * H] -> [..., 4, H]."""
        return forecast.reshape(*forecast.shape[:-1], 4, len(self.horizon_index))

    def reseed(self, seed: int | None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def attach(self, base_env: Any) -> None:
        """Start recording the (new) road of `base_env` (call after each reset).

        A forecaster not seeded yet (no `seed`, no ``reset(seed=...)``) takes its
        generator from the env's ``np_random`` here (numpy's ``Generator.spawn``,
        which leaves the env's own stream as it was)."""
        self.detach()
        if self._rng is None:
            self._rng = base_env.np_random.spawn(1)[0]
        self.base = base_env
        self._recorder = RoadRecorder(base_env.road)
        self._cache = None
        self._track_segment, self._track_lane = None, None
        if self.online is not None:
            self.online.new_track()

    def detach(self) -> None:
        """Stop recording the road it records (a new one is attached at the next reset)."""
        if self._recorder is not None:
            self._recorder.detach()
            self._recorder = None

    def _window(self, study: Any, leader: Any, follower: Any, lane: Any
                ) -> tuple[History, np.ndarray, float]:
        """One platoon window on `lane`; a missing leader/follower is a virtual
        vehicle `virtual_gap` m away at the study's speed.

        Returns: (History, the study's absolute s [30] (m), filled share).
        """
        rec = self._recorder
        s_s, v_s, filled = rec.window(study, lane)
        series, fills = [], [filled]
        for other, sign in ((leader, 1.0), (follower, -1.0)):
            if other is not None:
                s_o, v_o, f_o = rec.window(other, lane)
                fills.append(f_o)
            else:
                s_o, v_o = s_s + sign * (self.virtual_gap + study.LENGTH), v_s.copy()
            series.append((s_o, v_o, other.LENGTH if other is not None else study.LENGTH))
        (s_l, v_l, len_l), (s_f, v_f, _) = series
        x = np.stack([s_l, s_s, s_f]) - s_s[-1]
        gap = np.stack([s_l - len_l - s_s, s_s - study.LENGTH - s_f])
        hist = History(x[None].astype(np.float32), np.stack([v_l, v_s, v_f])[None].astype(np.float32),
                       gap[None].astype(np.float32))
        return hist, s_s, min(fills)

    def platoon_history(self) -> tuple[History, dict[str, Any]] | None:
        """The ego's current platoon window, or None when the ego is off the road.

        Returns:
            (History of one window, facts: leader/follower present, filled share,
            the leader's current speed and gap).
        """
        base = self.base
        ego, road = base.vehicle, base.road
        if ego is None or ego.lane_index is None:
            return None
        lane = road.network.get_lane(ego.lane_index)
        lead, foll = road.neighbour_vehicles(ego, ego.lane_index)
        hist, s_e, filled = self._window(ego, lead, foll, lane)
        facts = {"has_leader": lead is not None, "has_follower": foll is not None,
                 "s_now": float(s_e[-1]), "time": self._recorder.time,
                 "key": (ego.lane_index, id(lead) if lead is not None else None),
                 "history_filled": filled, "leader_speed": float(hist.v[0, 0, -1]),
                 "gap": float(hist.gap[0, 0, -1]), "leader": lead, "follower": foll}
        return hist, facts

    def forecast_now(self) -> np.ndarray:
        """[4 * H] the forecast rows, flattened (see module docstring), clipped to the space."""
        h = len(self.horizon_index)
        got = self.platoon_history() if self._recorder is not None else None
        self.last_platoon = got
        if got is None:
            self.last_info = {"forecast_valid": False}
            return np.repeat(FORECAST_LOW, h)
        hist, facts = got
        seed = int(self._rng.integers(2**31 - 1))
        if self.deferred:  # the batched VecEnv wrapper forecasts all sub-envs at once
            self.last_info = {"forecast_valid": True, "history_filled": facts["history_filled"],
                              "has_leader": facts["has_leader"], "has_follower": facts["has_follower"],
                              "platoon_window": (hist.x[0], hist.v[0], hist.gap[0]),
                              "forecast_facts": {k: facts[k] for k in ("leader_speed", "gap", "has_leader",
                                                                       "s_now", "time", "key")},
                              "forecast_seed": seed}
            return np.repeat(FORECAST_LOW, h)
        lead_now = facts["s_now"] + facts["gap"]  # the leader's rear bumper on the ego's lane [m]
        if self.online is not None:
            s_track = self._track_position(facts)
            self.online.observe(facts["time"], s_track)
        samples, lead_disp = self._stale(facts, lead_now)
        if samples is None:
            samples = self.predict(hist, seed)[0]
            if self.online is not None:
                samples = self.online.shown(facts["time"], s_track, samples)
            lead_disp = (self._leader_forecast(facts, seed)
                         if self.forecast_leader and facts["has_leader"] else None)
            self._cache = {"samples": samples, "s": facts["s_now"], "time": facts["time"],
                           "key": facts["key"], "lead": lead_disp, "lead_s": lead_now}
        out = self.rows(samples, facts, lead_disp)
        self.last_info = {"forecast_valid": True, "history_filled": facts["history_filled"],
                           "has_leader": facts["has_leader"], "has_follower": facts["has_follower"],
                           "forecast_samples": samples}
        return out

    def _track_position(self, facts: dict[str, Any]) -> float:
        """The ego's position [m] for the online band's track: along the lane it was on when it
        entered its road segment (parallel lanes share it), a new track at a new segment."""
        segment = facts["key"][0][:2]
        if segment != self._track_segment:
            self.online.new_track()
            self._track_segment = segment
            self._track_lane = self.base.road.network.get_lane(facts["key"][0])
        return float(self._track_lane.local_coordinates(self.base.vehicle.position)[0])

    def _stale(self, facts: dict[str, Any], lead_now: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The last forecast (the ego's samples, and the leader's mean displacement
        when it was forecast) re-based on the current positions, while it is
        younger than `refresh_every` steps and the lane and leader are unchanged;
        else (None, None)."""
        c = self._cache
        samples = stale_samples(c, facts, self.refresh_every)
        if samples is None:
            return None, None
        j = int(round((facts["time"] - c["time"]) / FRAME_DT))
        lead = None if c["lead"] is None else _rebase(c["lead"][None], j, lead_now - c["lead_s"])[0]
        return samples, lead

    def rows(self, samples: np.ndarray, facts: dict[str, Any],
             lead_disp: np.ndarray | None = None) -> np.ndarray:
        """samples [S, 50] (m) -> the 4 forecast rows at the horizons, flattened [4 * H].
        `lead_disp` [50]: the leader's displacement for row 2 (None: constant speed)."""
        mean = samples.mean(axis=0)
        speed = np.diff(np.concatenate([[0.0], mean])) / FRAME_DT
        if lead_disp is None:
            lead_disp = facts["leader_speed"] * np.arange(1, 51) * FRAME_DT
        gap = facts["gap"] + lead_disp - mean
        spread = samples.std(axis=0)
        i = self.horizon_index
        out = np.stack([mean[i], speed[i], gap[i], spread[i]]).astype(np.float32)
        return np.clip(out, FORECAST_LOW[:, None], FORECAST_HIGH[:, None]).reshape(-1)

    def _leader_forecast(self, facts: dict[str, Any], seed: int) -> np.ndarray:
        """[50] the leader's mean displacement: the leader as study, the ego as its follower."""
        return self.leader_samples(facts["leader"], seed + 1).mean(0)

    def leader_samples(self, lead: Any, seed: int) -> np.ndarray:
        """[S, 50] (m) samples of vehicle `lead`'s displacement from now, on the ego's lane, with
        `lead` as the study vehicle and the ego as its follower (attached env only)."""
        base = self.base
        lane = base.road.network.get_lane(base.vehicle.lane_index)
        front, _ = base.road.neighbour_vehicles(lead, lead.lane_index)
        hist, _, _ = self._window(lead, front, base.vehicle, lane)
        return self.predict(hist, seed)[0]


def stale_samples(cache: dict[str, Any] | None, facts: dict[str, Any], refresh_every: int) -> np.ndarray | None:
    """The ego's samples [S, 50] of the forecast in `cache` (its "samples", "s", "time" and
    "key"), re-based on the current positions of `facts`, while it is younger than
    `refresh_every` steps and the lane and leader are unchanged; else None."""
    if refresh_every == 1 or cache is None or cache["key"] != facts["key"]:
        return None
    j = int(round((facts["time"] - cache["time"]) / FRAME_DT))
    if j <= 0 or j >= refresh_every:
        return None
    return _rebase(cache["samples"], j, facts["s_now"] - cache["s"])


def _rebase(old: np.ndarray, j: int, moved: float) -> np.ndarray:
    """[S, 50] displacements forecast `j` frames ago -> from now, the vehicle having
    moved `moved` m since; frames beyond the old 5 s extend it at its final speed."""
    v_end = (old[:, -1] - old[:, -2]) / FRAME_DT
    ext = old[:, -1:] + v_end[:, None] * FRAME_DT * np.arange(1, j + 1)
    return np.concatenate([old, ext], axis=1)[:, j:j + 50] - moved


class ForecastObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Dict observation ``{"base": <env's observation>, "forecast": Box(4 * H)}``.

    Args:
        env: any highway-env environment (straight or curved lanes).
        predictor: a `Predictor`, a registry name or a checkpoint path
            (default: the shipped Crossfusor checkpoint).
        horizons_s: forecast horizons [s], multiples of 0.1 s up to 5 s.
        num_samples: samples per forecast for sampling predictors.
        sampler_steps: DDIM steps for diffusion predictors (None keeps theirs); the
            default, 1, costs one U-Net pass per forecast.
        forecast_leader: forecast the leader too, for row 2 (a second predictor
            call, made and re-based with the ego's).
        virtual_gap: distance of virtual leader / follower [m].
        device: where the predictor runs ("cpu", "cuda", "auto").
        seed: seeds the forecast samples; ``reset(seed=s)`` reseeds from s. None
            (default): until a reset with a seed, the generator is a child of the
            env's ``np_random`` (taken at the first reset), so unseeded runs draw
            other noise, as they meet other traffic.
        refresh_every: run the predictor every this many steps; in between, the
            last forecast is re-based on the ego's current position (stale by
            up to refresh_every - 1 steps); a lane or leader change refreshes.
            The default, 3, gives forecasts up to 0.2 s old at a third of the cost
            (benchmarks/RESULTS.md, "The environment", times both).
        threads: torch's CPU threads while the predictor runs (module
            docstring); None leaves torch's own setting alone.
        runtime: "torch", or "onnx": Crossfusor's network on ONNX Runtime
            (`crossfusor.diffusion.runtime`; CPU; the same samples to float
            rounding, in a fraction of the time: benchmarks/RESULTS.md, "The
            environment"; needs ``.[onnx]``).
        online_window: None (default), or recalibrate the band on the ego's own outcomes: each
            new forecast's samples are stretched about their mean (the point forecast stays)
            by the conformal factor of the latest `online_window` outcomes per future frame
            (`crossfusor.diffusion.online.TrackBand`, kept across episodes; row 3 and
            ``info["forecast_samples"]`` carry the stretched samples).
            ``forecaster.online.report(frames)`` gives how often the truth fell in the band
            as shown and in the offline one. The truth is the ego's position along the lane
            it entered its road segment on, at any step length; a new segment or episode
            starts a new track, the outcomes still to come then uncounted. A forecast re-based
            between refreshes keeps its stretch. Needs a sampling predictor.
        online_min: outcomes of a future frame before its band moves off the offline one.
    """

    def __init__(self, env: gym.Env, predictor: str | Path | Predictor = "crossfusor",
                 horizons_s: tuple[float, ...] = DEFAULT_HORIZONS, num_samples: int = 8,
                 sampler_steps: int | None = 1, forecast_leader: bool = False,
                 virtual_gap: float = DEFAULT_VIRTUAL_GAP, device: str = "cpu", seed: int | None = None,
                 refresh_every: int = 3, threads: int | None = 1, runtime: str = "torch",
                 online_window: int | None = None, online_min: int = 100) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, predictor=str(predictor) if not isinstance(predictor, Predictor) else predictor.name,
            horizons_s=horizons_s, num_samples=num_samples, sampler_steps=sampler_steps,
            forecast_leader=forecast_leader, virtual_gap=virtual_gap, device=device, seed=seed,
            refresh_every=refresh_every, threads=threads, runtime=runtime, online_window=online_window,
            online_min=online_min)
        gym.ObservationWrapper.__init__(self, env)
        self.forecaster = Forecaster(predictor, horizons_s, num_samples, sampler_steps, forecast_leader,
                                     virtual_gap, device, seed, refresh_every, threads, runtime,
                                     online_window, online_min)
        self.observation_space = spaces.Dict({"base": env.observation_space,
                                              "forecast": self.forecaster.space})

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.forecaster.reseed(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self.forecaster.attach(self.env.unwrapped)
        obs = self.observation(obs)
        info.update(self.forecaster.last_info)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs = self.observation(obs)
        info.update(self.forecaster.last_info)
        return obs, reward, terminated, truncated, info

    def observation(self, observation):
        return {"base": observation, "forecast": self.forecaster.forecast_now()}

    def render(self):
        """The env's frame with the ego's forecast drawn on it."""
        from envs.render import with_forecast

        return with_forecast(self.env.render(), self.env.unwrapped, self.forecaster)
