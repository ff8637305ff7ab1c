"""Copy the agent to ship into agents/pretrained/, with what made it.

    python benchmarks/ship_agent.py runs/acc-crossfusor-s0 runs/acc-crossfusor-s1 runs/acc-crossfusor-s2

Scores each run's best_model.zip (or a zip named directly, e.g.
RUN/final_model.zip) on the same 10 validation episodes (seeds
50-59: neither the training-time evaluation episodes, which differ per training
seed, nor the development episodes 100-299 of RESULTS.md), ships the one with the
fewest collisions there and, among those, the highest mean reward per step, and
writes ``acc-sac-crossfusor.zip`` and ``.json``. ``--val-episodes 50`` scores on
seeds 50-99 instead: ten episodes seldom hold a collision.
``--score-only`` prints the scores and the best without shipping anything (to
pick the best of another forecast kind, e.g. no-forecast runs, by the same rule).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from agents.config import CONFIG_FILE, AgentConfig
from agents.evaluate import PRETRAINED, run
from crossfusor.errors import ConfigError

VAL_SEED, VAL_EPISODES = 50, 10  # validation episodes: seeds 50-59


def candidate(arg: str) -> Path:
    """A run folder means its best_model.zip (the best of the training-time
    evaluations); a zip inside a run folder (final_model.zip) means itself."""
    path = Path(arg)
    zipped = path if path.suffix == ".zip" else path / "best_model.zip"
    if not zipped.is_file() or not (zipped.parent / CONFIG_FILE).is_file():
        raise ConfigError(f"{arg}: not a train_acc run folder or a model zip inside one")
    return zipped


def describe(zipped: Path) -> str:
    """Which model of the run a zip is: for best_model.zip, the training-time
    evaluation that kept it (SB3 keeps the first best, read from eval/evaluations.npz)."""
    log = zipped.parent / "eval" / "evaluations.npz"
    if zipped.name != "best_model.zip" or not log.is_file():
        return f"{zipped.name} of the run below"
    ev = np.load(log)
    step = int(ev["timesteps"][int(np.argmax(ev["results"].mean(axis=1)))])
    return f"{zipped.name} of the run below: its training-time evaluation at {step} steps"


def main(runs: list[str], score_only: bool = False, val_episodes: int | None = None) -> int:
    """Score `runs` and ship the best (ConfigError for a bad run or episode count)."""
    n = VAL_EPISODES if val_episodes is None else val_episodes
    if not 1 <= n <= 100 - VAL_SEED:  # seeds from 100 on are the held-out test episodes
        raise ConfigError(f"--val-episodes must be 1-{100 - VAL_SEED} (seeds {VAL_SEED}-99), got {n}")
    scored = []  # (collisions, mean reward per step, zip)
    for zipped in [candidate(r) for r in runs]:  # every one checked before any is scored
        kind = AgentConfig.for_agent(zipped.parent).forecast
        forecast = None if kind == "none" else {"predictor": kind, "seed": VAL_SEED}
        episodes = run(str(zipped), n, VAL_SEED, forecast, progress=False)
        scored.append((sum(e.collision for e in episodes), float(np.mean([e.mean_reward for e in episodes])), zipped))
        print(f"{zipped}: mean reward {scored[-1][1]:.4f}, {scored[-1][0]} collisions on validation episodes "
              f"{VAL_SEED}-{VAL_SEED + n - 1}")
    crashes, best_score, chosen = min(scored, key=lambda c: (c[0], -c[1]))
    if score_only:
        print(f"best: {chosen} (validation reward {best_score:.4f}, {crashes} collisions); "
              "nothing shipped (--score-only)")
        return 0
    best = chosen.parent
    config = AgentConfig.for_agent(best)
    PRETRAINED.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(chosen, PRETRAINED)
    config.save(PRETRAINED.with_suffix(".json"), provenance={
        "predictor_checkpoint": "the shipped checkpoint that `forecast` names in crossfusor.registry",
        "model": describe(chosen),
        "command": config.command(best),
        "selected_by": f"fewest collisions, then highest mean reward per step, on validation episodes "
                       f"{VAL_SEED}-{VAL_SEED + n - 1} among "
                       + ", ".join(f"{z.parent.parent.name}/{z.parent.name}/{z.name} ({s:.4f}, {c} collisions)"
                                   for c, s, z in scored),
    })
    print(f"shipped {chosen} (validation reward {best_score:.4f}) -> {PRETRAINED}")
    return 0


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", help="run folders (their best_model.zip) or model zips inside them")
    p.add_argument("--score-only", action="store_true", help="print the scores and the best; ship nothing")
    p.add_argument("--val-episodes", type=int, default=VAL_EPISODES,
                   help=f"validation episodes from seed {VAL_SEED} (default {VAL_EPISODES}; at most {100 - VAL_SEED})")
    args = p.parse_args()
    try:
        sys.exit(main(args.runs, score_only=args.score_only, val_episodes=args.val_episodes))
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
