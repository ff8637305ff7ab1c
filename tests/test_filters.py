from __future__ import annotations

import numpy as np
import pytest

from crossfusor import make_windows
from crossfusor.data.filters import causal_line, filter_history, parse_filter
from crossfusor.data.windows import HIST
from tests.test_baselines import cv_platoons


def test_the_causal_filter_reads_no_later_frame_and_keeps_a_straight_line():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(2, 60))
    b = a.copy()
    b[:, 40:] += 5.0  # change only frames 40 and after
    fa, fb = causal_line(a, 5), causal_line(b, 5)
    np.testing.assert_array_equal(fa[:, :40], fb[:, :40])
    line = np.stack([np.arange(60.0) * 3 + 1, np.arange(60.0) * -0.5])
    np.testing.assert_allclose(causal_line(line, 7), line, atol=1e-9)
    assert causal_line(a, 5)[:, 10:].std() < a[:, 10:].std()  # it does filter noise


def test_filters_change_the_history_only_and_the_centred_one_looks_ahead():
    platoons = cv_platoons(n=3, frames=120)
    rng = np.random.default_rng(1)
    for p in platoons:  # noisy positions, as raw rows have
        p.x[:] = p.x + rng.normal(scale=0.3, size=p.x.shape)
    w = make_windows(platoons)
    for spec in ("causal:5", "centred:5"):
        f = filter_history(w, platoons, spec)
        assert not np.allclose(f.x[:, :, :HIST], w.x[:, :, :HIST])
        # the future is the raw one, shifted to the filtered last position
        shift = f.x[:, 1:2, HIST:] - w.x[:, 1:2, HIST:]
        np.testing.assert_allclose(shift, shift[:, :, :1].repeat(shift.shape[2], axis=2), atol=1e-4)
        np.testing.assert_array_equal(f.v[:, :, HIST:], w.v[:, :, HIST:])
        np.testing.assert_allclose(f.x[:, 1, HIST - 1], 0.0, atol=1e-5)
    # frames after the last observed one change the centred history, never the causal one
    late = cv_platoons(n=3, frames=120)
    for p, q in zip(late, platoons):
        p.x[:] = q.x
        p.x[:, HIST + 2:] += 10.0  # within the centred window (4 frames ahead)
    wl = make_windows(late)
    first = np.flatnonzero(wl.start == 0)
    causal = [filter_history(x, ps, "causal:5").x[first, :, :HIST] for x, ps in ((w, platoons), (wl, late))]
    centred = [filter_history(x, ps, "centred:9").x[first, :, :HIST] for x, ps in ((w, platoons), (wl, late))]
    np.testing.assert_allclose(causal[0], causal[1], atol=1e-5)
    assert not np.allclose(centred[0], centred[1], atol=1e-3)


@pytest.mark.parametrize("spec", ["causal", "causal:1", "centred:x", "median:5", "none:3"])
def test_a_bad_filter_spec_is_refused_by_name(spec):
    with pytest.raises(ValueError, match="input filter"):
        parse_filter(spec)
