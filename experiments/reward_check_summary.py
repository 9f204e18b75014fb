"""Summarise `seairl reward-check` results of a folder of sessions into a results table (mean ± std over seeds).

    python experiments/reward_check_summary.py WORKDIR OUT_STEM      # -> OUT_STEM.json, OUT_STEM.md
    CHECKPOINT=ckpt-000010 python experiments/reward_check_summary.py WORKDIR OUT_STEM   # that checkpoint's checks
    CHECKPOINT=imitation ...: each session's imitation checkpoint's checks

Without CHECKPOINT each session's latest checked checkpoint (the final one) is summarised; CHECKPOINT=-ensemble3 (a
suffix) takes each session's newest check of that kind (`seairl reward-check --ensemble 3`).
NOTE="..." adds what the recipe's code differs in to the title (e.g. a fix made since the other results).
For sessions another study made: RECIPE="..." describes them, MADE_WITH="..." names the commands that made and
checked them; a recipe.txt of "SUITE STEPS" in WORKDIR names the suite.
"""
from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from _common import pick_check, pm

from seairl.analysis.reward_check import check_summary
from seairl.envs import get_suite
from seairl.io.sessions import (IMITATION, SessionError, imitation_checkpoint, list_reward_checks, load_reward_check,
                               read_config, read_table)

REWARDS = ("r", "f", "r_hat", "learner", "env")
KEYS = ("spearman_return", "spearman_return_paired", "spearman_success", "random_fraction", "epic")


def without_random(chk: dict) -> dict:
    """Spearman ρ(Σ reward, return) per reward over the ladder without its random rung (mean over scenarios): how
    well the reward orders the expert-like behaviours alone (a reward trained on random negatives could rank the
    random rung last and nothing else)."""
    from scipy.stats import spearmanr
    eps = [e for e in chk["episodes"] if e["rung"] != "random"]
    out = {}
    for name in REWARDS:
        vals = []
        for scn in dict.fromkeys(e["scenario"] for e in eps):
            es = [e for e in eps if e["scenario"] == scn]
            x, y = [e[f"sum_{name}"] for e in es], [e["env_return"] for e in es]
            if len(es) >= 3 and np.ptp(x) > 0 and np.ptp(y) > 0:
                vals.append(float(spearmanr(x, y)[0]))
        out[name] = float(np.mean(vals)) if vals else None
    return out


def _which(want: str | None) -> str:
    """The protocol's words for the checks summarised (CHECKPOINT)."""
    if not want:
        return "the final checkpoint"
    if want == IMITATION:
        return "each session's imitation checkpoint (`--checkpoint imitation`)"
    if want.startswith("-ensemble"):
        n = want[len("-ensemble"):]
        return f"the mean reward of the last {n} kept checkpoints up to the final one (`--ensemble {n}`)"
    return f"checkpoint {want}"


