#!/usr/bin/env bash
# Create .venv (if missing) and install seairl with its pinned stack. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
# torch==2.13.0 is pinned in pyproject.toml: pip takes the CPU build from this machine's disk.
.venv/bin/python -m pip install -q -e '.[dev]'
