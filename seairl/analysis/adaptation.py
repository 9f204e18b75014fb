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
             "from scratch seairl", "oracle")


def _curve(evals: pd.DataFrame | None) -> list[tuple[int, float]]:
    """(environment steps, success averaged over the scenarios) per evaluation."""
    if evals is None or not len(evals) or "success_rate" not in evals:
        return []
    g = evals.groupby("env_step")["success_rate"].mean()
    return [(int(s), float(v)) for s, v in g.items()]


def _eval_success(root: Path, name: str):
    p = root / "eval" / f"{name}.json"
    try:
        return float(json.loads(p.read_text())["mean_success_rate"])
    except (OSError, ValueError, KeyError):
        return None


def adaptation_runs(folder: Path) -> pd.DataFrame:
    """One row per adaptation session and oracle run of ``folder``: ``row`` (e.g. "adapted seairl",
    "from scratch bc", "oracle"), ``algo``, ``k`` (None for the oracle), ``seed``, ``session``, ``start`` and
    ``final`` success, ``env_steps``, ``wall_s`` (training's wall time) and ``curve`` (list of (env steps,
    success)). Empty (with those columns) where the folder has none."""
    rows = []
    folder = Path(folder)
    for root in sorted(p for p in folder.iterdir() if (p / "config.json").is_file()) if folder.is_dir() else []:
        try:
            cfg = S.read_config(root)
        except (S.SessionError, ValueError):
            continue
        if cfg.suite != "ml5":
            continue
        evals = S.read_table(root, "evals")
        for name, run in S.transfer_runs(root).items():
            info = run["run"] or {}
            if name.startswith(ORACLE_PREFIX) and info.get("reward") == "env":
                curve = _curve(run["evals"])
                rows.append(dict(row="oracle", algo="env", k=None, seed=int(info.get("session_seed", cfg.seed)),
                                 session=f"{root.name}/transfer/{name}", start=info.get("initial_success"),
                                 final=info.get("final_success"), env_steps=int(info.get("env_steps", 0)),
                                 wall_s=info.get("wall_time_s"), curve=curve))
        transfer = set(get_suite("ml5").transfer_scenarios)
        if not cfg.scenarios or not set(cfg.scenarios) <= transfer:
            continue
        demos = S.read_demos(root)
        if not demos or not demos.get("episodes_per_scenario"):
            continue
        curve = _curve(evals)
        metrics = S.read_table(root, "metrics")
        final = _eval_success(root, "final")
        start = _eval_success(root, "start")
        status = S.session_status(root)
        rows.append(dict(row=f"{'adapted' if cfg.start_from else 'from scratch'} {cfg.algo}", algo=cfg.algo,
                         k=int(min(demos["episodes_per_scenario"].values())), seed=int(cfg.seed), session=root.name,
                         start=start if start is not None else (curve[0][1] if curve else None),
                         final=final if final is not None else (curve[-1][1] if curve else None),
                         env_steps=int(status.get("env_steps") or 0),
                         wall_s=float(metrics["wall_time"].iloc[-1]) if metrics is not None and len(metrics) else None,
                         curve=curve))
    cols = ["row", "algo", "k", "seed", "session", "start", "final", "env_steps", "wall_s", "curve"]
    return pd.DataFrame(rows, columns=cols)


def steps_to_reach(curve, level: float):
    """The environment steps of the first point of ``curve`` at or above ``level`` (None if none is)."""
    return next((s for s, v in curve if v >= level), None)


def _pm(xs, fmt=".2f") -> str:
    xs = [float(x) for x in xs if x is not None and not (isinstance(x, float) and np.isnan(x))]
    if not xs:
        return "—"
    return f"{np.mean(xs):{fmt}} ± {np.std(xs):.2f}" if len(xs) > 1 else f"{xs[0]:{fmt}}"


def adaptation_table(runs: pd.DataFrame, reach: float = 0.8) -> pd.DataFrame:
    """Per (k, row): n, start and final success (mean ± std over seeds), the median steps to ``reach`` over the
    seeds that got there (with how many did) and the wall time per run. The oracle (no k) comes last."""
    out = []
    ks = sorted({int(k) for k in runs["k"].dropna()}) if len(runs) else []
    for k in ks + [None]:
        sel = runs[runs["k"].isna()] if k is None else runs[runs["k"] == k]
        for row in sorted(set(sel["row"]), key=lambda r: ROW_ORDER.index(r) if r in ROW_ORDER else len(ROW_ORDER)):
            xs = sel[sel["row"] == row]
            reached = [s for s in (steps_to_reach(c, reach) for c in xs["curve"]) if s is not None]
            out.append({"k": "—" if k is None else str(k), "row": row, "n": len(xs), "start": _pm(xs["start"]),
                        "final": _pm(xs["final"]),
                        f"steps to {reach}": (f"{np.median(reached):,.0f} ({len(reached)}/{len(xs)})" if reached
                                              else f"— (0/{len(xs)})"),
                        "wall per run (s)": _pm(xs["wall_s"], ".0f")})
    return pd.DataFrame(out)


def mean_curves(runs: pd.DataFrame) -> dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``{(k, row): (env steps, mean success, std)}`` over the seeds of each row, on the steps every seed has."""
    out = {}
    for (k, row), xs in runs.groupby([runs["k"].fillna(-1), "row"]):
        curves = [dict(c) for c in xs["curve"] if c]
        if not curves:
            continue
        steps = sorted(set.intersection(*(set(c) for c in curves)))
        vals = np.array([[c[s] for s in steps] for c in curves])
        out[(None if k == -1 else int(k), row)] = (np.array(steps), vals.mean(0), vals.std(0))
    return out


def adaptation_figure(runs: pd.DataFrame):
    """Success vs environment steps, one panel per k: each row's mean over seeds (± std band), the oracle in
    every panel. The report's adaptation figure."""
    from plotly.subplots import make_subplots

    from .figures import algo_curve
    curves = mean_curves(runs)
    ks = sorted({k for k, _ in curves if k is not None})
    fig = make_subplots(rows=1, cols=max(1, len(ks)), subplot_titles=[f"k = {k}" for k in ks], shared_yaxes=True)
    for j, k in enumerate(ks, start=1):
        for (kk, row), (x, m, sd) in sorted(curves.items(), key=lambda t: str(t[0])):
            if kk not in (k, None):
                continue
            sel = (runs["row"] == row) & ((runs["k"] == k) if kk is not None else runs["k"].isna())
            n = int(sel.sum())
            for t in algo_curve("expert" if row == "oracle" else row.split()[-1], x, m, sd if n > 1 else None,
                                name=f"{row} (n={n})", showlegend=j == 1):
                t.line.dash = "dot" if row == "oracle" else ("dash" if row.startswith("from scratch") else None)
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
            "start = iteration 0 (adapted: the phase-1 policy, zero-shot); final = the last checkpoint; mean ± std "
            f"over seeds; steps to {reach}: the median first in-training evaluation at or above it, over the seeds "
            "that reached it.", "",
            "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols),
            *["| " + " | ".join(str(v) for v in r) + " |" for r in t.itertuples(index=False)]]
