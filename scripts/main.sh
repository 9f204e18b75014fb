#!/usr/bin/env bash
# Set everything up on a fresh machine and run the main job.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p data
.venv/bin/seairl suites
.venv/bin/seairl demos --suite ml5 --episodes-per-scenario 10 --out data/ml5_demos.npz
