from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.config import AgentConfig, AgentConfigError
from agents.metrics import episode_metrics, rate_ci, summarise
from crossfusor.errors import ConfigError

FAST = {"vehicles_count": 8, "duration": 5}


def exit_code(main, argv: list[str]) -> int:
    """A command's exit code, whether it returns it or argparse exits with it."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_learn_128_with_the_forecast_extractor(algo, tmp_path):
    from agents.train_acc import build, make_env

    env = make_env("cv", 1, seed=0, config=FAST)
    kwargs = {"n_steps": 64, "batch_size": 32} if algo == "ppo" else {"learning_starts": 32, "batch_size": 32}
    model = build(algo, "cv", env, seed=0, **kwargs)
    model.learn(128)
    model.save(tmp_path / "m")
    obs = env.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 1) and np.all(np.abs(action) <= 1)


def test_with_and_without_forecasts_the_state_branch_is_the_same_network():
    from agents.extractor import ForecastExtractor, StateExtractor
    from agents.train_acc import build, make_env

    with_fc = build("sac", "cv", make_env("cv", 1, seed=0, config=FAST), seed=0).policy.actor
    without = build("sac", "none", make_env("none", 1, seed=0, config=FAST), seed=0).policy.actor
    assert isinstance(with_fc.features_extractor, ForecastExtractor)
    assert isinstance(without.features_extractor, StateExtractor)
    shapes = lambda m: [tuple(p.shape) for p in m.parameters()]  # noqa: E731
    assert shapes(without.features_extractor.base) == shapes(with_fc.features_extractor.base)
    assert shapes(without.latent_pi) == [(64, 64), (64,), (64, 64), (64,)]
    assert shapes(with_fc.latent_pi) == [(64, 128), (64,), (64, 64), (64,)]
    with pytest.raises(ValueError, match="flat Box"):
        StateExtractor(with_fc.observation_space)


def test_metrics_on_hand_made_trajectories():
    n = 100
    const = episode_metrics(np.full(n, 1.5), np.full(n, np.inf), np.zeros(n), np.full(n, 20.0),
                            np.ones(n), crashed=False)
    assert const.mean_headway == 1.5 and const.p5_headway == 1.5 and const.share_headway_below_1s == 0
    assert const.rms_jerk == 0 and const.mean_speed == 20 and math.isinf(const.min_ttc)
    jerky = episode_metrics(np.r_[np.full(50, 0.5), np.full(50, 2.0)], np.r_[np.full(99, 9.0), 2.0],
                            np.tile([3.0, -3.0], 50), np.full(n, 10.0), np.zeros(n), crashed=True)
    assert jerky.rms_jerk == pytest.approx(3.0) and jerky.share_headway_below_1s == 0.5
    assert jerky.min_ttc == 2.0 and jerky.collision
    s = summarise([const, jerky])
    assert s["collision_rate"][0] == 0.5 and s["share_episodes_min_ttc_below_3s"][0] == 0.5
    p, lo, hi = rate_ci(0, 100)
    assert p == 0 and lo == pytest.approx(0, abs=1e-12) and 0.02 < hi < 0.05  # Wilson: a 0/100 rate still has an upper bound


def test_evaluate_idm_same_seed_same_figures(tmp_path):
    from agents.evaluate import run

    a = run("idm", 2, seed=3, forecast=None, config=FAST, progress=False)
    b = run("idm", 2, seed=3, forecast=None, config=FAST, progress=False)
    assert a == b and a[0].steps in (50, 51)  # highway-env sums 0.1 s steps in floats


def test_no_scripted_gaming_driver_beats_idm_on_the_reward():
    from agents.reward_check import DRIVERS, check

    table, gamed = check(1, seed=0, config={"vehicles_count": 8, "duration": 12}, progress=False)
    assert set(table) == set(DRIVERS) and gamed == [], table
    assert table["stand_still"]["mean_speed"] < table["idm"]["mean_speed"]


def test_the_ego_stops_rather_than_reverses_under_full_braking():
    from envs.highway import CrossfusorHighwayEnv

    env = CrossfusorHighwayEnv(config=FAST)
    env.reset(seed=0)
    speeds = [env.step(np.array([-1.0], dtype=np.float32))[4]["speed"] for _ in range(50)]
    assert min(speeds) >= 0 and speeds[-1] == 0


def test_an_agent_meets_the_observations_it_was_trained_on(tmp_path):
    from agents.evaluate import load_driver, make_eval_env, trained_forecast
    from agents.train_acc import build, make_env

    model = build("sac", "cv", make_env("cv", 1, seed=0, config=FAST), seed=0)
    model.save(tmp_path / "agent")
    with pytest.raises(ConfigError, match="no train_acc.json"):
        trained_forecast(str(tmp_path / "agent.zip"))
    AgentConfig(forecast="cv").save(tmp_path / "train_acc.json")
    assert trained_forecast(str(tmp_path / "agent.zip")) == "cv"
    with pytest.raises(ConfigError, match="trained on observations"):
        load_driver(str(tmp_path / "agent.zip"), make_eval_env(None, FAST))


EVERY_SETTING = AgentConfig(forecast="cv", algo="td3", timesteps=40, seed=3, n_envs=1, eval_every=1000,
                            eval_episodes=2, net_arch=(32, 16), action_smoothing=0.6, speed_cap=20.0,
                            ttc_features=True, brake_headroom=1.5, hard_starts=0.5, hard_start_mix=(1.0, 1.0, 4.0),
                            reward={"w_impact": 5.0}, demos=90, brake_ramp=3.0, forecast_leader=True)


def test_an_agent_config_comes_back_equal_from_its_file(tmp_path):
    EVERY_SETTING.save(tmp_path / "train_acc.json")
    assert AgentConfig.for_agent(tmp_path) == EVERY_SETTING  # a run folder
    assert AgentConfig.for_agent(tmp_path / "best_model.zip") == EVERY_SETTING  # a zip in it
    assert AgentConfig.for_agent(tmp_path) != AgentConfig()
    EVERY_SETTING.save(tmp_path / "shipped.json", provenance={"selected_by": "a rule"})
    record = json.loads((tmp_path / "shipped.json").read_text())
    assert record["provenance"] == {"selected_by": "a rule"} and record["net_arch"] == [32, 16]
    assert AgentConfig.for_agent(tmp_path / "shipped.zip") == EVERY_SETTING  # the JSON of its name first


@pytest.mark.parametrize("name, value", [("action_smoothing", 1.0), ("speed_cap", -3.0), ("hard_starts", 2.0),
                                         ("hard_start_mix", (1.0, 1.0)), ("net_arch", (64, 0)),
                                         ("forecast", "oracle"), ("brake_ramp", float("nan")), ("demos", -1)])
def test_a_bad_agent_config_value_raises_naming_the_field_and_value(name, value, tmp_path):
    with pytest.raises(AgentConfigError, match=rf"^{name} must be .*, got") as caught:
        AgentConfig(**{name: value})
    assert caught.value.field == name and repr(value) in str(caught.value)
    record = AgentConfig().to_json() | {name: value}
    (tmp_path / "train_acc.json").write_text(json.dumps(record, allow_nan=True))
    with pytest.raises(ConfigError, match=f"train_acc.json: {name} must be"):
        AgentConfig.for_agent(tmp_path)


def test_an_agent_config_file_must_hold_every_field_and_no_other(tmp_path):
    record = AgentConfig().to_json()
    (tmp_path / "train_acc.json").write_text(json.dumps({k: v for k, v in record.items() if k != "algo"}))
    with pytest.raises(ConfigError, match="algo is missing"):
        AgentConfig.for_agent(tmp_path)
    (tmp_path / "train_acc.json").write_text(json.dumps(record | {"speed_cp": 20}))
    with pytest.raises(ConfigError, match="speed_cp is not an agent setting; did you mean 'speed_cap'"):
        AgentConfig.for_agent(tmp_path)
    with pytest.raises(AgentConfigError, match="demos needs an off-policy algorithm"):
        AgentConfig(algo="ppo", demos=10)
    with pytest.raises(AgentConfigError, match="forecast_leader needs a forecast and n_envs 1"):
        AgentConfig(forecast="none", forecast_leader=True)


def test_the_env_configs_of_training_and_its_evaluation():
    car = {"action_smoothing": 0.6, "speed_cap": 20.0, "ttc_features": True,
           "action": {"acceleration_range": [-7.5, 3.0]}, "max_brake": 6.0}
    evaluation = car | {"brake_ramp": 3.0, "acc_reward": {"w_impact": 5.0}}
    assert EVERY_SETTING.car_config() == car  # what the agent drives with wherever it drives
    assert EVERY_SETTING.env_config() == evaluation  # model selection sees the plain start
    assert EVERY_SETTING.env_config(training=True) == evaluation | {"hard_start_rate": 0.5,
                                                                    "hard_start_mix": (1.0, 1.0, 4.0)}
    plain = AgentConfig(action_smoothing=0.6, hard_starts=0.3)
    assert plain.env_config(training=True) == {"action_smoothing": 0.6, "speed_cap": None, "ttc_features": False,
                                               "hard_start_rate": 0.3}  # the env's default reward and traffic
    assert EVERY_SETTING.forecast_options() == {"forecast_leader": True} and plain.forecast_options() == {}


def test_an_agent_drives_evaluation_on_the_car_and_observation_it_was_trained_with(tmp_path, capsys, monkeypatch):
    from agents import evaluate, train_acc

    out = tmp_path / "agent"
    assert train_acc.main(["--forecast", "cv", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                           "--action-smoothing", "0.6", "--speed-cap", "20", "--ttc-features", "--forecast-leader",
                           "--hard-starts", "1.0", "--hard-start-mix", "1,1,4", "--no-progress",
                           "--out", str(out)]) == 0
    agent = str(out / "final_model.zip")
    assert AgentConfig.for_agent(out) == AgentConfig(forecast="cv", timesteps=40, eval_every=1000,
                                                     action_smoothing=0.6, speed_cap=20.0, ttc_features=True,
                                                     forecast_leader=True, hard_starts=1.0,
                                                     hard_start_mix=(1.0, 1.0, 4.0))
    env = evaluate.make_agent_env(agent, {"predictor": "cv"})
    env.reset(seed=0)
    base = env.unwrapped
    assert (base.vehicle.smoothing, base.vehicle.speed_cap, base.config["hard_start_rate"]) == (0.6, 20.0, 0.0)
    assert env.observation_space["base"].shape == (8,) and base.forecaster.forecast_leader is True
    assert evaluate.load_agent_for(agent, env).observation_space == env.observation_space
    env.close()
    record, table = _evaluated_and_tabled(agent, tmp_path, capsys, monkeypatch)
    assert (record["action_smoothing"], record["speed_cap"], record["ttc_features"]) == (0.6, 20.0, True)
    assert ("**SAC, forecast cv (the leader forecast too), actuator lag 0.6, speed cap 20 m/s, TTC features, "
            "hard starts 1 (jam, open, close 1:1:4) in training** (all)") in table
    for extra, expect in ((["--speed-cap", "30"], 30.0), (["--speed-cap", "off"], None)):
        js = tmp_path / "eval.json"  # an explicit flag overrides the agent's own; off drives without one
        assert evaluate.main(["--agent", agent, "--episodes", "1", "--duration", "2", "--no-progress",
                              "--json", str(js), *extra]) == 0
        assert json.loads(js.read_text())["speed_cap"] == expect
    with pytest.raises(ConfigError, match="trained on observations"):  # the 6-entry env refuses it
        evaluate.load_driver(agent, evaluate.make_eval_env({"predictor": "cv"}, FAST))


def test_idm_drives_the_default_car_unless_told_otherwise(tmp_path):
    from agents import evaluate

    assert evaluate.trained_config("idm") == {"action_smoothing": 0.0, "speed_cap": None, "ttc_features": False}
    for extra, expect in (([], 0.0), (["--action-smoothing", "0.6"], 0.6)):
        js = tmp_path / "eval.json"
        assert evaluate.main(["--agent", "idm", "--episodes", "1", "--duration", "2", "--no-progress",
                              "--json", str(js), *extra]) == 0
        assert json.loads(js.read_text())["action_smoothing"] == expect


def test_every_training_evaluation_meets_the_same_traffic(tmp_path):
    from agents.train_acc import SameTrafficEvalCallback, build, make_env

    config = {"vehicles_count": 8, "duration": 3}
    model = build("sac", "none", make_env("none", 1, seed=0, config=config), seed=0, learning_starts=10_000)
    callback = SameTrafficEvalCallback(make_env("none", 1, seed=5, config=config), eval_seed=5,
                                       eval_freq=15, n_eval_episodes=2, log_path=str(tmp_path))
    model.learn(45, callback=callback)  # no gradient step yet: the same policy three times
    results = np.load(tmp_path / "evaluations.npz")["results"]
    assert results.shape == (3, 2) and np.all(results == results[0])
    assert results[0, 0] != results[0, 1]  # two different episodes within one evaluation


def _evaluated_and_tabled(agent: str, tmp_path, capsys, monkeypatch) -> tuple[dict, str]:
    """`agents.evaluate --json` of `agent` on one 2 s episode, and what acc_table prints of it."""
    from agents import evaluate

    js = tmp_path / "eval.json"
    assert evaluate.main(["--agent", agent, "--episodes", "1", "--duration", "2", "--no-progress",
                          "--json", str(js)]) == 0
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import acc_table

    capsys.readouterr()
    acc_table.main([str(js)])
    return json.loads(js.read_text()), capsys.readouterr().out


def test_brake_headroom_an_agent_trained_with_comes_back_in_its_car_and_its_table(tmp_path, capsys,
                                                                                  monkeypatch):
    from agents import evaluate, train_acc

    out = tmp_path / "agent"
    assert train_acc.main(["--forecast", "none", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                           "--brake-headroom", "1.5", "--no-progress", "--out", str(out)]) == 0
    agent = str(out / "final_model.zip")
    env = evaluate.make_agent_env(agent, None)
    assert env.unwrapped.config["action"]["acceleration_range"] == [-7.5, 3.0]
    assert env.unwrapped.config["action"]["longitudinal"] is True  # merged into the env's own action config
    env.close()
    r, printed = _evaluated_and_tabled(agent, tmp_path, capsys, monkeypatch)
    assert r["brake_headroom"] == 1.5
    assert "**SAC, forecast none, brake headroom 1.5 m/s^2** (all)" in printed


def test_a_training_reward_is_used_in_training_recorded_and_checked(tmp_path, capsys, monkeypatch):
    import json

    from agents import train_acc

    out = tmp_path / "agent"
    assert train_acc.main(["--forecast", "none", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                           "--reward", "w_impact=5", "--reward", "impact_speed_scale=8", "--no-progress",
                           "--out", str(out)]) == 0
    config = AgentConfig.for_agent(out)
    assert config.reward == {"w_impact": 5.0, "impact_speed_scale": 8.0}
    env = train_acc.make_env("none", 1, 0, config.env_config(training=True))
    assert env.get_attr("reward_config")[0].w_impact == 5.0
    from agents import evaluate

    js = tmp_path / "eval.json"
    assert evaluate.main(["--agent", str(out / "final_model.zip"), "--episodes", "1", "--duration", "2",
                          "--no-progress", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["trained_reward"] == {"w_impact": 5.0, "impact_speed_scale": 8.0}
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import acc_table

    capsys.readouterr()
    acc_table.main([str(js)])
    assert "trained on reward w_impact=5, impact_speed_scale=8** (all)" in capsys.readouterr().out
    for bad, says in (("w_fun=1", "--reward is not an ACCReward: unknown ACCReward key"), ("w_impact", "KEY=VALUE"),
                      ("w_impact=-1", "w_impact must be >= 0")):
        assert exit_code(train_acc.main, ["--forecast", "none", "--reward", bad, "--out", str(tmp_path / "bad")]) == 2
        assert says in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()  # refused before anything is written


def test_idm_demonstrations_enter_the_replay_buffer_as_sb3_would_store_them(monkeypatch):
    from agents import train_acc
    from envs.drivers import idm_action

    commanded = []
    monkeypatch.setattr(train_acc, "idm_action", lambda env: commanded.append(idm_action(env)) or commanded[-1])
    venv = train_acc.make_env("cv", 1, seed=3, config={**FAST, **train_acc.DEMO_CONFIG})
    model = train_acc.build("sac", "cv", train_acc.make_env("cv", 1, seed=0, config=FAST), seed=0)
    counts = train_acc.add_demonstrations(model, venv, 100, progress=False)
    buf = model.replay_buffer
    assert buf.pos == 100 and counts["steps"] == 100
    np.testing.assert_array_equal(buf.actions[:100, 0], np.array(commanded))  # what IDM commanded
    assert np.any(np.array(commanded) < -0.9)  # an emergency: IDM brakes near -6 m/s^2
    ends = np.flatnonzero(buf.dones[:100, 0] + buf.timeouts[:100, 0])
    assert counts["episodes"] == len(ends) >= 1 and counts["crashed"] == 0  # 8 s episodes; IDM survives
    assert counts["close_starts"] == len(ends)  # every finished episode began close behind a braking leader
    assert buf.timeouts[ends[0], 0] == 1 and buf.dones[ends[0], 0] == 1  # a time-out, bootstrapped by SAC
    for key in buf.observations:  # one transition's next observation is the next one's observation ...
        steps = np.setdiff1d(np.arange(99), ends)
        np.testing.assert_array_equal(buf.next_observations[key][steps], buf.observations[key][steps + 1])
    state = buf.next_observations["base"][ends[0], 0]  # ... except at an episode's end: its last one
    assert not np.array_equal(state, buf.observations["base"][ends[0] + 1, 0])
    with pytest.raises(ValueError, match="one env"):
        train_acc.add_demonstrations(model, train_acc.make_env("none", 2, seed=0, config=FAST), 1)


def test_demonstrations_are_recorded_and_refused_for_ppo(tmp_path, capsys, monkeypatch):
    import json

    from agents import evaluate, train_acc

    out = tmp_path / "agent"
    assert train_acc.main(["--forecast", "none", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                           "--demos", "90", "--no-progress", "--out", str(out)]) == 0
    assert AgentConfig.for_agent(out).demos == 90
    counts = json.loads((out / "demos.json").read_text())
    assert counts["steps"] == 90 and counts["episodes"] == 1 and counts["crashed"] == 0
    printed = capsys.readouterr().out
    assert "IDM demonstrations: 90 steps, 1 episodes finished" in printed
    js = tmp_path / "eval.json"
    assert evaluate.main(["--agent", str(out / "final_model.zip"), "--episodes", "1", "--duration", "2",
                          "--no-progress", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["trained_demos"] == 90
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import acc_table

    capsys.readouterr()
    acc_table.main([str(js)])
    assert "**SAC, forecast none, 90 IDM demonstration steps** (all)" in capsys.readouterr().out
    for algo, n, says in (("ppo", "10", "--demos needs an off-policy algorithm"),
                          ("sac", "-1", "--demos must be a number of steps >= 0, got -1")):
        assert train_acc.main(["--algo", algo, "--forecast", "none", "--demos", n, "--out", str(tmp_path / "bad")]) == 2
        assert says in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_demo_on_one_short_episode_with_the_shipped_agent(tmp_path, capsys):
    import json

    from agents.demo import main
    from agents.evaluate import trained_config

    assert main(["--episodes", "1", "--duration", "4", "--seed", "0", "--out", str(tmp_path),
                 "--json", str(tmp_path / "d.json"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "IDM ego" in out and "5th pct headway" in out
    assert (tmp_path / "acc_episode.png").stat().st_size > 10_000
    rows = json.loads((tmp_path / "d.json").read_text())["summary"]
    own = trained_config("pretrained")  # a lag or set speed: then IDM also drives on that actuator
    lagged = own["action_smoothing"] > 0 or own["speed_cap"] is not None
    assert len(rows) == (3 if lagged else 2) and ("IDM ego, same actuator (" in out) == lagged
    assert all(0 <= r["collision_rate"][0] <= 1 for r in rows.values())
    assert all(r["mean_speed"][0] > 0 for r in rows.values())


def test_permutation_importance_finds_the_one_feature_a_policy_reads():
    from agents.sensitivity import groups, importance

    class ReadsGapAt2s:  # acts on forecast row 2 (gap) at horizon index 3 only
        def predict(self, obs, deterministic=True):
            return np.tanh(obs["forecast"][:, [2 * 10 + 3]] / 50.0), None

    rng = np.random.default_rng(0)
    obs = {"base": rng.uniform(0, 1, (200, 6)).astype(np.float32),
           "forecast": rng.uniform(0, 100, (200, 40)).astype(np.float32)}
    names = groups(obs, 10)
    default_map = {"acceleration_range": (-6.0, 3.0), "max_brake": None}
    imp = importance(ReadsGapAt2s(), obs, np.arange(200), names, default_map, repeats=2, seed=0)
    touched = {"forecast row: gap", "forecast horizon 3", "cell 2 3"}
    assert all(imp[n] > 0.5 for n in touched)
    assert all(imp[n] == 0.0 for n in names if n not in touched)

    class BrakesHardestByGap(ReadsGapAt2s):  # always beyond the brake limit, by how much the gap says
        def predict(self, obs, deterministic=True):
            return -1.0 + 0.1 * (obs["forecast"][:, [2 * 10 + 3]] / 100.0), None

    headroom = {"acceleration_range": (-7.5, 3.0), "max_brake": 6.0}  # every command above is -6 at the wheels
    assert importance(BrakesHardestByGap(), obs, np.arange(200), names, headroom, 2, 0)["cell 2 3"] == 0.0
    assert importance(BrakesHardestByGap(), obs, np.arange(200), names, default_map, 2, 0)["cell 2 3"] > 0.05
    ttc = {"base": rng.uniform(0, 1, (200, 8)).astype(np.float32), "forecast": obs["forecast"]}
    assert {"base: time headway", "base: inverse TTC"} <= set(groups(ttc, 10))  # ttc_features: none left out
    with pytest.raises(ValueError, match="a base observation of 7 features"):
        groups({"base": ttc["base"][:, :7], "forecast": obs["forecast"]}, 10)


def test_forecast_shield_brakes_like_idm_only_when_the_forecast_gap_is_short():
    from agents.evaluate import ForecastShield, make_eval_env
    from envs.drivers import idm_action

    env = make_eval_env({"predictor": "cv", "seed": 0}, FAST)
    obs, _ = env.reset(seed=0)
    throttle = lambda obs: np.array([1.0], dtype=np.float32)  # noqa: E731
    always, never = ForecastShield(throttle, env, min_gap=1e6), ForecastShield(throttle, env, min_gap=-1e6)
    for _ in range(5):
        a_always, a_never = always(obs), never(obs)
        assert a_never[0] == 1.0
        assert a_always[0] == pytest.approx(min(1.0, float(idm_action(env.unwrapped)[0])))
        obs, *_ = env.step(a_always)
    assert (always.interventions, never.interventions, always.steps) == (5, 0, 5)
    with pytest.raises(ConfigError, match="needs an agent that sees forecasts"):
        ForecastShield(throttle, make_eval_env(None, FAST))


def test_emergency_brake_acts_only_below_its_time_to_collision_for_any_driver(tmp_path):
    import json

    from agents import evaluate
    from agents.evaluate import TTCShield, make_eval_env
    from envs.drivers import idm_action
    from envs.reward import time_to_collision

    env = make_eval_env(None, FAST)  # no forecasts: the emergency brake does not need them
    obs, _ = env.reset(seed=0)
    throttle = lambda obs: np.array([1.0], dtype=np.float32)  # noqa: E731
    aeb = TTCShield(throttle, env, ttc=4.0)
    acted = 0
    for _ in range(60):
        s = env.unwrapped.acc_state()
        ttc = time_to_collision(s["gap"], s["speed"], s["leader_speed"]) if s["has_leader"] else np.inf
        a = aeb(obs)
        expect = min(1.0, float(idm_action(env.unwrapped)[0])) if ttc < 4.0 else 1.0
        assert a[0] == pytest.approx(expect)
        acted += ttc < 4.0
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    assert acted > 0 and aeb.interventions == acted  # full throttle closes in on the leader: it did act
    with pytest.raises(ConfigError, match="> 0 s"):
        TTCShield(throttle, env, ttc=0.0)
    js = tmp_path / "aeb.json"
    assert evaluate.main(["--agent", "idm", "--episodes", "1", "--duration", "2", "--aeb", "3", "--no-progress",
                          "--json", str(js)]) == 0
    shield = json.loads(js.read_text())["shield"]
    assert shield["ttc"] == 3.0 and shield["steps"] == 20
    assert evaluate.shield_label(shield).startswith("emergency brake (TTC < 3 s; took over ")
    assert evaluate.shield_label({"min_gap": 2.0, "horizon_s": 1.0, "interventions": 1, "steps": 9}) == \
        "shield (gap at 1 s < 2 m; took over 1 of 9 steps)"
    assert evaluate.main(["--agent", "idm", "--episodes", "1", "--shield", "2", "--aeb", "3"]) == 2


def test_ship_agent_scores_no_forecast_runs_and_ships_nothing_when_asked(tmp_path, monkeypatch, capsys):
    from agents import train_acc

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import ship_agent

    out = tmp_path / "none-s0"
    assert train_acc.main(["--forecast", "none", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                           "--no-progress", "--out", str(out)]) == 0
    monkeypatch.setattr(ship_agent, "VAL_EPISODES", 1)
    monkeypatch.setattr(ship_agent, "PRETRAINED", tmp_path / "pretrained" / "agent.zip")
    assert ship_agent.main([str(out / "final_model.zip")], score_only=True) == 0
    assert "nothing shipped" in capsys.readouterr().out
    assert not (tmp_path / "pretrained").exists()


def test_ship_agent_ships_the_fewest_collisions_first_with_what_made_it(tmp_path, monkeypatch, capsys):
    import json

    from agents import train_acc
    from agents.metrics import EpisodeMetrics

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import ship_agent

    for name, extra in (("fast", []), ("safe", ["--brake-headroom", "1.5", "--demos", "20"])):
        assert train_acc.main(["--forecast", "none", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                               "--no-progress", "--out", str(tmp_path / name), *extra]) == 0

    def fake_run(agent, episodes, seed, forecast, progress=True):  # "fast" earns more but collides once
        crash = "fast" in agent
        return [EpisodeMetrics(collision=crash and i == 0, mean_headway=2.0, p5_headway=1.5,
                               share_headway_below_1s=0.0, min_ttc=5.0, rms_jerk=1.0, mean_speed=20.0,
                               mean_reward=0.7 if crash else 0.6, steps=10) for i in range(episodes)]

    monkeypatch.setattr(ship_agent, "run", fake_run)
    monkeypatch.setattr(ship_agent, "PRETRAINED", tmp_path / "pretrained" / "agent.zip")
    zips = [str(tmp_path / name / "final_model.zip") for name in ("fast", "safe")]
    assert ship_agent.main(zips, val_episodes=50) == 0
    assert "fast/final_model.zip: mean reward 0.7000, 1 collisions on validation episodes 50-99" \
        in capsys.readouterr().out
    shipped = json.loads((tmp_path / "pretrained" / "agent.json").read_text())
    assert shipped["brake_headroom"] == 1.5 and shipped["demos"] == 20  # the safe one, and how it was made
    assert AgentConfig.for_agent(tmp_path / "pretrained" / "agent.zip") == AgentConfig.for_agent(tmp_path / "safe")
    assert "--brake-headroom 1.5 --demos 20 " in shipped["provenance"]["command"]
    assert shipped["provenance"]["selected_by"].startswith("fewest collisions, then highest mean reward per step, on "
                                             "validation episodes 50-99")
    with pytest.raises(ConfigError, match="--val-episodes must be 1-50"):
        ship_agent.main(zips, val_episodes=51)  # seeds from 100 on are test episodes


def test_demo_with_the_emergency_brake_says_how_often_it_acted(tmp_path, capsys):
    import json

    from agents.demo import main

    assert main(["--episodes", "1", "--duration", "3", "--seed", "0", "--out", str(tmp_path), "--aeb", "60",
                 "--json", str(tmp_path / "d.json"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    d = json.loads((tmp_path / "d.json").read_text())
    assert d["shield"]["ttc"] == 60 and d["shield"]["steps"] == 30  # 3 s at 10 Hz, every step guarded
    assert 0 <= d["shield"]["interventions"] <= 30
    assert "shipped agent (crossfusor forecasts) + emergency brake" in d["summary"]
    assert f"took over {d['shield']['interventions']} of 30 steps" in out


def test_demo_drives_an_mpc_beside_the_agent_on_its_car(tmp_path, capsys):
    import json

    from agents.demo import main

    assert main(["--episodes", "1", "--duration", "2", "--seed", "0", "--out", str(tmp_path), "--mpc",
                 "constant-speed", "--json", str(tmp_path / "d.json"), "--no-progress"]) == 0
    rows = json.loads((tmp_path / "d.json").read_text())["summary"]
    assert "MPC, constant-speed leader" in rows and len(rows) == 4  # agent, IDM, lagged IDM, MPC
    assert "| MPC, constant-speed leader |" in capsys.readouterr().out.splitlines()[2]
    assert (tmp_path / "acc_episode.png").stat().st_size > 10_000


def _evaluation_json(path: Path, jerks: list[float], collisions: list[bool], seed: int = 200) -> str:
    episodes = [{"collision": c, "mean_headway": 2.0, "p5_headway": math.inf if i == 0 else 1.5,
                 "share_headway_below_1s": 0.0, "min_ttc": 2.0 if c else 9.0, "rms_jerk": j, "mean_speed": 20.0,
                 "mean_reward": 0.7, "steps": 400} for i, (j, c) in enumerate(zip(jerks, collisions))]
    path.write_text(json.dumps({"agent": "x.zip", "forecast": "none", "seed": seed, "duration": None,
                                "episodes": episodes}))
    return str(path)


def test_a_forecast_swapped_at_evaluation_is_labelled_apart_from_agents_trained_on_it(tmp_path, capsys, monkeypatch):
    from agents import evaluate

    js = tmp_path / "swap.json"
    assert evaluate.main(["--agent", "pretrained", "--forecast", "cv", "--episodes", "1", "--duration", "2",
                          "--no-progress", "--json", str(js)]) == 0
    r = json.loads(js.read_text())
    assert (r["forecast"], r["trained_forecast"]) == ("cv", "crossfusor")
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import acc_table

    capsys.readouterr()
    acc_table.main([str(js)])
    out = capsys.readouterr().out
    assert "**SAC trained on crossfusor forecasts, driven with cv, actuator lag 0.6" in out
    assert "SAC, forecast cv" not in out
    assert "trained on reward w_impact=10, 5000 IDM" in out  # the shipped JSON's whole reward, as overrides


def test_brake_ramp_is_traffic_for_training_and_a_choice_of_evaluation(tmp_path, capsys, monkeypatch):
    import json

    from agents import evaluate, train_acc

    out = tmp_path / "agent"
    assert train_acc.main(["--forecast", "none", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                           "--brake-ramp", "3", "--no-progress", "--out", str(out)]) == 0
    agent = str(out / "final_model.zip")
    assert AgentConfig.for_agent(out).brake_ramp == 3.0
    assert "brake_ramp" not in evaluate.trained_config(agent)  # the evaluator picks the traffic
    files = {}
    for ramp in ("0", "2"):
        files[ramp] = tmp_path / f"eval{ramp}.json"
        assert evaluate.main(["--agent", agent, "--episodes", "1", "--duration", "2", "--no-progress",
                              "--brake-ramp", ramp, "--json", str(files[ramp])]) == 0
        r = json.loads(files[ramp].read_text())
        assert r["brake_ramp"] == float(ramp) and r["trained_brake_ramp"] == 3.0
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import acc_table

    capsys.readouterr()
    acc_table.main([str(files["0"]), str(files["2"])])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| **")]
    assert len(rows) == 2 and all("trained on brakes ramped over 3 s" in r for r in rows)
    assert sum("traffic: brakes ramped over 2 s" in r for r in rows) == 1
    assert evaluate.main(["--agent", "idm", "--brake-ramp", "-1"]) == 2


@pytest.mark.parametrize("flags, fragment", [
    (["--n-envs", "0"], "--n-envs must be at least 1, got 0"),
    (["--net-arch", "64,x"], "--net-arch must be hidden layer sizes >= 1, comma-separated (e.g. 64,64), got '64,x'"),
    (["--net-arch", "64,0"], "--net-arch must be hidden layer sizes >= 1"),
    (["--action-smoothing", "1.5"], "--action-smoothing must be in [0, 1) (0.6 at 10 Hz: a 0.2 s lag), got 1.5"),
    (["--hard-starts", "2"], "--hard-starts must be a share in [0, 1], got 2.0"),
    (["--timesteps", "-5"], "--timesteps must be at least 1, got -5"),
    (["--eval-every", "0"], "--eval-every must be at least 1 timestep, got 0"),
    (["--eval-episodes", "0"], "--eval-episodes must be at least 1, got 0"),
    (["--speed-cap", "-3"], "--speed-cap must be a set speed > 0 m/s, got -3.0"),
    (["--brake-headroom", "-1"], "--brake-headroom must be >= 0 m/s^2, got -1.0"),
    (["--brake-ramp", "nan"], "--brake-ramp must be >= 0 s, got nan"),
    (["--algo", "ppo", "--demos", "10"], "--demos needs an off-policy algorithm (sac, td3)"),
    (["--forecast-leader", "--n-envs", "2"], "--forecast-leader needs a forecast and n_envs 1"),
    (["--reward", "w_fun=1"], "--reward is not an ACCReward: unknown ACCReward key"),
    (["--hard-start-mix", "1,1"], "--hard-start-mix must be three weights >= 0 (jam, open, close)"),
    (["--device", "bogus"], "--device must be auto, cpu, cuda or cuda:N, got 'bogus'"),
])
def test_train_acc_refuses_a_bad_flag_in_one_line_with_exit_code_2_before_writing(tmp_path, capsys, flags,
                                                                                    fragment):
    from agents import train_acc

    out = tmp_path / "run"
    short = ["--timesteps", "8", "--eval-every", "1000", "--eval-episodes", "1"]  # a short run, were it to start
    assert train_acc.main(["--forecast", "cv", *short, *flags, "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1 and err.startswith("error: "), err
    assert not out.exists()  # train_acc.json included


@pytest.mark.parametrize("flags, fragment", [
    (["--episodes", "0"], "--episodes must be at least 1, got 0"),
    (["--speed-cap", "-3"], "--speed-cap must be a set speed > 0 m/s or off, got -3"),
    (["--speed-cap", "nan"], "--speed-cap must be a set speed > 0 m/s or off, got nan"),
    (["--duration", "0"], "--duration must be at least 1 s, got 0"),
    (["--action-smoothing", "1.5"], "--action-smoothing must be in [0, 1), got 1.5"),
    (["--brake-ramp", "-1"], "--brake-ramp must be >= 0 s, got -1"),
    (["--aeb", "0"], "--aeb needs a time to collision > 0 s, got 0"),
    (["--shield", "2", "--aeb", "3"], "--shield and --aeb are two safety layers: pass one"),
    (["--agent", "{tmp}/gone.zip", "--forecast", "none"], "gone.zip: no such agent file"),
])
def test_evaluate_refuses_a_bad_flag_in_one_line_with_exit_code_2_before_writing(tmp_path, capsys, flags,
                                                                                   fragment):
    from agents import evaluate

    AgentConfig(forecast="none").save(tmp_path / "train_acc.json")
    out = tmp_path / "out" / "eval.json"
    flags = [f.format(tmp=tmp_path) for f in flags]
    assert evaluate.main(["--agent", "idm", "--episodes", "1", "--duration", "1", *flags, "--no-progress",
                          "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1, err
    assert not out.parent.exists()


def test_a_run_shorter_than_the_evaluation_interval_says_it_made_no_best_model(tmp_path, capsys):
    from agents import train_acc

    out = tmp_path / "agent"
    assert train_acc.main(["--forecast", "none", "--timesteps", "40", "--eval-every", "1000", "--seed", "0",
                           "--no-progress", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert (out / "final_model.zip").is_file() and not (out / "best_model.zip").exists()
    assert "and the best evaluated model" not in printed
    assert (f"no evaluation fell within --timesteps 40 (one every --eval-every 1000), so this run made no "
            f"best_model.zip: evaluate {out / 'final_model.zip'}") in printed


def _doctored_agent(tmp_path: Path, name: str, data: dict | None = None,
                    members: dict[str, bytes] | None = None) -> Path:
    """A copy of the shipped agent (and its JSON) with `data` entries set in its
    data JSON and zip `members` replaced."""
    import shutil
    import zipfile

    from agents.evaluate import PRETRAINED

    made = tmp_path / f"{name}.zip"
    with zipfile.ZipFile(PRETRAINED) as src, zipfile.ZipFile(made, "w") as dst:
        for item in src.namelist():
            body = src.read(item)
            if item == "data" and data:
                body = json.dumps({**json.loads(body), **data}).encode()
            dst.writestr(item, (members or {}).get(item, body))
    shutil.copy(PRETRAINED.with_suffix(".json"), made.with_suffix(".json"))
    return made


def _payload(target: Path) -> dict:
    """An SB3 ``:serialized:`` entry whose unpickling creates `target`."""
    import base64
    import pickle

    class Payload:
        def __reduce__(self):
            return (open, (str(target), "w"))

    return {":type:": "<class 'int'>", ":serialized:": base64.b64encode(pickle.dumps(Payload())).decode()}


def test_an_agent_zip_with_a_pickled_payload_is_refused_naming_the_entry_and_runs_nothing(tmp_path, capsys):
    from agents import evaluate

    made = tmp_path / "made-by-the-payload"
    evil = _doctored_agent(tmp_path, "evil", data={"evil_entry": _payload(made)})
    js = tmp_path / "eval.json"
    assert evaluate.main(["--agent", str(evil), "--episodes", "1", "--duration", "1", "--no-progress",
                          "--json", str(js)]) == 2
    err = capsys.readouterr().err
    assert "evil.zip: refused: its data holds pickled entries that could run code and that this project " \
           "does not replace: 'evil_entry'" in err and len(err.strip().splitlines()) == 1
    assert not made.exists() and not js.exists()


def test_an_agent_loads_by_its_recorded_algorithm_without_unpickling_its_entries(tmp_path):
    import torch
    from stable_baselines3 import SAC

    from agents.evaluate import PRETRAINED, load_agent
    from crossfusor.errors import CheckpointError

    made = tmp_path / "made-by-the-payload"
    # the entries SB3 would unpickle, each replaced here by what the driving needs
    doctored = _doctored_agent(tmp_path, "doctored", data={k: _payload(made) for k in (
        "policy_class", "policy_kwargs", "observation_space", "action_space", "lr_schedule",
        "replay_buffer_class", "train_freq", "_last_obs")})
    model, shipped = load_agent(doctored), SAC.load(PRETRAINED, device="cpu")
    assert not made.exists()
    assert type(model) is SAC and model.observation_space == shipped.observation_space
    for name, tensor in shipped.policy.state_dict().items():
        assert torch.equal(tensor, model.policy.state_dict()[name]), name
    meta = json.loads(doctored.with_suffix(".json").read_text())
    doctored.with_suffix(".json").write_text(json.dumps({**meta, "algo": "td3"}))
    with pytest.raises(CheckpointError, match="not a TD3 agent"):  # the algorithm comes from the JSON only
        load_agent(doctored)
    doctored.with_suffix(".json").write_text(json.dumps({k: v for k, v in meta.items() if k != "algo"}))
    with pytest.raises(ConfigError, match="doctored.json: algo is missing"):
        load_agent(doctored)


def test_agent_weights_holding_objects_are_refused_unread(tmp_path):
    import io

    import torch

    from agents.evaluate import load_agent
    from crossfusor.errors import CheckpointError

    made = tmp_path / "made-by-the-payload"

    class Payload:
        def __reduce__(self):
            return (open, (str(made), "w"))

    buffer = io.BytesIO()
    torch.save({"weights": Payload()}, buffer)
    evil = _doctored_agent(tmp_path, "weights", members={"policy.pth": buffer.getvalue()})
    with pytest.raises(CheckpointError, match="weights.zip: not a readable checkpoint: it holds non-tensor objects"):
        load_agent(evil)
    assert not made.exists()


def test_sensitivity_refuses_a_scripted_driver_in_one_line_with_exit_code_2(tmp_path, capsys):
    from agents.sensitivity import main

    for agent in ("idm", "idm-lagged"):
        assert main(["--agent", agent, "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"error: --agent {agent} has no observation to read: pass a trained agent"]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("module", ["agents.demo", "agents.sensitivity"])
def test_a_missing_agent_file_is_one_line_with_exit_code_2(module, tmp_path, capsys):
    import importlib

    main = importlib.import_module(module).main
    AgentConfig(forecast="none").save(tmp_path / "train_acc.json")
    argv = ["--agent", str(tmp_path / "gone.zip"), "--episodes", "1", "--no-progress",
            "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "gone.zip" in err[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("flags, says", [
    (["--episodes", "0"], "error: --episodes must be at least 1, got 0"),
    (["--duration", "0"], "error: --duration must be at least 1 s, got 0"),
    (["--aeb", "0"], "error: --aeb needs a time to collision > 0 s, got 0"),
    (["--mpc", "nope"], "error: --mpc: unknown MPC leader future 'nope': one of constant-speed, cv, crossfusor, "
                        "scenario, scenario-<share>, oracle"),
])
def test_demo_refuses_a_bad_flag_in_one_line_with_exit_code_2_before_reading_the_agent(flags, says, tmp_path,
                                                                                        capsys, monkeypatch):
    from agents import demo

    monkeypatch.setattr(demo, "trained_config", lambda *a: pytest.fail("read the agent"))
    assert demo.main(["--agent", "pretrained", "--no-progress", "--out", str(tmp_path / "out"), *flags]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == [says], err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("flags, says", [(["--episodes", "0"], "error: --episodes must be at least 1, got 0"),
                                         (["--duration", "-2"], "error: --duration must be at least 1, got -2")])
def test_reward_check_refuses_a_bad_flag_in_one_line_with_exit_code_2(flags, says, capsys, monkeypatch):
    from agents import reward_check

    monkeypatch.setattr(reward_check, "check", lambda *a, **k: pytest.fail("drove"))
    assert reward_check.main([*flags, "--no-progress"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == [says], err
