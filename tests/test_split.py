from __future__ import annotations

import numpy as np
import pytest

from crossfusor import PlatoonSet, load_platoons, make_windows, split_windows
from tests.conftest import I80, US101, needs_ngsim
from tests.synth import platoon_rows, write_release


def _many_platoons(tmp_path, n=30):
    rows = [platoon_rows(n_frames=80 + 7 * i, ids=(3 * i + 1, 3 * i + 2, 3 * i + 3))
            for i in range(n)]
    return load_platoons(write_release(tmp_path / "m.txt", np.vstack(rows)), progress=False)


def test_platoon_split_puts_no_platoon_in_two_parts(tmp_path):
    ps = _many_platoons(tmp_path)
    w = make_windows(ps)
    parts = split_windows(w, ps, "test", seed=3)
    sets = [set(parts[k].platoon.tolist()) for k in ("train", "val", "test")]
    assert not (sets[0] & sets[1]) and not (sets[0] & sets[2]) and not (sets[1] & sets[2])
    assert sum(len(parts[k]) for k in ("train", "val", "test")) == len(w)
    share = len(parts["train"]) / len(w)
    assert 0.55 < share < 0.85


def test_split_is_seeded(tmp_path):
    ps = _many_platoons(tmp_path)
    w = make_windows(ps)
    a, b = split_windows(w, ps, "test", seed=1), split_windows(w, ps, "test", seed=1)
    c = split_windows(w, ps, "test", seed=2)
    assert np.array_equal(a["test"].platoon, b["test"].platoon)
    assert not np.array_equal(a["test"].platoon, c["test"].platoon)


def test_paper_split_is_by_window(tmp_path):
    ps = _many_platoons(tmp_path)
    w = make_windows(ps)
    parts = split_windows(w, ps, "paper", seed=0)
    assert len(parts["test"]) == round(0.1 * len(w))
    # windows of one platoon land on both sides: the leak the benchmark labels
    assert set(parts["test"].platoon.tolist()) & set(parts["train"].platoon.tolist())


@needs_ngsim
def test_real_split_covers_both_sources():
    ps = PlatoonSet.concat([load_platoons(US101, progress=False), load_platoons(I80, progress=False)])
    w = make_windows(ps)
    parts = split_windows(w, ps, "test", seed=0)
    for k in ("train", "val", "test"):
        sources = {ps[i].source for i in np.unique(parts[k].platoon)}
        assert len(sources) == 2, k
    study = {k: {(ps[i].source, ps[i].vehicle_ids[1]) for i in np.unique(parts[k].platoon)}
             for k in parts}
    assert not (study["train"] & study["test"])  # a study vehicle's runs stay together


def test_stride_must_be_positive(tmp_path):
    ps = _many_platoons(tmp_path, n=2)
    with pytest.raises(ValueError, match="stride"):
        make_windows(ps, stride=0)
