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
source benchmarks/at_commit.sh  # at_commit SHA ARGS: `python ARGS` under an earlier commit's code
# crossfusor-ngsim, first as trained on the data as it is: 3 epochs at lr 1e-3, then 2
# annealed; calibrated on val; centred on the prior mean (lower val RMSE at 5 of 5 horizons,
# benchmarks/results/centre-val.json). Its test figures of section 2 came from this one.
python train_predictor.py $D $P $S --epochs 3 --out runs/crossfusor-ngsim-3.pt
python train_predictor.py $D $P $S $F --resume runs/crossfusor-ngsim-3.pt --out runs/crossfusor-ngsim.pt
# (every later last phase starts from these weights; commit 8b7368d shipped them, so without runs/:
#  git show 8b7368d:crossfusor/pretrained/crossfusor-ngsim.pt > runs/crossfusor-ngsim.pt)
python -m crossfusor.diffusion.calibration --checkpoint runs/crossfusor-ngsim.pt $D --samplers ddim10+mu,ddim1+mu \
  --centre prior-mean --seed 0
# regressor-ngsim: the same encoders, data and recipe, 4 + 2 epochs
python train_predictor.py $D $P $S --model regressor --epochs 4 --out runs/regressor-ngsim-4.pt
python train_predictor.py $D $P $S $F --model regressor --resume runs/regressor-ngsim-4.pt \
  --out runs/regressor-ngsim.pt
# Trained on perturbed histories (crossfusor.data.augment): the two shipped NGSIM models
# warm-started for 2 annealed epochs with raw-level position noise, length errors and missing
# followers on half the windows. Shipping rule, fixed before their val scores are seen: a
# perturbed-trained model replaces its counterpart if its RMSE / CV, averaged over the five
# horizons and over two val views (US-101 val as recorded; I-80 val with --perturb noise:0.12,
# the stand-in for a raw recording never seen), is lower; the test part is then scored once.
# (runs/crossfusor-ngsim-aug.pt and runs/regressor-ngsim-aug.pt were trained with the code of commit
# dc84e85, whose target kept the recorded history's anchor; this code trains the re-anchored recipe
# below, whose checkpoint replaced the first)
A="--augment-noise 0.12 --augment-length 0.5 --augment-drop-follower 0.1 --augment-share 0.5"
# The shipped ensemble's three last phases, from the plain weights: last_phase MEMBER OUT [FLAGS...]
# (origin: half the windows perturbed at 0.12 m; share1: every window; range: the noise level drawn
# from 0.04-0.16 m; FLAGS, such as another seed, are added to the member's own; FROM, if set, names
# other starting weights)
last_phase() {
  local m=$1 out=$2
  shift 2
  case $m in
    origin) set -- $A --val-perturb noise:0.12 "$@" ;;
    share1) set -- ${A/--augment-share 0.5/--augment-share 1.0} --val-perturb noise:0.12 "$@" ;;
    range) set -- ${A/--augment-noise 0.12/--augment-noise 0.16 --augment-noise-min 0.04} --val-perturb noise:0.04-0.16 "$@" ;;
  esac
  python train_predictor.py $D $P $S $F "$@" --resume ${FROM:-runs/crossfusor-ngsim.pt} --no-calibration --out $out
}
python train_predictor.py $D $P $S $F $A --resume runs/crossfusor-ngsim.pt --no-calibration \
  --out runs/crossfusor-ngsim-aug.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/crossfusor-ngsim-aug.pt $D --samplers ddim10+mu \
  --centre prior-mean --samples 20 --seed 0
python -m crossfusor.diffusion.calibration --checkpoint runs/crossfusor-ngsim-aug.pt $D --samplers ddim1+mu \
  --centre prior-mean --samples 8 --seed 0
python train_predictor.py $D $P $S $F $A --model regressor --resume runs/regressor-ngsim.pt \
  --out runs/regressor-ngsim-aug.pt
# The control: the same 2 annealed epochs without perturbations (RESULTS.md, "Generalisation")
python train_predictor.py $D $P $S $F --resume runs/crossfusor-ngsim.pt --no-calibration \
  --out runs/crossfusor-ngsim-ctl.pt
# (the rule shipped both: RESULTS.md, "Generalisation")
cp runs/crossfusor-ngsim-aug.pt crossfusor/pretrained/crossfusor-ngsim.pt
cp runs/regressor-ngsim-aug.pt crossfusor/pretrained/regressor-ngsim.pt
# A band that holds on raw data too: the calibration refitted on both sources' val part as recorded
# and with raw-level noise (--also-perturbed). Rule, fixed before its coverage was seen: it replaces
# the shipped DDIM-10 factors if its 90% band covers 85-95% at every horizon on more of four val
# views (US-101 and I-80, each as recorded and with --perturb noise:0.12; run_benchmarks.sh,
# cal-val-*.json) than the shipped factors do; the DDIM-1 factors are then refitted the same way.
cp crossfusor/pretrained/crossfusor-ngsim.pt runs/cal-both-noisy.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/cal-both-noisy.pt $D --samplers ddim10+mu \
  --samples 20 --seed 0 --also-perturbed noise:0.12
# The perturbation training again, with the target taken over the anchor of the perturbed history
# (the model sees that anchor at prediction; before, a perturbed speed's error was left in the
# target). Rule, fixed before its val scores are seen: it replaces crossfusor-ngsim if its rule score
# (the mean RMSE / CV over the five horizons and the two val views of the rule above, 10 samples:
# run_benchmarks.sh, reanchored-val-*.json) is below the shipped model's 0.724; it is then given
# the band below and the test part is scored once. Its epoch is chosen on val as recorded and with
# raw-level noise (--val-perturb): chosen on val as recorded alone, neither epoch beat the starting
# weights (3.5070 against 3.5067 m at 5 s), which were kept, so nothing was learned to compare.
python train_predictor.py $D $P $S $F $A --val-perturb noise:0.12 --resume runs/crossfusor-ngsim.pt \
  --no-calibration --out runs/crossfusor-ngsim-reanchored.pt
