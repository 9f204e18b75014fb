#!/usr/bin/env bash
# The sub-task posterior's levers (issue 52), pretraining only (the posterior is frozen after it, Alg. 1): SEAIRL
# with --steps 1 (one rollout; Q is frozen after pretraining) on ML5's five train scenarios and MT10 (20 demonstrations per scenario), seeds 0-2, one arm per
# line of ARMS ("name|options"); each session then checked with `seairl posterior-check`. Resumable. Writes
# docs/results/posterior_levers.{json,md} (experiments/posterior_summary.py).
#   bash experiments/posterior_study.sh [WORKDIR]       (default runs/posterior)
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-runs/posterior}
# the 2026-12-23 study also ran "sticky|--vae-beta 0.1 --vae-stickiness 0.95" and "weak|--vae-beta 0.01
# --vae-stickiness 0.9" (ML5 only): the option lost and was removed (docs/findings.md); the evening's, ML5 only:
# ARMS=$'win16|--pretrain-window 16 --pretrain-batch-windows 32\nwin32|--pretrain-window 32 --pretrain-batch-windows 16'
# SUITES=ml5 (the same transitions per gradient step as the default's 4 x 128); 2026-12-24:
# ARMS=$'sdrop50|--vae-state-dropout 0.5\nsdrop90|--vae-state-dropout 0.9' SUITES=ml5, then with base on mt10 and
# (base, sdrop90) on fetch; add new arms here
ARMS=${ARMS:-"base|--vae-state-dropout 0"}     # base: the default before 2026-12-24 (0.9 since)
SUITES=${SUITES:-ml5 mt10}
mkdir -p "$W"
for suite in $SUITES; do
  [ -f "$W/${suite}_demos.npz" ] || .venv/bin/seairl demos --suite $suite --episodes-per-scenario 20 --out "$W/${suite}_demos.npz"
done
for seed in 0 1 2; do
  for suite in $SUITES; do
    while IFS='|' read -r arm opts; do
      [ -n "$arm" ] || continue
      name=$arm-$suite-s$seed
      if [ ! -f "$W/sessions/$name/status.json" ] || ! grep -q finished "$W/sessions/$name/status.json"; then
        rm -rf "$W/sessions/$name"        # a pretraining-only run has nothing to resume: start it again
        .venv/bin/seairl train --algo seairl --suite $suite --steps 1 --seed $seed --demos "$W/${suite}_demos.npz" \
            --sessions-dir "$W/sessions" --session $name $opts > "$W/$name.log" 2>&1
        echo "$opts" > "$W/sessions/$name/arm_options.txt"
      fi
      [ -d "$W/sessions/$name/posterior_check" ] || .venv/bin/seairl posterior-check "$W/sessions/$name" >> "$W/$name.log" 2>&1
    done <<< "$ARMS"
  done
done
.venv/bin/python experiments/posterior_summary.py "$W" docs/results/posterior_levers
