"""A forecaster's shipping rule, applied to benchmark --json files of the val part.

    python benchmarks/ship_forecaster.py \\
        --view benchmarks/results/origin-val-none.json:us101 \\
        --view benchmarks/results/origin-val-noise0.12.json:i80-pairs \\
        --candidate origin --incumbent crossfusor-ngsim \\
        --ship runs/crossfusor-ngsim-origin.pt crossfusor/pretrained/crossfusor-ngsim.pt

A view is one source of one file (SOURCE: a part of its --data path that names one source).
A model's rule score is its RMSE / CV, averaged over the file's horizons and then over the
views. The candidate wins if its score is lower than the incumbent's; with --ship, its
checkpoint is then copied over the incumbent's, and left where it is otherwise. The scores and
the verdict are printed either way. `--ahead-of FILE.json:SOURCE:MODEL` adds a condition: on that view
the candidate's RMSE / CV must also be below MODEL's (a baseline, say) at every horizon.

A winner's --ship FROM must make the forecasts the views scored: its forecast digest (weights,
statistics, config and sample centre; `crossfusor.checkpoint.forecast_digest`) must be the one
every view records for the candidate. A calibrated copy of the scored file passes; another
model does not. A view scored before the digest was recorded is checked through the file it
names, if that still has the sha256 recorded. An ensemble ships as its members: FROM and TO
join as many files by '+' (A.pt+B.pt), FROM's members must be the ones every view scored, in
any order, and each is copied to the TO file in its place.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np
from tables import read_result

from crossfusor.checkpoint import file_sha256, forecast_digest
from crossfusor.errors import CheckpointError, ConfigError, DataError


def source_part(result: dict, source: str, model: str, where: str) -> dict:
    """`model`'s figures on the one source of `result` whose path contains `source`."""
    if model not in result["models"]:
        raise DataError(f"{where}: no model {model!r} (it has {', '.join(result['models'])})")
    parts = result["models"][model].get("by_source", {})
    names = [s for s in parts if source in s]
    if len(names) != 1:
        raise DataError(f"{where}: {source!r} names {len(names)} of its sources (it has: {', '.join(parts) or 'none'})")
    return parts[names[0]]


def view_ratios(result: dict, source: str, model: str, where: str) -> np.ndarray:
    """[H] RMSE / CV of `model` on the one source of `result` whose path contains `source`."""
    ratios = source_part(result, source, model, where).get("rmse_ratio_cv")
    if ratios is None:
        raise DataError(f"{where}: no RMSE / CV for {model!r} (scored without cv?)")
    ratios = np.asarray([np.nan if r is None else r for r in ratios], dtype=float)
    if not np.all(np.isfinite(ratios)):
        raise DataError(f"{where}: RMSE / CV of {model!r} is not a number at some horizon (CV exact there?)")
    return ratios


def read_views(views: list[tuple[Path, str]]) -> dict[Path, dict]:
    """Each view's file, read once; val-part files only."""
    results = {}
    for path, _ in views:
        results[path] = read_result(path)
        if results[path].get("split") != "val":
            raise DataError(f"{path}: scored on the {results[path].get('split')!r} part; a rule reads val")
    return results


def rule_scores(views: list[tuple[Path, str]], models: list[str], results: dict[Path, dict]
                ) -> dict[str, list[np.ndarray]]:
    """Each model's RMSE / CV per view (the rule's inputs), from the views' files (`read_views`)."""
    scores = {m: [view_ratios(results[path], source, m, f"{path}:{source}") for path, source in views]
              for m in models}
    if len({len(r) for rows in scores.values() for r in rows}) != 1:
        raise DataError("the views have different horizons: " + ", ".join(str(p) for p, _ in views))
    return scores


def scored_digests(results: dict[Path, dict], model: str) -> set[tuple[str, ...]]:
    """Per view's file, the forecast digests of the checkpoints it scored for `model` (an
    ensemble's members sorted), as one set."""
    digests = set()
    for path, result in results.items():
        entries = result["models"][model].get("checkpoints")
        if not entries:
            raise DataError(f"{path}: {model!r} was not scored from a checkpoint file (none recorded), "
                            "so what it scored cannot be checked")
        member_digests = []
        for entry in entries:
            if "forecast_sha256" not in entry:  # an older file: check through the file it names
                named = Path(entry["path"])
                if not named.is_file() or file_sha256(named) != entry["sha256"]:
                    raise DataError(f"{path}: {model!r} was scored from {named}, which is gone or has changed "
                                    "since, and the file records no forecast digest")
                entry = {**entry, "forecast_sha256": forecast_digest(named)}
            member_digests.append(entry["forecast_sha256"])
        digests.add(tuple(sorted(member_digests)))
    return digests


def check_scored(results: dict[Path, dict], model: str, paths: list[Path]) -> None:
    """DataError unless the files `paths` (an ensemble's members, in any order) make the
    forecasts every view's file scored for `model`."""
    scored = scored_digests(results, model)
    if len(scored) != 1:
        raise DataError(f"the views scored {len(scored)} different {model!r} models")
    if tuple(sorted(forecast_digest(p) for p in paths)) not in scored:
        raise DataError(f"--ship: {'+'.join(str(p) for p in paths)} does not make the forecasts the views "
                        f"scored for {model!r} (other weights, statistics, centre or members); nothing copied")


