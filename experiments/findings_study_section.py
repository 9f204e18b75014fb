"""Regenerate the findings log's "The study at the chosen budget" part (issue 15) from the study's results file.

    python experiments/findings_study_section.py     # after python experiments/transfer_grid.py ... --summarise-only

Reads docs/results/transfer_ml5_study-sac-scratch-200k.json and rewrites docs/findings.md between the headings
"### The study at the chosen budget" and "### How the budget was chosen": the table (per-seed finals, the
zero-shot and BC rows) and the numbers of the reading below it. The reading's claims are written for the
results as they stand (no learned reward transfers); check them by eye when new seeds change the picture.
"""
import itertools
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
R = ROOT / "docs" / "findings.md"
s = open(R).read()
res = json.load(open(ROOT / "docs/results/transfer_ml5_study-sac-scratch-200k.json"))
rows = {r["reward"]: r for r in res["rows"]}
orc = next(r for k, r in rows.items() if k.startswith("oracle"))
lab = {"gail": "GAIL's reward", "digail": "DIGAIL's reward", "eairl": "EAIRL's reward", "seairl": "SEAIRL's reward"}
UP = {"gail": "GAIL", "digail": "DIGAIL", "eairl": "EAIRL", "seairl": "SEAIRL"}
def ps(d): return " / ".join(f"{v:.2f}" for v in d.values())
T = ["| the new policy learns from | seeds | final success (200k steps) | per seed | wall time per run |", "|---|---:|---:|---|---:|"]
for a in ("gail", "digail", "eairl", "seairl"):
    if a in rows:
        r = rows[a]; T.append(f"| {lab[a]} | {r['seeds']} | {r['final'][0]:.2f} ± {r['final'][1]:.2f} | {ps(r['final_per_seed'])} | {r['wall_min']:.0f} min |")
T.append(f"| **oracle** (the environment's reward; SEAIRL's c) | {orc['seeds']} | **{orc['final'][0]:.2f} ± {orc['final'][1]:.2f}** | {ps(orc['final_per_seed'])} | {orc['wall_min']:.0f} min |")
for a, z in res["zero_shot_phase1"].items():
    T.append(f"| {UP[a]}'s phase-1 policy, zero-shot (no transfer) | {len(z)} | {np.mean(z):.2f} ± {np.std(z):.2f} | {' / '.join(f'{x:.2f}' for x in z)} | — |")
b = res["zero_shot_bc"]
T.append(f"| BC's policy, zero-shot | {len(b)} | {np.mean(b):.2f} ± {np.std(b):.2f} | {' / '.join(f'{x:.2f}' for x in b)} | — |")
learned = [rows[a]["final"][0] for a in ("gail", "digail", "eairl", "seairl") if a in rows]
nseeds = sorted({int(k) for r in res["rows"] for k in r["final_per_seed"]})
complete = [sd for sd in nseeds if all(str(sd) in map(str, rows[a]["final_per_seed"]) for a in rows)]
def mean_corr(algo, key, *path, src="correlation"):
    vals = []
    for per in res[src].get(algo, []):
        v = per
        for k in path: v = v[k]
        if v is not None: vals.append(v)
    return np.mean(vals) if vals else float("nan")
step_tr = {a: mean_corr(a, "", "all", "step", "pearson") for a in res["correlation"]}
step_trn = {a: mean_corr(a, "", "all", "step", "pearson", src="correlation_train") for a in res["correlation_train"]}
rnd = {a: mean_corr(a, "", "random", "mean_r_hat_return", src="correlation_train") / mean_corr(a, "", "expert", "mean_r_hat_return", src="correlation_train") for a in res["correlation_train"]}
rsucc = max(p["random"]["success"] for per in res["correlation_train"].values() for p in per)
zs = {a: np.mean(z) for a, z in res["zero_shot_phase1"].items()}
ncorr_tr = {a: len(res["correlation"].get(a, [])) for a in res["correlation"]}
ncorr_trn = {a: len(res["correlation_train"].get(a, [])) for a in res["correlation_train"]}
seeds_txt = (f"seeds {', '.join(map(str, nseeds))}" + ("" if len(complete) == len(nseeds) else
             f"; every reward has seeds {', '.join(map(str, complete))}, the rest as the table's seeds column says"))
more = {a: sum(p["trained"]["mean_r_hat_return"] > p["expert"]["mean_r_hat_return"] for p in res["correlation"][a])
        for a in res["correlation"]}
