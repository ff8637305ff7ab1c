from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs import ACCReward, ForecastObservation

FAST = {"vehicles_count": 8, "duration": 10}


def make(predictor="cv", **forecast):
    return gym.make("CrossfusorHighway-v0", config=FAST,
                    forecast={"predictor": predictor, **forecast})


def test_registered_once_both_ways():
    assert gym.spec("CrossfusorHighway-v0").max_episode_steps is None  # the env ends at its own duration
    env = gym.make("envs:CrossfusorHighway-v0", config=FAST, forecast={"predictor": "cv"})
    assert isinstance(env.unwrapped, envs.CrossfusorHighwayEnv)
    envs.register()  # idempotent


def test_gymnasium_and_sb3_check_env_without_warnings():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(make_env_for_check())
        sb3_check_env(make_env_for_check(), warn=True)


def make_env_for_check():
    return make().unwrapped  # the forecasts are built in, so unwrapped is the whole env


def test_observations_stay_in_space_and_repeat_with_the_seed():
    def run(seed, steps=60):
        env = make(num_samples=2)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(steps):
            obs, _, term, trunc, info = env.step(rng.uniform(-0.3, 0.6, size=1).astype(np.float32))
            assert env.observation_space.contains(obs), obs
            assert all(np.all(np.isfinite(v)) for v in obs.values())
            for key in ("speed", "gap", "time_headway", "ttc", "acceleration", "jerk"):
                assert key in info
            out.append(obs)
            if term or trunc:
                obs, _ = env.reset()
        return out

    a, b, c = run(3, steps=1000), run(3), run(4)  # 1000 steps: many resets, crashes, warm-ups
    assert len(a) == 1001
    assert all(np.array_equal(x["forecast"], y["forecast"]) and np.array_equal(x["base"], y["base"])
               for x, y in zip(a, b))
    assert not all(np.array_equal(x["base"], y["base"]) for x, y in zip(a, c))


def test_warm_up_is_filled_not_garbage_and_cv_forecast_is_consistent():
    env = make()
    obs, info = env.reset(seed=0)
    assert info["history_filled"] < 0.1 and info["forecast_valid"]
    for _ in range(30):
        obs, _, term, trunc, info = env.step(np.array([0.33], dtype=np.float32))  # ~0 m/s^2
    assert info["history_filled"] == 1.0
    speed = env.unwrapped.vehicle.speed
    fc = obs["forecast"].reshape(4, 10)
    np.testing.assert_allclose(fc[0], speed * np.arange(0.5, 5.01, 0.5), rtol=1e-3)  # CV displacement
    np.testing.assert_allclose(fc[1], speed, rtol=1e-3)
    assert np.all(fc[3] == 0)  # a deterministic predictor has no spread
    hist, facts = env.unwrapped.forecaster.last_platoon  # what this forecast was made from
    again, now = env.unwrapped.forecaster.platoon_history()
    np.testing.assert_array_equal(hist.x, again.x)
    assert facts["gap"] == now["gap"] and facts["s_now"] == now["s_now"]


def test_wrapper_works_on_highway_fast_and_without_neighbours():
    base = gym.make("highway-fast-v0", config={"vehicles_count": 0})
    env = ForecastObservation(base, predictor="cv", virtual_gap=80.0)
    obs, info = env.reset(seed=1)
    assert not info["has_leader"] and not info["has_follower"]
    obs, *_ = env.step(1)
    assert env.observation_space["forecast"].contains(obs["forecast"])
    np.testing.assert_allclose(env.forecaster.unflatten(obs["forecast"])[2], 80.0, atol=1e-3)  # virtual leader at ego speed
    with pytest.raises(ValueError, match="multiples of 0.1 s"):
        ForecastObservation(base, predictor="cv", horizons_s=(0.25,))


def test_reward_terms_by_hand():
    r = ACCReward()
    t = r.terms(speed=25.0, gap=37.5, leader_speed=25.0, jerk=0.0, crashed=False)  # 1.5 s headway
    assert t == {"speed": 1.0, "headway": 1.0, "ttc": 0.0, "jerk": 0.0, "collision": 0.0, "impact": 0.0}
    t = r.terms(speed=20.0, gap=10.0, leader_speed=15.0, jerk=2.5, crashed=False)
    assert t["headway"] == pytest.approx(-1 + 2 * 0.5 / 1.0)  # 0.5 s headway
    assert t["ttc"] == pytest.approx(-(1 - 2.0 / 4.0))  # 10 m closing at 5 m/s: 2 s
    assert t["jerk"] == pytest.approx(-(2.5 / 5.0) ** 2) and t["speed"] == pytest.approx(0.8)
    assert r.terms(20.0, 30.0, 20.0, 90.0, False)["jerk"] == -r.jerk_cap  # bang-bang: floored
    assert r.terms(0.0, 50.0, 10.0, 0.0, False)["headway"] == -1.0  # standing still does not pay
    assert r.terms(0.0, 5.0, 0.0, 0.0, False)["headway"] == 1.0  # queued at a good gap
    assert r.total(r.terms(25.0, 37.5, 25.0, 0.0, True)) < 0
    crash = r.terms(12.0, -0.2, 8.0, 0.0, True)  # into the leader at 4 m/s closing speed
    assert crash["collision"] == -1.0 and crash["impact"] == pytest.approx(-0.4)
    assert r.total(crash) == pytest.approx(r.total({**crash, "impact": 0.0}))  # w_impact 0: as before
    hard = ACCReward(w_impact=5.0)
    assert hard.total(crash) == pytest.approx(r.total(crash) - 5.0 * 0.4)
    slower = hard.terms(10.0, -0.2, 8.0, 0.0, True)  # braked harder before it: a milder crash pays more
    assert hard.total(slower) > hard.total(crash)
    assert r.terms(40.0, -0.2, 5.0, 0.0, True)["impact"] == -1.0  # clipped
    assert r.terms(12.0, 5.0, 8.0, 0.0, False)["impact"] == 0.0  # closing without a crash: the ttc term's job
    with pytest.raises(ValueError, match="unknown ACCReward key"):
        ACCReward.from_dict({"w_fun": 1.0})


