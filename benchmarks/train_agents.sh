#!/usr/bin/env bash
# The ACC agents behind RESULTS.md section 11: SAC, 15,000 steps, 3 training seeds for
# each forecast kind, evaluated every 5,000 steps on 3 episodes (best kept). Two lanes,
# one per core: LANE=a (no forecast, cv) and LANE=b (crossfusor).
set -euo pipefail
T="python -m agents.train_acc --algo sac --timesteps 15000 --eval-every 5000 --no-progress"
run() { $T --forecast "$1" --seed "$2" --eval-episodes "${3:-3}" --out "runs/acc/$1-s$2" > "runs/acc/$1-s$2.log" 2>&1; }
mkdir -p runs/acc
if [ "${LANE:-a}" = a ]; then
  for s in 0 1 2; do
    [ -f "runs/acc/none-s$s/final_model.zip" ] || run none "$s"
    [ -f "runs/acc/cv-s$s/final_model.zip" ] || run cv "$s"
  done
else
  for s in 0 1 2; do [ -f "runs/acc/crossfusor-s$s/final_model.zip" ] || run crossfusor "$s"; done
fi
