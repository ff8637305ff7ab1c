from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from crossfusor.diffusion.online import (OnlineBand, OnlineBlend, inside, needed_stretch, replay_blend,
                                         replay_coverage, stretch)
from crossfusor.errors import ConfigError

FRAMES = [9, 19, 29, 39, 49]


def _forecasts(n, spread_error, seed=0, s=21):
    """Samples of unit spread about 0, and truths `spread_error` times as spread."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, s, 50)), spread_error * rng.normal(size=(n, 50))


def test_the_needed_stretch_is_the_least_that_holds_the_truth():
    samples, truth = _forecasts(200, 2.0)
    need = needed_stretch(samples, truth)
    assert np.all(need > 0) and np.isfinite(need).all()
    assert inside(samples, truth, need * (1 + 1e-9)).all()
    assert not inside(samples, truth, need * (1 - 1e-6)).any()
    # stretched samples' own band is the stretched band, and their mean does not move
    wide = stretch(samples, need[:, :] * (1 + 1e-9))
    lo, hi = np.quantile(wide, [0.05, 0.95], axis=1)
    assert np.all((truth >= lo - 1e-9) & (truth <= hi + 1e-9))
    assert np.allclose(wide.mean(axis=1), samples.mean(axis=1))
    truth[3, 7] = np.nan  # a frame not yet known stays unknown
    assert np.isnan(needed_stretch(samples, truth)[3, 7])


@pytest.mark.parametrize("spread_error", [0.3, 2.0])
def test_the_band_widens_or_narrows_to_cover_ninety_percent(spread_error):
    """Samples too narrow (truths twice as spread) or too wide: the offline band covers far from
    90%, the recalibrated one of new forecasts from the same source 90% within sampling error."""
    past, past_truth = _forecasts(2000, spread_error, seed=1)
    band = OnlineBand(window=2000, min_outcomes=100)
    assert np.all(band.factors() == 1.0)
    band.observe(past, past_truth)
    assert band.counts().tolist() == [2000] * 50
    new, truth = _forecasts(4000, spread_error, seed=2)
    offline = inside(new, truth, np.ones(50)).mean()
    assert abs(offline - 0.9) > 0.09
    online = inside(band.apply(new), truth, np.ones(50)).mean()
    assert online == pytest.approx(0.9, abs=0.02)
    assert np.all(band.factors() > 1) if spread_error > 1 else np.all(band.factors() < 1)


def test_the_window_keeps_the_latest_outcomes_and_the_offline_band_holds_until_enough():
    band = OnlineBand(window=100, min_outcomes=50)
    wide, wide_truth = _forecasts(49, 3.0)
    band.observe(wide, wide_truth)
    assert np.all(band.factors() == 1.0)  # 49 outcomes: not yet
    band.observe(*_forecasts(1, 3.0))
    assert np.all(band.factors() > 1.5)
    band.observe(*_forecasts(100, 0.3, seed=4))  # the source turns calm: the old ones leave
    assert band.counts().tolist() == [100] * 50 and np.all(band.factors() < 1)
    fresh = OnlineBand(window=100, min_outcomes=50)
    partial = wide_truth[:2].copy()
    partial[:, 10:] = np.nan  # only the first ten frames known
    fresh.observe(wide[:2], partial)
    assert fresh.counts().tolist() == [2] * 10 + [0] * 40


def test_the_band_is_the_conformal_quantile_of_the_latest_outcomes_however_they_come():
    """Against a band by hand (a list per frame, the latest `window` kept): batches of every
    size, more than a window at once among them, with frames not yet known."""
    from collections import deque

    rng = np.random.default_rng(8)
    band = OnlineBand(window=37, min_outcomes=12)
    kept = [deque(maxlen=37) for _ in range(50)]
    for rows in (1, 5, 60, 3, 0, 20, 41, 2, 7):
        need = rng.exponential(size=(rows, 50))
        need[rng.random(size=need.shape) < 0.3] = np.nan
        band.observe_stretch(need)
        for t in range(50):
            kept[t].extend(x for x in need[:, t] if not np.isnan(x))
        by_hand = [sorted(k)[math.ceil((len(k) + 1) * 0.9 - 1e-9) - 1] if len(k) >= 12 else 1.0 for k in kept]
        assert band.counts().tolist() == [len(k) for k in kept]
        np.testing.assert_array_equal(band.factors(), by_hand)
        np.testing.assert_array_equal(band.factors([49, 3]), [by_hand[49], by_hand[3]])


def test_the_replay_uses_only_outcomes_known_at_each_forecasts_frame():
    """window 1, min 1: window j at frame t is stretched by the outcome of the latest window whose
    truth at that future frame was known by t, that is whose last frame is at most t - k - 1."""
    n = 120
    samples, truth = _forecasts(n, 1.0, seed=5)
    origin = np.arange(n)
    r = replay_coverage(samples, truth, np.zeros(n, int), origin, FRAMES, window=10, min_outcomes=9)
    need = needed_stretch(samples, truth)
    for col, k in enumerate(FRAMES):
        for j in (k + 5, k + 30, n - 1):
            known = need[: j - k, k][-10:]  # windows 0 .. j-k-1 are known at frame j
            if len(known) < 9:
                assert r["factor"][j, col] == 1.0 and not r["warm"][j, col]
                continue
            expect = np.sort(known)[math.ceil(Fraction(9, 10) * (len(known) + 1)) - 1]
            assert r["factor"][j, col] == pytest.approx(expect), (k, j)
            assert r["warm"][j, col]
    # every window at one frame: nothing known before any of them, so the offline band throughout
    same = replay_coverage(samples, truth, np.zeros(n, int), np.zeros(n, int), FRAMES)
    assert np.all(same["factor"] == 1.0)
    assert same["inside"].tolist() == inside(samples, truth, np.ones(50))[:, FRAMES].tolist()


def _replay_by_hand(samples, truth, stream, origin, window, min_outcomes):
    """The replay's factors the slow way: per window, the outcomes of its stream known at its frame."""
    need = needed_stretch(samples, truth)
    out = np.ones((len(truth), len(FRAMES)))
    for i in range(len(truth)):
        for col, k in enumerate(FRAMES):
            known = [j for j in range(len(truth)) if stream[j] == stream[i] and origin[j] + k + 1 <= origin[i]]
            known.sort(key=lambda j: origin[j] + k + 1)  # in the order they became known
            kept = need[known, k][-window:]
            if len(kept) >= min_outcomes:
                out[i, col] = np.sort(kept)[math.ceil(Fraction(9, 10) * (len(kept) + 1)) - 1]
    return out


