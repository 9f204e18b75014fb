#!/usr/bin/env bash
# Fresh machine -> the workbench running on real data.
#  1. set up .venv (pinned stack, CPU torch from this machine's disk)
#  2. if sessions/ holds no finished session, train two small real ones first
#     (SEAIRL and GAIL on two ML5 scenarios, ~40k env steps each; a few minutes on 2 cores)
#  3. start the Streamlit workbench on http://127.0.0.1:${PORT:-8501}
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/rerun analytics disable >/dev/null 2>&1 || true
PORT=${PORT:-8501}
SCEN="door-unlock-v3 button-press-topdown-v3"
if ! .venv/bin/seairl sessions | grep -q finished; then
  echo "No finished session in sessions/: training two small real sessions first (a few minutes)."
  mkdir -p data
  [ -f data/quickstart_ml5.npz ] || .venv/bin/seairl demos --suite ml5 --scenario $SCEN \
      --episodes-per-scenario 10 --out data/quickstart_ml5.npz
  for algo in seairl gail; do
    if [ -f sessions/quickstart-$algo/config.json ]; then   # an interrupted earlier start: continue it
      .venv/bin/seairl train --resume sessions/quickstart-$algo
    else
      .venv/bin/seairl train --algo $algo --suite ml5 --scenarios $SCEN --steps 40000 \
          --eval-every 5 --eval-episodes 5 --demos data/quickstart_ml5.npz --session quickstart-$algo
    fi
  done
fi
# the Reward page's behaviour ladder (seairl reward-check; under a minute each), once per quickstart session
for algo in seairl gail; do
  if [ -f sessions/quickstart-$algo/config.json ] && [ ! -d sessions/quickstart-$algo/reward_check ]; then
    .venv/bin/seairl reward-check sessions/quickstart-$algo
  fi
done
.venv/bin/seairl sessions
echo
echo "SEAIRL workbench: http://127.0.0.1:${PORT}   (Ctrl-C stops it)"
echo "Committed results (the full small grid, the ML5 transfer study, every paper figure's data) are under"
echo "docs/results/data/: pick one in the sidebar's 'Sessions folder', e.g."
echo "  http://127.0.0.1:${PORT}/?folder=docs/results/data/small-fetch160k"
exec .venv/bin/streamlit run workbench/app.py --server.headless true --server.address 127.0.0.1 \
    --server.port "$PORT" --browser.gatherUsageStats false
