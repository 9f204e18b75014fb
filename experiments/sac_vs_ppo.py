"""SAC vs PPO at equal environment steps (issue 14): ``python experiments/sac_vs_ppo.py`` (until 2026-12-23 ``python -m seairl.bench.sac``).

Trains ``--algos`` × ``--learners`` × ``--seeds`` sessions of one suite (each a real ``seairl train``
process, ``--workers`` at a time) into ``--sessions-dir``, resumable (finished sessions are kept,
crashed ones resumed — only when made by this bench with the same options, recorded beside each
session as ``<session>.bench.json``; otherwise a clear error), then writes ``<out>.json`` and ``<out>.md``: per (algo, learner) the
evaluation score at each evaluation point (mean ± std over seeds; the suite's metric: return on
Hopper/Walker2d, success rate on Fetch/MT10/ML5), the final checkpoint's, the score **at equal wall
time** (each row's last evaluation within the fastest row's median session time), the environment
steps at which each seed first reached the target (``--target`` × the expert's mean return — the
demonstrations' own — on return suites; a success rate of ``--target`` on success suites), and the
wall time. Nothing is picked by the best evaluation: the final checkpoint is what the tables report.
"""
from __future__ import annotations

import argparse
import os
import platform
import shlex
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np


def session_name(algo: str, learner: str, seed: int) -> str:
    """``<algo>-<learner>-s<seed>``; behaviour cloning (``--bc``, learner ``bc``) is ``bc-s<seed>``."""
    return f"bc-s{seed}" if learner == "bc" else f"{algo}-{learner}-s{seed}"


def pairs(args) -> list[tuple[str, str]]:
    """The (algo, learner) rows of this command, in the tables' order: each algo under each learner,
    then behaviour cloning's floor (``--bc``, learner ``bc``)."""
    return [(a, lr) for a in args.algos for lr in args.learners] + ([("bc", "bc")] if args.bc else [])


SETTINGS = ("suite", "demos", "steps", "init", "evals", "eval_episodes", "extra", "sac_extra")
"""The options a session of this bench was made with: the session's name holds only (algo, learner,
seed), so these are written beside it (``<session>.bench.json``) and checked before it is reused."""


def settings(args, learner: str) -> dict:
    out = {k: getattr(args, k) for k in SETTINGS}
    out["demos"] = str(Path(args.demos).absolute())
    if learner != "sac":
        out.pop("sac_extra")
    if learner == "bc":                 # no adversarial phase: only what the fit and its evaluation read
        out = {k: out[k] for k in ("suite", "demos", "eval_episodes")}
    return out


def check_settings(args, root: Path, learner: str) -> None:
    """SystemExit unless the session ``root`` (when it exists) was made by this bench with the same
    options: a finished session is otherwise reported under options it never ran with, and an
    unfinished one resumed with its own. ``args.adopt``: a session without the record (made before
    it existed) gets one, after what its config.json can tell (suite, steps, init, seed, learner,
    evaluation episodes) is checked against this command."""
    import json

    side = root.with_name(root.name + ".bench.json")
    if not root.exists():
        return
    if not side.exists():
        if not getattr(args, "adopt", False):
            raise SystemExit(f"{root}: no {side.name} records the options it was made with, so it cannot be reported "
                             "under this command's; choose another --sessions-dir, or pass --adopt if it was made "
                             "with exactly these options (its config.json is checked as far as it can tell)")
        adopt(args, root, learner, side)
        return
    had, want = json.loads(side.read_text()), settings(args, learner)
    diff = {k: (had.get(k), want[k]) for k in want if had.get(k) != want[k]}
    if diff:
        raise SystemExit(f"{root} was made with other options: "
                         + "; ".join(f"{k} {a!r} (now {b!r})" for k, (a, b) in diff.items())
                         + ". Choose another --sessions-dir (and --out) for these options.")


def adopt(args, root: Path, learner: str, side: Path) -> None:
    """Write ``side`` for a session made before the record existed, after checking its config.json."""
    import json

    from seairl.io.sessions import atomic_path, read_config

    cfg = read_config(root)
    want = {"suite": args.suite, "eval_episodes": args.eval_episodes, "seed": int(root.name.rsplit("-s", 1)[1])}
    want.update({"algo": "bc"} if learner == "bc" else {"steps": args.steps, "learner": learner, "init": args.init})
    diff = {k: (getattr(cfg, k, None), v) for k, v in want.items() if getattr(cfg, k, None) != v}
    if diff:
        raise SystemExit(f"--adopt {root}: its config.json says " + "; ".join(f"{k} {a!r} (this command: {b!r})"
                                                                          for k, (a, b) in diff.items()))
    with atomic_path(side) as tmp:
        tmp.write_text(json.dumps({**settings(args, learner), "adopted": True}, indent=1))
    print(f"{root.name}: adopted under this command's options (--extra/--sac-extra taken on trust)")


