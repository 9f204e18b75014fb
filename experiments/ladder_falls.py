"""Where a Hopper reward check's ladder ρ is lost (issue 50): Spearman ρ(Σ learner reward, return) over the episodes
that fell and over those that lasted the horizon, separately, beside the pooled ρ, and ρ(Σ learner reward, episode
length) among the falls. Reads stored checks (`seairl reward-check`), runs nothing.
    python experiments/ladder_falls.py OUT CHECK.json [CHECK.json ...]
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from _common import pm, write_results


def rho(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    return None if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0 else float(spearmanr(x, y)[0])


def split(path: Path) -> dict:
    d = json.loads(path.read_text())
    eps = d["episodes"]
    horizon = max(e["length"] for e in eps)
    fell = [e for e in eps if e["length"] < horizon]
    full = [e for e in eps if e["length"] == horizon]
    col = lambda es, k: [e[k] for e in es]  # noqa: E731
    return {"check": str(path), "algo": d["algo"], "checkpoint": d["checkpoint"], "n_fell": len(fell),
            "n_full": len(full), "pooled": rho(col(eps, "sum_learner"), col(eps, "env_return")),
            "fell": rho(col(fell, "sum_learner"), col(fell, "env_return")),
            "full": rho(col(full, "sum_learner"), col(full, "env_return")),
            "fell_vs_length": rho(col(fell, "sum_learner"), col(fell, "length")),
            "full_mean": float(np.mean(col(full, "sum_learner"))) if full else None,
            "fell_mean": float(np.mean(col(fell, "sum_learner"))) if fell else None}


def write_md(res: dict, path: Path) -> None:
    lines = [f"# Where the Hopper ladder's ρ is lost ({res['date']})", "", res["what"], "",
             "| algo | checkpoint | n | episodes that fell / lasted | ρ pooled | ρ among falls | ρ among full episodes | "
             "ρ(Σ, length) among falls | mean Σ, falls | mean Σ, full |", "|---|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    groups = {}
    for r in res["rows"]:
        groups.setdefault((r["algo"], "final" if r["checkpoint"].endswith("293") else "early (ckpt 100 for seeds 0-2, the imitation checkpoint for 3-5)"), []).append(r)
    for (algo, ck), rs in sorted(groups.items()):
        g = lambda k: pm([r[k] for r in rs])  # noqa: E731
        lines.append(f"| {algo} | {ck} | {len(rs)} | {g('n_fell')} / {g('n_full')} | {g('pooled')} | {g('fell')} | "
                     f"{g('full')} | {g('fell_vs_length')} | {pm([r['fell_mean'] for r in rs], '.0f', '.0f')} | "
                     f"{pm([r['full_mean'] for r in rs], '.0f', '.0f')} |")
    lines += ["", "Per check:", ""] + [f"- {r['check']}: pooled {r['pooled']:+.2f}, falls {r['fell'] if r['fell'] is None else round(r['fell'], 2)}, "
                                       f"full {r['full'] if r['full'] is None else round(r['full'], 2)}, Σ vs length among falls "
                                       f"{r['fell_vs_length'] if r['fell_vs_length'] is None else round(r['fell_vs_length'], 2)}"
                                       for r in res["rows"]]
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    checks = [Path(p) for p in sys.argv[2:]]
    write_results({"date": time.strftime("%Y-%m-%d %H:%M"),
                   "what": "Σ learner = Σ of what the learner is given (r̂ / σ with the absorbing tail) per ladder "
                           "episode; an episode fell when it ended before the longest episode of its check (1,000 "
                           "steps on Hopper). Mean ± std over the checks of each row. Made with `python "
                           f"experiments/ladder_falls.py {' '.join(sys.argv[1:])}`.",
                   "rows": [split(c) for c in checks]}, Path(sys.argv[1]), write_md)