tot = {a: len(res["correlation"][a]) for a in res["correlation"]}
more_txt = ("in every session" if all(more[a] == tot[a] for a in more) else
            "in " + ", ".join(f"{UP[a]} {more[a]} of {tot[a]}" for a in more) + " sessions")
swap_txt = []
for sd, pairs in sorted(res["latent_swap"].items()):
    parts = []
    for p in pairs:
        c = p["transfer"]["c"]; n = sum(1 for _ in itertools.groupby(c)); top = max(c.count(v) for v in set(c)) / len(c)
        parts.append(f"{p['transfer']['scenario'].replace('-v3', '')} {n} segment{'s' if n > 1 else ''}"
                     + (f" ({top:.0%} one value)" if n > 1 and top >= 0.9 else ""))
    swap_txt.append(f"seed {sd}: " + ", ".join(parts))
complete_txt = ("**All 3 seeds complete** for every row." if len(complete) == 3 else
                f"**{len(complete)} of 3 seeds complete**; the seeds column says how many each row has; the rest is "
                "resumable with the same command.")
study = f'''### The study at the chosen budget: SAC from scratch, 200k steps

[docs/results/transfer_ml5_study-sac-scratch-200k.md](results/transfer_ml5_study-sac-scratch-200k.md) —
`python experiments/transfer_grid.py sessions/reproduce-small --learner sac --init scratch --steps 200000 --eval-every 40
--eval-episodes 10` on the 15 ML5 sessions of a `small` grid made for it on 2026-12-17 (`seairl reproduce --budget
small --suites ml5 --seeds 3`, four invocations, the last at 022cad9 — not the committed grid's sessions; its
results files: [docs/results/data/small-ml5-study/](results/data/small-ml5-study/)). {complete_txt} Evaluated on the reported positions (the transfer
evaluation seeds; 10 episodes per scenario per evaluation, 21 evaluations per run); final = the last evaluation;
mean ± std over seeds; two runs side by side on the 2 cores (SEAIRL seed 0 beside more load, SEAIRL and the oracle seed 2 beside two SAC training sessions, so their wall times are inflated):

{chr(10).join(T)}

Read plainly:

- **At this budget no learned reward transfers, SEAIRL's included, and none transfers better than another**: every
  learned reward ends at {min(learned):.2f}–{max(learned):.2f} while the oracle, with the same learner, c and budget,
  ends at {orc['final'][0]:.2f}. All four end below every method's phase-1 policy run zero-shot
  ({min(zs.values()):.2f}–{max(zs.values()):.2f}) and below BC's ({np.mean(b):.2f}): on the transfer scenarios a policy
  trained on any of these rewards is worse than no transfer at all. The moonshot (SEAIRL ≥ 0.9) is far away.
- **The rewards are exploited, not followed.** Per step, r̂ anti-correlates with the environment's reward on the
  transfer scenarios (Pearson, expert / zero-shot / trained rollouts pooled: {', '.join(f"{UP[a]} {v:+.2f}" for a, v in step_tr.items())}),
  and the trained policy collects more learned reward than the scripted expert does on the same scenarios {more_txt}
  (SEAIRL seed 0: its policy earns more r̂ per step than the oracle's, 4.99 vs 4.34, at a seventh of the oracle's
  environment reward, 0.88 vs 6.38; [docs/results/transfer_budget_search.md](results/transfer_budget_search.md)).
- **Where they were learned, the rewards rank behaviour only weakly** (the control on the train scenarios: expert,
  phase-1 and a uniform-random policy pooled): per-step Pearson {', '.join(f"{UP[a]} {v:+.2f}" for a, v in step_trn.items())},
  but the random policy still earns {min(rnd.values()):.0%}–{max(rnd.values()):.0%} of the expert's Σ r̂ per episode
  while succeeding in {"none" if rsucc == 0 else f"at most {rsucc:.0%}"}. So the learned rewards are weak task rewards on the train scenarios and wrong ones on the
  transfer scenarios, and a learner from scratch finds what they pay for.
- **Swapping pattern (Fig. 7)**: along one expert episode of each transfer scenario the SEAIRL posterior's c forms
  {'; '.join(swap_txt)} (segments of constant c; the expert's true phases beside them in the results file).
  Where c keeps one value through an episode whose expert passes through several phases, the sub-task structure
  the paper's Fig. 7 shows is not recovered.
'''
i = s.index("### The study at the chosen budget")
j = s.index("### How the budget was chosen")
open(R, "w").write(s[:i] + study + "\n" + s[j:])
print(f"docs/findings.md: the study section regenerated ({len(complete)} of 3 seeds complete)")
