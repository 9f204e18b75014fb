"""The summary of experiments/time_to_quality.sh: per session, the first in-training evaluation whose mean return
reaches 0.9 × the expert's demonstrated return, with the environment steps, the session's wall seconds there
(pretraining, rollouts, updates, evaluations and checkpoints) and its training seconds (wall time of iteration 0 —
pretraining and the first evaluation — plus every later iteration's rollout and update, no evaluations).
    python experiments/time_to_quality_summary.py WORKDIR OUT [FRACTION] [LEARNER]"""
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from _common import pm, write_results
from seairl.io.sessions import read_table


def expert_return(demos: Path) -> float:
    """Mean return of the demonstrations' episodes."""
    d = np.load(demos, allow_pickle=True)
    ep, r = d["episode"], d["reward"]
    return float(np.mean([r[ep == e].sum() for e in np.unique(ep)]))


def crossing(session: Path, target: float) -> dict:
    """The first evaluation ≥ ``target``: its iteration, env steps, wall and training seconds (None where none is)."""
    m = read_table(session, "metrics").sort_values("iteration")
    ev = read_table(session, "evals").groupby("iteration")["mean_return"].mean()
    train_s = m["time/rollout_s"].fillna(0) + m["time/update_s"].fillna(0)
    train_s = train_s.cumsum() + float(m.loc[m["iteration"] == 0, "wall_time"].iloc[0])
    hit = ev[ev >= target]
    row = {"final": float(ev.iloc[-1]), "best": float(ev.max()), "steps_total": int(m["env_step"].max()),
           "start_s": float(m.loc[m["iteration"] == 0, "wall_time"].iloc[0]),
           "wall_total": float(m["wall_time"].max()), "iteration": None, "env_step": None, "wall_s": None, "train_s": None}
    if len(hit):
        it = int(hit.index[0])
        at = m["iteration"] == it
        row.update(iteration=it, env_step=int(m.loc[at, "env_step"].iloc[0]), wall_s=float(m.loc[at, "wall_time"].iloc[0]),
                   train_s=float(train_s[at].iloc[0]))
    return row


def main(work: Path, out: Path, fraction: float = 0.9, learner: str = "ppo") -> None:
    from seairl.run.reproduce import _machine
    target, mc = fraction * expert_return(work / "demos.npz"), _machine()
    rows = []
    for s in sorted(Path(work, "sessions").iterdir()):
        status = json.loads((s / "status.json").read_text()) if (s / "status.json").exists() else {}
        if status.get("state") != "finished":
            continue
        algo, seed = s.name.rsplit("-s", 1)
        rows.append({"algo": algo, "seed": int(seed), **crossing(s, target)})
    res = {"what": f"wall seconds to the first in-training evaluation (10 episodes, tuning positions) ≥ {fraction} × the "
                   f"expert's demonstrated return ({target:,.0f}); Hopper, {learner.upper()} from scratch (--learner {learner} "
                   "--init scratch --bc-weight 0), "
                   "25 demonstrations of the built-in SAC expert",
           "target": target, "machine": f"{mc['cpu']}, {mc['cores']} cores, sessions in pairs, one thread each; "
           f"torch {mc['torch']}, code at the summary {mc['code_commit'][:7]}", "date": time.strftime("%Y-%m-%d %H:%M"), "rows": rows,
           "made_with": os.environ.get("MADE_WITH") or "bash experiments/time_to_quality.sh"}   # MADE_WITH=: how else

    def md(res, path):
        lines = [f"# Time to quality: Hopper, {learner.upper()} from scratch ({res['date']})", "", res["what"] + f". Machine: "
                 f"{res['machine']}. Made with `{res['made_with']}`. Wall: the session's clock "
                 "(pretraining, rollouts, updates, evaluations, checkpoints); training: without the evaluations after "
                 "iteration 0; start: iteration 0's wall time (pretraining — SEAIRL's VAE fits the posterior even from "
                 "scratch — and the first evaluation). Env steps, wall and training: mean ± std over the seeds that "
                 "reached the target ('reached' counts them); start, final return and the whole run's wall: over every "
                 "seed.", "",
                 "| algo | reached | env steps | wall (s) | training (s) | start (s) | final return | budget (steps) | "
                 "wall of the whole run (s) |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for algo in sorted({r["algo"] for r in res["rows"]}):
            rs = [r for r in res["rows"] if r["algo"] == algo]
            hit = [r for r in rs if r["iteration"] is not None]
            f = lambda k, xs=hit: pm([r[k] for r in xs], ",.0f", ",.0f")  # noqa: E731
            lines.append(f"| {algo} | {len(hit)} / {len(rs)} | {f('env_step')} | {f('wall_s')} | {f('train_s')} | "
                         f"{f('start_s', rs)} | {f('final', rs)} | {rs[0]['steps_total']:,} | {f('wall_total', rs)} |")
        lines += ["", "Per seed (env steps, wall s at the target; — = not reached):", ""]
        for r in res["rows"]:
            at = f"{r['env_step']:,} steps, {r['wall_s']:.0f} s" if r["iteration"] is not None else "—"
            lines.append(f"- {r['algo']} seed {r['seed']}: {at}; final {r['final']:,.0f}, best {r['best']:,.0f}")
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), *(float(a) for a in sys.argv[3:4]), *sys.argv[4:5])
