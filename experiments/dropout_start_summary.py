"""The starts of experiments/dropout_start_probe.sh: SEAIRL's iteration-0 mean return per seed, per dropout arm.
    python experiments/dropout_start_summary.py WORKDIR [WORKDIR ...]"""
import sys
from pathlib import Path

import numpy as np

from seairl.io.sessions import read_table

for work in sys.argv[1:]:
    for arm in ("0.9", "0"):
        starts = []
        for s in sorted(Path(work, "sessions").glob(f"d{arm}-s*")):
            ev = read_table(s, "evals")
            if ev is not None and (ev["iteration"] == 0).any():
                starts.append(float(ev.loc[ev["iteration"] == 0, "mean_return"].mean()))
        if starts:
            print(f"{work}: vae_state_dropout {arm}: start {' / '.join(f'{v:,.0f}' for v in starts)} "
                  f"(mean {np.mean(starts):,.0f} ± {np.std(starts):,.0f})")
