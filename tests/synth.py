"""Small synthetic NGSIM files with known answers, written by the tests themselves."""

from __future__ import annotations

from pathlib import Path

import numpy as np

FT = 0.3048
GLOBAL_T0 = 1118846978900  # [ms] epoch of frame 0 of the US-101 07:50 period


def platoon_rows(n_frames: int = 100, first_frame: int = 1, ids=(1, 2, 3), lane: int = 2,
                 speeds_ft=(40.0, 40.0, 40.0), y0_ft=(200.0, 150.0, 100.0),
                 length_ft: float = 15.0) -> np.ndarray:
    """[3 * n_frames, 18] release-layout rows: leader, study, follower at constant speed."""
    frames = np.arange(first_frame, first_frame + n_frames)
    lead, stu, fol = ids
    pre = {lead: 0, stu: lead, fol: stu}
    nxt = {lead: stu, stu: fol, fol: 0}
    rows = []
    for vid, v, y0 in zip(ids, speeds_ft, y0_ft):
        for f in frames:
            y = y0 + v * (f - first_frame) * 0.1
            rows.append([vid, f, n_frames, GLOBAL_T0 + 100 * f, 12.0, y, 0.0, 0.0, length_ft,
                         6.0, 2, v, 0.0, lane, pre[vid], nxt[vid], 0.0, 0.0])
    return np.array(rows, dtype=float)


def write_release(path: Path, rows: np.ndarray) -> Path:
    fmt = ["%d", "%d", "%d", "%d"] + ["%.3f"] * 4 + ["%.3f", "%.3f", "%d", "%.3f", "%.3f",
                                                      "%d", "%d", "%d", "%.3f", "%.3f"]
    np.savetxt(path, rows, fmt=fmt, delimiter=" ")
    return path


EXPORT_HEADER = ("Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,"
                 "v_length,v_Width,v_Class,v_Vel,v_Acc,Lane_ID,O_Zone,D_Zone,Int_ID,Section_ID,"
                 "Direction,Movement,Preceding,Following,Space_Headway,Time_Headway,Location")


def write_export(path: Path, parts: list[tuple[np.ndarray, str]]) -> Path:
    """CSV export layout: release columns rearranged, extra columns, a Location column."""
    lines = [EXPORT_HEADER]
    for rows, loc in parts:
        for r in rows:
            vals = [f"{int(r[0])}", f"{int(r[1])}", f"{int(r[2])}", f"{int(r[3])}",
                    *(f"{x:.3f}" for x in r[4:8]), f"{r[8]:.3f}", f"{r[9]:.3f}", f"{int(r[10])}",
                    f"{r[11]:.3f}", f"{r[12]:.3f}", f"{int(r[13])}", "", "", "", "", "",
                    "", f"{int(r[14])}", f"{int(r[15])}", f"{r[16]:.3f}", f"{r[17]:.3f}", loc]
            lines.append(",".join(vals))
    path.write_text("\n".join(lines) + "\n")
    return path


PAIR_HEADER = "t,x_follower,v_follower,a_follower,x_leader,v_leader,a_leader,leader_length,spacing,dv"


def write_pair(folder: Path, period: str, follower: int, leader: int, t: np.ndarray,
               x_f: np.ndarray, v_f: float, x_l: np.ndarray, v_l: float, length: float = 15.0) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{period}_f{follower}_l{leader}.csv"
    rows = [PAIR_HEADER]
    for i, ti in enumerate(t):
        rows.append(f"{ti:.1f},{x_f[i]:.4f},{v_f:.4f},0,{x_l[i]:.4f},{v_l:.4f},0,{length},"
                    f"{x_l[i] - x_f[i] - length:.4f},{v_f - v_l:.4f}")
    path.write_text("\n".join(rows) + "\n")
    return path
