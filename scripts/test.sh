#!/usr/bin/env bash
# Set everything up on a fresh machine and run the whole test suite (what CI runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# Debian's Chromium for the browser tests (they skip, saying why, if it cannot be installed)
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  { $SUDO apt-get install -y -qq chromium chromium-driver >/dev/null 2>&1 ||
    { $SUDO apt-get update -qq >/dev/null 2>&1 && $SUDO apt-get install -y -qq chromium chromium-driver >/dev/null 2>&1; }; } ||
    echo "warning: could not install chromium; the browser tests will be skipped" >&2
fi
export OMP_NUM_THREADS=1
.venv/bin/rerun analytics disable >/dev/null 2>&1 || true   # no usage analytics from tests/CI
# pytest's exit status is the script's: 5 (no tests collected) fails CI too.
# Two pytest-xdist workers (the tests are single-threaded; CI has 2 cores): SEAIRL_TEST_WORKERS=0 runs serially.
W=${SEAIRL_TEST_WORKERS:-2}
XDIST=(); [ "$W" != 0 ] && XDIST=(-n "$W" --dist loadgroup)   # load, but tests marked xdist_group(name) share a worker
exec .venv/bin/python -m pytest -q -ra --durations=15 "${XDIST[@]}" tests "$@"