def test_the_replay_matches_a_replay_by_hand_with_ties_and_gaps():
    rng = np.random.default_rng(8)
    n = 150
    samples, truth = _forecasts(n, 1.5, seed=9)
    origin = np.sort(rng.choice(np.r_[0:40, 120:160, 300:310], n))  # ties, and gaps over 50 frames
    stream = rng.choice(["a", "b"], n)
    for window in (30, 10_000):  # the latest 30 outcomes, and every one
        r = replay_coverage(samples, truth, stream, origin, FRAMES, window=window, min_outcomes=9)
        hand = _replay_by_hand(samples, truth, stream, origin, window, 9)
        assert np.array_equal(r["factor"], hand) and 0.3 < np.mean(hand != 1.0) < 0.9


def test_an_infinite_stretch_moves_no_sample_on_the_mean():
    samples = np.zeros((3, 4, 50))
    truth = np.ones((3, 50))  # a band of no width: no stretch holds these
    assert np.isinf(needed_stretch(samples, truth)).all()
    band = OnlineBand(window=20, min_outcomes=10)
    for _ in range(4):
        band.observe(samples, truth)
    assert np.isinf(band.factors()).all()
    assert np.array_equal(band.apply(samples), samples)
    assert not inside(samples, truth, band.factors()).any() and inside(samples, 0 * truth, band.factors()).all()
    level = np.full((3, 4, 50), 0.1)  # samples all alike, their float mean not quite 0.1
    assert np.array_equal(stretch(level, np.full(50, np.inf)), level)
    assert inside(level, level[:, 0], np.full(50, np.inf)).all()
    with pytest.raises(ValueError, match="samples hold non-finite values"):
        band.observe(np.full((2, 4, 50), np.nan), truth[:2])


