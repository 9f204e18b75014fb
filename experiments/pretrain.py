"""Each preset's start (the policy after pretraining) beside behaviour cloning's final score.

    python experiments/pretrain.py --suites mt10 ml5 fetch hopper --seeds 3

Per suite and seed: the BC row (``--algo bc``: 2x256, bc_iters = 5,000 fixed steps) and the
iteration-0 policy of GAIL/EAIRL (BC fit, no c: ``bc_start``) and DIGAIL/SEAIRL (VAE fit), each evaluated as
the trainer evaluates (deterministic mean action, c = argmax Q fed back; 10 episodes per train
scenario, the trainer's evaluation seeds). GAIL and EAIRL share their start (same networks, same
fit, same seed), as do DIGAIL and SEAIRL (tests/test_trainer.py pins that), so one of each pair
is fitted. Writes docs/results/pretraining.json and .md (``--out``). One process, one thread.

Resumable: rows already in the results file are not measured again — only when they were measured
with the same ``--set``, ``--episodes`` and ``--eval-seed``, the same preset (each row records its
config's fingerprint, ``recipe``) and the same demonstrations (``demos_digest``, of the arrays); a file
of other settings is refused (choose another ``--out``), and keys or commands the file held besides
its rows are kept. Rows measured before those records existed are reported as unchecked.
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch

SHARED = {"gail": "eairl", "seairl": "digail"}
DEFAULT_OUT = "docs/results/pretraining"


MIN_EPISODES = 50         # per suite: 10 episodes of one scenario are ±0.15 of success
TUNING_SEED = 5_000_000   # evaluation positions for choosing defaults (the curves use 1,000,000)


def measure(algo: str, suite: str, seed: int, demos: str, episodes: int, eval_seed: int = TUNING_SEED,
            **overrides) -> dict:
    import shutil
    import tempfile

    scratch = tempfile.mkdtemp(prefix="seairl-bench-pretrain-")   # a fresh folder per fit, removed after
    try:
        return _measure(algo, suite, seed, demos, episodes, scratch, eval_seed, **overrides)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _measure(algo, suite, seed, demos, episodes, scratch, eval_seed, **overrides) -> dict:
    from seairl.core.config import preset
    from seairl.data.demos import ensure_demos
    from seairl.training.evaluation import evaluate_policy
    from seairl.training.trainer import Trainer

    cfg = preset(algo, suite=suite, seed=seed, demos=demos, sessions_dir=scratch,
                 session=f"{algo}-{suite}-s{seed}", **overrides)
    ensure_demos(cfg, progress=False)
    stamp = row_stamp(algo, suite, seed, demos, overrides)
    tr = Trainer(cfg, progress=False)
    t0 = time.time()
    tr.pretrain()
    fit_s = time.time() - t0
    t1 = time.time()
    episodes = max(episodes, -(-MIN_EPISODES // len(tr.scenarios)))   # >= 50 per suite (Fetch, Hopper: 1 scenario)
    res, _ = evaluate_policy(tr.models, tr.suite, tr.scenarios, episodes, seed=eval_seed)
    key = "success" if tr.suite.metric == "success" else "return"
    out = {"algo": algo, "suite": suite, "seed": seed, "score": float(np.mean([r[key] for r in res])),
           "fit_s": fit_s, "eval_s": time.time() - t1, "metric": tr.suite.metric,
           "log_std": tr.models.policy.log_std.detach().tolist(), "overrides": overrides, "eval_seed": eval_seed,
           "episodes": episodes, **stamp, "date": time.strftime("%Y-%m-%d")}
    s = tr.pretrain_summary
    if s is not None:
        out.update({k: s[k] for k in ("steps", "best_step", "stopped", "heldout_neg_log_pi",
                                      "train_episodes", "heldout_episodes")})
        out["heldout_switch_rate"] = s["history"][-1]["pretrain/heldout_switch_rate"] if s["history"] else None
    else:
        out["train_neg_log_pi_last_batch"] = tr.bc_loss
    return out


def table(rows: list[dict]) -> str:
    """One line per suite; a column whose algorithm was not run (``--algos``) reads "—" (ratios need BC)."""
    lines = ["| suite | metric | BC (final) | GAIL / EAIRL start | ratio | DIGAIL / SEAIRL start | ratio | "
             "fit s (BC / GAIL / SEAIRL) | eval s |", "|---|---|---|---|---|---|---|---|---|"]
    for suite in dict.fromkeys(r["suite"] for r in rows):
        R = {a: [r for r in rows if r["suite"] == suite and r["algo"] == a] for a in ("bc", "gail", "seairl")}
        metric = next(v[0]["metric"] for v in R.values() if v)
        ms = {a: (np.mean([r["score"] for r in v]), np.std([r["score"] for r in v])) for a, v in R.items() if v}
        ft = {a: f"{np.mean([r['fit_s'] for r in v]):.0f}" if v else "—" for a, v in R.items()}
        ev = np.mean([r["eval_s"] for v in R.values() for r in v])
        form = (lambda m: f"{m[0]:.2f} ± {m[1]:.2f}") if metric == "success" else (lambda m: f"{m[0]:.0f} ± {m[1]:.0f}")
        fmt = lambda a: form(ms[a]) if a in ms else "—"
        ratio = lambda a: (f"{ms[a][0] / ms['bc'][0]:.2f}" if ms["bc"][0] else "nan") if a in ms and "bc" in ms else "—"
        lines.append(f"| {suite} | {metric} | {fmt('bc')} | {fmt('gail')} | {ratio('gail')} | "
                     f"{fmt('seairl')} | {ratio('seairl')} | {ft['bc']} / {ft['gail']} / {ft['seairl']} | {ev:.0f} |")
    return "\n".join(lines)


DIAGNOSIS = """## Why the old VAE start was weak (MT10, seed 0, 10 episodes per task; measured at main 502a09d)

