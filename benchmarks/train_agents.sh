#!/usr/bin/env bash
# The ACC agents behind RESULTS.md section 11: SAC (64-64 nets), 10,000 steps, 3 training
# seeds for each forecast kind, evaluated at 5,000 and 10,000 steps on the same 3
# episodes (SameTrafficEvalCallback, seeds from 10,000 + training seed), the better
# kept as best_model.zip and scored on 10 held-out episodes (seeds 100-109, the same
# traffic for every driver) into benchmarks/acc/KIND-sSEED.json. Two lanes, one
# per core: LANE=a (no forecast, cv) and LANE=b (crossfusor); LANE=idm scores the IDM ego.
# A step is skipped when its output exists.
set -euo pipefail
T="python -m agents.train_acc --algo sac --timesteps 10000 --eval-every 5000 --no-progress"
E="python -m agents.evaluate --episodes 10 --seed 100 --no-progress"
run() {
  local out="runs/acc/$1-s$2"
  [ -f "$out/done" ] || { $T --forecast "$1" --seed "$2" --eval-episodes 3 --out "$out" > "$out.log" 2>&1; touch "$out/done"; }
  [ -f "benchmarks/acc/$1-s$2.json" ] || $E --agent "$out/best_model.zip" --json "benchmarks/acc/$1-s$2.json" > "$out-eval.log" 2>&1
}
mkdir -p runs/acc benchmarks/acc
case "${LANE:-a}" in
  a) for s in 0 1 2; do run none "$s"; run cv "$s"; done ;;
  b) for s in 0 1 2; do run crossfusor "$s"; done ;;
  idm) $E --agent idm --json benchmarks/acc/idm.json ;;
esac
