#!/usr/bin/env bash
# Set everything up on a fresh machine and run the whole test suite (what CI runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export OMP_NUM_THREADS=1
.venv/bin/rerun analytics disable >/dev/null 2>&1 || true   # no usage analytics from tests/CI
# pytest's exit status is the script's: 5 (no tests collected) fails CI too.
exec .venv/bin/python -m pytest -q -ra --durations=15 tests "$@"
