"""Markdown tables from benchmark JSON files, so RESULTS.md copies numbers, never retypes them.

    python benchmarks/tables.py benchmarks/test.json [more.json ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from crossfusor.benchmark import by_source_table, scored_part


def table(path: Path) -> str:
    r = json.loads(path.read_text())
    hs = r["horizons_s"]
    part = scored_part(r["split"])
    out = [f"`{path.name}`: split **{r['split']}** ({r['split_note']}); {r['n_windows']} {part} windows "
           f"from {r['n_platoons']} platoons; seed {r['seed']}; smoothing {r['smoothing']}; "
           f"machine: {r['machine']}", "",
           "| model | " + " | ".join(f"RMSE {h} s" for h in hs) + " | ADE | FDE | ms/window | sampler |",
           "|---|" + "---:|" * (len(hs) + 3) + "---|"]
    for name, m in r["models"].items():
        out.append(f"| {name} | " + " | ".join(f"{x:.2f}" for x in m["rmse"])
                   + f" | {m['ade']:.2f} | {m['fde']:.2f} | {m['ms_per_window']:.2f} | "
                   f"{m.get('sampler', '-')} |")
    if "cv" in r["models"]:
        out += ["", "| RMSE / CV | " + " | ".join(f"{h} s" for h in hs) + " |",
                "|---|" + "---:|" * len(hs)]
        for name, m in r["models"].items():
            out.append(f"| {name} | " + " | ".join("n/a" if x is None else f"{x:.3f}"
                                                    for x in m["rmse_ratio_cv"]) + " |")
        out += by_source_table(r)
    sampled = {n: m for n, m in r["models"].items() if m.get("min_ade") is not None}
    if sampled:
        out += ["", "| model | samples | single-sample RMSE 5 s | minADE | minFDE | "
                + " | ".join(f"cover90 {h} s" for h in hs) + " |",
                "|---|---:|---:|---:|---:|" + "---:|" * len(hs)]
        for name, m in sampled.items():
            out.append(f"| {name} | {m['samples']} | {m['single_rmse'][-1]:.2f} | {m['min_ade']:.2f} | "
                       f"{m['min_fde']:.2f} | " + " | ".join(f"{c:.2f}" for c in m["coverage90"]) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    print("\n\n".join(table(Path(p)) for p in sys.argv[1:]))
