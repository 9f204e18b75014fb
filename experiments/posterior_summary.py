"""Summarise `seairl posterior-check` results of pretraining-only sessions (experiments/posterior_study.sh).

    python experiments/posterior_summary.py WORKDIR OUT_STEM      # -> OUT_STEM.json, OUT_STEM.md
"""
from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

from _common import pm

from seairl.io.sessions import list_checks, load_check, read_table


def main(work: Path, out: Path) -> None:
    rows = []
    for sess in sorted((work / "sessions").iterdir()):
        if not sess.is_dir() or not list_checks(sess, "posterior_check"):
            continue
        chk = load_check(sess, list_checks(sess, "posterior_check")[-1], "posterior_check")
        cfg = json.loads((sess / "config.json").read_text())   # raw: an arm of a since-removed option still reads
        ev = read_table(sess, "evals")
        met = read_table(sess, "metrics")
        arm = sess.name.split("-")[0]
        opts = (sess / "arm_options.txt").read_text().strip() if (sess / "arm_options.txt").exists() else ""
        rows.append({"session": sess.name, "arm": arm, "options": opts, "suite": cfg["suite"], "seed": cfg["seed"],
                     "nmi": chk["posterior"]["nmi"], "ari": chk["posterior"]["ari"],
                     "best_floor_nmi": chk["best_floor_nmi"], "above_floor": chk["nmi_above_best_floor"],
                     "over_segmentation": chk["segments"]["over_segmentation"],
                     "switches_per_100": chk["segments"]["switches_per_100_steps"],
                     "dead_values": chk["segments"]["dead_values"], "c_share": chk["segments"]["c_share"],
                     "start_success": float(ev[ev["iteration"] == 0]["success_rate"].mean()) if ev is not None else None,
                     "pretrain_seconds": float(met["wall_time"].iloc[0]) if met is not None else None})
    res = {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, 2 cores (shared with other runs)",
           "protocol": "SEAIRL pretraining only (--steps 1: one adversarial iteration; Q is frozen after pretraining), 20 demonstrations per scenario, seeds 0-2; "
                       "seairl posterior-check on the session's own demonstrations", "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    lines = [f"# The sub-task posterior's levers, pretraining only ({res['date']})", "", res["protocol"] +
             f". Machine: {res['machine']}; wall times include the other runs' load. Mean ± std over seeds. "
             "NMI(c, phase) of the posterior and of the best k-means floor (actions or standardised (s, a), K = 3 "
             "or the number of phases) on the same rows; over-segmentation = c's runs per episode over the true "
             "phases'; dead = c values under 2 % of the steps (of K = 3); start = the pretrained policy's success "
             "on the in-training evaluation (iteration 0).", "",
             "| suite | arm | options | n | NMI(c, phase) | best floor | c − floor | over-segmentation | switches / 100 steps | dead values | start success | pretraining (s) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for suite in dict.fromkeys(r["suite"] for r in rows):
        for arm in dict.fromkeys(r["arm"] for r in rows):
            rs = [r for r in rows if r["suite"] == suite and r["arm"] == arm]
            if not rs:
                continue
            col = lambda k, f=".2f": pm([r[k] for r in rs], f)
            lines.append(f"| {suite} | {arm} | `{rs[0]['options'] or '(defaults)'}` | {len(rs)} | {col('nmi')} | "
                         f"{col('best_floor_nmi')} | {col('above_floor', '+.2f')} | {col('over_segmentation')} | "
                         f"{col('switches_per_100', '.1f')} | {col('dead_values', '.1f')} | {col('start_success')} | "
                         f"{col('pretrain_seconds', '.0f')} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
