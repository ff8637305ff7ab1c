from __future__ import annotations

import numpy as np
import pytest

from crossfusor import DataError, PlatoonSet, load_platoon_file, load_platoons, save_platoons
from crossfusor.data.loading import detect_kind
from crossfusor.data.windows import make_windows
from tests.conftest import I80, US101, needs_ngsim
from tests.synth import FT, platoon_rows, write_export, write_pair, write_release


@needs_ngsim
def test_us101_release_file_platoon_counts():
    ps = load_platoons(US101, cache=False, progress=False)
    lengths = np.array([len(p) for p in ps])
    assert detect_kind(US101) == "release"
    assert 200 <= len(ps) <= 240  # data README: about 220 runs of >= 80 frames
    assert 85 <= int((lengths >= 200).sum()) <= 105  # ... 94 of at least 200
    assert lengths.min() >= 80
    p = ps[0]
    assert p.x.shape[0] == 3 and np.all(p.x[0] > p.x[1]) and np.all(p.x[1] > p.x[2])
    assert ps.dropped["runs shorter than 80 frames"] > 0


@needs_ngsim
def test_i80_pair_folder_platoon_counts():
    ps = load_platoons(I80, cache=False, progress=False)
    assert detect_kind(I80) == "pairs"
    assert len(ps) == 27  # data README: 27 platoons of >= 80 frames
    assert 17000 <= ps.n_frames <= 19000  # ... about 18,000 platoon frames
    p = ps[0]
    # spacing is bumper to bumper: x_leader - x_study - leader_length (positive, < x diff)
    assert np.all(p.gap[0] > 0) and np.all(p.gap[0] < p.x[0] - p.x[1])


def test_constructed_platoon_gives_exact_windows(tmp_path):
    rows = platoon_rows(n_frames=100, speeds_ft=(40.0, 40.0, 40.0), y0_ft=(200.0, 150.0, 100.0))
    path = write_release(tmp_path / "synth.txt", rows)
    ps = load_platoons(path, speed="published", cache=False, progress=False)
    assert len(ps) == 1 and len(ps[0]) == 100
    assert ps[0].vehicle_ids == (1, 2, 3) and ps[0].lane == 2 and ps[0].first_frame == 1
    w = make_windows(ps, stride=1)
    assert len(w) == 100 - 80 + 1
    assert np.array_equal(w.start, np.arange(21))
    v = 40.0 * FT
    np.testing.assert_allclose(w.future[0], v * 0.1 * np.arange(1, 51), atol=1e-4)
    np.testing.assert_allclose(w.x[:, 1, 29], 0.0, atol=1e-6)  # relative to last observed
    np.testing.assert_allclose(w.x[:, 0, 29], 50 * FT, atol=1e-4)
    np.testing.assert_allclose(w.gap[:, 0], (50 - 15) * FT, atol=1e-4)
    np.testing.assert_allclose(w.v, v, atol=1e-5)
    assert len(make_windows(ps, stride=5)) == 5  # starts 0, 5, 10, 15, 20


def test_broken_run_splits_and_short_runs_are_counted(tmp_path):
    rows = platoon_rows(n_frames=200)
    rows = rows[rows[:, 1] != 120]  # frame 120 missing for every vehicle
    ps = load_platoons(write_release(tmp_path / "gap.txt", rows), speed="published", cache=False,
                       progress=False)
    assert [len(p) for p in ps] == [119, 80]  # frames 1..119 and 121..200
    assert [p.first_frame for p in ps] == [1, 121]
    ps = load_platoons(tmp_path / "gap.txt", speed="published", cache=False, progress=False,
                       min_frames=100)
    assert [len(p) for p in ps] == [119]
    assert ps.dropped["runs shorter than 100 frames"] == 1


def test_csv_export_reader_filters_location(tmp_path):
    a = platoon_rows(n_frames=90)
    b = platoon_rows(n_frames=120, ids=(11, 12, 13))
    path = write_export(tmp_path / "export.csv", [(a, "us-101"), (b, "i-80")])
    assert detect_kind(path) == "csv-export"
    assert sorted(len(p) for p in load_platoons(path, speed="published", cache=False,
                                                progress=False)) == [90, 120]
    only = load_platoons(path, location="I-80", speed="published", cache=False, progress=False)
    assert [len(p) for p in only] == [120] and only[0].location.startswith("i-80")
    with pytest.raises(DataError, match="no rows with Location 'peachtree'"):
        load_platoons(path, location="peachtree", cache=False, progress=False)


