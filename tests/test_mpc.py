"""The model-predictive ACC controller (agents.mpc): its QP, its leader futures, its CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

import envs
from agents.mpc import (ACCMPC, ConstantSpeedFuture, ForecastFuture, ForecastScore, LeaderPlan, MPCSettings,
                        OracleFuture, free_response, make_future, make_mpc_driver, parse_settings)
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


def test_the_oracle_is_the_leader_s_actual_future_through_a_braking_event_that_ends():
    from envs.drivers import idm_action

    env = envs.CrossfusorHighwayEnv(config=QUICK | {"duration": 4, "brake_rate": 0.0, "brake_duration": (1.0, 1.0)})
    env.reset(seed=0)  # a leader 43 m ahead
    lead = env.road.neighbour_vehicles(env.vehicle, env.vehicle.lane_index)[0]
    env.traffic.start_brake(lead, share=0.3)  # under way when copied, over after 1 s: the copy must end it too
    oracle = OracleFuture(horizon=20, replan_every=7)
    plans, xs = [], []
    for _ in range(30):
        plans.append(oracle(env))
        xs.append(lead.position[0])
        env.step(idm_action(env))  # the copy's ego drives the same way
    xs = np.array(xs)
    for t, plan in enumerate(plans):
        k = min(20, len(xs) - 1 - t)
        np.testing.assert_allclose(plan.mean[:k] - plan.gap, xs[t + 1: t + 1 + k] - xs[t], atol=1e-9)
    step = np.diff(xs)  # [m] per 0.1 s: it braked for 1 s, then sped up again
    assert step[:3].mean() > step[9:11].mean() + 0.3 and step[-1] > step[9:11].mean() + 0.2


def test_the_forecast_score_is_the_error_against_what_the_leader_then_drove():
    class Vehicle:
        def __init__(self, x):
            self.position = np.array([x, 0.0])

    lead = Vehicle(0.0)
    base = type("Base", (), {"road": type("Road", (), {"vehicles": [lead]})()})()
    score = ForecastScore(steps=(1, 2))
    for t in range(4):  # the leader drives 10 m a step; the plan says 9
        lead.position = np.array([10.0 * t, 0.0])
        score.observe(base, LeaderPlan(5.0, 5.0 + 9.0 * np.arange(1, 3), 5.0 + 9.0 * np.arange(1, 3)), lead)
    lead.position = np.array([40.0, 0.0])
    score.observe(base, None, None)  # a step with no leader: its plan is not scored, its road is
    score.end_episode()
    assert score.counts.tolist() == [4, 3]  # nothing past the episode's end
    assert score.rmse() == pytest.approx({"0.1": 1.0, "0.2": 2.0})


@pytest.mark.parametrize("items, match", [(["w_jerk"], "KEY=VALUE"), (["bogus=1"], "KEY=VALUE"),
                                          (["smoothing=0.2"], "the car's"), (["w_jerk=lots"], "not a number")])
def test_a_bad_mpc_setting_is_a_config_error_naming_it(items, match):
    with pytest.raises(ConfigError, match=match):
        parse_settings(items)


def test_mpc_settings_reach_the_driver_and_its_json(tmp_path):
    from agents.evaluate import main

    assert parse_settings(["w_jerk=16", "horizon=50"]) == {"w_jerk": 16.0, "horizon": 50}
    out = tmp_path / "mpc.json"
    assert main(["--agent", "mpc:constant-speed", "--episodes", "1", "--duration", "2", "--no-progress",
                 "--mpc", "w_jerk=16", "--json", str(out)]) == 0
    mpc = json.loads(out.read_text())["mpc"]
    assert mpc["settings"]["w_jerk"] == 16.0 and mpc["settings"]["smoothing"] == 0.6
    assert set(mpc["leader_forecast_rmse_m"]) == {"1", "2", "3", "4", "5"}


@pytest.mark.parametrize("argv", [["--agent", "idm", "--mpc", "w_jerk=4"],
                                  ["--agent", "mpc:constant-speed", "--mpc", "w_acc=-"]])
def test_evaluate_refuses_a_bad_mpc_flag_in_one_line_with_exit_2(argv, capsys):
    from agents.evaluate import main

    assert main(argv + ["--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--mpc" in err[0]


def _record(agent: str, collisions: float, jerk: float, rmse: float | None = None) -> dict:
    summary = {key: [0.5, 0.4, 0.6] for key in ("p5_headway_pooled_s", "share_headway_below_1s",
                                                  "share_episodes_min_ttc_below_3s", "mean_speed")}
    summary |= {"collision_rate": [collisions, 0.0, 1.0], "rms_jerk": [jerk, jerk - 0.1, jerk + 0.1]}
    out = {"agent": agent, "forecast": "none", "episodes": [{}] * 4, "summary": summary}
    if rmse is not None:
        out["mpc"] = {"leader_forecast_rmse_m": {str(h): rmse * h for h in range(1, 6)}}
    return out


def test_mpc_value_shares_the_oracle_s_gain_and_draws_its_figure(tmp_path, capsys, monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import mpc_value

    files = []
    for name, record in (("cs", _record("mpc:constant-speed", 0.2, 3.0, 2.0)),
                         ("cf", _record("mpc:crossfusor", 0.15, 2.5, 1.0)),
                         ("or", _record("mpc:oracle", 0.0, 2.0, 0.0)), ("idm", _record("idm-lagged", 0.1, 1.5))):
        files.append(tmp_path / f"{name}.json")
        files[-1].write_text(json.dumps(record))
    png = tmp_path / "value.png"
    assert mpc_value.main([str(f) for f in files] + ["--figure", str(png)]) == 0
    out = capsys.readouterr().out
    assert "crossfusor: collisions 0.25" in out and "RMS jerk [m/s^3] 0.50" in out
    assert "| MPC, constant-speed | 4 | 2.00 / 4.00 / 6.00 / 8.00 / 10.00 |" in out
    assert out.index("MPC, constant-speed") < out.index("MPC, crossfusor") < out.index("MPC, oracle")
    assert png.stat().st_size > 10_000
    files[0].write_text(json.dumps(_record("mpc:cv", 0.1, 1.0)))  # an MPC file without the forecast's score
    assert mpc_value.main([str(files[0])]) == 2
    assert "without the leader future's RMSE" in capsys.readouterr().err
