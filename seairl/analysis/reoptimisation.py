"""Re-optimisation where the reward was learned (issue 50, item 2), read from a sessions folder.

A *re-optimisation run* is a frozen-reward run on the session's own **train** scenarios (``seairl transfer
SESSION --scenarios train``, run.json ``"scenarios": "train"``): a new policy trained on the session's frozen
learned reward (``reward: learned``) or, the yardstick, on the environment's own reward with the same learner,
start, c and budget (``reward: env``, the oracle). A learned reward that means the task trains a policy about as
good as the oracle's; one that only keeps a pretrained start does not. The measure is the suite's
(:attr:`seairl.envs.base.Suite.metric`): the final evaluation's success rate, or its mean return on a locomotion
suite. The learned / oracle ratio is taken per session (both runs on the same session, so the same start, c and
positions) and then averaged. Beside it, where the run wrote one (:func:`seairl.analysis.reward_check.paid`), what
the frozen reward pays the new policy over what it pays the expert: a ratio well above 1 beside a worse policy is a
reward that is exploited. Reads only.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..envs import get_suite
from ..io import sessions as S
from .adaptation import _pm

_BAD = (S.SessionError, OSError, ValueError, KeyError, TypeError, AttributeError)
COLUMNS = ["session", "run", "suite", "algo", "seed", "reward", "learner", "init", "steps", "measure",
           "start", "final", "wall_s", "curve", "paid_ratio", "checkpoint"]


def reopt_inputs(root: Path) -> list[Path]:
    """The files of session ``root`` that :func:`reopt_runs` reads."""
    root = Path(root)
    return [root / "config.json", *root.glob("transfer/*/run.json"), *root.glob("transfer/*/evals.parquet"),
            *root.glob("transfer/*/paid.json")]


def _column(measure: str) -> str:
    """The evals column of a suite's measure (``return`` or ``success``)."""
    return "mean_return" if measure == "return" else "success_rate"


def _score(evals: pd.DataFrame | None, iteration: int | None, measure: str) -> float | None:
    """The mean over scenarios of ``measure`` (success rate or mean return) at ``iteration`` (None: the last)."""
    if evals is None or not len(evals):
        return None
    col = _column(measure)
    it = evals["iteration"].max() if iteration is None else iteration
    rows = evals[evals["iteration"] == it]
    return float(rows[col].mean()) if len(rows) and col in rows else None


def _curve(evals: pd.DataFrame | None, measure: str) -> list[tuple[int, float]]:
    """(environment steps, ``measure`` averaged over the scenarios) per evaluation."""
    if evals is None or not len(evals):
        return []
    g = evals.groupby("env_step")[_column(measure)].mean()
    return [(int(s), float(v)) for s, v in g.items()]


def _paid_ratio(run_dir: Path) -> float | None:
    """The run's paid.json ratio (the policy's Σ learner reward / the expert's), None without one."""
    p = run_dir / "paid.json"
    if not p.is_file():
        return None
    r = json.loads(p.read_text()).get("ratio")
    return None if r is None else float(r)


def session_reopt_runs(root: Path) -> list[dict]:
    """One row (:data:`COLUMNS`) per finished re-optimisation run of session ``root`` (a run.json saying
    ``scenarios: train``); runs that cannot be read are left out."""
    root = Path(root)
    cfg = S.read_config(root)
    measure = get_suite(cfg.suite).metric
    rows = []
    for run_json in sorted(root.glob("transfer/*/run.json")):
        try:
            info = json.loads(run_json.read_text())
            if info.get("scenarios") != "train":
                continue
            ev = S.read_table(run_json.parent, "evals")
            rows.append(dict(session=root.name, run=run_json.parent.name, suite=cfg.suite, algo=cfg.algo,
                             seed=int(cfg.seed), reward=info.get("reward", "learned"), learner=info.get("learner"),
                             init=info.get("init"), steps=int(info.get("steps") or 0), measure=measure,
                             start=_score(ev, 0, measure), final=_score(ev, None, measure),
                             wall_s=info.get("wall_time_s"), curve=_curve(ev, measure),
                             paid_ratio=_paid_ratio(run_json.parent),
                             checkpoint=None if info.get("reward") == "env" else info.get("checkpoint", "latest")))
        except _BAD:
            continue
    return rows