| policy | fit | per-step −log π on the demonstrations | success | fit s |
|---|---|---|---|---|
| BC (`--algo bc`, 2×256, 5,000 steps × 256) | — | −3.38 | 0.70 | 10 |
| old VAE (2×64, 400 whole-episode iterations × 64 episodes) | c argmax fed back | +0.44 (Gumbel c: +0.56) | 0.18 | 58 |
| BC 2×64 with the old VAE's step count and batch (400 × 12,800) | — | +0.74 | 0.64 | 6 |

* **Gradient steps / capacity** explain the poor likelihood but *not* the poor success: a BC policy
  fitted as badly as the VAE decoder (+0.74 vs +0.44) still reaches 0.64.
* **Gumbel c in training vs argmax at evaluation** is not it: on the demonstrations the decoder's
  likelihood with c = argmax Q fed back (+0.44) is as good as with Gumbel samples (+0.56).
* **Q's c switching at every step** is not it either: along the demonstrations argmax c switches at
  2.9% of the steps (≈ 6 times per 200-step episode) and the three values are used 37/33/30%.
* **The cause is closed-loop c.** The decoder relies on c (−log π with c fixed to one value: +2.9 to
  +3.7 vs +0.44), and Q, fed the *expert's* a_{t-1} during the VAE, learns to read the sub-task off
  the previous action. In evaluation the previous action is the policy's own, which follows c, so Q
  reads back its own c: c switches at 0.75% of the steps and 27% of the evaluation episodes never
  change c (3.5% of the demonstrations), and the policy stays in the wrong sub-task.