def test_each_recording_gets_a_band_of_its_own():
    samples, truth = _forecasts(400, 3.0, seed=6)
    calm, calm_truth = _forecasts(400, 0.3, seed=7)
    both = replay_coverage(np.concatenate([samples, calm]), np.concatenate([truth, calm_truth]),
                           np.repeat(["a", "b"], 400), np.tile(np.arange(400) // 2, 2), FRAMES,
                           window=200, min_outcomes=20)
    assert np.all(both["factor"][399] > 1.5) and np.all(both["factor"][799] < 1)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"level": 1.0}, "level must be in (0, 1), got 1.0"),
    ({"window": 0}, "window must be >= 1 outcome, got 0"),
    ({"window": 10, "min_outcomes": 20}, "min_outcomes must be from 1 to window (10), got 20"),
    ({"min_outcomes": 5}, "min_outcomes 5 is too few for a 0.9 band: its conformal quantile needs at least 9"),
])
def test_settings_out_of_range_are_refused(kwargs, fragment):
    with pytest.raises(ConfigError) as err:
        OnlineBand(**kwargs)
    assert fragment in str(err.value)


def test_outcomes_of_the_wrong_shape_are_refused():
    band = OnlineBand()
    with pytest.raises(ValueError, match=r"samples must be \[N, S >= 2, 50\]"):
        band.observe(np.zeros((3, 1, 50)), np.zeros((3, 50)))
    with pytest.raises(ValueError, match="truth must be"):
        band.observe(np.zeros((3, 4, 50)), np.zeros((2, 50)))


def _two_forecasts(n, weight, seed=0, s=6, noise=0.2):
    """Samples about a mean, an anchor 1 m away on average, and truths `weight` of the way from the
    mean to the anchor, with noise."""
    rng = np.random.default_rng(seed)
    mean = rng.normal(size=(n, 1, 50))
    samples = mean + 0.3 * rng.normal(size=(n, s, 50))
    samples -= samples.mean(axis=1, keepdims=True) - mean  # the samples' mean is `mean`
    anchor = mean[:, 0] + rng.normal(size=(n, 50))
    truth = mean[:, 0] + weight * (anchor - mean[:, 0]) + noise * rng.normal(size=(n, 50))
    return samples, anchor, truth


def test_the_blend_leans_on_the_anchor_as_far_as_the_outcomes_say():
    samples, anchor, truth = _two_forecasts(3000, 0.4)
    blend = OnlineBlend(window=3000, min_outcomes=100)
    assert np.all(blend.weights() == 0.0)
    blend.observe(samples, anchor, truth)
    assert blend.weights() == pytest.approx(np.full(50, 0.4), abs=0.03)
    new, new_anchor, new_truth = _two_forecasts(2000, 0.4, seed=1)
    shown = blend.apply(new, new_anchor)
    moved = shown.mean(axis=1) - new.mean(axis=1)
    assert np.allclose(moved, blend.weights() * (new_anchor - new.mean(axis=1)), atol=1e-6)
    assert np.allclose(shown - shown.mean(axis=1, keepdims=True), new - new.mean(axis=1, keepdims=True), atol=1e-6)
    before = np.sqrt(((new.mean(axis=1) - new_truth) ** 2).mean())
    after = np.sqrt(((shown.mean(axis=1) - new_truth) ** 2).mean())
    assert after < 0.7 * before
    for weight, expect in ((1.6, 1.0), (-0.5, 0.0)):  # past the anchor, or away from it: clipped
        far = OnlineBlend(window=500, min_outcomes=100)
        far.observe(*_two_forecasts(500, weight, seed=2))
        assert np.all(far.weights() == expect)