@needs_ngsim
def test_csv_export_of_real_rows_matches_release_reader(tmp_path):
    rows = np.loadtxt(US101, max_rows=20000)
    path = write_export(tmp_path / "export.csv", [(rows, "us-101")])
    a = load_platoons(write_release(tmp_path / "r.txt", rows), cache=False, progress=False)
    b = load_platoons(path, cache=False, progress=False)
    assert len(a) == len(b) > 0
    np.testing.assert_allclose(a[0].x, b[0].x, atol=1e-3)


def test_pair_folder_join(tmp_path):
    t = np.round(np.arange(100, 112, 0.1), 1)  # 120 frames
    x_s = 100 + 30 * (t - t[0])
    write_pair(tmp_path, "p1", follower=2, leader=1, t=t, x_f=x_s, v_f=30, x_l=x_s + 60, v_l=30)
    write_pair(tmp_path, "p1", follower=3, leader=2, t=t[10:], x_f=x_s[10:] - 50, v_f=30,
               x_l=x_s[10:], v_l=30)
    write_pair(tmp_path, "p2", follower=3, leader=2, t=t, x_f=x_s - 50, v_f=30, x_l=x_s, v_l=30)
    ps = load_platoons(tmp_path, cache=False, progress=False)
    assert len(ps) == 1 and len(ps[0]) == 110  # joined on the shared frames of one period
    assert ps[0].vehicle_ids == (1, 2, 3)
    np.testing.assert_allclose(ps[0].gap[:, 0], [45 * FT, 35 * FT], atol=1e-4)


def test_leader_study_runs_add_a_virtual_follower_and_leave_out_held_vehicles(tmp_path):
    from crossfusor.data.pairs import read_leader_study_runs
    from crossfusor.data.platoon import VIRTUAL_GAP

    t = np.round(np.arange(100, 112, 0.1), 1)  # 120 frames
    x_s = 100 + 30 * (t - t[0])
    write_pair(tmp_path, "p1", follower=2, leader=1, t=t, x_f=x_s, v_f=30, x_l=x_s + 60, v_l=31)
    write_pair(tmp_path, "p1", follower=3, leader=2, t=t, x_f=x_s - 50, v_f=29, x_l=x_s, v_l=30,
               length=14.0)
    gapped = np.concatenate([t[:85], t[90:]])  # a missing frame: runs of 85 and 30 frames
    write_pair(tmp_path, "p2", follower=5, leader=4, t=gapped, x_f=gapped * 30, v_f=30,
               x_l=gapped * 30 + 60, v_l=30)
    ps = read_leader_study_runs(tmp_path, progress=False)
    assert sorted(p.vehicle_ids for p in ps) == [(1, 2, 0), (2, 3, 0), (4, 5, 0)]
    assert ps.dropped["pair runs shorter than 80 frames"] == 1
    lead = next(p for p in ps if p.vehicle_ids == (1, 2, 0))
    assert len(lead) == 120 and lead.location == "p1"
    np.testing.assert_allclose(lead.x[1], x_s * FT, atol=1e-4)
    np.testing.assert_allclose(lead.v[0], 31 * FT, atol=1e-4)  # the leader's own speed
    np.testing.assert_allclose(lead.v[2], lead.v[1])  # the follower drives at the study's speed
    np.testing.assert_allclose(lead.gap[1], VIRTUAL_GAP)
    # the study's length (14 ft) comes from the pair it leads
    np.testing.assert_allclose(lead.x[1] - lead.x[2], VIRTUAL_GAP + 14 * FT, atol=1e-4)
    held = read_leader_study_runs(tmp_path, exclude={("p1", 3)}, progress=False)
    assert sorted(p.vehicle_ids for p in held) == [(1, 2, 0), (4, 5, 0)]
    assert held.dropped["pair files with a vehicle of a held-out platoon"] == 1
    assert np.isfinite(make_windows(held).x).all()