def test_action_smoothing_is_a_first_order_lag_on_the_command():
    s = 0.6
    env = envs.CrossfusorHighwayEnv(config={**FAST, "action_smoothing": s})
    env.reset(seed=0)
    applied, jerks = [], []
    for command in (1.0, 1.0, 1.0, -1 / 3):  # [-1, 1] -> [-6, 3] m/s^2: 3, 3, 3, -3
        info = env.step(np.array([command], dtype=np.float32))[4]
        applied.append(info["acceleration"])
        jerks.append(info["jerk"])
    expect, a = [], 0.0
    for cmd in (3.0, 3.0, 3.0, -3.0):
        a = s * a + (1 - s) * cmd
        expect.append(a)
    assert applied == pytest.approx(expect)
    assert jerks == pytest.approx(np.diff([0.0, *expect]) / 0.1)  # jerk of what reached the wheels
    plain = envs.CrossfusorHighwayEnv(config=FAST)
    plain.reset(seed=0)
    assert plain.step(np.array([1.0], dtype=np.float32))[4]["acceleration"] == pytest.approx(3.0)
    with pytest.raises(ValueError, match="action_smoothing"):
        envs.CrossfusorHighwayEnv(config={"action_smoothing": 1.0})


def test_hard_starts_jam_and_close_and_leave_plain_traffic_alone():
    plain = envs.CrossfusorHighwayEnv(config=FAST)
    off = envs.CrossfusorHighwayEnv(config={**FAST, "hard_start_rate": 0.0})
    for seed in range(3):  # rate 0 draws nothing: the same traffic as without the key
        a, b = plain.reset(seed=seed)[1], off.reset(seed=seed)[1]
        assert (a["speed"], a["gap"], a["start"]) == (b["speed"], b["gap"], "normal")
    env = envs.CrossfusorHighwayEnv(config={**FAST, "hard_start_rate": 1.0, "hard_start_headway": (0.5, 0.5)})
    kinds = {}
    for seed in range(20):
        info = env.reset(seed=seed)[1]
        kinds.setdefault(info["start"], []).append(info)
        if info["start"] == "jam":  # everyone slowed to <= 30 % of a ~20-30 m/s spawn, held there
            assert info["speed"] <= 0.3 * 30 + 1e-6
            others = [v for v in env.road.vehicles if v is not env.vehicle]
            assert max(v.speed for v in others) <= 0.3 * 30 + 1e-6
            assert all(v.target_speed == pytest.approx(v.speed) for v in others)
        if info["start"] == "open":  # the same crawl with nobody ahead in the lane
            assert info["speed"] <= 0.3 * 30 + 1e-6 and not info["has_leader"]
        elif info["start"] == "close":  # 0.5 s behind a leader that brakes at once
            assert info["time_headway"] <= 0.5 + 1e-6
            lead = env.road.neighbour_vehicles(env.vehicle, env.vehicle.lane_index)[0]
            assert lead.target_speed <= 0.6 * lead.speed + 1e-6
            assert id(lead) in env.traffic.brakes
    assert {"jam", "open", "close"} <= set(kinds)
    for bad in ({"hard_start_rate": 1.5}, {"hard_start_headway": (1.0, 0.5)}):
        with pytest.raises(ValueError, match="hard_start"):
            envs.CrossfusorHighwayEnv(config=bad)


def test_hard_start_mix_sets_the_odds_of_the_three_starts():
    def kinds(mix, n=24):
        env = envs.CrossfusorHighwayEnv(config={**FAST, "hard_start_rate": 1.0, "hard_start_mix": mix})
        return [env.reset(seed=seed)[1]["start"] for seed in range(n)]

    assert set(kinds((0, 0, 1))) <= {"close", "normal"}  # normal only when there is no leader to move
    assert kinds((0, 0, 1)).count("close") >= 20
    assert set(kinds((1, 0, 0))) == {"jam"}
    mixed = kinds((1, 1, 4), n=60)
    assert mixed.count("close") > mixed.count("jam") + mixed.count("open")
    for bad in ((1, 1), (1, -1, 1), (0, 0, 0)):
        with pytest.raises(ValueError, match="hard_start_mix"):
            envs.CrossfusorHighwayEnv(config={"hard_start_mix": bad})


def test_speed_cap_holds_the_ego_at_the_set_speed_and_never_limits_braking():
    cap = 30.0  # above the ~25 m/s spawn
    env = envs.CrossfusorHighwayEnv(config={**FAST, "speed_cap": cap, "vehicles_count": 1})
    env.reset(seed=0)
    v0 = env.vehicle.speed
    info = env.step(np.array([1.0], dtype=np.float32))[4]  # full throttle (3 m/s^2) asked for
    assert info["acceleration"] == pytest.approx(min(3.0, (cap - v0) / 1.0))
    speeds = []
    for _ in range(60):
        speeds.append(env.step(np.array([1.0], dtype=np.float32))[4]["speed"])
    assert max(speeds) <= cap + 1e-6 and speeds[-1] == pytest.approx(cap, abs=0.1)
    assert env.step(np.array([-1.0], dtype=np.float32))[4]["acceleration"] == pytest.approx(-6.0)
    with pytest.raises(ValueError, match="speed_cap"):
        envs.CrossfusorHighwayEnv(config={"speed_cap": 0.0})


