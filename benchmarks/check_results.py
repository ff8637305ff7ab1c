"""Rerun every table command in RESULTS.md that reads committed files, and
check that it prints the table that follows it.

    python benchmarks/check_results.py [--only acc_table,acc_paired]

A command is a backtick span holding ``python benchmarks/acc_table.py ...`` or
``python benchmarks/acc_paired.py ...`` (it may wrap over lines; brace and glob
patterns are expanded by bash, from the repository root). Its output's first
Markdown table is compared, line by line, with the first table after the span
in RESULTS.md. Prints one line per command and exits 1 when any differs or
fails, naming the line of RESULTS.md where the command stands.
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ("acc_table", "acc_paired")


def first_table(lines: list[str]) -> list[str]:
    """The first block of consecutive lines starting with '|'."""
    out: list[str] = []
    for line in lines:
        if line.startswith("|"):
            out.append(line.rstrip())
        elif out:
            break
    return out


def commands(text: str, scripts: tuple[str, ...]) -> list[tuple[int, str, list[str]]]:
    """(line number, command, the table after it) for each table command in `text`."""
    found = []
    for m in re.finditer(r"`([^`]+)`", text):
        cmd = " ".join(m.group(1).split())
        if not any(cmd.startswith(f"python benchmarks/{s}.py") for s in scripts):
            continue
        line = text.count("\n", 0, m.start()) + 1
        found.append((line, cmd, first_table(text[m.end():].splitlines()[1:])))
    return found


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, default=ROOT / "benchmarks" / "RESULTS.md")
    ap.add_argument("--only", default=",".join(SCRIPTS), help=f"comma-separated, of {', '.join(SCRIPTS)}")
    args = ap.parse_args(argv)
    scripts = tuple(args.only.split(","))
    if any(s not in SCRIPTS for s in scripts):
        raise SystemExit(f"--only {args.only}: pick from {', '.join(SCRIPTS)}")
    bad = 0
    found = commands(args.results.read_text(), scripts)
    for line, cmd, table in found:
        here = cmd.replace("python ", shlex.quote(sys.executable) + " ", 1)  # this interpreter
        run = subprocess.run(["bash", "-c", here], cwd=ROOT, capture_output=True, text=True)
        got = first_table(run.stdout.splitlines())
        if run.returncode != 0:
            status = f"FAILED (exit {run.returncode}): {run.stderr.strip().splitlines()[-1:]}"
        elif not table:
            status = "no table follows it"
        elif got != table:
            diff = next(i for i, (a, b) in enumerate(zip(got + [""] * len(table), table + [""] * len(got)))
                        if a != b)
            status = f"DIFFERS from table row {diff}: printed {got[diff] if diff < len(got) else None!r}"
        else:
            status = "ok"
        bad += status != "ok"
        print(f"{args.results.name}:{line}: {status}: {cmd[:110]}")
    print(f"{len(found)} commands, {bad} not matching")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
