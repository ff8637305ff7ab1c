"""The model-predictive ACC controller (agents.mpc): its QP, its leader futures, its CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

import envs
from agents.mpc import (ACCMPC, ConstantSpeedFuture, ForecastFuture, LeaderPlan, MPCSettings, free_response,
                        make_future, make_mpc_driver)
from crossfusor.errors import ConfigError

QUICK = {"vehicles_count": 3, "duration": 2, "action_smoothing": 0.6}
LAGGED = MPCSettings(smoothing=0.6)
T = 0.1 * np.arange(1, 51)  # [s] the horizon's steps


def constant_leader(gap: float, speed: float) -> LeaderPlan:
    rear = gap + speed * T
    return LeaderPlan(gap, rear, rear)


def test_on_a_free_road_it_accelerates_towards_the_set_speed_and_holds_it_there():
    mpc = ACCMPC(LAGGED)
    slow = mpc.solve(15.0, 0.0, 0.0, None)
    assert slow.u[0] > 0.5 and slow.speed[-1] > 20.0
    assert np.all(slow.u <= LAGGED.a_max + 1e-6)
    held = mpc.solve(25.0, 0.0, 0.0, None)
    assert abs(held.u[0]) < 0.05 and np.allclose(held.speed, 25.0, atol=0.1)


def test_behind_a_close_slow_leader_it_brakes():
    result = ACCMPC(LAGGED).solve(25.0, 0.0, 0.0, constant_leader(gap=15.0, speed=10.0))
    assert result.u[0] < -2.0 and np.all(result.u >= -LAGGED.max_brake - 1e-6)


def test_the_gap_constraint_holds_over_the_horizon_when_it_is_feasible():
    # the gap cost off (never following), so only the constraint keeps the ego off a
    # leader 40 m ahead at 15 m/s while the speed cost pulls it to 25 m/s
    st = MPCSettings(smoothing=0.6, follow_time_gap=0.0)
    leader = constant_leader(gap=40.0, speed=15.0)
    result = ACCMPC(st).solve(25.0, 0.0, 0.0, leader)
    margin = result.gap - (st.min_gap + st.min_time_gap * result.speed)
    assert margin.min() > -0.05 and result.slack.max() < 1e-2
    assert result.u[0] < 0 and margin.min() < 1.0  # it binds: braking is what keeps it
    unconstrained = ACCMPC(st).solve(25.0, 0.0, 0.0, LeaderPlan(40.0, leader.mean, np.full(50, 1e6)))
    assert (unconstrained.gap - (st.min_gap + st.min_time_gap * unconstrained.speed)).min() < -10


def test_the_prediction_is_the_env_s_own_integration_with_the_actuator_lag():
    env = envs.CrossfusorHighwayEnv(config={**QUICK, "vehicles_count": 0})
    env.reset(seed=0)
    v0 = float(env.vehicle.speed)
    mpc = ACCMPC(LAGGED)
    u = np.concatenate([[3.0, 3.0, -4.0, -4.0, 1.0], np.zeros(45)])
    v_free, _ = free_response(LAGGED, mpc.pred, v0, 0.0)
    speed = v_free + mpc.pred.Mv @ u
    for k in range(5):
        env.step(np.array([envs.highway.action_for(u[k])], dtype=np.float32))
        assert env.vehicle.speed == pytest.approx(speed[k], abs=1e-6)


def test_the_driver_records_each_step_s_solve_time():
    env = envs.CrossfusorHighwayEnv(config=QUICK)
    drive = make_mpc_driver(env, "constant-speed")
    obs, _ = env.reset(seed=1)
    for _ in range(3):
        action = drive(obs)
        assert action.shape == (1,) and -1 <= action[0] <= 1
        obs, *_ = env.step(action)
    assert len(drive.solve_s) == 3 and all(t > 0 for t in drive.solve_s)
    timing = drive.timing()
    assert timing["steps"] == 3 and timing["solve_ms_max"] >= timing["solve_ms_mean"] > 0


class FixedForecaster:
    """A stand-in Forecaster: the same leader samples [S, 50] (m) at every call."""

    def __init__(self, samples: np.ndarray) -> None:
        self.samples = samples

    def attach(self, base):
        pass

    def leader_samples(self, lead, seed):
        return self.samples


def test_scenario_with_one_sample_is_the_point_forecast_and_the_share_picks_the_quantile():
    env = envs.CrossfusorHighwayEnv(config=QUICK)
    env.reset(seed=2)  # a leader 24 m ahead
    one = FixedForecaster(np.cumsum(np.full((1, 50), 2.1), axis=1))
    point, scenario = ForecastFuture(None, forecaster=one)(env), ForecastFuture(1.0, forecaster=one)(env)
    np.testing.assert_allclose(point.bound, scenario.bound)
    mpc = ACCMPC(LAGGED)
    a, b = mpc.solve(25.0, 0.0, 0.0, point), ACCMPC(LAGGED).solve(25.0, 0.0, 0.0, scenario)
    np.testing.assert_allclose(a.u, b.u, atol=1e-6)
    speeds = np.array([[1.0], [2.0], [2.5], [3.0], [4.0]])
    five = FixedForecaster(np.cumsum(np.broadcast_to(speeds, (5, 50)), axis=1))
    worst, median = ForecastFuture(1.0, forecaster=five)(env), ForecastFuture(0.5, forecaster=five)(env)
    gap = env.acc_state()["gap"]
    np.testing.assert_allclose(worst.bound, gap + np.cumsum(np.full(50, 1.0)))
    np.testing.assert_allclose(median.bound, gap + np.cumsum(np.full(50, 2.5)))
    np.testing.assert_allclose(worst.mean, gap + np.cumsum(np.full(50, 2.5)))


def test_constant_speed_future_and_no_leader():
    env = envs.CrossfusorHighwayEnv(config=QUICK)
    env.reset(seed=3)  # no leader
    assert ConstantSpeedFuture()(env) is None
    env.reset(seed=0)
    s = env.acc_state()
    plan = ConstantSpeedFuture()(env)
    np.testing.assert_allclose(plan.mean, s["gap"] + s["leader_speed"] * T)


@pytest.mark.parametrize("name", ["bogus", "scenario-0", "scenario-1.5", "scenario-x"])
def test_a_bad_future_name_is_a_config_error(name):
    with pytest.raises(ConfigError):
        make_future(name)


def test_evaluate_mpc_constant_speed_writes_the_usual_json(tmp_path):
    from agents.evaluate import main

    out = tmp_path / "mpc.json"
    assert main(["--agent", "mpc:constant-speed", "--episodes", "1", "--duration", "3", "--no-progress",
                 "--json", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["agent"] == "mpc:constant-speed" and record["car_of"] == "pretrained"
    assert record["action_smoothing"] == 0.6 and len(record["episodes"]) == 1
    assert "collision_rate" in record["summary"] and record["mpc"]["steps"] == 30
    assert record["mpc"]["solve_ms_mean"] > 0


def test_evaluate_with_a_bad_future_name_is_one_error_line_and_exit_2(capsys):
    from agents.evaluate import main

    assert main(["--agent", "mpc:nope", "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: unknown MPC leader future 'nope'")


def test_crossfusor_and_scenario_futures_from_the_real_forecaster_agree_with_one_sample():
    env = envs.CrossfusorHighwayEnv(config=QUICK)
    env.reset(seed=0)  # a leader 43 m ahead
    point = ForecastFuture(None, num_samples=1, seed=7)(env)
    scenario_future = ForecastFuture(1.0, num_samples=1, seed=7)
    scenario = scenario_future(env)
    assert point.mean.shape == (50,) and scenario_future.last_samples.shape == (1, 50)
    np.testing.assert_allclose(point.mean, scenario.bound, atol=1e-5)
    a, b = ACCMPC(LAGGED).solve(25.0, 0.0, 0.0, point), ACCMPC(LAGGED).solve(25.0, 0.0, 0.0, scenario)
    np.testing.assert_allclose(a.u, b.u, atol=1e-5)
    assert 0 < point.mean[-1] - point.gap < 5 * 40  # the leader moves forwards, below 40 m/s