def test_ngsim_leader_study_runs_drop_the_held_out_frames_only(tmp_path):
    from crossfusor.data.loading import load_leader_study_runs
    from crossfusor.data.platoon import VIRTUAL_GAP

    rows = platoon_rows(n_frames=200, speeds_ft=(41.0, 40.0, 39.0), y0_ft=(300.0, 200.0, 100.0))
    lone = platoon_rows(n_frames=90, ids=(7, 8, 9), lane=3)
    lone = lone[lone[:, 0] != 9]  # 8 follows 7 with no follower: a pair, not a platoon
    lone[lone[:, 0] == 8, 15] = 0
    path = write_release(tmp_path / "rows.txt", np.concatenate([rows, lone]))
    (platoon,) = load_platoons(path, speed="published", cache=False, progress=False)
    ps = load_leader_study_runs(path, speed="published", progress=False)
    assert sorted((p.vehicle_ids, len(p)) for p in ps) == [((1, 2, 0), 200), ((2, 3, 0), 200),
                                                          ((7, 8, 0), 90)]
    front = next(p for p in ps if p.vehicle_ids == (1, 2, 0))
    np.testing.assert_allclose(front.x[:2], platoon.x[:2])
    np.testing.assert_allclose(front.gap[0], platoon.gap[0])
    np.testing.assert_allclose(front.v[2], front.v[1])  # the virtual follower keeps the study's speed
    np.testing.assert_allclose(front.gap[1], VIRTUAL_GAP)
    np.testing.assert_allclose(front.x[1] - front.x[2], VIRTUAL_GAP + 15 * FT, atol=1e-4)
    # vehicle 2 held out in frames 91-120: both runs it is in lose those 30 frames, and split
    held = {(platoon.location, 2): [(91, 121)]}
    ps = load_leader_study_runs(path, held_out=held, speed="published", progress=False)
    assert sorted((p.vehicle_ids, p.first_frame, len(p)) for p in ps) == [
        ((1, 2, 0), 1, 90), ((1, 2, 0), 121, 80), ((2, 3, 0), 1, 90), ((2, 3, 0), 121, 80),
        ((7, 8, 0), 1, 90)]
    assert ps.dropped["frames with a vehicle of a held-out platoon"] == 60
    ps = load_leader_study_runs(path, held_out={(platoon.location, 3): [(51, 201)]},
                                speed="published", progress=False)
    assert sorted((p.vehicle_ids, len(p)) for p in ps) == [((1, 2, 0), 200), ((7, 8, 0), 90)]
    assert ps.dropped["runs shorter than 80 frames"] == 1  # (2, 3) keeps 50 frames
    assert np.isfinite(make_windows(ps).x).all()
    save_platoons(ps, tmp_path / "runs.npz")
    with pytest.raises(DataError, match="runs.npz: a platoon file has no leader-study runs"):
        load_leader_study_runs(tmp_path / "runs.npz", progress=False)


def test_platoon_file_round_trip_and_detection(tmp_path):
    ps = load_platoons(write_release(tmp_path / "s.txt", platoon_rows(90)), cache=False,
                       progress=False)
    out = save_platoons(PlatoonSet.concat([ps, ps]), tmp_path / "p.npz")
    assert detect_kind(out) == "platoons"
    back = load_platoon_file(out)
    assert len(back) == 2 and back.dropped == {k: 2 * v for k, v in ps.dropped.items()}
    np.testing.assert_array_equal(back[1].x, ps[0].x)
    assert back[0].source == ps[0].source and back[0].vehicle_ids == ps[0].vehicle_ids


def test_cache_returns_the_same_platoons(tmp_path):
    path = write_release(tmp_path / "s.txt", platoon_rows(90))
    first = load_platoons(path, progress=False)
    second = load_platoons(path, progress=False)  # from the cache
    np.testing.assert_array_equal(first[0].x, second[0].x)
    path.write_text(path.read_text().replace(" 2 1 3 ", " 2 1 0 ", 1))  # content change
    assert len(load_platoons(path, progress=False)[0]) < 90


def test_smoothing_keeps_length_and_constant_speed(tmp_path):
    path = write_release(tmp_path / "s.txt", platoon_rows(90))
    raw = load_platoons(path, progress=False)
    sm = load_platoons(path, smooth=5, progress=False)
    np.testing.assert_allclose(sm[0].v, raw[0].v, atol=1e-9)
    np.testing.assert_allclose(sm[0].x[:, 2:-2], raw[0].x[:, 2:-2], atol=1e-9)
    np.testing.assert_allclose(sm[0].gap[:, 2:-2], raw[0].gap[:, 2:-2], atol=1e-9)


def test_causal_speeds_are_the_published_ones_two_frames_earlier(tmp_path):
    """v_Vel looks two frames ahead; the default reads it two frames late, and a
    vehicle's first two frames, with no causal speed, are left out and counted."""
    rows = platoon_rows(n_frames=120)
    rows[:, 11] = 40.0 + 0.1 * (rows[:, 1] - 1)  # v_Vel [ft/s] grows by 0.1 a frame
    path = write_release(tmp_path / "v.txt", rows)
    (pub,) = load_platoons(path, speed="published", cache=False, progress=False)
    causal = load_platoons(path, cache=False, progress=False)
    (cau,) = causal
    assert cau.first_frame == pub.first_frame + 2 and len(cau) == len(pub) - 2
    np.testing.assert_allclose(cau.v, pub.v[:, :-2], atol=1e-9)  # frame f holds v_Vel of f - 2
    np.testing.assert_allclose(cau.x, pub.x[:, 2:])  # positions as recorded
    assert causal.dropped["frames without a causal speed (a vehicle's first 2 frames)"] == 2
    with pytest.raises(ValueError, match="speed must be one of"):
        load_platoons(path, speed="smoothed", cache=False, progress=False)
