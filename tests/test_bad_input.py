from __future__ import annotations

import numpy as np
import pytest

from crossfusor import DataError, load_platoons, make_windows, split_windows
from tests.synth import platoon_rows, write_pair, write_release


def _load(path, **kw):
    return load_platoons(path, cache=False, progress=False, **kw)


def _edit_field(path, line_index, field, value):
    """Replace one whitespace-separated field of one line of a release file."""
    lines = path.read_text().splitlines()
    f = lines[line_index].split()
    f[field] = value
    lines[line_index] = " ".join(f)
    path.write_text("\n".join(lines) + "\n")


def test_missing_file(tmp_path):
    with pytest.raises(DataError, match="nope.txt: no such file"):
        _load(tmp_path / "nope.txt")


def test_wrong_column_count_names_line(tmp_path):
    path = write_release(tmp_path / "s.txt", platoon_rows(90))
    lines = path.read_text().splitlines()
    lines[41] = " ".join(lines[41].split()[:17])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"s.txt:42: expected 18 columns, found 17"):
        _load(path)


def test_non_numeric_value_names_line_column_value(tmp_path):
    path = write_release(tmp_path / "s.txt", platoon_rows(90))
    _edit_field(path, 9, 5, "abc")
    with pytest.raises(DataError, match=r"s.txt:10: Local_Y is 'abc', not a number"):
        _load(path)


def test_nan_value_names_line(tmp_path):
    path = write_release(tmp_path / "s.txt", platoon_rows(90))
    _edit_field(path, 4, 11, "nan")
    with pytest.raises(DataError, match=r"s.txt:5: v_Vel is nan"):
        _load(path)


def test_duplicate_vehicle_frame_rows(tmp_path):
    rows = platoon_rows(90)
    path = write_release(tmp_path / "s.txt", np.vstack([rows, rows[7:8]]))
    with pytest.raises(DataError, match=r"s.txt:271: duplicate row for vehicle 1 at frame 8 \(first at line 8\)"):
        _load(path)


def test_csv_export_missing_column(tmp_path):
    path = tmp_path / "e.csv"
    path.write_text("Vehicle_ID,Frame_ID,Local_Y\n1,2,3\n")
    with pytest.raises(DataError, match=r"e.csv:1: header lacks column\(s\) Global_Time"):
        _load(path)


def test_csv_export_short_line(tmp_path):
    from tests.synth import write_export

    path = write_export(tmp_path / "e.csv", [(platoon_rows(90), "us-101")])
    lines = path.read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 1)[0]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"e.csv:6: expected 25 columns, found 24"):
        _load(path)


def test_unrecognised_file(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("1 2 3\n")
    with pytest.raises(DataError, match="x.txt:1: neither an NGSIM release line"):
        _load(path)


def test_empty_pair_folder(tmp_path):
    (tmp_path / "readme.txt").write_text("nothing")
    with pytest.raises(DataError, match="a folder with no pair files"):
        _load(tmp_path)


def test_pair_file_bad_header_and_time(tmp_path):
    t = np.round(np.arange(0, 9, 0.1), 1)
    p = write_pair(tmp_path, "p", 2, 1, t, t * 10, 10, t * 10 + 30, 10)
    p.write_text(p.read_text().replace("spacing", "gap"))
    with pytest.raises(DataError, match="header is"):
        _load(tmp_path)
    p = write_pair(tmp_path, "p", 2, 1, t, t * 10, 10, t * 10 + 30, 10)
    lines = p.read_text().splitlines()
    lines[3] = lines[2]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"_f2_l1.csv:4: t = 0.1 does not increase"):
        _load(tmp_path)


def test_split_that_ends_up_empty(tmp_path):
    ps = _load(write_release(tmp_path / "s.txt", platoon_rows(90)))
    w = make_windows(ps)
    with pytest.raises(DataError, match="too short for a train/val/test time split"):
        split_windows(w, ps, "test", seed=0)
    assert len(split_windows(w, ps, "all")["test"]) == len(w)


def test_an_output_path_is_checked_before_any_work_and_nothing_is_left_behind(tmp_path):
    from crossfusor.errors import ConfigError, check_writable

    check_writable("--json", tmp_path / "new" / "deeper" / "r.json")  # folders made later
    check_writable("--json", None)
    assert not (tmp_path / "new").exists() and list(tmp_path.iterdir()) == []  # the probe is gone
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match=r"--out .*file/x\.pt: cannot write under .*file \(.*is not a folder\)"):
        check_writable("--out", tmp_path / "file" / "x.pt")
    with pytest.raises(ConfigError, match="is a folder, not a file"):
        check_writable("--out", tmp_path)
