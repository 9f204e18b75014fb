"""What the frozen reward pays re-optimised policies against the expert (issue 50), for a list of re-optimisation runs:
each run's paid.json (:func:`seairl.analysis.reward_check.paid`; computed and written where a run that predates it has
none; for an oracle run, what the session's latest learned reward pays the policy the environment's reward
trained), one row per run — the new policy's and the expert's mean Σ of what the learner was given, their returns and
success — and per-scenario means.
    python experiments/paid_summary.py OUT RUN_DIR [RUN_DIR ...]       (RUN_DIR: SESSION/transfer/RUN)
"""
import json
import sys
import time
from pathlib import Path

import numpy as np

from _common import write_results


def row(run: Path) -> dict:
    from seairl.analysis.reward_check import PAID, paid
    p = run / PAID
    out = json.loads(p.read_text()) if p.exists() else paid(run, oracle=True)
    if out is None:
        raise SystemExit(f"{run}: not a learned-reward run on the train scenarios")
    return {"run": str(run), "session": run.parent.parent.name, "name": run.name, "checkpoint": out["checkpoint"],
            "policy": out["policy"], "expert": out["expert"], "ratio": out["ratio"], "episodes": out["episodes"]}


def write_md(res: dict, path: Path) -> None:
    lines = [f"# What the frozen reward pays the re-optimised policy, against the expert ({res['date']})", "",
             res["what"], "", "| run | checkpoint | policy: Σ learner reward | return | success | expert: Σ | return | "
             "success | paid, policy / expert |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in res["rows"]:
        p, e = r["policy"], r["expert"]
        ratio = "—" if r["ratio"] is None else f"{r['ratio']:.2f}"
        lines.append(f"| {r['session']}/{r['name']} | {r['checkpoint']} | {p['sum']:,.0f} | {p['return']:,.0f} | "
                     f"{p['success']:.2f} | {e['sum']:,.0f} | {e['return']:,.0f} | {e['success']:.2f} | {ratio} |")
    lines += ["", "Per scenario (mean over its episodes; policy / expert):", ""]
    for r in res["rows"]:
        for scn in dict.fromkeys(e["scenario"] for e in r["episodes"]):
            m = {w: {k: float(np.mean([e[k] for e in r["episodes"] if e["who"] == w and e["scenario"] == scn]))
                     for k in ("sum", "return", "success")} for w in ("policy", "expert")}
            lines.append(f"- {r['session']}/{r['name']}, {scn}: Σ {m['policy']['sum']:,.0f} / {m['expert']['sum']:,.0f}, "
                         f"return {m['policy']['return']:,.0f} / {m['expert']['return']:,.0f}, success "
                         f"{m['policy']['success']:.2f} / {m['expert']['success']:.2f}")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    runs = [Path(p) for p in sys.argv[2:]]
    write_results({"date": time.strftime("%Y-%m-%d %H:%M"),
                   "what": "Per run: 3 episodes per train scenario of the run's final policy (deterministic, c the "
                           "frozen posterior's argmax) and of the built-in expert from the run's evaluation "
                           "positions, each summed under what the new policy was trained on (r̂ / σ with the "
                           "absorbing tail, of the checkpoint the run froze). A ratio well above 1 beside a worse "
                           "policy: the reward is exploited. Made with `python experiments/paid_summary.py "
                           f"{' '.join(sys.argv[1:])}`.",
                   "rows": [row(r) for r in runs]}, Path(sys.argv[1]), write_md)
