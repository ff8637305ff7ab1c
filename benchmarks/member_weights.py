"""Would weighting an ensemble's members beat their plain average? A probe, not a feature.

    python benchmarks/member_weights.py --members A.pt+B.pt+C.pt --fit "--data H --fit-data A --split dev" \
        --score "--data H --fit-data A --split test" --perturb noise:0.04-0.16+noisy-future --seed 0

Each member's point forecast (mu) on two benchmark views (`--fit`, `--score`: benchmark flags,
perturbed alike). Per future frame and per bin of the history's roughness (`--bins` equal
shares of the fit view's windows), the weights on a 0.1 grid of the simplex with the least
squared error on the fit view; then RMSE / CV at 1-5 s on the score view, weighted and plain,
over every window and over the windows at `--fast` m/s and over.
"""

from __future__ import annotations

import argparse
import shlex

import numpy as np
import torch

HORIZONS = [9, 19, 29, 39, 49]


def view(flags: str, perturb: str, seed: int, members: list) -> dict:
    from crossfusor.data.windows import future_times
    from crossfusor.diffusion.bands import roughness
    from crossfusor.evaluation import benchmark as B

    args = B.parse_args(shlex.split(flags) + ["--perturb", perturb, "--seed", str(seed), "--models", "cv"])
    data = B.load_scoring(args, progress=False)
    h = data.test.history()
    return {"mu": np.stack([m.predict(h, 1, seed)[:, 0] for m in members]), "truth": data.test.future,
            "cv": h.v[:, 1, -1][:, None] * future_times()[None], "rough": roughness(h),
            "speed": h.v[:, 1, -1], "platoons": len(np.unique(data.test.platoon))}


def fit(d: dict, edges: np.ndarray) -> np.ndarray:
    k = d["mu"].shape[0]
    grid = np.array([w for w in np.ndindex(*(11,) * (k - 1)) if sum(w) <= 10], float) / 10
    grid = np.hstack([grid, 1 - grid.sum(1, keepdims=True)])  # [G, K]
    b = np.digitize(d["rough"], edges)
    weights = np.zeros((len(edges) + 1, 50, k))
    for i in range(len(edges) + 1):
        mu, truth = d["mu"][:, b == i], d["truth"][b == i]
        err = ((np.einsum("gk,knt->gnt", grid, mu) - truth[None]) ** 2).mean(1)  # [G, 50]
        weights[i] = grid[err.argmin(0)]
    return weights


def ratios(d: dict, pred: np.ndarray, mask: np.ndarray) -> list[float]:
    rmse = lambda e: np.sqrt((e[mask] ** 2).mean(0))[HORIZONS]  # noqa: E731
    return (rmse(pred - d["truth"]) / rmse(d["cv"] - d["truth"])).round(3).tolist()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--members", required=True, help="checkpoints joined by '+'")
    p.add_argument("--fit", required=True, help="benchmark flags of the view the weights are fitted on")
    p.add_argument("--score", required=True, help="benchmark flags of the view they are scored on")
    p.add_argument("--perturb", default="none")
    p.add_argument("--bins", default="1,3", help="roughness bin counts to try")
    p.add_argument("--fast", type=float, default=5.0)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    from crossfusor.diffusion.model import Crossfusor

    torch.set_num_threads(1)
    members = [Crossfusor.load(m, device="cpu").set_centre("prior-mean") for m in args.members.split("+")]
    fit_view, score_view = (view(f, args.perturb, args.seed, members) for f in (args.fit, args.score))
    print(f"fit view: {fit_view['mu'].shape[1]} windows from {fit_view['platoons']} platoons; score view: "
          f"{score_view['mu'].shape[1]} from {score_view['platoons']}")
    fast = score_view["speed"] >= args.fast
    everything = np.ones_like(fast)
    plain = score_view["mu"].mean(0)
    print(f"plain average: {ratios(score_view, plain, everything)}; at {args.fast} m/s and over "
          f"({fast.sum()} windows): {ratios(score_view, plain, fast)}")
    for nb in map(int, args.bins.split(",")):
        edges = np.percentile(fit_view["rough"], np.linspace(0, 100, nb + 1)[1:-1])
        w = fit(fit_view, edges)
        pred = np.einsum("ntk,knt->nt", w[np.digitize(score_view["rough"], edges)], score_view["mu"])
        print(f"{nb} roughness bin(s), edges {edges.round(2).tolist()} m/s^2; weights at 1 / 3 / 5 s "
              f"{[w[i][[9, 29, 49]].round(1).tolist() for i in range(nb)]}")
        print(f"  weighted: {ratios(score_view, pred, everything)}; at {args.fast} m/s and over: "
              f"{ratios(score_view, pred, fast)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
