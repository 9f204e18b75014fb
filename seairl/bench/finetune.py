"""Fine-tuning ablation (issue 12): what each ingredient does to the adversarial phase.

    python -m seairl.bench.finetune --suites fetch ml5 --algos seairl --seeds 3 --workers 2
    python -m seairl.bench.finetune table          # rebuild the results files from the finished sessions

Every (variant, algorithm, suite, seed) is one session at the ``small`` budget's steps for the
suite (ML5: its train scenarios only), trained from the same pretrained start. For each session
it records, on *tuning* positions (seed 5,000,000: never the in-training curves' 1,000,000, the
tables' 3,000,000 or the transfer's 2,000,000, so choosing a default here does not look at any
reported evaluation):

* start: the iteration-0 checkpoint (the pretrained policy), 10 episodes per scenario;
* end: the final checkpoint, the same episodes (the final checkpoint, never the best);
* peak: the best in-training evaluation (reported, not used for choices);
* moved: mean ‖μ_end(s, c) − μ_start(s, c)‖ over the demonstrations' states (c: the posterior's
  pseudo-labels), how far the policy moved from its start;
* wall time of the session.

Sessions go to ``--work`` (default ``sessions/ablation-finetune``; resumable: finished sessions are
skipped); results to ``docs/results/finetune_ablation.json`` and ``.md``.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from pathlib import Path

import numpy as np

TUNING_SEED = 5_000_000

OFF = dict(bc_weight=0.0)        # every ingredient off (the BC term is on by default since this ablation)
VARIANTS: dict[str, dict] = {
    "base": dict(OFF),
    "value-warmup": dict(OFF, disc_warmup_iters=3),
    "grad-penalty": dict(OFF, grad_penalty=10.0),
    "replay": dict(OFF, disc_replay=3),
    "entropy": dict(OFF, lambda_h=1e-3),
    "bc": dict(bc_weight=1.0, bc_anneal_iters=-1),        # -1: anneal over the whole run (the default now)
}


def _job(args) -> dict:
    variant, algo, suite, seed, work, demos = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ["SEAIRL_RERUN"] = "off"
    import torch

    from seairl.core.config import BUDGETS, preset
    from seairl.training.evaluation import evaluate_session, policy_movement
    from seairl.io.sessions import list_checkpoints
    from seairl.training.trainer import Trainer

    name = f"{variant}-{algo}-{suite}-s{seed}"
    root = Path(work) / name
    out_file = root / "ablation.json"
    if out_file.exists():
        return json.loads(out_file.read_text())
    b = BUDGETS["small"]
    steps = b.steps[suite]
    iters = -(-steps // 2048)
    over = dict(VARIANTS[variant])
    if over.get("bc_anneal_iters") == -1:
        over["bc_anneal_iters"] = iters
    scen = ()
    cfg = preset(algo, suite=suite, seed=seed, steps=steps, demos=str(demos), sessions_dir=str(work),
                 session=name, eval_every=max(1, iters // (b.evals + 1)), eval_episodes=b.eval_episodes,
                 scenarios=scen, **over)
    t0 = time.time()
    tr = Trainer.resume(root, progress=False) if (root / "config.json").exists() else Trainer(cfg, progress=False)
    tr.train()
    wall = time.time() - t0
    ck = list_checkpoints(root)
    start = evaluate_session(root, ck[0].name, episodes=10, seed=TUNING_SEED, name="tune-start", overwrite=True)
    end = evaluate_session(root, ck[-1].name, episodes=10, seed=TUNING_SEED, name="tune-end", overwrite=True)
    with torch.no_grad():
        moved = policy_movement(root, ck[0].name, ck[-1].name)
    import pandas as pd
    ev = pd.read_parquet(root / "evals.parquet")
    key = "success_rate" if start["metric"] == "success" else "mean_return"
    per_it = ev.groupby("iteration")[key].mean()
    res = {"variant": variant, "algo": algo, "suite": suite, "seed": seed, "steps": steps, "metric": start["metric"],
           "start": start["mean_success_rate"] if key == "success_rate" else start["mean_return"],
           "end": end["mean_success_rate"] if key == "success_rate" else end["mean_return"],
           "peak_in_training": float(per_it.max()), "moved": moved, "wall_s": wall, "overrides": over}
    out_file.write_text(json.dumps(res, indent=2))
    return res


def _table(rows: list[dict]) -> str:
    import pandas as pd

    df = pd.DataFrame(rows)
    lines = ["| variant | algo | suite | metric | start | end | end − start | peak (in training) | moved | wall (min) | seeds |",
             "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for (suite, algo, variant), g in df.groupby(["suite", "algo", "variant"], sort=False):
        fmt = (lambda x: f"{x:.2f}") if g["metric"].iloc[0] == "success" else (lambda x: f"{x:,.0f}")
        d = g["end"] - g["start"]
        lines.append(f"| {variant} | {algo} | {suite} | {g['metric'].iloc[0]} | {fmt(g['start'].mean())} ± {fmt(g['start'].std(ddof=0))} "
                     f"| {fmt(g['end'].mean())} ± {fmt(g['end'].std(ddof=0))} | {fmt(d.mean())} ± {fmt(d.std(ddof=0))} "
                     f"| {fmt(g['peak_in_training'].mean())} | {g['moved'].mean():.3f} | {g['wall_s'].mean() / 60:.1f} | {len(g)} |")
    return "\n".join(lines)


def main(suites=("fetch", "ml5"), algos=("seairl",), variants=tuple(VARIANTS), seeds: int = 3, workers: int = 2,
         work: Path = Path("sessions/ablation-finetune"), out: Path = Path("docs/results/finetune_ablation.json")) -> list[dict]:
    from seairl.core.config import BUDGETS
    from seairl.data.demos import collect_demos, save_demos

    work = Path(work).absolute()
    work.mkdir(parents=True, exist_ok=True)
    demos = {}
    for suite in suites:        # the grid's demonstrations: 20 per scenario, seed 0
        p = Path("data").absolute() / f"{suite}_demos.npz"
        if not p.exists():
            save_demos(collect_demos(suite, BUDGETS["small"].demo_episodes, progress=True), p)
        demos[suite] = p
    jobs = [(v, a, s, seed, str(work), str(demos[s])) for s in suites for a in algos for v in variants
            for seed in range(seeds)]
    t0 = time.time()
    import signal
    import sys
    # SIGTERM (kill, pkill) ends the driver through the pool's context manager, which terminates
    # the worker processes too (by default they were left running without their driver)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    with mp.get_context("spawn").Pool(workers, maxtasksperchild=1) as pool:
        for i, r in enumerate(pool.imap_unordered(_job, jobs), 1):
            print(f"[{i}/{len(jobs)} {time.time() - t0:.0f}s] {r['variant']} {r['algo']} {r['suite']} s{r['seed']}: "
                  f"start {r['start']:.2f} end {r['end']:.2f} moved {r['moved']:.3f} ({r['wall_s']:.0f}s)", flush=True)
    return write_results(work, out, workers)


def write_results(work: Path = Path("sessions/ablation-finetune"), out: Path = Path("docs/results/finetune_ablation.json"),
                  workers: int = 2) -> list[dict]:
    """The table of every finished session under ``work`` (``*/ablation.json``), all suites together."""
    rows = [json.loads(p.read_text()) for p in sorted(Path(work).glob("*/ablation.json"))]
    vorder = {v: i for i, v in enumerate(VARIANTS)}
    sorder = {s: i for i, s in enumerate(("hopper", "walker", "fetch", "mt10", "ml5"))}
    rows.sort(key=lambda r: (sorder.get(r["suite"], 9), r["algo"], vorder.get(r["variant"], 99), r["seed"]))
    import platform
    meta = {"machine": f"{platform.machine()}, {os.cpu_count()} CPUs", "workers": workers,
            "sessions_wall_s": sum(r["wall_s"] for r in rows), "tuning_seed": TUNING_SEED,
            "date": time.strftime("%Y-%m-%d")}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    md = (f"# Fine-tuning ablation (issue 12)\n\n`python -m seairl.bench.finetune` on {meta['date']}, {meta['machine']}, "
          f"{workers} sessions at a time (wall times are per session, with that load). Steps: the `small` budget's "
          f"per suite. Start/end on tuning positions (seed {TUNING_SEED:,}, 10 episodes per scenario), mean ± std over "
          f"seeds; the final checkpoint, never the best. moved = mean ‖μ_end − μ_start‖ on the demonstrations' states.\n\n"
          + _table(rows) + "\n")
    out.with_suffix(".md").write_text(md)
    print(md)
    return rows


if __name__ == "__main__":
    import sys

    import tyro
    if sys.argv[1:2] == ["table"]:          # python -m seairl.bench.finetune table: rebuild the results files
        tyro.cli(write_results, args=sys.argv[2:])
    else:
        tyro.cli(main)
