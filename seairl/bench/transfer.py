"""Reward transfer against its controls (issue 15): ``python -m seairl.bench.transfer GRID``.

For each seed of an ML5 grid folder (``seairl reproduce … --suites ml5``: sessions
``<algo>-ml5-s<seed>``) it runs, with one learner, start and budget:

* **learned**: a transfer run on each adversarial session's frozen reward (GAIL, DIGAIL, EAIRL,
  SEAIRL; GAIL's and EAIRL's are the no-latent rewards), ``transfer/<study>/``;
* **oracle**: the same on the environment's own reward, from the SEAIRL session (its posterior's c
  and phase-1 start), ``transfer/oracle-<study>/`` — whether the budget suffices at all;
* **zero-shot**: every session's phase-1 policy (the learned runs' iteration 0) and the BC session's
  policy on the transfer scenarios, ``transfer/zero-shot/``;
* **reward correlation** (:func:`seairl.analysis.transfer_study.reward_correlation`) of each learned
  reward on expert / zero-shot / trained rollouts, and the SEAIRL session's swapping pattern
  (:func:`~seairl.analysis.transfer_study.latent_swap`, Fig. 7).

Every run is resumable (a finished run's ``run.json`` is kept; an unfinished folder is moved to the
trash and rerun). Writes ``<out>.json`` and ``<out>.md``: success vs environment steps (mean ± std over
seeds) for every reward, the final checkpoint's success (no best-checkpoint picking), wall times,
the correlations and the swapping pattern. Nothing is tuned on the transfer scenarios: the budget is
an input, and the evaluation seeds are the transfer runs' own.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import time
from pathlib import Path

import numpy as np

ADVERSARIAL = ("gail", "digail", "eairl", "seairl")


def study_name(learner: str, init: str, steps: int) -> str:
    return f"study-{learner}-{init}-" + (f"{steps // 1000}k" if steps % 1000 == 0 else str(steps))


def _done(run_dir: Path) -> bool:
    return (run_dir / "run.json").is_file()


def _clear_unfinished(run_dir: Path) -> None:
    """An interrupted run (no run.json) is rerun: its folder goes to the sessions folder's .trash/."""
    if run_dir.exists() and not _done(run_dir):
        from seairl.io.sessions import session_trash
        dest = session_trash(run_dir.parents[1]) / f"{run_dir.parents[1].name}-{run_dir.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(run_dir), dest)


def run_seed(args, seed: int, log) -> None:
    from seairl.analysis.transfer_study import latent_swap, reward_correlation
    from seairl.io.sessions import write_json
    from seairl.training.transfer import transfer, zero_shot

    grid = Path(args.grid)
    name = study_name(args.learner, args.init, args.steps)
    kw = dict(steps=args.steps, init=args.init, seed=seed, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
              learner=args.learner, progress=False)
    for algo in args.algos:
        s = grid / f"{algo}-ml5-s{seed}"
        if not (s / "config.json").is_file():
            log(f"{s.name}: missing, skipped")
            continue
        jobs = [(name, "learned")] + ([(f"oracle-{name}", "env")] if algo == args.oracle_from else [])
        for run, reward in jobs:
            d = s / "transfer" / run
            if _done(d):
                continue
            _clear_unfinished(d)
            out = transfer(s, name=run, reward=reward, **kw)
            log(f"{s.name} {run}: {out['initial_success']:.2f} -> {out['final_success']:.2f} "
                f"({out['wall_time_s'] / 60:.1f} min)")
        c = s / "transfer" / f"{name}-reward-correlation.json"
        if not c.is_file():
            write_json(c, reward_correlation(s, run=name, episodes=args.corr_episodes))
            log(f"{s.name}: reward correlation")
        if algo == args.oracle_from:
            z = s / "transfer" / "zero-shot"
            if not _done(z):
                _clear_unfinished(z)
                bc = grid / f"bc-ml5-s{seed}"
                zero_shot(s, bc if (bc / "config.json").is_file() else None, episodes=args.eval_episodes)
                log(f"{s.name}: zero-shot")
            sw = s / "transfer" / "latent-swap.json"
            if not sw.is_file():
                write_json(sw, latent_swap(s))


