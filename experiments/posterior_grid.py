"""Does a posterior lever cost policy success at the `small` budget? (issue 52)

The reproduction grid's SEAIRL cell (``seairl reproduce --budget small``: its steps, config and in-training
evaluations) on MT10, ML5 (train scenarios; no transfer phase) and Fetch, 3 seeds, once per arm: ``base``
(today's default) and each arm's extra TrainConfig fields, both run at this commit so that they differ only by the
arm. The final checkpoint is evaluated on the tuning positions (5,000,000+: what a default is chosen on) and on
the grid's final-evaluation positions (3,000,000+, reported beside, not chosen on), as many episodes as the grid's
final evaluation. Each session also gets ``seairl posterior-check``.

    python experiments/posterior_grid.py run WORKDIR ARM SUITE SEED [ALGO]   # one session (resumable: done = kept;
                                                                           # ALGO seairl by default, or digail)
    python experiments/posterior_grid.py jobs                           # the job lines, for xargs -P 2
    python experiments/posterior_grid.py tune WORKDIR                   # the tuning evaluation of sessions without one
    python experiments/posterior_grid.py summary WORKDIR OUT            # docs/results/<OUT>.{json,md}

    python experiments/posterior_grid.py jobs | xargs -P 2 -L 1 python experiments/posterior_grid.py run runs/pgrid
"""
from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")     # before numpy loads: one thread per session, as the grid's workers
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import pm, write_results  # noqa: E402

ARMS = {"base": {"vae_state_dropout": 0.0}, "sdrop90": {"vae_state_dropout": 0.9},   # base: the default before 2026-12-24
        "free3": {"posterior_order": "free", "latent_dim": 3}, "l2rk4": {"posterior_order": "left-to-right", "latent_dim": 4}}
"""base / sdrop90: the 2026-12-24 study (docs/results/posterior_grid_small); free3 (the default before 2026-12-25) /
l2rk4 (a left-to-right order on c with K = 4, Fetch's number of phases; Fetch's default since): the 2026-12-25 one
on Fetch (docs/results/posterior_grid_small_l2r; its SEAIRL free3 rows ran as the default of the time, {})."""
SUITES = ("ml5", "mt10", "fetch")
SEEDS = (0, 1, 2)
ALGO = "seairl"


def run(work: Path, arm: str, suite: str, seed: int, algo: str = ALGO) -> None:
    from seairl.io.sessions import write_json
    from seairl.run.reproduce import BUDGETS, Job, final_episodes
    from seairl.training.evaluation import evaluate_session
    from seairl.training.trainer import Trainer
    from seairl.analysis.posterior_check import posterior_check

    root = work / arm
    out = root / f"{algo}-{suite}-s{seed}" / "posterior_grid.json"
    if out.exists():
        return
    demos = work / f"{suite}_demos.npz"
    if not demos.exists():
        raise SystemExit(f"error: {demos} is missing: make it with `seairl demos --suite {suite} "
                         f"--episodes-per-scenario 20 --out {demos}`")
    job = Job(algo, suite, seed, "small", str(root.absolute()), str(demos.absolute()))
    cfg = dataclasses.replace(job.config(), **ARMS[arm])
    t0 = time.time()
    if (job.root / "config.json").exists():
        tr = Trainer.resume(job.root, progress=False)
    else:
        tr = Trainer(cfg, progress=False)
    tr.train()
    train_s = time.time() - t0
    final = evaluate_session(job.root, episodes=final_episodes(BUDGETS["small"], suite), seed=3_000_000,
                             name="final", overwrite=True)
    pc = posterior_check(job.root, overwrite=True)
    write_json(out, {"algo": algo, "arm": arm, "options": ARMS[arm], "suite": suite, "seed": seed,
                     **tuning(job.root, suite),
                     "success_rate": final["mean_success_rate"], "mean_return": final["mean_return"],
                     "nmi": pc["posterior"]["nmi"], "best_floor_nmi": pc["best_floor_nmi"],
                     "over_segmentation": pc["segments"]["over_segmentation"],
                     "switches_per_100_steps": pc["segments"]["switches_per_100_steps"], "train_wall_s": train_s,
                     "wall_s": time.time() - t0})


TUNING_SEED = 5_000_000      # the tuning positions: what a default is chosen on (the grid's final evaluation: 3,000,000)


def tuning(root: Path, suite: str) -> dict:
    """The final checkpoint on the tuning positions (as many episodes as the grid's final evaluation)."""
    from seairl.run.reproduce import BUDGETS, final_episodes
    from seairl.training.evaluation import evaluate_session
    ev = evaluate_session(root, episodes=final_episodes(BUDGETS["small"], suite), seed=TUNING_SEED, name="tuning",
                          overwrite=True)
    return {"tuning_success": ev["mean_success_rate"], "tuning_return": ev["mean_return"]}


def tune(work: Path) -> None:
    """:func:`tuning` for every finished session of ``work`` that has none yet (sessions run before it existed)."""
    from seairl.io.sessions import write_json
    for p in sorted(work.glob("*/*/posterior_grid.json")):
        d = json.loads(p.read_text())
        if "tuning_success" not in d:
            d.update(tuning(p.parent, d["suite"]))
            write_json(p, d)
            print(p.parent.name, d["arm"], "tuning success", d["tuning_success"], flush=True)


def summary(work: Path, out: Path) -> None:
    rows = [json.loads(p.read_text()) for p in sorted(work.glob("*/*/posterior_grid.json"))]
    res = {"what": "SEAIRL (and DIGAIL where its rows are) at the small grid's budget (train scenarios), per posterior arm: the final checkpoint's "
                   "success on the tuning positions (5,000,000+; chosen on) and on the grid's final positions "
                   "(3,000,000+; beside), NMI(c, phase) and over-segmentation; 3 seeds",
           "date": time.strftime("%Y-%m-%d"), "arms": ARMS, "rows": rows}

    def md(r, path):
        lines = ["# Posterior lever vs policy success at the `small` budget (issue 52)", "",
                 f"{r['what']}. Written by `experiments/posterior_grid.py` on {r['date']}; both arms run at "
                 "the same commit, two sessions at a time on 2 cores (wall time per session beside).", "",
                 "| suite | algo | arm | n | success, tuning positions | success, grid's final positions | NMI(c, phase) "
                 "| best floor | over-segmentation | wall (s) |",
                 "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
        for suite in SUITES:
            for algo in ("seairl", "digail"):
                for arm in ARMS:
                    xs = [x for x in r["rows"] if x["suite"] == suite and x["arm"] == arm and x.get("algo", ALGO) == algo]
                    if not xs:
                        continue
                    lines.append(f"| {suite} | {algo} | {arm} | {len(xs)} | {pm([x.get('tuning_success') for x in xs])} | "
                                 f"{pm([x['success_rate'] for x in xs])} | "
                                 f"{pm([x['nmi'] for x in xs])} | {pm([x['best_floor_nmi'] for x in xs])} | "
                                 f"{pm([x['over_segmentation'] for x in xs])} | "
                                 f"{pm([x['wall_s'] for x in xs], '.0f')} |")
        path.write_text("\n".join(lines) + "\n")

    write_results(res, out, md)


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "run":
        run(Path(sys.argv[2]), sys.argv[3], sys.argv[4], int(sys.argv[5]), *sys.argv[6:7])
    elif cmd == "jobs":
        for seed in SEEDS:
            for suite in SUITES:
                for arm in ARMS:
                    print(arm, suite, seed)
    elif cmd == "tune":
        tune(Path(sys.argv[2]))
    elif cmd == "summary":
        summary(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        raise SystemExit(__doc__)
