#!/usr/bin/env bash
# The benchmark runs behind benchmarks/RESULTS.md (after benchmarks/train_all.sh).
set -euo pipefail
D="--data ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt --data ../shared/data/ngsim/i80-pairs"
B="python -m crossfusor.benchmark $D --seed 0 --no-progress"
# The NGSIM-platoon ensemble that was `crossfusor-ngsim` in sessions 12-13 (section 2); since
# session 13 that name is the pair-trained ensemble (section 17), so the steps below name it.
OLD=crossfusor/pretrained/crossfusor-ngsim.pt+runs/shipped-recipe-s1.pt+runs/shipped-recipe-s2.pt+runs/shipped-recipe-s3.pt
# 1. honest protocol: every model, platoon split, full test set. Since session 12 the
#    NGSIM-only forecaster is the four-seed ensemble (crossfusor-ngsim); its seed 0 alone,
#    crossfusor-ngsim-s0, is what session 2 ran as "crossfusor" into benchmarks/test.json.
$B --split test --models cv,kf,ca,idm,lstm,regressor,regressor-ens4,crossfusor-ngsim-s0,crossfusor-ngsim --samples 10 \
   --checkpoint regressor=runs/regressor.pt --checkpoint crossfusor-ngsim=$OLD \
   --checkpoint regressor-ens4=runs/regressor.pt+runs/regressor-s1.pt+runs/regressor-s2.pt+runs/regressor-s3.pt \
   --json benchmarks/test-ens4.json --plot benchmarks/test-ens4.png
# Steps 2-3 ran when `crossfusor` was the NGSIM-only seed-0 checkpoint; to rerun them as
# recorded, add --checkpoint crossfusor=crossfusor/pretrained/crossfusor-ngsim.pt
# 2. samplers on the same weights (subset: 200-step sampling is slow on CPU); run once
#    before the spread calibration (samplers-uncalibrated.json) and once after (samplers.json)
$B --split test --models cv,idm,crossfusor:ddpm,crossfusor:ddim10,crossfusor:ddim5,crossfusor:ddim2,crossfusor:ddim1 \
   --samples 10 --max-test-windows 500 --json benchmarks/samplers.json
# 3. the ablations of the paper's Table III plus the regressor, honest protocol
$B --split test --models cv,crossfusor,no_noise_scaling,no_history_encoding,no_cross_attention,regressor \
   --samples 10 --checkpoint regressor=runs/regressor.pt \
   --checkpoint no_noise_scaling=runs/abl-no-noise-scaling.pt \
   --checkpoint no_history_encoding=runs/abl-no-history-encoding.pt \
   --checkpoint no_cross_attention=runs/abl-no-cross-attention.pt --json benchmarks/ablations.json
# 4. the paper's (leaky) protocol, like for like with its table
$B --split paper --models cv,kf,ca,idm,lstm,crossfusor --samples 10 \
   --checkpoint crossfusor=runs/crossfusor-paper.pt --json benchmarks/paper.json
# 6-7. the default checkpoint (NGSIM + rollouts) against the NGSIM-only one, on the NGSIM
#    test split and on held-out rollouts (runs/rollouts-heldout.npz: collect_platoons
#    --episodes 10 --seed 1000). Run before the default switched: today, pass
#    --models crossfusor-ngsim,crossfusor for the same comparison.
$B --split test --models cv,idm,crossfusor,crossfusor_mixed --samples 10 \
   --checkpoint crossfusor_mixed=runs/crossfusor-mixed.pt --json benchmarks/mixed-ngsim-test.json
python -m crossfusor.benchmark --data runs/rollouts-heldout.npz --split all --seed 0 --no-progress \
   --models cv,ca,crossfusor,crossfusor_mixed --checkpoint crossfusor_mixed=runs/crossfusor-mixed.pt \
   --samples 10 --max-test-windows 3000 --json benchmarks/mixed-rollouts-heldout.json
# 8. session 11 (RESULTS.md sections 14-15): the leader's future as an oracle; the seeds
python benchmarks/leader_oracle.py --seed 0 --learned --epochs 10 --no-progress --json benchmarks/leader-oracle.json
$B --split test --models cv,crossfusor-ngsim,cos-ema-s0,cos-ema-s1,cos-ema-ens --samples 10 --max-test-windows 3000 \
   --checkpoint crossfusor-ngsim=crossfusor/pretrained/crossfusor-ngsim.pt \
   --checkpoint cos-ema-s0=runs/cos-ema-s0.pt --checkpoint cos-ema-s1=runs/cos-ema-s1.pt \
   --checkpoint cos-ema-ens=runs/cos-ema-s0.pt+runs/cos-ema-s1.pt --json benchmarks/cos-ema-test3000.json
