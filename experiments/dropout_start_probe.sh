#!/usr/bin/env bash
# SEAIRL's pretrained start on a locomotion suite with the VAE decoder's state dropout 0.9 and 0 (issue 52's lever
# against the start; findings 2026-12-24, fourth session): 10 demonstrations, seeds 0-2, one iteration (the start
# is the iteration-0 evaluation, 10 episodes). Resumable. Prints the starts (experiments/dropout_start_summary.py).
#   bash experiments/dropout_start_probe.sh walker runs/dropout_walker
set -euo pipefail
cd "$(dirname "$0")/.."
SUITE=$1; W=$2; mkdir -p "$W"
export SEAIRL_RERUN=off
[ -f "$W/demos.npz" ] || .venv/bin/seairl demos --suite "$SUITE" --episodes-per-scenario 10 --out "$W/demos.npz" > "$W/demos.log" 2>&1
run() { for seed in 0 1 2; do
  grep -qs finished "$W/sessions/d$1-s$seed/status.json" && continue
  .venv/bin/seairl train --algo seairl --suite "$SUITE" --steps 1 --eval-every 1 --eval-episodes 10 --seed $seed \
     --demos "$W/demos.npz" --vae-state-dropout $1 --sessions-dir "$W/sessions" --session d$1-s$seed --overwrite > "$W/d$1-s$seed.log" 2>&1
done; }
run 0.9 & run 0 & wait
.venv/bin/python experiments/dropout_start_summary.py "$W"
