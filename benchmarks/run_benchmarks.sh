#!/usr/bin/env bash
# Every table of benchmarks/RESULTS.md, into benchmarks/results/ (2-core CPU, one torch
# thread a process). Needs the checkpoints of benchmarks/train_all.sh for the probes.
set -euo pipefail
U=../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt
I=../shared/data/ngsim/i80-pairs
D="--data $U --data $I"
R=benchmarks/results
mkdir -p runs
# crossfusor-ngsim where a command names it without a --checkpoint of its own (a later one wins): the
# ensemble of three that the commands written while it shipped met (its three files, whose pool
# factors are kept under their own key); the six shipped since are pinned where scored ($N6)
N3=crossfusor/pretrained/crossfusor-ngsim
N6=$N3.pt+$N3-every-window.pt+$N3-noise-range.pt+$N3-draw2.pt+$N3-every-window-draw2.pt+$N3-noise-range-draw2.pt
B="python -m crossfusor.evaluation.benchmark --seed 0 --no-progress"
B="$B --checkpoint crossfusor-ngsim=$N3.pt+$N3-every-window.pt+$N3-noise-range.pt"
# 20 samples a window wherever a command gives no --samples of its own (a later one wins): the count
# those commands' figures were scored at (the benchmark's default is each model's fitted count)
B="$B --samples 20"
# at_commit SHA ARGS: `python ARGS` under an earlier commit's code, for the flags since removed
source benchmarks/at_commit.sh
OLDB="-m crossfusor.evaluation.benchmark --seed 0 --no-progress"
# Data: constant velocity on causal and on published speeds (test part, no model involved)
for sp in causal published; do $B $D --split test --models cv,ca --speed $sp --json $R/cv-speeds-$sp-test.json; done
# Smoothing and look-ahead: history filters on the raw US-101 rows (val)
for f in none causal:5 causal:9 centred:5 centred:9; do
  $B --data $U --split val --models cv,ca,kf,idm,gru --input-filter $f --json $R/filter-val-${f/:/}.json
done
# (crossfusor-ngsim as shipped when these were scored, commit f6735ad)
git show f6735ad:crossfusor/pretrained/crossfusor-ngsim.pt > runs/crossfusor-ngsim-f6735ad.pt
for f in none causal:5 centred:5; do
  $B --data $U --split val --models cv,crossfusor-ngsim --samples 10 --input-filter $f \
    --checkpoint crossfusor-ngsim=runs/crossfusor-ngsim-f6735ad.pt --json $R/filter-model-val-${f/:/}.json
done
# The centre of crossfusor-ngsim's samples, chosen on val
$B $D --split val --models cv,new:ddim10+samples,new:ddim10+mu --checkpoint new=runs/crossfusor-ngsim.pt \
  --samples 20 --json $R/centre-val.json
# The headline: the test part, scored once per shipped model. First the NGSIM models as first
# trained (runs/ of train_all.sh) with every baseline, then the shipped ones (trained on
# perturbed histories) beside constant velocity; the baselines' rows are the first file's
$B $D --pair-data $I --pair-data $U --split test --samples 20 \
  --models cv,kf,ca,idm,lstm,gru,regressor-ngsim,crossfusor-ngsim \
  --checkpoint crossfusor-ngsim=runs/crossfusor-ngsim.pt --checkpoint regressor-ngsim=runs/regressor-ngsim.pt \
  --json $R/headline-test.json --plot $R/headline-test.png
$B $D --pair-data $I --pair-data $U --split test --samples 20 --models cv,regressor-ngsim,crossfusor-ngsim \
  --checkpoint crossfusor-ngsim=runs/crossfusor-ngsim-aug.pt --checkpoint regressor-ngsim=runs/regressor-ngsim-aug.pt \
  --json $R/headline-shipped-test.json --plot $R/headline-shipped-test.png
# The shipped crossfusor-ngsim with its band (a scale and a floor per roughness bin; train_all.sh): the
# test part scored once more, for the band's coverage (its point forecasts are unchanged)
$B $D --pair-data $I --pair-data $U --split test --samples 20 --models cv,crossfusor-ngsim \
  --checkpoint crossfusor-ngsim=runs/cal-band.pt --json $R/headline-band-test.json
# Generalisation: the anchor and the pair data (val)
$B $D --split val --models cv,idm,gru,platoons-cv,platoons-idm,pairs-cv --samples 10 \
  --checkpoint platoons-cv=runs/platoons-cv.pt --checkpoint platoons-idm=runs/platoons-idm.pt \
  --checkpoint pairs-cv=runs/crossfusor-ngsim.pt --json $R/anchor-val.json
# The paper's ablations (val)
$B $D --split val --samples 10 --models cv,full,no-noise-scaling,no-history-encoding \
  --checkpoint full=runs/platoons-cv.pt --checkpoint no-noise-scaling=runs/platoons-no-noise-scaling.pt \
  --checkpoint no-history-encoding=runs/platoons-small.pt --json $R/ablations-val.json
$B $D --split val --samples 10 --models cv,no-cross-attention \
  --checkpoint no-cross-attention=runs/platoons-no-cross-attention.pt --json $R/ablation-no-cross-attention-val.json
# The learned prior mean against the paper's zero-mean prior (--no-prior-mean), the full network
# retrained beside it by its command: a measurement for the ablation table, nothing chosen on it
$B $D --split val --samples 10 --models cv,full,no-prior-mean --checkpoint full=runs/platoons-cv.pt \
  --checkpoint no-prior-mean=runs/platoons-no-prior-mean.pt --json $R/ablation-no-prior-mean-val.json
# The retrained full network differs from the table's (RESULTS section 5): 2 epochs of its command under
# the table's code (bbcec27) and under this one, seeds 0 and 1, scored alike (probes, nothing chosen)
for s in 0 1; do
  at_commit bbcec27 train_predictor.py $D --seed $s --no-progress --epochs 2 --anchor cv --no-calibration \
    --out runs/two-old-s$s.pt
  python train_predictor.py $D --seed $s --no-progress --epochs 2 --anchor cv --no-calibration --out runs/two-new-s$s.pt
  $B $D --split val --samples 4 --models cv,old,new --checkpoint old=runs/two-old-s$s.pt \
    --checkpoint new=runs/two-new-s$s.pt --json $R/two-epochs-s$s-val.json
done
# Across data sets: Crossfusor trained on one source alone, baselines fitted on its train
# block, every model scored on the other source
for src in US101 I80; do
  if [ $src = US101 ]; then A=$U; O=$I; else A=$I; O=$U; fi
  python train_predictor.py --data $A --pair-data $A --seed 0 --no-progress --epochs 3 --out runs/only-$src-3.pt
  python train_predictor.py --data $A --pair-data $A --seed 0 --no-progress --epochs 2 --lr 3e-4 \
    --lr-schedule cosine --resume runs/only-$src-3.pt --out runs/only-$src.pt
done
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 \
  --models cv,ca,kf,idm,gru,cf-us101 --checkpoint cf-us101=runs/only-US101.pt --json $R/cross-us101-to-i80.json
$B --data $U --fit-data $I --pair-data $I --split all --stride 5 --samples 10 \
  --models cv,ca,kf,idm,gru,cf-i80 --checkpoint cf-i80=runs/only-I80.pt --json $R/cross-i80-to-us101.json
# The same single-source models with the shipped model's perturbations in their last 2 epochs, the
# epoch chosen on their own source's val part as recorded and perturbed toward the other kind of
# source (noise on the smoothed pairs, a tracker's smoothing on the raw rows); each also calibrated
# with a band (a scale and a floor per roughness bin) on the same two views; scored as above
AUG="--augment-noise 0.12 --augment-length 0.5 --augment-drop-follower 0.1 --augment-share 0.5"
for src in US101 I80; do
  if [ $src = US101 ]; then A=$U; toward=smooth:0.1; else A=$I; toward=noise:0.12; fi
  python train_predictor.py --data $A --pair-data $A --seed 0 --no-progress --epochs 2 --lr 3e-4 \
    --lr-schedule cosine $AUG --val-perturb $toward --resume runs/only-$src-3.pt --out runs/only-$src-aug.pt
  cp runs/only-$src-aug.pt runs/only-$src-aug-band.pt
  python -m crossfusor.diffusion.calibration --checkpoint runs/only-$src-aug-band.pt --data $A --samplers ddim10 \
    --samples 10 --seed 0 --also-perturbed $toward --floor --rough-edges 0.7 --windows 2000
done
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 --models cv,ca,kf,idm,gru,aug,aug-band \
  --checkpoint aug=runs/only-US101-aug.pt --checkpoint aug-band=runs/only-US101-aug-band.pt \
  --by-speed 2,5,10 --json $R/cross-aug-us101-to-i80.json
$B --data $U --fit-data $I --pair-data $I --split all --stride 5 --samples 10 --models cv,ca,kf,idm,gru,aug,aug-band \
  --checkpoint aug=runs/only-I80-aug.pt --checkpoint aug-band=runs/only-I80-aug-band.pt \
  --by-speed 2,5,10 --json $R/cross-aug-i80-to-us101.json
# The I-80 model trained on perturbed windows from its first epoch, its targets standardised by
# their perturbed spread (Crossfusor._fit_stats with augment: the origin's shift widens the spread
# at the first frames from 4 mm to centimetres). Rule, fixed before its val scores: it replaces the
# I-80 model above in the cross-source check if its mean RMSE / CV over the five horizons and over
# I-80 val as recorded and with noise:0.12 (std-recipe-i80-val-*.json) is lower; then calibrated as
# above and scored across (cross-std-i80-to-us101.json)
python train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 3 $AUG --val-perturb noise:0.12 \
  --out runs/only-I80-std-3.pt
python train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 2 --lr 3e-4 --lr-schedule cosine \
  $AUG --val-perturb noise:0.12 --resume runs/only-I80-std-3.pt --out runs/only-I80-std.pt
for p in none noise:0.12; do
  $B --data $I --split val --samples 10 --perturb $p --models cv,aug,std \
    --checkpoint aug=runs/only-I80-aug.pt --checkpoint std=runs/only-I80-std.pt --json $R/std-recipe-i80-val-${p/:/}.json
done
python benchmarks/ship_forecaster.py --view $R/std-recipe-i80-val-none.json:i80-pairs \
  --view $R/std-recipe-i80-val-noise0.12.json:i80-pairs --candidate std --incumbent aug
# (std won, 0.551 against 0.633); the baselines' rows are cross-aug-i80-to-us101.json's
cp runs/only-I80-std.pt runs/only-I80-std-band.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/only-I80-std-band.pt --data $I --samplers ddim10 \
  --samples 10 --seed 0 --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000
$B --data $U --fit-data $I --pair-data $I --split all --stride 5 --samples 10 --models cv,std,std-band \
  --checkpoint std=runs/only-I80-std.pt --checkpoint std-band=runs/only-I80-std-band.pt \
  --by-speed 2,5,10 --json $R/cross-std-i80-to-us101.json
# The same I-80 model as an ensemble of three seeds (0, the model above, and 1 and 2 trained the same
# way: its annealed epochs were not kept, so its 3 epochs), each with its band as above and the pool
# with factors of its own (crossfusor.diffusion.calibration on the three, 21 samples). Rule, written
# before its scores: it replaces the I-80 model of the cross-source check if its mean RMSE / CV over
# 1-5 s and over I-80 val as recorded and with noise:0.12 (12 samples: cross-ens-i80-val-*.json) is
# lower; then it is scored across (cross-ens-i80-to-us101.json), the baselines being the table's
for seed in 1 2; do
  python train_predictor.py --data $I --pair-data $I --seed $seed --no-progress --epochs 3 $AUG \
    --val-perturb noise:0.12 --out runs/only-I80-std-s$seed.pt
  python -m crossfusor.diffusion.calibration --checkpoint runs/only-I80-std-s$seed.pt --data $I --samplers ddim10 \
    --samples 10 --seed 0 --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000
done
IE=runs/only-I80-std-band.pt+runs/only-I80-std-s1.pt+runs/only-I80-std-s2.pt
python -m crossfusor.diffusion.calibration --checkpoint $IE --data $I --samplers ddim10 --samples 21 --seed 0 \
  --also-perturbed noise:0.12 --windows 2000
for p in none noise:0.12; do
  $B --data $I --split val --samples 12 --perturb $p --models cv,std,ens --checkpoint std=runs/only-I80-std-band.pt \
    --checkpoint ens=$IE --json $R/cross-ens-i80-val-${p/:/}.json
done
python benchmarks/ship_forecaster.py --view $R/cross-ens-i80-val-none.json:i80-pairs \
  --view $R/cross-ens-i80-val-noise0.12.json:i80-pairs --candidate ens --incumbent std
$B --data $U --split all --stride 5 --samples 21 --models cv,ens --checkpoint ens=$IE --by-speed 2,5,10 \
  --json $R/cross-ens-i80-to-us101.json
# (it won, 0.520 against 0.522); seeds 1 and 2 alone across, for the spread of the seeds (seed 0
# alone across: online-cross-i80-to-us101.json, below)
for seed in 1 2; do
  $B --data $U --split all --stride 5 --samples 10 --models cv,s$seed --checkpoint s$seed=runs/only-I80-std-s$seed.pt \
    --json $R/cross-seed$seed-i80-to-us101.json
done
# The same I-80 model with its targets standardised half-way (--spread-blend 0.5 in the code of
# commit 6fa9a43, since removed) lost the rule above to it, written before its scores: 0.583
# against 0.551 (blend-recipe-i80-val-*.json), so it was not scored across
# A recording period held out: the I-80 pairs of 17:15-17:30 kept out of training altogether (their
# files linked into runs/ by period), the shipped recipe trained on the rest (US-101 and I-80
# 17:00-17:15, with their leader-study runs): 3 + 2 plain epochs, 2 perturbed, the band fitted the
# same way; every held-out window scored, as recorded and with raw-level noise, beside baselines
# fitted on the same train blocks (period-heldout-*.json)
for p in 0500pm-0515pm 0515pm-0530pm; do
  mkdir -p runs/i80-$p && ln -sf "$PWD/$I"/i80-${p}_* runs/i80-$p/
done
A=runs/i80-0500pm-0515pm; H=runs/i80-0515pm-0530pm
PD="--data $U --data $A --pair-data $A --pair-data $U --seed 0 --no-progress"
# The ensemble's three last phases, from the plain weights below: last_phase MEMBER OUT [FLAGS...]
# (aug: half the windows perturbed at 0.12 m; share1: every window; range: the noise level drawn
# from 0.04-0.16 m; FLAGS, such as another seed or the speed offset, are added to the member's own;
# FROM, if set, names other starting weights)
last_phase() {
  local m=$1 out=$2
  shift 2
  case $m in
    aug) set -- $AUG --val-perturb noise:0.12 "$@" ;;
    share1) set -- $AUG1 --val-perturb noise:0.12 "$@" ;;
    range) set -- ${AUG/--augment-noise 0.12/--augment-noise 0.16 --augment-noise-min 0.04} --val-perturb noise:0.04-0.16 "$@" ;;
  esac
  ${RUN:-python} train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine "$@" \
    --resume ${FROM:-runs/period-plain.pt} --no-calibration --out $out
}
# The plain epochs, trained without the period: plain_phase NAME [FLAGS...] writes runs/NAME-3.pt
# (3 epochs) and runs/NAME-plain.pt (2 annealed epochs from it); FLAGS, such as an ablation, go to both
# through the first's checkpoint
plain_phase() {
  local name=$1
  shift
  python train_predictor.py $PD --epochs 3 "$@" --no-calibration --out runs/$name-3.pt
  python train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine --resume runs/$name-3.pt \
    --no-calibration --out runs/$name-plain.pt
}
plain_phase period
last_phase aug runs/period-aug.pt
cp runs/period-aug.pt runs/period-aug-band.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/period-aug-band.pt --data $U --data $A --seed 0 \
  --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000 --samplers ddim10+mu --samples 20 --centre prior-mean
