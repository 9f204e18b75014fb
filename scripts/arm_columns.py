"""The derived columns of the findings log's EAIRL + SAC arm tables (docs/findings.md) ("EAIRL from scratch with SAC", "What that 0.93
comes from"), from one arm's sessions.

    .venv/bin/python scripts/arm_columns.py sessions/bench-sac-eairl-scratch-<arm> [--expert R]

For the sessions of one ``python experiments/sac_vs_ppo.py`` run (one sub-folder per seed), reads each
session's ``evals.parquet`` and ``metrics.parquet`` (through the one reading API,
:func:`seairl.io.sessions.read_table`) and prints:

* the final return per seed (the last evaluation: the final checkpoint's), mean ± std over seeds (the
  population std, as ``experiments/sac_vs_ppo.py`` reports it), / the expert's return (``--expert``, by default
  :func:`seairl.data.demos.expert_level` of the first session's demonstrations file, as the bench reads it);
* the mean of every evaluation after the start (env_step > 0: the in-training ones and the final),
  averaged over the seeds;
* the share of those evaluations (all seeds pooled) at 950–1,100 (on Hopper: upright for the
  1,000-step horizon without going anywhere), below 100 (falling at once) and above 2,000;
* per seed, the share of logged iterations in which "a fall paid": the rollout's mean r̂ per step
  (``reward/r_hat_mean``) below r̂ at the absorbing state (``reward/absorbing_r_hat``).

``--learner sac`` (or ``ppo``) reads only that learner's sessions (a run with ``--learners sac ppo`` holds both).
``--until N`` reads only what was logged up to env step N (a run cut short, compared with a finished
one at equal steps: then "final" is the last evaluation at or before N, not a final checkpoint).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from seairl.data.demos import expert_level  # noqa: E402
from seairl.io.sessions import read_config, read_table  # noqa: E402


def arm_columns(folder: Path, expert: float, until: int | None = None, learner: str | None = None) -> dict:
    dirs = sorted(p for p in folder.iterdir() if (p / "evals.parquet").exists())
    if learner is not None:
        unknown = [p.name for p in dirs if not (p / "config.json").exists()]
        if unknown:
            raise SystemExit(f"{folder}: {', '.join(unknown)} {'has' if len(unknown) == 1 else 'have'} no config.json, "
                             f"so {'its' if len(unknown) == 1 else 'their'} learner is unknown: drop --learner")
        dirs = [p for p in dirs if read_config(p).learner == learner]
    if not dirs:
        raise SystemExit(f"{folder}: no session with an evals.parquet in it"
                         + ("" if learner is None else f" whose learner is {learner}"))
    finals, evals, paid = {}, [], {}
    for d in dirs:
        ev = read_table(d, "evals").groupby("env_step", as_index=False)["mean_return"].mean().sort_values("env_step")
        m = read_table(d, "metrics")
        if until is not None:
            ev, m = ev[ev["env_step"] <= until], m[m["env_step"] <= until]
        finals[d.name] = float(ev["mean_return"].iloc[-1])
        evals.append(ev.loc[ev["env_step"] > 0, "mean_return"].to_numpy())
        if {"reward/r_hat_mean", "reward/absorbing_r_hat"} <= set(m.columns):
            both = m[["reward/r_hat_mean", "reward/absorbing_r_hat"]].dropna()
            paid[d.name] = float((both["reward/r_hat_mean"] < both["reward/absorbing_r_hat"]).mean()) if len(both) else float("nan")
    pooled = np.concatenate(evals)
    f = np.array(list(finals.values()))
    return {"sessions": [d.name for d in dirs], "final": finals, "final_mean": float(f.mean()),
            "final_std": float(f.std()), "final_over_expert": float(f.mean() / expert),
            "mean_of_evaluations_after_start": float(np.mean([e.mean() for e in evals])),
            "evaluations": int(len(pooled)),
            "share_950_1100": float(((pooled >= 950) & (pooled <= 1100)).mean()),
            "share_below_100": float((pooled < 100).mean()), "share_above_2000": float((pooled > 2000).mean()),
            "fall_paid_share": paid}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path, help="the bench run's --sessions-dir (one session per seed in it)")
    ap.add_argument("--expert", type=float, default=None,
                    help="the expert's return the final is divided by (default: the mean return recorded in the "
                         "first session's demonstrations file)")
    ap.add_argument("--until", type=int, default=None, metavar="N",
                    help="only what was logged up to env step N (a run cut short, at equal steps with a finished one)")
    ap.add_argument("--learner", choices=["sac", "ppo"], default=None,
                    help="only the sessions of this learner (a bench run with --learners sac ppo holds both)")
    a = ap.parse_args(argv)
    if not a.folder.is_dir():
        ap.error(f"{a.folder}: not a folder")
    if a.expert is None:
        first = next((p for p in sorted(a.folder.iterdir()) if (p / "config.json").exists()), None)
        level = expert_level(read_config(first).demos) if first else None
        if not level:
            ap.error(f"{a.folder}: no session whose demonstrations file records the expert's return; give --expert")
        a.expert = float(level["mean_return"])
    r = arm_columns(a.folder, a.expert, a.until, a.learner)
    per_seed = " / ".join(f"{v:,.0f}" for v in r["final"].values())
    print(("" if a.until is None else f"up to env step {a.until:,}: ") + f"final {r['final_mean']:,.0f} ± {r['final_std']:,.0f} ({r['final_over_expert']:.2f} of {a.expert:,.0f}); per seed {per_seed}")
    print(f"mean of the {r['evaluations'] // len(r['sessions'])} evaluations after the start (per seed, then over seeds): "
          f"{r['mean_of_evaluations_after_start']:,.0f}")
    print(f"evaluations at 950-1,100 / below 100 / above 2,000: {100 * r['share_950_1100']:.0f} % / "
          f"{100 * r['share_below_100']:.0f} % / {100 * r['share_above_2000']:.0f} % of {r['evaluations']}")
    print("iterations where a fall paid (per seed): " + " / ".join(f"{100 * v:.0f} %" for v in r["fall_paid_share"].values()))


if __name__ == "__main__":
    main()
