"""Few-demonstration adaptation (issue 53), read from a sessions folder: which sessions learned ML5's transfer
scenarios from k demonstrations each, starting from a phase-1 session (``seairl train --start-from``) or from
their own start, and the environment-reward oracle beside them.

A session is an *adaptation row* when it trains on (a subset of) its suite's transfer scenarios: ``adapted`` if
its config names a ``start_from`` checkpoint, else ``from scratch``; k is the fewest expert episodes per
scenario in its ``demos.json`` (sessions without one are left out: k is not known). An *oracle* is a transfer run
(``seairl transfer --reward env``) of any session of the folder whose results folder name starts with
``oracle-adapt`` (``experiments/adapt_study.sh``'s). Success is the final checkpoint's on the positions of
``eval/final.json`` where a session has one (the study's transfer evaluation positions), else its last
in-training evaluation; ``eval/start.json`` likewise for the start (iteration 0). Reads only.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..envs import get_suite
from ..io import sessions as S

ORACLE_PREFIX = "oracle-adapt"
ROW_ORDER = ("adapted gail", "adapted digail", "adapted eairl", "adapted seairl",
             "from scratch bc", "from scratch gail", "from scratch digail", "from scratch eairl",
             "from scratch seairl")
_BAD = (S.SessionError, OSError, ValueError, KeyError, TypeError, AttributeError)


def adaptation_inputs(root: Path) -> list[Path]:
    """The files of session ``root`` that :func:`adaptation_runs` reads (a cache of it is keyed on them)."""
    root = Path(root)
    return [root / n for n in ("config.json", "demos.json", "status.json", "evals.parquet", "metrics.parquet")] + \
        [*root.glob("eval/*.json"), *root.glob(f"transfer/{ORACLE_PREFIX}*/run.json"),
         *root.glob(f"transfer/{ORACLE_PREFIX}*/evals.parquet")]


def _curve(evals: pd.DataFrame | None) -> list[tuple[int, float]]:
    """(environment steps, success averaged over the scenarios) per evaluation."""
    if evals is None or not len(evals) or "success_rate" not in evals:
        return []
    g = evals.groupby("env_step")["success_rate"].mean()
    return [(int(s), float(v)) for s, v in g.items()]


def _eval_success(root: Path, name: str):
    p = root / "eval" / f"{name}.json"
    return float(json.loads(p.read_text())["mean_success_rate"]) if p.is_file() else None


def _finished(root: Path) -> dict | None:
    """The status.json of a finished session, else None."""
    p = root / "status.json"
    st = json.loads(p.read_text()) if p.is_file() else {}
    return st if isinstance(st, dict) and st.get("state") == "finished" else None


def _oracles(root: Path, seed: int) -> list[dict]:
    rows = []
    for run_json in sorted(root.glob(f"transfer/{ORACLE_PREFIX}*/run.json")):     # only the oracles' folders
        info, name = json.loads(run_json.read_text()), run_json.parent.name
        if info.get("reward") == "env":
            rows.append(dict(row="oracle", name=name, algo="env", k=None, seed=int(info.get("session_seed", seed)),
                             session=f"{root.name}/transfer/{name}", start=info.get("initial_success"),
                             final=info.get("final_success"), env_steps=int(info.get("env_steps") or 0),
                             wall_s=info.get("wall_time_s"), curve=_curve(S.read_table(run_json.parent, "evals"))))
    return rows


def _adapted(root: Path, cfg) -> dict | None:
    transfer = set(get_suite("ml5").transfer_scenarios)
    if not cfg.scenarios or not set(cfg.scenarios) <= transfer:
        return None
    demos = S.read_demos(root)
    per = demos.get("episodes_per_scenario") if isinstance(demos, dict) else None
    status = _finished(root)
    if not per or status is None:           # k unknown (written before demos.json), or not finished
        return None
    curve = _curve(S.read_table(root, "evals"))
    metrics = S.read_table(root, "metrics")
    final, start = _eval_success(root, "final"), _eval_success(root, "start")
    return dict(row=f"{'adapted' if cfg.start_from else 'from scratch'} {cfg.algo}", name=root.name, algo=cfg.algo,
                k=int(min(per.values())), seed=int(cfg.seed), session=root.name,
                start=start if start is not None else (curve[0][1] if curve else None),
                final=final if final is not None else (curve[-1][1] if curve else None),
                env_steps=int(status.get("env_steps") or 0),
                wall_s=float(metrics["wall_time"].iloc[-1]) if metrics is not None and len(metrics) else None,
                curve=curve)


def adaptation_runs(folder: Path) -> pd.DataFrame:
    """One row per finished adaptation session and oracle run of ``folder``: ``row`` ("adapted seairl",
    "from scratch bc", "oracle" — "oracle <name>" where the folder holds oracle runs of several names, e.g. two
    budgets), ``algo``, ``k`` (NaN for the oracle), ``seed``, ``session``, ``start`` and ``final`` success,
    ``env_steps``, ``wall_s`` (training's wall time, pretraining included) and ``curve`` (list of (env steps,
    success)). Sessions that cannot be read are left out. Empty (with those columns) where the folder has none;
    a :class:`~seairl.io.sessions.SessionError` if ``folder`` is not a folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise S.SessionError(f"{folder}: no such folder")
    rows = []
    for root in sorted(p for p in folder.iterdir() if (p / "config.json").is_file()):
        try:
            cfg = S.read_config(root)
            if cfg.suite != "ml5":
                continue
            rows += _oracles(root, cfg.seed)
            row = _adapted(root, cfg)
        except _BAD:
            continue
        if row is not None:
            rows.append(row)
    names = {r["name"] for r in rows if r["row"] == "oracle"}
    if len(names) > 1:
        for r in rows:
            if r["row"] == "oracle":
                r["row"] = f"oracle {r['name']}"
    cols = ["row", "name", "algo", "k", "seed", "session", "start", "final", "env_steps", "wall_s", "curve"]
    return pd.DataFrame(rows, columns=cols)