for p in none noise:0.12; do
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 10 --perturb $p \
    --models cv,ca,idm,gru,plain,aug-band --checkpoint plain=runs/period-plain.pt \
    --checkpoint aug-band=runs/period-aug-band.pt --by-speed 2,5,10 --json $R/period-heldout-${p/:/}.json
done
# ... and with the noise of a typical raw window (0.08 m: "Choosing the last phase on a period held out")
$B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 10 --perturb noise:0.08 \
  --models cv,ca,idm,gru,aug-band --checkpoint aug-band=runs/period-aug-band.pt --by-speed 2,5,10 \
  --json $R/period-heldout-noise0.08.json
# The last phase chosen on that period (RESULTS.md, "Choosing the last phase on a period held out").
# Candidates, each one change to the recipe above, trained without the period: every window
# perturbed (share1), the perturbed phase from the 3-epoch weights (from3), only the windows
# smoother than 0.7 m/s^2 perturbed (rawlike), and share1 with from3. View: the held-out period's
# train and val blocks (--split dev, its test block untouched) with noise:0.12, the point forecast
# mu. Rule, written before the candidates' scores: the lowest mean RMSE / CV over 1-5 s wins if it
# beats the shipped recipe by 0.005 (rawlike and share1from3 were added later, to beat share1 by as
# much); the winner is trained on all data and must win train_all.sh's rule too.
AUG1="--augment-noise 0.12 --augment-length 0.5 --augment-drop-follower 0.1 --augment-share 1.0"
last_phase share1 runs/period-v-share1.pt
python train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine $AUG --val-perturb noise:0.12 \
  --resume runs/period-3.pt --no-calibration --out runs/period-v-from3.pt
# (rawlike: --augment-raw-above 0.7, a flag of the code of commit 5aaeff7, removed after it lost to share1)
at_commit 5aaeff7 train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine $AUG1 --augment-raw-above 0.7 \
  --val-perturb noise:0.12 --resume runs/period-plain.pt --no-calibration --out runs/period-v-rawlike.pt
python train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine $AUG1 --val-perturb noise:0.12 \
  --resume runs/period-3.pt --no-calibration --out runs/period-v-share1from3.pt
DEV="--data $H --fit-data $U --fit-data $A --split dev --samples 2"
DEV3=${DEV/--samples 2/--samples 3}  # an ensemble of three: one sample a member, mu averaged
C="--checkpoint plain=runs/period-plain.pt --checkpoint aug=runs/period-aug.pt"
V="share1 from3 share1from3 rawlike"
M="cv,plain:ddim10+mu,aug:ddim10+mu"
for v in $V; do C="$C --checkpoint $v=runs/period-v-$v.pt"; M="$M,$v:ddim10+mu"; done
for p in noise:0.12 none; do
  $B $DEV --perturb $p --models $M $C --json $R/period-dev-${p/:/}.json
done
# How the shipped recipe and every window perturbed degrade with the noise level on the same view
for p in noise:0.04 noise:0.06 noise:0.08 noise:0.18; do
  $B $DEV --perturb $p --models cv,aug:ddim10+mu,share1:ddim10+mu $C --json $R/period-dev-${p/:/}.json
done
# Each window's noise level drawn log-uniformly from 0.04 to 0.16 m in the last phase (half the
# windows, as shipped), chosen against alone by a rule written before its scores: the mean over the
# five views above (period-dev-range-*.json). It is a member of the ensemble below.
last_phase range runs/period-v-range.pt
for p in noise:0.04 noise:0.06 noise:0.08 noise:0.12 noise:0.18; do
  $B $DEV --perturb $p --models cv,range:ddim10+mu --checkpoint range=runs/period-v-range.pt \
    --json $R/period-dev-range-${p/:/}.json
done
# Ensembles of those last phases, trained without the period: each member's samples centred on its
# own mu, so the point forecast is the members' mu averaged. The shipped recipe with every window
# perturbed (ens-share1), with the noise level drawn from 0.04-0.16 m (ens-range), and all three
# (ens-all). Rule, written before their scores: the lowest mean over the five noise views of the
# mean RMSE / CV over 1-5 s wins if it beats the shipped recipe's 0.676 by 0.005; its members are
# then trained on all data, and the ensemble must beat the shipped model on the mean over three val
# views: US-101 as recorded, I-80 with noise:0.06 (a typical raw window) and with noise:0.12.
# (the point forecast is the members' mu averaged at any sample count: 2 for a pair, 3 for the three)
E="--checkpoint ens-share1=runs/period-aug.pt+runs/period-v-share1.pt"
E="$E --checkpoint ens-range=runs/period-aug.pt+runs/period-v-range.pt"
ENS3=runs/period-aug.pt+runs/period-v-share1.pt+runs/period-v-range.pt  # the three last phases, as the ensemble
E3="--checkpoint ens-all=$ENS3"
for p in noise:0.04 noise:0.06 noise:0.08 noise:0.12 noise:0.18; do
  $B $DEV --perturb $p --models cv,ens-share1:ddim10+mu,ens-range:ddim10+mu $E --json $R/period-dev-ens-${p/:/}.json
  $B $DEV3 --perturb $p --models cv,ens-all:ddim10+mu $E3 \
    --json $R/period-dev-ens3-${p/:/}.json
done
# The winner as trained without the period, with its band fitted the same way, on every held-out window
cp runs/period-v-share1.pt runs/period-share1-band.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/period-share1-band.pt --data $U --data $A --seed 0 \
  --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000 --samplers ddim10+mu --samples 20 --centre prior-mean
for p in noise:0.12 none; do
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 10 --perturb $p \
    --models cv,share1-band --checkpoint share1-band=runs/period-share1-band.pt --by-speed 2,5,10 \
    --json $R/period-heldout-share1-${p/:/}.json
done
# A fourth member: every window perturbed at a noise level drawn from 0.04-0.16 m (share1 and the
# range together), trained without the period the same way. Rule, written before its scores: the
# four-member ensemble replaces ens-all if its mean over the five noise views beats 0.661 by 0.005
# (period-dev-ens4-*.json; 4 samples, one a member). It did not: 0.662, ens-all stays.
python train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine \
  ${AUG1/--augment-noise 0.12/--augment-noise 0.16 --augment-noise-min 0.04} --val-perturb noise:0.04-0.16 \
  --resume runs/period-plain.pt --no-calibration --out runs/period-v-share1range.pt
E4="--checkpoint ens4=$ENS3+runs/period-v-share1range.pt"
for p in noise:0.04 noise:0.06 noise:0.08 noise:0.12 noise:0.18; do
  $B ${DEV/--samples 2/--samples 4} --perturb $p --models cv,ens4:ddim10+mu,share1range:ddim10+mu $E4 \
    --checkpoint share1range=runs/period-v-share1range.pt --json $R/period-dev-ens4-${p/:/}.json
done
# ens-all won, 0.661 against 0.676 (period-dev-ens*-*.json). As trained without the period, each
# member with its band fitted the same way and the pooled factors on top (12 samples, 4 a member),
# scored after the choice on every held-out window with the noise of a typical raw window, the
# stand-in's, and as reconstructed (period-heldout-ens-*.json)
cp runs/period-v-range.pt runs/period-range-band.pt
python -m crossfusor.diffusion.calibration --checkpoint runs/period-range-band.pt --data $U --data $A --seed 0 \
  --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000 --samplers ddim10+mu --samples 20 --centre prior-mean
PE=runs/period-aug-band.pt+runs/period-share1-band.pt+runs/period-range-band.pt
python -m crossfusor.diffusion.calibration --checkpoint $PE --data $U --data $A --seed 0 \
  --also-perturbed noise:0.12 --windows 2000 --samplers ddim10+mu --samples 12
for p in noise:0.08 noise:0.12 none; do
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 12 --perturb $p \
    --models cv,ens-band --checkpoint ens-band=$PE --by-speed 2,5,10 --json $R/period-heldout-ens-${p/:/}.json
done
# A probe, no rule written for it (RESULTS section 10): member weights per future frame and roughness
# bin, fitted on the period's train and val blocks and scored on its test block (code of a72c360)
at_commit a72c360 runs/at-a72c360/benchmarks/member_weights.py --members $PE --fit "--data $H --fit-data $A --split dev" \
  --score "--data $H --fit-data $A --split test" --perturb noise:0.04-0.16+noisy-future --seed 0
# A second seed of each member (seed 1, the same commands otherwise), for an ensemble of six, each
# member with its band fitted the same way and the pooled factors on top. Rule, written before their
# scores: the six replace ens-all if on the held-out period's train and val blocks (--split dev) with
# noise:0.08 and with noise:0.12 (12 samples, 2 a member for the six, 4 for the three beside it) the
# mean RMSE / CV over 1-5 s is lower by 0.003 or more at both and worse by more than 0.002 at no
# horizon (period-dev-ens6-*.json); the new members are then trained on all data (train_all.sh) and
# the six must also beat the shipped three on the mean over ens-val's three val views
for m in aug share1 range; do
  last_phase $m runs/period-$m-s1.pt --seed 1
done
for m in aug share1 range; do
  cp runs/period-$m-s1.pt runs/period-$m-s1-band.pt
  python -m crossfusor.diffusion.calibration --checkpoint runs/period-$m-s1-band.pt --data $U --data $A --seed 0 \
    --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000 --samplers ddim10+mu --samples 20 --centre prior-mean
done
PE6=$PE+runs/period-aug-s1-band.pt+runs/period-share1-s1-band.pt+runs/period-range-s1-band.pt
python -m crossfusor.diffusion.calibration --checkpoint $PE6 --data $U --data $A --seed 0 \
  --also-perturbed noise:0.12 --windows 2000 --samplers ddim10+mu --samples 12
for p in noise:0.08 noise:0.12; do
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split dev --samples 12 --perturb $p \
    --models cv,ens-band,ens6 --checkpoint ens-band=$PE --checkpoint ens6=$PE6 --by-speed 2,5,10 \
    --json $R/period-dev-ens6-${p/:/}.json
done
# It did not win: mean 0.6547 against 0.6550 with noise:0.08 and 0.6513 against 0.6534 with
# noise:0.12, and up to 0.005 worse at 3-5 s (better at 1-2 s by 0.005-0.009); the three stay
# The seed-1 members as an ensemble of three on their own, beside seed 0's (a measurement of how far
# a training seed moves the ensemble's figures; nothing is chosen on it): period-dev-seeds-*.json
ES1="--checkpoint ens-s0=$ENS3"
ES1="$ES1 --checkpoint ens-s1=runs/period-aug-s1.pt+runs/period-share1-s1.pt+runs/period-range-s1.pt"
for p in noise:0.08 noise:0.12; do
  $B $DEV3 --perturb $p --models cv,ens-s0:ddim10+mu,ens-s1:ddim10+mu $ES1 \
    --by-speed 2,5,10 --json $R/period-dev-seeds-${p/:/}.json
done
# ... and each member alone, seed 0 beside seed 1 (period-dev-seeds-single-*.json), the same measurement
# for one model
SS="--checkpoint aug-s0=runs/period-aug.pt --checkpoint share1-s0=runs/period-v-share1.pt"
SS="$SS --checkpoint range-s0=runs/period-v-range.pt --checkpoint aug-s1=runs/period-aug-s1.pt"
SS="$SS --checkpoint share1-s1=runs/period-share1-s1.pt --checkpoint range-s1=runs/period-range-s1.pt"
for p in noise:0.08 noise:0.12; do
  $B $DEV --perturb $p $SS --json $R/period-dev-seeds-single-${p/:/}.json --models \
    cv,aug-s0:ddim10+mu,aug-s1:ddim10+mu,share1-s0:ddim10+mu,share1-s1:ddim10+mu,range-s0:ddim10+mu,range-s1:ddim10+mu
done
# Members from other plain weights: every member above starts from the same plain epochs, so the
# plain phase again with seed 1 (period-p1-3.pt, period-p1-plain.pt), and the three last phases from
# those weights (their own commands, seed 0). Does an ensemble over plain weights, not only over last
# phases, read a new period better? Rule, written before their scores: the six (seed 0's three and
# the three from the seed-1 plain weights) replace ens-all in the recipe if, on the held-out period's
# train and val blocks with noise:0.08 and with noise:0.12 (mu, 6 samples, one a member of the six;
# period-dev-plainseed-*.json), their mean RMSE / CV over 1-5 s is lower than the three's by 0.003 or
# more at both levels and higher by more than 0.002 at no horizon; a winner is then trained on all data
# and must also win train_all.sh's rule. The seed-1 plain weights' three alone are scored beside them:
# how far the plain phase's seed moves the ensemble (a measurement, nothing chosen on it)
plain_phase period-p1 --seed 1
for m in aug share1 range; do
  FROM=runs/period-p1-plain.pt last_phase $m runs/period-p1-$m.pt
done
EP1=runs/period-p1-aug.pt+runs/period-p1-share1.pt+runs/period-p1-range.pt
for p in noise:0.08 noise:0.12; do
  $B ${DEV/--samples 2/--samples 6} --perturb $p --models cv,ens-s0:ddim10+mu,ens-p1:ddim10+mu,six:ddim10+mu \
    --checkpoint ens-s0=$ENS3 --checkpoint ens-p1=$EP1 --checkpoint six=$ENS3+$EP1 --by-speed 2,5,10 --bootstrap 1000 \
    --json $R/period-dev-plainseed-${p/:/}.json
done
# They did not win: 0.6614 against 0.6550 with noise:0.08, 0.6500 against 0.6534 with noise:0.12
# (the paired intervals of the difference straddle 0); the seed-1 plain weights' three alone were
# 0.7136 and 0.6885. The three stay
# ... and those three members each alone, as the members of seed 0 and seed 1 were
# (period-dev-seeds-single-*.json): does the trainings' own val rank single models as the new period
# does? (period-dev-plainseed-single-*.json; a measurement, nothing chosen on it)
for p in noise:0.08 noise:0.12; do
  $B $DEV --perturb $p --models cv,aug-p1:ddim10+mu,share1-p1:ddim10+mu,range-p1:ddim10+mu \
    --checkpoint aug-p1=runs/period-p1-aug.pt --checkpoint share1-p1=runs/period-p1-share1.pt \
    --checkpoint range-p1=runs/period-p1-range.pt --json $R/period-dev-plainseed-single-${p/:/}.json
done
# How far the plain phase's draw moves the recipe's first member on the new period: two more draws
# of the plain phase (its 3 epochs with seeds 2 and 3), the half-perturbed last phase from each, on the
# same blocks (period-dev-plainseed-more-*.json; a measurement, nothing chosen on it)
for k in 2 3; do
  plain_phase period-p$k --seed $k
  FROM=runs/period-p$k-plain.pt last_phase aug runs/period-p$k-aug.pt
done
for p in noise:0.08 noise:0.12; do
  $B $DEV --perturb $p --models cv,aug-p2:ddim10+mu,aug-p3:ddim10+mu --checkpoint aug-p2=runs/period-p2-aug.pt \
    --checkpoint aug-p3=runs/period-p3-aug.pt --json $R/period-dev-plainseed-more-${p/:/}.json
