from __future__ import annotations

import numpy as np
import pytest

from crossfusor import DataError, Platoon, PlatoonSet, load_platoons, make_windows, split_windows
from crossfusor.data.loading import load_leader_study_runs
from crossfusor.data.windows import (WINDOW, extra_train_windows, shared_vehicle_frames, time_blocks,
                                     vehicle_frame_keys)
from tests.conftest import I80, US101, needs_ngsim


def chained(n=30, frames=150, step=10, location="rec", source="synthetic", first=0):
    """Platoons whose vehicles chain, as US-101's do: platoon i is (i, i+1, i+2), so its
    leader is platoon i+1's study vehicle, at overlapping frames."""
    out = []
    for i in range(n):
        t = np.arange(frames) * 0.1
        x = np.stack([60 + 20 * t, 30 + 20 * t, 20 * t])
        out.append(Platoon(x=x, v=np.full((3, frames), 20.0), gap=np.stack([x[0] - x[1] - 4.5,
                                                                           x[1] - x[2] - 4.5]),
                           vehicle_ids=(first + i + 2, first + i + 1, first + i), lane=1,
                           first_frame=step * i, source=source, location=location))
    return PlatoonSet(out)


def _keys(parts, ps):
    rec = {}
    return {k: set(vehicle_frame_keys(w, ps, rec).tolist()) for k, w in parts.items()}


def test_time_blocks_share_no_vehicle_frame_between_parts():
    ps = chained()
    w = make_windows(ps)
    parts = split_windows(w, ps, "test")
    keys = _keys(parts, ps)
    assert all(keys[k] for k in keys)
    assert not (keys["train"] & keys["val"]) and not (keys["train"] & keys["test"])
    assert not (keys["val"] & keys["test"])
    kept = sum(len(parts[k]) for k in parts)
    assert kept < len(w)  # the windows across a bound are left out
    shares = [len(parts[k]) / kept for k in ("train", "val", "test")]
    np.testing.assert_allclose(shares, [0.7, 0.1, 0.2], atol=0.03)
    # the past predicts the future: every train frame comes before every test frame
    first = np.array([p.first_frame for p in ps])
    assert (first[parts["train"].platoon] + parts["train"].start + WINDOW).max() <= \
        (first[parts["test"].platoon] + parts["test"].start).min()


def test_a_split_by_platoon_would_leak_on_chained_platoons():
    """The check itself can fail: platoons put whole into parts share vehicle-frames."""
    ps = chained()
    w = make_windows(ps)
    by_platoon = {"train": w.subset(np.flatnonzero(w.platoon % 2 == 0)),
                  "test": w.subset(np.flatnonzero(w.platoon % 2 == 1))}
    assert shared_vehicle_frames({k: [(v, ps)] for k, v in by_platoon.items()})["train~test"] > 0


def test_a_sources_split_does_not_depend_on_the_other_sources_or_the_seed():
    a, b = chained(location="a", source="a"), chained(n=20, step=7, location="b", source="b")
    alone = split_windows(make_windows(a), a, "test", seed=0)
    both_ps = PlatoonSet.concat([a, b])
    both = split_windows(make_windows(both_ps), both_ps, "test", seed=5)
    for k in ("train", "val", "test"):
        mine = both[k].platoon < len(a)
        assert np.array_equal(both[k].platoon[mine], alone[k].platoon)
        assert np.array_equal(both[k].start[mine], alone[k].start)
    assert time_blocks(a).bounds["a"] == time_blocks(both_ps).bounds["a"]


def test_extra_training_windows_stay_in_the_train_block():
    ps = chained()
    extra = chained(n=10, frames=300, step=15, first=100)  # other vehicles, same recording
    windows, dropped = extra_train_windows(extra, time_blocks(ps))
    assert len(windows) and dropped["extra windows in the val or test block"] > 0
    f1, _ = time_blocks(ps).bounds["rec"]
    first = np.array([p.first_frame for p in extra])
    assert (first[windows.platoon] + windows.start + WINDOW).max() <= f1
    other = chained(n=3, location="elsewhere")  # a recording with no blocks: wholly train
    assert len(extra_train_windows(other, time_blocks(ps))[0]) == len(make_windows(other))


def test_a_recording_too_short_for_three_blocks_is_a_clear_error():
    ps = chained(n=2, frames=100, step=5)
    with pytest.raises(DataError, match="too short"):
        split_windows(make_windows(ps), ps, "test")
    assert len(split_windows(make_windows(ps), ps, "all")["test"]) == len(make_windows(ps))


def test_paper_split_is_by_window():
    ps = chained()
    w = make_windows(ps)
    parts = split_windows(w, ps, "paper", seed=0)
    assert len(parts["test"]) == round(0.1 * len(w))
    # windows of one platoon land on both sides: the leak the benchmark labels
    assert set(parts["test"].platoon.tolist()) & set(parts["train"].platoon.tolist())


@needs_ngsim
def test_the_shared_files_split_shares_no_vehicle_frame_pair_data_included():
    ps = PlatoonSet.concat([load_platoons(US101, progress=False), load_platoons(I80, progress=False)])
    parts = split_windows(make_windows(ps), ps, "test")
    extra = PlatoonSet.concat([load_leader_study_runs(d, progress=False) for d in (US101, I80)])
    extra_w, _ = extra_train_windows(extra, time_blocks(ps))
    shared = shared_vehicle_frames({"train": [(parts["train"], ps), (extra_w, extra)],
                                    "val": [(parts["val"], ps)], "test": [(parts["test"], ps)]})
    assert shared == {"train~val": 0, "train~test": 0, "val~test": 0}
    for k in ("train", "val", "test"):
        assert {ps[i].source for i in np.unique(parts[k].platoon)} == {str(US101), str(I80)}, k
    # unfiltered, the extra runs would share frames with test: the check has teeth
    leaky = shared_vehicle_frames({"train": [(make_windows(extra), extra)],
                                   "test": [(parts["test"], ps)]})
    assert leaky["train~test"] > 0


def test_stride_must_be_positive():
    with pytest.raises(ValueError, match="stride"):
        make_windows(chained(n=2), stride=0)