$B --split test --models cv,regressor-cos-ema --checkpoint regressor-cos-ema=runs/regressor-cos-ema.pt \
   --samples 10 --max-test-windows 3000 --json benchmarks/regressor-cos-ema-test3000.json
$B --split test --models cv,shipped-recipe-s1 --checkpoint shipped-recipe-s1=runs/shipped-recipe-s1.pt \
   --samples 10 --max-test-windows 3000 --json benchmarks/shipped-recipe-s1-test3000.json
$B --split test --models cv,shipped-recipe-s2,shipped-recipe-s3 --checkpoint shipped-recipe-s2=runs/shipped-recipe-s2.pt \
   --checkpoint shipped-recipe-s3=runs/shipped-recipe-s3.pt --samples 10 --max-test-windows 3000 \
   --json benchmarks/shipped-recipe-s23-test3000.json
$B --split test --models cv,shipped-recipe-ens4 --samples 10 --max-test-windows 3000 \
   --checkpoint shipped-recipe-ens4=crossfusor/pretrained/crossfusor-ngsim.pt+runs/shipped-recipe-s1.pt+runs/shipped-recipe-s2.pt+runs/shipped-recipe-s3.pt \
   --json benchmarks/shipped-recipe-ens4-test3000.json
# 9. session 12 (RESULTS.md 2, 11.11, 16): the rollout mixes on NGSIM and on held-out rollouts,
#    what the agent sees with each, and how much braking each source holds
$B --split test --models cv,crossfusor,mixed-more,mixed-brake --samples 10 --max-test-windows 3000 \
   --checkpoint mixed-more=runs/crossfusor-mixed-more.pt --checkpoint mixed-brake=runs/crossfusor-mixed-brake.pt \
   --json benchmarks/mixed-rollout-mix-test3000.json
for h in heldout heldout-brake; do
  python -m crossfusor.benchmark --data runs/rollouts-$h.npz --split all --seed 0 --no-progress \
    --models cv,ca,crossfusor,mixed-more,mixed-brake --checkpoint mixed-more=runs/crossfusor-mixed-more.pt \
    --checkpoint mixed-brake=runs/crossfusor-mixed-brake.pt --samples 10 --max-test-windows 3000 \
    --json benchmarks/mixed-rollout-mix-$h.json
done
python benchmarks/gap_forecast.py --episodes 10 --seed 200 --no-progress --json benchmarks/acc-shipped/gap-forecast.json
for k in more brake; do
  python benchmarks/gap_forecast.py --episodes 10 --seed 200 --kinds crossfusor,crossfusor-leader \
    --predictor runs/crossfusor-mixed-$k.pt --no-progress --json benchmarks/acc-shipped/gap-forecast-mixed-$k.json
done
python benchmarks/braking_share.py ../shared/data/ngsim/us101-0750am-0805am-first65535rows.txt \
  ../shared/data/ngsim/i80-pairs runs/rollouts-train.npz runs/rollouts-more.npz runs/rollouts-brake.npz \
  runs/rollouts-heldout.npz runs/rollouts-heldout-brake.npz --json benchmarks/braking-share.json
# 10. session 12 (RESULTS.md 16): ensembles of the first k seeds of the shipped recipe
P=crossfusor/pretrained
$B --split test --models cv,ens2,ens3,crossfusor-ngsim --samples 10 --max-test-windows 3000 \
   --checkpoint crossfusor-ngsim=$OLD \
   --checkpoint ens2=$P/crossfusor-ngsim.pt+runs/shipped-recipe-s1.pt \
   --checkpoint ens3=$P/crossfusor-ngsim.pt+runs/shipped-recipe-s1.pt+runs/shipped-recipe-s2.pt \
   --json benchmarks/ensemble-size-a-test3000.json
$B --split test --models cv,shipped-recipe-s4,shipped-recipe-s5,ens5,ens6 --samples 10 --max-test-windows 3000 \
   --checkpoint shipped-recipe-s4=runs/shipped-recipe-s4.pt --checkpoint shipped-recipe-s5=runs/shipped-recipe-s5.pt \
   --checkpoint ens5=$P/crossfusor-ngsim.pt+runs/shipped-recipe-s1.pt+runs/shipped-recipe-s2.pt+runs/shipped-recipe-s3.pt+runs/shipped-recipe-s4.pt \
   --checkpoint ens6=$P/crossfusor-ngsim.pt+runs/shipped-recipe-s1.pt+runs/shipped-recipe-s2.pt+runs/shipped-recipe-s3.pt+runs/shipped-recipe-s4.pt+runs/shipped-recipe-s5.pt \
   --json benchmarks/ensemble-size-b-test3000.json
