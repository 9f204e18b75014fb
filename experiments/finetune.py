"""Fine-tuning ablation (issue 12): what each ingredient does to the adversarial phase.

    python experiments/finetune.py --suites fetch ml5 --algos seairl --seeds 3 --workers 2
    python experiments/finetune.py table          # rebuild the results files from the finished sessions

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
skipped, and so are rows already in the results file at today's defaults); results to ``docs/results/finetune_ablation.json`` and ``.md``.

The variants differ only after pretraining, so the pretrained start of each (algorithm, suite,
seed) is fitted once and reused (``<work>/starts/``: the networks, the pretraining summary and
every random generator's state right after :meth:`Trainer.pretrain`, so a session from the cache
is the session that would have pretrained itself; ``tests/test_finetune_bench.py`` pins that).

A row carries the fingerprint of the configuration it ran (all fields but the variant's own and
the session's name), so the results file keeps finished rows across machines and sessions:
``write_results`` merges the rows already in ``out`` with the finished sessions under ``work``
and drops rows whose fingerprint differs from today's defaults (they are moved to
``superseded`` in the JSON, not shown in the table).
"""
from __future__ import annotations

import functools
import json
import multiprocessing as mp
import os
import time
from pathlib import Path


TUNING_SEED = 5_000_000

OFF = dict(bc_weight=0.0)        # every ingredient off (the BC term is on by default since this ablation)
# "replay" (disc_replay=3) was a variant until 2026-12-24, when --disc-replay was removed (findings, "Removed options");
# its rows stay in the committed results
VARIANTS: dict[str, dict] = {
    "base": dict(OFF),
    "grad-penalty": dict(OFF, grad_penalty=10.0),
    "entropy": dict(OFF, lambda_h=1e-3),
    "bc": dict(bc_weight=1.0, bc_anneal_iters=-1),        # -1: anneal over the whole run (the default now)
}


VARIANT_FIELDS = sorted({k for v in VARIANTS.values() for k in v} | {"bc_anneal_iters"})
"""Fields some variant sets: left out of the start's and the row's fingerprint."""


def _added_later() -> dict:
    from seairl.core.config import field_defaults
    d = field_defaults()
    return {k: d[k] for k in ("sac_cql_weight", "sac_cql_samples")}


ADDED_LATER = _added_later()
"""TrainConfig fields added after rows were committed, with the default that changes nothing."""


