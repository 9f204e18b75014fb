#!/usr/bin/env bash
# The reward check over seeds for one recipe (issue 50): the quickstart recipe (ML5, door-unlock and
# button-press-topdown, 10 demonstrations each, 40k steps; SUITE=hopper: Hopper, 10 demonstrations, STEPS
# default 120k, the small budget's; SUITE=mt10: MT10's ten scenarios, 10 demonstrations each, 40k steps; SUITE=fetch: FetchPickAndPlace, 10
# demonstrations, 40k steps) plus EXTRA options, for ALGOS, SEEDS (default 0 1 2); each session then checked with
# `seairl reward-check` (2 episodes per rung, train scenarios only). Resumable: finished sessions and checks are
# kept. Writes OUT.json / OUT.md (experiments/reward_check_summary.py).
#   ALGOS="seairl eairl gail" SEEDS="0 1 2" EXTRA="" bash experiments/reward_check_study.sh WORKDIR OUT
#   e.g. EXTRA="--reward-inputs state" bash experiments/reward_check_study.sh runs/rc_state docs/results/reward_check_ml5_state
# TRAIN (default `.venv/bin/seairl train`) is the training command: a study's patched trainer, e.g.
#   TRAIN=".venv/bin/python experiments/noisy_negatives.py train" (also for --resume: a session stopped before its first
#   checkpoint starts again from its config, and only the patched trainer adds the patch's rows again)
set -euo pipefail
cd "$(dirname "$0")/.."
W=$1; OUT=$2
ALGOS=${ALGOS:-seairl eairl gail}
EXTRA=${EXTRA:-}
TRAIN=${TRAIN:-.venv/bin/seairl train}
SUITE=${SUITE:-ml5}
if [ "$SUITE" = ml5 ]; then
  STEPS=${STEPS:-40000}; SCN=(--scenarios door-unlock-v3 button-press-topdown-v3)
  DEMO_SCN=(--scenario door-unlock-v3 button-press-topdown-v3)
elif [ "$SUITE" = mt10 ] || [ "$SUITE" = fetch ]; then
  STEPS=${STEPS:-40000}; SCN=(); DEMO_SCN=()
else
  STEPS=${STEPS:-120000}; SCN=(); DEMO_SCN=()
fi
mkdir -p "$W"
echo "$EXTRA" > "$W/extra_options.txt"
echo "$TRAIN" > "$W/train_command.txt"
echo "$SUITE $STEPS" > "$W/recipe.txt"
[ -f "$W/demos.npz" ] || .venv/bin/seairl demos --suite $SUITE "${DEMO_SCN[@]}" --episodes-per-scenario 10 --out "$W/demos.npz"
for seed in ${SEEDS:-0 1 2}; do
  for algo in $ALGOS; do
    name=$algo-s$seed
    if [ ! -f "$W/sessions/$name/config.json" ]; then
      $TRAIN --algo $algo --suite $SUITE "${SCN[@]}" --steps $STEPS --eval-every 5 --eval-episodes 5 \
          --seed $seed --demos "$W/demos.npz" --sessions-dir "$W/sessions" --session $name $EXTRA > "$W/$name.log" 2>&1
    elif ! grep -q finished "$W/sessions/$name/status.json" 2>/dev/null; then
      $TRAIN --resume "$W/sessions/$name" >> "$W/$name.log" 2>&1
    fi
    if [ ! -d "$W/sessions/$name/reward_check" ]; then
      start=$(date +%s.%N)
      .venv/bin/seairl reward-check "$W/sessions/$name" >> "$W/$name.log" 2>&1
      echo "$name $(echo "$(date +%s.%N) - $start" | bc)" >> "$W/check_seconds.txt"
    fi
  done
done
.venv/bin/python experiments/reward_check_summary.py "$W" "$OUT"
