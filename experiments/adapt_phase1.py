"""Phase-1 sessions for the few-demonstration adaptation study (issue 53): the reproduction grid's ML5 cell at the
`small` budget (its steps, config and in-training evaluations; ML5's five train scenarios, the grid's 20
demonstrations per scenario), one session per (algorithm, seed), named ``<algo>-s<seed>`` as
``experiments/adapt_study.sh`` expects. A session that already exists elsewhere (e.g. the posterior grid's SEAIRL
cells at today's defaults) is linked with ``link`` instead of trained again.

    python experiments/adapt_phase1.py run PHASE1 DEMOS ALGO SEED    # one session (resumable: finished = kept)
    python experiments/adapt_phase1.py jobs ALGOS...                   # the job lines, for xargs -P 2
    python experiments/adapt_phase1.py link PHASE1 ALGO SEED SESSION   # PHASE1/<algo>-s<seed> -> SESSION

    python experiments/adapt_phase1.py jobs gail digail eairl | \\
        xargs -P 2 -L 1 python experiments/adapt_phase1.py run runs/adapt/phase1 runs/pgrid/ml5_demos.npz
"""
from __future__ import annotations

import dataclasses
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")     # before numpy loads: one thread per session, as the grid's workers
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

SEEDS = (0, 1, 2)


def run(phase1: Path, demos: Path, algo: str, seed: int) -> None:
    from seairl.run.reproduce import Job
    from seairl.training.trainer import Trainer
    root = phase1 / f"{algo}-s{seed}"
    status = root / "status.json"
    if status.exists() and json.loads(status.read_text()).get("state") == "finished":
        return
    if not demos.exists():
        raise SystemExit(f"error: {demos} is missing: make it with `seairl demos --suite ml5 "
                         f"--episodes-per-scenario 20 --out {demos}`")
    cfg = Job(algo, "ml5", seed, "small", str(phase1.absolute()), str(demos.absolute())).config()
    cfg = dataclasses.replace(cfg, session=root.name)
    tr = Trainer.resume(root, progress=False) if (root / "config.json").exists() else Trainer(cfg, progress=False)
    tr.train()


def link(phase1: Path, algo: str, seed: int, session: Path) -> None:
    target = phase1 / f"{algo}-s{seed}"
    if not (session / "config.json").exists():
        raise SystemExit(f"error: {session} is not a session (no config.json)")
    phase1.mkdir(parents=True, exist_ok=True)
    if target.is_symlink() or target.exists():
        raise SystemExit(f"error: {target} exists already; not replaced")
    target.symlink_to(session.resolve())


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "run":
        run(Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4], int(sys.argv[5]))
    elif cmd == "jobs":
        for seed in SEEDS:
            for algo in sys.argv[2:]:
                print(algo, seed)
    elif cmd == "link":
        link(Path(sys.argv[2]), sys.argv[3], int(sys.argv[4]), Path(sys.argv[5]))
    else:
        raise SystemExit(__doc__)
