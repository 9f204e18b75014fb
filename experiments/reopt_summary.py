"""Summarise experiments/reopt_study.sh: per sessions folder and algorithm, the final success of a policy trained
from scratch on the frozen learned reward beside the oracle's (same learner, start, c, budget, scenarios), mean ±
std over seeds, and their ratio.

    python experiments/reopt_summary.py OUT_STEM RUN_NAME SESSIONS_DIR [SESSIONS_DIR ...]   # -> OUT_STEM.json/.md
"""
from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from _common import pm

from seairl.io.sessions import read_config, read_table


def final_success(run: Path) -> tuple[float | None, int | None]:
    """The last evaluation's success rate (mean over the scenarios) and its env step: the final checkpoint."""
    ev = read_table(run, "evals")
    if ev is None or not (run / "run.json").is_file():
        return None, None
    last = ev[ev["iteration"] == ev["iteration"].max()]
    return float(last["success_rate"].mean()), int(last["env_step"].iloc[0])


def main(out: Path, name: str, dirs: list[Path]) -> None:
    rows = []
    for d in dirs:
        for s in sorted(p for p in d.iterdir() if (p / "config.json").is_file()):
            cfg = read_config(s)
            learned, step = final_success(s / "transfer" / name)
            oracle, _ = final_success(s / "transfer" / f"oracle-{name}")
            wall = {k: json.loads((s / "transfer" / n / "run.json").read_text()).get("wall_time_s")
                    for k, n in (("learned", name), ("oracle", f"oracle-{name}")) if (s / "transfer" / n / "run.json").is_file()}
            rows.append({"folder": str(d), "session": s.name, "algo": cfg.algo, "seed": cfg.seed, "learned": learned,
                         "oracle": oracle, "env_steps": step, "wall_s": wall,
                         "ratio": learned / oracle if learned is not None and oracle else None})
    res = {"date": time.strftime("%Y-%m-%d"), "run": name, "machine": f"{platform.machine()}, 2 cores",
           "command": f"bash experiments/reopt_study.sh {out} " + " ".join(map(str, dirs)),
           "protocol": "seairl transfer --scenarios train --init scratch on each session's train scenarios, "
                       "the learned reward and the oracle (--reward env) at the same budget; final checkpoint, "
                       "tuning positions (--eval-seed 5000000)", "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    lines = [f"# Re-optimisation on the frozen reward: `{name}` ({res['date']})", "",
             f"{res['protocol']}. Made with `{res['command']}`. Machine: {res['machine']}. Mean ± std over seeds (n).", "",
             "| sessions | algo | n | learned reward | oracle | learned / oracle | wall s (learned, oracle) |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for d in dirs:
        for algo in dict.fromkeys(r["algo"] for r in rows if r["folder"] == str(d)):
            rs = [r for r in rows if r["folder"] == str(d) and r["algo"] == algo]
            w = [f"{np.median([r['wall_s'].get(k) for r in rs if r['wall_s'].get(k)]):.0f}"
                 if any(r["wall_s"].get(k) for r in rs) else "—" for k in ("learned", "oracle")]
            lines.append(f"| {d.parent.name}/{d.name} | {algo} | {len(rs)} | {pm([r['learned'] for r in rs])} | "
                         f"{pm([r['oracle'] for r in rs])} | {pm([r['ratio'] for r in rs])} | {w[0]}, {w[1]} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2], [Path(a) for a in sys.argv[3:]])