def run_one(args, algo: str, learner: str, seed: int) -> str:
    import json

    from seairl.io.sessions import atomic_path, session_status

    root = Path(args.sessions_dir) / session_name(algo, learner, seed)
    check_settings(args, root, learner)
    st = session_status(root) if root.exists() else {"state": "missing"}
    if st.get("state") == "finished":
        return f"{root.name}: finished before"
    py = [sys.executable, "-m", "seairl.cli", "train"]
    if root.exists() and (root / "config.json").exists():
        cmd = py + ["--resume", str(root)]
    elif learner == "bc":                # the floor: behaviour cloning on the same demonstrations, no adversarial phase
        cmd = py + ["--algo", "bc", "--suite", args.suite, "--seed", str(seed), "--steps", "0",
                    "--sessions-dir", args.sessions_dir, "--session", root.name, "--eval-episodes",
                    str(args.eval_episodes), "--demos", args.demos]
        with atomic_path(root.with_name(root.name + ".bench.json")) as tmp:
            tmp.write_text(json.dumps(settings(args, learner), indent=1))
    else:
        cmd = py + ["--algo", algo, "--suite", args.suite, "--learner", learner, "--seed", str(seed),
                    "--steps", str(args.steps), "--init", args.init, "--sessions-dir", args.sessions_dir,
                    "--session", root.name, "--eval-episodes", str(args.eval_episodes),
                    "--demos", args.demos, *args.extra.split()]
        iters = args.steps // (8 * (32 if learner == "sac" else 256))
        cmd += ["--eval-every", str(max(1, iters // args.evals)), "--checkpoint-every", str(max(1, iters // 10))]
        if learner == "sac":
            cmd += args.sac_extra.split()
        with atomic_path(root.with_name(root.name + ".bench.json")) as tmp:
            tmp.write_text(json.dumps(settings(args, learner), indent=1))
    log = Path(args.sessions_dir) / f"{root.name}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as f:
        rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT, env={**os.environ, "SEAIRL_RERUN": "off"})
    return f"{root.name}: exit {rc}"


DIAGNOSTICS = ("sac/alpha", "sac/q_mean", "losses/entropy", "policy/log_std_mean", "reward/r_hat_mean",
               "reward/absorbing_r_hat")
"""Logged values kept per seed (their last value, ``last_logged``) so a results file shows how a run
ended (a learned temperature that ran away, critics that diverged) after its sessions are gone."""


def summarise(args) -> dict:
    import pandas as pd

    from seairl.data.demos import expert_level
    from seairl.envs import get_suite

    from pretrain import digest_of

    expert = expert_level(args.demos) or {}
    metric = get_suite(args.suite).metric
    col = "eval/success_rate" if metric == "success" else "eval/mean_return"
    target = args.target if metric == "success" else args.target * expert.get("mean_return", np.nan)
    out = {"suite": args.suite, "steps": args.steps, "init": args.init, "metric": metric, "target_fraction": args.target,
           "target": float(target), "expert_return": expert.get("mean_return"),
           "expert_success": expert.get("mean_success"), "extra": args.extra, "sac_extra": args.sac_extra,
           "demos": args.demos, "demos_digest": digest_of(args.demos),
           "evals": args.evals, "eval_episodes": args.eval_episodes, "command": args.command,
           "machine": f"{platform.machine()}, {os.cpu_count()} cores", "rows": []}
    evals = []                                  # per row, per seed: its [wall_time, score] evaluations
    for algo, learner in pairs(args):
        curves, finals, hits, walls, starts, ends = [], [], [], [], [], []
        for seed in args.seeds:
            root = Path(args.sessions_dir) / session_name(algo, learner, seed)
            check_settings(args, root, learner)
            p = root / "metrics.parquet"
            if not p.exists():
                continue
            d = pd.read_parquet(p)
            ev = d.dropna(subset=[col])[["env_step", col, "wall_time"]].rename(columns={col: "score"})
            if ev.empty or (learner != "bc" and int(d["env_step"].max()) < args.steps):
                continue                        # unfinished: not reported
            starts.append(float(ev["score"].iloc[0]))
            curves.append(ev)
            finals.append(float(ev["score"].iloc[-1]))
            reached = ev[ev["score"] >= target]
            hits.append(int(reached["env_step"].iloc[0]) if len(reached) else None)
            walls.append(float(d["wall_time"].max()))
            ends.append({k: float(d[k].dropna().iloc[-1]) for k in DIAGNOSTICS if k in d and d[k].notna().any()})
        if not finals:
            continue
        steps = sorted(set.intersection(*[set(c["env_step"]) for c in curves]))
        by_step = [c.set_index("env_step")["score"] for c in curves]
        at = [[float(b.loc[s]) for b in by_step] for s in steps]
        curve = [{"env_step": s, "mean": float(np.mean(v)), "std": float(np.std(v))} for s, v in zip(steps, at)]
        out["rows"].append({"algo": algo, "learner": learner, "seeds": len(finals), "final": finals,
                            "final_mean": float(np.mean(finals)), "final_std": float(np.std(finals)),
                            "start": starts, "start_mean": float(np.mean(starts)), "start_std": float(np.std(starts)),
                            "steps_to_target": hits, "wall_s": walls, "curve": curve, "last_logged": ends})
        evals.append([c[["wall_time", "score"]].to_numpy().tolist() for c in curves])
    adversarial = [r for r in out["rows"] if r["learner"] != "bc"]
    out["equal_wall_s"] = min((float(np.median(r["wall_s"])) for r in adversarial), default=None)
    for r, ev in zip(out["rows"], evals):
        if r["learner"] != "bc" and out["equal_wall_s"] is not None:
            r["at_equal_wall"] = score_at_wall(ev, out["equal_wall_s"])
    return out


def score_at_wall(evals: list[list[list[float]]], wall_s: float) -> list[float | None]:
    """Per seed, the score of the last evaluation made within ``wall_s`` seconds of the session's
    start (``evals``: per seed, [wall_time, score] pairs in order); None where even the first came later."""
    out = []
    for ev in evals:
        within = [score for w, score in ev if w <= wall_s + 1e-9]
        out.append(within[-1] if within else None)
    return out


def write_md(res: dict, path: Path) -> None:
    t, success = res["target_fraction"], res.get("metric") == "success"
    fmt = (lambda v: f"{v:.2f}") if success else (lambda v: f"{v:.0f}")
    what = "success rate" if success else "return"
    level = (f"Expert (the demonstrations' own): success {res['expert_success']:.2f}, return "
             f"{res['expert_return']:.0f}; target: success ≥ {t:g}." if success and res.get("expert_success") is not None
             else f"Target: success ≥ {t:g}." if success
             else f"Expert (the demonstrations' mean return): {res['expert_return']:.0f}; "
                  f"target {t:g} × expert = {t * res['expert_return']:.0f}.")
    wall = res.get("equal_wall_s")
    lines = [f"# SAC vs PPO on {res['suite']} ({res['init']} start), {res['steps']:,} environment steps", "",
             f"Made by `{res['command']}` on {res['machine']} "
             "(sessions run side by side, so wall times "
             f"are under a shared load). Score: the evaluation {what}. {level} Final = the last checkpoint's "
             f"evaluation (no best-checkpoint picking); mean ± std over seeds."
             + (f" Demonstrations: `{res['demos']}`, digest of the arrays {res['demos_digest']} (the same command on "
                "another machine can make other demonstrations: compare digests before comparing results)."
                if res.get("demos_digest") else "")
             + (f" At equal wall time = each session's last evaluation within {wall / 60:.1f} min of its start "
                "(the fastest row's median session time, pretraining included)." if wall else ""), "",
             f"Options for every session: `{res['extra'] or '(none)'}`"
             + (f"; SAC sessions also `{res['sac_extra']}`." if res['sac_extra'] else "; SAC sessions: its defaults."), "",
             f"| algo | learner | seeds | start (iteration 0) | final {what} | "
             + ("" if success else "final / expert | ") + "at equal wall time | steps to target (per seed) | "
             "wall time per session |",
             "|---|---|---|---|---|" + ("" if success else "---|") + "---|---|---|"]
    for r in res["rows"]:
        hits = ", ".join("—" if h is None else f"{h / 1000:.0f}k" for h in r["steps_to_target"])
        start = f"{fmt(r['start_mean'])} ± {fmt(r['start_std'])}" if r.get("start") and r["learner"] != "bc" else "—"
        eq = [v for v in r.get("at_equal_wall") or [] if v is not None]
        eq = (f"{fmt(np.mean(eq))} ± {fmt(np.std(eq))}" + (f" (n={len(eq)})" if len(eq) < r["seeds"] else "")
              if eq else "—")
        lines.append(f"| {r['algo']} | {r['learner']} | {r['seeds']} | {start} | "
                     f"{fmt(r['final_mean'])} ± {fmt(r['final_std'])} | "
                     + ("" if success else f"{r['final_mean'] / res['expert_return']:.2f} | ")
                     + f"{eq} | {hits} | {np.median(r['wall_s']) / 60:.1f} min |")
    ended = [r for r in res["rows"] if any(r.get("last_logged") or [])]
    if ended:
        lines += ["", "How the runs ended (the last logged value per seed):", ""]
        for r in ended:
            keys = [k for k in DIAGNOSTICS if any(k in e for e in r["last_logged"])]
            lines.append(f"- {r['algo']} / {r['learner']}: " + "; ".join(
                f"{k} " + " / ".join(f"{e[k]:.3g}" if k in e else "—" for e in r["last_logged"]) for k in keys))
    lines += ["", f"Learning curves (evaluation {what}, mean ± std over seeds):", ""]
    for r in res["rows"]:
        pts = "; ".join(f"{c['env_step'] / 1000:.0f}k: {fmt(c['mean'])} ± {fmt(c['std'])}" for c in r["curve"])
        lines.append(f"- {r['algo']} / {r['learner']}: {pts}")
    path.write_text("\n".join(lines) + "\n")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="hopper")
    ap.add_argument("--demos", default="data/hopper_demos.npz")
    ap.add_argument("--algos", nargs="+", default=["gail", "eairl"])
    ap.add_argument("--learners", nargs="+", default=["sac", "ppo"], choices=["sac", "ppo"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=150_000)
    ap.add_argument("--init", default="scratch", choices=["scratch", "pretrained"])
    ap.add_argument("--evals", type=int, default=15, help="evaluations per session besides the start")
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--target", type=float, default=0.9, help="fraction of the expert's return")
    ap.add_argument("--extra", default="--bc-weight 0", help="options for every session")
    ap.add_argument("--sac-extra", default="", help="options for the SAC sessions")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--sessions-dir", default="sessions/bench-sac")
    ap.add_argument("--out", type=Path, default=None, help="results file stem (default docs/results/sac_<suite>)")
    ap.add_argument("--summarise-only", action="store_true")
    ap.add_argument("--bc", action="store_true",
                    help="also behaviour cloning on the same demonstrations (sessions bc-s<seed>): the floor row")
    ap.add_argument("--adopt", action="store_true",
                    help="sessions made before their options were recorded: record this command's options for them "
                         "(after checking their config.json) instead of refusing them")
    args = ap.parse_args(argv)
    # the command that makes (or resumes) these results; --summarise-only only reads them
    args.command = "python experiments/sac_vs_ppo.py " + shlex.join(
        a for a in (sys.argv[1:] if argv is None else argv) if a != "--summarise-only")
    if args.out is None:
        from seairl.envs import suite_slug
        args.out = Path(f"docs/results/sac_{suite_slug(args.suite)}")
    if not Path(args.demos).is_file():
        raise SystemExit(f"error: --demos {args.demos} does not exist (make it with `seairl demos --suite {args.suite}`)")
    for s in args.seeds:                 # every existing session's options, before anything trains
        for a, lr in pairs(args):
            check_settings(args, Path(args.sessions_dir) / session_name(a, lr, s), lr)
    if not args.summarise_only:
        jobs = [(a, lr, s) for s in args.seeds for a, lr in pairs(args)]
        jobs.sort(key=lambda j: j[1] != "sac")          # the long ones first
        t0 = time.time()
        with ThreadPoolExecutor(args.workers) as ex:
            for msg in ex.map(lambda j: run_one(args, *j), jobs):
                print(f"[{(time.time() - t0) / 60:.1f} min] {msg}", flush=True)
    from _common import write_results
    write_results(summarise(args), args.out, write_md)


if __name__ == "__main__":
    main()