def _order(row: str) -> tuple:
    return (row.startswith("oracle"), ROW_ORDER.index(row) if row in ROW_ORDER else len(ROW_ORDER), row)


def steps_to_reach(curve, level: float):
    """The environment steps of the first point of ``curve`` at or above ``level`` (None if none is)."""
    return next((s for s, v in curve if v >= level), None)


def _pm(xs, fmt=".2f") -> str:
    """mean ± std (ddof 0) of the values that are known; "(m of n)" after it where some are not."""
    xs = list(xs)
    known = [float(x) for x in xs if x is not None and not (isinstance(x, float) and np.isnan(x))]
    if not known:
        return "—"
    out = f"{np.mean(known):{fmt}} ± {np.std(known):{fmt}}" if len(known) > 1 else f"{known[0]:{fmt}}"
    return out if len(known) == len(xs) else f"{out} ({len(known)} of {len(xs)})"


def adaptation_table(runs: pd.DataFrame, reach: float = 0.8) -> pd.DataFrame:
    """Per (k, row): n, start and final success (mean ± std over seeds), the median steps to ``reach`` over the
    seeds that got there (with how many did) and the wall time per run. The oracle (no k) comes last."""
    out = []
    ks = sorted({int(k) for k in runs["k"].dropna()}) if len(runs) else []
    for k in ks + [None]:
        sel = runs[runs["k"].isna()] if k is None else runs[runs["k"] == k]
        for row in sorted(set(sel["row"]), key=_order):
            xs = sel[sel["row"] == row]
            reached = [s for s in (steps_to_reach(c, reach) for c in xs["curve"]) if s is not None]
            out.append({"k": "—" if k is None else str(k), "row": row, "n": len(xs), "start": _pm(xs["start"]),
                        "final": _pm(xs["final"]),
                        f"steps to {reach}": (f"{np.median(reached):,.0f} ({len(reached)}/{len(xs)})" if reached
                                              else f"— (0/{len(xs)})"),
                        "wall per run (s)": _pm(xs["wall_s"], ".0f")})
    return pd.DataFrame(out)


