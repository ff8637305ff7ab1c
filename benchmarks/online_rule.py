"""The rule that chooses the online band's window size, applied to benchmark --json files.

    python benchmarks/online_rule.py benchmarks/results/online-val-*.json \\
        benchmarks/results/online-cross-i80-to-us101.json

A view is one source of one file, for every sampling model the file scored with an online
band. For each window size the files share, the (view, horizon) pairs whose 90% band covers
85-95% are counted; the most wins, a tie going to the least mean |coverage - 0.90|. The
offline band's count is printed beside them. Every file is read, and every size checked to be
in all of them, before anything is printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tables import read_result

from crossfusor.diffusion.online import LEVEL
from crossfusor.errors import DataError

LOW, HIGH = 0.85, 0.95


def views(paths: list[Path]) -> list[tuple[str, list[float], dict[int, list[float]]]]:
    """(name, the offline band's coverage, {window size: the online band's}) per view."""
    out = []
    for path in paths:
        r = read_result(path)
        for model, entry in r["models"].items():
            if not entry.get("online_band"):
                continue
            for src, part in entry["by_source"].items():
                online = {o["window"]: o["coverage90"] for o in part.get("online_band", [])}
                out.append((f"{path.name}: {model}, {Path(src).name}", part["coverage90"], online))
    if not out:
        raise DataError(f"no model with an online band in {', '.join(map(str, paths))}")
    return out


def choose(scored: list[tuple[str, list[float], dict[int, list[float]]]]) -> tuple[int, dict[int, tuple[int, float]]]:
    """The winning size, and (pairs within the range, mean |coverage - 0.90|) per size.

    Raises:
        DataError: if the views do not all hold the same sizes.
    """
    sizes = set(scored[0][2])
    for name, _, online in scored:
        if set(online) != sizes:
            raise DataError(f"{name}: online band sizes {sorted(online)}, where the others have {sorted(sizes)}")
    score = {}
    for n in sorted(sizes):
        cov = np.array([online[n] for _, _, online in scored])
        score[n] = (int(((cov >= LOW) & (cov <= HIGH)).sum()), float(np.abs(cov - LEVEL).mean()))
    best = min(score, key=lambda n: (-score[n][0], score[n][1]))
    return best, score


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", type=Path, metavar="FILE", help="crossfusor-benchmark --json files")
    args = p.parse_args(argv)
    try:
        scored = views(args.files)
        best, score = choose(scored)
    except DataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sizes = sorted(score)
    print("| view | offline band covers | " + " | ".join(f"online, last {n}" for n in sizes) + " |")
    print("|---|---|" + "---|" * len(sizes))
    for name, offline, online in scored:
        cells = [" / ".join(f"{c:.2f}" for c in cov) for cov in (offline, *(online[n] for n in sizes))]
        print(f"| {name} | " + " | ".join(cells) + " |")
    pairs = len(scored) * len(scored[0][1])
    offline = np.array([o for _, o, _ in scored])
    print(f"\npairs within {LOW:.0%}-{HIGH:.0%} of {pairs}: offline band "
          f"{int(((offline >= LOW) & (offline <= HIGH)).sum())}; "
          + "; ".join(f"online, last {n}: {score[n][0]} (mean |coverage - 0.90| {score[n][1]:.4f})" for n in sizes))
    print(f"chosen: the latest {best} outcomes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
