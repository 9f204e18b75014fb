"""Do sessions trained with the same command give the same numbers? For each pair (the first session against every
other), the first iteration and metric where their metrics.parquet rows differ, over the iterations both have
(wall-clock columns left out, and the eval/ columns: a shorter run evaluates at its own last iteration; the
evaluations are compared instead through evals.parquet at the iterations both evaluated). Writes OUT.json / OUT.md.
    NOTE="what the sessions are" python experiments/same_seed.py OUT SESSION SESSION [SESSION ...]
"""
import os
import sys
import time
from pathlib import Path

import pandas as pd

from _common import write_results
from seairl.io.sessions import read_table


def first_difference(a: pd.DataFrame, b: pd.DataFrame) -> dict | None:
    cols = [c for c in a.columns if c in b.columns and a[c].dtype != object and "time" not in c and "wall" not in c
            and not c.startswith("eval/")]
    a, b = a.set_index("iteration"), b.set_index("iteration")
    for it in sorted(set(a.index) & set(b.index)):
        for c in cols:
            if c == "iteration":
                continue
            x, y = a.at[it, c], b.at[it, c]
            if not (x == y or (pd.isna(x) and pd.isna(y))):
                return {"iteration": int(it), "metric": c, "first": float(x), "other": float(y)}
    return None


def build(sessions: list[Path]) -> dict:
    ref, ref_ev = read_table(sessions[0], "metrics"), read_table(sessions[0], "evals")
    rows = []
    for s in sessions[1:]:
        m, ev = read_table(s, "metrics"), read_table(s, "evals")
        common = sorted(set(ref["iteration"]) & set(m["iteration"]))
        both = sorted(set(ref_ev["iteration"]) & set(ev["iteration"]))
        keys = ["iteration", "scenario", "mean_return"]
        same_evals = ref_ev[ref_ev["iteration"].isin(both)][keys].reset_index(drop=True).equals(
            ev[ev["iteration"].isin(both)][keys].reset_index(drop=True))
        rows.append({"session": str(s), "iterations_compared": len(common), "last_compared": int(max(common)),
                     "first_difference": first_difference(ref, m), "evaluations_compared": len(both),
                     "evaluations_equal": bool(same_evals)})
    return {"date": time.strftime("%Y-%m-%d %H:%M"), "reference": str(sessions[0]), "rows": rows,
            "note": os.environ.get("NOTE", ""),         # what the sessions are
            "command": f"python experiments/same_seed.py {' '.join(sys.argv[1:])}"}


def write_md(res: dict, path: Path) -> None:
    lines = [f"# Same command, same numbers? ({res['date']})", "", __doc__.split("\n    NOTE=")[0].replace("\n", " "),
             "", f"Made with `{res['command']}`. Reference: `{res['reference']}`. {res['note']}", "",
             "| session | iterations compared | first difference | evaluations compared | equal |", "|---|---:|---|---:|---|"]
    for r in res["rows"]:
        d = r["first_difference"]
        lines.append(f"| `{r['session']}` | {r['iterations_compared']} (0-{r['last_compared']}) | "
                     + ("none: every metric equal" if d is None else
                        f"iteration {d['iteration']}, {d['metric']}: {d['first']:.6g} vs {d['other']:.6g}")
                     + f" | {r['evaluations_compared']} | {'yes' if r['evaluations_equal'] else 'no'} |")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    write_results(build([Path(p) for p in sys.argv[2:]]), Path(sys.argv[1]), write_md)