The fix feeds Q the decoder's own (no-grad) mean action as a_{t-1} while pretraining, as at
evaluation (`vae_prev_action = "policy"`), and gives the decoder hard one-hot c (straight-through
Gumbel). With it and the windowed, early-stopped fit, MT10 seed 0 reached 0.71 (2×256; window 4 ×
128 windows, lr 2e-3, 32 s) to 0.74 (window 8 × 64, 114 s), beside BC's 0.70 and BC-with-early-stopping 0.72 (these three with the first stopping criterion, held-out −log π at the fitted std; the table above uses the std profiled out).
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suites", nargs="+", default=["mt10", "ml5", "fetch", "hopper"])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--demos-dir", default="data")
    ap.add_argument("--algos", nargs="+", default=["bc", "gail", "seairl"])
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--eval-seed", type=int, default=TUNING_SEED,
                    help="first evaluation position (default: the tuning positions, never the curves' 1,000,000)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="config overrides for the GAIL/SEAIRL fits (e.g. vae_beta=0); BC is never changed")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    sets = sets_of(a)
    out = Path(a.out)
    done = _resumable_rows(out.with_suffix(".json"), a, sets)
    have = {(r["algo"], r["suite"], r["seed"]) for r in done}
    rows = list(done)
    for suite in a.suites:
        for seed in range(a.seeds):
            for algo in a.algos:
                if (algo, suite, seed) in have:
                    continue
                over = {} if algo == "bc" else sets
                r = measure(algo, suite, seed, f"{a.demos_dir}/{suite}_demos.npz", a.episodes, a.eval_seed, **over)
                r["episodes_asked"] = a.episodes
                print(json.dumps({k: v for k, v in r.items() if k != "log_std"}), flush=True)
                rows.append(r)
                write(out, rows, a)
    write(out, rows, a)


def sets_of(a) -> dict:
    """The ``--set`` overrides of parsed arguments ``a`` (a FIELD=VALUE without "=" exits with its name)."""
    out = {}
    for kv in a.set:
        k, sep, v = kv.partition("=")
        if not sep:
            raise SystemExit(f"--set {kv!r}: expected FIELD=VALUE")
        out[k] = json.loads(v) if v[:1] in "-0123456789[{tn" else v
    return out


def _gail_fit(sets: dict) -> str:
    """How GAIL / EAIRL's start is fitted under overrides ``sets`` (``bc_start``)."""
    from seairl.core.config import TrainConfig

    if sets.get("bc_start", TrainConfig.bc_start) == "bc_row":
        return "the BC row's recipe on every episode, the log-std from a held-out fit"
    return "BC fit with the VAE's windows and early stopping"


def recipe(algo: str, suite: str, seed: int, overrides: dict) -> str:
    """The preset's config fingerprint (``finetune.fingerprint``: every field but the
    session's place and demonstrations — a changed default changes it)."""
    from finetune import fingerprint
    from seairl.core.config import preset

    return fingerprint(preset(algo, suite=suite, seed=seed, **overrides))


def row_stamp(algo: str, suite: str, seed: int, demos: str, overrides: dict) -> dict:
    """What a row was measured on besides its command-line settings: :func:`recipe` and the
    demonstrations' digest (:func:`seairl.data.demos.demos_digest`, of the arrays)."""
    return {"recipe": recipe(algo, suite, seed, overrides), "demos_digest": digest_of(demos)}


def digest_of(demos: str) -> str | None:
    """:func:`seairl.data.demos.demos_digest` of the file, None when it is not there."""
    from seairl.data.demos import demos_digest

    return demos_digest(demos) if Path(demos).is_file() else None


def _resumable_rows(path: Path, a, sets: dict) -> list[dict]:
    """The rows already in the results file ``path`` (they are not measured again), provided every one
    was measured with this invocation's settings (config overrides — none for BC —, evaluation
    position, episodes asked per scenario); otherwise a SystemExit naming the file and the first row
    that differs, so rows of two settings never share one table under one command line."""
    if not path.exists():
        return []
    try:
        before = json.loads(path.read_text())
        rows = before["rows"]
    except (ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"{path}: not a pretrain study results file ({e}); move it away or choose another --out")
    meta = before.get("meta") or {}
    for r in rows:
        want = ({} if r.get("algo") == "bc" else sets, a.eval_seed, a.episodes)
        has = (r.get("overrides", {}), r.get("eval_seed"), r.get("episodes_asked", meta.get("episodes_per_scenario")))
        if has != want:
            raise SystemExit(
                f"{path}: row {r.get('algo')}/{r.get('suite')}/seed {r.get('seed')} was measured with overrides "
                f"{has[0]}, evaluation seed {has[1]}, {has[2]} episodes per scenario; this command asks for "
                f"{want[0]}, {want[1]}, {want[2]}. Choose another --out (or move the file away) so the two "
                "settings do not share one table.")
    demos_dir, unchecked, digests = getattr(a, "demos_dir", "data"), 0, {}
    for r in rows:
        if "recipe" not in r:            # measured before rows recorded their recipe and demonstrations
            unchecked += 1
            continue
        demos = f"{demos_dir}/{r['suite']}_demos.npz"
        if demos not in digests:
            digests[demos] = digest_of(demos)
        now = recipe(r["algo"], r["suite"], r["seed"], r.get("overrides", {}))
        for what, had, has in (("another preset (config fingerprint)", r["recipe"], now),
                               (f"other demonstrations ({demos}, digest of the arrays)", r.get("demos_digest"),
                                digests[demos])):
            if had != has:
                raise SystemExit(
                    f"{path}: row {r['algo']}/{r['suite']}/seed {r['seed']} was measured on {what}: "
                    f"{had} then, {has} now. Its start would be reported beside rows measured on today's; choose "
                    "another --out (or move the file away) to measure today's.")
    if unchecked:
        print(f"{path}: {unchecked} of {len(rows)} rows were measured before rows recorded their preset and "
              "demonstrations; they are kept unchecked")
    return rows


