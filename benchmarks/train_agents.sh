#!/usr/bin/env bash
# ACC agents by the recipes tried for the shipped one: SAC (64-64 nets), STEPS steps (default
# 30,000), 3 training seeds for each forecast kind,
# evaluated every 5,000 steps on the same 3 episodes (SameTrafficEvalCallback, seeds
# from 10,000 + training seed), the best kept as best_model.zip and scored on 10
# held-out episodes (seeds 100-109, the same traffic for every driver) into
# benchmarks/acc-STEPS/KIND-sSEED.json (benchmarks/acc/ for the 10,000-step runs).
# Two lanes, one per core: LANE=a (no forecast, cv) and LANE=b (crossfusor, the
# default NGSIM + rollouts checkpoint; FORECAST=crossfusor-ngsim for the NGSIM-only
# one); LANE=idm scores the IDM ego. LAG=S trains and scores every driver with the
# actuator lag S (train_acc --action-smoothing S) into
# runs/acc-STEPS-lagS and benchmarks/acc-STEPS-lagS. HARD=P starts a share P of the
# training episodes in a jam, a jam with the lane empty ahead, or close behind a braking
# leader (train_acc --hard-starts P) into ...-hardP. CAP=V gives every driver
# the ACC set speed V m/s, in training and scoring (train_acc --speed-cap V)
# into ...-capV. TTC=1 adds time headway and inverse TTC to every agent's observation
# (train_acc --ttc-features) into ...-ttc. IMPACT=W trains with a crash
# costing W more per 10 m/s of closing speed (train_acc --reward w_impact=W)
# into ...-impactW. MIX=J,O,C sets the odds of the jam, open and close hard starts
# (train_acc --hard-start-mix; default equal) into ...-mixJ-O-C. DEMOS=N puts N steps of
# the IDM ego in emergency starts into the replay buffer first (train_acc --demos N) into ...-demosN.
# HEADROOM=H maps the action onto
# [-6 - H, 3] m/s^2, braking still limited at -6 (train_acc --brake-headroom H) into ...-headroomH.
# LEADER=1 makes the forecast agents' gap row from a forecast of the leader too
# (train_acc --forecast-leader) into ...-leader (lane b only). EVAL_EPISODES (default 3) is the training-time
# evaluation's episode count. SEEDS (default "0 1 2") and, for lane a, KINDS (default
# "none cv") pick a part of a lane, so that a round can be spread over the cores in
# another order. A step is skipped when its output exists.
set -euo pipefail
STEPS="${STEPS:-30000}"
FORECAST="${FORECAST:-crossfusor}"
LAG="${LAG:-0}"
HARD="${HARD:-0}"
CAP="${CAP:-}"
TTC="${TTC:-}"
IMPACT="${IMPACT:-}"
MIX="${MIX:-}"
DEMOS="${DEMOS:-}"
HEADROOM="${HEADROOM:-}"
LEADER="${LEADER:-}"
EVAL_EPISODES="${EVAL_EPISODES:-3}"
SEEDS="${SEEDS:-0 1 2}"
KINDS="${KINDS:-none cv}"
if [ "$STEPS" = 10000 ]; then RUNS=runs/acc; RES=benchmarks/acc; else RUNS="runs/acc-$STEPS"; RES="benchmarks/acc-$STEPS"; fi
if [ "$LAG" != 0 ]; then RUNS="$RUNS-lag$LAG"; RES="$RES-lag$LAG"; fi
if [ "$HARD" != 0 ]; then RUNS="$RUNS-hard$HARD"; RES="$RES-hard$HARD"; fi
if [ -n "$CAP" ]; then RUNS="$RUNS-cap$CAP"; RES="$RES-cap$CAP"; fi
if [ -n "$TTC" ]; then RUNS="$RUNS-ttc"; RES="$RES-ttc"; fi
if [ -n "$IMPACT" ]; then RUNS="$RUNS-impact$IMPACT"; RES="$RES-impact$IMPACT"; fi
if [ -n "$MIX" ]; then RUNS="$RUNS-mix${MIX//,/-}"; RES="$RES-mix${MIX//,/-}"; fi
if [ -n "$DEMOS" ]; then RUNS="$RUNS-demos$DEMOS"; RES="$RES-demos$DEMOS"; fi
if [ -n "$HEADROOM" ]; then RUNS="$RUNS-headroom$HEADROOM"; RES="$RES-headroom$HEADROOM"; fi
if [ -n "$LEADER" ]; then RUNS="$RUNS-leader"; RES="$RES-leader"; fi
T="python -m agents.train_acc --algo sac --timesteps $STEPS --eval-every 5000 --action-smoothing $LAG --hard-starts $HARD ${CAP:+--speed-cap $CAP} ${TTC:+--ttc-features} ${IMPACT:+--reward w_impact=$IMPACT} ${MIX:+--hard-start-mix $MIX} ${DEMOS:+--demos $DEMOS} ${HEADROOM:+--brake-headroom $HEADROOM} --no-progress"
if [ -n "$LEADER" ] && [ "${LANE:-a}" != b ]; then echo "LEADER=1 is for lane b (forecast agents)" >&2; exit 2; fi
TB="$T ${LEADER:+--forecast-leader}"
E="python -m agents.evaluate --episodes 10 --seed 100 --no-progress"
run() {
  local out="$RUNS/$1-s$2"
  [ -f "$out/done" ] || { ${3:-$T} --forecast "$1" --seed "$2" --eval-episodes "$EVAL_EPISODES" --out "$out" > "$out.log" 2>&1; touch "$out/done"; }
  [ -f "$RES/$1-s$2.json" ] || $E --agent "$out/best_model.zip" --json "$RES/$1-s$2.json" > "$out-eval.log" 2>&1
}
mkdir -p "$RUNS" "$RES"
case "${LANE:-a}" in
  a) for s in $SEEDS; do for k in $KINDS; do run "$k" "$s"; done; done ;;
  b) for s in $SEEDS; do run "$FORECAST" "$s" "$TB"; done ;;
  idm) $E --agent idm --action-smoothing "$LAG" ${CAP:+--speed-cap "$CAP"} --json "$RES/idm.json" ;;
esac