done
# Seed 0's plain weights were the best of the four there (first member alone, mean over 1-5 s:
# 0.6699, 0.7437, 0.7002, 0.7243 with noise:0.08 for seeds 0-3)
# The smaller encoder (--no-history-encoding: no GRU, location attention or FFT on the study
# history), which did better on little data (RESULTS section 5): does it generalise better to a period
# it never saw? The first member's recipe (3 + 2 plain epochs, then the half-perturbed last phase,
# its seeds 0 and 1), trained without the period with the smaller network. Rule, written before its
# scores: it generalises better if, on the period's train and val blocks with 0.08 and with 0.12 m
# of noise (mu, 2 samples; period-dev-small-*.json), the mean RMSE / CV over 1-5 s and its two seeds
# is lower than the mean of period-aug.pt's and period-aug-s1.pt's (period-dev-seeds-single-*.json)
# by 0.01 or more at both levels. Then an ensemble of smaller encoders is the next recipe to try on
# all data; nothing is shipped on this view
plain_phase period-small --no-history-encoding
FROM=runs/period-small-plain.pt last_phase aug runs/period-small-aug.pt
FROM=runs/period-small-plain.pt last_phase aug runs/period-small-aug-s1.pt --seed 1
for p in noise:0.08 noise:0.12; do
  $B $DEV --perturb $p --models cv,small-s0:ddim10+mu,small-s1:ddim10+mu --checkpoint small-s0=runs/period-small-aug.pt \
    --checkpoint small-s1=runs/period-small-aug-s1.pt --json $R/period-dev-small-${p/:/}.json
done
# It does not: 0.6925 against 0.6657 with noise:0.08 and 0.6888 against 0.6669 with noise:0.12 (worse
# at 3-5 s by 0.02-0.05 at both), so the recipe keeps the full network
# ... and how far that comparison can be trusted: the four models on the same blocks with 0.08 m,
# paired intervals over the period's platoons (--bootstrap; a measurement, nothing chosen on it)
$B $DEV --perturb noise:0.08 --models cv,aug-s0:ddim10+mu,aug-s1:ddim10+mu,small-s0:ddim10+mu,small-s1:ddim10+mu \
  --checkpoint aug-s0=runs/period-aug.pt --checkpoint aug-s1=runs/period-aug-s1.pt \
  --checkpoint small-s0=runs/period-small-aug.pt --checkpoint small-s1=runs/period-small-aug-s1.pt \
  --bootstrap 1000 --json $R/period-dev-small-boot-noise0.08.json
# The paper's other two ablations on the same period, one seed each (the last phase's seed 0):
# without the history-derived noise scale (--no-noise-scaling) and without cross-attention
# (--no-cross-attention), the same recipe otherwise. Rule, written before their scores: an ablation
# generalises better if its mean RMSE / CV over 1-5 s on the period's train and val blocks is lower
# than the mean of period-aug.pt's and period-aug-s1.pt's by 0.01 or more with 0.08 and with 0.12 m
# of noise (period-dev-ablations-*.json); a measurement for the ablation table, nothing shipped on it
for a in noise-scaling cross-attention; do
  plain_phase period-no-$a --no-$a
  FROM=runs/period-no-$a-plain.pt last_phase aug runs/period-no-$a.pt
done
for p in noise:0.08 noise:0.12; do
  $B $DEV --perturb $p --models cv,no-noise-scaling:ddim10+mu,no-cross-attention:ddim10+mu \
    --checkpoint no-noise-scaling=runs/period-no-noise-scaling.pt \
    --checkpoint no-cross-attention=runs/period-no-cross-attention.pt --json $R/period-dev-ablations-${p/:/}.json
done
# Neither does: 0.6797 and 0.6670 without noise scaling, 0.7676 and 0.7336 without cross-attention,
# against 0.6657 and 0.6669; the recipe keeps the full network
# A common speed offset of the whole platoon in the last phase (--augment-speed-offset 15: every
# vehicle of half the windows, history and future, given the same extra speed from [-15, 15] m/s,
# raised to keep observed speeds >= 0; crossfusor.data.augment), so that a model does not
# extrapolate in speed alone. First the US-101 model of cross-aug-us101-to-i80.json (fast traffic
# only), its last phase with the offset beside the one without, then the shipped recipe's first
# member trained without the held-out period. Rule, written before their scores: the offset earns
# its flag if, across (US-101 model on the I-80 pairs, cross-speed-us101-to-i80.json), it is lower
# than the model without it at 3 or more horizons and on US-101 val as recorded
# (cross-speed-us101-val.json) it gives up no more than 0.01 of CV at any horizon; it then joins the
# ensemble's recipe if on the held-out period's train and val blocks (period-dev-speed-*.json) with
# noise:0.08 and with noise:0.12 its mean RMSE / CV over 1-5 s is lower than period-aug's by 0.003 or
# more at both and worse by more than 0.002 at no horizon. Otherwise the flag is removed.
SPEED="--augment-speed-offset 15"
python train_predictor.py --data $U --pair-data $U --seed 0 --no-progress --epochs 2 --lr 3e-4 --lr-schedule cosine \
  $AUG $SPEED --val-perturb smooth:0.1 --resume runs/only-US101-3.pt --out runs/only-US101-speed.pt
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 --models cv,idm,aug,speed \
  --checkpoint aug=runs/only-US101-aug.pt --checkpoint speed=runs/only-US101-speed.pt --by-speed 2,5,10 \
  --json $R/cross-speed-us101-to-i80.json
$B --data $U --split val --samples 10 --models cv,aug,speed --checkpoint aug=runs/only-US101-aug.pt \
  --checkpoint speed=runs/only-US101-speed.pt --json $R/cross-speed-us101-val.json
last_phase aug runs/period-speed.pt $SPEED
for p in noise:0.08 noise:0.12; do
  $B $DEV --perturb $p --models cv,aug:ddim10+mu,speed:ddim10+mu --checkpoint aug=runs/period-aug.pt \
    --checkpoint speed=runs/period-speed.pt --by-speed 2,5,10 --json $R/period-dev-speed-${p/:/}.json
done
# It earned its flag (across 1.249 / 0.994 / 0.936 / 0.946 / 0.977 against 10.69 / 6.24 / 4.39 / 3.92 /
# 3.41; on US-101 val 0.006-0.009 better at 1-4 s and 0.001 worse at 5 s) and did not join the
# ensemble's recipe: on the held-out blocks mean 0.6694 against 0.6699 with noise:0.08 (0.010 and
# 0.008 worse at 1 and 2 s), though 0.6615 against 0.6710 with noise:0.12. The lean toward IDM on the
# US-101 model with the offset across (a probe of an existing option, nothing chosen on it)
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 --models cv,idm,speed \
  --checkpoint speed=runs/only-US101-speed.pt --online-blend idm --by-speed 2,5,10 --bootstrap 1000 \
  --json $R/lean-cross-speed-us101-to-i80.json
# ... drawn by 60 s blocks of each I-80 period instead of by its 27 platoons (the same point figures)
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 --models cv,idm,speed \
  --checkpoint speed=runs/only-US101-speed.pt --online-blend idm --by-speed 2,5,10 --bootstrap 1000 \
  --bootstrap-by time:60 --json $R/lean-cross-speed-us101-to-i80-time60.json
# The other direction: the I-80 model of the cross-source check (only-I80-std-3.pt's command, seed 0)
# with the offset, beside the same command without it, retrained under the same code. Rule, written
# before their scores: the offset replaces it in the check if across (I-80 pairs model on raw US-101,
# cross-speed-i80-to-us101.json) it is lower at 3 or more horizons and on I-80 val as recorded and
# with noise:0.12 (cross-speed-i80-val-*.json) it gives up no more than 0.01 of CV at any horizon
for v in std speed; do
  X=""; [ $v = speed ] && X="$SPEED"
  python train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 3 $AUG $X \
    --val-perturb noise:0.12 --out runs/only-I80-$v-s0.pt
done
# i80_score NAME MODEL=CKPT...: those models, across (on raw US-101, cross-NAME-i80-to-us101.json) and on
# I-80 val as recorded and with noise:0.12 (cross-NAME-i80-val-*.json)
i80_score() {
  local name=$1 names=() ckpts=() models m
  shift
  for m in "$@"; do names+=(${m%%=*}); ckpts+=(--checkpoint $m); done
  models=$(IFS=,; echo "${names[*]}")
  $B --data $U --fit-data $I --pair-data $I --split all --stride 5 --samples 10 --models cv,idm,$models \
    "${ckpts[@]}" --by-speed 2,5,10 --json $R/cross-$name-i80-to-us101.json
  for p in none noise:0.12; do
    $B --data $I --split val --samples 10 --perturb $p --models cv,$models "${ckpts[@]}" \
      --json $R/cross-$name-i80-val-${p/:/}.json
  done
}
# i80_vs_std NAME [MORE...]: runs/only-I80-NAME-s0.pt (and the MORE models, only-I80-MORE-s0.pt) beside
# only-I80-std-s0.pt, scored so
i80_vs_std() {
  local n args=()
  for n in std "${@:2}" $1; do args+=($n=runs/only-I80-$n-s0.pt); done
  i80_score $1 "${args[@]}"
}
i80_vs_std speed
# The same with a stop speed (--augment-speed-stop 2, as for the ensemble's last phases below): slow
# I-80 windows with a stop keep their speeds and no window is lowered into one. Rule, written before
# its scores, the one above: it replaces only-I80-std-s0.pt's recipe in the check (its three seeds then
# retrained with it) if across (cross-stop-i80-to-us101.json) it is lower at 3 or more horizons and on
# I-80 val as recorded and with noise:0.12 (cross-stop-i80-val-*.json) it gives up no more than 0.01 of
# CV at any horizon; otherwise the flag goes
at_commit 1777ae5 train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 3 $AUG $SPEED \
  --augment-speed-stop 2 --val-perturb noise:0.12 --out runs/only-I80-stop-s0.pt
i80_vs_std stop
# It did not pass: across 0.891 / 0.780 / 0.724 / 0.709 / 0.713 against 0.930 / 0.816 / 0.774 / 0.780
# / 0.809, but on I-80 val as recorded 0.755 / 0.672 / 0.612 / 0.560 / 0.526 against 0.481 / 0.460 /
# 0.479 / 0.480 / 0.489 (0.27 worse at 1 s), and 0.05-0.08 worse with noise:0.12
# The same with the offset drawn upward only (--augment-speed-upward: from [0, 15] m/s, so the slow
# I-80 windows are only ever made faster, toward US-101's speeds, and none is lowered onto a stop).
# Rule, written before its scores, the one above: it replaces only-I80-std-s0.pt's recipe in the check
# if across (cross-upward-i80-to-us101.json) it is lower at 3 or more horizons and on I-80 val as
# recorded and with noise:0.12 (cross-upward-i80-val-*.json) it gives up no more than 0.01 of CV at any
# horizon; otherwise the flag goes
at_commit 488e2ed train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 3 $AUG $SPEED \
  --augment-speed-upward --val-perturb noise:0.12 --out runs/only-I80-upward-s0.pt
i80_vs_std upward
# It did not pass: across 0.907 / 0.785 / 0.719 / 0.697 / 0.697, but on I-80 val as recorded 0.676 /
# 0.600 / 0.558 / 0.511 / 0.495 (0.195 worse at 1 s) and 0.016-0.058 worse with noise:0.12; the flag
# was removed, its command runs at 488e2ed
# Longer training, the one route for the offset not yet tried: the same command for 6 epochs instead
# of 3, with the offset and without it (only-I80-speed6-s0.pt, only-I80-std6-s0.pt; with one seed and a
# constant learning rate their first 3 epochs are those of the 3-epoch runs). The question is whether a
# model trained longer holds I-80's own speeds with the offset's US-101 ones. Rule, written before
# their scores: the offset's 6 epochs replace the check's I-80 recipe (its three seeds then retrained
# so) if across (cross-speed6-i80-to-us101.json) they are lower than std6 at 3 or more horizons and on
# I-80 val as recorded and with noise:0.12 (cross-speed6-i80-val-*.json) they give up no more than 0.01
# of CV at any horizon against std6 and against only-I80-std-s0.pt. Longer training alone (std6 against
# std) is recorded in the same files; it changes the check's recipe only if std6 is lower than std at 4
# or more horizons of I-80 val as recorded and of noise:0.12 alike, and then only with its three seeds
# retrained so
for v in std speed; do
  X=""; [ $v = speed ] && X="$SPEED"
  python train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 6 $AUG $X \
    --val-perturb noise:0.12 --out runs/only-I80-${v}6-s0.pt
done
i80_vs_std speed6 std6
# It did not pass: std6 is only-I80-std-s0.pt weight for weight (its val picks epoch 3 again), and
# speed6 is ahead across (0.876 / 0.800 / 0.760 / 0.747 / 0.753 against 0.930 .. 0.809) but on I-80
# val as recorded 0.502 / 0.515 / 0.530 / 0.519 / 0.514 against 0.481 / 0.460 / 0.479 / 0.480 / 0.489
# (0.055 worse at 2 s) and 0.010-0.033 worse at 2-5 s with noise:0.12; the check keeps its recipe
# A wider network, the other route not yet tried: the check's 3-epoch command with the network's
# widths doubled (--width 2: study GRU 100, embedding 100, feed-forward 200, U-Net 16..256 channels; the
# U-Net's conditioning layer keeps its 64; 2.68 M parameters against 0.73 M; about 152 training windows/s
# against 290-298 here), with the offset and without it (only-I80-widespeed-s0.pt, only-I80-wide-s0.pt).
# Rule, written before their scores: the wide model with the offset replaces the check's I-80 recipe
# (its three seeds then retrained so) if across (cross-widespeed-i80-to-us101.json) it is lower than
# only-I80-std-s0.pt at 3 or more horizons and on I-80 val as recorded and with noise:0.12
# (cross-widespeed-i80-val-*.json) it gives up no more than 0.01 of CV at any horizon against it; the
# wide model without the offset does so if it is lower than only-I80-std-s0.pt at 4 or more horizons
# of I-80 val as recorded and of noise:0.12 alike. If neither passes, --width is removed
for v in wide widespeed; do
  X=""; [ $v = widespeed ] && X="$SPEED"
  at_commit 9d6b00e train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 3 --width 2 \
    $AUG $X --val-perturb noise:0.12 --out runs/only-I80-$v-s0.pt
done
i80_vs_std widespeed wide
# Neither passed: the wide model without the offset is lower at 1-4 s on I-80 val as recorded (0.341 /
# 0.348 / 0.416 / 0.464 / 0.519 against 0.481 / 0.460 / 0.479 / 0.480 / 0.489) but only at 1 s with
# noise:0.12 (0.633 / 0.606 / 0.578 / 0.565 / 0.569 against 0.637 / 0.596 / 0.557 / 0.532 / 0.532);
# with the offset it is ahead across (0.896 / 0.772 / 0.704 / 0.680 / 0.678) but 0.032 worse at 2 s as
# recorded and 0.04-0.07 worse with noise:0.12. --width was
# removed (and restored below); these commands run at 9d6b00e (the models were trained at 35d8e51, whose width-2 network and
# training are those of 9d6b00e: that commit changed only the rounding at other widths and the checks)
# Wider and longer together, the route neither alone settled: the wide model with the offset trained 6
# epochs instead of 3 (only-I80-widespeed6-s0.pt, at 9d6b00e as above). Rule, written before its scores,
# the width's: it replaces the check's I-80 recipe (its three seeds then retrained so) if across
# (cross-widespeed6-i80-to-us101.json) it is lower than only-I80-std-s0.pt at 3 or more horizons and on
# I-80 val as recorded and with noise:0.12 (cross-widespeed6-i80-val-*.json) it gives up no more than
# 0.01 of CV at any horizon against it. Each model's sampling is seeded afresh, whatever else is scored,
# so only-I80-std-s0.pt's figures are those of the files above (the same windows, seed and command) and
# it is not scored again
at_commit 9d6b00e train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 6 --width 2 \
  $AUG $SPEED --val-perturb noise:0.12 --out runs/only-I80-widespeed6-s0.pt
