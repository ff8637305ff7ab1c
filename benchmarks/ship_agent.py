"""Copy the agent to ship into agents/pretrained/, with what made it.

    python benchmarks/ship_agent.py runs/acc/crossfusor-s0 runs/acc/crossfusor-s1 runs/acc/crossfusor-s2

Picks the run whose best periodic evaluation during training (its own
EvalCallback episodes, never the held-out episodes 100-109 of RESULTS.md)
is highest, and writes ``acc-sac-crossfusor.zip`` and ``.json`` beside it.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np

from agents.evaluate import PRETRAINED
from envs.reward import ACCReward


def main(runs: list[str]) -> int:
    scored = []
    for r in map(Path, runs):
        ev = np.load(r / "eval" / "evaluations.npz")
        scored.append((float(ev["results"].mean(axis=1).max()), r))
    best_score, best = max(scored)
    meta = json.loads((best / "train_acc.json").read_text())
    PRETRAINED.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(best / "best_model.zip", PRETRAINED)
    PRETRAINED.with_suffix(".json").write_text(json.dumps({
        "forecast": meta["forecast"], "algo": meta["algo"], "seed": meta["seed"],
        "timesteps": meta["timesteps"], "net_arch": meta["net_arch"],
        "predictor": "crossfusor (crossfusor/pretrained/crossfusor-ngsim.pt), the env's default forecaster",
        "reward": ACCReward().to_dict(),
        "command": f"python -m agents.train_acc --algo {meta['algo']} --forecast {meta['forecast']} "
                   f"--timesteps {meta['timesteps']} --eval-every {meta['eval_every']} "
                   f"--eval-episodes {meta['eval_episodes']} --seed {meta['seed']} --out {best}",
        "selected_by": "highest mean return of the training-time evaluations among "
                       + ", ".join(f"{r.name} ({s:.1f})" for s, r in scored),
    }, indent=2, default=list))
    print(f"shipped {best} (training-eval return {best_score:.1f}) -> {PRETRAINED}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
