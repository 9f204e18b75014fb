"""Issue 50's lever table: every reward lever measured so far, one row per (lever, suite, algorithm), read from the
committed results files (nothing is re-run). Each lever row sits beside the baseline measured in the same study (the
file it was compared with when it was decided), so a row's two numbers share a recipe, code and start positions.

Ladder rows (`seairl reward-check`): ρ(Σ learner reward, return) pooled over the ladder, ρ at a start position where
the file has it, and the random policy's Σ over the expert's, mean ± std over seeds. Re-optimisation rows (`seairl
transfer --scenarios train`): the new policy's final return over the oracle's, per seed, then mean ± std.

    python experiments/reward_levers.py [OUT_STEM]        (default docs/results/reward_levers)
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from _common import pm, write_results

R = Path("docs/results")

# (lever, setting, suite, results file, baseline file (None: the row is its own reference), decision)
LADDER = [
    ("(a) state-only reward", "--reward-inputs state", "ml5", "reward_check_ml5_state", "reward_check_ml5_quickstart",
     "removed"),
    ("(b) random-policy negatives", "2,048 rows", "ml5", "reward_check_ml5_random_negatives",
     "reward_check_ml5_quickstart", "default (SEAIRL, EAIRL)"),
    ("(b) random-policy negatives", "2,048 rows", "mt10", "reward_check_mt10_random_negatives", "reward_check_mt10",
     "default"),
    ("(b) random-policy negatives", "2,048 rows", "fetch", "reward_check_fetch_random_negatives", "reward_check_fetch",
     "default"),
    ("(b) random-policy negatives", "2,048 rows", "hopper", "reward_check_hopper_random_negatives",
     "reward_check_hopper", "default (chosen on ML5; lower ρ here)"),
    ("(b) more random negatives", "8,192 rows", "ml5", "reward_check_ml5_random_negatives8192",
     "reward_check_ml5_random_negatives", "no gain (2,048 kept)"),
    ("(b) replay of past rollouts", "--disc-replay 8", "ml5", "reward_check_ml5_disc_replay8",
     "reward_check_ml5_quickstart", "removed"),
    ("(b) noisy-start negatives", "pretrained π + N(0, 0.5²)", "ml5", "reward_check_ml5_noisy_negatives05",
     "reward_check_ml5_default_1225", "no gain (not an option)"),
    ("(c) earlier checkpoint", "checkpoint 10 of 20", "ml5", "reward_check_ml5_random_negatives_ckpt10",
     "reward_check_ml5_random_negatives", "ranks as the final"),
    ("(c) mean of the last 3 checkpoints", "--ensemble 3", "ml5", "reward_check_ml5_random_negatives_ensemble3",
     "reward_check_ml5_random_negatives", "ranks as the final"),
    ("(c) earlier checkpoint", "checkpoint 100 of 293", "hopper", "reward_check_hopper_scratch_nobc_ckpt100",
     "reward_check_hopper_scratch_nobc", "see re-optimisation"),
    ("(d) reward without the BC term", "--bc-weight 0", "ml5", "reward_check_ml5_bc0", "reward_check_ml5_quickstart",
     "no gain"),
    ("(e) the absorbing state's logit", "D's logit at s_a without log π (a bug fix)", "hopper",
     "reward_check_hopper_absorbing_fix", "reward_check_hopper_random_negatives", "fixed (not a switch)"),
    ("posterior: decoder state dropout", "--vae-state-dropout 0.9", "ml5", "reward_check_ml5_state_dropout90",
     "reward_check_ml5_quickstart", "default for the posterior (issue 52)"),
]
# (lever, setting, suite, results file, baseline file, decision)
REOPT = [
    ("(b) random-policy negatives", "the default recipe, 2,048 rows", "hopper", "reopt_hopper_neg_ppo500k",
     "reopt_hopper_ppo500k", "default"),
    ("(e) the absorbing state's logit", "a bug fix, the default recipe", "hopper", "reopt_hopper_absorbing_fix_ppo500k",
     "reopt_hopper_neg_ppo500k", "fixed (not a switch)"),
    ("(d) reward trained from scratch, no BC term", "--init scratch --bc-weight 0, 600k", "hopper",
     "reopt_hopper_scratch_nobc_seairl_ppo500k", "reopt_hopper_keep_start_seairl_ppo500k", "not told apart"),
    ("(d) reward trained from scratch, no BC term", "--init scratch --bc-weight 0, 600k", "hopper",
     "reopt_hopper_scratch_nobc_eairl_ppo500k", None, ""),
    ("(c) earlier checkpoint, from scratch", "checkpoint 100 (205k of 600k)", "hopper",
     "reopt_hopper_scratch_nobc_seairl_ppo500k_ckpt100", "reopt_hopper_scratch_nobc_seairl_ppo500k",
     "a candidate on 3 seeds; not over 5 (below)"),
    ("(c) earlier checkpoint, from scratch", "checkpoint 100 (205k of 600k)", "hopper",
     "reopt_hopper_scratch_nobc_eairl_ppo500k_ckpt100", "reopt_hopper_scratch_nobc_eairl_ppo500k", "not told apart"),
    ("(c) earlier checkpoint, default recipe", "checkpoint 100", "hopper",
     "reopt_hopper_keep_start_seairl_ppo500k_ckpt100", "reopt_hopper_keep_start_seairl_ppo500k", "loses"),
    ("re-optimisation with SAC (ML5)", "the default recipe, SAC 200k", "ml5", "reopt_ml5_sac200k_s0", None, ""),
]


def ladder(stem: str) -> dict[str, dict]:
    """Per algorithm: n, ρ pooled / at a start position / random ÷ expert of what the learner sees, training s."""
    d = json.loads((R / f"{stem}.json").read_text())
    out = {}
    for algo in sorted({s["algo"] for s in d["sessions"]}):
        ss = [s for s in d["sessions"] if s["algo"] == algo]
        lrn = [s["summary"]["learner"] for s in ss]
        out[algo] = {"n": len(ss), "rho": pm([x["spearman_return"] for x in lrn]),
                     "rho_start": pm([x.get("spearman_return_paired") for x in lrn]),
                     "random": pm([x["random_fraction"] for x in lrn]),
                     "train_s": pm([s.get("train_seconds") for s in ss], ".0f", ".0f")}
    return out


def reopt(stem: str) -> dict[str, dict]:
    """Per algorithm: n, learned / oracle, the learned runs' median wall seconds; {} where the file is not there."""
    p = R / f"{stem}.json"
    if not p.exists():
        return {}
    out = {}
    for rows in json.loads(p.read_text())["table"].values():
        for r in rows:
            out[r["algo"]] = {"n": r["n"], "ratio": r["ratio"], "learned": r["learned"], "oracle": r["oracle"],
                              "paid": r.get("paid", "—"),
                              "wall_s": f"{r['learned_wall_s']:.0f}" if r.get("learned_wall_s") else "—"}
    return out