def parse_view(spec: str) -> tuple[Path, str]:
    path, sep, source = spec.rpartition(":")
    if not sep or not path or not source:
        raise ConfigError(f"--view {spec!r}: expected FILE:SOURCE")
    return Path(path), source


def parse_ahead(spec: str, flag: str = "--ahead-of") -> tuple[Path, str, str]:
    """FILE.json:SOURCE:MODEL; MODEL may hold a sampler (NAME:ddim10+mu), SOURCE no ':'."""
    path, sep, rest = spec.partition(".json:")
    source, colon, model = rest.partition(":")
    if not sep or not path or not source or not colon or not model:
        raise ConfigError(f"{flag} {spec!r}: expected FILE.json:SOURCE:MODEL")
    return Path(path + ".json"), source, model


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--view", action="append", required=True, metavar="FILE:SOURCE",
                   help="one source of one benchmark --json file of the val part (repeatable)")
    p.add_argument("--candidate", required=True, metavar="NAME", help="the model that may replace ...")
    p.add_argument("--incumbent", required=True, metavar="NAME", help="... the shipped one, named as in the files")
    p.add_argument("--ship", nargs=2, metavar=("FROM", "TO"),
                   help="copy the candidate's checkpoint FROM over TO if it wins (an ensemble: "
                        "A.pt+B.pt onto as many files)")
    p.add_argument("--ahead-of", action="append", default=[], metavar="FILE.json:SOURCE:MODEL",
                   help="a condition besides the rule score: on that view the candidate's RMSE / CV is "
                        "below MODEL's at every horizon (repeatable)")
    args = p.parse_args(argv)
    try:
        views = [parse_view(v) for v in args.view]
        aheads = [parse_ahead(a) for a in args.ahead_of]
        sources, targets = ([[Path(f) for f in given.split("+")] for given in args.ship] if args.ship
                            else ([], []))
        if len(sources) != len(targets):
            raise ConfigError(f"--ship: {len(sources)} files to copy ({args.ship[0]}) onto {len(targets)} "
                              f"({args.ship[1]})")
        for given, files in zip(args.ship or (), (sources, targets)):
            if any(not f.name for f in files) or len(set(files)) != len(files):
                raise ConfigError(f"--ship: {given}: every file named once, none empty")
        for f in sources:
            if not f.is_file():
                raise ConfigError(f"--ship: {f}: no such file")
        for f in targets:
            if not f.parent.is_dir():
                raise ConfigError(f"--ship: {f}: no folder {f.parent}")
        results = read_views(views + [(path, source) for path, source, _ in aheads])
        scores = rule_scores(views, [args.candidate, args.incumbent], results)
        conditions = [(path, source, model,
                       *(view_ratios(results[path], source, m, f"{path}:{source}") for m in (args.candidate, model)))
                      for path, source, model in aheads]
        horizons = len(scores[args.candidate][0])
        for path, source, model, mine, _ in conditions:
            if len(mine) != horizons:
                raise DataError(f"--ahead-of {path}:{source}:{model}: other horizons than the views'")
    except (ConfigError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("| model | view | " + " | ".join(f"h{k + 1}" for k in range(horizons)) + " | mean |")
    print("|---|---|" + "---:|" * (horizons + 1))
    for model, rows in scores.items():
        for (path, source), r in zip(views, rows):
            print(f"| {model} | {path.name}:{source} | " + " | ".join(f"{x:.3f}" for x in r) + f" | {r.mean():.3f} |")
    total = {m: float(np.mean([r.mean() for r in rows])) for m, rows in scores.items()}
    wins = total[args.candidate] < total[args.incumbent]
    for path, source, model, mine, theirs in conditions:
        behind = [k + 1 for k in range(horizons) if not mine[k] < theirs[k]]
        print(f"ahead of {model} on {path.name}:{source} at every horizon: " + ("yes" if not behind else
              "no, not at h" + ", h".join(map(str, behind))) + " (" + ", ".join(
              f"{a:.3f} / {b:.3f}" for a, b in zip(mine, theirs)) + ")")
        wins = wins and not behind
    verdict = (f"{args.candidate} replaces {args.incumbent}" if wins
               else f"{args.incumbent} stays ({args.candidate} does not beat it)")
    print(f"rule score (mean RMSE / CV over horizons and views): {args.candidate} {total[args.candidate]:.3f}, "
          f"{args.incumbent} {total[args.incumbent]:.3f}" + (" (and the conditions above)" if conditions else "")
          + f": {verdict}")
    if args.ship and wins:
        try:
            check_scored({path: results[path] for path, _ in views}, args.candidate, sources)
        except (CheckpointError, DataError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        for source, target in zip(sources, targets):
            shutil.copyfile(source, target)
            print(f"copied {source} -> {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