def mean_curves(runs: pd.DataFrame) -> dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """``{(k, row): (env steps, mean success, std, seeds)}``: at every step any seed of the row was evaluated
    at, the mean and std over the seeds evaluated there (and how many were)."""
    out = {}
    for (k, row), xs in runs.groupby([runs["k"].fillna(-1), "row"]):
        curves = [dict(c) for c in xs["curve"] if c]
        if not curves:
            continue
        steps = sorted(set().union(*curves))
        vals = [[c[s] for c in curves if s in c] for s in steps]
        out[(None if k == -1 else int(k), row)] = (np.array(steps), np.array([np.mean(v) for v in vals]),
                                                   np.array([np.std(v) for v in vals]),
                                                   np.array([len(v) for v in vals]))
    return out


def adaptation_traces(runs: pd.DataFrame, k: int, showlegend: bool = True) -> list:
    """The curves of one k's panel: each row of that k (solid: adapted; dashed: from scratch) and the oracle
    (dotted), mean over seeds with a ± std band where there are several."""
    from .figures import algo_curve
    out = []
    curves = {key: v for key, v in mean_curves(runs).items() if key[0] in (k, None)}
    end = max((int(x[-1]) for x, *_ in curves.values()), default=0)
    for (kk, row), (x, m, sd, n) in sorted(curves.items(), key=lambda t: _order(t[0][1])):
        seeds = int(n.max())
        if len(x) == 1 and end > 0:        # no adversarial phase (BC): its one value as a level across the panel
            x, m, sd = np.array([0, end]), np.repeat(m, 2), np.repeat(sd, 2)
        for t in algo_curve("expert" if kk is None else row.split()[-1], x, m, sd if seeds > 1 else None,
                            name=f"{row} (n={seeds})", showlegend=showlegend):
            t.line.dash = "dot" if kk is None else ("dash" if row.startswith("from scratch") else None)
            out.append(t)
    return out


def adaptation_ks(runs: pd.DataFrame) -> list[int]:
    """The k of the folder's adaptation rows, ascending."""
    return sorted({int(k) for k in runs["k"].dropna()}) if len(runs) else []


def adaptation_figure(runs: pd.DataFrame):
    """Success vs environment steps, one panel per k (:func:`adaptation_traces`), or None without adaptation
    rows. The report's adaptation figure."""
    from plotly.subplots import make_subplots
    ks = adaptation_ks(runs)
    if not ks:
        return None
    fig = make_subplots(rows=1, cols=len(ks), subplot_titles=[f"k = {k}" for k in ks], shared_yaxes=True)
    for j, k in enumerate(ks, start=1):
        for t in adaptation_traces(runs, k, showlegend=j == 1):
            fig.add_trace(t, row=1, col=j)
        fig.update_xaxes(title_text="environment steps", row=1, col=j)
    fig.update_yaxes(range=[0, 1.05], title_text="success (transfer scenarios)", row=1, col=1)
    fig.update_layout(template="plotly_white", height=420)
    return fig


def adaptation_markdown(runs: pd.DataFrame, reach: float = 0.8, level: int = 2) -> list[str]:
    """The report's section on the adaptation rows of ``runs`` (:func:`adaptation_runs`); [] if there are none."""
    if not len(runs):
        return []
    t = adaptation_table(runs, reach)
    cols = list(t.columns)
    return ["#" * level + " Few-demonstration adaptation (ML5 transfer scenarios)", "",
            "Each phase-1 session adapted to the transfer scenarios from k expert demonstrations per scenario "
            "(`seairl train --start-from`: its networks, normaliser and σ; Q frozen), the same presets from their "
            "own start on the same k, and the environment's reward from the SEAIRL phase-1 start (the oracle). "
            "start = iteration 0 (adapted: the phase-1 policy, zero-shot); final = the last checkpoint (its "
            "`eval/final.json` where the session has one, else its last in-training evaluation); mean ± std "
            f"over seeds; steps to {reach}: the median first in-training evaluation at or above it, over the seeds "
            "that reached it.", "",
            "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols),
            *["| " + " | ".join(str(v) for v in r) + " |" for r in t.itertuples(index=False)]]