def test_the_blend_keeps_the_latest_outcomes_and_the_forecast_holds_until_enough():
    blend = OnlineBlend(window=200, min_outcomes=50)
    blend.observe(*_two_forecasts(49, 0.8))
    assert np.all(blend.weights() == 0.0)  # 49 outcomes: not yet
    anchored = OnlineBlend(window=200, min_outcomes=50, cold_weight=0.7)  # or the anchor, part way
    anchored.observe(*_two_forecasts(49, 0.1))
    assert np.all(anchored.weights() == 0.7)
    anchored.observe(*_two_forecasts(1, 0.1, seed=1))
    assert np.all(anchored.weights() < 0.3)  # warm: the fit, whatever it was while cold
    blend.observe(*_two_forecasts(1, 0.8, seed=1))
    assert np.all(blend.weights() > 0.5)
    blend.observe(*_two_forecasts(200, 0.1, seed=3))  # the model turns right: the old outcomes leave
    assert blend.counts().tolist() == [200] * 50 and np.all(blend.weights() < 0.3)
    samples, anchor, truth = _two_forecasts(2, 0.5, seed=4)
    truth[:, 10:] = np.nan  # only the first ten frames known
    fresh = OnlineBlend(window=10, min_outcomes=1)
    fresh.observe(samples, anchor, truth)
    assert fresh.counts().tolist() == [2] * 10 + [0] * 40
    same = OnlineBlend(window=10, min_outcomes=1)  # an anchor that never leaves the mean: no weight
    same.observe(samples, samples.mean(axis=1), truth)
    assert np.all(same.weights() == 0.0)
    # more than a window at once, past the ring's end: the fit is the latest window's, by hand
    samples, anchor, truth = _two_forecasts(25, 0.5, seed=5, noise=1.0)
    ring = OnlineBlend(window=10, min_outcomes=1)
    ring.observe(samples[:7], anchor[:7], truth[:7])
    ring.observe(samples[7:], anchor[7:], truth[7:])
    gap, miss = (a[-10:] - samples[-10:].mean(axis=1) for a in (anchor, truth))
    by_hand = np.clip((gap * miss).sum(axis=0) / (gap * gap).sum(axis=0), 0, 1)
    assert np.allclose(ring.weights(), by_hand)
    assert np.allclose(ring.weights([49, 0]), by_hand[[49, 0]])
    ring.observe_offsets(np.zeros((0, 50)), np.zeros((0, 50)))  # nothing new: nothing changes
    assert np.allclose(ring.weights(), by_hand) and ring.counts().tolist() == [10] * 50


def _blend_by_hand(samples, anchor, truth, stream, origin, window, min_outcomes):
    """The replay's weights the slow way: per window, its stream's outcomes known at its frame."""
    mean = samples.mean(axis=1)
    gap, miss = anchor - mean, truth - mean
    out, warm = np.zeros((len(truth), 50)), np.zeros((len(truth), 50), bool)
    for i in range(len(truth)):
        for k in range(50):
            known = [j for j in range(len(truth)) if stream[j] == stream[i] and origin[j] + k + 1 <= origin[i]]
            known.sort(key=lambda j: origin[j] + k + 1)  # in the order they became known
            g, m = gap[known, k][-window:], miss[known, k][-window:]
            if len(g) >= min_outcomes:
                out[i, k], warm[i, k] = np.clip(g @ m / (g @ g), 0, 1), True
    return out, warm


def test_the_blends_replay_matches_a_replay_by_hand_with_ties_and_gaps():
    rng = np.random.default_rng(8)
    n = 120
    samples, anchor, truth = _two_forecasts(n, 0.5, seed=9, noise=1.0)
    origin = np.sort(rng.choice(np.r_[0:40, 120:160, 300:310], n))  # ties, and gaps over 50 frames
    stream = rng.choice(["a", "b"], n)
    for window in (20, 10_000):
        r = replay_blend(samples, anchor, truth, stream, origin, window=window, min_outcomes=5)
        hand, warm = _blend_by_hand(samples, anchor, truth, stream, origin, window, 5)
        assert np.allclose(r["weight"], hand, atol=1e-9) and np.array_equal(r["warm"], warm)
        anchored = replay_blend(samples, anchor, truth, stream, origin, window=window, min_outcomes=5, cold_weight=1)
        assert np.allclose(anchored["weight"], np.where(warm, hand, 1.0), atol=1e-9)
        assert 0.3 < warm.mean() < 0.9
        assert np.allclose(r["samples"].mean(axis=1), samples.mean(axis=1) + hand * (anchor - samples.mean(axis=1)),
                           atol=1e-5)
    # two recordings, one where the anchor is right and one where the model is: a weight each
    right, right_anchor, right_truth = _two_forecasts(300, 1.0, seed=10)
    wrong, wrong_anchor, wrong_truth = _two_forecasts(300, 0.0, seed=11)
    both = replay_blend(np.concatenate([right, wrong]), np.concatenate([right_anchor, wrong_anchor]),
                        np.concatenate([right_truth, wrong_truth]), np.repeat(["a", "b"], 300),
                        np.tile(np.arange(300), 2), window=200, min_outcomes=20)
    assert np.all(both["weight"][299] > 0.9) and np.all(both["weight"][599] < 0.1)