def write(out: Path, rows: list[dict], a) -> None:
    """The JSON and Markdown results (atomically); whatever else the JSON held (hand-added keys, the
    commands of earlier invocations) is kept."""
    from seairl.io.sessions import atomic_path

    out.parent.mkdir(parents=True, exist_ok=True)
    command = ("python experiments/pretrain.py --suites " + " ".join(a.suites) + f" --seeds {a.seeds}"
               + (f" --episodes {a.episodes}" if a.episodes != 10 else "")
               + (" --algos " + " ".join(a.algos) if a.algos != ["bc", "gail", "seairl"] else "")
               + (f" --eval-seed {a.eval_seed}" if a.eval_seed != TUNING_SEED else "")
               + (" --set " + " ".join(a.set) if a.set else "")
               + (f" --demos-dir {a.demos_dir}" if getattr(a, "demos_dir", "data") != "data" else "")
               + (f" --out {a.out}" if str(getattr(a, "out", DEFAULT_OUT)) != DEFAULT_OUT else ""))
    path = out.with_suffix(".json")
    before = json.loads(path.read_text()) if path.exists() else {}
    old = before.get("meta") or {}
    commands = list(old.get("commands", [])) + ([old["command"]] if old.get("command") else [])
    commands = list(dict.fromkeys(commands + [command]))
    meta = {**old, "command": command, "eval_seed": a.eval_seed,
            "episodes_per_scenario": a.episodes, "threads": 1, "host": platform.node(),
            "date": time.strftime("%Y-%m-%d"), "shared_starts": SHARED}
    if len(commands) > 1:
        meta["commands"] = commands
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps({**before, "meta": meta, "rows": rows}, indent=1))
    md = ["# Each preset's start beside behaviour cloning", "",
          f"`{meta['command']}` ({meta['date']}, one thread). Mean ± std over seeds; "
          f"{a.episodes} deterministic evaluation episodes per train scenario (at least {MIN_EPISODES} per suite) from position {a.eval_seed:,} "
          "(the tuning positions; the curves' evaluations start at 1,000,000), evaluated as the trainer's "
          "iteration-0 evaluation: mean action, c = argmax Q fed back. BC = `--algo bc` (5,000 fixed steps). "
          f"GAIL and EAIRL share one start ({_gail_fit(sets_of(a))}), DIGAIL and SEAIRL another "
          "(the windowed VAE, stopped on held-out likelihood). ratio = start / BC. fit s = pretraining wall time on one core.", "",
          table(rows)] + (["", DIAGNOSIS] if str(getattr(a, "out", DEFAULT_OUT)) == DEFAULT_OUT else [])   # the diagnosis belongs to that file
    if len(commands) > 1:
        md.insert(3, "Rows written by: " + "; ".join(f"`{c}`" for c in commands) + ".\n")
    with atomic_path(out.with_suffix(".md")) as tmp:
        tmp.write_text("\n".join(md))


if __name__ == "__main__":
    main()
