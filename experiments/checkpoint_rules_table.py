"""Which checkpoint's reward re-optimises best on Hopper (issue 50, lever (c)), per seed, from the committed results
files (runs nothing): for every EAIRL / SEAIRL session from scratch, the final return of a new PPO policy (500k steps,
tuning positions) on the frozen reward of the final checkpoint, of checkpoint 100 and of the imitation checkpoint
(`--checkpoint imitation`, the rule fixed before seeds 3-8 were run), beside the oracle's (Hopper's own reward, the
same learner, c and budget), with what each frozen reward pays the new policy over the expert (paid.json; files older
than paid.json have none). The imitation iteration is the time-to-quality files' first evaluation ≥ 0.9 × the
demonstrations' return — the same rule — and, with a checkpoint every 10 iterations, the imitation checkpoint's
number (newer results files record the checkpoint each run froze; where they do, it is read from there). Where it is 100, the checkpoint-100 run *is* the imitation run (same reward, same seed: the runs are
identical) and a cell missing from one is filled from the other, marked "=".
    python experiments/checkpoint_rules_table.py OUT
"""
import glob
import json
import sys
import time
from pathlib import Path

import numpy as np

from _common import pm, write_results

RESULTS = Path("docs/results")
RULES = {"oracle-reopt-ppo-500k": "oracle", "reopt-ppo-500k": "final", "reopt-ppo-500k-ckpt-000100": "checkpoint 100",
         "reopt-ppo-500k-imitation": "imitation"}
ORDER = ("oracle", "final", "checkpoint 100", "imitation")


def build() -> dict:
    cells, files = {}, sorted(glob.glob(str(RESULTS / "reopt_hopper_scratch_nobc_*ppo500k*.json")))
    for f in files:
        for r in json.loads(Path(f).read_text())["rows"]:
            rule = RULES.get(r["run"])
            if rule is None or r["algo"] not in ("eairl", "seairl"):
                continue
            cells.setdefault((r["algo"], int(r["seed"])), {})[rule] = {
                "final": float(r["final"]), "paid": r.get("paid_ratio"), "wall_s": r.get("wall_s"), "file": Path(f).name,
                "checkpoint": r.get("checkpoint")}        # files older than the reader's checkpoint column: none
    imitation, expert = {}, None
    for f in sorted(glob.glob(str(RESULTS / "time_to_quality_hopper_ppo*.json"))):
        ttq = json.loads(Path(f).read_text())
        expert = ttq["target"] / 0.9            # the demonstrations' mean return (the same demos in every file)
        for r in ttq["rows"]:
            if r.get("iteration") is not None:
                imitation[(r["algo"], int(r["seed"]))] = int(r["iteration"])
    rows = []
    for (algo, seed), c in sorted(cells.items()):
        ck = (c.get("imitation") or {}).get("checkpoint")    # the run's own record first, then the time-to-quality file
        it = int(ck.removeprefix("ckpt-").removesuffix(".pt")) if ck and ck.startswith("ckpt-") else imitation.get((algo, seed))
        if it == 100:                       # the same run under two names
            for a, b in (("checkpoint 100", "imitation"), ("imitation", "checkpoint 100")):
                if a not in c and b in c:
                    c[a] = {**c[b], "same_as": b}
        rows.append({"algo": algo, "seed": seed, "imitation_iteration": it, **{k: c.get(k) for k in ORDER}})
    return {"date": time.strftime("%Y-%m-%d %H:%M"), "rows": rows, "expert_return": expert,
            "aggregates": aggregates(rows, expert), "files": [Path(f).name for f in files],
            "command": f"python experiments/checkpoint_rules_table.py {' '.join(sys.argv[1:])}"}


