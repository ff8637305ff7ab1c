#!/usr/bin/env bash
# The checkpoints behind benchmarks/RESULTS.md (2-core CPU machine, one thread each,
# two at a time). Same data, platoon split and seed for all; budgets as listed.
set -euo pipefail
D="--data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt --data ../shared/data/ngsim/i80-pairs"
S="--seed 0 --no-progress"
python train_predictor.py $D $S --epochs 10 --out runs/crossfusor.pt              # shipped default
python -m crossfusor.calibration --checkpoint runs/crossfusor.pt $D --seed 0     # + ddpm factors
cp runs/crossfusor.pt crossfusor/pretrained/crossfusor-ngsim.pt
python train_predictor.py $D $S --epochs 10 --model regressor --out runs/regressor.pt
python train_predictor.py $D $S --epochs 6 --split paper --out runs/crossfusor-paper.pt
python train_predictor.py $D $S --epochs 5 --no-noise-scaling --out runs/abl-no-noise-scaling.pt
python train_predictor.py $D $S --epochs 5 --no-history-encoding --out runs/abl-no-history-encoding.pt
python train_predictor.py $D $S --epochs 5 --no-cross-attention --out runs/abl-no-cross-attention.pt
# V-LSTM: the benchmark fits it on the train split in-process (8 epochs max, patience 3)
# python train_predictor.py $D $S --epochs 8 --model lstm --out runs/lstm.pt
# The default since issue 4: fine-tuned on NGSIM + 20 episodes of rollout platoons
python -m envs.collect_platoons --episodes 20 --seed 0 --out runs/rollouts-train.npz --no-progress
python -m envs.collect_platoons --episodes 10 --seed 1000 --out runs/rollouts-heldout.npz --no-progress
python train_predictor.py $D --data runs/rollouts-train.npz $S --epochs 2 --max-train-windows 30000 --lr 5e-4 \
  --resume crossfusor/pretrained/crossfusor-ngsim.pt --out runs/crossfusor-mixed.pt
cp runs/crossfusor-mixed.pt crossfusor/pretrained/crossfusor-mixed.pt
# Session 11 (RESULTS.md section 15): EMA + cosine, two network seeds on one split, the
# regressor by the same recipe, and the shipped recipe's second seed
for s in 0 1; do
  python train_predictor.py $D --seed $s --split-seed 0 --epochs 14 --patience 14 --ema 0.998 \
    --lr-schedule cosine --no-progress --out runs/cos-ema-s$s.pt
done
python train_predictor.py $D --model regressor --seed 0 --epochs 14 --patience 14 --ema 0.998 \
  --lr-schedule cosine --no-progress --out runs/regressor-cos-ema.pt
for s in 1 2 3; do
  python train_predictor.py $D --seed $s --split-seed 0 --epochs 10 --no-progress --out runs/shipped-recipe-s$s.pt
done
# Session 12 (RESULTS.md 2, 11.11, 16): three more seeds of the regressor (runs/regressor.pt above,
# retrained by its line) on the same split; rollout platoons (the default traffic twice, and three times
# the braking rate) and two fine-tunes of the default's recipe on them
for s in 1 2 3; do
  python train_predictor.py $D --model regressor --seed $s --split-seed 0 --epochs 10 --no-progress --out runs/regressor-s$s.pt
done
# (session 12 shipped shipped-recipe-s1..s3 as crossfusor-ngsim-s1..s3.pt; session 13 replaced them)
python -m envs.collect_platoons --episodes 20 --seed 2000 --brake-rate 0.06 --out runs/rollouts-brake.npz --no-progress
python -m envs.collect_platoons --episodes 20 --seed 3000 --out runs/rollouts-more.npz --no-progress
python -m envs.collect_platoons --episodes 10 --seed 4000 --brake-rate 0.06 --out runs/rollouts-heldout-brake.npz --no-progress
for k in brake more; do
  python train_predictor.py $D --data runs/rollouts-train.npz --data runs/rollouts-$k.npz --seed 0 --epochs 2 \
    --max-train-windows 30000 --lr 5e-4 --resume crossfusor/pretrained/crossfusor-ngsim.pt --no-progress \
    --out runs/crossfusor-mixed-$k.pt
done
for s in 4 5; do  # RESULTS.md 16: how many members
  python train_predictor.py $D --seed $s --split-seed 0 --epochs 10 --no-progress --out runs/shipped-recipe-s$s.pt
