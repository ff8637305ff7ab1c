"""A model-predictive ACC controller for ``CrossfusorHighway-v0``, solved with OSQP.

    python -m agents.evaluate --agent mpc:constant-speed --episodes 5 --seed 100 --duration 20

Decision variables: the ego's commanded accelerations u [N] (m/s^2) over N
steps of dt s (default 50 x 0.1 s = 5 s), and one slack [N] (m) per step on
the gap constraint. The prediction is the ego's own kinematics, exactly as
`envs.highway.ACCEgoVehicle` and highway-env's ``Vehicle.step`` integrate
them at 10 Hz (speed cap, brake clamp at standstill aside):

    a[k] = s * a[k-1] + (1 - s) * u[k]     (actuator lag, s = action_smoothing)
    p[k+1] = p[k] + v[k] * dt              (position first, with the old speed)
    v[k+1] = v[k] + a[k] * dt

so every predicted speed and position is affine in u (condensed form).

Cost (OSQP's 1/2 z'Pz + q'z, z = [u, slack]):
    w_speed * sum (v[k] - v_ref[k])^2, v_ref the set speed (following: the
        lower of it and the leader's predicted speed);
    following only: w_gap * sum (gap[k] - (s0 + T_h * v[k]))^2;
    w_acc * sum u^2 + w_jerk * sum (u[k] - u[k-1])^2 (u[-1] the last command);
    w_slack_lin * sum slack + w_slack_quad * sum slack^2.
Constraints: -max_brake <= u <= a_max; slack >= 0;
    gap[k] >= s_min + T_min * v[k] - slack[k] against the leader future's
    bound (no leader: no gap constraint). With a slack the QP is always feasible.

"Following" is on while a leader is within ``follow_time_gap`` s of the ego
(gap <= s0 + follow_time_gap * v): a leader far ahead does not pull the ego
towards it. Two OSQP problems (free road and following) are set up once per
controller; each step updates only q and the bounds, warm started.

Leader futures (`make_future`), each giving the leader's rear bumper over the
horizon relative to the ego's front bumper now (`LeaderPlan`):
    constant-speed (the simulator's speed of the leader now), cv (the constant
    velocity forecaster on the leader's recorded history, as the benchmark's),
    crossfusor (point forecast), scenario / scenario-<share>
    (Crossfusor's samples; chance constraint), oracle (the simulator's own
    future, from a copy of the env run ahead; see `OracleFuture`).
"""

from __future__ import annotations

import copy
import time
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from crossfusor.errors import ConfigError
from envs.drivers import idm_action
from envs.highway import ACCEgoVehicle, action_for

FUTURES = ("constant-speed", "cv", "crossfusor", "scenario", "scenario-<share>", "oracle")
_OK = ("solved", "solved inaccurate", "maximum iterations reached")


@dataclass(frozen=True)
class MPCSettings:
    """The controller's horizon, car, targets and weights (units in brackets).

    a_max and w_jerk were chosen on development episodes 100-139 (20 s each,
    constant-speed future; benchmarks/RESULTS.md, "A model-predictive ACC"):
    the lowest RMS jerk with no collision and a pooled p5 headway of at least
    1.2 s, among a_max 1.5 / 2 / 3 and w_jerk 4 / 20 / 100 with w_acc 0.5 / 2.
    """

    horizon: int = 50  # N steps
    dt: float = 0.1  # [s] step
    smoothing: float = 0.0  # the car's actuator lag s in [0, 1)
    v_set: float = 25.0  # [m/s] set speed
    a_max: float = 1.5  # [m/s^2] (the lower of this and the env's acceleration range)
    max_brake: float = 6.0  # [m/s^2] the car's hardest braking (> 0)
    standstill_gap: float = 4.0  # s0 [m] of the desired gap s0 + T_h * v
    time_gap: float = 1.5  # T_h [s], inside the reward's headway band (1.0 .. 2.5 s)
    min_gap: float = 2.0  # s_min [m] of the constraint gap >= s_min + T_min * v
    min_time_gap: float = 1.0  # T_min [s]
    follow_time_gap: float = 3.0  # [s] following mode while gap <= s0 + this * v
    w_speed: float = 1.0  # per (m/s)^2 per step
    w_gap: float = 0.2  # per m^2 per step
    w_acc: float = 0.5  # per (m/s^2)^2 per step
    w_jerk: float = 20.0  # per (m/s^2)^2 of command change per step
    w_slack_lin: float = 1e3  # per m
    w_slack_quad: float = 1e3  # per m^2

    def __post_init__(self) -> None:
        if self.horizon < 2 or not self.dt > 0:
            raise ConfigError(f"the MPC needs horizon >= 2 and dt > 0, got {self.horizon}, {self.dt}")
        if not 0 <= self.smoothing < 1:
            raise ConfigError(f"smoothing must be in [0, 1), got {self.smoothing}")
        if not (self.max_brake > 0 and self.a_max > 0):
            raise ConfigError(f"max_brake and a_max must be > 0, got {self.max_brake}, {self.a_max}")

    @classmethod
    def for_env(cls, env: Any, **overrides: Any) -> MPCSettings:
        """The settings of the car `env` drives (actuator lag, set speed, brake limit)."""
        config = env.unwrapped.config
        lo, hi = config["action"]["acceleration_range"]
        brake = -lo if config["max_brake"] is None else config["max_brake"]
        car = {"smoothing": float(config["action_smoothing"]), "max_brake": float(brake),
               "a_max": float(min(hi, cls.a_max)),
               "v_set": float(config["speed_cap"] or env.unwrapped.reward_config.desired_speed)}
        return cls(**(car | overrides))