# Is the wide model's lead across with the offset (0.896 / 0.772 / 0.704 / 0.680 / 0.678 against the
# narrow offset's 0.906 / 0.784 / 0.721 / 0.702 / 0.705) the width's or seed 0's? The same two 3-epoch
# commands with --seed 1 (only-I80-widespeed-s1.pt, only-I80-speed-s1.pt). Nothing is chosen on these;
# written before their scores: the lead counts as repeated if across (cross-offsetseed1-i80-to-us101.json)
# the wide one is lower than the narrow one at 4 or more horizons, and RESULTS says which
at_commit 9d6b00e train_predictor.py --data $I --pair-data $I --seed 1 --no-progress --epochs 3 --width 2 \
  $AUG $SPEED --val-perturb noise:0.12 --out runs/only-I80-widespeed-s1.pt
python train_predictor.py --data $I --pair-data $I --seed 1 --no-progress --epochs 3 $AUG $SPEED \
  --val-perturb noise:0.12 --out runs/only-I80-speed-s1.pt
i80_score widespeed6 widespeed6=runs/only-I80-widespeed6-s0.pt
# It did not pass: across 0.876 / 0.787 / 0.737 / 0.726 / 0.730 against 0.930 / 0.816 / 0.774 / 0.780 /
# 0.809, on I-80 val as recorded 0.314 / 0.331 / 0.361 / 0.378 / 0.393 against 0.481 / 0.460 / 0.479 /
# 0.480 / 0.489, but with noise:0.12 0.589 / 0.592 / 0.576 / 0.555 / 0.548 against 0.637 / 0.596 / 0.557
# / 0.532 / 0.532 (0.016-0.023 worse at 3-5 s); the check kept its recipe on this one seed, and gave way
# on three seeds' means (below)
i80_score offsetseed1 widespeed=runs/only-I80-widespeed-s1.pt speed=runs/only-I80-speed-s1.pt
# The lead did not repeat: across the wide one is 0.903 / 0.799 / 0.743 / 0.725 / 0.735 and the narrow
# one 0.896 / 0.790 / 0.724 / 0.703 / 0.710, lower at every horizon
# How far does the check's own recipe move on I-80 val between seeds? Its seeds 1 and 2 (i80-repro-s1.pt,
# i80-repro-s2.pt, below; their bands stretch the samples about their mean, so no point forecast moves)
# beside seed 0's figures above, to set the wide-and-long model's 0.016-0.023 against. Nothing is chosen
# on them; written before their scores: RESULTS gives the three seeds' range at each horizon
i80_score checkseeds s1=runs/i80-repro-s1.pt s2=runs/i80-repro-s2.pt
# With seed 0 they span 0.054-0.064 of CV at every horizon on I-80 val with noise:0.12 (seed 0 the best at
# 3-5 s); the wide model trained 6 epochs is below the three seeds' mean on every view at every horizon
# Is the wide-and-long model's standing its recipe's or seed 0's (its first 3 epochs are those of the
# 3-epoch wide model, whose lead across was seed 0's)? Its command with --seed 1 and --seed 2
# (only-I80-widespeed6-s1.pt, -s2.pt, at 9d6b00e as above), three seeds against the check's three.
# Rule, written before their scores, the width's taken over three seeds: the recipe replaces the
# check's I-80 recipe if the mean RMSE / CV of its three seeds across (cross-widespeed6-i80-to-us101.json
# and cross-widespeed6seeds-i80-to-us101.json) is lower than the mean of the check's three seeds
# (only-I80-std-s0.pt in cross-speed-i80-to-us101.json, s1 and s2 in cross-checkseeds-i80-to-us101.json)
# at 3 or more horizons, and on I-80 val as recorded and with noise:0.12 (the same files' -val-none and
# -val-noise0.12) its mean gives up no more than 0.01 of CV at any horizon against theirs. What ships if
# it passes: --width comes back to train_predictor.py, and the check's I-80 command and its three-seed
# ensemble (below) are retrained with --width 2 --epochs 6 and the offset and scored again; if it does
# not, nothing changes and RESULTS gives both means
for seed in 1 2; do
  at_commit 9d6b00e train_predictor.py --data $I --pair-data $I --seed $seed --no-progress --epochs 6 --width 2 \
    $AUG $SPEED --val-perturb noise:0.12 --out runs/only-I80-widespeed6-s$seed.pt
done
i80_score widespeed6seeds s1=runs/only-I80-widespeed6-s1.pt s2=runs/only-I80-widespeed6-s2.pt
python benchmarks/horizon_rule.py --candidate $R/cross-widespeed6-i80-VIEW.json:widespeed6 \
  --candidate $R/cross-widespeed6seeds-i80-VIEW.json:s1 --candidate $R/cross-widespeed6seeds-i80-VIEW.json:s2 \
  --incumbent $R/cross-speed-i80-VIEW.json:std --incumbent $R/cross-checkseeds-i80-VIEW.json:s1 \
  --incumbent $R/cross-checkseeds-i80-VIEW.json:s2 --lower 3 to-us101:us101 \
  --within 0.01 val-none:i80-pairs --within 0.01 val-noise0.12:i80-pairs
# It passed (seeds 1 and 2: 49 and 51 min on one thread each, run side by side; best epochs 5 and 6): the
# three seeds' mean across is 0.919 / 0.846 / 0.790 / 0.767 / 0.765 against 0.921 / 0.855 / 0.831 /
# 0.847 / 0.879 (lower at 5 of 5), and on I-80 val 0.047-0.082 of CV lower as recorded and 0.011-0.056
# with noise:0.12. Seed 2 is behind the fitted IDM across at 2-5 s (0.987 / 0.942 / 0.891 / 0.856 /
# 0.844). --width is back in train_predictor.py (this tree's 1-epoch wide training, 64 windows, the
# flags above, gives 9d6b00e's weights, every tensor equal). The check's I-80 model is now this recipe's
# (seed 0 above, the three seeds its ensemble's members); the ensemble follows.
# Does the lean toward IDM hold up a seed that is behind IDM across (seed 2 above)? The same two seeds
# across, leaned online, with intervals over the platoons; a measurement, nothing chosen on it (written
# before its scores; scored before the seeds' bands below; the own forecasts are those of
# cross-widespeed6seeds-i80-to-us101.json, the same seeds)
$B --data $U --fit-data $I --pair-data $I --split all --stride 5 --samples 10 --models cv,idm,s1,s2 \
  --checkpoint s1=runs/only-I80-widespeed6-s1.pt --checkpoint s2=runs/only-I80-widespeed6-s2.pt \
  --online-blend idm --by-speed 2,5,10 --bootstrap 1000 --json $R/lean-cross-widespeed6seeds-i80-to-us101.json
# It does: leaned, seed 2 is 0.921 / 0.845 / 0.790 / 0.764 / 0.755 (IDM 1.012 .. 0.763), ahead of IDM for
# certain over the platoons at 1-4 s (at 5 s the paired interval reaches 0.999); seed 1 0.859 .. 0.707
# The check's I-80 ensemble by that recipe, as its rule asks: the three seeds above (seed 0 is
# only-I80-widespeed6-s0.pt), each with its band, and the pool with factors of its own, as for the
# check's ensemble ($IR below). Rule, written before any of its scores: it takes $IR's place in the
# cross-source check whatever its scores (its recipe was chosen on val by the rule above), and is scored
# across with the lean toward IDM and its intervals (lean-cross-widespeed6-i80-to-us101.json), as
# lean-cross-i80-to-us101.json was; the README's I-80-only line then quotes it
# band_pool PREFIX: the I-80 seeds runs/PREFIX0.pt, 1 and 2, each with its band, then their pool with
# factors of its own (I-80 val as recorded and with noise:0.12); the '+'-joined members in $POOL
band_pool() {
  local seed
  for seed in 0 1 2; do
    python -m crossfusor.diffusion.calibration --checkpoint runs/$1$seed.pt --data $I --samplers ddim10 \
      --samples 10 --seed 0 --also-perturbed noise:0.12 --floor --rough-edges 0.7 --windows 2000
  done
  POOL=runs/${1}0.pt+runs/${1}1.pt+runs/${1}2.pt
  python -m crossfusor.diffusion.calibration --checkpoint $POOL --data $I --samplers ddim10 --samples 21 --seed 0 \
    --also-perturbed noise:0.12 --windows 2000
}
# lean_across NAME ENSEMBLE: the I-80 ENSEMBLE on every raw US-101 window beside IDM and the GRU fitted
# on I-80, leaned online toward IDM, with intervals over the platoons, into lean-cross-NAME-to-us101.json
lean_across() {
  $B --data $U --fit-data $I --pair-data $I --split all --stride 5 --samples 21 --models cv,idm,gru,ens \
    --checkpoint ens=$2 --online-blend idm --by-speed 2,5,10 --bootstrap 1000 --json $R/lean-cross-$1-to-us101.json
}
# Seed 0's file is the command above retrained (the file scored above is gone). Does it give the same
# weights? A measurement, nothing chosen on it (written before its scores): the retrained seed 0, before
# its band below, scored as above (cross-widespeed6again-i80-*.json); if its epochs' val scores differ
# from those recorded (RESULTS), it is another model of the same recipe and the ensemble's member
i80_score widespeed6again s0=runs/only-I80-widespeed6-s0.pt
# They differ (best epoch 5 again, val score 2.211 m against 2.238 m; seed 1's first epoch retrained on
# the same machine as seeds 1 and 2 gives its recorded 2.5655 m): across 0.910 / 0.811 / 0.742 / 0.731 /
# 0.738, on I-80 val 0.323 .. 0.386 as recorded and 0.584 .. 0.540 with noise:0.12 (the files name
# runs/only-I80-widespeed6-s0-trained.pt, a copy of this file taken before its band). The recipe's rule,
# with this seed 0 in its mean, still passes (lower across at 2-5 s, by 0.002-0.111; lower on val at
# every horizon, by 0.058-0.079 as recorded and 0.014-0.057 with noise)
python benchmarks/horizon_rule.py --candidate $R/cross-widespeed6again-i80-VIEW.json:s0 \
  --candidate $R/cross-widespeed6seeds-i80-VIEW.json:s1 --candidate $R/cross-widespeed6seeds-i80-VIEW.json:s2 \
  --incumbent $R/cross-speed-i80-VIEW.json:std --incumbent $R/cross-checkseeds-i80-VIEW.json:s1 \
  --incumbent $R/cross-checkseeds-i80-VIEW.json:s2 --lower 3 to-us101:us101 \
  --within 0.01 val-none:i80-pairs --within 0.01 val-noise0.12:i80-pairs
band_pool only-I80-widespeed6-s
IW=$POOL
lean_across widespeed6-i80 $IW
# The same ensemble on its own val, as recorded and with noise:0.12, as the check's was (12 samples;
# cross-widespeed6ens-i80-val-*.json): a measurement, nothing chosen on it (written before its scores)
for p in none noise:0.12; do
  $B --data $I --split val --samples 12 --perturb $p --models cv,ens --checkpoint ens=$IW \
    --json $R/cross-widespeed6ens-i80-val-${p/:/}.json
done
# Across, its own forecast is 0.873 / 0.796 / 0.742 / 0.727 / 0.730 (IDM 1.012 .. 0.763), ahead of IDM for
# certain over the platoons at every horizon (paired 0.798-0.922 at 1 s to 0.925-0.994 at 5 s); leaned
# 0.857 / 0.773 / 0.725 / 0.713 / 0.716. On I-80 val 0.341 .. 0.419 as recorded, 0.543 .. 0.517 with noise
# Does the recipe carry to the other direction? The check's US-101 model with the offset is behind
# IDM across at 4-5 s on its own forecast (cross-speed-us101-to-i80.json). The wide-and-long recipe on
# US-101 alone, seed 0: perturbations and the offset from the first epoch, 6 epochs, --width 2, the
# epoch chosen on US-101 val as recorded and smoothed (as that model's last phase was). A probe on one
# seed, nothing changes on it; written before its scores: seeds 1 and 2 are worth training if it
# passes the I-80 recipe's rule against that model, lower across at 3 or more horizons and on US-101
# val as recorded (cross-speed-us101-val.json, 10 samples) no more than 0.01 of CV worse at any horizon
python train_predictor.py --data $U --pair-data $U --seed 0 --no-progress --epochs 6 --width 2 $AUG $SPEED \
  --val-perturb smooth:0.1 --out runs/only-US101-widespeed6-s0.pt
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 --models cv,idm,wide \
  --checkpoint wide=runs/only-US101-widespeed6-s0.pt --by-speed 2,5,10 --json $R/cross-widespeed6-us101-to-i80.json
$B --data $U --split val --samples 10 --models cv,wide --checkpoint wide=runs/only-US101-widespeed6-s0.pt \
  --json $R/cross-widespeed6-us101-val.json
python benchmarks/horizon_rule.py --candidate $R/cross-widespeed6-us101-VIEW.json:wide \
  --incumbent $R/cross-speed-us101-VIEW.json:speed --lower 3 to-i80:i80-pairs --within 0.01 val:us101