done
# Session 13 (RESULTS.md 17): every I-80 pair as extra training data (a virtual follower; pairs
# sharing a vehicle with a val or test platoon left out), four network seeds of each model
P="--pair-data ../shared/data/ngsim/i80-pairs --split-seed 0 --no-progress"
python train_predictor.py $D $P --model regressor --epochs 4 --seed 0 --out runs/regressor-pairs.pt
python train_predictor.py $D $P --epochs 3 --seed 0 --out runs/crossfusor-pairs.pt
for s in 1 2 3; do
  python train_predictor.py $D $P --epochs 3 --seed $s --out runs/crossfusor-pairs-s$s.pt
  python train_predictor.py $D $P --model regressor --epochs 4 --seed $s --out runs/regressor-pairs-s$s.pt
done
# (session 13 shipped these four as crossfusor-ngsim-pairs-s0..s3.pt; session 14 replaced them)
# Session 14 (RESULTS.md 18): the US-101 file's leader-study runs as extra training data too
# (a virtual follower; the frames in which either vehicle is in a val or test platoon dropped)
P="$P --pair-data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt"
python train_predictor.py $D $P --epochs 3 --seed 0 --out runs/crossfusor-pairs-us.pt
python train_predictor.py $D $P --model regressor --epochs 4 --seed 0 --out runs/regressor-pairs-us.pt
for s in 1 2 3; do
  python train_predictor.py $D $P --epochs 3 --seed $s --out runs/crossfusor-pairs-us-s$s.pt
done
# (session 14 shipped these four as crossfusor-ngsim-pairs-us-s0..s3.pt; session 15 replaced them)
# Session 15 (RESULTS.md 19): the four session-14 members continued for 2 epochs, lr 3e-4 annealed
# to 0 along a cosine (--resume keeps the starting weights unless an epoch beats them)
F="--epochs 2 --lr 3e-4 --lr-schedule cosine"
python train_predictor.py $D $P $F --seed 0 --resume runs/crossfusor-pairs-us.pt --out runs/crossfusor-pairs-us-ft.pt
for s in 1 2 3; do
  python train_predictor.py $D $P $F --seed $s --resume runs/crossfusor-pairs-us-s$s.pt --out runs/crossfusor-pairs-us-ft-s$s.pt
done
cp runs/crossfusor-pairs-us-ft.pt crossfusor/pretrained/crossfusor-ngsim-pairs-us-ft-s0.pt  # the shipped crossfusor-ngsim
for s in 1 2 3; do cp runs/crossfusor-pairs-us-ft-s$s.pt crossfusor/pretrained/crossfusor-ngsim-pairs-us-ft-s$s.pt; done
# the regressor's seed 0, continued the same way (RESULTS.md 19, for comparison)
python train_predictor.py $D $P $F --model regressor --seed 0 --resume runs/regressor-pairs-us.pt --out runs/regressor-pairs-us-ft.pt
# probe (RESULTS.md 19, not shipped): seed 0 annealed over 4 epochs instead of 2
python train_predictor.py $D $P --epochs 4 --lr 3e-4 --lr-schedule cosine --seed 0 --resume runs/crossfusor-pairs-us.pt --out runs/crossfusor-pairs-us-ft4.pt
# Session 16 (RESULTS.md 20): the regressor's seeds 1-3 by the session-14 recipe, each continued
# like the Crossfusor members (seed 0's lines are above), for a like-for-like comparison
for s in 1 2 3; do
  python train_predictor.py $D $P --model regressor --epochs 4 --seed $s --out runs/regressor-pairs-us-s$s.pt
  python train_predictor.py $D $P $F --model regressor --seed $s --resume runs/regressor-pairs-us-s$s.pt --out runs/regressor-pairs-us-ft-s$s.pt
done
# the shipped crossfusor-ngsim members: spread calibrated for samples centred on the prior mean,
# which becomes their default centre (the runs/ copies keep the plain samples)
for s in 0 1 2 3; do
  python -m crossfusor.calibration --checkpoint crossfusor/pretrained/crossfusor-ngsim-pairs-us-ft-s$s.pt $D \
    --samplers ddim10+mu,ddim5+mu,ddim2+mu,ddim1+mu,ddpm+mu --centre prior-mean --seed 0
done
# the paper's (leaky) split with a newer recipe (RESULTS.md 20.4)
python train_predictor.py $D $S --epochs 8 --patience 8 --lr-schedule cosine --split paper \
  --calibrate-samplers ddim10,ddim10+mu --out runs/crossfusor-paper-cos.pt
