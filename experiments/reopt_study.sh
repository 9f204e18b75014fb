#!/usr/bin/env bash
# Re-optimisation on the frozen reward (issue 50): for every session under SESSIONS_DIRS (e.g. the reward-check
# study's runs/reward_check_ml5/sessions), a policy from scratch with LEARNER on the session's frozen learned reward
# and, beside it, the oracle (the same learner, start, c and budget on the environment's reward), both on the
# session's own *train* scenarios (`seairl transfer --scenarios train`), evaluated on tuning positions (5,000,000+);
# each run's seed is its session's (the oracle reads no learned reward: with one seed its three "seeds" were one run).
# Resumable: a finished run (its run.json) is kept. Then experiments/reopt_summary.py writes OUT.json / OUT.md.
# REWARDS=learned runs no oracle (for sessions whose oracle another folder's same-named session already ran: the
# oracle reads neither the learned reward nor the options it was trained with; ORACLE_FROM=DIR pairs them).
# CHECKPOINT=ckpt-000100.pt freezes that checkpoint's reward instead of the latest (`seairl transfer --checkpoint`;
# lever (c)); its runs are named reopt-LEARNER-Nk-ckpt-000100 and its oracle is the latest's (REWARDS=learned
# ORACLE_FROM=the same folder: from scratch, the oracle reads no reward, and Q is fixed after pretraining).
#   STEPS=200000 LEARNER=ppo bash experiments/reopt_study.sh OUT SESSIONS_DIR [SESSIONS_DIR ...]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=$1; shift
STEPS=${STEPS:-200000}; LEARNER=${LEARNER:-ppo}; EVERY=${EVERY:-10}; EPISODES=${EPISODES:-5}
NAME=reopt-$LEARNER-$((STEPS / 1000))k; ORACLE_NAME=oracle-$NAME
[ -n "${CHECKPOINT:-}" ] && NAME=$NAME-${CHECKPOINT%.pt}
for dir in "$@"; do
  for s in "$dir"/*/; do
    s=${s%/}
    [ -f "$s/config.json" ] || continue
    seed=$(.venv/bin/python -c "import json, sys; print(json.load(open(sys.argv[1]))['seed'])" "$s/config.json")
    for reward in ${REWARDS:-learned env}; do
      name=$NAME; [ $reward = env ] && name=$ORACLE_NAME
      [ -f "$s/transfer/$name/run.json" ] && continue
      start=$(date +%s.%N)
      .venv/bin/seairl transfer "$s" --scenarios train --init scratch --learner $LEARNER --reward $reward \
          --steps $STEPS --seed $seed --eval-every $EVERY --eval-episodes $EPISODES --eval-seed 5000000 --name $name \
          ${CHECKPOINT:+--checkpoint $CHECKPOINT} --overwrite > "$s/transfer-$name.log" 2>&1
      echo "$s $name $(echo "$(date +%s.%N) - $start" | bc)" >> "$OUT.seconds.txt"
    done
  done
done
ORACLE_FROM=${ORACLE_FROM:-} ORACLE_NAME=$ORACLE_NAME .venv/bin/python experiments/reopt_summary.py "$OUT" "$NAME" "$@"