# A band with a floor per roughness bin (crossfusor.diffusion.bands): fitted on 2,000 val windows of
# both sources, as recorded and with raw-level noise, so that each of the four groups is covered on
# its own, split at a history roughness (the mean absolute second difference of the study vehicle's
# positions) of 0.7 m/s^2, between the smoothed pairs' 0.28 and the raw rows' 1.25. Rule, fixed before its coverage was seen: it replaces the shipped DDIM-10 factors by
# the rule above (85-95% at every horizon on more of the four val views; cal-band-val-*.json), and
# the DDIM-1 band is then fitted the same way at 8 samples.
cp crossfusor/pretrained/crossfusor-ngsim.pt runs/cal-band.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/cal-band.pt $D --samplers ddim10+mu \
  --samples 20 --seed 0 --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000
# (the rule shipped it, 3 views against 2: RESULTS.md, "Samplers and calibration")
cp runs/cal-band.pt crossfusor/pretrained/crossfusor-ngsim.pt
python -m crossfusor.diffusion.calibration --checkpoint crossfusor/pretrained/crossfusor-ngsim.pt $D \
  --samplers ddim1+mu --samples 8 --seed 0 --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000
# The re-anchored model (above) replaced it, by its rule (0.651 against 0.724), with the same band
cp runs/crossfusor-ngsim-reanchored.pt runs/cal-band-reanchored.pt
B="python -m crossfusor.diffusion.calibration $D --seed 0 --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000"
$B --checkpoint runs/cal-band-reanchored.pt --samplers ddim10+mu --samples 20
cp runs/cal-band-reanchored.pt crossfusor/pretrained/crossfusor-ngsim.pt
$B --checkpoint crossfusor/pretrained/crossfusor-ngsim.pt --samplers ddim1+mu --samples 8
# The perturbation training once more, now that every position of a perturbed window, its future's
# too, is shifted so that the study vehicle's last observed position is the origin again
# (crossfusor.data.augment; before, a noisy last position was a tell no real window has). Both
# models from the same starting weights as above, their epochs chosen the same way. Rule, fixed
# before their val scores are seen: each replaces its shipped counterpart if its rule score
# (benchmarks/ship_forecaster.py: the mean RMSE / CV over the five horizons and the two val views of
# the rules above, US-101 val as recorded and I-80 val with noise:0.12 as perturbed now, 10 samples:
# origin-val-*.json, scored here) is lower than the shipped model's on the same views. A
# Crossfusor that wins is given the band above, fitted anew (its perturbed copies are perturbed now),
# and the test part is scored once.
[ -f runs/regressor-ngsim.pt ] || git show dc84e85^:crossfusor/pretrained/regressor-ngsim.pt > runs/regressor-ngsim.pt
last_phase origin runs/crossfusor-ngsim-origin.pt
python train_predictor.py $D $P $S $F $A --val-perturb noise:0.12 --model regressor --resume runs/regressor-ngsim.pt \
  --no-calibration --out runs/regressor-ngsim-origin.pt
for p in none noise:0.12; do  # the rule's views, the shipped models beside the new ones
  python -m crossfusor.evaluation.benchmark $D --split val --samples 10 --perturb $p --seed 0 --no-progress \
    --models cv,crossfusor-ngsim,origin,regressor-ngsim,regressor-origin --checkpoint origin=runs/crossfusor-ngsim-origin.pt \
    --checkpoint regressor-origin=runs/regressor-ngsim-origin.pt --checkpoint crossfusor-ngsim=runs/cal-band-reanchored.pt \
    --checkpoint regressor-ngsim=runs/regressor-ngsim-aug.pt \
    --json benchmarks/results/origin-val-${p/:/}.json
done
V="--view benchmarks/results/origin-val-none.json:us101 --view benchmarks/results/origin-val-noise0.12.json:i80-pairs"
python benchmarks/ship_forecaster.py $V --candidate regressor-origin --incumbent regressor-ngsim \
  --ship runs/regressor-ngsim-origin.pt crossfusor/pretrained/regressor-ngsim.pt
cp runs/crossfusor-ngsim-origin.pt runs/cal-band-origin.pt
$B --checkpoint runs/cal-band-origin.pt --samplers ddim10+mu --samples 20
$B --checkpoint runs/cal-band-origin.pt --samplers ddim1+mu --samples 8
python benchmarks/ship_forecaster.py $V --candidate origin --incumbent crossfusor-ngsim \
  --ship runs/cal-band-origin.pt crossfusor/pretrained/crossfusor-ngsim.pt
# Perturbations from the first epoch, from scratch, with the inputs and targets standardised by the
# perturbed windows' spread (Crossfusor._fit_stats with augment; benchmarks/target_spread.py):
# 3 epochs at lr 1e-3 and 2 annealed, the epochs chosen with --val-perturb noise:0.12. Rule, fixed
# before its val scores are seen: it replaces crossfusor-ngsim if its rule score on the views above
# (std-val-*.json) is lower than the shipped model's; it is then given the band the same way and the
# test part is scored once.
SHIPPED_THEN="--checkpoint crossfusor-ngsim=runs/cal-band-origin.pt"  # the incumbent these rules met
python train_predictor.py $D $P $S $A --val-perturb noise:0.12 --epochs 3 --out runs/crossfusor-ngsim-std-3.pt
python train_predictor.py $D $P $S $F $A --val-perturb noise:0.12 --resume runs/crossfusor-ngsim-std-3.pt \
  --no-calibration --out runs/crossfusor-ngsim-std.pt