def test_blend_settings_and_shapes_out_of_range_are_refused():
    for kwargs, fragment in (({"window": 0}, "window must be >= 1 outcome, got 0"),
                             ({"window": 10, "min_outcomes": 20}, "min_outcomes must be from 1 to window (10), got 20"),
                             ({"cold_weight": -0.1}, "cold_weight must be in [0, 1], got -0.1")):
        with pytest.raises(ConfigError) as err:
            OnlineBlend(**kwargs)
        assert fragment in str(err.value)
    with pytest.raises(ValueError, match=r"samples must be \[N, S, 50\] and the anchor \[N, 50\]"):
        OnlineBlend().observe(np.zeros((3, 2, 50)), np.zeros((2, 50)), np.zeros((3, 50)))
    with pytest.raises(ValueError, match=r"offsets must be two \[N, 50\] arrays"):
        OnlineBlend().observe_offsets(np.zeros((3, 50)), np.zeros((2, 50)))
    # a non-finite forecast would leave the weight silently at 0: refused, naming the window
    samples, anchor, truth = _two_forecasts(3, 0.5)
    blend = OnlineBlend(window=10, min_outcomes=1)
    for bad, what in ((samples, "samples"), (anchor, "the anchor")):
        broken = bad.copy()
        broken[2, ..., 7] = np.nan
        with pytest.raises(ValueError, match=f"{what} hold non-finite values \\(first in window 2\\)"):
            blend.apply(*((broken, anchor) if what == "samples" else (samples, broken)))
    with pytest.raises(ValueError, match=r"the outcomes hold non-finite values \(first in window 1\)"):
        blend.observe(samples, anchor, np.where(np.arange(3)[:, None] == 1, np.inf, truth))
    truth[:, 20:] = np.nan  # a frame not yet known is not an error
    blend.observe(samples, anchor, truth)
    assert blend.counts().tolist() == [3] * 20 + [0] * 30


def test_a_track_band_scores_each_forecast_as_its_future_comes_in_once():
    """A vehicle at 10 m/s with noise, forecast every 3 frames; by hand: an `OnlineBand` fed
    each forecast's whole future at once, in the order the futures were made."""
    from crossfusor.diffusion.online import TrackBand

    rng = np.random.default_rng(12)
    pos = np.cumsum(1.0 + 0.05 * rng.normal(size=400))  # m, one per frame
    made = list(range(0, 300, 3))
    forecasts = {f: np.arange(1, 51)[None] * 1.0 + 0.3 * rng.normal(size=(6, 50)) for f in made}
    track = TrackBand(window=10_000, min_outcomes=20)
    shown, factors = {}, {}
    for frame in range(400):
        track.observe(frame * 0.1, pos[frame])
        if frame in forecasts:
            factors[frame] = track.band.factors()
            shown[frame] = track.shown(frame * 0.1, pos[frame], forecasts[frame])
    truth = np.stack([pos[f + 1:f + 51] - pos[f] for f in made])
    samples = np.stack([forecasts[f] for f in made])
    # every outcome in once, and the band is the one fed them all by hand
    assert track.known.tolist() == [len(made)] * 50
    by_hand = OnlineBand(window=10_000, min_outcomes=20)
    by_hand.observe(samples, truth)
    np.testing.assert_allclose(track.band.factors(), by_hand.factors())
    # each forecast shown with the band of its own frame, its mean as it was
    for f in made:
        np.testing.assert_allclose(shown[f], stretch(forecasts[f][None], factors[f])[0], rtol=1e-6)
        np.testing.assert_allclose(shown[f].mean(axis=0), forecasts[f].mean(axis=0), atol=1e-9)
    assert factors[made[0]].tolist() == [1.0] * 50 and (factors[made[-1]] != 1.0).any()
    # the counts: inside the band as shown and inside the offline one
    as_shown = np.stack([inside(forecasts[f][None], truth[i][None], factors[f])[0] for i, f in enumerate(made)])
    offline = inside(samples, truth, np.ones(50))
    assert track.inside_shown.tolist() == as_shown.sum(axis=0).tolist()
    assert track.inside_offline.tolist() == offline.sum(axis=0).tolist()
    r = track.report([9, 49])
    assert r["outcomes"] == [len(made)] * 2 and r["inside_offline"] == pytest.approx(offline.mean(axis=0)[[9, 49]])
    assert r["factor"] == pytest.approx(by_hand.factors([9, 49]).tolist())