def fingerprint(cfg, leave_out=()) -> str:
    """SHA-1 (12 hex digits) of ``cfg``'s fields except the session's place, the seed's bookkeeping
    and ``leave_out``: two configs with one fingerprint train the same thing."""
    import hashlib

    import dataclasses

    d = {k: v for k, v in dataclasses.asdict(cfg).items() if k not in {"session", "sessions_dir", "demos", *leave_out}}
    # fields added after rows were committed leave the fingerprint as it was where they change nothing:
    # posterior_hidden where Q has the policy's width (or there is no Q)
    ph = tuple(d.get("posterior_hidden", ()))
    if not ph or ph == tuple(d.get("hidden", ())) or d.get("latent") == "none":
        d.pop("posterior_hidden", None)
    for k, default in ADDED_LATER.items():        # and any field added later, at its default
        if k in d and d[k] == default:
            d.pop(k)
    return hashlib.sha1(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


def recipe_fingerprint(cfg) -> str:
    """What the variants and seeds of one (algo, suite) share: the fingerprint without the seed and
    the variants' fields (the start cache's key, beside the seed in its file name, and a row's stamp)."""
    return fingerprint(cfg, leave_out=("seed",) + tuple(VARIANT_FIELDS))


def use_start_cache(tr, cache_dir: Path) -> None:
    """Make ``tr.pretrain`` read the pretrained start from ``cache_dir`` (fitting and writing it
    there on a miss). The file is keyed by the config's fingerprint without the variants' fields
    (they act after pretraining) and holds what :meth:`Trainer.pretrain` leaves behind: the
    networks, the fit's loss and summary, and the torch, generator and numpy random states."""
    import torch

    from seairl.core.adversarial import ExpertTransitions

    key = recipe_fingerprint(tr.cfg)
    path = Path(cache_dir) / f"{tr.cfg.algo}-{tr.cfg.suite}-s{tr.cfg.seed}-{key}.pt"
    fit = tr.pretrain

    def pretrain() -> None:
        t0 = time.time()
        try:
            load_or_fit()
        finally:
            tr.pretrain_wall = time.time() - t0

    def load_or_fit() -> None:
        if path.exists():
            st = torch.load(path, weights_only=False)
            tr.models.load_state_dict(st["models"])
            if tr.models.posterior is not None:
                tr.models.posterior.requires_grad_(False)
            tr.bc_loss, tr.pretrain_summary = st["bc_loss"], st["pretrain_summary"]
            torch.set_rng_state(st["torch_rng"])
            tr.gen.set_state(st["gen_rng"])
            tr.rng.bit_generator.state = st["np_rng"]
            tr.models.sync_target()
            tr.expert = ExpertTransitions.label(tr.models, tr.demos, tr.cfg.absorbing)
            return
        fit()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        torch.save({"models": tr.models.state_dict(), "bc_loss": tr.bc_loss, "pretrain_summary": tr.pretrain_summary,
                    "torch_rng": torch.get_rng_state(), "gen_rng": tr.gen.get_state(),
                    "np_rng": tr.rng.bit_generator.state}, tmp)
        os.replace(tmp, path)

    tr.pretrain = pretrain


def job_config(variant: str, algo: str, suite: str, seed: int, work, demos):
    """The session of one (variant, algorithm, suite, seed): the ``small`` budget's steps for the
    suite, its evaluation spacing, the variant's overrides."""
    from seairl.core.config import BUDGETS, preset

    b = BUDGETS["small"]
    steps = b.steps[suite]
    iters = -(-steps // 2048)
    over = dict(VARIANTS[variant])
    if over.get("bc_anneal_iters") == -1:
        over["bc_anneal_iters"] = iters
    return preset(algo, suite=suite, seed=seed, steps=steps, demos=str(demos), sessions_dir=str(work),
                  session=f"{variant}-{algo}-{suite}-s{seed}", eval_every=max(1, iters // (b.evals + 1)),
                  eval_episodes=b.eval_episodes, scenarios=(), **over), over


def _job(args) -> dict:
    variant, algo, suite, seed, work, demos = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ["SEAIRL_RERUN"] = "off"
    import torch

    from seairl.io.sessions import list_checkpoints, read_config, write_json
    from seairl.training.evaluation import evaluate_session, policy_movement
    from seairl.training.trainer import Trainer

    name = f"{variant}-{algo}-{suite}-s{seed}"
    root = Path(work) / name
    out_file = root / "ablation.json"
    cfg, over = job_config(variant, algo, suite, seed, work, demos)
    if out_file.exists():
        had = json.loads(out_file.read_text())
        if is_current(had):
            return had
    if root.exists() and (out_file.exists() or (root / "config.json").exists()
                          and fingerprint(read_config(root)) != fingerprint(cfg.resolved())):
        # made at other defaults (or another variant definition): kept in the trash, made again at today's
        from seairl.io.sessions import move_to_trash
        print(f"{name}: made at other defaults; moved to {move_to_trash(root, Path(work) / '.trash')}", flush=True)
    steps = cfg.steps
    t0 = time.time()
    tr = Trainer.resume(root, progress=False) if (root / "config.json").exists() else Trainer(cfg, progress=False)
    tr.pretrain_wall = 0.0        # stays 0 on a resumed session (its start was made before)
    use_start_cache(tr, Path(work) / "starts")
    tr.train()
    wall = time.time() - t0 - tr.pretrain_wall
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
           "peak_in_training": float(per_it.max()), "moved": moved, "wall_s": wall,
           "pretrain_s": float((tr.pretrain_summary or {}).get("seconds", 0.0)), "overrides": over,
           "fingerprint": recipe_fingerprint(tr.cfg)}
    write_json(out_file, res)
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
    """Run the fine-tuning ablation (sessions at the ``small`` budget's steps, scored on tuning positions).

    Args:
        suites: suites to run (hopper, walker, fetch, mt10, ml5; ML5 uses its train scenarios only).
        algos: presets to ablate (gail, digail, eairl, seairl).
        variants: which of base (every ingredient off), grad-penalty, entropy and
            bc (the annealed BC term, today's default) to run.
        seeds: seeds 0..n-1 per (variant, algorithm, suite).
        workers: sessions run at once, one torch thread each (2 on this 2-core machine).
        work: folder for the sessions and the shared pretrained starts (resumable: finished sessions
            and rows already in --out at today's defaults are skipped).
        out: the results file (.json; a .md table is written beside it).
    """
    from seairl.core.config import BUDGETS
    from seairl.data.demos import check_made_demos, collect_demos, save_demos

    from seairl.core.config import ALGOS
    from seairl.envs import SUITES

    _refuse_unknown(("--variants", variants, VARIANTS), ("--algos", algos, ALGOS), ("--suites", suites, SUITES))
    work = Path(work).absolute()
    work.mkdir(parents=True, exist_ok=True)
    demos = {}
    for suite in suites:        # the grid's demonstrations: 20 per scenario, seed 0
        p = Path("data").absolute() / f"{suite}_demos.npz"
        if not p.exists():
            save_demos(collect_demos(suite, BUDGETS["small"].demo_episodes, progress=True), p)
        check_made_demos(p, suite, BUDGETS["small"].demo_episodes)
        demos[suite] = p
    jobs = [(v, a, s, seed, str(work), str(demos[s])) for s in suites for a in algos for v in variants
            for seed in range(seeds)]
    done = committed_keys(out)      # rows already in the results file at today's defaults (another machine's)
    if done:
        kept = [j for j in jobs if j[:4] not in done]
        print(f"{len(jobs) - len(kept)} of {len(jobs)} sessions already in {out} at today's defaults: skipped")
        jobs = kept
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


def _refuse_unknown(*checks) -> None:
    """SystemExit naming the option, for any (option, given names, valid names) with an unknown name."""
    for name, given, valid in checks:
        bad = [x for x in given if x not in valid]
        if bad:
            raise SystemExit(f"{name}: unknown {', '.join(map(repr, bad))}; valid: {', '.join(valid)}")


def current_fingerprint(algo: str, suite: str) -> str:
    """The fingerprint a row of (algo, suite) has when it ran at today's defaults."""
    cfg, _ = job_config("base", algo, suite, 0, "sessions", "demos.npz")
    return recipe_fingerprint(cfg.resolved())


def current_overrides(variant: str, algo: str, suite: str) -> dict:
    """The overrides a row of (variant, algo, suite) has when it ran at today's variant definitions
    (the fingerprint leaves the variants' own fields out, so a changed VARIANTS entry shows here)."""
    return json.loads(json.dumps(job_config(variant, algo, suite, 0, "sessions", "demos.npz")[1]))


@functools.lru_cache(maxsize=None)
def _current(variant: str, algo: str, suite: str) -> tuple[str, dict]:
    """Today's (fingerprint, variant overrides) of one (variant, algo, suite); computed once per process."""
    return current_fingerprint(algo, suite), current_overrides(variant, algo, suite)


def is_current(r: dict) -> bool:
    """Whether the row (or a session's ablation.json) ran at today's defaults and today's variant (a variant no
    longer defined, e.g. ``replay`` after --disc-replay was removed, is not)."""
    if r["variant"] not in VARIANTS:
        return False
    fp, over = _current(r["variant"], r["algo"], r["suite"])
    return r.get("fingerprint") == fp and r.get("overrides") == over


def merge_rows(kept: list[dict], finished: list[dict]) -> tuple[list[dict], list[dict]]:
    """(current, superseded): ``finished`` rows replace ``kept`` ones of the same (variant, algo,
    suite, seed) *and* recipe fingerprint; a row whose fingerprint or variant overrides are not
    today's (:func:`is_current`) is superseded. A row of another recipe is never dropped because the same (variant, algo, suite,
    seed) ran again at today's defaults (it was, before 2026-12-17: 24 committed rows were lost that
    way and recovered from git)."""
    key = lambda r: (r["variant"], r["algo"], r["suite"], r["seed"], r.get("fingerprint"),
                     json.dumps(r.get("overrides"), sort_keys=True))
    by_key = {key(r): r for r in kept}
    by_key.update({key(r): r for r in finished})
    current, superseded = [], []
    for r in by_key.values():
        (current if is_current(r) else superseded).append(r)
    return current, superseded


def committed_keys(out: Path) -> set:
    """(variant, algo, suite, seed) of the rows in the results file ``out`` that ran at today's defaults."""
    out = Path(out)
    if not out.exists():
        return set()
    before = json.loads(out.read_text())
    current, _ = merge_rows(before.get("rows", []), [])
    return {(r["variant"], r["algo"], r["suite"], r["seed"]) for r in current}


def write_results(work: Path = Path("sessions/ablation-finetune"), out: Path = Path("docs/results/finetune_ablation.json"),
                  workers: int = 2) -> list[dict]:
    """The table of every finished session under ``work`` (``*/ablation.json``) and the rows already
    in ``out`` that ran at today's defaults (:func:`merge_rows`), all suites together."""
    out = Path(out)
    finished = [json.loads(p.read_text()) for p in sorted(Path(work).glob("*/ablation.json"))]
    before = json.loads(out.read_text()) if out.exists() else {}
    rows, superseded = merge_rows(before.get("rows", []) + before.get("superseded", []), finished)
    vorder = {v: i for i, v in enumerate(VARIANTS)}
    sorder = {s: i for i, s in enumerate(("hopper", "walker", "fetch", "mt10", "ml5"))}
    order = lambda r: (sorder.get(r["suite"], 9), r["algo"], vorder.get(r["variant"], 99), r["seed"])
    rows.sort(key=order)
    superseded.sort(key=order)
    import platform
    meta = {"machine": f"{platform.machine()}, {os.cpu_count()} CPUs", "workers": workers,
            "sessions_wall_s": sum(r["wall_s"] for r in rows), "tuning_seed": TUNING_SEED,
            "date": time.strftime("%Y-%m-%d")}
    from seairl.io.sessions import atomic_path
    with atomic_path(out) as tmp:             # any other key the file held (added by hand) is kept
        tmp.write_text(json.dumps({**before, "meta": {**(before.get("meta") or {}), **meta}, "rows": rows,
                                   "superseded": superseded}, indent=2))
    md = (f"# Fine-tuning ablation (issue 12)\n\n`python experiments/finetune.py` on {meta['date']}, {meta['machine']}, "
          f"{workers} sessions at a time (wall = the fine-tuning phase of one session with that load; the pretrained start of "
          f"each seed is fitted once and shared by the variants, its fit time is in the JSON as `pretrain_s`). Steps: the `small` budget's "
          f"per suite. Start/end on tuning positions (seed {TUNING_SEED:,}, 10 episodes per scenario), mean ± std over "
          f"seeds; the final checkpoint, never the best. moved = mean ‖μ_end − μ_start‖ on the demonstrations' states.\n\n"
          + _table(rows) + "\n")
    with atomic_path(out.with_suffix(".md")) as tmp:
        tmp.write_text(md)
    print(md)
    return rows


def _precise_job(args) -> dict:
    root, episodes = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ["SEAIRL_RERUN"] = "off"
    import numpy as np
    import torch

    from seairl.core import configure_torch
    from seairl.envs import session_suite
    from seairl.io.sessions import list_checkpoints, load_models
    from seairl.training.evaluation import evaluate_policy

    configure_torch(1)
    root = Path(root)
    row = json.loads((root / "ablation.json").read_text())
    ck = list_checkpoints(root)
    scores = {}
    for which, c in (("start", ck[0]), ("end", ck[-1])):
        models, cfg, _ = load_models(root, c.name)
        suite = session_suite(cfg)
        scen = suite.resolve_scenarios(cfg.scenarios or None)
        key = "success" if suite.metric == "success" else "return"
        res = []
        for i in range(-(-episodes // 10)):     # 10 at a time, so the pool builds only 10 environments per scenario
            n = min(10, episodes - 10 * i)      # positions TUNING_SEED + 1000 k + 10 i + j: one call's positions
            with torch.no_grad():
                res += evaluate_policy(models, suite, scen, n, seed=TUNING_SEED + 10 * i)[0]
        res.sort(key=lambda r: r["seed"])
        scores[which] = np.array([r[key] for r in res], dtype=float)
        seeds = [r["seed"] for r in res]
        if which == "start":
            start_seeds = seeds
        assert seeds == start_seeds, "start and end were evaluated on different positions"
    d = scores["end"] - scores["start"]          # the same positions for start and end: paired per episode
    return {k: row[k] for k in ("variant", "algo", "suite", "seed", "metric", "fingerprint")} | {
        "session": root.name, "episodes_per_scenario": episodes, "episodes": int(len(d)), "start": float(scores["start"].mean()),
        "end": float(scores["end"].mean()), "diff": float(d.mean()), "diff_se": float(d.std(ddof=1) / np.sqrt(len(d)))}


def precise(variants: tuple[str, ...] = ("bc",), suites: tuple[str, ...] = ("hopper", "fetch", "mt10"),
            episodes: int = 50, min_per_suite: int = 200, workers: int = 2,
            work: Path = Path("sessions/ablation-finetune"), out: Path = Path("docs/results/finetune_precise.json")) -> list[dict]:
    """Re-measure the start and the end of finished ablation sessions with many more episodes.

    The ablation's start and end (10 episodes per scenario) are as noisy as the differences it looks
    for (MT10: ±0.045 per evaluation of 100 episodes, so ±0.06 on end − start). Here the iteration-0 and the
    final checkpoint of each finished session of ``variants`` × ``suites`` are evaluated on the same
    ``episodes`` per scenario (at least ``min_per_suite`` per suite) of the tuning positions, so each
    episode's end − start is a paired difference; the table gives mean ± std over seeds and, per
    seed, the standard error of its paired difference. Resumable: sessions already in ``out`` at the
    same episodes are kept, not re-run. Nothing is chosen from this: it measures.

    Args:
        variants: ablation variants whose sessions to re-measure (bc is today's default recipe).
        suites: suites to re-measure (ML5's train scenarios start and end at 1.00: nothing to resolve).
        episodes: episodes per scenario for the start and the end checkpoint (the ablation used 10).
        min_per_suite: at least this many episodes per suite (Fetch and Hopper have one scenario).
        workers: sessions evaluated at once, one torch thread each.
        work: the ablation's sessions folder.
        out: the results file (.json; a .md table beside it); rows in it are kept and skipped.
    """
    from seairl.envs import SUITES, get_suite

    _refuse_unknown(("--variants", variants, VARIANTS), ("--suites", suites, SUITES))
    out = Path(out)
    before = json.loads(out.read_text()) if out.exists() else {}      # resumable: measured rows are kept
    rows, superseded = [], list(before.get("superseded", []))
    for o in before.get("rows", []):          # a measurement of a session at other defaults: superseded, kept
        (rows if o.get("fingerprint") == current_fingerprint(o["algo"], o["suite"]) else superseded).append(o)
    jobs = []
    for suite in suites:
        eps = max(episodes, -(-min_per_suite // len(get_suite(suite).resolve_scenarios(None))))
        for v in variants:
            for p in sorted(Path(work).glob(f"{v}-*-{suite}-s*/ablation.json")):
                r = json.loads(p.read_text())
                if r["variant"] != v or r.get("fingerprint") != current_fingerprint(r["algo"], suite):
                    continue
                key = (p.parent.name, r["fingerprint"], eps)
                if any((o["session"], o["fingerprint"], o["episodes_per_scenario"]) == key for o in rows):
                    continue                 # measured already, at these settings
                superseded += [o for o in rows if o["session"] == p.parent.name]   # an older measurement: kept aside
                rows = [o for o in rows if o["session"] != p.parent.name]
                jobs.append((str(p.parent), eps))
    if not jobs and not rows:
        raise SystemExit(f"no finished sessions at today's defaults under {work} for {variants} × {suites}")
    t0 = time.time()
    with mp.get_context("spawn").Pool(workers, maxtasksperchild=1) as pool:
        for i, r in enumerate(pool.imap_unordered(_precise_job, jobs), 1):
            print(f"[{i}/{len(jobs)} {time.time() - t0:.0f}s] {r['variant']} {r['suite']} s{r['seed']}: start {r['start']:.3f} "
                  f"end {r['end']:.3f} diff {r['diff']:+.3f} ± {r['diff_se']:.3f} (se, {r['episodes']} episodes)", flush=True)
            rows.append(r)
            _write_precise(out, rows, superseded, episodes, min_per_suite)
    return _write_precise(out, rows, superseded, episodes, min_per_suite)


def _write_precise(out: Path, rows: list[dict], superseded: list[dict], episodes: int, min_per_suite: int) -> list[dict]:
    """The JSON (``rows`` and the ``superseded`` measurements, never dropped) and the table of ``rows``,
    both written atomically."""
    import pandas as pd

    from seairl.io.sessions import atomic_path

    rows.sort(key=lambda r: (r["suite"], r["variant"], r["seed"]))
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps({"meta": {"tuning_seed": TUNING_SEED, "date": time.strftime("%Y-%m-%d"),
                                            "command": "python experiments/finetune.py precise"},
                                   "rows": rows, "superseded": superseded}, indent=2))
    df = pd.DataFrame(rows)
    lines = ["| variant | algo | suite | metric | episodes per seed | start | end | end − start (over seeds) | per seed: end − start ± se |",
             "|---|---|---|---|---:|---:|---:|---:|---|"]
    for (suite, algo, variant), g in df.groupby(["suite", "algo", "variant"], sort=False):
        fmt = (lambda x: f"{x:.3f}") if g["metric"].iloc[0] == "success" else (lambda x: f"{x:,.0f}")
        per = "; ".join(f"s{r.seed}: {fmt(r.diff)} ± {fmt(r.diff_se)}" for r in g.itertuples())
        lines.append(f"| {variant} | {algo} | {suite} | {g['metric'].iloc[0]} | {g['episodes'].iloc[0]} "
                     f"| {fmt(g['start'].mean())} ± {fmt(g['start'].std(ddof=0))} | {fmt(g['end'].mean())} ± {fmt(g['end'].std(ddof=0))} "
                     f"| {fmt(g['diff'].mean())} ± {fmt(g['diff'].std(ddof=0))} | {per} |")
    md = (f"# Fine-tuning: start and end measured precisely\n\n`python experiments/finetune.py precise` on {time.strftime('%Y-%m-%d')}: "
          f"the iteration-0 and final checkpoints of the fine-tuning ablation's sessions (docs/results/finetune_ablation.md), "
          f"evaluated on the same tuning positions (seed {TUNING_SEED:,} + 1,000 k + j for scenario k, deterministic) with {episodes} episodes per "
          f"scenario (at least {min_per_suite} per suite) instead of 10: each episode's end − start is paired. "
          "Mean ± std over seeds; se = standard error of one seed's paired difference (evaluation noise only). "
          "The final checkpoint, never the best.\n\n" + "\n".join(lines) + "\n")
    with atomic_path(out.with_suffix(".md")) as tmp:
        tmp.write_text(md)
    return rows


if __name__ == "__main__":
    import sys

    import tyro
    if sys.argv[1:2] == ["table"]:          # python experiments/finetune.py table: rebuild the results files
        tyro.cli(write_results, args=sys.argv[2:])
    elif sys.argv[1:2] == ["precise"]:      # python experiments/finetune.py precise: start/end with many episodes
        tyro.cli(precise, args=sys.argv[2:])
    else:
        tyro.cli(main)
