#!/usr/bin/env bash
# Few-demonstration adaptation (issue 53) on ML5's five transfer scenarios. For every seed of the phase-1 sessions
# in PHASE1 (named <algo>-s<seed>: experiments/adapt_phase1.py makes them, the small grid's ML5 cell) and every k in KS:
#   adapt-<algo>-k<k>-s<seed>    seairl train --start-from PHASE1/<algo>-s<seed> on k demonstrations per transfer
#                                scenario (its networks, normaliser and σ as the start; Q frozen, c from its Q)
#   scratch-<algo>-k<k>-s<seed>  the same preset from its own pretraining on the same k demonstrations (SCRATCH)
#   PHASE1/seairl-s<seed>/transfer/oracle-adapt-<STEPS/1000>k
#                                seairl transfer --reward env: the environment's reward from the SEAIRL phase-1
#                                start, same learner (PPO) and budget (k does not enter; run once per seed)
# The demonstrations are drawn at seed 400 (+ 1,000 × scenario + episode), apart from every evaluation's positions.
# In-training evaluations use the sessions' own positions; the final checkpoint is then evaluated on the transfer
# evaluation positions (2,000,000 +, never used for a choice). Resumable: finished runs are kept (whatever STEPS they
# ran: use a new WORKDIR for another budget), an unfinished one is resumed, a half-made oracle run redone.
# Summary: python experiments/adapt_summary.py WORKDIR PHASE1 OUT.
# STEPS is the budget of every run: default 40,000, the small budget's ML5 transfer_steps (fixed before any run; to
# choose another, look at tuning positions (5,000,000 +), never at these results). ORACLE=0 skips the oracle runs
# (two instances at once, e.g. KS=1 and KS=5: let one of them run the oracles).
#   STEPS=40000 KS="1 5" ADAPT="gail digail eairl seairl" SCRATCH="bc gail seairl" \
#       bash experiments/adapt_study.sh WORKDIR PHASE1
set -euo pipefail
cd "$(dirname "$0")/.."
W=$1; PHASE1=$2
STEPS=${STEPS:-40000}; KS=${KS:-1 5}; ADAPT=${ADAPT:-gail digail eairl seairl}; SCRATCH=${SCRATCH:-bc gail seairl}
SEEDS=${SEEDS:-0 1 2}; EPISODES=${EPISODES:-10}
CURVE=(--eval-every ${EVAL_EVERY:-4} --eval-episodes ${EVAL_EPISODES:-3})   # in-training evaluations: the curves
SCN=$(.venv/bin/python -c "from seairl.envs import get_suite; print(' '.join(get_suite('ml5').transfer_scenarios))")
mkdir -p "$W/sessions"
RECIPE="STEPS=$STEPS KS=$KS ADAPT=$ADAPT SCRATCH=$SCRATCH SEEDS=$SEEDS PHASE1=$PHASE1"
grep -qxF "$RECIPE" "$W/recipe.txt" 2>/dev/null || echo "$RECIPE" >> "$W/recipe.txt"
finish() {        # the final checkpoint and the start (iteration 0) on the transfer evaluation positions, once
  [ -f "$1/eval/final.json" ] || .venv/bin/seairl eval "$1" --episodes $EPISODES --seed 2000000 --name final >> "$1.log" 2>&1
  [ -f "$1/eval/start.json" ] || .venv/bin/seairl eval "$1" --checkpoint ckpt-000000.pt --episodes $EPISODES \
      --seed 2000000 --name start >> "$1.log" 2>&1
}
timed() {         # timed NAME CMD...: runs CMD, appends "NAME seconds" to $W/seconds.txt
  local name=$1; shift; local t0; t0=$(date +%s.%N)
  "$@"
  echo "$name $(echo "$(date +%s.%N) - $t0" | bc)" >> "$W/seconds.txt"
}
for k in $KS; do
  [ -f "$W/demos-k$k.npz" ] || .venv/bin/seairl demos --suite ml5 --scenario $SCN --episodes-per-scenario $k \
      --seed 400 --out "$W/demos-k$k.npz"
  for seed in $SEEDS; do
    for algo in $ADAPT; do
      name=adapt-$algo-k$k-s$seed
      if [ -f "$W/sessions/$name/config.json" ] && ! grep -q finished "$W/sessions/$name/status.json" 2>/dev/null; then
        timed $name .venv/bin/seairl train --resume "$W/sessions/$name" >> "$W/sessions/$name.log" 2>&1
      elif [ ! -f "$W/sessions/$name/config.json" ]; then
        timed $name .venv/bin/seairl train --algo $algo --suite ml5 --scenarios $SCN --steps $STEPS --seed $seed \
            "${CURVE[@]}" --demos "$W/demos-k$k.npz" --start-from "$PHASE1/$algo-s$seed" --sessions-dir "$W/sessions" \
            --session $name > "$W/sessions/$name.log" 2>&1
      fi
      finish "$W/sessions/$name"
    done
    for algo in $SCRATCH; do
      name=scratch-$algo-k$k-s$seed
      steps=$STEPS; [ $algo = bc ] && steps=0
      if [ -f "$W/sessions/$name/config.json" ] && ! grep -q finished "$W/sessions/$name/status.json" 2>/dev/null; then
        timed $name .venv/bin/seairl train --resume "$W/sessions/$name" >> "$W/sessions/$name.log" 2>&1
      elif [ ! -f "$W/sessions/$name/config.json" ]; then
        timed $name .venv/bin/seairl train --algo $algo --suite ml5 --scenarios $SCN --steps $steps --seed $seed \
            "${CURVE[@]}" --demos "$W/demos-k$k.npz" --sessions-dir "$W/sessions" --session $name > "$W/sessions/$name.log" 2>&1
      fi
      finish "$W/sessions/$name"
    done
  done
done
[ "${ORACLE:-1}" = 1 ] || { echo "done (ORACLE=0: no oracle runs)"; exit 0; }
for seed in $SEEDS; do
  s="$PHASE1/seairl-s$seed"; name=oracle-adapt-$((STEPS / 1000))k
  redo=(); [ -d "$s/transfer/$name" ] && redo=(--overwrite)      # a half-made run (no run.json) goes to .trash/
  [ -f "$s/transfer/$name/run.json" ] || timed oracle-s$seed .venv/bin/seairl transfer "$s" --reward env --init phase1 --steps $STEPS \
      --eval-every ${EVAL_EVERY:-4} --eval-episodes $EPISODES --name $name "${redo[@]}" > "$W/oracle-s$seed.log" 2>&1
done
echo "done: sessions in $W/sessions, oracle runs in $PHASE1/seairl-s*/transfer/oracle-adapt-*"