def test_a_new_track_keeps_the_band_and_what_came_in_and_drops_the_rest():
    from crossfusor.diffusion.online import TrackBand

    track = TrackBand(window=100, min_outcomes=10)
    assert track.report([0])["inside_shown"] == [None]  # nothing in yet
    track.observe(0.0, 0.0)
    track.shown(0.0, 0.0, np.arange(1, 51)[None] + np.zeros((4, 1)) + np.arange(4)[:, None] * 0.1)
    for frame in range(1, 11):
        track.observe(frame * 0.1, float(frame))
    assert track.known.tolist() == [1] * 10 + [0] * 40  # the first 10 frames of its future
    track.new_track()  # the episode ended: its last 40 frames never come
    track.observe(0.0, 500.0)
    for frame in range(1, 60):
        track.observe(frame * 0.1, 500.0 + frame)
    assert track.known.tolist() == [1] * 10 + [0] * 40 and track.pending == 0
    with pytest.raises(ValueError, match=r"position nan at time 6.0 s is not finite"):
        track.observe(6.0, float("nan"))
    with pytest.raises(ValueError, match=r"time 1.0 s is before the track's last step \(5.9"):
        track.observe(1.0, 0.0)
    with pytest.raises(ValueError, match="a forecast made at 7.0 s needs the track observed then first"):
        track.shown(7.0, 0.0, np.zeros((4, 50)))
    with pytest.raises(ValueError, match=r"frames must be future frames 0-49, got \[50, -1\]"):
        track.report([3, 50, -1])
    with pytest.raises(ConfigError, match="min_outcomes 5 is too few"):
        TrackBand(window=100, min_outcomes=5)


@pytest.mark.parametrize("step", [1 / 15, 0.2, 1.0])
def test_a_track_band_takes_the_truth_between_steps_of_any_length(step):
    """A vehicle at 12 m/s seen every `step` s (15 Hz, 5 Hz, 1 Hz): every future frame of every
    forecast gets its outcome once, at the frame's own moment (interpolated: exact at constant
    speed), and the counts are those of the exact truth."""
    from crossfusor.diffusion.online import TrackBand

    rng = np.random.default_rng(3)
    times = np.arange(0, 30, step)
    made = times[times < 20][::2]
    forecasts = [12.0 * np.arange(1, 51)[None] * 0.1 + rng.normal(size=(5, 50)) * 0.1 * np.sqrt(np.arange(1, 51))
                 for _ in made]
    track = TrackBand(window=10_000, min_outcomes=10_000)  # the offline band all along
    for t in times:
        track.observe(t, 7.0 + 12.0 * t)
        if t in made:
            track.shown(t, 7.0 + 12.0 * t, forecasts[int(np.flatnonzero(made == t)[0])])
    truth = np.tile(12.0 * np.arange(1, 51) * 0.1, (len(made), 1))
    assert track.known.tolist() == [len(made)] * 50 and track.pending == 0
    assert track.inside_offline.tolist() == inside(np.stack(forecasts), truth, np.ones(50)).sum(axis=0).tolist()
    assert 0 < track.inside_offline.sum() < 50 * len(made)
