"""Reward transfer against its controls (issue 15): ``python experiments/transfer_grid.py GRID``.

For each seed of an ML5 grid folder (``seairl reproduce … --suites ml5``: sessions
``<algo>-ml5-s<seed>``) it runs, with one learner, start and budget:

* **learned**: a transfer run on each adversarial session's frozen reward (GAIL, DIGAIL, EAIRL,
  SEAIRL; GAIL's and EAIRL's are the no-latent rewards), ``transfer/<study>/``;
* **oracle**: the same on the environment's own reward, from the SEAIRL session (its posterior's c
  and phase-1 start), ``transfer/oracle-<study>/`` — whether the budget suffices at all;
* **zero-shot**: every session's phase-1 policy (the learned runs' iteration 0) and the BC session's
  policy on the transfer scenarios, ``transfer/zero-shot/``;
* **reward correlation** (:func:`seairl.analysis.transfer_study.reward_correlation`) of each learned
  reward on expert / zero-shot / trained rollouts, with its control on the train scenarios (expert /
  phase-1 / random rollouts, ``transfer/reward-correlation-train.json``), and the SEAIRL session's swapping pattern
  (:func:`~seairl.analysis.transfer_study.latent_swap`, Fig. 7).

Every run is resumable (a finished run's ``run.json`` is kept; an unfinished folder is moved to the
trash and rerun); a finished run, or correlation file, is reused and summarised only under the
options it was made with (``--eval-every``, ``--eval-episodes``, ``--final-episodes``,
``--corr-episodes``; the folder name holds the rest), otherwise a clear error; the results file of a
study on one grid is never overwritten by the same study on another (give ``--out``). Writes ``<out>.json`` and ``<out>.md``: success vs environment steps (mean ± std over
seeds) for every reward, the final checkpoint's success (no best-checkpoint picking), wall times,
the correlations and the swapping pattern. Nothing is tuned on the transfer scenarios: the budget is
an input, and the evaluation seeds are the transfer runs' own.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from seairl.analysis.transfer_study import ADVERSARIAL, TRAIN_CORRELATION, run_finished


def study_name(learner: str, init: str, steps: int, sac_set=()) -> str:
    """``study-<learner>-<init>-<steps>`` and, per ``--sac-set`` pair, the transfer runs' own tail
    (:meth:`~seairl.training.transfer.TransferOptions.suffix`: ``-cqlweight5``), so a study with other SAC
    settings never shares folders with one at the defaults."""
    from seairl.training.transfer import TransferOptions
    return (f"study-{learner}-{init}-" + (f"{steps // 1000}k" if steps % 1000 == 0 else str(steps))
            + TransferOptions(sac_set=tuple(sac_set)).suffix())


def wanted_settings(args, seed: int) -> dict:
    """What every finished run of the study must have been made with (``run.json``'s keys), besides its
    folder name (which holds learner, init, steps and ``--sac-set``)."""
    return {"steps": args.steps, "init": args.init, "learner": args.learner, "seed": seed,
            "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
            "final_episodes": args.final_episodes or args.eval_episodes}


def check_run(args, seed: int, d: Path) -> None:
    """SystemExit when the finished run ``d`` was made with other settings than this command's: the study
    would otherwise report it under this command's line (an unfinished or missing one is not checked)."""
    if not run_finished(d):
        return
    r = json.loads((d / "run.json").read_text())
    want = wanted_settings(args, seed)
    had = {k: r.get(k) for k in want}
    had["final_episodes"] = had["final_episodes"] or had["eval_episodes"]
    # a key an older run.json does not record (eval_every before 2026-12-16) cannot be checked: not refused
    diff = {k: (had[k], v) for k, v in want.items() if had[k] is not None and had[k] != v}
    if diff:
        raise SystemExit(f"error: {d} was made with " + "; ".join(f"{k} {a} (this command: {b})" for k, (a, b) in diff.items())
                         + ". Give the same options to extend or summarise this study (see its run.json), or "
                           "move the study's runs away to make it again.")


def check_corr(args, corr: Path) -> None:
    """SystemExit when the correlation file ``corr`` was made with another ``--corr-episodes``."""
    if corr.is_file():
        n = json.loads(corr.read_text()).get("episodes_per_scenario")
        if n != args.corr_episodes:
            raise SystemExit(f"error: {corr} was made with --corr-episodes {n} (this command: {args.corr_episodes}); "
                             "give the same value, or move the file away to compute it again.")


def run_seed(args, seed: int, log, dry: bool = False) -> None:
    """Every run and evaluation of ``seed`` still missing, made in order; ``dry`` (``--dry-run``): each is only
    named through ``log`` (an unfinished folder said so: it would be moved to the trash and rerun), nothing written."""
    from seairl.analysis.transfer_study import latent_swap, reward_correlation
    from seairl.io.sessions import write_json
    from seairl.training.transfer import transfer, zero_shot

    grid, name = Path(args.grid), args.study
    kw = dict(steps=args.steps, init=args.init, seed=seed, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
              final_episodes=args.final_episodes or None, learner=args.learner, progress=False,
              sac_set=tuple(args.sac_set))
    for algo in args.algos:
        s = grid / f"{algo}-ml5-s{seed}"
        if not (s / "config.json").is_file():
            log(f"{s.name}: missing, {'would be ' if dry else ''}skipped")
            continue
        jobs = [(name, "learned")] + ([(f"oracle-{name}", "env")] if algo == args.oracle_from else [])
        for run, reward in jobs:
            d = s / "transfer" / run
            check_run(args, seed, d)
            if run_finished(d):
                continue
            if reward == "learned" and args.learned_run:
                log(f"{s.name}: no finished transfer/{run}/ (--learned-run), skipped")
                continue
            if dry:
                log(f"{s.name}: train transfer/{run}/" + (" (unfinished folder: moved to the trash, rerun)" if d.exists() else ""))
                continue
            # an interrupted run (no run.json) is rerun: overwrite moves its folder to the sessions folder's .trash/
            out = transfer(s, name=run, reward=reward, overwrite=d.exists(), **kw)
            log(f"{s.name} {run}: {out['initial_success']:.2f} -> {out['final_success']:.2f} "
                f"({out['wall_time_s'] / 60:.1f} min)")
        c = s / "transfer" / f"{name}-reward-correlation.json"
        check_corr(args, c)
        if not c.is_file():
            if not dry:
                write_json(c, reward_correlation(s, run=name, episodes=args.corr_episodes))
            log(f"{s.name}: reward correlation")
        ct = s / "transfer" / TRAIN_CORRELATION     # the control: the same on the train scenarios (study-independent)
        check_corr(args, ct)
        if not ct.is_file():
            if not dry:
                write_json(ct, reward_correlation(s, episodes=args.corr_episodes, scenarios="train"))
            log(f"{s.name}: reward correlation on the train scenarios (control)")
        z = s / "transfer" / "zero-shot"           # every method's phase-1 policy; BC's beside the oracle's session
        if not run_finished(z):
            bc = grid / f"bc-ml5-s{seed}"
            if not dry:
                zero_shot(s, bc if algo == args.oracle_from and (bc / "config.json").is_file() else None,
                          episodes=args.final_episodes or args.eval_episodes, overwrite=z.exists())
            log(f"{s.name}: zero-shot{' evaluation' if dry else ''}")
        sw = s / "transfer" / "latent-swap.json"
        if algo == args.oracle_from and not sw.is_file():
            if not dry:
                write_json(sw, latent_swap(s))
            log(f"{s.name}: swapping pattern (Fig. 7)")


def check_all(args) -> None:
    """:func:`check_run` / :func:`check_corr` on everything of the study already made for ``--seeds``, so a
    mismatch is found before any run trains (not after hours of another seed's runs)."""
    for seed in args.seeds:
        for algo in args.algos:
            t = Path(args.grid) / f"{algo}-ml5-s{seed}" / "transfer"
            for run in [args.study] + ([f"oracle-{args.study}"] if algo == args.oracle_from else []):
                check_run(args, seed, t / run)
            check_corr(args, t / f"{args.study}-reward-correlation.json")
            check_corr(args, t / TRAIN_CORRELATION)


def summarise(args) -> dict:
    from seairl.analysis.transfer_study import summarise_study
    check_all(args)
    return summarise_study(Path(args.grid), args.study,
                           args.algos, args.seeds,
                           args.oracle_from, learner=args.learner, init=args.init, steps=args.steps,
                           eval_every=args.eval_every, corr_episodes=args.corr_episodes,
                           eval_episodes=args.eval_episodes, final_episodes=args.final_episodes or args.eval_episodes,
                           learned_run=args.learned_run, sac_set=list(args.sac_set), machine=f"{platform.machine()}, {os.cpu_count()} cores")


def write_md(res: dict, path: Path) -> None:
    from seairl.analysis.transfer_study import study_markdown
    path.write_text("\n".join(study_markdown(res)) + "\n")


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
    ap.add_argument("--out", type=Path, default=None,
                    help="results path without suffix (default: docs/results/transfer_ml5_<study>, one file pair per "
                         "study, e.g. transfer_ml5_study-sac-scratch-200k)")
    ap.add_argument("--final-episodes", type=int, default=0,
                    help="episodes per transfer scenario of the last evaluation (0 = --eval-episodes)")
    ap.add_argument("--learned-run", default="",
                    help="reuse the finished transfer/<NAME>/ runs of the learned rewards (e.g. the grid's own `phase1`) "
                         "instead of training new ones; the oracle then copies their steps, start, learner and "
                         "evaluation episodes from their run.json (give the same --eval-every)")
    ap.add_argument("--sac-set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a SAC config field for every transfer run, learned and oracle (repeatable; e.g. "
                         "sac_cql_weight=5; as `seairl transfer --sac-set`); the study's name gains the runs' tail "
                         "(study-sac-phase1-51k-cqlweight5)")
    ap.add_argument("--summarise-only", action="store_true", help="train nothing: write the results of what is finished")
    ap.add_argument("--dry-run", action="store_true",
                    help="list the runs and evaluations this command would still make (seeds × methods), then stop")
    args = ap.parse_args(argv)
    if not Path(args.grid).is_dir():
        raise SystemExit(f"error: grid folder {args.grid} does not exist")
    from seairl.core.config import check_range
    for k in ("steps", "eval_episodes", "corr_episodes"):
        check_range(k, getattr(args, k), 1)
    if args.sac_set and args.learned_run:
        raise SystemExit("error: --sac-set and --learned-run: the oracle copies the learned runs' SAC settings "
                         "from their run.json; give one of them")
    if args.sac_set:
        from seairl.core.config import ConfigError
        from seairl.training.transfer import TransferOptions
        try:
            TransferOptions(sac_set=tuple(args.sac_set)).checked(args.learner)
        except ConfigError as e:
            raise SystemExit(f"error: {e}") from None
    if args.learned_run:            # the oracle runs with the learned runs' own settings
        runs = sorted(Path(args.grid).glob(f"*-ml5-s*/transfer/{args.learned_run}/run.json"))
        if not runs:
            raise SystemExit(f"error: --learned-run {args.learned_run}: no finished transfer/{args.learned_run}/ "
                             f"in {args.grid}")
        r = json.loads(runs[0].read_text())
        args.steps, args.init, args.learner = r["steps"], r["init"], r["learner"]
        args.eval_episodes, args.final_episodes = r["eval_episodes"], r.get("final_episodes") or r["eval_episodes"]
        args.eval_every = r.get("eval_every", args.eval_every)
        args.sac_set = [f"{k}={v}" for k, v in (r.get("sac_set") or {}).items()]
    args.study = args.learned_run or study_name(args.learner, args.init, args.steps, args.sac_set)
    out = Path(args.out) if args.out else Path(f"docs/results/transfer_ml5_{args.study}")
    from _common import results_paths
    js, _ = results_paths(out)
    if js.is_file():                                 # one results pair per (grid, study): never another grid's
        had = json.loads(js.read_text()).get("grid")
        if had is not None and Path(had).absolute() != Path(args.grid).absolute():
            raise SystemExit(f"error: {js} holds this study on another grid ({had}); give --out for {args.grid}'s results")
    check_all(args)                                  # every finished run's options, before anything trains
    if args.dry_run:
        todo = []
        for seed in args.seeds:
            run_seed(args, seed, todo.append, dry=True)
        print("\n".join(todo) if todo else "nothing to do: every run, correlation and zero-shot evaluation is finished")
        return
    t0 = time.time()
    log = lambda msg: print(f"[{(time.time() - t0) / 60:.1f} min] {msg}", flush=True)
    if not args.summarise_only:
        for seed in args.seeds:
            run_seed(args, seed, log)
    from _common import write_results
    write_results(summarise(args), out, write_md)

if __name__ == "__main__":
    main()
