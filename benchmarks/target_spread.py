"""How much a shift of the future's frame weighs in a checkpoint's standardised targets.

    python benchmarks/target_spread.py crossfusor/pretrained/crossfusor-ngsim.pt runs/only-I80-aug.pt

Prints, per checkpoint, the spread of the residual targets it standardises by (``resid_std``)
at 0.1, 1 and 5 s, and what a shift of `--shift-m` metres (the raw level of position noise) on a
share `--share` of the windows adds to the mean squared standardised target: the part of the
training loss such windows bring that no history explains.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from crossfusor.data.augment import RAW_NGSIM_NOISE_M
from crossfusor.errors import CheckpointError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoints", nargs="+", type=Path, metavar="CKPT", help="Crossfusor checkpoints")
    p.add_argument("--shift-m", type=float, default=RAW_NGSIM_NOISE_M, metavar="M")
    p.add_argument("--share", type=float, default=0.5, metavar="P")
    args = p.parse_args(argv)
    from crossfusor.diffusion.model import Crossfusor

    for path in args.checkpoints:
        try:
            if not path.is_file():
                raise CheckpointError(f"{path}: no such file")
            rs = np.asarray(Crossfusor.load(path, device="cpu").stats["resid_std"])
        except CheckpointError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        added = args.share * float(np.mean((args.shift_m / rs) ** 2))
        print(f"{path}: target spread {rs[0] * 1000:.1f} mm at 0.1 s, {rs[9]:.3f} m at 1 s, {rs[49]:.2f} m at 5 s; "
              f"a {args.shift_m} m shift on {args.share:.0%} of the windows adds {added:.2f} "
              "to the mean squared standardised target")
    return 0


if __name__ == "__main__":
    sys.exit(main())