@dataclass
class LeaderPlan:
    """A leader future over the horizon [N] at dt, 2 dt, ... N dt (m): its rear
    bumper ahead of the ego's front bumper now, `mean` for the gap cost and the
    leader's speed, `bound` for the gap constraint (the most pessimistic one
    the future keeps)."""

    gap: float  # [m] bumper to bumper now
    mean: np.ndarray  # [N] m
    bound: np.ndarray  # [N] m


@dataclass
class Prediction:
    """The ego's affine prediction: v = v_free + Mv u, p = p_free + Mp u [N] (m/s, m),
    at steps 1..N; Mv, Mp [N, N]."""

    Mv: np.ndarray
    Mp: np.ndarray
    lag: np.ndarray  # [N] a[k] = lag[k] * a_prev + (La u)[k]
    La: np.ndarray  # [N, N]


def prediction(settings: MPCSettings) -> Prediction:
    """The condensed prediction matrices of `settings` (see the module docstring)."""
    n, dt, s = settings.horizon, settings.dt, settings.smoothing
    k = np.arange(n)
    La = np.tril((1 - s) * s ** (k[:, None] - k[None, :]).clip(min=0))
    lag = s ** (k + 1)
    C = np.tril(np.ones((n, n)))
    Mv = dt * C @ La  # v[k+1] - v0, from u
    Cs = np.tril(np.ones((n, n)), -1)  # p[k+1] = dt * (k+1) v0 + dt * sum_{i=1..k} (v[i] - v0)
    return Prediction(Mv, dt * Cs @ Mv, lag, La)