def test_brake_headroom_reaches_full_braking_inside_the_action_range_and_never_beyond():
    from envs.highway import commanded_acceleration, headroom_config

    config = headroom_config(1.5)
    assert config == {"action": {"acceleration_range": [-7.5, 3.0]}, "max_brake": 6.0} and headroom_config(0) == {}
    assert commanded_acceleration(-1.0, (-7.5, 3.0), 6.0) == -6.0  # the end of the range: still -6
    assert commanded_acceleration(-5 / 7, (-7.5, 3.0), 6.0) == pytest.approx(-6.0)  # reached at 1/7 from the end
    assert commanded_acceleration(0.0, (-7.5, 3.0), 6.0) == pytest.approx(-2.25)
    assert commanded_acceleration(-1.0) == -6.0 and commanded_acceleration(1.0) == 3.0  # the default map
    assert isinstance(commanded_acceleration(np.float32(0.5)), float)
    np.testing.assert_allclose(commanded_acceleration(np.array([-1.0, 0.0, 2.0]), (-7.5, 3.0), 6.0),
                               [-6.0, -2.25, 3.0])  # arrays too, clipped into the range
    env = envs.CrossfusorHighwayEnv(config={**FAST, **config, "vehicles_count": 1})
    env.reset(seed=0)
    assert env.step(np.array([-1.0], dtype=np.float32))[4]["acceleration"] == pytest.approx(-6.0)
    assert env.step(np.array([-5 / 7 + 0.1], dtype=np.float32))[4]["acceleration"] == pytest.approx(-6.0 + 0.525)
    assert env.step(np.array([1.0], dtype=np.float32))[4]["acceleration"] == pytest.approx(3.0)
    plain = envs.CrossfusorHighwayEnv(config={**FAST, "action": {"acceleration_range": [-7.5, 3.0]},
                                              "vehicles_count": 1})
    plain.reset(seed=0)  # without max_brake the range's end is the limit
    assert plain.step(np.array([-1.0], dtype=np.float32))[4]["acceleration"] == pytest.approx(-7.5)
    with pytest.raises(ValueError, match="max_brake"):
        envs.CrossfusorHighwayEnv(config={"max_brake": -1.0})


def test_ttc_features_by_hand_and_on_the_road():
    features = envs.ACCObservation.features
    closing = features({"speed": 20.0, "gap": 10.0, "leader_speed": 15.0, "acceleration": -3.0,
                        "has_leader": True}, ttc_features=True)
    assert closing.shape == (8,)
    np.testing.assert_allclose(closing[6:], [0.5 / 5.0, 5.0 / 10.0])  # headway 0.5 s; 1 / TTC 0.5 1/s
    np.testing.assert_array_equal(closing[:6], features({"speed": 20.0, "gap": 10.0, "leader_speed": 15.0,
                                                         "acceleration": -3.0, "has_leader": True}))
    touching = features({"speed": 10.0, "gap": 0.0, "leader_speed": 4.0, "acceleration": 0.0,
                         "has_leader": True}, ttc_features=True)
    np.testing.assert_allclose(touching[6:], [0.0, 2.0])  # clipped, never a division by zero
    opening = features({"speed": 10.0, "gap": 80.0, "leader_speed": 14.0, "acceleration": 0.0,
                        "has_leader": True}, ttc_features=True)
    np.testing.assert_allclose(opening[6:], [1.0, -4.0 / 80.0])  # headway 8 s clipped to 5 s
    alone = features({"speed": 25.0, "gap": 200.0, "leader_speed": 25.0, "acceleration": 0.0,
                      "has_leader": False}, ttc_features=True)
    np.testing.assert_allclose(alone[6:], [1.0, 0.0])

    plain, extra = envs.CrossfusorHighwayEnv(config=FAST), envs.CrossfusorHighwayEnv(
        config={**FAST, "ttc_features": True})
    a, b = plain.reset(seed=2)[0], extra.reset(seed=2)[0]
    assert extra.observation_space.shape == (8,) and extra.observation_space.contains(b)
    for _ in range(30):  # the same traffic; the first six entries are the plain observation
        np.testing.assert_array_equal(a, b[:6])
        a, b = plain.step(np.array([0.2], np.float32))[0], extra.step(np.array([0.2], np.float32))[0]
        assert extra.observation_space.contains(b)
    with pytest.raises(ValueError, match="ttc_features"):
        envs.CrossfusorHighwayEnv(config={"ttc_features": 1})


def test_crash_terminates():
    env = make()
    env.reset(seed=0)
    for _ in range(400):
        _, reward, term, trunc, info = env.step(np.array([1.0], dtype=np.float32))  # full throttle
        if term or trunc:
            break
    assert term and info["crashed"] and reward < -1


def test_collect_platoons_writes_a_platoon_file(tmp_path, capsys):
    from crossfusor import load_platoons, make_windows
    from envs.collect_platoons import main

    out = tmp_path / "roll.npz"
    assert main(["--episodes", "1", "--seed", "0", "--duration", "10", "--vehicles", "10",
                 "--out", str(out), "--no-progress"]) == 0
    assert "platoons/s" in capsys.readouterr().out
    ps = load_platoons(out, progress=False)
    assert len(ps) > 0 and min(len(p) for p in ps) >= 80
    p = ps[0]
    assert np.all(p.gap > 0) and np.all(p.x[0] > p.x[1]) and np.all(p.x[1] > p.x[2])
    assert len(make_windows(ps)) > 0


def test_collect_platoons_passes_the_braking_traffic_to_the_env(tmp_path, monkeypatch):
    import envs.collect_platoons as cp
    from crossfusor.data.platoon import PlatoonSet

    seen, real = {}, cp.collect

    def fake_collect(episodes, seed, config, progress=True):
        seen.update(config)
        return real(1, seed, {**config, "duration": 10, "vehicles_count": 8}, progress=False)

    monkeypatch.setattr(cp, "collect", fake_collect)
    out = tmp_path / "b.npz"
    assert cp.main(["--episodes", "1", "--brake-rate", "0.2", "--brake-ramp", "3", "--out", str(out),
                    "--no-progress"]) == 0
    assert seen == {"brake_rate": 0.2, "brake_ramp": 3.0} and out.is_file()
    assert isinstance(fake_collect(1, 0, {"brake_rate": 0.0}), PlatoonSet)


