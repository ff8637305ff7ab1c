"""The benchmark's printed report, remade from its JSON files, so RESULTS.md copies
numbers and never retypes them.

    python benchmarks/tables.py benchmarks/results/headline-test.json [more.json ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from crossfusor.evaluation.benchmark import report


def table(path: Path) -> str:
    return f"`{Path(path).name}`\n\n" + report(json.loads(Path(path).read_text()))


if __name__ == "__main__":
    print("\n\n".join(table(Path(p)) for p in sys.argv[1:]))
