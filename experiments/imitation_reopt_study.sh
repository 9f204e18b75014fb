#!/usr/bin/env bash
# The imitation checkpoint's reward on new seeds (issue 50, lever (c)): the rule — the first checkpoint at or after
# the first in-training evaluation at 0.9 x the demonstrations' return (`--checkpoint imitation`) — was fixed before
# these runs, from seeds 0-2 (runs/ttq), where a fixed checkpoint 100 gave SEAIRL 0.99 +- 0.07 of the oracle.
# Here: EAIRL and SEAIRL from scratch on Hopper (experiments/time_to_quality.sh's recipe) with SEEDS (default 3 4 5),
# then per session a PPO policy from scratch for 500k steps on the frozen reward at the imitation checkpoint, the
# oracle, the final checkpoint's reward and checkpoint 100's (the earlier fixed choice, replicated), each algorithm's
# runs one at a time, the two algorithms side by side. Resumable (every stage keeps what it finished).
#   bash experiments/imitation_reopt_study.sh [WORKDIR] [OUT_PREFIX]
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-runs/ttq2}; P=${2:-docs/results/reopt_hopper_scratch_nobc}
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
SEEDS=${SEEDS:-3 4 5}; export SEEDS
ALGOS="eairl seairl" bash experiments/time_to_quality.sh "$W" docs/results/time_to_quality_hopper_ppo_s${SEEDS// /}
for a in eairl seairl; do
  mkdir -p "$W/reopt/$a"
  for s in $SEEDS; do ln -sfn "$(realpath "$W/sessions/$a-s$s")" "$W/reopt/$a/$a-s$s"; done
  for s in $SEEDS; do .venv/bin/seairl reward-check "$W/sessions/$a-s$s" --checkpoint imitation > /dev/null 2>&1 || true
                     .venv/bin/seairl reward-check "$W/sessions/$a-s$s" > /dev/null 2>&1 || true; done
done
one() {   # one algorithm's re-optimisations, in order of importance
  local a=$1 d=$W/reopt/$1 o=${P}_$1_ppo500k_s${SEEDS// /}
  STEPS=500000 LEARNER=ppo CHECKPOINT=imitation REWARDS=learned ORACLE_FROM=$d bash experiments/reopt_study.sh ${o}_imitation $d || true
  STEPS=500000 LEARNER=ppo REWARDS=env bash experiments/reopt_study.sh ${o}_oracle $d || true
  STEPS=500000 LEARNER=ppo CHECKPOINT=imitation REWARDS=learned ORACLE_FROM=$d bash experiments/reopt_study.sh ${o}_imitation $d
  STEPS=500000 LEARNER=ppo REWARDS=learned ORACLE_FROM=$d bash experiments/reopt_study.sh ${o} $d
  STEPS=500000 LEARNER=ppo CHECKPOINT=ckpt-000100.pt REWARDS=learned ORACLE_FROM=$d bash experiments/reopt_study.sh ${o}_ckpt100 $d
}
one eairl > "$W/reopt_eairl.log" 2>&1 &
one seairl > "$W/reopt_seairl.log" 2>&1
wait
