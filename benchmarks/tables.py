"""The benchmark's printed report, remade from its JSON files, so RESULTS.md copies
numbers and never retypes them.

    python benchmarks/tables.py benchmarks/results/headline-test.json [more.json ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from crossfusor.errors import DataError
from crossfusor.evaluation.benchmark import report


def read_result(path: Path) -> dict:
    """One benchmark --json file; a DataError for a missing or unreadable one."""
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    try:
        r = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not a readable JSON file ({exc})") from None
    if not isinstance(r, dict) or "models" not in r:
        raise DataError(f"{path}: not a benchmark --json file")
    return r


def table(path: Path) -> str:
    return f"`{Path(path).name}`\n\n" + report(read_result(Path(path)))


def main(argv: list[str] | None = None) -> int:
    """Print the report of every file in `argv`; a missing or unreadable file is one line, exit code 2."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", type=Path, metavar="FILE", help="crossfusor-benchmark --json files")
    args = p.parse_args(argv)
    try:
        tables = [table(f) for f in args.files]  # every file read before anything is printed
    except DataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n\n".join(tables))
    return 0


if __name__ == "__main__":
    sys.exit(main())
