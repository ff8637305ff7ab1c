"""Train a forecaster on platoon windows and save its checkpoint: the repository's script
for `crossfusor.training.command` (installed as ``crossfusor-train``).

    python train_predictor.py --data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt \
        --data ../shared/data/ngsim/i80-pairs --epochs 10 --seed 0 --out runs/crossfusor.pt
"""

import sys

from crossfusor.training.command import main

if __name__ == "__main__":
    sys.exit(main())
