#!/usr/bin/env bash
# Lever (c) of issue 50, the reward kept: the mean reward of the last three kept checkpoints (10, 15, 20 of the
# quickstart recipe's 20 iterations) instead of the final one's, checked with `seairl reward-check --ensemble 3` on
# the final checkpoint of every SEAIRL / EAIRL session of the baseline study (runs/reward_check_ml5) and the random
# negatives study (runs/rc_neg) — the same sessions and positions as their single-checkpoint checks. Resumable.
# Then: CHECKPOINT=-ensemble3 python experiments/reward_check_summary.py WORKDIR OUT
set -u
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
for w in ${DIRS:-runs/reward_check_ml5 runs/rc_neg}; do
  for seed in 0 1 2; do for algo in seairl eairl; do
    s=$w/sessions/$algo-s$seed
    [ -f $s/reward_check/ckpt-000020-ensemble3.json ] && continue
    start=$(date +%s.%N)
    .venv/bin/seairl reward-check $s --checkpoint ckpt-000020.pt --ensemble 3 >> $w/ensemble_checks.log 2>&1
    echo "$algo-s$seed $(echo "$(date +%s.%N) - $start" | bc)" >> $w/check_seconds_ensemble3.txt
  done; done
done
echo done