@pytest.mark.parametrize("refresh", [1, 3])
def test_batched_vec_env_matches_per_env_forecasts(refresh):
    from stable_baselines3.common.env_util import make_vec_env

    from envs.batched import BatchedForecastVecEnv

    kw = {"config": FAST}
    plain = make_vec_env("CrossfusorHighway-v0", n_envs=3, seed=5,
                         env_kwargs={**kw, "forecast": {"predictor": "cv", "refresh_every": refresh}})
    batched = BatchedForecastVecEnv(
        make_vec_env("CrossfusorHighway-v0", n_envs=3, seed=5,
                     env_kwargs={**kw, "forecast": {"predictor": "defer"}}), predictor="cv", refresh_every=refresh)
    a, b = plain.reset(), batched.reset()
    np.testing.assert_allclose(a["forecast"], b["forecast"], atol=1e-4)
    actions = np.full((3, 1), 0.4, dtype=np.float32)
    for _ in range(120):  # 10 s episodes: includes auto-resets
        (a, _, da, ia), (b, _, db, ib) = plain.step(actions.copy()), batched.step(actions.copy())
        np.testing.assert_allclose(a["forecast"], b["forecast"], atol=1e-4)
        assert np.array_equal(da, db)
        for x, y in zip(ia, ib):
            if "terminal_observation" in x:
                np.testing.assert_allclose(x["terminal_observation"]["forecast"],
                                           y["terminal_observation"]["forecast"], atol=1e-4)


def test_the_batched_cache_keeps_a_forecast_through_an_off_road_step_and_drops_it_at_a_new_episode():
    from stable_baselines3.common.env_util import make_vec_env

    from envs.batched import BatchedForecastVecEnv

    venv = BatchedForecastVecEnv(make_vec_env("CrossfusorHighway-v0", n_envs=1, seed=0, env_kwargs={
        "config": QUICK, "forecast": {"predictor": "defer"}}), predictor="cv")
    venv.reset()
    x = np.stack([np.arange(30) * 1.0 + 20, np.arange(30) * 1.0, np.arange(30) * 1.0 - 20]).astype(np.float32)
    x = x - x[1, -1]
    v, gap = np.full((3, 30), 10.0, np.float32), np.full((2, 30), 15.5, np.float32)
    facts = {"leader_speed": 10.0, "gap": 15.5, "has_leader": True, "s_now": 100.0, "time": 5.0, "key": ("a", "b", 0)}
    info = {"platoon_window": (x, v, gap), "forecast_facts": facts, "forecast_seed": 0}
    out = np.zeros((1, venv.observation_space["forecast"].shape[0]), np.float32)
    venv._fill([(out, 0, info, None, 0)])  # a new episode's first forecast, kept
    kept = venv._cache[0]
    assert kept is not None and kept["time"] == 5.0
    venv._fill([(out, 0, {}, 0, 0)])  # the ego off the road mid-episode: the forecast is kept
    assert venv._cache[0] is kept
    later = {**info, "forecast_facts": {**facts, "time": 5.1, "s_now": 101.0}}
    venv._fill([(out, 0, later, 0, 0)])  # one step on: re-based, not forecast again
    assert venv._cache[0] is kept
    venv._fill([(out, 0, {}, None, 0)])  # a new episode that starts off the road: none kept
    assert venv._cache[0] is None


