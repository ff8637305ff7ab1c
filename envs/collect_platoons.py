"""Record every three-vehicle platoon in ``CrossfusorHighway`` traffic.

    python -m envs.collect_platoons --episodes 20 --seed 0 --out runs/rollouts.npz
    python -m envs.collect_platoons --episodes 20 --seed 2000 --brake-rate 0.06 --out runs/rollouts-brake.npz

Every vehicle on the road, not only the ego, is recorded at 10 Hz (lane,
position, speed, leader and follower in its lane); platoons are then cut
exactly as from NGSIM rows (`crossfusor.data.ngsim.extract_platoons`): a leader, a
study vehicle and a follower in one lane for at least 80 unbroken frames. The
ego drives by IDM, mapped onto its continuous action. The output is the
project's platoon file.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from crossfusor.data.ngsim import VehicleRows, extract_platoons
from crossfusor.data.platoon import PlatoonSet, save_platoons
from crossfusor.errors import ConfigError, check_writable
from envs.drivers import idm_action
from envs.highway import CrossfusorHighwayEnv


def record_frame(env: CrossfusorHighwayEnv, frame: int, vid: dict[int, int], rows: list) -> None:
    """Append one row per on-road vehicle: id, frame, front s [m], v, length, lane, preceding, following."""
    road = env.road
    for v in road.vehicles:
        if v.lane_index is None or not v.on_road:
            continue
        key = vid.setdefault(id(v), len(vid) + 1)
        lane = road.network.get_lane(v.lane_index)
        lead, foll = road.neighbour_vehicles(v, v.lane_index)
        pre = vid.setdefault(id(lead), len(vid) + 1) if lead is not None else 0
        fol = vid.setdefault(id(foll), len(vid) + 1) if foll is not None else 0
        s = lane.local_coordinates(v.position)[0] + v.LENGTH / 2
        rows.append((key, frame, s, float(v.speed), v.LENGTH, v.lane_index[2] + 1, pre, fol))


def collect(episodes: int, seed: int, config: dict | None = None, progress: bool = True,
            min_frames: int = 80) -> PlatoonSet:
    env = CrossfusorHighwayEnv(config=config)
    sets = []
    for ep in tqdm(range(episodes), desc="episodes", disable=not progress):
        env.reset(seed=seed + ep)
        vid: dict[int, int] = {}
        rows: list = []
        frame = 0
        record_frame(env, frame, vid, rows)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(idm_action(env))
            frame += 1
            record_frame(env, frame, vid, rows)
            done = term or trunc
        a = np.array(rows, dtype=np.float64)
        ps = extract_platoons(VehicleRows(
            vehicle=a[:, 0].astype(np.int64), frame=a[:, 1].astype(np.int64), y=a[:, 2], v=a[:, 3],
            length=a[:, 4], lane=a[:, 5].astype(np.int64), preceding=a[:, 6].astype(np.int64),
            following=a[:, 7].astype(np.int64), group=np.zeros(len(a), np.int64),
            line=np.arange(1, len(a) + 1), group_names=[f"rollout seed {seed + ep}"],
            source=f"CrossfusorHighway rollout seed {seed + ep}"), min_frames)
        sets.append(ps)
    return PlatoonSet.concat(sets)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--vehicles", type=int, default=None, help="vehicles_count (default: the env's)")
    p.add_argument("--duration", type=int, default=None, help="episode length [s]")
    p.add_argument("--brake-rate", type=float, default=None, metavar="R",
                   help="braking events per vehicle per second "
                        "(env config brake_rate; default the env's 0.02)")
    p.add_argument("--brake-ramp", type=float, default=None, metavar="T",
                   help="braking that builds up over T s (env config brake_ramp; default 0, sudden)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    for flag, value, ok, allowed in (
            ("--episodes", args.episodes, args.episodes >= 1, "at least 1"),
            ("--vehicles", args.vehicles, args.vehicles is None or args.vehicles >= 0, ">= 0"),
            ("--duration", args.duration, args.duration is None or args.duration >= 1, "at least 1"),
            ("--brake-rate", args.brake_rate, args.brake_rate is None or args.brake_rate >= 0, ">= 0"),
            ("--brake-ramp", args.brake_ramp, args.brake_ramp is None or args.brake_ramp >= 0, ">= 0")):
        if not ok:
            print(f"error: {flag} must be {allowed}, got {value}", file=sys.stderr)
            return 2
    try:
        check_writable("--out", args.out)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    config = {k: v for k, v in (("vehicles_count", args.vehicles), ("duration", args.duration),
                                ("brake_rate", args.brake_rate), ("brake_ramp", args.brake_ramp))
              if v is not None}
    t0 = time.perf_counter()
    try:
        platoons = collect(args.episodes, args.seed, config, progress=not args.no_progress)
    except ConfigError as exc:  # a setting the env refuses that the checks above let through
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    save_platoons(platoons, args.out)
    print(f"{len(platoons)} platoons ({platoons.n_frames} platoon frames) from {args.episodes} "
          f"episodes in {wall:.1f} s: {len(platoons) / wall:.2f} platoons/s -> {args.out}")
    print(f"left out: {platoons.dropped}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