def summarise(args) -> dict:
    import pandas as pd

    grid = Path(args.grid)
    name = study_name(args.learner, args.init, args.steps)
    rows, curves = [], {}
    series = [(a, name, a) for a in args.algos] + [(f"oracle ({args.oracle_from}'s c and start)", f"oracle-{name}",
                                                    args.oracle_from)]
    for label, run, algo in series:
        finals, starts, walls, cur = [], [], [], []
        for seed in args.seeds:
            d = grid / f"{algo}-ml5-s{seed}" / "transfer" / run
            if not _done(d):
                continue
            info = json.loads((d / "run.json").read_text())
            ev = pd.read_parquet(d / "evals.parquet")
            per = ev.groupby("env_step")["success_rate"].mean()
            cur.append(per)
            finals.append(float(per.iloc[-1])); starts.append(float(per.iloc[0])); walls.append(info["wall_time_s"])
        if not finals:
            continue
        steps = sorted(set().union(*[set(c.index) for c in cur]))
        curves[label] = {int(x): [float(np.mean([c[x] for c in cur if x in c.index])),
                                  float(np.std([c[x] for c in cur if x in c.index]))] for x in steps}
        rows.append({"reward": label, "seeds": len(finals), "start": [float(np.mean(starts)), float(np.std(starts))],
                     "final": [float(np.mean(finals)), float(np.std(finals))],
                     "wall_min": float(np.mean(walls)) / 60})
    zs = {"phase1": {}, "bc": []}
    for seed in args.seeds:
        d = grid / f"{args.oracle_from}-ml5-s{seed}" / "transfer" / "zero-shot"
        if _done(d):
            t = pd.read_parquet(d / "evals.parquet")
            if (t["policy"] == "bc").any():
                zs["bc"].append(float(t[t["policy"] == "bc"]["success_rate"].mean()))
    corr = {}
    for algo in args.algos:
        per = []
        for seed in args.seeds:
            p = grid / f"{algo}-ml5-s{seed}" / "transfer" / f"{name}-reward-correlation.json"
            if p.is_file():
                per.append(json.loads(p.read_text())["policies"])
        if per:
            corr[algo] = per
    swaps = {}
    for seed in args.seeds:
        p = grid / f"{args.oracle_from}-ml5-s{seed}" / "transfer" / "latent-swap.json"
        if p.is_file():
            swaps[seed] = json.loads(p.read_text())
    return {"grid": str(grid), "learner": args.learner, "init": args.init, "steps": args.steps,
            "seeds": args.seeds, "eval_episodes": args.eval_episodes, "oracle_from": args.oracle_from,
            "machine": f"{platform.machine()}, {os.cpu_count()} cores", "rows": rows, "curves": curves,
            "zero_shot_bc": zs["bc"], "correlation": corr, "latent_swap": swaps}


def _pm(x) -> str:
    return f"{x[0]:.2f} ± {x[1]:.2f}"


