"""How much of a forecast's error is the leader's unknown future?

    python benchmarks/leader_oracle.py --seed 0 --json benchmarks/leader-oracle.json

On the test part of the platoon split (the same windows as
``python -m crossfusor.benchmark``), scores forecasts of the study vehicle's
position at 1-5 s [ft]:

- cv: the study vehicle at its last speed;
- idm: IDM fitted on the train part, the leader at its last speed (the
  benchmark's IDM baseline: what the history says);
- idm, true leader: IDM fitted on the train part with the leader's actual
  future, and driven by it at test time. No forecast may see that future; this
  row says how good a car-following forecast becomes once the leader's
  behaviour is known, so the gap between the two IDM rows is the part of the
  error that comes from not knowing it.

With ``--learned``, also the same learned network twice, trained alike on the
train part (early stopping on the val part): a GRU regressor on the platoon's
history (``gru, history``, a history-only forecaster like the benchmark's), and
the same with a second GRU reading the leader's actual future
(``gru, history + true leader``): the learned counterpart of the IDM oracle.

and, for scale, the leader's own displacement at constant speed against what
the leader did (``leader at its last speed``): a three-vehicle history does not
show what the leader reacts to (its own leader), so this is roughly how
unpredictable the study vehicle's input is.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from crossfusor import PlatoonSet, load_platoons, make_windows, split_windows
from crossfusor.baselines.idm import DEFAULTS, _state, fit_params, leader_future, simulate_idm
from crossfusor.errors import DataError
from crossfusor.metrics import point_errors
from crossfusor.model import raw_features
from crossfusor.platoon import FEET
from crossfusor.training import seed_everything, train_loop
from crossfusor.windows import FUT, HIST, HORIZONS_S, future_times

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ngsim"
DEFAULT_DATA = [SHARED / "us101-0750am-0805am-first65535rows.txt", SHARED / "i80-pairs"]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", action="append", type=Path, default=None, metavar="PATH",
                   help="platoon sources (default: both shared NGSIM sources)")
    p.add_argument("--seed", type=int, default=0, help="split, IDM calibration and GRU training seed")
    p.add_argument("--learned", action="store_true",
                   help="also train the GRU regressor with and without the leader's future")
    p.add_argument("--epochs", type=int, default=10, help="--learned: at most this many epochs")
    p.add_argument("--json", type=Path, default=None, metavar="OUT")
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def constant_speed(w, vehicle: int = 1) -> np.ndarray:
    """[N, 50] (m) displacement of `vehicle` (0 leader, 1 study) at its last observed speed."""
    return w.v[:, vehicle, HIST - 1:HIST] * future_times()[None]


class OracleGRU(torch.nn.Module):
    """History [B, 30, 8] (and, as the oracle, the leader's future [B, 50, 2])
    -> standardised residuals over constant velocity [B, 50]."""

    def __init__(self, oracle: bool, hidden: int = 64) -> None:
        super().__init__()
        self.oracle = oracle
        self.hist = torch.nn.GRU(8, hidden, 2, batch_first=True)
        self.lead = torch.nn.GRU(2, hidden, 1, batch_first=True) if oracle else None
        self.head = torch.nn.Sequential(torch.nn.Linear(hidden * (2 if oracle else 1), 128),
                                        torch.nn.SiLU(), torch.nn.Linear(128, FUT))

    def forward(self, hist: torch.Tensor, lead: torch.Tensor) -> torch.Tensor:
        z = self.hist(hist)[1][-1]
        if self.oracle:
            z = torch.cat([z, self.lead(lead)[1][-1]], dim=-1)
        return self.head(z)


def learned(train, val, test, oracle: bool, seed: int, epochs: int, progress: bool) -> np.ndarray:
    """Fit `OracleGRU` on `train` (MSE, AdamW, best val RMSE at 5 s); [N, 50] test forecasts (m)."""
    seed_everything(seed)
    feats = [raw_features(w.history()) for w in (train, val, test)]
    leads = [np.stack(leader_future(w), axis=-1).astype(np.float32) for w in (train, val, test)]
    fm, fs = feats[0].reshape(-1, 8).mean(0), feats[0].reshape(-1, 8).std(0) + 1e-3
    lm, ls = leads[0].reshape(-1, 2).mean(0), leads[0].reshape(-1, 2).std(0) + 1e-3

    rs = (train.future - constant_speed(train)).std(0) + 1e-3
    t = [(torch.as_tensor((f - fm) / fs, dtype=torch.float32),
          torch.as_tensor((lf - lm) / ls, dtype=torch.float32)) for f, lf in zip(feats, leads)]
    y = torch.as_tensor((train.future - constant_speed(train)) / rs, dtype=torch.float32)
    net = OracleGRU(oracle)

    def predict(i: int, w) -> np.ndarray:
        with torch.no_grad():
            return constant_speed(w) + net(*t[i]).numpy() * rs

    train_loop(net, lambda b, g: torch.nn.functional.mse_loss(net(b[0], b[1]), b[2]),
               (*t[0], y), lambda: point_errors(predict(1, val), val.future)["rmse"][-1],
               epochs=epochs, batch_size=128, lr=1e-3, seed=seed, patience=2, progress=progress,
               desc="gru" + (" + leader" if oracle else ""), verbose=progress)
    net.eval()
    return predict(2, test)


def run(data: list[Path], seed: int = 0, progress: bool = True, learn: bool = False,
        epochs: int = 10, idm_steps: int = 200) -> dict:
    torch.manual_seed(seed)
    t0 = time.perf_counter()
    platoons = PlatoonSet.concat([load_platoons(d, progress=progress) for d in data])
    parts = split_windows(make_windows(platoons), platoons, "test", seed=seed)
    train, val, test = parts["train"], parts["val"], parts["test"]
    truth = test.future
    v, gap, vl = (torch.as_tensor(a, dtype=torch.float32) for a in _state(test.history()))
    lead_future = leader_future(test)
    forecasts = {"cv": constant_speed(test)}
    params = {}
    for name, oracle in (("idm", False), ("idm, true leader", True)):
        params[name] = fit_params(train, DEFAULTS, seed=seed, progress=progress, steps=idm_steps,
                                  true_leader=oracle)
        p = {k: torch.tensor(x) for k, x in params[name].items()}
        with torch.inference_mode():
            forecasts[name] = simulate_idm(v, gap, vl, p,
                                           lead_future=lead_future if oracle else None).numpy()
    if learn:
        for name, oracle in (("gru, history", False), ("gru, history + true leader", True)):
            forecasts[name] = learned(train, val, test, oracle, seed, epochs, progress)
    rows = {name: point_errors(pred, truth) for name, pred in forecasts.items()}
    rows["leader at its last speed"] = point_errors(constant_speed(test, 0), lead_future[0].numpy())
    cv = np.array(rows["cv"]["rmse"])
    out = {"unit": "ft", "horizons_s": list(HORIZONS_S), "split": "test", "seed": seed,
           "data": [str(d) for d in data], "n_windows": int(len(test)),
           "n_platoons": int(len(np.unique(test.platoon))), "n_windows_train": int(len(train)),
           "learned_epochs_max": epochs if learn else None,
           "machine": f"{platform.machine()} {platform.system()}", "wall_s": time.perf_counter() - t0,
           "idm_params": params, "rows": {}}
    for name, r in rows.items():
        out["rows"][name] = {"rmse": [x / FEET for x in r["rmse"]],
                             "rmse_ratio_cv": [float(a / b) if b > 0 else None
                                               for a, b in zip(r["rmse"], cv)],
                             "rmse_m": r["rmse"]}
    return out


def table(r: dict) -> str:
    hs = r["horizons_s"]
    lines = ["| forecast | " + " | ".join(f"RMSE {h} s [ft]" for h in hs) + " | "
             + " | ".join(f"/ study CV {h} s" for h in hs) + " |",
             "|---|" + "---:|" * (2 * len(hs))]
    for name, row in r["rows"].items():
        lines.append(f"| {name} | " + " | ".join(f"{x:.2f}" for x in row["rmse"]) + " | "
                     + " | ".join("n/a" if x is None else f"{x:.3f}" for x in row["rmse_ratio_cv"]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(1)  # these small sequential networks run fastest on one thread
    data = args.data or DEFAULT_DATA
    missing = [str(d) for d in data if not d.exists()]
    if missing:
        print(f"error: no such data: {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        r = run(data, seed=args.seed, progress=not args.no_progress, learn=args.learned,
                epochs=args.epochs)
    except DataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"split test (platoon split, seed {r['seed']}): {r['n_windows']} test windows from "
          f"{r['n_platoons']} platoons; IDM fitted on {r['n_windows_train']} train windows")
    print(table(r))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