def reopt_runs(folder: Path) -> pd.DataFrame:
    """:func:`session_reopt_runs` of every session directly under ``folder`` (sessions that cannot be read are
    left out); empty with :data:`COLUMNS` where there are none. A :class:`~seairl.io.sessions.SessionError` if
    ``folder`` is not a folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise S.SessionError(f"{folder}: no such folder")
    rows = []
    for root in sorted(p for p in folder.iterdir() if (p / "config.json").is_file()):
        try:
            rows += session_reopt_runs(root)
        except _BAD:
            continue
    return pd.DataFrame(rows, columns=COLUMNS)


def reopt_table(runs: pd.DataFrame, oracles: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per (suite, algo, learner, init, steps): the learned reward's and the oracle's final measure (mean ± std
    over sessions), the per-session learned / oracle ratio (sessions with both runs), n, and the median wall
    seconds of each run. ``oracles``: where the oracle runs are taken from instead of ``runs`` (another folder's
    sessions of the same names, when the oracle — which reads no learned reward — ran there once)."""
    out = []
    if not len(runs):
        return pd.DataFrame(out)
    keys = ["suite", "algo", "learner", "init", "steps"]
    for key, g in runs.groupby(keys, sort=True):
        learned = g[g["reward"] == "learned"]
        src = g if oracles is None else oracles
        oracle = src[(src["reward"] == "env") & src["session"].isin(learned["session"])
                     & (src[keys] == pd.Series(dict(zip(keys, key)))).all(axis=1)]
        if not len(learned):
            continue
        per = learned.merge(oracle[["session", "final"]], on="session", how="left", suffixes=("", "_oracle"))
        ok = lambda x: x is not None and not np.isnan(x)
        ratio = [lv / ov if ok(lv) and ok(ov) and ov != 0 else None for lv, ov in zip(per["final"], per["final_oracle"])]
        med = lambda df: float(np.median([w for w in df["wall_s"] if w is not None])) if df["wall_s"].notna().any() else None
        fmt = ".0f" if g["measure"].iloc[0] == "return" else ".2f"
        out.append(dict(zip(keys, key), measure=g["measure"].iloc[0], n=int(len(learned)),
                        learned=_pm(learned["final"], fmt), oracle=_pm(oracle["final"], fmt) if len(oracle) else "—",
                        ratio=_pm(ratio), ratio_mean=float(np.mean(known)) if (known := [x for x in ratio if x is not None]) else None,
                        paid=_pm(paid) if (paid := [x for x in learned["paid_ratio"] if x is not None and not np.isnan(x)]) else "—",
                        learned_wall_s=med(learned), oracle_wall_s=med(oracle) if len(oracle) else None))
    return pd.DataFrame(out)


def reopt_markdown(runs: pd.DataFrame, level: int = 2, oracles: pd.DataFrame | None = None) -> list[str]:
    """The section: what the protocol is and the table (:func:`reopt_table`)."""
    md = [f"{'#' * level} Re-optimisation where the reward was learned", "",
          "A new policy from scratch on the session's frozen learned reward, on its own train scenarios "
          "(`seairl transfer SESSION --scenarios train --init scratch`), beside the oracle: the same learner, "
          "start, c and budget on the environment's reward (`--reward env`). Final checkpoint; success rate, or "
          "the mean return on a locomotion suite; learned / oracle per session, then mean ± std. Paid: Σ of the "
          "frozen reward the new policy earns over the expert's Σ on the same start positions (> 1 with a worse "
          "policy: the reward is exploited).", ""]
    t = reopt_table(runs, oracles)
    if not len(t):
        return md + ["*(no re-optimisation runs)*"]
    md += ["| suite | algo | learner | steps | measure | n | learned reward | oracle | learned / oracle | "
           "paid, policy / expert | wall s (learned, oracle) |", "|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    w = lambda x: "—" if x is None or np.isnan(x) else f"{x:.0f}"
    for r in t.itertuples():
        md.append(f"| {r.suite} | {r.algo} | {r.learner} | {r.steps:,} | {r.measure} | {r.n} | {r.learned} | "
                  f"{r.oracle} | {r.ratio} | {r.paid} | {w(r.learned_wall_s)}, {w(r.oracle_wall_s)} |")
    return md


def reopt_figure(rows: list[dict]):
    """The curves of :func:`session_reopt_runs` rows: the learned reward's runs solid, the oracles dotted (None
    without rows)."""
    import plotly.graph_objects as go
    if not rows:
        return None
    fig = go.Figure()
    for r in rows:
        fig.add_trace(go.Scatter(x=[p[0] for p in r["curve"]], y=[p[1] for p in r["curve"]], mode="lines+markers",
                                 name=r["run"], line=dict(dash="dot" if r["reward"] == "env" else "solid")))
    fig.update_layout(height=360, xaxis_title="environment steps of the new policy",
                      yaxis_title="mean return" if rows[0]["measure"] == "return" else "success rate (mean over the scenarios)",
                      title="A new policy from scratch on this reward (solid) vs the environment's (dotted)")
    return fig