# It fails: across 1.031 / 0.767 / 0.708 / 0.709 / 0.741, lower by 0.22-0.24 at every horizon and ahead
# of IDM at every one;
# on US-101 val 0.869 / 0.780 / 0.745 / 0.736 / 0.745, 0.009 / 0.022 / 0.031 worse at 3-5 s. Seeds 1 and
# 2 not trained
# Does the wide-and-long recipe carry to the shipped data and a period never seen? The stand-in for a new
# recording is the I-80 period held out above; the recipe (--width 2, 6 epochs, perturbations and the
# offset from the first epoch, the epoch chosen on val with noise:0.12) trained on the shipped recipe's
# data without that period ($PD), seed 0, then scored on the period's train and val blocks ($DEV, its
# test block untouched) with the five noise levels above, the point forecast mu. A probe on one seed,
# nothing changes on it; written before its scores: seeds 1 and 2 are worth training (to set three
# seeds against the shipped ensemble there) if, against one model of the shipped recipe trained
# without the period (aug, seed 0, in period-dev-noise*.json), it is lower at 3 or more horizons with
# noise:0.08 and noise:0.12 (a typical raw window, raw-level noise) and no more than 0.01 of CV above
# at any horizon at every level. aug was scored by the code of its day: CV's RMSE in each pair of files
# must agree, or the windows or the noise draws differ and the script stops before the rule
# cv_agrees OLD NEW VIEW...: CV's RMSE in $R/NEW-VIEW.json equals $R/OLD-VIEW.json's for each VIEW (the
# same windows and noise draws), or the script stops
cv_agrees() {
  local old=$1 new=$2
  shift 2
  python -c "import json, sys; r = lambda f: json.load(open(f))['models']['cv']['rmse']; \
a = [(v, r(f'$R/$old-{v}.json'), r(f'$R/$new-{v}.json')) for v in sys.argv[1:]]; \
ok = all(x == y for _, x, y in a); print('CV agrees' if ok else 'CV differs: ' + ', '.join(v for v, x, y in a if x != y)); \
sys.exit(0 if ok else 1)" "$@"
}
# period_probe TAG MODEL CKPT: CKPT as MODEL on those blocks at the five levels (period-dev-TAG-*.json),
# CV's RMSE checked against the incumbent's files, then the rule. The incumbent is aug in
# period-dev-noise*.json (2 samples; INC unset or INC=aug), or with INC=ens3 ens-all in
# period-dev-ens3-noise*.json, CKPT then scored with 3 samples, as that ensemble was
period_probe() {
  local tag=$1 model=$2 ckpt=$3 p v rule=() files inc dev
  case ${INC:-aug} in
    aug) files=period-dev inc=aug dev=$DEV ;;
    ens3) files=period-dev-ens3 inc=ens-all dev=$DEV3 ;;
    *) echo "period_probe: INC=$INC names no incumbent (aug or ens3)" >&2; return 2 ;;
  esac
  for p in noise:0.04 noise:0.06 noise:0.08 noise:0.12 noise:0.18; do
    $B $dev --perturb $p --models cv,$model:ddim10+mu --checkpoint $model=$ckpt --json $R/period-dev-$tag-${p/:/}.json
  done
  cv_agrees $files period-dev-$tag noise0.04 noise0.06 noise0.08 noise0.12 noise0.18
  for v in noise0.04 noise0.06 noise0.08 noise0.12 noise0.18; do rule+=(--within 0.01 $v:i80-0515pm); done
  python benchmarks/horizon_rule.py --candidate $R/period-dev-$tag-VIEW.json:$model:ddim10+mu \
    --incumbent $R/$files-VIEW.json:$inc:ddim10+mu --lower 3 noise0.08:i80-0515pm --lower 3 noise0.12:i80-0515pm \
    "${rule[@]}"
}
python train_predictor.py $PD --epochs 6 --width 2 $AUG $SPEED --val-perturb noise:0.12 --no-calibration \
  --out runs/period-widespeed6.pt
period_probe widespeed6 wide runs/period-widespeed6.pt
# It fails: much lower at 1 s (by 0.053-0.128 of CV at every level) and at 2 s with 0.08-0.18 m, but
# 0.02-0.04 above at 3-5 s with 0.04-0.08 m; lower at every horizon only with 0.18 m (CV agrees in every
# pair of files). Where does its lead at 1-2 s lie? The same model by the study vehicle's speed with
# noise:0.08 and noise:0.12, beside period-aug's and the shipped ensemble's figures by speed
# (period-dev-speed-*.json, period-dev-ens-speed-*.json): a measurement, nothing chosen on it, written
# before its scores (period-dev-widespeed6-speed-*.json)
for p in noise:0.08 noise:0.12; do
  $B $DEV --perturb $p --models cv,wide:ddim10+mu --checkpoint wide=runs/period-widespeed6.pt --by-speed 2,5,10 \
    --json $R/period-dev-widespeed6-speed-${p/:/}.json
done
# The lead at 1 s is there at every speed, largest in the slow windows; at 2 s it is ahead of the shipped
# three only there: under 2 m/s with 0.08 m, 0.616 / 0.586 at 1-2 s against 0.724 / 0.626; at 5-10 m/s
# 0.792 / 0.717 / 0.657 / 0.619 / 0.608 against 0.841 / 0.705 / 0.616 / 0.573 / 0.571, 0.037-0.046 worse
# at 3-5 s (the shipped three as retrained by their commands, within 0.006 of period-dev-ens3-*.json)
# Had it passed, seeds 1 and 2 of the same command (period-widespeed6-s1.pt, -s2.pt) and the three as
# an ensemble, mu averaged (3 samples), were to be set against the shipped ensemble trained without the
# period (ens-all in period-dev-ens3-*.json) by a rule written after seed 0's first level was scored and
# before any of its figures were read: lower at 3 or more horizons with noise:0.08 and noise:0.12 and no
# more than 0.01 of CV above at any horizon at every level, and the recipe would then be trained on all
# data against the shipped ensemble by train_all.sh's rule. It did not pass, so nothing of it was run
# (seed 1, trained beside seed 0 ahead of the verdict, was never scored; seed 2's training was stopped)
# Is its standing the one phase's, the width's or the offset's? Two more probes, seed 0, trained without
# the period, each scored on the same blocks at the five levels (mu, 2 samples): the shipped recipe's
# phases (3 + 2 plain epochs, then the first member's last phase) with --width 2 (period-wide-aug.pt;
# period-dev-widephases-*.json), and the wide-and-long recipe without the offset (period-wide6.pt;
# period-dev-wide6-*.json). Rule for each, written before their scores, the probe's above: seeds 1 and
# 2 are worth training if against the first member alone (aug in period-dev-noise*.json) it is lower at
# 3 or more horizons with noise:0.08 and noise:0.12 and no more than 0.01 of CV above at any horizon at
# every level
plain_phase period-wide --width 2
FROM=runs/period-wide-plain.pt last_phase aug runs/period-wide-aug.pt
python train_predictor.py $PD --epochs 6 --width 2 $AUG --val-perturb noise:0.12 --no-calibration \
  --out runs/period-wide6.pt
period_probe widephases widephases runs/period-wide-aug.pt
period_probe wide6 wide6 runs/period-wide6.pt
# The shipped recipe's phases with --width 2 pass (best epochs: 1 of the 3 plain ones, the annealed two
# kept their starting weights, 1 of the last phase): lower at every horizon with 0.08 and 0.12 m (0.804 /
# 0.679 / 0.608 / 0.585 / 0.600 and 0.766 / 0.665 / 0.604 / 0.584 / 0.599), at most 0.006 above at any
# horizon at any level. Seeds 1 and 2 are worth training. The wide-and-long recipe without the offset
# fails, as with it: 0.017-0.043 above at 2-5 s with 0.08 m
# The shipped recipe whole with --width 2 on its plain phase: its three last phases (aug, share1,
# range) from seed 0's wide plain weights (period-wide-aug.pt above, period-wide-share1.pt,
# period-wide-range.pt) as an ensemble (mu averaged, 3 samples) against the shipped three trained
# without the period (ens-all in period-dev-ens3-*.json) on the same blocks at the five levels
# (period-dev-ens-wide-*.json). Rule, written before their scores: the wide three replace the shipped
# three in the recipe (then trained on all data by train_all.sh with --width 2 on the plain phase, and
# shipped only if they also win train_all.sh's rule on val) if they are lower at 3 or more horizons with
# noise:0.08 and noise:0.12 and no more than 0.01 of CV above at any horizon at every level. Beside it,
# seed 1 of the probe above (every phase with --seed 1: period-wide-s1-aug.pt) by the probe's rule
# (period-dev-widephases-s1-*.json): whether one wide model's pass holds on another draw of its plain
# phase, a measurement; nothing is chosen on it
for m in share1 range; do
  FROM=runs/period-wide-plain.pt last_phase $m runs/period-wide-$m.pt
done
EW=runs/period-wide-aug.pt+runs/period-wide-share1.pt+runs/period-wide-range.pt
INC=ens3 period_probe ens-wide ens-wide $EW
# The wide three pass (CV agrees at every level): 0.798 / 0.674 / 0.602 / 0.575 / 0.583 with 0.08 m and
# 0.761 / 0.663 / 0.603 / 0.580 / 0.588 with 0.12 m, against 0.799 / 0.691 / 0.617 / 0.585 / 0.593 and
# 0.759 / 0.686 / 0.627 / 0.599 / 0.607; lower at 4 or 5 horizons at every level, level at 1 s, at most
# 0.001 above anywhere. Their members on all data, as six from two plain draws (below): train_all.sh
# ("--width 2")
# Where does their lead lie? The same three by the study vehicle's speed with noise:0.08 and noise:0.12,
# beside the shipped three's figures by speed (period-dev-ens-speed-*.json): a measurement, nothing
# chosen on it, written before its scores (period-dev-ens-wide-speed-*.json)
for p in noise:0.08 noise:0.12; do
  $B $DEV3 --perturb $p --models cv,ens-wide:ddim10+mu --checkpoint ens-wide=$EW --by-speed 2,5,10 \
    --json $R/period-dev-ens-wide-speed-${p/:/}.json
done
# The lead is in the slow windows: under 2 m/s with 0.08 m 0.706 / 0.567 / 0.533 / 0.546 / 0.571 against
# 0.724 / 0.626 / 0.579 / 0.585 / 0.619; at 5-10 m/s, the speeds nearest the hidden data's, 0.833 / 0.694
# / 0.615 / 0.581 / 0.587 against 0.841 / 0.705 / 0.616 / 0.573 / 0.571 (0.007 / 0.016 worse at 4-5 s;
# with 0.12 m 0.795 / 0.685 / 0.613 / 0.579 / 0.584 against 0.791 / 0.699 / 0.621 / 0.580 / 0.577)
PD1=${PD/--seed 0/--seed 1}  # every phase of seed 1's draw
PD=$PD1 plain_phase period-wide-s1 --width 2
PD=$PD1 FROM=runs/period-wide-s1-plain.pt last_phase aug runs/period-wide-s1-aug.pt
period_probe widephases-s1 widephases runs/period-wide-s1-aug.pt
# Seed 1 fails the probe's rule, at its long horizons with little noise: 0.014 / 0.011 / 0.022 above
# at 3-5 s with 0.04 m, 0.016 at 5 s with 0.06 m; with 0.08 m 0.675 / 0.659 / 0.619 / 0.591 / 0.612
# (lower at 4 horizons), with 0.12 m lower at all 5. At 1 s it is 0.13-0.15 of CV below the first
# member at every level, as the one-phase recipe was, where seed 0's wide model was within 0.008 up to
# 0.12 m: the plain phase's draw moves the wide model's 1 s as much as the recipe did. Do two draws of
# the wide plain phase read the period better than one? The six (seed 0's wide three above and seed
# 1's: period-wide-s1-aug.pt, and share1 and range from seed 1's wide plain weights, every phase with
# --seed 1) against seed 0's wide three (period-dev-ens-wide-*.json; mu is each member's prior mean
# whatever the sample count, so the point forecasts compare at 6 samples against 3). Rule, written
# before their scores: the six replace the three in the recipe (two plain phases on all data, six last
# phases) if with noise:0.08 and with noise:0.12 their mean RMSE / CV over 1-5 s is lower by 0.003 or
# more at both and higher by more than 0.002 at no horizon (period-dev-wide-six-*.json). Seed 1's wide
# three alone beside them (3 samples, period-dev-wide-s1-*.json): a measurement of the draw, nothing
# chosen on it
for m in share1 range; do
  PD=$PD1 FROM=runs/period-wide-s1-plain.pt last_phase $m runs/period-wide-s1-$m.pt
done
EW1=runs/period-wide-s1-aug.pt+runs/period-wide-s1-share1.pt+runs/period-wide-s1-range.pt
DEV6=${DEV/--samples 2/--samples 6}  # six members: one sample a member
for p in noise:0.08 noise:0.12; do
  $B $DEV6 --perturb $p --models cv,six:ddim10+mu --checkpoint six=$EW+$EW1 \
    --json $R/period-dev-wide-six-${p/:/}.json
  $B $DEV3 --perturb $p --models cv,ens-s1:ddim10+mu --checkpoint ens-s1=$EW1 --json $R/period-dev-wide-s1-${p/:/}.json
done
cv_agrees period-dev-ens-wide period-dev-wide-six noise0.08 noise0.12
cv_agrees period-dev-ens-wide period-dev-wide-s1 noise0.08 noise0.12
python benchmarks/horizon_rule.py --candidate $R/period-dev-wide-six-VIEW.json:six:ddim10+mu \
  --incumbent $R/period-dev-ens-wide-VIEW.json:ens-wide:ddim10+mu --mean-lower 0.003 noise0.08:i80-0515pm \
  --mean-lower 0.003 noise0.12:i80-0515pm --within 0.002 noise0.08:i80-0515pm --within 0.002 noise0.12:i80-0515pm
# The six pass (CV agrees): 0.701 / 0.642 / 0.589 / 0.564 / 0.577 with 0.08 m (mean 0.6146 against
# 0.6462) and 0.660 / 0.628 / 0.586 / 0.567 / 0.580 with 0.12 m (0.6041 against 0.6389), lower at every
# horizon, by 0.097-0.101 at 1 s. Their members on all data and their rule: train_all.sh ("--width 2"),
# where they lost it (0.6458 against 0.6197)
# Seed 1's wide three alone: 0.672 / 0.646 / 0.604 / 0.580 / 0.601 with 0.08 m (0.6205) and 0.634 / 0.630
# / 0.598 / 0.580 / 0.599 with 0.12 m (0.6084): lower than seed 0's three at 1-2 s, above at 3-5 s with
# 0.08 m and at 4-5 s with 0.12 m; the six are below both at 3-5 s
# And by the study vehicle's speed with noise:0.08, beside the wide three's and the shipped three's figures
# by speed: a measurement, nothing chosen on it, written before its scores (period-dev-wide-six-speed-*.json)
$B $DEV6 --perturb noise:0.08 --models cv,six:ddim10+mu --checkpoint six=$EW+$EW1 \
  --by-speed 2,5,10 --json $R/period-dev-wide-six-speed-noise0.08.json
cv_agrees period-dev-ens3 period-dev-wide-six-speed noise0.08
# At 5-10 m/s 0.744 / 0.668 / 0.605 / 0.573 / 0.580, against the shipped three's 0.841 / 0.705 / 0.616 /
# 0.573 / 0.571: ahead at 1-3 s, level at 4 s, 0.009 behind at 5 s; under 2 m/s 0.597 / 0.536 / 0.521 /
# 0.534 / 0.571 (CV agrees with period-dev-ens3-noise0.08.json)
# A raw recording's own noise in place of the synthetic one (--perturb recorded-noise:FILE@PART,
# crossfusor.data.recorded_noise: the raw US-101 positions less a 21-frame quadratic fit, stretches
# as recorded; kurtosis 93 over the whole file, 12 as the val and test blocks are drawn, where the
# synthetic noise's is 3). The period's stand-in so far adds Gaussian noise; the hidden data's is
# NGSIM's own. The noise of US-101's val and test blocks
# (@held-out) on the held-out period, carried on through the scored future, beside the same blocks
# with noise:0.08 and the future as noisy, and US-101 val as recorded (period-dev-recorded-*.json;
# mu, 6 samples: one a member of the six; IDM and the GRU fitted on the models' own train data, the
# pair data too). The shipped recipe's three (ENS3) and its first member
# (aug) retrained by their commands above, beside the six wide members trained the same way
# (nothing chosen on those two: a measurement of whether the six's lead on the period holds with
# the raw rows' own noise) and a probe: the first member's last phase with the raw rows' noise of
# US-101's train block in place of noise:0.12 (rec, from the same plain weights). Rule for the
# probe, written before any score: it goes on (the first member's last phase trained on all data
# with recorded noise, the three with it in place of the first member then put to train_all.sh's
# rule) if with the recorded noise its mean RMSE / CV over 1-5 s is lower than aug's by 0.005 or
# more, and with noise:0.08 and on US-101 val as recorded it is above aug's by no more than 0.01 at
# any horizon
REC=recorded-noise:$U@held-out
RUN="at_commit 6979bf3" last_phase rec runs/period-rec.pt ${AUG/--augment-noise 0.12/--augment-recorded-noise $U@train} \
  --val-perturb noise:0.12