for p in none noise:0.12; do
  python -m crossfusor.evaluation.benchmark $D --split val --samples 10 --perturb $p --seed 0 --no-progress \
    --models cv,crossfusor-ngsim,std --checkpoint std=runs/crossfusor-ngsim-std.pt $SHIPPED_THEN \
    --json benchmarks/results/std-val-${p/:/}.json
done
V="--view benchmarks/results/std-val-none.json:us101 --view benchmarks/results/std-val-noise0.12.json:i80-pairs"
cp runs/crossfusor-ngsim-std.pt runs/cal-band-std.pt
$B --checkpoint runs/cal-band-std.pt --samplers ddim10+mu --samples 20
$B --checkpoint runs/cal-band-std.pt --samplers ddim1+mu --samples 8
python benchmarks/ship_forecaster.py $V --candidate std --incumbent crossfusor-ngsim \
  --ship runs/cal-band-std.pt crossfusor/pretrained/crossfusor-ngsim.pt
# (it stayed: 0.646 against 0.642; RESULTS.md, "Generalisation")
# The same recipe with the targets standardised half-way (per frame, the geometric mean of the
# clean and the perturbed spread: --spread-blend 0.5 in the code of commit 6fa9a43, since removed),
# to keep the first frames' weight in the loss. By the same rule, written before its scores, it did
# not ship: 0.655 against 0.642 (blend-val-*.json), 0.801 at 1 s on US-101 val.
# The last phase chosen on an I-80 period held out of training (run_benchmarks.sh, "A recording
# period held out": its train and val blocks, --split dev, with noise:0.12), where perturbing every
# window (--augment-share 1.0) beat the shipped recipe (origin kept) by 0.017. Rule, written before its val scores
# were seen: the recipe winning there is trained on all data from the same weights, and replaces
# crossfusor-ngsim if it also wins the rule of the origin-kept models above (the two val views, share1-val-*.json). It did,
# 0.640 against 0.642, shipped, and its test part was scored once (headline-share1-test.json). It
# was then withdrawn, on the held-out period at the noise levels of raw rows (period-dev-noise*.json:
# 0.06-0.11 of CV worse at 1 s; RESULTS.md, "Generalisation"), and runs/cal-band-origin.pt ships
# again, so the ship step below only prints the rule's verdict.
last_phase share1 runs/crossfusor-ngsim-share1.pt
cp runs/crossfusor-ngsim-share1.pt runs/cal-band-share1.pt
$B --checkpoint runs/cal-band-share1.pt --samplers ddim10+mu --samples 20 --centre prior-mean
$B --checkpoint runs/cal-band-share1.pt --samplers ddim1+mu --samples 8
for p in none noise:0.12; do
  python -m crossfusor.evaluation.benchmark $D --split val --samples 10 --perturb $p --seed 0 --no-progress \
    --models cv,crossfusor-ngsim,share1 --checkpoint share1=runs/cal-band-share1.pt $SHIPPED_THEN \
    --json benchmarks/results/share1-val-${p/:/}.json
done
python benchmarks/ship_forecaster.py --view benchmarks/results/share1-val-none.json:us101 \
  --view benchmarks/results/share1-val-noise0.12.json:i80-pairs --candidate share1 --incumbent crossfusor-ngsim
# An ensemble of three last phases from the same weights: the shipped one (half the windows
# perturbed at 0.12 m), every window perturbed (above), and half the windows with each one's noise
# level drawn log-uniformly from 0.04 to 0.16 m (--augment-noise-min). Chosen on the held-out period
# (run_benchmarks.sh: ens-all, over five noise levels). Rule, written there before its scores: it
# replaces crossfusor-ngsim if its mean RMSE / CV over 1-5 s and three val views (US-101 as
# recorded, I-80 with noise:0.06 and with noise:0.12: ens-val-*.json) is lower than the shipped
# model's. Each member keeps its own band; the ensemble's factors are fitted on the pooled samples.
# 12 samples in the val views: 4 a member, so the point forecast is the members' mu averaged.
last_phase range runs/crossfusor-ngsim-range.pt
cp runs/crossfusor-ngsim-range.pt runs/cal-band-range.pt
$B --checkpoint runs/cal-band-range.pt --samplers ddim10+mu --samples 20 --centre prior-mean
$B --checkpoint runs/cal-band-range.pt --samplers ddim1+mu --samples 8
ENS=runs/cal-band-origin.pt+runs/cal-band-share1.pt+runs/cal-band-range.pt
for p in none noise:0.06 noise:0.12; do
  python -m crossfusor.evaluation.benchmark $D --split val --samples 12 --perturb $p --seed 0 --no-progress \
    --models cv,crossfusor-ngsim,ens --checkpoint ens=$ENS $SHIPPED_THEN --json benchmarks/results/ens-val-${p/:/}.json
done
# It won, 0.620 against 0.633, and ships as crossfusor-ngsim, its members under their own names; its
# pooled factors are fitted on top of the members' bands for the benchmark's sampler (21 samples, 7
# a member) and the env's (DDIM-1, 8), and runs/ngsim-ens/ keeps the copies the benchmarks pin
N=crossfusor/pretrained/crossfusor-ngsim
python benchmarks/ship_forecaster.py --view benchmarks/results/ens-val-none.json:us101 \
  --view benchmarks/results/ens-val-noise0.06.json:i80-pairs --view benchmarks/results/ens-val-noise0.12.json:i80-pairs \
  --candidate ens --incumbent crossfusor-ngsim --ship $ENS $N.pt+$N-every-window.pt+$N-noise-range.pt