# 11. session 13 (RESULTS.md 17): the I-80 pairs as training data (train_all.sh's session-13 lines).
#     The ensembles are scored on the val part first (the shipping rule) and then on test.
$B --split test --models cv,regressor,regressor-s1,regressor-s2,regressor-s3,regressor-pairs,crossfusor-ngsim-s0,crossfusor-pairs \
   --samples 10 --checkpoint regressor=runs/regressor.pt --checkpoint regressor-s1=runs/regressor-s1.pt \
   --checkpoint regressor-s2=runs/regressor-s2.pt --checkpoint regressor-s3=runs/regressor-s3.pt \
   --checkpoint regressor-pairs=runs/regressor-pairs.pt --checkpoint crossfusor-pairs=runs/crossfusor-pairs.pt \
   --json benchmarks/pairs-test.json
E=runs/crossfusor-pairs.pt+runs/crossfusor-pairs-s1.pt+runs/crossfusor-pairs-s2.pt+runs/crossfusor-pairs-s3.pt
for split in val test; do
  $B --split $split --models cv,crossfusor-ngsim,crossfusor-pairs-ens4 --samples 10 \
     --checkpoint crossfusor-ngsim=$OLD --checkpoint crossfusor-pairs-ens4=$E --json benchmarks/pairs-ens-$split.json
done
$B --split test --models cv,regressor-ens2,regressor-pairs-s1,regressor-pairs-ens2 \
   --checkpoint regressor-ens2=runs/regressor.pt+runs/regressor-s1.pt --checkpoint regressor-pairs-s1=runs/regressor-pairs-s1.pt \
   --checkpoint regressor-pairs-ens2=runs/regressor-pairs.pt+runs/regressor-pairs-s1.pt --json benchmarks/pairs-regressor-test.json
python -m crossfusor.benchmark --data runs/rollouts-heldout.npz --split all --seed 0 --no-progress \
   --models cv,crossfusor-ngsim-s0,crossfusor-pairs-ens4,crossfusor --checkpoint crossfusor-pairs-ens4=$E \
   --samples 10 --max-test-windows 3000 --json benchmarks/pairs-rollouts-heldout.json
$B --split test --models cv,regressor-ens4,regressor-pairs-s2,regressor-pairs-s3,regressor-pairs-ens4 \
   --checkpoint regressor-ens4=runs/regressor.pt+runs/regressor-s1.pt+runs/regressor-s2.pt+runs/regressor-s3.pt \
   --checkpoint regressor-pairs-s2=runs/regressor-pairs-s2.pt --checkpoint regressor-pairs-s3=runs/regressor-pairs-s3.pt \
   --checkpoint regressor-pairs-ens4=runs/regressor-pairs.pt+runs/regressor-pairs-s1.pt+runs/regressor-pairs-s2.pt+runs/regressor-pairs-s3.pt \
   --json benchmarks/pairs-regressor4-test.json
# 12. session 14 (RESULTS.md 18): the US-101 leader-study runs as training data too
#     (train_all.sh's session-14 lines). `crossfusor-ngsim` was section 17's ensemble ($E)
#     until this section, so it is named here; the new one ships since.
$B --split val --samples 10 --models cv,regressor-pairs,regressor-pairs-us,crossfusor-pairs,crossfusor-pairs-us \
   --checkpoint regressor-pairs=runs/regressor-pairs.pt --checkpoint regressor-pairs-us=runs/regressor-pairs-us.pt \
   --checkpoint crossfusor-pairs=runs/crossfusor-pairs.pt --checkpoint crossfusor-pairs-us=runs/crossfusor-pairs-us.pt \
   --json benchmarks/pairs-us-s0-val.json
E14=runs/crossfusor-pairs-us.pt+runs/crossfusor-pairs-us-s1.pt+runs/crossfusor-pairs-us-s2.pt+runs/crossfusor-pairs-us-s3.pt
for split in val test; do
  $B --split $split --models cv,crossfusor-ngsim,crossfusor-pairs-us-ens4 --samples 10 \
     --checkpoint crossfusor-ngsim=$E --checkpoint crossfusor-pairs-us-ens4=$E14 --json benchmarks/pairs-us-ens-$split.json
done
R0=runs/regressor.pt+runs/regressor-s1.pt+runs/regressor-s2.pt+runs/regressor-s3.pt
R=runs/regressor-pairs.pt+runs/regressor-pairs-s1.pt+runs/regressor-pairs-s2.pt+runs/regressor-pairs-s3.pt
python benchmarks/vehicle_overlap.py --models cv,ca,idm,regressor-ens4,regressor-pairs-ens4,crossfusor-ngsim \
   --checkpoint regressor-ens4=$R0 --checkpoint regressor-pairs-ens4=$R --checkpoint crossfusor-ngsim=$E \
   --seed 0 --json benchmarks/vehicle-overlap.json