RV="--models cv,aug:ddim10+mu,rec:ddim10+mu,ens-all:ddim10+mu,six:ddim10+mu --checkpoint aug=runs/period-aug.pt \
  --checkpoint rec=runs/period-rec.pt --checkpoint ens-all=$ENS3 --checkpoint six=$EW+$EW1"
for p in $REC noise:0.08; do
  v=recorded; [ $p = noise:0.08 ] && v=noise0.08
  $B ${DEV/--samples 2/--samples 6} --pair-data $U --pair-data $A --perturb $p+noisy-future \
    ${RV/--models cv,/--models cv,idm,gru,} --by-speed 2,5,10 --json $R/period-dev-recorded-$v.json
done
$B --data $U --split val --samples 6 $RV --json $R/period-dev-recorded-us101val.json
python benchmarks/horizon_rule.py --candidate $R/period-dev-recorded-VIEW.json:rec:ddim10+mu \
  --incumbent $R/period-dev-recorded-VIEW.json:aug:ddim10+mu --mean-lower 0.005 recorded:i80-0515pm \
  --within 0.01 noise0.08:i80-0515pm --within 0.01 us101val:us101
# It fails: with the recorded noise 0.835 / 0.701 / 0.635 / 0.606 / 0.604 (mean 0.6760) against aug's
# 0.802 / 0.702 / 0.635 / 0.603 / 0.611 (0.6706), 0.033 worse at 1 s; with noise:0.08 0.046 worse at
# 1 s; level on US-101 val (within 0.004). The flag was removed (its command runs the code of commit
# 6979bf3); --perturb recorded-noise stays, to measure
# The stand-in for the hidden check with the raw rows' own noise: every window of the held-out
# period, the three as the stand-in's ensemble (each member with its band, the pooled factors on
# top, 12 samples: $PE, retrained by the commands above) beside every baseline, leaned toward IDM
# too, and the six (given no band: their point forecast only) (period-heldout-future-recorded.json):
# a measurement, nothing chosen on it
$B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 12 \
  --perturb $REC+noisy-future --models cv,ca,idm,gru,ens-band,six:ddim10+mu --checkpoint ens-band=$PE \
  --checkpoint six=$EW+$EW1 --online-blend idm --by-speed 2,5,10 --bootstrap 1000 \
  --json $R/period-heldout-future-recorded.json
# ... and its fingerprint, as the stand-ins' below: CV, CA and IDM with its default parameters on
# every window with the raw rows' own noise (fingerprint-period-recorded.json; nothing chosen on it)
$B --data $H --split all --models cv,ca,idm --perturb $REC+noisy-future --by-speed 2,5,10 --bootstrap 1000 \
  --json $R/fingerprint-period-recorded.json
# How the members' errors go together with the raw rows' own noise: I-80 val with US-101's val and test
# blocks' noise, as train_all.sh's members view has it, and US-101 val as recorded; each of the shipped
# three, seed 0's wide three and seed 1's first wide member alone, and every two of them (--pair-errors;
# mu, 4 samples; pairs-val-*.json): a measurement, nothing chosen on it
NS=crossfusor/pretrained/crossfusor-ngsim
PM="origin:ddim10+mu,every-window:ddim10+mu,noise-range:ddim10+mu,wide-origin:ddim10+mu,wide-share1:ddim10+mu"
PM="--models cv,$PM,wide-range:ddim10+mu,wide-origin-s1:ddim10+mu --checkpoint origin=$NS.pt"
PM="$PM --checkpoint every-window=$NS-every-window.pt --checkpoint noise-range=$NS-noise-range.pt"
PM="$PM --checkpoint wide-origin=runs/wide/origin-s0.pt --checkpoint wide-share1=runs/wide/share1-s0.pt"
PM="$PM --checkpoint wide-range=runs/wide/range-s0.pt --checkpoint wide-origin-s1=runs/wide/origin-s1.pt"
$B --data $I --split val --samples 4 --perturb $REC --pair-errors $PM --json $R/pairs-val-recorded.json
$B --data $U --split val --samples 4 --pair-errors $PM --json $R/pairs-val-us101.json
# The shipped six's recipe on the stand-in for the hidden check: seed 1's draw of the shipped recipe,
# every phase, trained without the period, pooled with the three retrained by their commands ($ENS3);
# the six's and the three's point forecasts (mu, 12 samples; no band fitted) on every window of the
# held-out period with the raw rows' own noise on history and future, beside the GRU fitted alike, as
# period-heldout-future-recorded.json scored the three (period-heldout-future-recorded-six.json): a
# measurement, nothing chosen on it
PD=$PD1 plain_phase period-s1
for m in aug share1 range; do
  PD=$PD1 FROM=runs/period-s1-plain.pt last_phase $m runs/period-s1-$m.pt
done
N6P=$ENS3+runs/period-s1-aug.pt+runs/period-s1-share1.pt+runs/period-s1-range.pt
$B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 12 \
  --perturb $REC+noisy-future --models cv,gru,three:ddim10+mu,six:ddim10+mu --checkpoint three=$ENS3 \
  --checkpoint six=$N6P --by-speed 2,5,10 --bootstrap 1000 --json $R/period-heldout-future-recorded-six.json
# The twelve of train_all.sh's narrow-and-wide rule, trained without the period: the six above and the
# wide recipe's six ($EW+$EW1), pooled; their point forecasts and the six's, 24 samples each, on the same
# windows with the same noise, beside the GRU fitted alike (period-heldout-future-recorded-twelve.json;
# written before its score: a measurement, nothing chosen on it)
$B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 24 \
  --perturb $REC+noisy-future --models cv,gru,six:ddim10+mu,twelve:ddim10+mu --checkpoint six=$N6P \
  --checkpoint twelve=$N6P+$EW+$EW1 --by-speed 2,5,10 --bootstrap 1000 \
  --json $R/period-heldout-future-recorded-twelve.json
# A pool's band of its own (calibration --floor --rough-edges 0.7 on the pooled samples, a scale and a
# floor per roughness bin covering each source, as each member's) in place of its factors (one a frame).
# Chosen on the held-out period: the six trained without it, each member with its band fitted as the
# shipped members' (on US-101 and I-80 17:00-17:15), then on copies the pool's factors and the pool's
# band, fitted alike (24 samples, --also-perturbed noise:0.12, 2000 windows). Rule, written before their
# scores: the band replaces the factors in the shipped recipe if on the period's train and val blocks
# with the raw rows' own noise on history and future (24 samples; period-dev-band6-recorded.json) the
# furthest its coverage lies outside 85-95% over the five horizons is less than the factors' (a tie
# keeps the factors). The period's test block alike after, a measurement (period-test-band6-recorded.json)
mkdir -p runs/pband
CAL="python -m crossfusor.diffusion.calibration --data $U --data $A --seed 0 --also-perturbed noise:0.12 --windows 2000"
PF= PBD=
for m in aug v-share1 v-range s1-aug s1-share1 s1-range; do
  cp runs/period-$m.pt runs/pband/f-$m.pt
  $CAL --checkpoint runs/pband/f-$m.pt --floor --rough-edges 0.7 --samplers ddim10+mu --samples 20 --centre prior-mean
  cp runs/pband/f-$m.pt runs/pband/b-$m.pt
  PF=$PF${PF:++}runs/pband/f-$m.pt PBD=$PBD${PBD:++}runs/pband/b-$m.pt
