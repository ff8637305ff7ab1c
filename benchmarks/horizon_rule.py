"""A horizon-by-horizon rule between two recipes, each the mean of one or more seeds, applied
to benchmark --json files.

    python benchmarks/horizon_rule.py \\
        --candidate benchmarks/results/cross-widespeed6-i80-VIEW.json:widespeed6 \\
        --candidate benchmarks/results/cross-widespeed6seeds-i80-VIEW.json:s1 \\
        --candidate benchmarks/results/cross-widespeed6seeds-i80-VIEW.json:s2 \\
        --incumbent benchmarks/results/cross-speed-i80-VIEW.json:std \\
        --incumbent benchmarks/results/cross-checkseeds-i80-VIEW.json:s1 \\
        --incumbent benchmarks/results/cross-checkseeds-i80-VIEW.json:s2 \\
        --lower 3 to-us101:us101 \\
        --within 0.01 val-none:i80-pairs --within 0.01 val-noise0.12:i80-pairs

A member is FILE.json:MODEL, one seed of a recipe (MODEL as the file names it, a sampler
and all: `aug:ddim10+mu`); VIEW in FILE stands for each view's name. A view
is NAME:SOURCE: the files with NAME for VIEW, and the one source of each whose --data path
contains SOURCE. A recipe's figure in a view is its members' mean RMSE / CV at each horizon.
The candidate passes if, in every --lower view, it is lower than the incumbent at K or more
horizons; in every --mean-lower view, its mean over the horizons is lower by M or more; and, in
every --within view, it is above the incumbent by no more than M at any horizon. The members
of a view must have scored the same windows (data, part, seed, stride, perturbation and count).
Every file is read and checked before anything is printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from ship_forecaster import view_ratios
from tables import read_result

from crossfusor.errors import ConfigError, DataError

PLACEHOLDER = "VIEW"
SAME_WINDOWS = ("data", "split", "seed", "split_seed", "stride", "perturb", "n_windows")


def parse_member(spec: str, flag: str) -> tuple[str, str]:
    """(FILE with VIEW in it, MODEL) from FILE:MODEL. FILE ends in .json, so a model named with its
    sampler (`aug:ddim10+mu`) keeps its colon."""
    path, sep, model = spec.partition(".json:")
    path = path + ".json" if sep else ""
    if not sep or not path or not model:
        raise ConfigError(f"{flag} {spec!r}: expected FILE.json:MODEL")
    if PLACEHOLDER not in Path(path).name:
        raise ConfigError(f"{flag} {spec!r}: the file's name must hold {PLACEHOLDER}, for each view's name")
    return path, model


def parse_view(spec: str, flag: str) -> tuple[str, str]:
    """(NAME, SOURCE) from NAME:SOURCE."""
    name, sep, source = spec.partition(":")
    if not sep or not name or not source:
        raise ConfigError(f"{flag} {spec!r}: expected NAME:SOURCE")
    return name, source


def recipe_rows(members: list[tuple[str, str]], view: tuple[str, str], cache: dict[Path, dict],
                first: dict[str, tuple[Path, dict]]) -> list[tuple[str, np.ndarray]]:
    """(member's label, its [H] RMSE / CV) per member in one view, every file checked to have
    scored the windows of the view's first file (`first`, by view name, filled on first use)."""
    name, source = view
    rows = []
    for pattern, model in members:
        path = Path(pattern.replace(PLACEHOLDER, name))
        if path not in cache:
            cache[path] = read_result(path)
        result = cache[path]
        keys = {k: result.get(k) for k in SAME_WINDOWS}
        seen, expect = first.setdefault(name, (path, keys))
        if keys != expect:
            differ = ", ".join(f"{k} {expect[k]!r} against {keys[k]!r}"
                               for k in SAME_WINDOWS if keys[k] != expect[k])
            raise DataError(f"{path}: scored other windows than {seen} ({differ})")
        rows.append((f"{path.name}:{model}", view_ratios(result, source, model, f"{path}:{source}")))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--candidate", action="append", required=True, metavar="FILE.json:MODEL",
                   help="one seed of the recipe that may replace the one in use (repeatable)")
    p.add_argument("--incumbent", action="append", required=True, metavar="FILE.json:MODEL",
                   help="one seed of the recipe in use (repeatable)")
    p.add_argument("--lower", nargs=2, action="append", default=[], metavar=("K", "NAME:SOURCE"),
                   help="the candidate must be lower at K or more horizons in this view (repeatable)")
    p.add_argument("--mean-lower", nargs=2, action="append", default=[], metavar=("M", "NAME:SOURCE"),
                   help="the candidate's mean over the horizons must be lower by M of CV or more here "
                        "(repeatable)")
    p.add_argument("--within", nargs=2, action="append", default=[], metavar=("M", "NAME:SOURCE"),
                   help="the candidate may be above by no more than M of CV at any horizon here (repeatable)")
    args = p.parse_args(argv)
    try:
        sides = {"candidate": [parse_member(m, "--candidate") for m in args.candidate],
                 "incumbent": [parse_member(m, "--incumbent") for m in args.incumbent]}
        for side, members in sides.items():
            if len(set(members)) != len(members):
                raise ConfigError(f"--{side}: a member is named twice")
        rules = []
        given_rules = (("--lower", args.lower), ("--mean-lower", args.mean_lower), ("--within", args.within))
        for flag, given in given_rules:
            for value, view in given:
                try:
                    number = int(value) if flag == "--lower" else float(value)
                except ValueError:
                    kind = "an integer" if flag == "--lower" else "a number"
                    raise ConfigError(f"{flag} {value!r}: not {kind}") from None
                least = 1 if flag == "--lower" else 0
                if not np.isfinite(number) or number < least:
                    raise ConfigError(f"{flag} {value!r}: must be {least} or more")
                rules.append((flag, number, parse_view(view, flag)))
        if not rules:
            raise ConfigError("no rule: give --lower K NAME:SOURCE, --mean-lower M NAME:SOURCE "
                              "or --within M NAME:SOURCE")
        cache: dict[Path, dict] = {}
        first: dict[str, tuple[Path, dict]] = {}
        scored = [(rule, {side: recipe_rows(m, rule[2], cache, first) for side, m in sides.items()})
                  for rule in rules]
        for (flag, number, view), rows in scored:
            horizons = {len(r) for side in rows.values() for _, r in side}
            if len(horizons) != 1:
                raise DataError(f"view {view[0]}: the files have different horizons")
            if flag == "--lower" and number > (h := horizons.pop()):
                raise ConfigError(f"--lower {number}: more than the {h} horizons")
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    passes = True
    for (flag, number, (name, source)), rows in scored:
        mean = {side: np.mean([r for _, r in side_rows], axis=0) for side, side_rows in rows.items()}
        diff = mean["candidate"] - mean["incumbent"]
        h = len(diff)
        seconds = cache[first[name][0]].get("horizons_s") or [f"h{k + 1}" for k in range(h)]
        print(f"### {name}:{source}\n")
        labels = [f"{s:g} s" if isinstance(s, (int, float)) else s for s in seconds]
        print("| RMSE / CV | " + " | ".join(labels) + " |")
        print("|---|" + "---:|" * h)
        for side, side_rows in rows.items():
            for label, r in side_rows:
                print(f"| {side}: {label} | " + " | ".join(f"{x:.3f}" for x in r) + " |")
            cells = " | ".join(f"{x:.3f}" for x in mean[side])
            print(f"| **{side}, mean of {len(side_rows)}** | {cells} |")
        print("| candidate - incumbent | " + " | ".join(f"{x:+.3f}" for x in diff) + " |\n")
        if flag == "--lower":
            count = int((diff < 0).sum())
            ok = count >= number
            print(f"lower at {count} of {h} horizons, {number} needed: {'met' if ok else 'not met'}\n")
        elif flag == "--mean-lower":
            new, old = float(mean["candidate"].mean()), float(mean["incumbent"].mean())
            ok = old - new >= number - 1e-12
            verdict = "met" if ok else "not met"
            print(f"mean over the horizons {new:.4f} against {old:.4f}, lower by {old - new:+.4f}, "
                  f"{number:g} needed: {verdict}\n")
        else:
            worst = float(diff.max())
            ok = worst <= number
            verdict = "met" if ok else "not met"
            print(f"most above the incumbent: {worst:+.3f} of CV, {number:g} allowed: {verdict}\n")
        passes &= ok
    print("the candidate passes: it replaces the incumbent" if passes
          else "the candidate fails: the incumbent stays")
    return 0


if __name__ == "__main__":
    sys.exit(main())
