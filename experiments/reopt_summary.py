"""Summarise experiments/reopt_study.sh with the library's reader (seairl.analysis.reoptimisation): per sessions
folder, algorithm, learner and budget, the final measure (success, or the mean return on a locomotion suite) of a
policy trained from scratch on the frozen learned reward beside the oracle's (same learner, start, c, budget,
scenarios), mean ± std over seeds, and their per-session ratio.

    python experiments/reopt_summary.py OUT_STEM RUN_NAME SESSIONS_DIR [SESSIONS_DIR ...]   # -> OUT_STEM.json/.md
    ORACLE_FROM=DIR python experiments/reopt_summary.py ...     # the oracle runs of DIR's same-named sessions
    ORACLE_NAME=oracle-reopt-ppo-500k python ...                # the oracle's run name (default: oracle-RUN_NAME)
    NOTE="..." python experiments/reopt_summary.py ...          # a sentence on how the runs came together
"""
from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import pandas as pd

from seairl.analysis.reoptimisation import reopt_markdown, reopt_runs, reopt_table


def main(out: Path, name: str, dirs: list[Path], oracle_from: Path | None = None) -> None:
    oracle_name = os.environ.get("ORACLE_NAME") or f"oracle-{name}"
    runs = pd.concat([reopt_runs(d).assign(folder=str(d)) for d in dirs], ignore_index=True)
    runs = runs[runs["run"].isin([name, oracle_name])]
    oracles = None
    if oracle_from is not None:         # the oracle ran once, on the same-named sessions there
        oracles = reopt_runs(oracle_from)
        oracles = oracles[oracles["run"] == oracle_name]
    res = {"date": time.strftime("%Y-%m-%d"), "run": name, "machine": f"{platform.machine()}, 2 cores",
           "command": (f"STEPS={int(runs['steps'].iloc[0]) if len(runs) else '?'} "
                       f"LEARNER={runs['learner'].iloc[0] if len(runs) else '?'} "
                       + "".join(f"{k}={os.environ[k]} " for k in ("EVERY", "EPISODES", "CHECKPOINT") if os.environ.get(k))
                       + (f"REWARDS=learned ORACLE_FROM={oracle_from} " if oracle_from else "")
                       + f"bash experiments/reopt_study.sh {out} " + " ".join(map(str, dirs))),
           "protocol": "seairl transfer --scenarios train --init scratch on each session's train scenarios, "
                       "the learned reward and the oracle (--reward env) at the same budget; final checkpoint, "
                       "tuning positions (--eval-seed 5000000)",
           "rows": json.loads(runs.to_json(orient="records")),
           "oracle_from": str(oracle_from) if oracle_from else None,
           "note": os.environ.get("NOTE", ""),     # how the runs came together, where one command did not make them all
           "table": {d: json.loads(reopt_table(runs[runs["folder"] == str(d)], oracles).to_json(orient="records"))
                     for d in map(str, dirs)}}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    lines = [f"# Re-optimisation on the frozen reward: `{name}` ({res['date']})", "",
             f"{res['protocol']}. Made with `{res['command']}`. Machine: {res['machine']}."
             + (f" {res['note']}" if res["note"] else ""), ""]
    for d in dirs:
        lines += [f"Sessions `{d}`" + (f" (oracle runs from `{oracle_from}`'s sessions of the same names)" if oracle_from
                                       else "") + ":", ""]
        lines += reopt_markdown(runs[runs["folder"] == str(d)], level=2, oracles=oracles)[4:] + [""]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2], [Path(a) for a in sys.argv[3:]],
         Path(os.environ["ORACLE_FROM"]) if os.environ.get("ORACLE_FROM") else None)
