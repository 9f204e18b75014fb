"""Does a posterior lever cost policy success at the `small` budget? (issue 52)

The reproduction grid's SEAIRL cell (``seairl reproduce --budget small``: its steps, evaluations and final
evaluation on positions 3,000,000+, the grid's config) on MT10, ML5 (train scenarios; no transfer phase) and
Fetch, 3 seeds, once per arm: ``base`` (today's default) and each arm's extra TrainConfig fields, both run at
this commit so that they differ only by the arm. Each session also gets ``seairl posterior-check``.

    python experiments/posterior_grid.py run WORKDIR ARM SUITE SEED     # one session (resumable: done = kept)
    python experiments/posterior_grid.py jobs                           # the job lines, for xargs -P 2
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

ARMS = {"base": {}, "sdrop90": {"vae_state_dropout": 0.9}}
SUITES = ("ml5", "mt10", "fetch")
SEEDS = (0, 1, 2)
ALGO = "seairl"


def run(work: Path, arm: str, suite: str, seed: int) -> None:
    from seairl.io.sessions import write_json
    from seairl.run.reproduce import BUDGETS, Job, final_episodes
    from seairl.training.evaluation import evaluate_session
    from seairl.training.trainer import Trainer
    from seairl.analysis.posterior_check import posterior_check

    root = work / arm
    out = root / f"{ALGO}-{suite}-s{seed}" / "posterior_grid.json"
    if out.exists():
        return
    demos = work / f"{suite}_demos.npz"
    if not demos.exists():
        raise SystemExit(f"error: {demos} is missing: make it with `seairl demos --suite {suite} "
                         f"--episodes-per-scenario 20 --out {demos}`")
    job = Job(ALGO, suite, seed, "small", str(root.absolute()), str(demos.absolute()))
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
    write_json(out, {"arm": arm, "options": ARMS[arm], "suite": suite, "seed": seed,
                     "success_rate": final["mean_success_rate"], "mean_return": final["mean_return"],
                     "nmi": pc["posterior"]["nmi"], "best_floor_nmi": pc["best_floor_nmi"],
                     "over_segmentation": pc["segments"]["over_segmentation"],
                     "switches_per_100_steps": pc["segments"]["switches_per_100_steps"], "train_wall_s": train_s,
                     "wall_s": time.time() - t0})


def summary(work: Path, out: Path) -> None:
    rows = [json.loads(p.read_text()) for p in sorted(work.glob("*/*/posterior_grid.json"))]
    res = {"what": "SEAIRL at the small grid's budget (train scenarios), per posterior arm: final success "
                   "(positions 3,000,000+), NMI(c, phase) and over-segmentation; 3 seeds, final checkpoint",
           "date": time.strftime("%Y-%m-%d"), "arms": ARMS, "rows": rows}

    def md(r, path):
        lines = ["# Posterior lever vs policy success at the `small` budget (issue 52)", "",
                 f"{r['what']}. Written by `experiments/posterior_grid.py` on {r['date']}; both arms run at "
                 "the same commit, two sessions at a time on 2 cores (wall time per session beside).", "",
                 "| suite | arm | n | success | NMI(c, phase) | best floor | over-segmentation | wall (s) |",
                 "|---|---|---:|---:|---:|---:|---:|---:|"]
        for suite in SUITES:
            for arm in ARMS:
                xs = [x for x in r["rows"] if x["suite"] == suite and x["arm"] == arm]
                if not xs:
                    continue
                lines.append(f"| {suite} | {arm} | {len(xs)} | {pm([x['success_rate'] for x in xs])} | "
                             f"{pm([x['nmi'] for x in xs])} | {pm([x['best_floor_nmi'] for x in xs])} | "
                             f"{pm([x['over_segmentation'] for x in xs])} | "
                             f"{pm([x['wall_s'] for x in xs], '.0f')} |")
        path.write_text("\n".join(lines) + "\n")

    write_results(res, out, md)


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "run":
        run(Path(sys.argv[2]), sys.argv[3], sys.argv[4], int(sys.argv[5]))
    elif cmd == "jobs":
        for seed in SEEDS:
            for suite in SUITES:
                for arm in ARMS:
                    print(arm, suite, seed)
    elif cmd == "summary":
        summary(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        raise SystemExit(__doc__)
