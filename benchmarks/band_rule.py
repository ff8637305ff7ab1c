"""Which of two 90% bands lies nearer the band target (85-95% covered), applied to benchmark
--json files.

    python benchmarks/band_rule.py \\
        --candidate benchmarks/results/period-dev-band6-recorded.json:i80-0515pm:band:ddim10+mu \\
        --incumbent benchmarks/results/period-dev-band6-recorded.json:i80-0515pm:factors:ddim10+mu

A band is FILE.json:SOURCE:MODEL: MODEL's coverage on the one source of FILE whose --data path
contains SOURCE (MODEL as the file names it, a sampler and all). Its miss is the furthest its
coverage lies outside [--low, --high] over the file's horizons (0 where it lies inside at every
one). The candidate passes if its miss is less than the incumbent's; a tie keeps the incumbent.
The two must have scored the same windows (data, part, seed, perturbation and count) at the
same sample count (fewer samples make a narrower band). Both files are read and checked before
anything is printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from horizon_rule import SAME_WINDOWS
from ship_forecaster import parse_ahead, source_part
from tables import read_result

from crossfusor.errors import ConfigError, DataError


def coverage(result: dict, source: str, model: str, where: str) -> np.ndarray:
    """[H] the 90% band's coverage of `model` on the one source of `result` naming `source`."""
    cover = source_part(result, source, model, where).get("coverage90")
    if not cover or any(c is None for c in cover):
        raise DataError(f"{where}: no 90% band coverage for {model!r} (a point forecast, or one sample?)")
    return np.asarray(cover, dtype=float)


def miss(cover: np.ndarray, low: float, high: float) -> float:
    """The furthest `cover` lies outside [low, high]; 0 inside at every horizon."""
    return float(np.max(np.maximum(low - cover, 0.0) + np.maximum(cover - high, 0.0)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--candidate", required=True, metavar="FILE.json:SOURCE:MODEL")
    p.add_argument("--incumbent", required=True, metavar="FILE.json:SOURCE:MODEL")
    p.add_argument("--low", type=float, default=0.85)
    p.add_argument("--high", type=float, default=0.95)
    args = p.parse_args(argv)
    try:
        if not 0 <= args.low < args.high <= 1:
            raise ConfigError(f"--low {args.low} --high {args.high}: need 0 <= low < high <= 1")
        specs = {flag: parse_ahead(given, flag)
                 for flag, given in (("--candidate", args.candidate), ("--incumbent", args.incumbent))}
        results = {path: read_result(path) for path, _, _ in specs.values()}
        first, second = (results[path] for path, _, _ in specs.values())
        for key in SAME_WINDOWS:
            if first.get(key) != second.get(key):
                raise DataError(f"the two bands scored other windows ({key}: {first.get(key)!r} against "
                                f"{second.get(key)!r})")
        covers = {flag: coverage(results[path], source, model, f"{flag} {path}:{source}")
                  for flag, (path, source, model) in specs.items()}
        counts = [results[path]["models"][model].get("samples") for path, _, model in specs.values()]
        if counts[0] != counts[1]:
            raise DataError(f"the two bands were scored at other sample counts ({counts[0]} against {counts[1]}); "
                            "fewer samples make a narrower band")
        if len({len(c) for c in covers.values()}) != 1:
            raise DataError("the two bands were scored at other horizons")
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    misses = {flag: miss(c, args.low, args.high) for flag, c in covers.items()}
    for flag, (path, source, model) in specs.items():
        print(f"{flag[2:]} {model} on {path.name}:{source}: covers " + " / ".join(f"{c:.3f}" for c in covers[flag])
              + f"; furthest outside {args.low:.2f}-{args.high:.2f}: {misses[flag]:.3f}")
    wins = misses["--candidate"] < misses["--incumbent"]
    print("the candidate's band replaces the incumbent's" if wins else "the incumbent's band stays")
    return 0


if __name__ == "__main__":
    sys.exit(main())