def main(work: Path, out: Path) -> None:
    secs = {}
    f = work / "check_seconds.txt"
    if f.exists():
        for line in f.read_text().splitlines():
            name, s = line.split()
            secs[name] = float(s)
    rows = []
    for sess in sorted((work / "sessions").iterdir()):
        want = os.environ.get("CHECKPOINT")
        if want == IMITATION:                 # each session's own imitation checkpoint (seairl.io.sessions)
            try:
                want = imitation_checkpoint(sess).stem
            except SessionError:
                continue
        name = pick_check(list_reward_checks(sess) if sess.is_dir() else [], want)
        if name is None:
            continue
        chk = load_reward_check(sess, name)
        cfg = read_config(sess)
        ev = read_table(sess, "evals")
        col = "mean_return" if get_suite(cfg.suite).metric == "return" else "success_rate"   # the suite's metric
        final = float(ev[ev["iteration"] == ev["iteration"].max()][col].mean()) if ev is not None else None
        start = float(ev[ev["iteration"] == 0][col].mean()) if ev is not None else None
        met = read_table(sess, "metrics")
        train_s = float(met["wall_time"].iloc[-1]) if met is not None else None
        rows.append({"session": sess.name, "algo": cfg.algo, "seed": cfg.seed, "steps": cfg.steps,
                     "checkpoint": chk["checkpoint"], "check_seconds": secs.get(sess.name),
                     "summary": check_summary(chk), "start_success": start, "final_success": final, "train_seconds": train_s,
                     "spearman_without_random": without_random(chk),
                     "rung_means": {r: {"env_return": float(np.mean([e["env_return"] for e in chk["episodes"] if e["rung"] == r])),
                                        "sum_learner": float(np.mean([e["sum_learner"] for e in chk["episodes"] if e["rung"] == r]))}
                                    for r in chk["rungs"]}})
    extra = (work / "extra_options.txt").read_text().strip() if (work / "extra_options.txt").exists() else ""
    suite, steps = ((work / "recipe.txt").read_text().split() if (work / "recipe.txt").exists() else ("ml5", "40000"))
    recipe = os.environ.get("RECIPE") or (
        "quickstart recipe (ML5 door-unlock + button-press-topdown, 10 demos each, 40k steps)" if suite == "ml5"
        else f"{suite}, 10 demonstrations, {int(steps) // 1000}k steps")     # RECIPE=: sessions made otherwise
    title = "ML5 quickstart sessions" if suite == "ml5" else f"{suite} sessions ({int(steps) // 1000}k steps)"
    note = os.environ.get("NOTE", "")       # what the recipe's code differs in (e.g. a fix since the other files)
    res = {"date": time.strftime("%Y-%m-%d"), "options": extra, "note": note,
           "command": (os.environ["MADE_WITH"] + f", then python experiments/reward_check_summary.py {work} {out}"
                       if os.environ.get("MADE_WITH") else       # sessions of another study, checked afterwards
                       f"{'' if suite == 'ml5' else f'SUITE={suite} '}EXTRA={extra!r} bash experiments/reward_check_study.sh {work} {out}"
                       if not os.environ.get("CHECKPOINT") else
                       (f"DIRS={work} bash experiments/reward_check_ensemble.sh" if os.environ["CHECKPOINT"].startswith("-")
                        else f"seairl reward-check SESSION --checkpoint {os.environ['CHECKPOINT']}.pt on the sessions under {work}")
                       + f", then CHECKPOINT={os.environ['CHECKPOINT']} python experiments/reward_check_summary.py {work} {out}"),
           "machine": f"{platform.machine()}, 2 cores shared with another study running at the same time (wall "
                      f"times are under that load)",
           "protocol": f"{recipe}; "
                       f"seairl reward-check on {_which(os.environ.get('CHECKPOINT'))}, "
                       "2 episodes per rung, train scenarios",
           "sessions": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    lines = [f"# Reward check: {title}{' with ' + extra if extra else ''}{', ' + note if note else ''} ({res['date']})", "",
             res["protocol"] + (f", plus `{extra}`" if extra else "") + f". Made with `{res['command']}`. "
             f"Machine: {res['machine']}. {_which(os.environ.get('CHECKPOINT')).capitalize()}, mean ± std over seeds "
             "(n per row). ρ: Spearman of Σ reward with the environment's return over the ladder's episodes "
             "(mean over the scenarios); at a start position: the rungs ranked on the same start position, the mean "
             "over positions (a term that depends on the start alone does not count); random/expert: the random policy's Σ over the expert's (— where the "
             "expert's Σ ≤ 0); EPIC: 0 = the environment's reward up to shaping and scale, 0.71 = uncorrelated. "
             "`learner` is what the learner is given (r̂/σ + absorbing tail); `env` is the environment's reward "
             "itself (the reference row).", "",
             "| algo | n | reward | ρ(Σ, return) | ρ without the random rung | ρ at a start position | ρ(Σ, success) | random / expert | EPIC | "
             f"policy {'return' if suite != 'ml5' and get_suite(suite).metric == 'return' else 'success'} start → end | session wall time (s) | check wall time (s) |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for algo in ("seairl", "eairl", "gail"):
        rs = [r for r in rows if r["algo"] == algo]
        if not rs:
            continue
        for name in REWARDS:
            cells = [pm([r["summary"][name][k] for r in rs], ".2f" if k in ("random_fraction", "epic") else "+.2f")
                     for k in KEYS]
            cells.insert(1, pm([r["spearman_without_random"][name] for r in rs], "+.2f"))
            wall = pm([r["check_seconds"] for r in rs], ".0f") if name == "r" else ""
            fmt = ".0f" if suite != "ml5" and get_suite(suite).metric == "return" else ".2f"
            succ = (pm([r["start_success"] for r in rs], fmt) + " → " + pm([r["final_success"] for r in rs], fmt)) if name == "r" else ""
            train = pm([r["train_seconds"] for r in rs], ".0f") if name == "r" else ""
            lines.append(f"| {algo} | {len(rs)} | {name} | " + " | ".join(cells) + f" | {succ} | {train} | {wall} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
