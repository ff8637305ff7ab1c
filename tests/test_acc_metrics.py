"""ACC evaluation statistics (agents.metrics) and the evaluation's like-for-like
reference driver, episode labels and argument checks (agents.evaluate)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from agents.metrics import (MIN_BOOTSTRAP_EPISODES, NON_NEGATIVE, STANDSTILL_HEADWAY_S, UNIT, Z95,
                            EpisodeMetrics, counts, episode_metrics, mean_ci, pooled_percentile, rate_ci,
                            summarise)


def _episode(headways: np.ndarray, share: float | None = None) -> EpisodeMetrics:
    """An episode with these per-step headways [s] (and, optionally, its share below 1 s overridden)."""
    n = len(headways)
    e = episode_metrics(headways, np.full(n, 60.0), np.zeros(n), np.full(n, 20.0), np.zeros(n), crashed=False)
    if share is None:
        return e
    return EpisodeMetrics(**(e.record() | {"share_headway_below_1s": share}), headways=e.headways)


def test_t_interval_at_two_episodes_is_scipys_and_stays_in_a_shares_range():
    x = np.array([0.40, 0.42])
    half = stats.t.ppf(0.975, df=1) * x.std(ddof=1) / math.sqrt(2)
    m, lo, hi = mean_ci(x, UNIT)
    assert m == pytest.approx(0.41) and (lo, hi) == pytest.approx((0.41 - half, 0.41 + half))
    assert half > 6 * Z95 * x.std(ddof=1) / math.sqrt(2)  # the t quantile at 1 degree of freedom, not 1.96
    assert mean_ci([0.0, 0.5], UNIT) == (0.25, 0.0, 1.0)  # the normal interval was [-0.44, 0.94]
    s = summarise([_episode(np.full(20, 2.0), share=0.0), _episode(np.full(20, 2.0), share=0.5)])
    assert s["share_headway_below_1s"] == [0.25, 0.0, 1.0]
    for name in ("collision_rate", "share_episodes_p5_headway_below_1s", "share_episodes_min_ttc_below_3s"):
        assert 0 <= s[name][1] <= s[name][2] <= 1
    for name in ("mean_headway_s", "p5_headway_s", "p5_headway_pooled_s", "rms_jerk", "mean_speed"):
        assert math.isnan(s[name][1]) or s[name][1] >= 0


def test_one_episode_gives_nan_bounds_and_none_gives_nan():
    m, lo, hi = mean_ci([0.3], UNIT)
    assert m == 0.3 and math.isnan(lo) and math.isnan(hi)
    assert all(math.isnan(v) for v in mean_ci([math.inf]))
    s = summarise([_episode(np.full(20, 2.0))])
    assert s["p5_headway_s"][0] == 2.0 and math.isnan(s["p5_headway_s"][1])
    assert s["p5_headway_pooled_s"][0] == 2.0 and math.isnan(s["p5_headway_pooled_s"][2])


def test_wilson_at_0_of_n_has_an_upper_bound_and_0_of_0_is_nan():
    for n in (1, 2, 10, 100):
        p, lo, hi = rate_ci(0, n)
        assert p == 0 and lo == 0 and hi == pytest.approx(Z95**2 / (n + Z95**2))
    p, lo, hi = rate_ci(2, 2)
    assert p == 1 and hi == 1 and lo == pytest.approx(2 / (2 + Z95**2))
    assert all(math.isnan(v) for v in rate_ci(0, 0))


def test_pooled_p5_finds_the_worst_episode_the_mean_of_per_episode_p5_hides():
    episodes = [_episode(np.full(100, 2.0)) for _ in range(9)] + [_episode(np.full(100, 0.5))]
    s = summarise(episodes)
    assert s["p5_headway_s"][0] == pytest.approx(1.85)  # (9 * 2.0 + 0.5) / 10
    assert s["p5_headway_pooled_s"][0] == 0.5  # a tenth of all steps at 0.5 s
    assert counts(episodes) == {"episodes": 10, "episodes_with_leader": 10, "episodes_p5_headway_below_1s": 1}
    assert s["share_episodes_p5_headway_below_1s"][0] == pytest.approx(0.1)
    read_back = [EpisodeMetrics(**e.record()) for e in episodes]  # as acc tables read --json files
    assert all(math.isnan(v) for v in summarise(read_back)["p5_headway_pooled_s"])


def test_pooled_percentile_is_numpys_and_its_bootstrap_is_seeded_clipped_and_not_run_on_few_episodes():
    rng = np.random.default_rng(0)
    arrays = [rng.gamma(2.0, 0.5, size=int(k)) for k in rng.integers(5, 50, size=MIN_BOOTSTRAP_EPISODES)]
    p, lo, hi = pooled_percentile(arrays + [np.array([])], 5.0, NON_NEGATIVE)
    assert p == np.percentile(np.concatenate(arrays), 5, method="inverted_cdf")
    assert 0 <= lo <= p <= hi and pooled_percentile(arrays, 5.0, NON_NEGATIVE) == (p, lo, hi)
    negative = [np.array([-1.0, 0.2])] * MIN_BOOTSTRAP_EPISODES  # overlapping cars at a crash
    assert pooled_percentile(negative, 5.0, NON_NEGATIVE) == (-1.0, 0.0, 0.0)  # the value kept, its interval clipped
    p, lo, hi = pooled_percentile(arrays[:MIN_BOOTSTRAP_EPISODES - 1] + [np.array([])] * 5, 5.0, NON_NEGATIVE)
    assert p > 0 and math.isnan(lo) and math.isnan(hi)  # too few episodes to resample


def test_standstill_headway_is_the_envs_and_a_standing_step_is_kept():
    from envs.highway import CrossfusorHighwayEnv

    env = CrossfusorHighwayEnv(config={"vehicles_count": 8, "duration": 5})
    env.reset(seed=0)
    for _ in range(50):
        info = env.step(np.array([-1.0], dtype=np.float32))[4]
    assert info["speed"] == 0 and info["time_headway"] in (STANDSTILL_HEADWAY_S, math.inf)
    e = _episode(np.r_[np.full(9, 0.8), STANDSTILL_HEADWAY_S, math.inf])
    assert e.headways.size == 10 and e.mean_headway == pytest.approx((9 * 0.8 + 60) / 10)


def test_zero_episodes_is_a_one_line_error_with_exit_2_before_anything_runs(capsys, monkeypatch):
    from agents import evaluate

    monkeypatch.setattr(evaluate, "trained_config", lambda *a: pytest.fail("ran"))
    monkeypatch.setattr(evaluate, "run", lambda *a, **k: pytest.fail("ran"))
    for n in ("0", "-3"):
        assert evaluate.main(["--agent", "pretrained", "--episodes", n]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and f"--episodes must be at least 1, got {n}" in err
    done = subprocess.run([sys.executable, "-m", "agents.evaluate", "--agent", "idm", "--episodes", "0"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stdout == "" and len(done.stderr.splitlines()) == 1


def test_episode_ranges_are_labelled():
    from agents.evaluate import DEVELOPMENT_SEEDS, FRESH_SEEDS, episode_range

    assert (DEVELOPMENT_SEEDS[0], DEVELOPMENT_SEEDS[-1], FRESH_SEEDS[0], FRESH_SEEDS[-1]) == (100, 299, 5000, 5999)
    assert episode_range(100, 299) == episode_range(250, 349) == episode_range(120, 120) == "development"
    assert episode_range(5000, 5499) == episode_range(5999, 5999) == "fresh"
    assert episode_range(9000, 9001) == episode_range(5900, 6100) == episode_range(50, 99) == "other"
    with pytest.raises(ValueError, match="first <= last"):
        episode_range(5, 4)


def test_idm_lagged_drives_through_the_shipped_agents_actuator(tmp_path, capsys, monkeypatch):
    from agents import evaluate

    built = {}

    def spy(agent, *args, **kwargs):
        built[agent] = env = make(agent, *args, **kwargs)
        return env

    make = evaluate.make_agent_env
    monkeypatch.setattr(evaluate, "make_agent_env", spy)
    shipped = evaluate.agent_config("pretrained").car_config()
    records = {}
    for who in ("idm-lagged", "idm"):
        js = tmp_path / f"{who}.json"
        assert evaluate.main(["--agent", who, "--episodes", "2", "--duration", "1", "--seed", "9000",
                              "--no-progress", "--json", str(js)]) == 0
        records[who] = json.loads(js.read_text())
        assert "seeds 9000-9001 (other range)" in capsys.readouterr().out
    lagged, plain = built["idm-lagged"].unwrapped, built["idm"].unwrapped
    assert lagged.config["action_smoothing"] == lagged.vehicle.smoothing == shipped["action_smoothing"] > 0
    assert lagged.config["speed_cap"] == lagged.vehicle.speed_cap == shipped["speed_cap"]
    assert plain.config["action_smoothing"] == plain.vehicle.smoothing == 0 and plain.vehicle.speed_cap is None
    r = records["idm-lagged"]
    assert (r["action_smoothing"], r["speed_cap"], r["car_of"]) == (shipped["action_smoothing"],
                                                                    shipped["speed_cap"], "pretrained")
    assert (r["seed_range"], r["episode_range"]) == ([9000, 9001], "other")
    assert "standstill" in r["headway_definition"] and r["standstill_headway_s"] == STANDSTILL_HEADWAY_S
    assert r["episodes"] != records["idm"]["episodes"]  # same traffic, another actuator
    assert "p5_headway_pooled_s" in r["summary"] and r["counts"]["episodes"] == 2