def test_demo_runs_on_shipped_defaults(tmp_path, capsys):
    from envs.demo import main

    assert main(["--episodes", "1", "--steps", "100", "--seed", "0", "--samples", "2",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "RMSE predictor [m]" in out and "RMSE const. velocity [m]" in out
    assert (tmp_path / "episode.png").stat().st_size > 10_000


def test_forecast_leader_agrees_with_constant_speed_under_cv_and_is_rebased_between_refreshes():
    from crossfusor.registry import make_predictor

    a, b = make(refresh_every=1), make(forecast_leader=True, refresh_every=1)
    oa, _ = a.reset(seed=2)
    ob, _ = b.reset(seed=2)
    for _ in range(35):
        oa, *_ = a.step(np.array([0.3], dtype=np.float32))
        ob, _, _, _, info = b.step(np.array([0.3], dtype=np.float32))
    assert info["has_leader"]
    np.testing.assert_allclose(oa["forecast"], ob["forecast"], atol=1e-3)

    class Counting(type(make_predictor("cv", None, "cpu"))):
        calls = 0

        def predict(self, history, num_samples=1, seed=0):
            Counting.calls += 1
            return super().predict(history, num_samples, seed)

    stale = make(Counting(), forecast_leader=True, refresh_every=3)
    stale.reset(seed=2)
    Counting.calls = 0
    gaps = []
    for _ in range(30):
        obs, _, _, _, info = stale.step(np.array([0.3], dtype=np.float32))
        gaps.append(stale.unwrapped.forecaster.unflatten(obs["forecast"])[2])
    assert info["has_leader"] and Counting.calls <= 2 * 11  # the leader only when the ego is forecast
    assert np.all(np.isfinite(gaps)) and np.abs(np.diff(np.array(gaps)[:, 0])).max() < 2.0  # re-based, no jumps


def test_refresh_every_rebases_the_last_forecast():
    fresh, stale = make(refresh_every=1), make(refresh_every=3)
    of, _ = fresh.reset(seed=4)
    os_, _ = stale.reset(seed=4)
    from envs.drivers import idm_action

    diffs = []
    for _ in range(40):
        of, *_ = fresh.step(idm_action(fresh.unwrapped))
        os_, _, _, _, info = stale.step(idm_action(stale.unwrapped))
        diffs.append(np.abs(of["forecast"][:2] - os_["forecast"][:2]).max())  # 0.5 and 1 s
    # every third step is fresh in both; in between the re-based forecast differs only by
    # what the speed changed over <= 0.2 s (<= 1.2 m/s at the 6 m/s^2 braking bound), times 1 s
    assert min(diffs) == 0.0 and max(diffs) < 1.3 and sum(d > 0 for d in diffs) > 10
    with pytest.raises(ValueError, match="refresh_every"):
        make(refresh_every=0)


def test_every_forecast_draws_a_new_sample_seed_set_by_the_reset_seed():
    from crossfusor.registry import make_predictor

    class SeedLog(type(make_predictor("cv", None, "cpu"))):
        def predict(self, history, num_samples=1, seed=0):
            self.seeds.append(seed)
            return super().predict(history, num_samples, seed)

    def seeds(env_seed):
        pred = SeedLog()
        pred.seeds = []
        env = make(pred, refresh_every=1)
        pred.seeds.clear()  # highway-env's constructor resets once, unseeded
        env.reset(seed=env_seed)
        for _ in range(5):
            env.step(np.array([0.0], dtype=np.float32))
        return pred.seeds

    fresh = seeds(3)
    assert len(fresh) == len(set(fresh)) == 6  # the reset's forecast and five steps, a seed each
    assert seeds(3) == fresh and seeds(4) != fresh  # set by the reset seed
    assert fresh[0] == int(np.random.default_rng(3).integers(2**31 - 1))  # its sequence untouched by the option


def test_brake_ramp_lowers_the_target_speed_along_a_line_then_holds_and_restores():
    env = envs.CrossfusorHighwayEnv(config={**FAST, "brake_ramp": 2.0, "brake_rate": 0.0,
                                            "brake_duration": (1.0, 1.0), "brake_decel_speed": (0.5, 0.5)})
    env.reset(seed=0)
    v = next(x for x in env.road.vehicles if x is not env.vehicle and hasattr(x, "target_speed"))
    restore = v.target_speed
    high, low, t0 = min(v.target_speed, v.speed), 0.5 * v.speed, env.time
    env.traffic.start_brake(v)
    seen = {}
    for _ in range(40):  # 4 s: 2 s ramp, 1 s hold, then restored
        env.step(np.array([0.0]))
        seen[round(env.time - t0, 1)] = v.target_speed
    assert seen[0.1] == pytest.approx(high + (low - high) * 0.05, abs=1e-6)
    assert seen[1.0] == pytest.approx(high + (low - high) * 0.5, abs=1e-6)
    assert seen[2.0] == pytest.approx(low) and seen[2.9] == pytest.approx(low)
    assert seen[3.0] == pytest.approx(restore)
    assert all(a >= b - 1e-9 for a, b in zip(list(seen.values())[:20], list(seen.values())[1:21]))
    # a hold (a given share) is set at once, ramp or not
    w = next(x for x in env.road.vehicles if x is not env.vehicle and x is not v and hasattr(x, "target_speed"))
    env.traffic.start_brake(w, share=1.0)
    assert w.target_speed == pytest.approx(w.speed)
    plain, zero = envs.CrossfusorHighwayEnv(config=FAST), envs.CrossfusorHighwayEnv(config={**FAST, "brake_ramp": 0.0})
    for e in (plain, zero):
        e.reset(seed=3)
        for _ in range(30):
            e.step(np.array([0.0]))
    assert [tuple(x.position) for x in plain.road.vehicles] == [tuple(x.position) for x in zero.road.vehicles]
    with pytest.raises(ValueError, match="brake_ramp"):
        envs.CrossfusorHighwayEnv(config={"brake_ramp": -1.0})
    for bad in (-0.01, float("nan")):
        with pytest.raises(ValueError, match="brake_rate"):
            envs.CrossfusorHighwayEnv(config={"brake_rate": bad})


QUICK = {"vehicles_count": 2, "duration": 2}


def test_the_config_forecast_dict_chooses_the_predictor_and_the_forecast_argument_is_merged_over_it():
    env = gym.make("CrossfusorHighway-v0", config={**QUICK, "forecast": {"predictor": "cv"}})
    assert env.unwrapped.config["forecast"] == {"predictor": "cv"}
    assert env.unwrapped.forecaster.predictor.name == "cv"
    both = gym.make("CrossfusorHighway-v0", config={**QUICK, "forecast": {"predictor": "cv", "num_samples": 2}},
                    forecast={"predictor": "idm"})
    assert both.unwrapped.config["forecast"] == {"predictor": "idm", "num_samples": 2}
    assert both.unwrapped.forecaster.predictor.name == "idm"


def test_forecast_none_turns_the_forecasts_off_from_either_place():
    for env in (gym.make("CrossfusorHighway-v0", config=QUICK, forecast=None),
                gym.make("CrossfusorHighway-v0", config={**QUICK, "forecast": None})):
        assert env.unwrapped.forecaster is None
        assert env.observation_space == envs.ACCObservation(env.unwrapped).space()
        obs, _ = env.reset(seed=0)
        assert obs.shape == (6,)


def test_a_forecast_configured_after_making_takes_effect_at_the_next_reset():
    env = gym.make("CrossfusorHighway-v0", config=QUICK, forecast={"predictor": "cv"})
    env.reset(seed=0)
    env.unwrapped.configure({"forecast": {"predictor": "idm"}})
    env.reset(seed=0)
    assert env.unwrapped.forecaster.predictor.name == "idm"
    env.unwrapped.configure({"forecast": None})
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.forecaster is None and obs.shape == (6,)
    env.unwrapped.configure({"forecast": {"predictor": "cv"}})
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"base", "forecast"} and env.observation_space.contains(obs)
    running = env.unwrapped.forecaster
    env.unwrapped.configure({"forecast": {"predictor": "defer"}})
    env.step(np.array([0.3], dtype=np.float32))
    assert env.unwrapped.forecaster is running  # not within an episode
    _, info = env.reset(seed=3)
    assert env.unwrapped.forecaster.deferred  # the new one, seeded by the reset
    assert info["forecast_seed"] == int(np.random.default_rng(3).integers(2**31 - 1))


def test_an_episode_lasts_the_configured_duration_beyond_the_default_40_s():
    env = gym.make("CrossfusorHighway-v0", config={"vehicles_count": 0, "duration": 41}, forecast=None)
    env.reset(seed=0)
    ends = [any(env.step(np.array([0.33], dtype=np.float32))[2:4]) for _ in range(410)]
    assert not any(ends[:409]) and ends[409]  # 41 s at 10 Hz, not cut at 400 steps
    short = gym.make("CrossfusorHighway-v0", config={"vehicles_count": 0, "duration": 2}, forecast=None)
    short.reset(seed=0)
    assert [short.step(np.array([0.33], dtype=np.float32))[3] for _ in range(20)][-2:] == [False, True]


@pytest.mark.parametrize("config, fragment", [
    ({"vehicle_count": 5}, "config['vehicle_count'] is not a setting; did you mean 'vehicles_count'?"),
    ({"vehicles_count": -5}, "config['vehicles_count'] must be an integer >= 0, got -5"),
    ({"duration": -1}, "config['duration'] must be a number of seconds > 0, got -1"),
    ({"lanes_count": 0}, "config['lanes_count'] must be an integer >= 1, got 0"),
    ({"initial_lane_id": 3}, "config['initial_lane_id'] must be None or a lane 0-2"),
    ({"forecast": {"predictor": "cv", "num_sample": 2}}, "config['forecast']['num_sample'] is not a setting; "
                                                         "did you mean 'num_samples'?"),
    ({"forecast": {"predictor": "cv", "threads": 0}}, "threads must be None (torch's own setting) or an integer >= 1"),
    ({"forecast": "cv"}, "config['forecast'] must be None (no forecasts) or a dict"),
    ({"acc_reward": {"w_speed": -1}}, "acc_reward.w_speed must be >= 0, got -1"),
    ({"acc_reward": {"headway_min": "x"}}, "acc_reward.headway_min must be a finite number, got 'x'"),
    ({"acc_reward": {"headway_mn": 1.0}}, "config['acc_reward']['headway_mn'] is not a setting; did you mean"),
    ({"acc_reward": 5}, "config['acc_reward'] must be a dict of ACCReward fields, got 5"),
    ({"acc_reward": {"standstill_gap": (2.0,)}}, "acc_reward.standstill_gap must be a pair of gaps"),
    ({"acc_reward": {"standstill_gap": (10.0, 2.0)}}, "acc_reward.standstill_gap must be a pair of gaps 0 <= low <= high"),
    ({"forecast": {"predictor": "defer", "refresh_every": 1}}, "refresh_every is not read with predictor='defer'"),
])
def test_an_unknown_key_or_a_bad_value_is_an_error_naming_it(config, fragment):
    from envs.errors import EnvConfigError

    with pytest.raises(EnvConfigError) as made:
        envs.CrossfusorHighwayEnv(config={**QUICK, **config})
    assert fragment in str(made.value)
    env = envs.CrossfusorHighwayEnv(config=QUICK)
    with pytest.raises(EnvConfigError):
        env.configure(config)
    assert env.config["vehicles_count"] == 2 and env.config["forecast"] is None  # left as it was


def test_a_bad_render_mode_is_an_error_naming_the_modes():
    from envs.errors import EnvConfigError

    for make_it in (lambda: gym.make("CrossfusorHighway-v0", render_mode="bogus", forecast=None),
                    lambda: envs.CrossfusorHighwayEnv(render_mode="bogus")):
        with pytest.raises(EnvConfigError, match="render_mode must be None or one of 'human', 'rgb_array', "
                                                 "got 'bogus'"):
            make_it()


def test_step_refuses_an_action_of_another_shape_or_none():
    from envs.errors import ActionError

    env = gym.make("CrossfusorHighway-v0", config=QUICK, forecast=None)
    env.reset(seed=0)
    for bad, fragment in ((np.zeros(3), "got shape (3,)"), (None, "got None"), (np.array([np.nan]), "finite"),
                          ("fast", "got 'fast'")):
        with pytest.raises(ActionError, match=r"must be an array of shape \(1,\)") as refused:
            env.step(bad)
        assert fragment in str(refused.value)
    env.step([0.2])  # a list of the right shape is an action


def test_unseeded_resets_draw_forecast_noise_from_the_envs_generator():
    def first_seed(reset_seed=None, **forecast):
        env = gym.make("CrossfusorHighway-v0", config=QUICK, forecast={"predictor": "defer", **forecast})
        return env.reset(seed=reset_seed)[1]["forecast_seed"]

    assert first_seed() != first_seed()  # unseeded runs: other noise, as they meet other traffic
    assert first_seed(3) == first_seed(3) == int(np.random.default_rng(3).integers(2**31 - 1))
    assert first_seed(seed=7) == first_seed(seed=7)  # a seed in the settings holds too


def test_the_forecaster_runs_torch_under_its_thread_setting_and_puts_the_global_one_back():
    import torch

    from crossfusor.registry import make_predictor

    class ThreadLog(type(make_predictor("cv", None, "cpu"))):
        seen: list[int] = []

        def predict(self, history, num_samples=1, seed=0):
            ThreadLog.seen.append(torch.get_num_threads())
            return super().predict(history, num_samples, seed)

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        for threads, inside in ((1, 1), (None, 2), (2, 2)):
            ThreadLog.seen = []
            env = gym.make("CrossfusorHighway-v0", config=QUICK,
                           forecast={"predictor": ThreadLog(), "threads": threads, "refresh_every": 1})
            env.reset(seed=0)
            env.step(np.array([0.3], dtype=np.float32))
            assert ThreadLog.seen and set(ThreadLog.seen) == {inside}
            assert torch.get_num_threads() == 2  # the caller's own setting, untouched
        wrapped = ForecastObservation(gym.make("highway-fast-v0", config={"vehicles_count": 2}), ThreadLog())
        ThreadLog.seen = []
        wrapped.reset(seed=0)
        assert ThreadLog.seen == [1] and torch.get_num_threads() == 2  # the wrapper's default: one thread
    finally:
        torch.set_num_threads(before)


def test_the_episode_loop_logs_the_state_after_each_action_and_the_one_at_reset():
    from envs.drivers import idm_action
    from envs.episode import run_episode, states_before_actions

    env = gym.make("CrossfusorHighway-v0", config=FAST, forecast={"predictor": "cv"}, render_mode="rgb_array")
    seen = []

    def drive(obs):
        seen.append(float(obs["base"][0]) * 40.0)  # the speed the action is chosen at [m/s]
        return idm_action(env.unwrapped)

    frames: list = []
    log = run_episode(env, drive, seed=0, frames=frames, max_steps=7)
    assert len(log["t"]) == len(log["reward"]) == len(seen) == 7 and not log["crashed"]
    assert len(frames) == 8 and frames[0].ndim == 3  # the reset's frame, then one per action
    assert log["t"] == pytest.approx(np.arange(1, 8) * 0.1)  # after each action
    before = states_before_actions(log)
    assert before["t"][0] == 0.0 and before["t"][1:] == pytest.approx(log["t"][:-1])
    assert before["speed"] == pytest.approx(seen, abs=1e-4)  # what each action was chosen at
    assert log["forecast"][0].shape == (4, 10) and log["samples"][0] is not None
    plain = run_episode(envs.CrossfusorHighwayEnv(config=FAST), lambda obs: np.zeros(1, np.float32), seed=0)
    assert len(plain["t"]) in (100, 101) and plain["samples"][0] is None and plain["history_filled"].max() == 0.0


@pytest.mark.parametrize("module, flags, says", [
    ("envs.demo", ["--steps", "0"], "error: --steps must be at least 1, got 0"),
    ("envs.demo", ["--steps", "20"], "error: episodes too short to score a 5 s forecast: raise --steps"),
    ("envs.demo", ["--refresh-every", "0"], "refresh_every must be an integer >= 1, got 0"),
    ("envs.demo", ["--predictor", "missing.pt"], "missing.pt: no such checkpoint file"),
    ("envs.collect_platoons", ["--brake-rate", "-1"], "error: --brake-rate must be >= 0, got -1.0"),
    ("envs.collect_platoons", ["--episodes", "0"], "error: --episodes must be at least 1, got 0"),
    ("envs.collect_platoons", ["--duration", "0"], "error: --duration must be at least 1, got 0"),
    ("envs.collect_platoons", ["--vehicles", "-1"], "error: --vehicles must be >= 0, got -1"),
])
def test_an_env_command_refuses_a_bad_flag_in_one_line_with_exit_code_2_before_writing(module, flags, says,
                                                                                         tmp_path, capsys):
    import importlib

    out = tmp_path / "out"
    argv = ["--episodes", "1", "--out", str(out / "x.npz" if "collect" in module else out)]
    if module == "envs.demo":
        argv += ["--predictor", "cv", "--samples", "2", "--no-progress"]
    argv += flags  # after the defaults above, so that they win
    assert importlib.import_module(module).main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not out.exists()


def test_collect_refuses_an_output_it_cannot_write_before_collecting(tmp_path, capsys):
    from envs.collect_platoons import main

    (tmp_path / "file").write_text("")
    assert main(["--episodes", "1", "--out", str(tmp_path / "file" / "x.npz"), "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert captured.err.strip().startswith(f"error: --out {tmp_path / 'file' / 'x.npz'}: cannot write under")
    assert "platoons" not in captured.out  # nothing was collected


def test_the_env_forecasts_on_onnx_runtime_as_it_does_in_torch():
    pytest.importorskip("onnxruntime")
    rows = {}
    for runtime in ("torch", "onnx"):
        env = gym.make("CrossfusorHighway-v0", config=QUICK,
                       forecast={"predictor": "crossfusor", "refresh_every": 1, "seed": 3, "runtime": runtime})
        obs, _ = env.reset(seed=0)
        seen = [obs["forecast"]]
        for _ in range(3):
            obs, *_ = env.step(np.array([0.0], dtype=np.float32))
            seen.append(obs["forecast"])
        rows[runtime] = np.array(seen)
    np.testing.assert_allclose(rows["onnx"], rows["torch"], atol=1e-2)
    from envs.errors import EnvConfigError

    with pytest.raises(EnvConfigError, match="runtime must be 'torch' or 'onnx'"):
        gym.make("CrossfusorHighway-v0", config=QUICK, forecast={"predictor": "cv", "runtime": "tvm"})
    with pytest.raises(EnvConfigError, match="runs in torch only"):
        gym.make("CrossfusorHighway-v0", config=QUICK, forecast={"predictor": "cv", "runtime": "onnx"})


def test_the_online_band_stretches_each_fresh_forecast_by_the_egos_own_outcomes():
    """Twin envs, the same traffic and forecast seeds, one with the online band: every forecast
    keeps its mean and is stretched by the band's factor of its step; the band has taken in the
    ego's outcomes, and is kept across episodes."""
    from crossfusor.diffusion.online import stretch
    from envs.drivers import idm_action

    plain = make("crossfusor", num_samples=4, refresh_every=1)
    online = make("crossfusor", num_samples=4, refresh_every=1, online_window=30, online_min=10)
    track = online.unwrapped.forecaster.online
    stretched = 0
    for seed in (0, 1):
        _, a = plain.reset(seed=seed)
        _, b = online.reset(seed=seed)
        for _ in range(100):
            raw, shown = a["forecast_samples"], b["forecast_samples"]
            factor = track.band.factors()
            np.testing.assert_allclose(shown, stretch(raw[None], factor)[0], rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(shown.mean(axis=0), raw.mean(axis=0), atol=1e-4)
            stretched += bool((factor != 1.0).any())
            act = idm_action(plain.unwrapped)
            assert np.array_equal(act, idm_action(online.unwrapped))  # the same ego in both
            *_, ta, tra, a = plain.step(act)
            *_, tb, trb, b = online.step(act)
            if ta or tra:
                assert tb or trb
                break
        if seed == 0:
            first = track.known.copy()
    assert stretched > 50 and (track.known > first).all() and (first > 10).all()  # kept across episodes
    r = track.report([9, 49])
    assert r["outcomes"] == track.known[[9, 49]].tolist() and all(0 <= x <= 1 for x in r["inside_shown"])


@pytest.mark.parametrize("forecast, fragment", [
    ({"predictor": "cv", "online_window": 100}, "online_window: cv gives one forecast, no band to recalibrate"),
    ({"predictor": "crossfusor", "online_window": 0}, "online_window must be None (no online band) or an integer"),
    ({"predictor": "crossfusor", "online_window": 100, "online_min": 5}, "online_min 5 is too few for a 0.9 band"),
    ({"predictor": "crossfusor", "online_window": 100, "num_samples": 1}, "online_window needs num_samples >= 2"),
    ({"predictor": "defer", "online_window": 100}, "online_window is not available with predictor='defer'"),
])
def test_a_bad_online_band_setting_is_an_error_naming_it(forecast, fragment):
    from envs.errors import EnvConfigError

    with pytest.raises(EnvConfigError) as made:
        gym.make("CrossfusorHighway-v0", config=FAST, forecast=forecast)
    assert fragment in str(made.value)


def test_the_online_band_scores_each_fresh_forecast_against_the_egos_own_track():
    """Refreshed every 3rd step (the default), over two episodes: by hand, from the ego's
    positions read off the road after each step and the forecasts as the predictor made them,
    each fresh forecast's outcomes in once, at the moments 0.1-5 s after it, until its episode
    ended; the offline band's hits the same."""
    from crossfusor.diffusion.online import inside
    from envs.drivers import idm_action

    env = make("crossfusor", num_samples=4, online_window=30, online_min=10)
    track = env.unwrapped.forecaster.online
    made, shown = [], track.shown

    def spy(time, position, samples):  # the forecast as the predictor made it
        made.append((time, np.array(samples)))
        return shown(time, position, samples)

    track.shown = spy
    known, hits = np.zeros(50, int), np.zeros(50, int)
    for seed in (4, 5):
        first = len(made)
        env.reset(seed=seed)
        base = env.unwrapped
        times, s = [], []
        for _ in range(60):
            times.append(base.time)
            s.append(base.road.network.get_lane(base.vehicle.lane_index).local_coordinates(base.vehicle.position)[0])
            *_, term, trunc, _ = env.step(idm_action(base))
            if term or trunc:
                break
        times.append(base.time)
        s.append(base.road.network.get_lane(base.vehicle.lane_index).local_coordinates(base.vehicle.position)[0])
        for t0, samples in made[first:]:
            due = t0 + 0.1 * np.arange(1, 51)
            came = due <= times[-1] + 1e-6
            truth = np.where(came, np.interp(due, times, s) - np.interp(t0, times, s), np.nan)
            known += came
            hits += came & inside(samples[None], truth[None], np.ones(50))[0]
        assert 0.3 * len(times) < len(made) - first < 0.4 * len(times) + 1  # a fresh one every 3rd step
    assert track.known.tolist() == known.tolist() and known[0] > known[-1] > 0
    assert track.inside_offline.tolist() == hits.tolist()


def test_the_online_band_starts_a_new_track_on_a_new_road_segment():
    """merge-v1 at its own 1 Hz: the ego's lane position restarts at each road segment, so the
    band's track does too, and within a track the positions it is fed run on, step by step."""
    from envs import ForecastObservation

    env = ForecastObservation(gym.make("merge-v1"), predictor="crossfusor", num_samples=4, online_window=30,
                              online_min=10)
    track = env.forecaster.online
    fed, observe, new_track = [[]], track.observe, track.new_track
    track.observe = lambda time, position: (fed[-1].append((time, position)), observe(time, position))
    track.new_track = lambda: (fed.append([]), new_track())
    env.reset(seed=2)
    segments = [env.unwrapped.vehicle.lane_index[:2]]
    for _ in range(15):
        *_, term, trunc, _ = env.step(1)
        segments.append(env.unwrapped.vehicle.lane_index[:2])
        if term or trunc:
            break
    assert ("a", "b") in segments and ("b", "c") in segments  # the ego crossed into a new segment
    tracks = [t for t in fed if t]
    assert len(tracks) == len(dict.fromkeys(segments))
    for t in tracks:
        steps = np.diff([p for _, p in t])
        assert ((steps > 0) & (steps < 45)).all(), steps  # at most 45 m in a 1 s step
    assert track.known[0] > 0


def test_a_sampler_or_a_sample_count_the_predictor_cannot_take_is_an_env_error_at_make():
    from envs.errors import EnvConfigError

    with pytest.raises(EnvConfigError, match=r"^sampler_steps must be in 1\.\.200, got 5000$"):
        gym.make("CrossfusorHighway-v0", config=QUICK, forecast={"sampler_steps": 5000})
    with pytest.raises(EnvConfigError, match="^num_samples 2: crossfusor-ngsim shares its samples among its 6 "
                                             "members; give 6 or more$"):
        gym.make("CrossfusorHighway-v0", config=QUICK, forecast={"predictor": "crossfusor-ngsim", "num_samples": 2})


def test_fewer_samples_than_the_band_was_fitted_at_warn_at_make():
    """crossfusor-ngsim's pool has its band for the env's sampler (DDIM-1) fitted at 8 samples:
    6 (one a member) warn, 8 do not."""
    ngsim = {"predictor": "crossfusor-ngsim"}
    with pytest.warns(UserWarning, match="num_samples 6: crossfusor-ngsim's 90% band was fitted at 8 samples; fewer"):
        gym.make("CrossfusorHighway-v0", config=QUICK, forecast={**ngsim, "num_samples": 6}).close()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        gym.make("CrossfusorHighway-v0", config=QUICK, forecast={**ngsim, "num_samples": 8}).close()
    assert not [w for w in seen if "band was fitted at" in str(w.message)]


def test_an_unknown_predictor_is_an_env_error_naming_it_and_the_known_names(tmp_path):
    from envs.errors import EnvConfigError

    with pytest.raises(EnvConfigError, match=r"^predictor 'bogus' is neither a known name \(cv, .*crossfusor.*\) "
                                             r"nor a checkpoint file$") as info:
        gym.make("CrossfusorHighway-v0", config=QUICK, forecast={"predictor": "bogus"})
    assert info.value.field == "predictor"
    with pytest.raises(EnvConfigError, match="neither a known name"):
        envs.ForecastObservation(gym.make("highway-fast-v0"), predictor=str(tmp_path / "missing"))
