#!/usr/bin/env bash
# The shipped NGSIM forecasters (benchmarks/RESULTS.md, "Predictor accuracy"): the
# time-block split, causal speeds, seed 0, one torch thread each. On the 2-core machine
# each of the first two (Crossfusor, regressor) took 35-70 minutes with another job beside it.
set -euo pipefail
U=../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt
I=../shared/data/ngsim/i80-pairs
D="--data $U --data $I"
P="--pair-data $I --pair-data $U"        # every leader-study run, train block only
F="--epochs 2 --lr 3e-4 --lr-schedule cosine"
S="--seed 0 --no-progress"
# crossfusor-ngsim: 3 epochs at lr 1e-3, then 2 annealed; calibrated on val; centred on
# the prior mean (lower val RMSE at 5 of 5 horizons, benchmarks/results/centre-val.json)
python train_predictor.py $D $P $S --epochs 3 --out runs/crossfusor-ngsim-3.pt
python train_predictor.py $D $P $S $F --resume runs/crossfusor-ngsim-3.pt --out runs/crossfusor-ngsim.pt
python -m crossfusor.calibration --checkpoint runs/crossfusor-ngsim.pt $D --samplers ddim10+mu,ddim1+mu \
  --centre prior-mean --seed 0
cp runs/crossfusor-ngsim.pt crossfusor/pretrained/crossfusor-ngsim.pt
# regressor-ngsim: the same encoders, data and recipe, 4 + 2 epochs
python train_predictor.py $D $P $S --model regressor --epochs 4 --out runs/regressor-ngsim-4.pt
python train_predictor.py $D $P $S $F --model regressor --resume runs/regressor-ngsim-4.pt \
  --out runs/regressor-ngsim.pt
cp runs/regressor-ngsim.pt crossfusor/pretrained/regressor-ngsim.pt
# Generalisation probes, chosen on val (RESULTS.md, "Generalisation"): platoons alone, the
# residual over constant velocity or over a fitted IDM
python train_predictor.py $D $S --epochs 10 --anchor cv --out runs/platoons-cv.pt
python train_predictor.py $D $S --epochs 10 --anchor idm --out runs/platoons-idm.pt
# The default `crossfusor` (the env's, crossfusor/pretrained/crossfusor-mixed.pt) was made by an
# earlier version of this script on a by-platoon split with published speeds: NGSIM plus 20
# episodes of rollout platoons (python -m envs.collect_platoons --episodes 20 --seed 0), 2 epochs
# at lr 5e-4 from a platoon-only model. It stays because the shipped agent was trained with it.
