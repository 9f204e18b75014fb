#!/usr/bin/env bash
# Does the default recipe keep its start at a longer budget? (issue 50, last Done-when item): GAIL and SEAIRL on
# Hopper from 25 demonstrations of the built-in SAC expert, STEPS (default 500k) adversarial steps, SEEDS (default
# 0 1 2), every other option at its default; in-training evaluation every 25 iterations, 10 episodes, tuning
# positions. Two sessions at a time. Resumable (a finished session is kept, an unfinished one resumed). Writes
# OUT.json / OUT.md (experiments/keep_start_summary.py): start (iteration 0), end (final checkpoint), end / start.
# SB3=MODEL.zip takes the 25 demonstrations from a Stable-Baselines3 checkpoint instead (`seairl demos --from-sb3`;
# e.g. runs/sb3_expert/seed1.zip from `experiments/sb3_time_to_quality.py ... --save`).
#   [SB3=MODEL.zip] bash experiments/keep_start_study.sh [WORKDIR] [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-runs/keep_start}; OUT=${2:-docs/results/keep_start_hopper_500k}
STEPS=${STEPS:-500000}
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p "$W"
[ -f "$W/demos.npz" ] || .venv/bin/seairl demos --suite hopper --episodes-per-scenario 25 ${SB3:+--from-sb3 "$SB3"} \
    --out "$W/demos.npz" > "$W/demos.log" 2>&1
run() {   # one session: new, or resumed where it stopped
  local algo=$1 seed=$2 name=$1-s$2
  if [ ! -f "$W/sessions/$name/config.json" ]; then
    .venv/bin/seairl train --algo $algo --suite hopper --steps $STEPS --eval-every 25 --eval-episodes 10 \
        --seed $seed --demos "$W/demos.npz" --sessions-dir "$W/sessions" --session $name > "$W/$name.log" 2>&1
  elif ! grep -q finished "$W/sessions/$name/status.json" 2>/dev/null; then
    .venv/bin/seairl train --resume "$W/sessions/$name" >> "$W/$name.log" 2>&1
  fi
}
for seed in ${SEEDS:-0 1 2}; do
  run gail $seed & pid=$!
  run seairl $seed; wait $pid         # (set -e: a failed session stops the study)
done
.venv/bin/python experiments/keep_start_summary.py "$W" "$OUT" "$STEPS"