def aggregates(rows: list[dict], expert: float) -> list[dict]:
    """Per algorithm and rule, over the seeds that have the run: n, return, learned / oracle, mean over the oracle's
    mean, how many seeds reach 0.8 × their oracle and 0.8 × the demonstrations' return, median wall seconds."""
    out = []
    for algo in sorted({r["algo"] for r in rows}):
        rs = [r for r in rows if r["algo"] == algo]
        for rule in ORDER:
            have = [r for r in rs if r[rule] is not None]
            if not have:
                continue
            ret = [r[rule]["final"] for r in have]
            paired = [r for r in have if r["oracle"]] if rule != "oracle" else []
            ratio = [r[rule]["final"] / r["oracle"]["final"] for r in paired]
            walls = [r[rule]["wall_s"] for r in have if r[rule].get("wall_s") and not r[rule].get("same_as")]
            out.append({"algo": algo, "rule": rule, "n": len(have), "return": pm(ret, ".0f", ".0f"),
                        "ratio": pm(ratio) if paired else "—",
                        "of_means": (f"{np.mean([r[rule]['final'] for r in paired]) / np.mean([r['oracle']['final'] for r in paired]):.2f}"
                                     if paired else "—"),
                        "over_oracle": f"{sum(x >= 0.8 for x in ratio)} of {len(ratio)}" if paired else "—",
                        "over_expert": f"{sum(x >= 0.8 * expert for x in ret)} of {len(ret)}",
                        "wall_s": f"{np.median(walls):.0f}" if walls else "—"})
    return out


def fmt(c: dict | None) -> str:
    if c is None:
        return "—"
    return (("= " if c.get("same_as") else "") + f"{c['final']:,.0f}"
            + (f" ({c['paid']:.2f})" if c["paid"] is not None else ""))


def write_md(res: dict, path: Path) -> None:
    lines = [f"# Which checkpoint's reward re-optimises on Hopper, per seed ({res['date']})", "",
             __doc__.split("\n    python")[0].replace("\n", " "), "",
             f"Made with `{res['command']}`. Seeds 0-2: the time-to-quality sessions; checkpoint 100 was chosen on "
             "them. Seeds 3-5 (EAIRL, SEAIRL) and 6-8 (SEAIRL): `experiments/imitation_reopt_study.sh`, the same "
             "recipe. The sessions of seeds 6-8, and of seed 5's checkpoint-100 run, were trained again on 2026-12-25 "
             "after a machine restart lost the first ones ([time_to_quality_hopper_ppo_seairl_s678_rerun]"
             "(time_to_quality_hopper_ppo_seairl_s678_rerun.md)): they differ from the lost ones although the same command "
             "run twice now repeats exactly, so they are new draws of the recipe; a re-optimisation repeats too (seed 7's checkpoint-100 and imitation runs, the same "
             "checkpoint, end at the same return), and the oracle reads no learned reward (seeds 6-7's oracles repeat the "
             "lost runs' 3,592 / 3,572). Each cell: the new policy's final return (in brackets what its frozen reward pays it over the "
             "expert). Runs two at a time on the 2-core machine. Read from: " + ", ".join(res["files"]) + ".", "",
             "| algo | seed | imitation iteration | oracle | final | checkpoint 100 | imitation |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in res["rows"]:
        lines.append(f"| {r['algo']} | {r['seed']} | {r['imitation_iteration'] or '—'} | "
                     + " | ".join(fmt(r[k]) for k in ORDER) + " |")
    lines += ["", "Over the seeds that have the run: mean ± std of the return; per seed learned / oracle, mean ± std; "
              "the mean return over the oracle's mean return on the same seeds; the number of seeds ≥ 0.8 × their "
              f"oracle (issue 50's bar); the number ≥ 0.8 × the demonstrations' return ({0.8 * res['expert_return']:,.0f}: "
              "the oracle itself is bimodal, so a learned reward can beat a weak oracle by standing still):", "",
              "| algo | rule | n | return | learned / oracle | mean / the oracle's mean | seeds ≥ 0.8 × oracle "
              "| seeds ≥ 0.8 × expert | wall s (median) |",
              "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for a in res["aggregates"]:
        lines.append(f"| {a['algo']} | {a['rule']} | {a['n']} | {a['return']} | {a['ratio']} | {a['of_means']} | "
                     f"{a['over_oracle']} | {a['over_expert']} | {a['wall_s']} |")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    write_results(build(), Path(sys.argv[1]), write_md)