RULES = "reopt_hopper_checkpoint_rules"   # lever (c) per seed: experiments/checkpoint_rules_table.py
RULE_SETTINGS = {"checkpoint 100": "checkpoint 100 (fixed on seeds 0-2)",
                 "imitation": "--checkpoint imitation (fixed before seeds 3-8)"}


def rules() -> list[dict]:
    """Lever (c)'s rows from the per-seed checkpoint-rules table, each beside the final checkpoint on the same seeds'
    sessions; [] where the file is not there."""
    p = R / f"{RULES}.json"
    if not p.exists():
        return []
    agg = json.loads(p.read_text())["aggregates"]
    final = {a["algo"]: a for a in agg if a["rule"] == "final"}

    def num(a):
        return f"{a['ratio']} ({a['return']}; mean / oracle's {a['of_means']}; {a['over_oracle']} seeds ≥ 0.8)"

    return [{"kind": "re-optimisation", "lever": "(c) which checkpoint's reward, per seed", "setting": RULE_SETTINGS[a["rule"]],
             "suite": "hopper", "algo": a["algo"], "n": a["n"], "value": num(a),
             "baseline": num(final[a["algo"]]) if a["algo"] in final else "—",
             "wall": f"{a['wall_s']} / {final.get(a['algo'], {}).get('wall_s', '—')}", "decision": "not told apart",
             "file": RULES, "baseline_file": RULES} for a in agg if a["rule"] in RULE_SETTINGS]


def link(stem: str | None) -> str:
    return "—" if stem is None else f"[{stem}]({stem}.md)"


def build() -> dict:
    rows = []
    for lever, setting, suite, f, base, decision in LADDER:
        got, ref = ladder(f), ladder(base) if base else {}
        for algo, g in got.items():
            b = ref.get(algo, {})
            rows.append({"kind": "ladder", "lever": lever, "setting": setting, "suite": suite, "algo": algo, "n": g["n"],
                         "value": f"{g['rho']} (start {g['rho_start']}); random/expert {g['random']}",
                         "baseline": f"{b['rho']} (start {b['rho_start']}); random/expert {b['random']}" if b else "—",
                         "wall": f"{g['train_s']} / {b.get('train_s', '—')}", "decision": decision,
                         "file": f, "baseline_file": base})
    for lever, setting, suite, f, base, decision in REOPT:
        got, ref = reopt(f), reopt(base) if base else {}
        for algo, g in got.items():
            b = ref.get(algo, {})
            rows.append({"kind": "re-optimisation", "lever": lever, "setting": setting, "suite": suite, "algo": algo,
                         "n": g["n"], "value": f"{g['ratio']} ({g['learned']} vs {g['oracle']}; paid {g['paid']})",
                         "baseline": f"{b['ratio']} ({b['learned']})" if b else "—",
                         "wall": f"{g['wall_s']} / {b.get('wall_s', '—')}", "decision": decision,
                         "file": f, "baseline_file": base})
    rows += rules()
    return {"date": time.strftime("%Y-%m-%d %H:%M"), "command": "python experiments/reward_levers.py", "rows": rows}


def write_md(res: dict, path: Path) -> None:
    lines = [f"# Issue 50's reward levers, one table ({res['date']})", "", __doc__.split("\n\n")[0].replace("\n", " "),
             "", "Ladder rows: ρ of what the learner sees (r̂ / σ with the absorbing tail), pooled (at a start "
             "position), and the random policy's Σ over the expert's; re-optimisation rows: the learned reward's "
             "final return over the oracle's (their returns; paid = the new policy's Σ of the frozen reward over the "
             "expert's, where the runs wrote it). Wall: the lever's sessions' training seconds (ladder) or one "
             "re-optimisation run's median seconds, then the baseline's; those studies ran two at a time, some "
             "beside other work (each file says).", "",
             "| measure | lever | setting | suite | algo | n | lever's number | baseline's | wall s (lever / baseline) | "
             "decision | files |", "|---|---|---|---|---|---:|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(f"| {r['kind']} | {r['lever']} | {r['setting']} | {r['suite']} | {r['algo']} | {r['n']} | "
                     f"{r['value']} | {r['baseline']} | {r['wall']} | {r['decision']} | {link(r['file'])} vs "
                     f"{link(r['baseline_file'])} |")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    write_results(build(), Path(sys.argv[1] if len(sys.argv) > 1 else R / "reward_levers"), write_md)