def write_md(res: dict, path: Path) -> None:
    L = [f"# Reward transfer on ML5 against its controls ({res['learner'].upper()}, start: {res['init']}, "
         f"{res['steps']:,} environment steps)", "",
         f"Made by `python -m seairl.bench.transfer {res['grid']} --learner {res['learner']} --init {res['init']} "
         f"--steps {res['steps']}` on {res['machine']}. One multi-scenario policy per run on the five transfer "
         f"scenarios; success = mean over the five ({res['eval_episodes']} episodes each, the transfer evaluation "
         f"seeds); final = the last evaluation (no best-checkpoint picking); mean ± std over seeds {res['seeds']}.", "",
         "| reward the new policy learns from | seeds | start (zero-shot) | final | wall time per run |",
         "|---|---|---|---|---|"]
    for r in res["rows"]:
        L.append(f"| {r['reward']} | {r['seeds']} | {_pm(r['start'])} | {_pm(r['final'])} | {r['wall_min']:.1f} min |")
    if res["zero_shot_bc"]:
        b = res["zero_shot_bc"]
        L.append(f"| BC policy, zero-shot (no transfer) | {len(b)} | {np.mean(b):.2f} ± {np.std(b):.2f} | — | — |")
    L += ["", "Success vs environment steps (mean ± std over seeds):", ""]
    for label, cur in res["curves"].items():
        L.append(f"- {label}: " + "; ".join(f"{int(k) // 1000}k: {v[0]:.2f} ± {v[1]:.2f}" for k, v in cur.items()))
    if res["correlation"]:
        L += ["", "## Does the learned reward rank behaviour like the task does?", "",
              "Correlation of the session's r̂ with the environment on transfer-scenario rollouts (expert, "
              "phase-1 zero-shot and trained policies pooled; mean over seeds): per step r̂ vs env reward, "
              "per episode Σ r̂ vs env return and vs success (Spearman).", "",
              "| reward | step Pearson | step Spearman | episode Σr̂ vs return | episode Σr̂ vs success | "
              "Σr̂: expert / zero-shot / trained |", "|---|---|---|---|---|---|"]

        def m(per, *keys):
            vals = []
            for p in per:
                v = p
                for k in keys:
                    v = v[k]
                if v is not None:
                    vals.append(v)
            return f"{np.mean(vals):.2f}" if vals else "—"
        for algo, per in res["correlation"].items():
            L.append(f"| {algo} | {m(per, 'all', 'step', 'pearson')} | {m(per, 'all', 'step', 'spearman')} | "
                     f"{m(per, 'all', 'episode_env_return', 'spearman')} | {m(per, 'all', 'episode_success', 'spearman')} | "
                     f"{m(per, 'expert', 'mean_r_hat_return')} / {m(per, 'zero_shot', 'mean_r_hat_return')} / "
                     f"{m(per, 'trained', 'mean_r_hat_return')} |")
    if res["latent_swap"]:
        seed, pairs = next(iter(res["latent_swap"].items()))
        L += ["", f"## The swapping pattern (Fig. 7), {res['oracle_from']} seed {seed}", "",
              "c (the frozen posterior's argmax) along one expert episode of each train scenario and of its "
              "transfer scenario, run-length encoded as c×steps; the expert's true phases beside it.", "",
              "| scenario | c | true phase |", "|---|---|---|"]
        for p in pairs:
            for role in ("train", "transfer"):
                r = p[role]
                enc = lambda rs: ", ".join(f"{v}×{n}" for v, n in rs[:8]) + (" …" if len(rs) > 8 else "")
                L.append(f"| {r['scenario']} ({role}) | {enc(r['c_runs'])} | {enc(r['phase_runs'])} |")
    path.write_text("\n".join(L) + "\n")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("grid", help="an ML5 grid folder (seairl reproduce … --suites ml5)")
    ap.add_argument("--learner", default="ppo", choices=["ppo", "sac"])
    ap.add_argument("--init", default="phase1", choices=["phase1", "scratch"])
    ap.add_argument("--steps", type=int, default=100_000, help="environment steps of every transfer run")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--algos", nargs="+", default=list(ADVERSARIAL), choices=list(ADVERSARIAL))
    ap.add_argument("--oracle-from", default="seairl", choices=list(ADVERSARIAL),
                    help="the session whose posterior c and phase-1 start the oracle uses")
    ap.add_argument("--eval-every", type=int, default=10, help="iterations between evaluations")
    ap.add_argument("--eval-episodes", type=int, default=10, help="episodes per transfer scenario per evaluation")
    ap.add_argument("--corr-episodes", type=int, default=2, help="episodes per scenario per policy for correlations")
    ap.add_argument("--out", type=Path, default=Path("docs/results/transfer_ml5"))
    ap.add_argument("--summarise-only", action="store_true")
    args = ap.parse_args(argv)
    if not Path(args.grid).is_dir():
        raise SystemExit(f"error: grid folder {args.grid} does not exist")
    from seairl.core.config import check_range
    for k in ("steps", "eval_episodes", "corr_episodes"):
        check_range(k, getattr(args, k), 1)
    t0 = time.time()
    log = lambda msg: print(f"[{(time.time() - t0) / 60:.1f} min] {msg}", flush=True)
    if not args.summarise_only:
        for seed in args.seeds:
            run_seed(args, seed, log)
    res = summarise(args)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    write_md(res, args.out.with_suffix(".md"))
    print(args.out.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