# 13. session 15 (RESULTS.md 19): the four session-14 members continued for 2 annealed epochs
#     (train_all.sh's session-15 lines); they ship as crossfusor-ngsim since, so the
#     session-14 members are named here ($E14)
E15=runs/crossfusor-pairs-us-ft.pt+runs/crossfusor-pairs-us-ft-s1.pt+runs/crossfusor-pairs-us-ft-s2.pt+runs/crossfusor-pairs-us-ft-s3.pt
for split in val test; do
  $B --split $split --models cv,crossfusor-ngsim,crossfusor-ft-ens4 --samples 10 \
     --checkpoint crossfusor-ngsim=$E14 --checkpoint crossfusor-ft-ens4=$E15 --json benchmarks/ft-ens-$split.json
done
for split in val test; do
  $B --split $split --samples 10 --models cv,regressor-pairs-us,regressor-pairs-us-ft,crossfusor-pairs-us,crossfusor-pairs-us-ft \
     --checkpoint regressor-pairs-us=runs/regressor-pairs-us.pt --checkpoint regressor-pairs-us-ft=runs/regressor-pairs-us-ft.pt \
     --checkpoint crossfusor-pairs-us=runs/crossfusor-pairs-us.pt --checkpoint crossfusor-pairs-us-ft=runs/crossfusor-pairs-us-ft.pt \
     --json benchmarks/ft-s0-$split.json
done
$B --split val --samples 10 --models cv,crossfusor-pairs-us-ft,crossfusor-pairs-us-ft4 \
   --checkpoint crossfusor-pairs-us-ft=runs/crossfusor-pairs-us-ft.pt --checkpoint crossfusor-pairs-us-ft4=runs/crossfusor-pairs-us-ft4.pt \
   --json benchmarks/ft4-s0-val.json
# 14. session 16 (RESULTS.md 20): the regressor's four seeds by the session-14 recipe, before and
#     after the same 2 annealed epochs (train_all.sh's session-16 lines), beside every baseline;
#     then the shipped crossfusor-ngsim with its samples centred on the prior mean (its default
#     since) against the same samples on their own mean (+samples), and 40 samples on their own mean
RU=runs/regressor-pairs-us.pt+runs/regressor-pairs-us-s1.pt+runs/regressor-pairs-us-s2.pt+runs/regressor-pairs-us-s3.pt
RF=runs/regressor-pairs-us-ft.pt+runs/regressor-pairs-us-ft-s1.pt+runs/regressor-pairs-us-ft-s2.pt+runs/regressor-pairs-us-ft-s3.pt
$B --split val --models cv,regressor-pairs-ens4,regressor-pairs-us-ens4,regressor-pairs-us-ft-ens4,crossfusor-ngsim --samples 10 \
   --checkpoint regressor-pairs-ens4=$R --checkpoint regressor-pairs-us-ens4=$RU --checkpoint regressor-pairs-us-ft-ens4=$RF \
   --checkpoint crossfusor-ngsim=$E15 --json benchmarks/reg-ft-val.json
$B --split test --models cv,kf,ca,idm,lstm,regressor-pairs-ens4,regressor-pairs-us-ens4,regressor-pairs-us-ft-ens4,crossfusor-ngsim \
   --samples 10 --checkpoint regressor-pairs-ens4=$R --checkpoint regressor-pairs-us-ens4=$RU \
   --checkpoint regressor-pairs-us-ft-ens4=$RF --checkpoint crossfusor-ngsim=$E15 \
   --json benchmarks/headline-test.json --plot benchmarks/headline-test.png
$B --split val --models cv,regressor-pairs-us-ft-ens4,crossfusor-ngsim:ddim10+samples,crossfusor-ngsim --samples 10 \
   --checkpoint regressor-pairs-us-ft-ens4=$RF --json benchmarks/mu-val.json
$B --split test --models cv,kf,ca,idm,lstm,regressor-pairs-us-ft-ens4,crossfusor-ngsim:ddim10+samples,crossfusor-ngsim \
   --samples 10 --checkpoint regressor-pairs-us-ft-ens4=$RF --json benchmarks/mu-test.json --plot benchmarks/mu-test.png
$B --split val --models cv,crossfusor-ngsim:ddim10+samples --samples 40 --json benchmarks/s40-val.json
$B --split paper --models cv,kf,ca,idm,lstm,crossfusor-cos,crossfusor-cos:ddim10+mu --samples 10 \
   --checkpoint crossfusor-cos=runs/crossfusor-paper-cos.pt --json benchmarks/paper-cos.json