def free_response(settings: MPCSettings, pred: Prediction, v0: float, a_prev: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The ego's speed and position [N] (m/s, m) at steps 1..N for u = 0."""
    n, dt = settings.horizon, settings.dt
    v_free = v0 + dt * np.cumsum(pred.lag * a_prev)
    cs = np.concatenate([[0.0], np.cumsum(v_free - v0)[:-1]])
    return v_free, dt * np.arange(1, n + 1) * v0 + dt * cs


@dataclass
class MPCResult:
    """One solve: the commands u [N] (m/s^2), slack [N] (m), predicted speed and
    gap [N] (m/s, m; gap NaN without a leader), OSQP's status, time [s]."""

    u: np.ndarray
    slack: np.ndarray
    speed: np.ndarray
    gap: np.ndarray
    status: str
    solve_s: float


class ACCMPC:
    """The QP of the module docstring, set up once; `solve` per step."""

    def __init__(self, settings: MPCSettings) -> None:
        self.settings = st = settings
        self.pred = pred = prediction(st)
        n = st.horizon
        self.G_des = pred.Mp + st.time_gap * pred.Mv  # gap cost: e = c - G_des u
        G_min = pred.Mp + st.min_time_gap * pred.Mv
        D = np.eye(n) - np.eye(n, k=-1)
        base = 2 * (st.w_speed * pred.Mv.T @ pred.Mv + st.w_acc * np.eye(n) + st.w_jerk * D.T @ D)
        A = sp.bmat([[sp.eye(n), None], [None, sp.eye(n)], [sp.csc_matrix(G_min), -sp.eye(n)]], format="csc")
        self._solvers = {}
        for mode, Pu in (("free", base), ("follow", base + 2 * st.w_gap * self.G_des.T @ self.G_des)):
            P = sp.block_diag([sp.csc_matrix(Pu), 2 * st.w_slack_quad * sp.eye(n)], format="csc")
            solver = osqp.OSQP()
            solver.setup(sp.triu(P, format="csc"), np.zeros(2 * n), A, *self._bounds(np.inf),
                         verbose=False, warm_starting=True, eps_abs=1e-4, eps_rel=1e-4, max_iter=4000,
                         polishing=False)
            self._solvers[mode] = solver
        self.D = D

    def _bounds(self, gap_upper: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        n, st = self.settings.horizon, self.settings
        lo = np.concatenate([np.full(n, -st.max_brake), np.zeros(n), np.full(n, -np.inf)])
        hi = np.concatenate([np.full(n, st.a_max), np.full(n, np.inf), np.broadcast_to(gap_upper, (n,))])
        return lo, hi

    def following(self, v0: float, leader: LeaderPlan | None) -> bool:
        """Whether the gap cost is on: a leader within ``follow_time_gap`` s."""
        st = self.settings
        return leader is not None and leader.gap <= st.standstill_gap + st.follow_time_gap * v0

    def solve(self, v0: float, a_prev: float, u_prev: float, leader: LeaderPlan | None) -> MPCResult:
        """The plan from speed `v0` [m/s], applied acceleration `a_prev` and last
        command `u_prev` [m/s^2], against `leader` (None: free road)."""
        st, pred, n = self.settings, self.pred, self.settings.horizon
        v_free, p_free = free_response(st, pred, v0, a_prev)
        follow = self.following(v0, leader)
        v_ref = np.full(n, st.v_set)
        if follow:
            lead_speed = np.diff(np.concatenate([[0.0], leader.mean])) / st.dt
            v_ref = np.minimum(v_ref, np.maximum(lead_speed, 0.0))
        qu = 2 * st.w_speed * pred.Mv.T @ (v_free - v_ref)
        qu[0] -= 2 * st.w_jerk * u_prev  # (u[0] - u_prev)^2
        if follow:
            c = leader.mean - p_free - st.standstill_gap - st.time_gap * v_free
            qu -= 2 * st.w_gap * self.G_des.T @ c
        q = np.concatenate([qu, np.full(n, st.w_slack_lin)])
        upper = np.inf if leader is None else leader.bound - st.min_gap - p_free - st.min_time_gap * v_free
        solver = self._solvers["follow" if follow else "free"]
        t0 = time.perf_counter()
        solver.update(q=q, l=self._bounds(upper)[0], u=self._bounds(upper)[1])
        res = solver.solve(raise_error=False)
        solve_s = time.perf_counter() - t0
        x = res.x
        if res.info.status not in _OK or x is None or not np.all(np.isfinite(x)):
            x = np.concatenate([np.full(n, -st.max_brake), np.zeros(n)])
        u = np.clip(x[:n], -st.max_brake, st.a_max)
        speed = v_free + pred.Mv @ u
        gap = np.full(n, np.nan) if leader is None else leader.mean - (p_free + pred.Mp @ u)
        return MPCResult(u, np.maximum(x[n:], 0.0), speed, gap, str(res.info.status), solve_s)


# -- leader futures ----------------------------------------------------------------------------


def _leader(base: Any) -> Any:
    """The ego's current leader on its lane (None: free road)."""
    ego = base.vehicle
    lead, _ = base.road.neighbour_vehicles(ego, ego.lane_index)
    return lead


class ConstantSpeedFuture:
    """The leader keeps its current speed."""

    name = "constant-speed"

    def __init__(self, horizon: int = 50, dt: float = 0.1) -> None:
        self.t = dt * np.arange(1, horizon + 1)  # [N] s

    def __call__(self, base: Any) -> LeaderPlan | None:
        s = base.acc_state()
        if not s["has_leader"]:
            return None
        rear = s["gap"] + s["leader_speed"] * self.t
        return LeaderPlan(s["gap"], rear, rear)


class ForecastFuture:
    """Crossfusor's forecast of the leader (the leader as study vehicle, the ego
    as its follower, `Forecaster._window`): its samples [S, 50] (m) give the
    point forecast (their mean) for the cost and, by `share`, the constraint's
    bound per step: None constrains against the mean (``crossfusor``), a share
    in (0, 1] against the (1 - share) quantile of the samples' positions
    (``scenario`` is share 1: every sample, the per-step minimum). The S
    constraints of a step share their left-hand side (the ego's prediction does
    not depend on the sample), so the tightest one, the per-step quantile, gives
    the same feasible set as S rows.

    The forecaster records the road from the first call of each episode (the
    reset's state; older history is back-extrapolated, as the env's own does).
    """

    def __init__(self, share: float | None = None, num_samples: int = 8, predictor: str = "crossfusor",
                 seed: int = 0, forecaster: Any = None, runtime: str = "torch") -> None:
        if share is not None and not 0 < share <= 1:
            raise ConfigError(f"a scenario share must be in (0, 1], got {share:g}")
        from envs.forecast import Forecaster

        self.share = share
        self.name = (predictor if share is None else "scenario" if share == 1 else f"scenario-{share:g}")
        self.forecaster = forecaster or Forecaster(predictor, num_samples=num_samples, seed=seed,
                                                   refresh_every=1, runtime=runtime)
        self._road = None
        self._rng = np.random.default_rng(seed)
        self.last_samples: np.ndarray | None = None  # [S, 50] m, the leader's displacements

    def samples(self, base: Any, lead: Any) -> np.ndarray:
        """[S, 50] the leader's forecast displacements from its position now (m)."""
        if self._road is not base.road:
            self.forecaster.attach(base)
            self._road = base.road
        return self.forecaster.leader_samples(lead, int(self._rng.integers(2**31 - 1)))

    def __call__(self, base: Any) -> LeaderPlan | None:
        s, lead = base.acc_state(), _leader(base)
        if not s["has_leader"] or lead is None:
            return None
        self.last_samples = disp = self.samples(base, lead)
        rear = s["gap"] + disp  # [S, 50]
        mean = rear.mean(axis=0)
        bound = mean if self.share is None else np.quantile(rear, 1 - self.share, axis=0)
        return LeaderPlan(s["gap"], mean, bound)


class OracleFuture:
    """The leader's actual future: a deep copy of the env (its traffic events
    and random generator with it) simulated ``horizon + replan_every - 1``
    steps ahead with its ego under the IDM driver, recording every vehicle's
    position; the next `replan_every` decisions read the current leader's
    future from that record (a leader that cut in since is in it too). Exact
    while the traffic does not react to the ego (IDM reacts to the vehicle
    ahead; lane changes weigh their new follower, which may be the ego) and
    nothing appears that was not on the copied road. Costly: one simulation
    step per step of look-ahead (3 ms on a 21-vehicle road), so
    ``(horizon + replan_every - 1) / replan_every`` of them per decision
    (about 3 at the default 25); `last_s` records each call's time."""

    name = "oracle"

    def __init__(self, horizon: int = 50, replan_every: int = 25) -> None:
        if replan_every < 1:
            raise ConfigError(f"the oracle's replan_every must be at least 1, got {replan_every}")
        self.horizon, self.replan_every = horizon, replan_every
        self.last_s = 0.0  # [s] the last call's cost
        self._record: dict[int, np.ndarray] = {}  # id(vehicle) -> [horizon + replan_every] x (m)
        self._road, self._offset = None, 0

    def simulate(self, base: Any) -> dict[int, np.ndarray]:
        """Every vehicle's longitudinal position [steps + 1] (m; x, along the
        scenario's straight lanes) from now on, by the id of the vehicle on
        `base`'s road, from a copy of `base`."""
        twin = copy.deepcopy(base)
        pairs = list(zip(base.road.vehicles, twin.road.vehicles))
        # the events are keyed by the vehicle's id, which the copy changes
        twin.traffic.brakes = {id(t): base.traffic.brakes[id(v)] for v, t in pairs if id(v) in base.traffic.brakes}
        steps = self.horizon + self.replan_every - 1
        xs = np.empty((len(pairs), steps + 1))
        xs[:, 0] = [t.position[0] for _, t in pairs]
        dt = 1.0 / twin.config["policy_frequency"]
        for k in range(1, steps + 1):
            twin.time += dt  # highway-env's step without its observation, reward and info
            twin._simulate(idm_action(twin))
            xs[:, k] = [t.position[0] for _, t in pairs]
        return {id(v): xs[i] for i, (v, _) in enumerate(pairs)}

    def __call__(self, base: Any) -> LeaderPlan | None:
        t0 = time.perf_counter()
        s, lead = base.acc_state(), _leader(base)
        stale = base.road is not self._road or self._offset >= self.replan_every
        if stale or (lead is not None and id(lead) not in self._record):  # a new leader not on the copied road
            self._record, self._road, self._offset = self.simulate(base), base.road, 0
        j, self._offset = self._offset, self._offset + 1
        self.last_s = time.perf_counter() - t0
        if not s["has_leader"] or lead is None:
            return None
        xs = self._record[id(lead)]
        rear = s["gap"] + xs[j + 1: j + 1 + self.horizon] - xs[j]
        return LeaderPlan(s["gap"], rear, rear)


def make_future(name: str, horizon: int = 50, seed: int = 0, runtime: str = "torch") -> Any:
    """The leader future called `name` (one of `FUTURES`; scenario-<share> with a
    share in (0, 1], e.g. scenario-0.9); the forecast futures run Crossfusor's
    network in `runtime` ("torch" or "onnx", `envs.forecast.Forecaster`).

    Raises:
        ConfigError: for another name, or a share outside (0, 1].
    """
    check_future_name(name)
    if name == "constant-speed":
        return ConstantSpeedFuture(horizon)
    if name == "oracle":
        return OracleFuture(horizon)
    _check_forecast_horizon(horizon)
    if name == "cv":
        return ForecastFuture(None, num_samples=1, predictor="cv", seed=seed)
    return ForecastFuture(share=future_share(name), seed=seed, runtime=runtime)


def future_share(name: str) -> float | None:
    """The chance-constraint share of a forecast future's name (None: crossfusor).

    Raises:
        ConfigError: for a scenario-<share> whose share is not a number in (0, 1].
    """
    if name == "crossfusor":
        return None
    if name == "scenario":
        return 1.0
    try:
        share = float(name[len("scenario-"):])
    except ValueError:
        raise ConfigError(f"MPC future {name!r}: scenario-<share> needs a share in (0, 1]") from None
    if not 0 < share <= 1:
        raise ConfigError(f"MPC future {name!r}: the share must be in (0, 1], got {share:g}")
    return share


def check_future_name(name: str) -> None:
    """Refuse a future name that is not one of `FUTURES`, without building anything.

    Raises:
        ConfigError: as `make_future`.
    """
    if name in ("constant-speed", "cv", "oracle"):
        return
    if name in ("crossfusor", "scenario") or name.startswith("scenario-"):
        future_share(name)
        return
    raise ConfigError(f"unknown MPC leader future {name!r}: one of {', '.join(FUTURES)}")


def _check_forecast_horizon(horizon: int) -> None:
    if horizon != 50:
        raise ConfigError(f"the forecast futures cover 50 steps of 0.1 s, got a horizon of {horizon}")


# -- the driver ---------------------------------------------------------------------------------


SCORED_STEPS = (10, 20, 30, 40, 50)  # the leader future's error at 1 .. 5 s


class ForecastScore:
    """How far the leader futures a driver used missed: at each decision with a
    leader, the plan's displacement of that leader against the displacement it
    then drove, at `steps` ahead (where the episode lasted that long), along x
    (the scenario's lanes are straight). A leader that cut in is scored from
    when it became the leader."""

    def __init__(self, steps: tuple[int, ...] = SCORED_STEPS) -> None:
        self.steps = steps
        self.squares, self.counts = np.zeros(len(steps)), np.zeros(len(steps), dtype=int)
        self._xs: list[dict[int, float]] = []  # per decision: id(vehicle) -> x (m)
        self._plans: list[tuple[int, np.ndarray] | None] = []

    def observe(self, base: Any, plan: LeaderPlan | None, lead: Any) -> None:
        """Record the road now and the plan (None: no leader) against `lead`."""
        self._xs.append({id(v): float(v.position[0]) for v in base.road.vehicles})
        self._plans.append(None if plan is None or lead is None else (id(lead), plan.mean - plan.gap))

    def end_episode(self) -> None:
        """Score the episode's plans against what happened; start afresh."""
        xs = self._xs
        for t, plan in enumerate(self._plans):
            if plan is None:
                continue
            key, disp = plan
            for i, h in enumerate(self.steps):
                if t + h < len(xs) and key in xs[t + h]:
                    self.squares[i] += (disp[h - 1] - (xs[t + h][key] - xs[t][key])) ** 2
                    self.counts[i] += 1
        self._xs, self._plans = [], []

    def rmse(self) -> dict[str, float]:
        """RMSE [m] by horizon in s ("1" .. "5"); NaN where nothing was scored."""
        with np.errstate(invalid="ignore", divide="ignore"):
            values = np.sqrt(self.squares / self.counts)
        return {f"{0.1 * h:g}": float(v) for h, v in zip(self.steps, values)}


@dataclass
class MPCDriver:
    """A driver (obs -> action [1]) of `env`'s ego: each call solves the QP
    against `future`'s leader plan and applies the first command as an action
    on the env's ``acceleration_range``. `solve_s` and `future_s` [s] record
    each step's QP solve and leader-future time; `score` the futures' errors."""

    env: Any
    future: Any
    settings: MPCSettings
    solve_s: list[float] = field(default_factory=list)
    future_s: list[float] = field(default_factory=list)
    last: MPCResult | None = None
    score: ForecastScore = field(default_factory=ForecastScore)

    def __post_init__(self) -> None:
        self.mpc = ACCMPC(self.settings)
        self._road = None
        self._u_prev = 0.0

    def __call__(self, obs: Any) -> np.ndarray:
        base = self.env.unwrapped
        if self._road is not base.road:  # a new episode
            self.score.end_episode()
            self._road, self._u_prev = base.road, 0.0
        ego = base.vehicle
        t0 = time.perf_counter()
        plan = self.future(base)
        self.future_s.append(time.perf_counter() - t0)
        self.score.observe(base, plan, _leader(base))
        a_prev = float(ego.action.get("acceleration", 0.0)) if isinstance(ego, ACCEgoVehicle) else 0.0
        self.last = result = self.mpc.solve(float(ego.speed), a_prev, self._u_prev, plan)
        self.solve_s.append(result.solve_s)
        self._u_prev = float(result.u[0])
        action = action_for(result.u[0], base.config["action"]["acceleration_range"])
        return np.array([np.clip(action, -1.0, 1.0)], dtype=np.float32)

    def timing(self) -> dict[str, Any]:
        """Mean and max QP solve and leader-future times [ms] per step so far,
        the leader futures' RMSE [m] at 1 .. 5 s (`ForecastScore`) and the settings."""
        out: dict[str, Any] = {}
        for key, values in (("solve", self.solve_s), ("future", self.future_s)):
            ms = 1e3 * np.asarray(values or [np.nan])
            out.update({f"{key}_ms_mean": float(ms.mean()), f"{key}_ms_max": float(ms.max())})
        out["steps"] = len(self.solve_s)
        self.score.end_episode()
        out["leader_forecast_rmse_m"] = rmse = self.score.rmse()
        out["leader_forecast_scored"] = dict(zip(rmse, self.score.counts.tolist()))
        out["settings"] = asdict(self.settings)
        return out


def make_mpc_driver(env: Any, future: str, seed: int = 0, runtime: str = "torch", **overrides: Any) -> MPCDriver:
    """An `MPCDriver` of `env`'s car (`MPCSettings.for_env`, then `overrides`)
    with the future called `future` (its forecasts in `runtime`).

    Raises:
        ConfigError: for an unknown future or a setting outside its range.
    """
    settings = MPCSettings.for_env(env, **overrides)
    return MPCDriver(env, make_future(future, settings.horizon, seed, runtime), settings)


def parse_settings(items: list[str]) -> dict[str, float | int]:
    """``KEY=VALUE`` strings as `MPCSettings` overrides (``w_jerk=16``); the
    car's own settings (smoothing, v_set, max_brake) come from the env.

    Raises:
        ConfigError: for a malformed item, an unknown or car key, or a value
            that is not a number.
    """
    names = [f.name for f in fields(MPCSettings)]
    car = ("smoothing", "v_set", "max_brake")
    out: dict[str, float | int] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in names:
            raise ConfigError(f"--mpc {item!r}: KEY=VALUE with KEY one of "
                              f"{', '.join(n for n in names if n not in car)}")
        if key in car:
            raise ConfigError(f"--mpc {item!r}: {key} is the car's, set by the env (--action-smoothing, "
                              "--speed-cap)")
        try:
            out[key] = int(value) if key == "horizon" else float(value)
        except ValueError:
            raise ConfigError(f"--mpc {item!r}: {value!r} is not a number") from None
    return out
