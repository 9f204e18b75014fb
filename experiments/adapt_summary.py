"""The few-demonstration adaptation study's table and curves (issue 53), from ``experiments/adapt_study.sh``'s
work folder and the phase-1 folder it started from.

    python experiments/adapt_summary.py WORKDIR PHASE1 OUT            # docs/results/<OUT>.{json,md}
    python experiments/adapt_summary.py export WORKDIR PHASE1 DATA    # the committed copy (docs/results/data/…)

Rows: each method's phase-1 session adapted on k demonstrations per transfer scenario (``adapt``), the same
presets from their own start on the same k (``scratch``; BC has no adversarial phase, so its start is its end),
and the oracle (the environment's reward, PPO, from the SEAIRL phase-1 start; k does not enter). Per row and
seed: success of the start (iteration 0: for ``adapt`` the phase-1 policy on the new scenarios, zero-shot) and
of the final checkpoint on the transfer evaluation positions (2,000,000 +, 10 episodes per scenario; never used
for a choice), the run's training wall time (pretraining and in-training evaluations included, the final
evaluations not; the whole command's is in WORKDIR/seconds.txt) and the environment steps at which the
in-training curve (3 episodes per scenario, the session's own positions; the oracle's on 2,000,000 +) first
reaches 0.8.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results  # noqa: E402

REACH = 0.8


def summary(work: Path, phase1: Path, out: Path) -> None:
    from seairl.analysis.adaptation import adaptation_markdown, adaptation_runs, adaptation_table
    runs = pd.concat([adaptation_runs(work / "sessions"), adaptation_runs(phase1)], ignore_index=True)
    recipe = (work / "recipe.txt").read_text().strip().splitlines() if (work / "recipe.txt").exists() else []
    table = adaptation_table(runs, REACH)
    res = {"what": "few-demonstration adaptation on ML5's five transfer scenarios: success of the start and of the "
                   "final checkpoint on the transfer evaluation positions (2,000,000 +, 10 episodes per scenario), "
                   f"environment steps to reach {REACH} on the in-training curve, wall time of each run's training "
                   "(pretraining included)",
           "date": time.strftime("%Y-%m-%d"), "recipe": recipe, "reach": REACH,
           "table": table.to_dict("records"), "rows": json.loads(runs.to_json(orient="records"))}

    def md(r, path):
        lines = ["# Few-demonstration adaptation on ML5's transfer scenarios (issue 53)", "",
                 f"{r['what']}. Written by `experiments/adapt_summary.py` on {r['date']} from "
                 "`experiments/adapt_study.sh` (two runs at a time on 2 cores: wall times are under that load).", "",
                 "Recipe: " + "; ".join(f"`{x}`" for x in r["recipe"]), "",
                 *adaptation_markdown(runs, REACH, level=2)[2:], "",
                 f"Steps to {r['reach']}: in-training evaluations (3 episodes per scenario; the oracle's on the "
                 "transfer evaluation positions, the sessions' on their own); the start counts (0 steps)."]
        path.write_text("\n".join(lines) + "\n")

    write_results(res, out, md)


KEEP = ("config.json", "demos.json", "status.json", "evals.parquet", "metrics.parquet")


def export(work: Path, phase1: Path, data_dir: Path) -> None:
    """The study's results files (no checkpoints, recordings or rollouts) in ``data_dir``, a folder the workbench
    lists (its ``study.json``) and ``seairl report --adaptation`` reads: every adaptation session, and each SEAIRL
    phase-1 session's oracle runs (as ``phase1-seairl-s<seed>``). Refuses a ``data_dir`` that exists."""
    import shutil

    from seairl.analysis.adaptation import ORACLE_PREFIX
    from seairl.io.sessions import write_json
    if data_dir.exists():
        raise SystemExit(f"error: {data_dir} exists; move it away first (never replaced)")
    tmp = data_dir.with_name(f".{data_dir.name}.export")
    shutil.rmtree(tmp, ignore_errors=True)
    srcs = [(d, d.name) for d in sorted((work / "sessions").iterdir()) if (d / "demos.json").is_file()]
    srcs += [(d.resolve(), f"phase1-{d.name}") for d in sorted(phase1.glob("seairl-s*"))]
    for src, name in srcs:
        dst = tmp / name
        dst.mkdir(parents=True)
        for f in KEEP:
            if (src / f).exists():
                shutil.copy2(src / f, dst / f)
        for f in [*src.glob("eval/*.json"), *src.glob(f"transfer/{ORACLE_PREFIX}*/run.json"),
                  *src.glob(f"transfer/{ORACLE_PREFIX}*/evals.parquet")]:
            (dst / f.relative_to(src)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dst / f.relative_to(src))
    recipe = (work / "recipe.txt").read_text().strip().splitlines() if (work / "recipe.txt").exists() else []
    write_json(tmp / "study.json", {"study": "few-demonstration adaptation (issue 53)", "date": time.strftime("%Y-%m-%d"),
                                    "written_by": "experiments/adapt_study.sh + experiments/adapt_summary.py export",
                                    "recipe": recipe, "sessions": len(srcs)})
    tmp.rename(data_dir)
    print(f"wrote {data_dir} ({len(srcs)} sessions)")


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "export":
        export(Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4]))
    elif len(sys.argv) == 4:
        summary(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        raise SystemExit(__doc__)
