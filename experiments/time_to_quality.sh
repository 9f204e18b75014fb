#!/usr/bin/env bash
# Time to quality (issue 56, item 4): ALGOS (default GAIL, EAIRL and SEAIRL) on Hopper from scratch (--init scratch
# --bc-weight 0: a random π, the paper's objective; the posterior is still pretrained) with LEARNER (default ppo),
# 25 demonstrations of the built-in SAC expert, STEPS (default 600k) environment steps, SEEDS (default 0 1 2),
# evaluation every EVAL_EVERY iterations (default 10: 20,480 PPO steps), 10 episodes, tuning positions. Two sessions
# in pairs (an odd one alone), one thread each, nothing else running.
# Resumable. Writes OUT.json / OUT.md (experiments/time_to_quality_summary.py): wall seconds and environment steps
# to the first evaluation >= 0.9 x the expert's demonstrated return.
#   bash experiments/time_to_quality.sh [WORKDIR] [OUT]
#   LEARNER=sac STEPS=150000 EVAL_EVERY=20 ALGOS=gail bash experiments/time_to_quality.sh runs/ttq_sac \
#       docs/results/time_to_quality_hopper_sac                       (20 SAC iterations of 8 x 32 = 5,120 steps)
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-runs/ttq}; OUT=${2:-docs/results/time_to_quality_hopper_ppo}
STEPS=${STEPS:-600000}; LEARNER=${LEARNER:-ppo}; EVAL_EVERY=${EVAL_EVERY:-10}
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p "$W"
[ -f "$W/demos.npz" ] || .venv/bin/seairl demos --suite hopper --episodes-per-scenario 25 --out "$W/demos.npz" > "$W/demos.log" 2>&1
run() {   # one session: new, or resumed where it stopped
  local algo=$1 seed=$2 name=$1-s$2
  if [ ! -f "$W/sessions/$name/config.json" ]; then
    .venv/bin/seairl train --algo $algo --suite hopper --learner $LEARNER --init scratch --bc-weight 0 --steps $STEPS \
        --eval-every $EVAL_EVERY --eval-episodes 10 --seed $seed --demos "$W/demos.npz" --sessions-dir "$W/sessions" --session $name > "$W/$name.log" 2>&1
  elif ! grep -q finished "$W/sessions/$name/status.json" 2>/dev/null; then
    .venv/bin/seairl train --resume "$W/sessions/$name" >> "$W/$name.log" 2>&1
  fi
}
jobs=()
for seed in ${SEEDS:-0 1 2}; do for algo in ${ALGOS:-gail eairl seairl}; do jobs+=("$algo $seed"); done; done
for ((i = 0; i < ${#jobs[@]}; i += 2)); do
  run ${jobs[i]} & pid=$!
  [ $((i + 1)) -lt ${#jobs[@]} ] && run ${jobs[i+1]}
  wait $pid                             # (set -e: a failed session stops the study)
done
.venv/bin/python experiments/time_to_quality_summary.py "$W" "$OUT" 0.9 "$LEARNER"
