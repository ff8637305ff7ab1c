"""Cold and cached load time of the shared NGSIM sources, and window cutting.

    python benchmarks/load_time.py --seed 0

Cold: parsing with an empty cache folder; cached: the second load. Prints a
markdown table; the figures in RESULTS.md come from it.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NGSIM = ROOT.parent / "shared" / "data" / "ngsim"
SOURCES = [NGSIM / "us101-0750am-0805am-first65535rows.txt", NGSIM / "i80-pairs"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seed", type=int, default=0, help="unused (no randomness); kept for uniformity")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["CROSSFUSOR_CACHE"] = cache
        from crossfusor import PlatoonSet, load_platoons, make_windows

        print("| source | platoons | frames | cold load [s] | cached load [s] |")
        print("|---|---:|---:|---:|---:|")
        sets = []
        for src in SOURCES:
            cold = []
            for _ in range(args.repeat):
                for f in Path(cache).glob("*"):
                    f.unlink()
                t = time.perf_counter()
                ps = load_platoons(src, progress=False)
                cold.append(time.perf_counter() - t)
            warm = []
            for _ in range(args.repeat):
                t = time.perf_counter()
                ps = load_platoons(src, progress=False)
                warm.append(time.perf_counter() - t)
            sets.append(ps)
            print(f"| {src.name} | {len(ps)} | {ps.n_frames} | {min(cold):.3f} | {min(warm):.3f} |")
        both = PlatoonSet.concat(sets)
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            w = make_windows(both)
            times.append(time.perf_counter() - t)
        print(f"\nwindows (stride 1) from both: {len(w)} in {min(times):.3f} s (best of {args.repeat})")


if __name__ == "__main__":
    main()
