"""ρ at a start position beside the pooled ρ, for the reward-check studies already run (issue 50): no session is
trained or checked again; each session's newest check of its final checkpoint (the one its results file
summarises) is read and both numbers computed from its stored episodes (seairl.analysis.reward_check).

    python experiments/reward_check_paired.py OUT_STEM LABEL=WORKDIR [LABEL=WORKDIR ...]   # -> OUT_STEM.json / .md
"""
from __future__ import annotations

import json
import platform
import shlex
import sys
import time
from pathlib import Path

from _common import pick_check, pm

from seairl.analysis.reward_check import check_summary
from seairl.io.sessions import list_reward_checks, load_reward_check

REWARDS = ("learner", "r")


def rows_of(label: str, work: Path) -> list[dict]:
    out = []
    for sess in sorted((work / "sessions").iterdir()):
        name = pick_check(list_reward_checks(sess) if sess.is_dir() else [])
        if name is None:
            continue
        chk = load_reward_check(sess, name)
        cfg = json.loads((sess / "config.json").read_text())     # raw: some studies set options since removed
        summ = check_summary(chk)
        out.append({"study": label, "workdir": str(work), "session": sess.name, "algo": chk["algo"], "seed": cfg["seed"],
                    "suite": chk["suite"], "checkpoint": chk["checkpoint"], "positions": len({e["seed"] for e in chk["episodes"]}),
                    **{f"{k}_{name}": summ[name][k] for name in REWARDS for k in ("spearman_return", "spearman_return_paired")}})
    return out


def main(out: Path, studies: list[tuple[str, Path]]) -> None:
    rows = [r for label, work in studies for r in rows_of(label, work)]
    res = {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, 2 cores",
           "command": "python experiments/reward_check_paired.py " + str(out) + " "
                      + " ".join(shlex.quote(f"{label}={work}") for label, work in studies),
           "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    lines = [f"# Reward check: ρ at a start position beside the pooled ρ ({res['date']})", "",
             "The studies' stored checks (final checkpoint, 2 episodes per rung, i.e. two start positions per train "
             "scenario), nothing re-run. Pooled ρ: Spearman of Σ reward with the environment's return over all the "
             "ladder's episodes of a scenario (the number the studies' files report); at a start position: the rungs "
             "ranked against each other on the same start position, the mean over positions — a term of Σ reward "
             "that depends on the start position alone does not count (seairl.analysis.reward_check). Mean over "
             f"scenarios, then mean ± std over seeds. Made with `{res['command']}`.", "",
             "| study | algo | n | learner: pooled ρ | learner: ρ at a start position | r: pooled ρ | r: ρ at a start position |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for label, _ in studies:
        for algo in dict.fromkeys(r["algo"] for r in rows if r["study"] == label):
            rs = [r for r in rows if r["study"] == label and r["algo"] == algo]
            cells = [pm([r[f"{k}_{name}"] for r in rs], "+.2f") for name in REWARDS
                     for k in ("spearman_return", "spearman_return_paired")]
            lines.append(f"| {label} | {algo} | {len(rs)} | " + " | ".join(cells) + " |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), [(a.rsplit("=", 1)[0], Path(a.rsplit("=", 1)[1])) for a in sys.argv[2:]])