C="python -m crossfusor.diffusion.calibration $D --seed 0 --also-perturbed noise:0.12 --windows 2000"
# the incumbent the rules below met, pinned (crossfusor-ngsim is six since: the last rule below)
SHIPPED_THEN="--checkpoint crossfusor-ngsim=$N.pt+$N-every-window.pt+$N-noise-range.pt"
$C --checkpoint $N.pt+$N-every-window.pt+$N-noise-range.pt --samplers ddim10+mu --samples 21
$C --checkpoint $N.pt+$N-every-window.pt+$N-noise-range.pt --samplers ddim1+mu --samples 8
mkdir -p runs/ngsim-ens && cp $N*.pt runs/ngsim-ens/
# Its band. The pooled factors (one per frame, fitted on every val window together) covered the
# US-101 test block 0.80-0.86 and the held-out period 0.95-0.97 (RESULTS.md). The alternative: a
# scale and a floor per roughness bin fitted to the pooled samples, group-robust as the members'
# bands are (calibration --floor on the ensemble). Rule, written before its coverage is seen: it
# replaces the factors if it covers 85-95% at more of the 15 (view, horizon) pairs of three views:
# the held-out period's train and val blocks with noise:0.06 and with noise:0.12, the ensemble
# trained without the period given each band on the other data (run_benchmarks.sh,
# period-dev-band-*.json), and US-101 val as recorded for this ensemble (ens-band-val-none.json).
# On a tie the factors stay. The copies under runs/ngsim-ens-band/ keep the members' names. The
# factors stayed, 8 pairs against 6 (the band over-covers the held-out period more), and the
# ensemble's --floor was removed after: the calibration below runs the code of commit 1498fc9.
mkdir -p runs/ngsim-ens-band && cp runs/ngsim-ens/*.pt runs/ngsim-ens-band/
NB=runs/ngsim-ens-band/crossfusor-ngsim
at_commit 1498fc9 ${C#python } --checkpoint $NB.pt+$NB-every-window.pt+$NB-noise-range.pt --floor --rough-edges 0.7 \
  --samplers ddim10+mu --samples 21
NE=runs/ngsim-ens/crossfusor-ngsim
python -m crossfusor.evaluation.benchmark --data $U --split val --samples 21 --seed 0 --no-progress \
  --models cv,factors,band --checkpoint factors=$NE.pt+$NE-every-window.pt+$NE-noise-range.pt \
  --checkpoint band=$NB.pt+$NB-every-window.pt+$NB-noise-range.pt --json benchmarks/results/ens-band-val-none.json
# A second seed of each member, for an ensemble of six. On the held-out period the six lost their
# rule against seed 0's three (run_benchmarks.sh, period-dev-ens6-*.json: 0.6547 against 0.6550 with
# noise:0.08, 0.6513 against 0.6534 with noise:0.12), but seed 1's three alone are 0.6666 and 0.6588
# there (period-dev-seeds-*.json): the view the recipe was chosen on favours seed 0's draw, and the
# six beat the mean of the two seeds' threes by 0.006 and 0.005. So a new rule, written after that
# measurement and before any score of these members: the six (each member with its band, the pool
# with factors of its own) replace crossfusor-ngsim if their mean RMSE / CV over 1-5 s and over
# ens-val's three val views (12 samples, 2 a member: ens6-val-*.json) is lower than the shipped
# three's; the test part is then scored once. The copies under runs/ens6/ keep the shipped files'
# factors apart.
mkdir -p runs/ens6 && cp $N.pt $N-every-window.pt $N-noise-range.pt runs/ens6/
for m in origin share1 range; do
  last_phase $m runs/crossfusor-ngsim-$m-s1.pt --seed 1
  cp runs/crossfusor-ngsim-$m-s1.pt runs/ens6/$m-s1.pt
  $B --checkpoint runs/ens6/$m-s1.pt --samplers ddim10+mu --samples 20 --centre prior-mean
  $B --checkpoint runs/ens6/$m-s1.pt --samplers ddim1+mu --samples 8
done
E6=runs/ens6/crossfusor-ngsim.pt+runs/ens6/crossfusor-ngsim-every-window.pt+runs/ens6/crossfusor-ngsim-noise-range.pt
E6=$E6+runs/ens6/origin-s1.pt+runs/ens6/share1-s1.pt+runs/ens6/range-s1.pt
$C --checkpoint $E6 --samplers ddim10+mu --samples 24
for p in none noise:0.06 noise:0.12; do
  python -m crossfusor.evaluation.benchmark $D --split val --samples 12 --perturb $p --seed 0 --no-progress \
    --models cv,crossfusor-ngsim,ens6 --checkpoint ens6=$E6 $SHIPPED_THEN --json benchmarks/results/ens6-val-${p/:/}.json
done
python benchmarks/ship_forecaster.py --view benchmarks/results/ens6-val-none.json:us101 \
  --view benchmarks/results/ens6-val-noise0.06.json:i80-pairs --view benchmarks/results/ens6-val-noise0.12.json:i80-pairs \
  --candidate ens6 --incumbent crossfusor-ngsim
# It did not win: 0.621 against 0.620 (0.6208 against 0.6197). The six are 0.002-0.008 better at 1 s
# on noisy I-80 and up to 0.006 worse at 3-5 s on every view; crossfusor-ngsim stays the three
# Each member alone, seed 0 (shipped) beside seed 1, on two of those views (a measurement of the seed's
# spread on all data, nothing chosen on it): ens6-single-val-*.json
SV="--checkpoint origin-s0=$N.pt --checkpoint share1-s0=$N-every-window.pt --checkpoint range-s0=$N-noise-range.pt"
SV="$SV --checkpoint origin-s1=runs/ens6/origin-s1.pt --checkpoint share1-s1=runs/ens6/share1-s1.pt"
SV="$SV --checkpoint range-s1=runs/ens6/range-s1.pt"
for p in none noise:0.12; do
  python -m crossfusor.evaluation.benchmark $D --split val --samples 2 --perturb $p --seed 0 --no-progress $SV \
    --models cv,origin-s0:ddim10+mu,origin-s1:ddim10+mu,share1-s0:ddim10+mu,share1-s1:ddim10+mu,range-s0:ddim10+mu,range-s1:ddim10+mu \
    --json benchmarks/results/ens6-single-val-${p/:/}.json
done
# The same three last phases with a common speed offset of the platoon (--augment-speed-offset 15)
# were to be trained on all data if the offset first won its rule on the held-out period
# (run_benchmarks.sh, period-dev-speed-*.json). Their rule, written before any of those scores: the
# three with the offset replace crossfusor-ngsim if their mean RMSE / CV over 1-5 s and over ens-val's
# three val views is lower than the shipped ensemble's, the test part then scored once. The offset
# lost on the held-out period (0.6694 against 0.6699 with noise:0.08), so they were not trained.
# The shipped recipe with --width 2 on its plain phase (every width of the network doubled; the last
# phases keep the config they resume), from two draws of the plain phase (seeds 0 and 1, every phase
# of a draw with its seed): six members. Chosen on the held-out period: trained without it, seed 0's
# wide three were lower than the shipped three at 4 or 5 of the 5 horizons with 0.08 and with 0.12 m
# of noise and at most 0.001 of CV above at any horizon at five levels, and the six lower than those
# three at every horizon with 0.08 and 0.12 m (mean 0.6146 against 0.6462 with 0.08 m;
# run_benchmarks.sh, period-dev-ens-wide-*.json, period-dev-wide-six-*.json). Rule, written before
# any score of these members: the six (each member with its band, the pool with factors of its own)
# replace crossfusor-ngsim if their mean RMSE / CV over 1-5 s and over ens-val's three val views (12
# samples, 2 a member: ens-wide-val-*.json) is lower than the shipped three's; the test part is then
# scored once. Seed 0's wide three are scored after, on their own (ens-wide-three-val-*.json, 4
# samples a member): if the six do not win, the three replace crossfusor-ngsim by the same rule on
# those files (written with this one, before any score of these members), the test part then scored
# once; if the six win, the three are a measurement. The files under runs/wide/ keep them apart from
# the shipped ones.
mkdir -p runs/wide
for seed in 0 1; do
  python train_predictor.py $D $P $S --seed $seed --epochs 3 --width 2 --no-calibration \
    --out runs/wide/plain-s$seed-3.pt
  python train_predictor.py $D $P $S $F --seed $seed --resume runs/wide/plain-s$seed-3.pt --no-calibration \
    --out runs/wide/plain-s$seed.pt
  for m in origin share1 range; do
    FROM=runs/wide/plain-s$seed.pt last_phase $m runs/wide/$m-s$seed.pt --seed $seed
    $B --checkpoint runs/wide/$m-s$seed.pt --samplers ddim10+mu --samples 20 --centre prior-mean
    $B --checkpoint runs/wide/$m-s$seed.pt --samplers ddim1+mu --samples 8
  done
done
EW=runs/wide/origin-s0.pt+runs/wide/share1-s0.pt+runs/wide/range-s0.pt
EW6=$EW+runs/wide/origin-s1.pt+runs/wide/share1-s1.pt+runs/wide/range-s1.pt
# ship_rule FILE NAME CKPT: CKPT as NAME beside the shipped three on ens-val's three val views (12
# samples; benchmarks/results/FILE-*.json), then the ensemble's rule. Each pool's factors are stored in
# its members under that member set's own key (crossfusor.diffusion.ensemble.member_key), so the six's
# and the three's share the member files. (The three's recorded files name copies of them under
# runs/wide/three/: the same weights and bands.)
ship_rule() {
  local file=$1 name=$2 ckpt=$3 p
  for p in none noise:0.06 noise:0.12; do
    python -m crossfusor.evaluation.benchmark $D --split val --samples 12 --perturb $p --seed 0 --no-progress \
      --models cv,crossfusor-ngsim,$name --checkpoint $name=$ckpt $SHIPPED_THEN --json benchmarks/results/$file-${p/:/}.json
  done
  python benchmarks/ship_forecaster.py --view benchmarks/results/$file-none.json:us101 \
    --view benchmarks/results/$file-noise0.06.json:i80-pairs --view benchmarks/results/$file-noise0.12.json:i80-pairs \
    --candidate $name --incumbent crossfusor-ngsim
}
$C --checkpoint $EW6 --samplers ddim10+mu --samples 24
ship_rule ens-wide-val wide-six $EW6
# It did not win: 0.646 against 0.620 (0.6458 against 0.6197), behind on every view (0.071 of CV at 1 s
# on US-101 as recorded, ahead there at 4-5 s only); so the wide three's rule was applied
$C --checkpoint $EW --samplers ddim10+mu --samples 21
ship_rule ens-wide-three-val wide-three $EW
# It did not win either: 0.681 against 0.620 (0.6807 against 0.6197); crossfusor-ngsim stays the three
# The same on I-80 val with the raw US-101 rows' own noise (recorded-noise, the rows of US-101's val
# and test blocks; crossfusor.data.recorded_noise) in place of the synthetic noise: does the kind of
# noise change the verdict? A measurement, nothing chosen on it (ens-wide-val-recorded.json)
python -m crossfusor.evaluation.benchmark --data $I --split val --samples 12 --perturb recorded-noise:$U@held-out \
  --seed 0 --no-progress --models cv,crossfusor-ngsim,wide-six,wide-three --checkpoint wide-six=$EW6 $SHIPPED_THEN \
  --checkpoint wide-three=$EW --json benchmarks/results/ens-wide-val-recorded.json
# ... and which members read it: each of the shipped three and of seed 0's wide three alone, with it
# and with noise:0.06, and (written after those two were scored) on US-101 val as recorded, the rule's
# real-noise view, where the shipped three led the six by 0.071 at 1 s (ens-members-val-*.json; mu, 4
# samples; measurements, nothing chosen on them)
members() {  # members FILE DATA [FLAGS]: the six members alone, into benchmarks/results/ens-members-val-FILE.json
  local m="origin:ddim10+mu,every-window:ddim10+mu,noise-range:ddim10+mu"
  m="$m,wide-origin:ddim10+mu,wide-share1:ddim10+mu,wide-range:ddim10+mu"
  python -m crossfusor.evaluation.benchmark --data $2 --split val --samples 4 --seed 0 --no-progress "${@:3}" \
    --models cv,$m --checkpoint origin=$N.pt --checkpoint every-window=$N-every-window.pt \
    --checkpoint noise-range=$N-noise-range.pt --checkpoint wide-origin=runs/wide/origin-s0.pt \
    --checkpoint wide-share1=runs/wide/share1-s0.pt --checkpoint wide-range=runs/wide/range-s0.pt \
    --json benchmarks/results/ens-members-val-$1.json
}
members recorded $I --perturb recorded-noise:$U@held-out
members noise0.06 $I --perturb noise:0.06
members us101 $U
# The first member's last phase with the raw rows' own noise in place of noise:0.12 was to be trained
# here and its three put to ship_rule if its probe on the held-out period passed; it failed
# (run_benchmarks.sh, period-dev-recorded-*.json), so neither runs
# A second draw of the shipped recipe, pooled with the first. With the raw rows' own noise, members
# that share a plain phase make the same errors (pairs-val-recorded.json, run_benchmarks.sh: benchmark
# --pair-errors), and the shipped three share one. So every phase again with seed 1, the plain phase's too: three more members of the
# shipped size. Rule, written before any score of these members: the six narrow members (each with
# its band, the pool with factors of its own) replace crossfusor-ngsim if their mean RMSE / CV over
# 1-5 s and over four val views (ens-val's three, and I-80 val with the raw US-101 rows' own noise,
# recorded-noise:$U@held-out; 12 samples, 2 a member: narrow6-val-*.json) is lower than the shipped
# three's, and if on US-101 val as recorded they are ahead of regressor-ngsim at every horizon (as the
# test target asks of every baseline); the test part is then scored once. The fourth view came in after
# ens-wide-val-recorded.json showed the synthetic views reward training on the synthetic noise's kind;
# the shipped three's scores on all four were known when this was written. The copies under
# runs/narrow6/ keep the shipped files' factors apart.
mkdir -p runs/draw2 runs/narrow6
member_file() {  # the shipped names' pattern: crossfusor-ngsim[-every-window|-noise-range]-draw2.pt
  case $1 in origin) echo crossfusor-ngsim-draw2.pt ;; share1) echo crossfusor-ngsim-every-window-draw2.pt ;;
    range) echo crossfusor-ngsim-noise-range-draw2.pt ;; esac
}
python train_predictor.py $D $P $S --seed 1 --epochs 3 --no-calibration --out runs/draw2/plain-3.pt
python train_predictor.py $D $P $S $F --seed 1 --resume runs/draw2/plain-3.pt --no-calibration --out runs/draw2/plain.pt
cp $N.pt $N-every-window.pt $N-noise-range.pt runs/narrow6/
for m in origin share1 range; do
  t=$(member_file $m)
  FROM=runs/draw2/plain.pt last_phase $m runs/draw2/$m.pt --seed 1
  cp runs/draw2/$m.pt runs/narrow6/$t
  $B --checkpoint runs/narrow6/$t --samplers ddim10+mu --samples 20 --centre prior-mean
  $B --checkpoint runs/narrow6/$t --samplers ddim1+mu --samples 8
done
EN=runs/narrow6/crossfusor-ngsim.pt+runs/narrow6/crossfusor-ngsim-every-window.pt
EN=$EN+runs/narrow6/crossfusor-ngsim-noise-range.pt+runs/narrow6/crossfusor-ngsim-draw2.pt
EN=$EN+runs/narrow6/crossfusor-ngsim-every-window-draw2.pt+runs/narrow6/crossfusor-ngsim-noise-range-draw2.pt
$C --checkpoint $EN --samplers ddim10+mu --samples 24
for p in none noise:0.06 noise:0.12; do
  python -m crossfusor.evaluation.benchmark $D --split val --samples 12 --perturb $p --seed 0 --no-progress \
    --models cv,crossfusor-ngsim,regressor-ngsim,narrow6 --checkpoint narrow6=$EN $SHIPPED_THEN \
    --json benchmarks/results/narrow6-val-${p/:/}.json
done
python -m crossfusor.evaluation.benchmark --data $I --split val --samples 12 --perturb recorded-noise:$U@held-out \
  --seed 0 --no-progress --models cv,crossfusor-ngsim,narrow6 --checkpoint narrow6=$EN $SHIPPED_THEN \
  --json benchmarks/results/narrow6-val-recorded.json
V=benchmarks/results/narrow6-val
T=$N.pt+$N-every-window.pt+$N-noise-range.pt+$N-draw2.pt+$N-every-window-draw2.pt+$N-noise-range-draw2.pt
python benchmarks/ship_forecaster.py --view $V-none.json:us101 --view $V-noise0.06.json:i80-pairs \
  --view $V-noise0.12.json:i80-pairs --view $V-recorded.json:i80-pairs --ahead-of $V-none.json:us101:regressor-ngsim \
  --candidate narrow6 --incumbent crossfusor-ngsim --ship $EN $T
# They won: 0.619 against 0.630 (ahead on all four views, by 0.082 of CV at 1 s with the raw rows' own
# noise; on US-101 val 0.725 against 0.729 for regressor-ngsim at 1 s). So they ship (--ship above: each
# file copied onto the shipped one in its place), and the pool is given factors for the env's sampler as
# the three had (DDIM-1, 8 samples); the test part is scored once, 24 samples (4 a member, as the pool's
# DDIM-10 factors were fitted: run_benchmarks.sh, headline-ens6-test.json)
$C --checkpoint $T --samplers ddim1+mu --samples 8
# Each member of the second draw alone, on the members views of the shipped three (US-101 val as
# recorded, I-80 val with the raw rows' own noise; ens-members-val-*.json): is the shipped three's
# 0.711-0.761 at 1 s on US-101 val their draw's? (draw2-members-val-*.json; mu, 4 samples; a
# measurement, nothing chosen on it)
M2="--models cv,origin:ddim10+mu,every-window:ddim10+mu,noise-range:ddim10+mu"
M2="$M2 --checkpoint origin=runs/narrow6/crossfusor-ngsim-draw2.pt"
M2="$M2 --checkpoint every-window=runs/narrow6/crossfusor-ngsim-every-window-draw2.pt"
M2="$M2 --checkpoint noise-range=runs/narrow6/crossfusor-ngsim-noise-range-draw2.pt"
python -m crossfusor.evaluation.benchmark --data $U --split val --samples 4 --seed 0 --no-progress $M2 \
  --json benchmarks/results/draw2-members-val-us101.json
python -m crossfusor.evaluation.benchmark --data $I --split val --samples 4 --seed 0 --no-progress $M2 \
  --perturb recorded-noise:$U@held-out --json benchmarks/results/draw2-members-val-recorded.json
# Narrow and wide members pooled. With the raw rows' own noise a narrow member and a wide one err
# apart (pairs-val-recorded.json: correlation 0.51-0.60 at 1 s, against 0.73-0.95 within the shipped
# three), and on the hidden check's stand-in the wide recipe's six, trained without the period, were
# the best pool scored (run_benchmarks.sh, period-heldout-future-recorded.json). Rule, written before
# any score of this pool: the shipped six and the wide six above (seed 0's and seed 1's wide three),
# twelve members, replace crossfusor-ngsim if their mean RMSE / CV over 1-5 s and over the six's four
# rule views is lower than the six's, and if on US-101 val as recorded they are ahead of
# regressor-ngsim at every horizon; the test part is then scored once. Both pools at 24 samples in
# the same run (2 a member for the twelve, 4 for the six), each view on the one source it scores
# (twelve-val-*.json). The six's scores on these views at 12 samples are known (narrow6-val-*.json),
# the twelve's on none. The point forecast and so the rule do not depend on the pool's factors,
# fitted after for the band (the six's keep their own key).
N6=$N.pt+$N-every-window.pt+$N-noise-range.pt+$N-draw2.pt+$N-every-window-draw2.pt+$N-noise-range-draw2.pt
E12=$N6+$EW6
TW="--samples 24 --seed 0 --no-progress --models cv,crossfusor-ngsim,regressor-ngsim,twelve"
TW="$TW --checkpoint crossfusor-ngsim=$N6 --checkpoint twelve=$E12"
python -m crossfusor.evaluation.benchmark --data $U --split val $TW --json benchmarks/results/twelve-val-none.json
for v in noise0.06=noise:0.06 noise0.12=noise:0.12 recorded=recorded-noise:$U@held-out; do  # FILE=PERTURBATION
  python -m crossfusor.evaluation.benchmark --data $I --split val $TW --perturb ${v#*=} \
    --json benchmarks/results/twelve-val-${v%%=*}.json
done
V=benchmarks/results/twelve-val
python benchmarks/ship_forecaster.py --view $V-none.json:us101 --view $V-noise0.06.json:i80-pairs \
  --view $V-noise0.12.json:i80-pairs --view $V-recorded.json:i80-pairs --ahead-of $V-none.json:us101:regressor-ngsim \
  --candidate twelve --incumbent crossfusor-ngsim
# They did not win: lower by 0.0002 on the score (0.6087 against 0.6089), but behind regressor-ngsim
# at 1 s on US-101 val (0.749 against 0.729); ahead with the raw rows' own noise (0.700 against 0.770
# at 1 s), behind with synthetic noise. crossfusor-ngsim stays the six, and the twelve's pool factors
# were not fitted. (On the I-80 synthetic views the six's figures are not narrow6-val's: that file
# scored both sources in one run, so its noise draws are others.)
# The pool's band of its own (a scale and a floor per roughness bin on the pooled samples,
# crossfusor.diffusion.bands) in place of its factors, if it wins its rule on the held-out period
# (run_benchmarks.sh, period-dev-band6-recorded.json; written before its scores): the shipped six get it
# for the benchmark's sampler (DDIM-10, 24 samples, the factors' settings; the env's DDIM-1 factors stay),
# and its coverage is scored once on the test part (headline-ens6-band-test.json; the point forecast,
# and so every RMSE, is the six's as scored)
# It lost there (0.95-0.98 against the factors' 0.94-0.96): the six keep their factors
# The plain GRU as a checkpoint (the benchmark's `gru`, fitted the same way), for the views that
# filter or perturb the histories it must not be fitted on (run_benchmarks.sh, proxy-*.json)
python train_predictor.py $D $P $S --model gru --epochs 2 --batch-size 128 --patience 2 --out runs/gru-ngsim.pt
# Generalisation probes, chosen on val (RESULTS.md, "Generalisation"): platoons alone, the
# residual over constant velocity or over a fitted IDM
python train_predictor.py $D $S --epochs 10 --anchor cv --out runs/platoons-cv.pt
python train_predictor.py $D $S --epochs 10 --anchor idm --out runs/platoons-idm.pt
# The paper's ablations on the platoons alone (RESULTS.md, "Ablations"; full = platoons-cv)
python train_predictor.py $D $S --epochs 10 --no-noise-scaling --out runs/platoons-no-noise-scaling.pt
python train_predictor.py $D $S --epochs 10 --no-history-encoding --out runs/platoons-small.pt
python train_predictor.py $D $S --epochs 10 --no-cross-attention --out runs/platoons-no-cross-attention.pt
# ... and the design's one addition to the paper's network, the learned prior mean (the paper's
# zero-mean prior instead)
python train_predictor.py $D $S --epochs 10 --no-prior-mean --out runs/platoons-no-prior-mean.pt
# The default `crossfusor` (the env's, crossfusor/pretrained/crossfusor-mixed.pt): crossfusor-ngsim
# as first trained (no perturbations: the env's histories are exact), warm-started on NGSIM plus 20 episodes of rollout platoons, 2 annealed epochs; calibrated for
# the env's sampler (DDIM-1, 8 samples, centred on the prior mean) and the benchmark's (DDIM-10, 20).
# Shipping rule, fixed before the fresh range is scored: the retrained file replaces the one the
# shipped agent was trained with if, driving the shipped agent on development episodes 100-199,
# it has no more collisions and a pooled p5 headway at most 0.05 s lower; then the fresh range
# (5000-5499) is scored once with it. The rule is applied by hand to the two JSON files below
# (their "summary": collision_rate and p5_headway_pooled_s, each [value, low, high]).
python -m envs.collect_platoons --episodes 20 --seed 0 --out runs/rollouts-train.npz --no-progress
R="--data runs/rollouts-train.npz"
python train_predictor.py $D $R $P $S $F --resume runs/crossfusor-ngsim.pt --no-calibration \
  --out runs/crossfusor-mixed.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/crossfusor-mixed.pt $D $R --samplers ddim1+mu \
  --centre prior-mean --samples 8 --seed 0
python -m crossfusor.diffusion.calibration --checkpoint runs/crossfusor-mixed.pt $D $R --samplers ddim10+mu \
  --centre prior-mean --samples 20 --seed 0
python -m agents.evaluate --agent pretrained --episodes 100 --seed 100 --json runs/dev-old.json
cp runs/crossfusor-mixed.pt crossfusor/pretrained/crossfusor-mixed.pt
python -m agents.evaluate --agent pretrained --episodes 100 --seed 100 --json runs/dev-new.json
# A default robust to raw rows? The env's default reads raw NGSIM rows badly (it never saw a perturbed
# history; the benchmark names it there). Candidate: the shipped crossfusor-ngsim's origin-kept member
# (perturbation-trained) warm-started on NGSIM plus the same rollouts for 2 annealed epochs, half
# the windows perturbed as that member's were, its epoch chosen on val as recorded. Rule, written
# before its scores (run_benchmarks.sh, env-val-robust-ddim1.json and robust-default-val-none.json):
# the agent's development-episode rule above is then applied to it if (1) on the rollouts' val
# blocks with the env's sampler (DDIM-1, 8 samples) its RMSE is within 2% of the default's at every
# horizon, and (2) on US-101 val as recorded its mean RMSE / CV over 1-5 s is lower than the
# default's by 0.02 or more. It ships only through that rule.
python train_predictor.py $D $R $P $S $F $A --resume crossfusor/pretrained/crossfusor-ngsim.pt \
  --no-calibration --out runs/mixed-robust.pt
# The ACC agent's recipe (agents/pretrained/acc-sac-crossfusor.zip and its JSON), and its
# shipping rule: the run with the fewest collisions on validation episodes 50-99, then the
# highest reward per step (benchmarks/ship_agent.py). The shipped agent is seed 0 of this recipe,
# trained with the forecasts of the default forecaster's by-platoon-split checkpoint, picked against seed 1 of it and
# seed 2 of the same recipe without set speed, TTC features, impact term, demonstrations and
# brake headroom (its JSON lists the three).
for s in 0 1 2; do
  python -m agents.train_acc --algo sac --forecast crossfusor --timesteps 30000 --eval-every 5000 \
    --eval-episodes 3 --action-smoothing 0.6 --hard-starts 0.3 --speed-cap 25.0 --ttc-features \
    --brake-headroom 1.5 --reward w_impact=10 --demos 5000 --seed $s --no-progress --out runs/acc-crossfusor-s$s
done
python benchmarks/ship_agent.py --val-episodes 50 runs/acc-crossfusor-s0 runs/acc-crossfusor-s1 runs/acc-crossfusor-s2
