"""The summary of experiments/keep_start_study.sh: per algorithm and seed, the in-training evaluation's mean return at
iteration 0 (the start) and at the final checkpoint (the end), end / start, and the session's wall time.
    python experiments/keep_start_summary.py WORKDIR OUT STEPS"""
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from _common import pm, write_results
from seairl.data.demos import load_demos
from seairl.io.sessions import read_table


def demos_line(d: dict) -> str:
    """What the demonstrations were: how many fell, after how many steps, what the others returned."""
    fell = (f"{d['fell']} of them fell (after {min(d['fell_lengths']):,}-{max(d['fell_lengths']):,} steps)"
            if d["fell"] else "none fell")
    rest = (f", the other {len(d['kept_returns'])} returned {min(d['kept_returns']):,.0f}-{max(d['kept_returns']):,.0f}"
            if d["fell"] and d["kept_returns"] else "")
    return f"Demonstrations: {d['episodes']} episodes, mean return {d['mean_return']:,.0f}; {fell}{rest}."


def main(work: Path, out: Path, steps: int) -> None:
    rows = []
    for s in sorted(Path(work, "sessions").iterdir()):
        raw = read_table(s, "evals")
        status = json.loads((s / "status.json").read_text()) if (s / "status.json").exists() else {}
        if raw is None or status.get("state") != "finished":
            continue
        ev = raw.groupby("iteration")["mean_return"].mean()
        algo, seed = s.name.rsplit("-s", 1)
        curve = [float(v) for v in ev.values]
        rows.append({"algo": algo, "seed": int(seed), "start": curve[0], "end": curve[-1], "end_over_start": curve[-1] / curve[0],
                     "min": min(curve), "curve_iterations": [int(i) for i in ev.index], "curve": curve,
                     "seconds": float(read_table(s, "metrics")["wall_time"].max())})
    d = load_demos(Path(work, "demos.npz"))
    meta = d.meta
    eps = [(int(m.sum()), float(d.reward[m].sum()), bool(d.terminated[m].any()))
           for m in (d.episode == e for e in np.unique(d.episode))]
    demos = {"episodes": len(eps), "fell": sum(t for _, _, t in eps),
             "fell_lengths": [n for n, _, t in eps if t], "kept_returns": [r for _, r, t in eps if not t],
             "mean_return": float(np.mean([r for _, r, _ in eps]))}
    expert = meta.get("expert") or "the built-in SAC expert"
    fell = sum((meta.get("discarded_episodes") or {}).values()) if meta.get("drop_falls") else None
    source = (f"{expert} (its demonstrated return {demos['mean_return']:,.0f}"
              + (f"; --drop-falls: {fell} episodes in which it fell left out" if fell is not None else "") + ")"
              if "stable-baselines3" in expert else "the built-in SAC expert")
    res = {"what": f"GAIL and SEAIRL on Hopper from 25 demonstrations of {source}, every option at its "
                   f"default, {steps:,} adversarial steps; in-training evaluation (10 episodes, tuning positions) at "
                   "iteration 0 and at the final checkpoint",
           "machine": f"{platform.machine()}, 2 cores, two sessions at a time", "date": time.strftime("%Y-%m-%d %H:%M"),
           "demos": demos, "rows": rows}

    def md(res, path):
        lines = [f"# Does the default recipe keep its start? Hopper, {steps:,} steps ({res['date']})", "",
                 res["what"] + f". Machine: {res['machine']}. Bar (issue 50): end ≥ 0.9 × start.", "",
                 demos_line(res["demos"]), "",
                 "| algo | seeds | start | end | end / start | lowest evaluation | per seed (start → end) | wall (min) |",
                 "|---|---:|---:|---:|---:|---:|---|---:|"]
        for algo in sorted({r["algo"] for r in res["rows"]}):
            rs = [r for r in res["rows"] if r["algo"] == algo]
            secs = [r["seconds"] / 60 for r in rs if r["seconds"]]
            lines.append(f"| {algo} | {len(rs)} | {pm([r['start'] for r in rs], ',.0f')} | {pm([r['end'] for r in rs], ',.0f')} | "
                         f"{pm([r['end_over_start'] for r in rs])} | {pm([r['min'] for r in rs], ',.0f')} | "
                         + " / ".join(f"{r['start']:,.0f} → {r['end']:,.0f}" for r in rs) + f" | {pm(secs, '.1f')} |")
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))