done
$CAL --checkpoint $PF --samplers ddim10+mu --samples 24
# (the pool's band, --floor on an ensemble, was removed since: the code of 2f685f4 fits and scores it)
at_commit 2f685f4 ${CAL#python } --checkpoint $PBD --floor --rough-edges 0.7 --samplers ddim10+mu --samples 24
BANDS="--models cv,factors:ddim10+mu,band:ddim10+mu --checkpoint factors=$PF --checkpoint band=$PBD"
at_commit 2f685f4 ${B#python } ${DEV/--samples 2/--samples 24} --perturb $REC+noisy-future $BANDS \
  --json $R/period-dev-band6-recorded.json
python benchmarks/band_rule.py --candidate $R/period-dev-band6-recorded.json:i80-0515pm:band:ddim10+mu \
  --incumbent $R/period-dev-band6-recorded.json:i80-0515pm:factors:ddim10+mu
# The factors stay: the band covers 0.982 / 0.953 / 0.970 / 0.971 / 0.972 there, the factors
# 0.960 / 0.944 / 0.962 / 0.961 / 0.964 (furthest outside 85-95%: 0.032 against 0.014)
at_commit 2f685f4 ${B#python } --data $H --fit-data $U --fit-data $A --split test --samples 24 \
  --perturb $REC+noisy-future $BANDS --json $R/period-test-band6-recorded.json
# Is the gain of pooling two draws lost only to a weaker draw? Seed 2's draw of every phase, trained
# without the held-out period as seed 1's was; its own training val beside seed 0's (4.337 m at 5 s
# after the plain phase) and seed 1's (4.586); the pools of seed 0's three with seed 2's (six) and of
# all three draws (nine), beside seed 0's three, on the stand-in (24 samples, 2 or 3 a member for the
# nine; period-heldout-future-recorded-draws.json; written before its score, a measurement, nothing
# chosen on it; seeds 0 and 1's six there, with its paired figures: period-heldout-future-recorded-six.json)
PD2=${PD/--seed 0/--seed 2}
PD=$PD2 plain_phase period-s2
for m in aug share1 range; do
  PD=$PD2 FROM=runs/period-s2-plain.pt last_phase $m runs/period-s2-$m.pt
done
S2=runs/period-s2-aug.pt+runs/period-s2-share1.pt+runs/period-s2-range.pt
$B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 24 \
  --perturb $REC+noisy-future --models cv,gru,three:ddim10+mu,six-s2:ddim10+mu,nine:ddim10+mu \
  --checkpoint three=$ENS3 --checkpoint six-s2=$ENS3+$S2 --checkpoint nine=$N6P+$S2 \
  --by-speed 2,5,10 --bootstrap 1000 --json $R/period-heldout-future-recorded-draws.json
# Can the check's I-80 ensemble be trained again from these commands? Its first member,
# only-I80-std-band.pt, was seed 0 of the 3-epoch command retrained (above); the earlier model of
# that name, trained by code since changed, is gone. Seeds 0, 1 and 2 of the same command, each with
# its band and the pool with factors of its own, as for that ensemble. Rule, written before any of
# their scores: this ensemble takes that one's place in the cross-source check whatever its scores,
# since the check's figures must be reproducible; it is scored across with the lean toward IDM and
# its intervals (lean-cross-i80-to-us101.json, below).
for seed in 1 2 0; do
  python train_predictor.py --data $I --pair-data $I --seed $seed --no-progress --epochs 3 $AUG \
    --val-perturb noise:0.12 --out runs/i80-repro-s$seed.pt
done
python -c "import sys, torch; a, b = (torch.load(p, weights_only=True)['state_dict'] for p in sys.argv[1:]); \
print('same weights' if all(torch.equal(a[k], b[k]) for k in a) else 'other weights')" \
  runs/only-I80-std-s0.pt runs/i80-repro-s0.pt
band_pool i80-repro-s
IR=$POOL
# (same weights; across, every point figure of lean-cross-i80-to-us101.json as the earlier ensemble
# wrote it, lean included, again to the last digit: it is the same model)
# It did not pass: across 0.906 / 0.784 / 0.721 / 0.702 / 0.705 against 0.930 .. 0.809 (ahead of the
# fitted IDM at every horizon), but on I-80 val 0.04-0.13 of CV worse; the check keeps its I-80 model
# The same with the offset left out of the input and target statistics (Crossfusor._fit_stats in
# the code of commit 3019c2d), the likely cause of that
# loss. Rule, written before its scores: the same as above, against the model without the offset
# (cross-speed-i80-*.json): lower across at 3 or more horizons, no more than 0.01 of CV worse at any
# horizon on I-80 val as recorded and with noise:0.12 (cross-speedstats-i80-*.json); if it passes it
# replaces the check's I-80 model, and _fit_stats keeps the offset out; otherwise it is put back.
# It was put back (these commands need the code of commit 3019c2d): across 0.904 / 0.798 / 0.733 /
# 0.715 / 0.725, but on I-80 val 0.018-0.023 worse at 4-5 s as recorded and 0.03-0.05 with noise
at_commit 3019c2d train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 3 $AUG $SPEED \
  --val-perturb noise:0.12 --out runs/only-I80-speedstats-s0.pt
$B --data $U --fit-data $I --pair-data $I --split all --stride 5 --samples 10 --models cv,idm,speedstats \
  --checkpoint speedstats=runs/only-I80-speedstats-s0.pt --by-speed 2,5,10 --json $R/cross-speedstats-i80-to-us101.json
for p in none noise:0.12; do
  $B --data $I --split val --samples 10 --perturb $p --models cv,speedstats \
    --checkpoint speedstats=runs/only-I80-speedstats-s0.pt --json $R/cross-speedstats-i80-val-${p/:/}.json
done
# The offset in the I-80 model's last phase only, the route of the US-101 model above (its 3 epochs
# without it, then 2 annealed epochs with it), beside the same last phase without it. Rule, written
# before their scores: the offset's last phase replaces the check's I-80 model if across (raw US-101,
# cross-speedlast-i80-to-us101.json) it is lower than the last phase without it at 3 or more horizons
# and on I-80 val as recorded and with noise:0.12 (cross-speedlast-i80-val-*.json) it gives up no more
# than 0.01 of CV at any horizon against it
for v in std speed; do
  X=""; [ $v = speed ] && X="$SPEED"
  python train_predictor.py --data $I --pair-data $I --seed 0 --no-progress --epochs 2 --lr 3e-4 \
    --lr-schedule cosine $AUG $X --val-perturb noise:0.12 --resume runs/only-I80-std-s0.pt \
    --out runs/only-I80-${v}last-s0.pt
done
# Not scored: neither last phase beat its starting weights on the training's own val (the mean of the
# val RMSE at 5 s as recorded and with noise:0.12: 2.576 m without the offset and 2.533 m with it at
# best, against 2.392 m), so both checkpoints kept only-I80-std-s0.pt's weights (best_epoch 0, the
# state dicts equal) and the rule's comparison is empty. On I-80 a warm start does not carry the offset
# The offset in all three of the ensemble's last phases (period-speed.pt above, and the other two
# members' commands with $SPEED), trained without the held-out period. Rule, written before their
# scores: the three with the offset replace the three in the ensemble's recipe if on the period's train
# and val blocks with noise:0.08 and with noise:0.12 (mu, 3 samples, as ens-all was chosen) the mean
# RMSE / CV over 1-5 s is lower by 0.003 or more at both and worse by more than 0.002 at no horizon
# (period-dev-ens-speed-*.json); they would then be trained on all data and must win train_all.sh's rule
last_phase share1 runs/period-share1-speed.pt $SPEED
last_phase range runs/period-range-speed.pt $SPEED
# dev_vs_all NAME MEMBERS: the '+'-joined MEMBERS as ens-NAME beside ens-all on the period's train and
# val blocks with noise:0.08 and noise:0.12 (mu, 3 samples), into period-dev-ens-NAME-*.json
dev_vs_all() {
  for p in noise:0.08 noise:0.12; do
    $B $DEV3 --perturb $p --models cv,ens-all:ddim10+mu,ens-$1:ddim10+mu --checkpoint ens-all=$ENS3 \
      --checkpoint ens-$1=$2 --by-speed 2,5,10 --json $R/period-dev-ens-$1-${p/:/}.json
  done
}
dev_vs_all speed runs/period-speed.pt+runs/period-share1-speed.pt+runs/period-range-speed.pt
# They did not win: mean 0.6629 against 0.6550 with noise:0.08 (worse at every horizon, 0.016 at 1 s)
# and 0.6540 against 0.6534 with noise:0.12, so they were not trained on all data
# The offset with a stop speed (--augment-speed-stop 2: a window with a speed under 2 m/s keeps its
# speeds, and no window's offset takes its slowest speed under 2 m/s, drawn uniformly from what is left
# of [-15, 15]), to test the reading of RESULTS.md that the offset's cost at 2-5 m/s came from
# stop-and-go lifted into moving traffic (and from slow windows lowered onto 0). Rule, written before
# their scores: the three last phases with it replace the three in the ensemble's recipe if on the
# period's train and val blocks with noise:0.08 and with noise:0.12 (mu, 3 samples) the mean RMSE / CV
# over 1-5 s is lower by 0.003 or more at both and worse by more than 0.002 at no horizon
# (period-dev-ens-stop-*.json); they would then be trained on all data and must win train_all.sh's
# rule. Otherwise the flag is removed. The reading holds if with 0.08 m at 2-5 m/s the cost against
# the three without any offset is under 0.01 at 1 s (0.034 with the offset alone)
STOP="$SPEED --augment-speed-stop 2"
RUN="at_commit 1777ae5" last_phase aug runs/period-stop.pt $STOP
RUN="at_commit 1777ae5" last_phase share1 runs/period-share1-stop.pt $STOP
RUN="at_commit 1777ae5" last_phase range runs/period-range-stop.pt $STOP
dev_vs_all stop runs/period-stop.pt+runs/period-share1-stop.pt+runs/period-range-stop.pt
# They did not win: mean 0.6676 against 0.6550 with noise:0.08 and 0.6573 against 0.6534 with
# noise:0.12, worse at every horizon at both; at 2-5 m/s the cost at 1 s is 0.022, so the reading
# does not hold. With the I-80 model's (above) the flag was removed; its commands run at 1777ae5
# The shipped recipe's three trained without the period ($PE), their members retrained by the commands above (period-aug.pt's
# command is period-noema.pt's below), with the band recalibrated online and the forecast leaned
# online toward IDM (period-heldout-online-*.json): a measurement of the two online options on a
# new period
for p in noise:0.08 noise:0.12; do
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 12 --perturb $p \
    --models cv,idm,ens-band --checkpoint ens-band=$PE --online-blend idm --by-speed 2,5,10 \
    --json $R/period-heldout-online-${p/:/}.json
done
# The same ensemble with the scored futures as noisy as the histories (noisy-future: the noise
# process carried on through the future, as a raw recording's future has it; the histories, and so
# the forecasts, are the ones above), at the two levels and with each window's level drawn from
# 0.04-0.16 m, beside every baseline and leaned toward IDM (period-heldout-future-*.json): a
# measurement of what the targets' own noise does to the stand-in, nothing chosen on it; with the 90%
# interval of every ratio over the period's platoons drawn 1,000 times (--bootstrap)
future_view() {  # future_view NAME PERTURBATION [FLAGS]: period-heldout-future-NAME.json
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split all --samples 12 \
    --perturb $2+noisy-future --models cv,ca,idm,gru,ens-band --checkpoint ens-band=$PE --online-blend idm \
    --by-speed 2,5,10 --bootstrap 1000 "${@:3}" --json $R/period-heldout-future-$1.json
}
for p in noise:0.08 noise:0.12 noise:0.04-0.16; do future_view ${p/:/} $p; done
# ... the same, the bootstrap drawing stretches of the recording's time instead of platoons (60 s
# blocks at both levels, 30 s with 0.08 m; the point figures are the ones above)
for p in noise:0.08 noise:0.12; do future_view time60-${p/:/} $p --bootstrap-by time:60; done
future_view time30-noise0.08 noise:0.08 --bootstrap-by time:30
# ... and as a file without lengths is read: every vehicle taken as 15 ft long
future_view lengths-noise0.08 noise:0.08+assume-length:4.572
# The traffic's fingerprint: what the forecasters that nothing fits make of each stand-in (CV's
# RMSE in feet, CA and IDM with its default parameters as ratios to CV), to set beside the same
# three measured on the hidden data (quoted in RESULTS.md); by the study vehicle's speed too, and over
# every window of the raw US-101 file (fingerprint-*.json; nothing chosen on it)
for p in none noise:0.08 noise:0.12 noise:0.04-0.16; do
  X=""; [ $p != none ] && X="--perturb $p+noisy-future"
  $B --data $H --split all --models cv,ca,idm $X --by-speed 2,5,10 --bootstrap 1000 \
    --json $R/fingerprint-period-${p/:/}.json
done
$B --data $U --split all --models cv,ca,idm --by-speed 2,5,10 --bootstrap 1000 --json $R/fingerprint-us101.json
# ... and of the I-80 period in training (17:00-17:15), as reconstructed
$B --data $A --split all --models cv,ca,idm --by-speed 2,5,10 --bootstrap 1000 --json $R/fingerprint-trainperiod-none.json
# ... and with its speeds read as published (v_Vel as released, two frames of look-ahead)
$B --data $U --split all --models cv,ca,idm --speed published --by-speed 2,5,10 --bootstrap 1000 \
  --json $R/fingerprint-us101-published.json
# A weight per bin of the study vehicle's speed for that lean (--online-blend-speeds 2,5,10, the bins
# of --by-speed; a bin short of --online-min outcomes takes the weight over every speed), against
# one weight a frame for every speed, on the same ensemble. View: the period's train and val blocks
# (--split dev) with 0.08 and 0.12 m of noise. Rule, written before its scores: the weight per bin
# replaces one weight a frame if its mean leaned RMSE / CV over 1-5 s is lower by 0.002 or more at
# both noise levels and higher by more than 0.002 at no horizon (period-dev-blend-*.json). A winner
# is then scored once on the period's test block (period-test-blend-*.json) and on the in-source val
# views (lean-speeds-val-*.json, scored before the blocks above were), where it may give up no
# more than 0.01 of CV at any horizon against one weight a frame. It did not win: 0.6538 against 0.6533 with 0.08 m, 0.6493 against
# 0.6493 with 0.12 m. --online-blend-speeds is a flag of the code of commit 3659d49, removed after
# it lost.
# The same view with the lean toward the GRU fitted alike instead of IDM (a probe, nothing chosen)
$B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split dev --samples 12 --perturb noise:0.08 \
  --models cv,gru,ens-band --checkpoint ens-band=$PE --online-blend gru --by-speed 2,5,10 \
  --json $R/period-dev-blendgru-noise0.08.json
for p in noise:0.08 noise:0.12; do
  for w in frame speed; do
    at_commit 3659d49 $OLDB --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split dev \
      --samples 12 --perturb $p \
      --models cv,idm,ens-band --checkpoint ens-band=$PE --online-blend idm $([ $w = speed ] && echo --online-blend-speeds 2,5,10) \
      --by-speed 2,5,10 --json $R/period-dev-blend-$w-${p/:/}.json
  done
done
# The ensemble's band: its pooled factors, or a scale and a floor per roughness bin fitted to the
# pooled samples the same way (copies under runs/period-ens-band/, the members' names kept), on the
# period's train and val blocks, for the rule of train_all.sh ("Its band"; the calibration needs the
# code of commit 1498fc9, whose ensemble --floor was removed when the factors stayed)
mkdir -p runs/period-ens-band && cp runs/period-aug-band.pt runs/period-share1-band.pt runs/period-range-band.pt runs/period-ens-band/
PB=runs/period-ens-band/period-aug-band.pt+runs/period-ens-band/period-share1-band.pt+runs/period-ens-band/period-range-band.pt
at_commit 1498fc9 -m crossfusor.diffusion.calibration --checkpoint $PB --data $U --data $A --seed 0 \
  --also-perturbed noise:0.12 --windows 2000 --floor --rough-edges 0.7 --samplers ddim10+mu --samples 12
for p in noise:0.06 noise:0.12; do
  $B ${DEV/--samples 2/--samples 12} --perturb $p --models cv,factors:ddim10+mu,band:ddim10+mu \
    --checkpoint factors=$PE --checkpoint band=$PB --json $R/period-dev-band-${p/:/}.json
done
# An average of the weights (--ema 0.998, the decay per optimiser step) for the ensemble's first
# member, trained without the period by the tree's code beside the recipe without it (retrained
# alongside: the same code and seed, the same weights up to the candidate's change): ema-last, the
# average in the last phase only; ema-all, in every phase (its own 3 + 2 plain epochs). View: the
# held-out period's train and val blocks at the five noise levels, mu. Rule, written before their
# scores: the lower mean over the five views of the mean RMSE / CV over 1-5 s wins if it beats the
# recipe without the average by 0.005; a winner is then to be trained on all data for every member
# of the shipped ensemble, which must win train_all.sh's rule (period-dev-ema-*.json). Neither won:
# 0.701 (last) and 0.770 (all) against 0.676. --ema is a flag of the code of commit 0b977bb, removed
# after it lost, so its commands run that code.
at_commit 0b977bb train_predictor.py $PD --epochs 3 --ema 0.998 --no-calibration --out runs/period-ema-3.pt
at_commit 0b977bb train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine --ema 0.998 --resume runs/period-ema-3.pt \
  --no-calibration --out runs/period-ema-plain.pt
last_phase aug runs/period-noema.pt
for v in last all; do
  if [ $v = last ]; then from=runs/period-plain.pt; else from=runs/period-ema-plain.pt; fi
  at_commit 0b977bb train_predictor.py $PD --epochs 2 --lr 3e-4 --lr-schedule cosine $AUG --val-perturb noise:0.12 \
    --ema 0.998 --resume $from --no-calibration --out runs/period-ema-$v.pt
done
for p in noise:0.04 noise:0.06 noise:0.08 noise:0.12 noise:0.18; do
  at_commit 0b977bb $OLDB $DEV --perturb $p --models cv,noema:ddim10+mu,ema-last:ddim10+mu,ema-all:ddim10+mu \
    --checkpoint noema=runs/period-noema.pt --checkpoint ema-last=runs/period-ema-last.pt \
    --checkpoint ema-all=runs/period-ema-all.pt --json $R/period-dev-ema-${p/:/}.json
done
# How raw the val histories look, as recorded and with raw-level noise (the reports' roughness line)
for p in none noise:0.12; do
  $B $D --split val --models cv --perturb $p --json $R/roughness-val-${p/:/}.json
done
# Is noisy I-80 a fair stand-in for a raw recording? The same construction on the raw US-101 val
# rows, where the raw truth is known: the histories smoothed as a reconstruction is (centred:9,
# with its look-ahead), then given raw-level noise, against the rows as recorded; every model
# from a checkpoint (the GRU's from train_all.sh), none fitted on filtered histories
PIN="--checkpoint gru=runs/gru-ngsim.pt --checkpoint crossfusor-ngsim=runs/cal-band-origin.pt \
  --checkpoint regressor-ngsim=runs/regressor-ngsim-origin.pt"  # the GRU, and the models shipped now
FIRST="--checkpoint clean=runs/crossfusor-ngsim.pt --checkpoint reg-clean=runs/regressor-ngsim.pt"
M="cv,gru,clean,crossfusor-ngsim,reg-clean,regressor-ngsim"
$B --data $U --split val --samples 10 --input-filter none --perturb none --models $M $PIN $FIRST \
  --json $R/proxy-us101-val-none-none.json
$B --data $U --split val --samples 10 --input-filter centred:9 --perturb none --models $M $PIN $FIRST \
  --json $R/proxy-us101-val-centred9-none.json
$B --data $U --split val --samples 10 --input-filter centred:9 --perturb noise:0.12 --models $M $PIN $FIRST \
  --json $R/proxy-us101-val-centred9-noise0.12.json
# A source without lengths: every vehicle 15 ft long, as the NGSIM-layout files of a recording
# without lengths are read, as recorded and with raw-level noise (lengths-val-*.json)
for p in assume-length:4.572 noise:0.12+assume-length:4.572; do
  $B $D --pair-data $I --pair-data $U --split val --samples 10 --perturb $p --models cv,idm,${M#cv,} $PIN $FIRST \
    --json $R/lengths-val-${p//[:+]/}.json
done
# By the study vehicle's speed, each source on its own (speed-val-*.json)
for p in none noise:0.12; do
  $B $D --pair-data $I --pair-data $U --split val --samples 10 --perturb $p --by-speed 2,5,10 \
    --models cv,idm,gru,crossfusor-ngsim,regressor-ngsim $PIN --json $R/speed-val-${p/:/}.json
done
# Robustness: every model under each perturbation of the val histories (crossfusor-ngsim and
# regressor-ngsim as first trained; aug, reg-aug: trained on perturbed histories, now shipped
# under those names; train_all.sh)
for p in none noise:0.12 length:0.5 no-follower; do
  $B $D --pair-data $I --pair-data $U --split val --samples 10 --perturb $p \
    --models cv,ca,idm,gru,crossfusor-ngsim,regressor-ngsim,aug,reg-aug \
    --checkpoint crossfusor-ngsim=runs/crossfusor-ngsim.pt --checkpoint regressor-ngsim=runs/regressor-ngsim.pt \
    --checkpoint aug=runs/crossfusor-ngsim-aug.pt --checkpoint reg-aug=runs/regressor-ngsim-aug.pt \
    --json $R/robust-val-${p/:/}.json
done
# A tracker's smoothing of the val histories: the shipped models and, as "first", crossfusor-ngsim as
# first trained (train_all.sh)
$B $D --pair-data $I --pair-data $U --split val --samples 10 --perturb smooth:0.1 \
  --models cv,ca,idm,crossfusor-ngsim,regressor-ngsim,first --checkpoint first=runs/crossfusor-ngsim.pt \
  --checkpoint crossfusor-ngsim=runs/crossfusor-ngsim-aug.pt --checkpoint regressor-ngsim=runs/regressor-ngsim-aug.pt \
  --json $R/robust-val-smooth0.1.json
# The perturbation training with the target over the perturbed history's anchor (train_all.sh), on
# the shipping rule's two views; then, shipped with its band, the test part scored once
for p in none noise:0.12; do
  $B $D --split val --samples 10 --perturb $p --models cv,reanchored \
    --checkpoint reanchored=runs/crossfusor-ngsim-reanchored.pt --json $R/reanchored-val-${p/:/}.json
done
$B $D --pair-data $I --pair-data $U --split test --samples 20 --models cv,crossfusor-ngsim \
  --checkpoint crossfusor-ngsim=runs/cal-band-reanchored.pt --json $R/headline-reanchored-test.json
# The models trained with perturbations that keep the future's origin were scored on the rule's
# views (origin-val-*.json) and shipped by train_all.sh; their test part, scored once
$B $D --pair-data $I --pair-data $U --split test --samples 20 --models cv,crossfusor-ngsim,regressor-ngsim \
  --checkpoint crossfusor-ngsim=runs/cal-band-origin.pt --checkpoint regressor-ngsim=runs/regressor-ngsim-origin.pt \
  --json $R/headline-origin-test.json
# crossfusor-ngsim with every window perturbed (its last phase chosen on a recording period held out,
# below, and shipped by train_all.sh's rule, then withdrawn): its test part, scored once
$B $D --pair-data $I --pair-data $U --split test --samples 20 --models cv,crossfusor-ngsim \
  --checkpoint crossfusor-ngsim=runs/cal-band-share1.pt --json $R/headline-share1-test.json
# crossfusor-ngsim as an ensemble of three last phases (chosen on a recording period held out, below,
# and shipped by train_all.sh's rule): its test part, scored once, at 21 samples (7 a member)
NE=runs/ngsim-ens/crossfusor-ngsim
$B $D --pair-data $I --pair-data $U --split test --samples 21 --models cv,crossfusor-ngsim \
  --checkpoint crossfusor-ngsim=$NE.pt+$NE-every-window.pt+$NE-noise-range.pt --json $R/headline-ens-test.json
# crossfusor-ngsim as an ensemble of six, two draws of the three's recipe (shipped by train_all.sh's
# rule): its test part, scored once, at 24 samples (4 a member, as its pool's factors were fitted)
$B $D --pair-data $I --pair-data $U --split test --samples 24 --models cv,crossfusor-ngsim \
  --checkpoint crossfusor-ngsim=$N6 --json $R/headline-ens6-test.json
# The env's default `crossfusor` (NGSIM plus 20 rollout episodes, train_all.sh): its test part,
# scored once, with the rollouts (runs/rollouts-train.npz of train_all.sh) as a third source
$B $D --data runs/rollouts-train.npz --pair-data $I --pair-data $U --split test --samples 20 \
  --models cv,kf,ca,idm,crossfusor --json $R/mixed-test.json
# Where each shipped forecaster wins: the env's traffic. `crossfusor` trained on NGSIM plus the
# rollouts' train blocks, `crossfusor-ngsim` on NGSIM alone; both on the rollouts' val blocks, with the env's sampler
# (DDIM-1, 8 samples) and the benchmark's (DDIM-10, 21), beside IDM fitted on the rollouts' train
# blocks. Rule, written before the scores: `crossfusor` stays the env's default if its RMSE is the
# lower at 3 or more of the 5 horizons with the env's sampler; otherwise crossfusor-ngsim should
# replace it there (a change this file does not make).
for s in ddim1:8 ddim10:21; do
  $B --data runs/rollouts-train.npz --split val --samples ${s#*:} \
    --models cv,idm,crossfusor:${s%:*}+mu,crossfusor-ngsim:${s%:*}+mu --json $R/env-val-${s%:*}.json
done
# The candidate default robust to raw rows (train_all.sh, its rule there): on the rollouts' val
# blocks with the env's sampler, and on US-101 val as recorded, beside the default
$B --data runs/rollouts-train.npz --split val --samples 8 --models cv,crossfusor:ddim1+mu,robust:ddim1+mu \
  --checkpoint robust=runs/mixed-robust.pt --json $R/env-val-robust-ddim1.json
$B --data $U --split val --samples 8 --models cv,crossfusor:ddim1+mu,robust:ddim1+mu \
  --checkpoint robust=runs/mixed-robust.pt --json $R/robust-default-val-none.json
# The band recalibrated online (crossfusor.diffusion.online, --online-window): per recording, in
# time order, each forecast stretched by the conformal quantile of the latest N outcomes known at
# its frame. N is chosen on val-type views by a rule written before their scores: of N = 300, 1000
# and 3000 (100 outcomes before a frame leaves the offline band), the one with the most (view,
# horizon) pairs within 85-95% wins (a tie: the least mean |coverage - 0.90|) and becomes the
# flag's default. The views: every source of the five files below. crossfusor-ngsim (21 samples)
# on both sources' val as recorded, with noise:0.06, with noise:0.12 and with a tracker's
# smoothing (smooth:0.1, which no member trained on); and the I-80-only model of the cross-source
# check (its band fitted on I-80) on every US-101 window, a source it never saw. Then the US-101
# test block once with the chosen N: the headline command again, whose point forecasts and
# offline band are headline-ens-test.json's (the same seed), for the online band's coverage.
for p in none noise:0.06 noise:0.12 smooth:0.1; do
  $B $D --split val --samples 21 --perturb $p --models cv,crossfusor-ngsim --online-window 300,1000,3000 \
    --json $R/online-val-${p/:/}.json
done
$B --data $U --split all --stride 5 --samples 10 --models cv,std-band --checkpoint std-band=runs/only-I80-std-band.pt \
  --online-window 1000,300,3000 --json $R/online-cross-i80-to-us101.json --online-plot $R/online-cross-i80-to-us101.png
python benchmarks/online_rule.py $R/online-val-*.json $R/online-cross-i80-to-us101.json
# (the latest 1000 won: 38 pairs of 45, against 37 for 300 and 27 for the offline band; the figure
# of the cross-source view, which draws the first size, was drawn after the choice); the test
# block, once, with the shipped files (the same sha256 as headline-ens-test.json's)
$B $D --pair-data $I --pair-data $U --split test --samples 21 --models cv,crossfusor-ngsim \
  --json $R/headline-ens-online-test.json
# The forecast leaned online toward IDM (crossfusor.diffusion.online.OnlineBlend, --online-blend
# idm): per recording, in time order, each forecast moved toward IDM's (fitted on the model's own
# train windows) by the least-squares weight in [0, 1] of the latest outcomes known at its frame.
# Its window and start are the online band's (1000 outcomes, 100), not chosen again. Rule, written
# before the test part was scored with it (after a look at the views below): it is recommended for
# data from a source the model did not see if across data sets it gains at 3 or more horizons and on
# the in-source val views below it gives up no more than 0.01 of CV at any horizon of either source.
# The headline stays the model's own forecast; the test part is scored once with the blend.
# (the ensemble trained again from the commands above, $IR; with the GRU fitted alike and intervals
# over the platoons)
lean_across i80 $IR
for p in none noise:0.12; do
  $B $D --pair-data $I --pair-data $U --split val --samples 12 --perturb $p --models cv,idm,crossfusor-ngsim \
    --online-blend idm --json $R/lean-val-${p/:/}.json
done
# ... and with a weight per speed bin (the rule of period-dev-blend-*.json above; the flag of the
# code of commit 3659d49)
for p in none noise:0.12; do
  at_commit 3659d49 $OLDB $D --pair-data $I --pair-data $U --split val --samples 12 --perturb $p \
    --models cv,idm,crossfusor-ngsim \
    --online-blend idm --online-blend-speeds 2,5,10 --json $R/lean-speeds-val-${p/:/}.json
done
# The other direction with the US-101 model of cross-aug-us101-to-i80.json's commands above, trained
# again by its command (runs/only-US101-aug.pt)
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 --models cv,idm,aug \
  --checkpoint aug=runs/only-US101-aug.pt --online-blend idm --by-speed 2,5,10 --json $R/lean-cross-us101-to-i80.json
$B $D --pair-data $I --pair-data $U --split test --samples 21 --models cv,idm,crossfusor-ngsim \
  --online-blend idm --json $R/headline-lean-test.json
# The anchor's forecast while the blend is cold (--online-blend-cold 1: weight 1 until --online-min
# outcomes are in) against the forecast as it was (0, the default). Views: the US-101 model on the
# I-80 pairs, as lean-cross-us101-to-i80.json, and the held-out I-80 period's train and val blocks
# with 0.08 and 0.12 m of noise, as period-dev-blend-frame-*.json (the ensemble trained without the
# period, its commands above). Rule, written before its scores: it is recommended with
# --online-blend for a source the model did not see if across it gains at 3 or more horizons and
# on the held-out blocks it gives up no more than 0.002 of CV at any horizon at either noise level
# (lean-cold-*.json). The cross view is one where the model fails, so there the first part is
# all but sure: the rule rests on the held-out blocks, where the model is right. It is not
# recommended: across, IDM's figures (every weight 1); on the held-out blocks 0.003 worse at 2-4 s
# with 0.08 m, 0.0022 at 3 s with 0.12 m.
$B --data $I --fit-data $U --pair-data $U --split all --stride 5 --samples 10 --models cv,idm,aug \
  --checkpoint aug=runs/only-US101-aug.pt --online-blend idm --online-blend-cold 1 --by-speed 2,5,10 \
  --json $R/lean-cold-us101-to-i80.json
for p in noise:0.08 noise:0.12; do
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split dev --samples 12 --perturb $p \
    --models cv,idm,ens-band --checkpoint ens-band=$PE --online-blend idm --online-blend-cold 1 --by-speed 2,5,10 \
    --json $R/lean-cold-period-dev-${p/:/}.json
done
# A longer window of outcomes for the lean (--online-window 3000; the band's too) against 1000: one
# platoon's windows overlap, so 1000 outcomes hold far fewer independent ones. View: the held-out
# period's blocks as above. Rule, written before its scores: 3000 replaces 1000 for the lean if its
# mean leaned RMSE / CV over 1-5 s is lower by 0.002 or more at both noise levels and worse by more
# than 0.002 at no horizon (lean-window3000-period-dev-*.json). It did not: 0.6519 against 0.6533
# with 0.08 m, 0.6480 against 0.6493 with 0.12 m; 1000 stays.
for p in noise:0.08 noise:0.12; do
  $B --data $H --fit-data $U --fit-data $A --pair-data $U --pair-data $A --split dev --samples 12 --perturb $p \
    --models cv,idm,ens-band --checkpoint ens-band=$PE --online-blend idm --online-window 3000 --by-speed 2,5,10 \
    --json $R/lean-window3000-period-dev-${p/:/}.json
done
# The shipped crossfusor-ngsim's band on val, as recorded and with raw-level noise (the same 2,000
# windows as cal-band-val-*.json; its band was fitted on them, so this is close to in-sample)
for p in none noise:0.12; do
  $B $D --split val --samples 20 --perturb $p --models cv,crossfusor-ngsim --max-test-windows 2000 \
    --checkpoint crossfusor-ngsim=runs/cal-band-origin.pt --json $R/band-origin-val-${p/:/}.json
done
# The control (2 annealed epochs without perturbations; train_all.sh) on the shipping rule's two views
for p in none noise:0.12; do
  $B $D --split val --samples 10 --perturb $p --models cv,ctl --checkpoint ctl=runs/crossfusor-ngsim-ctl.pt \
    --json $R/control-val-${p/:/}.json
done
# The band off the distribution it was fitted on: crossfusor-ngsim calibrated on US-101 val, the
# same with noisy copies (--also-perturbed), both sources with noisy copies (train_all.sh), scored
# on 2,000 val windows as recorded and with noise
cp runs/crossfusor-ngsim-aug.pt runs/cal-us101.pt
cp runs/crossfusor-ngsim-aug.pt runs/cal-us101-noisy.pt
C="python -m crossfusor.diffusion.calibration --data $U --samplers ddim10+mu --samples 20 --seed 0"
$C --checkpoint runs/cal-us101.pt
$C --checkpoint runs/cal-us101-noisy.pt --also-perturbed noise:0.12
for p in none noise:0.12; do
  $B $D --split val --samples 20 --perturb $p --models cv,shipped,us101,us101-noisy,both-noisy \
    --checkpoint shipped=runs/crossfusor-ngsim-aug.pt --checkpoint us101=runs/cal-us101.pt \
    --checkpoint us101-noisy=runs/cal-us101-noisy.pt --checkpoint both-noisy=runs/cal-both-noisy.pt \
    --max-test-windows 2000 --json $R/cal-val-${p/:/}.json
done
# The band with a floor per roughness bin (train_all.sh) on the same 2,000 val windows
for p in none noise:0.12; do
  $B $D --split val --samples 20 --perturb $p --models cv,shipped,band \
    --checkpoint shipped=runs/crossfusor-ngsim-aug.pt --checkpoint band=runs/cal-band.pt \
    --max-test-windows 2000 --json $R/cal-band-val-${p/:/}.json
done
# ... and on a perturbation it was not fitted to: a tracker's smoothing, with the band now shipped
$B $D --split val --samples 20 --perturb smooth:0.1 --models cv,crossfusor-ngsim --max-test-windows 2000 \
  --checkpoint crossfusor-ngsim=runs/cal-band.pt --json $R/cal-band-val-smooth0.1.json
# Training throughput, one process against two (torchrun, gloo; the same global batch):
# 1 epoch on 16,384 train windows of the platoons, samples/s from the JSON each prints
T="--data $U --data $I --epochs 1 --max-train-windows 16384 --val-windows 200 --no-calibration --seed 0 --no-progress"
for b in 64 256; do
  python train_predictor.py $T --batch-size $b --out runs/ddp-1.pt
  torchrun --standalone --nproc-per-node 2 train_predictor.py $T --batch-size $b --out runs/ddp-2.pt
done
# The env's speed: unwrapped, with forecasts in torch and on ONNX Runtime, and the network's floor
python benchmarks/env_speed.py --seed 0 --steps 300 --sampler-steps 1 --refresh 1,3 --runtime torch,onnx
# ... with crossfusor-ngsim (the ensemble of six), then the default again, one after the other
for p in crossfusor-ngsim crossfusor; do
  python benchmarks/env_speed.py --seed 0 --steps 300 --sampler-steps 1 --refresh 1,3 --runtime torch --predictor $p
done  # > env-speed-ngsim.txt, env-speed-default-beside-ngsim.txt
# The env's forecast band on the ego's own future, offline and recalibrated online (IDM ego)
python benchmarks/env_band.py --predictor crossfusor,crossfusor-ngsim --episodes 20 --seed 100 \
  --no-progress --json $R/env-band.json
# ACC on the fresh range, seeds 5000-5499, once per driver
for a in idm-lagged pretrained idm; do
  python -m agents.evaluate --agent $a --episodes 500 --seed 5000 --no-progress --json $R/acc-fresh-$a.json
done
# the controls: the shipped agent's recipe (agents/pretrained/acc-sac-crossfusor.json) without
# forecasts and with CV forecasts, seed 0, scored by their best_model.zip
for k in none cv; do
  python -m agents.train_acc --algo sac --forecast $k --timesteps 30000 --eval-every 5000 --eval-episodes 3 \
    --action-smoothing 0.6 --hard-starts 0.3 --speed-cap 25.0 --ttc-features --brake-headroom 1.5 \
    --reward w_impact=10 --demos 5000 --seed 0 --no-progress --out runs/acc-$k-s0
  python -m agents.evaluate --agent runs/acc-$k-s0/best_model.zip --episodes 500 --seed 5000 --no-progress \
    --json $R/acc-fresh-sac-$k.json
done
python benchmarks/acc_table.py $R/acc-fresh-*.json
# The MPC ACC on the same fresh range, once per leader future (weights chosen on development
# episodes 100-139: agents/mpc.py, MPCSettings; results/mpc-dev-tuning.json), and what a unit of
# forecast accuracy buys (the figure: benchmarks/results/mpc-value.png)
for f in constant-speed cv crossfusor scenario oracle; do
  python -m agents.evaluate --agent mpc:$f --episodes 500 --seed 5000 --no-progress --runtime onnx \
    --json $R/mpc-fresh-$f.json
done
python benchmarks/mpc_value.py $R/mpc-fresh-*.json $R/acc-fresh-idm-lagged.json $R/acc-fresh-pretrained.json \
  $R/acc-fresh-idm.json --figure $R/mpc-value.png
