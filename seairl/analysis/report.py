"""``seairl report``: the reproduction grid's results as Markdown + PNG figures.

Reads a grid folder written by ``seairl reproduce`` (its ``grid.json`` and every session's
``reproduce.json``, evaluation tables and analysis files through :mod:`seairl.io.sessions`) and
writes Table I (returns) and Table II (success rates) with the paper's numbers beside ours,
Fig. 3 (learning curves), Fig. 4 (success per scenario), Fig. 5 (reward per sub-task, unshaped
r vs shaped f), Fig. 6 (t-SNE of expert samples by scenario / inferred c / true phase), and the
posterior's agreement with the experts' true phases (NMI / ARI). Figures are plotly exported by
kaleido, which drives the system's Chromium (``BROWSER_PATH``; Debian: /usr/bin/chromium).
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ..core.config import ALL_ALGOS, SUITE_ORDER
from ..core.learners import learner_class, learner_suffix
from ..data.demos import NO_GROUND_TRUTH
from .figures import algo_bars, algo_curve, cluster_figures, phase_agreement, reward_figure, tsne_embedding
from ..palette import ALGO_COLOR, ALGO_LABEL
from .paper import TABLE_I, TABLE_II
from ..io import sessions as S

TABLE_I_SUITES = ("hopper", "walker", "fetch")
TABLE_II_SUITES = ("fetch", "mt10", "ml5")


class ReportError(ValueError):
    """A grid folder that cannot be reported on; the message names it."""


def read_grid(grid_dir: Path) -> tuple[dict, pd.DataFrame]:
    """``(grid.json, one row per finished session)`` of a grid folder."""
    grid_dir = Path(grid_dir)
    gf = grid_dir / "grid.json"
    if not gf.exists():
        raise ReportError(f"{grid_dir} is not a reproduction grid (no grid.json); "
                          f"run `seairl reproduce` first")
    grid = json.loads(gf.read_text())
    rows = []
    for p in sorted(grid_dir.glob("*/reproduce.json")):
        try:
            d = json.loads(p.read_text())
        except json.JSONDecodeError as e:
            raise ReportError(f"{p} is not valid JSON ({e})") from e
        d["path"] = str(p.parent)
        rows.append(d)
    if not rows:
        raise ReportError(f"{grid_dir} has no finished sessions (no */reproduce.json)")
    return grid, pd.DataFrame(rows)


def _value(df: pd.DataFrame, suite: str) -> pd.Series:
    """The table metric of each session: return (locomotion), success (fetch, mt10), transfer success (ml5)."""
    if suite == "ml5":
        return df["transfer_success"]
    if suite in ("hopper", "walker"):
        return df["mean_return"]
    return df["success_rate"]


def _cell(x: pd.Series, fmt: str) -> str:
    x = x.dropna()
    if not len(x):
        return "—"
    if len(x) == 1:
        return f"{x.iloc[0]:{fmt}} (n=1)"
    return f"{x.mean():{fmt}} ± {x.std(ddof=0):{fmt}} (n={len(x)})"


def _paper(table: dict, algo: str, suite: str, fmt: str) -> str:
    v = table.get(algo, {}).get(suite)
    if v is None:
        return "—"
    if isinstance(v, tuple):
        return f"{v[0]:{fmt}} ± {v[1]:{fmt}}"
    return f"{v:{fmt}}"


def table_i(df: pd.DataFrame, algos) -> str:
    head = "| algorithm | " + " | ".join(f"{s} (ours) | {s} (paper)" for s in TABLE_I_SUITES) + " |"
    lines = [head, "|" + "---|" * (1 + 2 * len(TABLE_I_SUITES))]
    for a in algos:
        cells = []
        for s in TABLE_I_SUITES:
            sub = df[(df.algo == a) & (df.suite == s)]
            cells += [_cell(sub["mean_return"], ".1f"), _paper(TABLE_I, a, s, ".2f")]
        lines.append(f"| {ALGO_LABEL[a]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table_ii(df: pd.DataFrame, algos) -> str:
    cols = ["fetch", "mt10", "ml5"]
    head = ("| algorithm | " + " | ".join(f"{s} (ours) | {s} (paper)" for s in cols)
            + " | ml5 train scenarios (ours) | ml5 transfer before PPO (ours) |")
    lines = [head, "|" + "---|" * (3 + 2 * len(cols))]
    for a in algos:
        cells = []
        for s in cols:
            sub = df[(df.algo == a) & (df.suite == s)]
            cells += [_cell(_value(sub, s), ".2f") if len(sub) else "—", _paper(TABLE_II, a, s, ".2f")]
        ml5 = df[(df.algo == a) & (df.suite == "ml5")]
        cells.append(_cell(ml5["success_rate"], ".2f") if len(ml5) else "—")
        cells.append(_cell(ml5["transfer_initial_success"], ".2f") if len(ml5) and
                     "transfer_initial_success" in ml5 else "—")
        lines.append(f"| {ALGO_LABEL[a]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _final_analysis(path: str) -> dict | None:
    its = S.list_analysis(Path(path))
    return S.load_analysis(Path(path), its[-1]) if its else None


def agreement_table(df: pd.DataFrame) -> tuple[str, pd.DataFrame]:
    """NMI / ARI of the inferred c against the true expert phases (final analysis, expert samples)."""
    rows = []
    for _, r in df[df.algo.isin(["digail", "seairl"])].iterrows():
        data = _final_analysis(r["path"])
        if data is None or "expert" not in data:
            continue
        e = data["expert"]
        rows.append({"algo": r["algo"], "suite": r["suite"], "seed": r["seed"],
                     **phase_agreement(e["c"], e["true_phase"], e["scenario"])})
    ag = pd.DataFrame(rows)
    lines = ["| algorithm | suite | NMI(c, phase) | ARI(c, phase) | NMI(c, scenario × phase) | NMI(c, scenario) |",
             "|---|---|---|---|---|---|"]
    extra = sorted(set(ag["suite"]) - set(SUITE_ORDER)) if len(ag) else []      # e.g. gym:<EnvId> sessions
    for a in ("digail", "seairl"):
        for s in list(SUITE_ORDER) + extra:
            sub = ag[(ag.algo == a) & (ag.suite == s)] if len(ag) else ag
            if not len(sub):
                continue
            known = sub[sub["has_ground_truth"]]
            if not len(known):        # demonstrations without phases (SB3 expert, another tool's dataset)
                lines.append(f"| {ALGO_LABEL[a]} | {s} | " + " | ".join([NO_GROUND_TRUTH] * 3)
                             + f" | {_cell(sub['nmi_scenario'], '.3f')} |")
                continue
            lines.append(f"| {ALGO_LABEL[a]} | {s} | " + " | ".join(
                _cell(known[k], ".3f") for k in ("nmi_phase", "ari_phase", "nmi_scenario_phase", "nmi_scenario")) + " |")
    return "\n".join(lines), ag


def posterior_floor_table(df: pd.DataFrame) -> str:
    """The posterior check (:mod:`seairl.analysis.posterior_check`) of every DIGAIL / SEAIRL session, read from its
    ``posterior_check/`` result or computed from its demonstrations (nothing is written into the session): c's NMI
    with the true phase beside the best k-means floor on the same rows, both within a scenario (— for checks written
    before it), and c's segments."""
    from ..data.demos import DatasetError
    from . import posterior_check as PC
    rows, missing = [], []
    for _, r in df[df.algo.isin(["digail", "seairl"])].iterrows():
        path = Path(r["path"])
        names = S.list_checks(path, "posterior_check")
        try:
            if names:
                chk = S.load_check(path, names[-1], "posterior_check")
            else:
                models, cfg, _ = S.load_models(path)
                d, c = PC.expert_latents(models, cfg)
                chk = PC.check(c, d.true_phase, d.scenario, d.episode, d.obs, d.action, models.latent_dim)
        except (DatasetError, S.SessionError, FileNotFoundError) as e:
            missing.append(f"{r['session']} ({type(e).__name__})")
            continue
        if chk["has_ground_truth"]:
            seg = chk["segments"]
            w = chk.get("within_scenario") or {}       # (checks written before it have none)
            rows.append({"algo": r["algo"], "suite": r["suite"], "nmi": chk["posterior"]["nmi"],
                         "floor": chk["best_floor_nmi"], "above": chk["nmi_above_best_floor"],
                         "within": w.get("nmi", np.nan), "within_floor": w.get("best_floor_nmi", np.nan),
                         "overseg": seg["over_segmentation"], "switches": seg["switches_per_100_steps"],
                         "dead": seg["dead_values"]})
    if not rows:
        return "No session with a posterior and demonstrations with true phases" + (
            f" (demonstrations not readable here: {', '.join(missing)})" if missing else "") + "."
    t = pd.DataFrame(rows)
    lines = ["| algorithm | suite | n | NMI(c, phase) | best k-means floor | c − floor | within a scenario: c | "
             "within: best floor | over-segmentation | switches / 100 steps | dead c values |",
             "|---|---|---:|---|---|---|---|---|---|---|---|"]
    for (a, s_), sub in t.groupby(["algo", "suite"], sort=False):
        lines.append(f"| {ALGO_LABEL[a]} | {s_} | {len(sub)} | " + " | ".join(
            _cell(sub[k], f) for k, f in (("nmi", ".3f"), ("floor", ".3f"), ("above", "+.3f"), ("within", ".3f"),
                                          ("within_floor", ".3f"), ("overseg", ".2f"), ("switches", ".1f"),
                                          ("dead", ".1f"))) + " |")
    if missing:
        lines += ["", f"Left out (demonstrations not readable here): {', '.join(missing)}."]
    return "\n".join(lines)


def reward_spread_table(df: pd.DataFrame) -> str:
    """Fig. 5 in numbers: spread (max − min) of the per-c mean reward on expert data, r vs f."""
    lines = ["| algorithm | suite | spread of per-c mean r | spread of per-c mean f | sessions |", "|---|---|---|---|---|"]
    for a in ("seairl", "digail"):
        for s in SUITE_ORDER:
            sr, sf = [], []
            for _, r in df[(df.algo == a) & (df.suite == s)].iterrows():
                data = _final_analysis(r["path"])
                if data is None:
                    continue
                e = data["expert"]
                ks = sorted(set(e["c"].tolist()))
                if len(ks) < 2:
                    continue
                mr = [e["r"][e["c"] == k].mean() for k in ks]
                mf = [e["f"][e["c"] == k].mean() for k in ks]
                sr.append(max(mr) - min(mr)); sf.append(max(mf) - min(mf))
            if sr:
                lines.append(f"| {ALGO_LABEL[a]} | {s} | {_cell(pd.Series(sr), '.3f')} | {_cell(pd.Series(sf), '.3f')} "
                             f"| {len(sr)} |")
    return "\n".join(lines)


def start_peak_end(df: pd.DataFrame) -> pd.DataFrame:
    """Per session, from its in-training evaluations (train scenarios, the same positions at every
    evaluation): start = iteration 0 (the pretrained policy), peak = the best later evaluation,
    end = the last one; the metric is return (locomotion) or success."""
    rows = []
    for _, r in df.iterrows():
        t = S.read_table(Path(r["path"]), "evals")
        if t is None or not len(t):
            continue
        key = "mean_return" if r["metric"] == "return" else "success_rate"
        g = t.groupby("iteration")[key].mean()
        later = g.drop(index=0) if len(g) > 1 else g
        rows.append({"session": r["session"], "algo": r["algo"], "suite": r["suite"], "seed": r["seed"],
                     "metric": r["metric"], "start": float(g.iloc[0]), "peak": float(later.max()),
                     "end": float(g.iloc[-1]), "moved": r.get("moved_from_start", np.nan)})
    return pd.DataFrame(rows)


def start_end_verdict(d) -> str:
    """end − start over seeds → "**below**" / "**above**" when its mean is beyond one std (ddof 0)
    of these paired differences, else "within" (one seed: beyond 0)."""
    d = np.asarray(d, dtype=float)
    sd = d.std() if len(d) > 1 else 0.0
    return "**below**" if d.mean() < -sd else ("**above**" if d.mean() > sd else "within")


def start_end_table(df: pd.DataFrame, algos, spe: pd.DataFrame | None = None) -> str:
    """Start / peak / end of the adversarial phase per (algorithm, suite), mean ± std over seeds, with
    BC's final score beside and the issue-12 checks: start ≥ 0.9 × BC, and whether the end is below
    / above the start by more than one seed std of the paired differences end − start. ``spe``: the
    :func:`start_peak_end` of ``df`` when the caller has it already."""
    spe = start_peak_end(df) if spe is None else spe
    if not len(spe):
        return "(no in-training evaluations)"
    lines = ["| algorithm | suite | start | peak | end | end − start | start / BC | end vs start (1 std) | moved |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in SUITE_ORDER:
        bc = spe[(spe.algo == "bc") & (spe.suite == s)]
        bc_final = bc["end"].mean() if len(bc) else np.nan
        for a in algos:
            g = spe[(spe.algo == a) & (spe.suite == s)]
            if not len(g) or a == "bc":
                continue
            fmt = ".0f" if g["metric"].iloc[0] == "return" else ".2f"
            d = g["end"] - g["start"]
            verdict = start_end_verdict(d)
            ratio = f"{g['start'].mean() / bc_final:.2f}" if bc_final and np.isfinite(bc_final) else "—"
            mv = f"{g['moved'].mean():.3f}" if g["moved"].notna().any() else "—"
            lines.append(f"| {ALGO_LABEL[a]} | {s} | {_cell(g['start'], fmt)} | {_cell(g['peak'], fmt)} | "
                         f"{_cell(g['end'], fmt)} | {_cell(d, fmt)} | {ratio} | {verdict} | {mv} |")
    return "\n".join(lines)


def paired_start_end_table(df: pd.DataFrame, algos) -> str | None:
    """Start and end of the adversarial phase on the final evaluation's protocol (``reproduce.json``'s
    ``start_score`` / ``end_score``: the first and the last checkpoint on the same positions, ``final_episodes`` per
    scenario, so end − start is paired per episode), mean ± std over seeds, each seed's paired difference ± its
    standard error, BC's final score beside, and the issue-12 verdict on these differences. None when no session
    has them (grids from before 2026-12-21)."""
    if "start_score" not in df.columns or df["start_score"].isna().all():
        return None
    lines = ["| algorithm | suite | episodes per seed | start | end | end − start | per seed: end − start ± se "
             "| seeds above / below by > 2 se | start / BC | end / BC | end vs start (1 std) |",
             "|---|---|---:|---|---|---|---|---|---:|---:|---|"]
    for s in SUITE_ORDER:
        bc = df[(df.algo == "bc") & (df.suite == s)]
        bc_final = float(bc["mean_return" if s in ("hopper", "walker") else "success_rate"].mean()) if len(bc) else np.nan
        for a in algos:
            g = df[(df.algo == a) & (df.suite == s)].dropna(subset=["start_score"]).sort_values("seed")
            if a == "bc" or not len(g):
                continue
            fmt = ".0f" if g["metric"].iloc[0] == "return" else ".3f"
            d = g["end_minus_start"]
            per = ", ".join(f"s{int(r.seed)}: {r.end_minus_start:+{fmt}} ± {r.end_minus_start_se:{fmt}}"
                            for r in g.itertuples())
            over_bc = lambda col: f"{g[col].mean() / bc_final:.2f}" if bc_final and np.isfinite(bc_final) else "—"
            eps = "/".join(sorted({str(int(x)) for x in g["paired_episodes"]}))
            up = int((g["end_minus_start"] > 2 * g["end_minus_start_se"]).sum())
            down = int((g["end_minus_start"] < -2 * g["end_minus_start_se"]).sum())
            lines.append(f"| {ALGO_LABEL[a]} | {s} | {eps} | {_cell(g['start_score'], fmt)} | "
                         f"{_cell(g['end_score'], fmt)} | {_cell(d, fmt)} | {per} | {up} / {down} of {len(g)} | "
                         f"{over_bc('start_score')} | {over_bc('end_score')} | {start_end_verdict(d)} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- figures
def _curves(df: pd.DataFrame, suite: str, algo: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Mean and std over seeds of the evaluation metric against env steps (ML5: the transfer run)."""
    series = []
    for _, r in df[(df.algo == algo) & (df.suite == suite)].iterrows():
        if suite == "ml5":
            t = S.transfer_results(Path(r["path"])).get("phase1")
        else:
            t = S.read_table(Path(r["path"]), "evals")
        if t is None or not len(t):
            continue
        key = "mean_return" if suite in ("hopper", "walker") else "success_rate"
        g = t.groupby("env_step")[key].mean()
        series.append(g)
    if not series:
        return None
    steps = np.array(sorted(set().union(*[set(s.index) for s in series])))
    ys = np.stack([np.interp(steps, s.index.values, s.values) for s in series])
    return steps, ys.mean(0), ys.std(0)


def fig3_learning_curves(df: pd.DataFrame, algos) -> go.Figure:
    suites = [s for s in SUITE_ORDER if s in set(df.suite)]
    titles = [f"{s}: {'return' if s in ('hopper', 'walker') else 'transfer success' if s == 'ml5' else 'success'}"
              for s in suites]
    fig = make_subplots(rows=1, cols=len(suites), subplot_titles=titles)
    for j, s in enumerate(suites, start=1):
        for a in algos:
            if a == "bc":
                sub = df[(df.algo == "bc") & (df.suite == s)]
                if len(sub):
                    fig.add_hline(y=float(_value(sub, s).mean()), line_dash="dash", line_color=ALGO_COLOR["bc"],
                                  row=1, col=j)
                continue
            c = _curves(df, s, a)
            if c is None:
                continue
            x, m, sd = c
            for t in algo_curve(a, x, m, sd, showlegend=(j == 1)):
                fig.add_trace(t, row=1, col=j)
        fig.update_xaxes(title_text="env steps" + (" (transfer)" if s == "ml5" else ""), row=1, col=j)
        if s not in ("hopper", "walker"):
            fig.update_yaxes(range=[-0.02, 1.02], row=1, col=j)
    fig.add_trace(go.Scatter(x=[None], y=[None], mode="lines", line=dict(color=ALGO_COLOR["bc"], dash="dash"),
                             name="BC (final)"))
    fig.update_layout(title="Fig. 3 — learning curves (mean ± std over seeds; deterministic evaluation)",
                      height=380, width=380 * len(suites), template="plotly_white")
    return fig


def fig4_success_per_scenario(df: pd.DataFrame, algos) -> go.Figure | None:
    parts = [(s, "per_scenario" if s != "ml5" else "transfer_per_scenario") for s in ("mt10", "ml5")
             if s in set(df.suite)]
    if not parts:
        return None
    fig = make_subplots(rows=len(parts), cols=1, subplot_titles=[
        "MT10 (train scenarios)" if s == "mt10" else "ML5 (transfer scenarios, after PPO on the learned reward)"
        for s, _ in parts], vertical_spacing=0.25)
    for i, (s, key) in enumerate(parts, start=1):
        for a in algos:
            sub = df[(df.algo == a) & (df.suite == s)]
            if not len(sub) or key not in sub:
                continue
            per = pd.DataFrame(list(sub[key].dropna()))
            if not len(per):
                continue
            fig.add_trace(algo_bars(a, [c.replace("-v3", "") for c in per.columns], per.mean().values,
                                    per.std(ddof=0).values, showlegend=(i == 1)), row=i, col=1)
        fig.update_yaxes(title_text="success rate", range=[0, 1.05], row=i, col=1)
    fig.update_layout(barmode="group", title="Fig. 4 — success per scenario (mean over seeds)",
                      height=420 * len(parts), width=1200, template="plotly_white")
    return fig


def _pick(df: pd.DataFrame, algo: str, suite: str) -> pd.Series | None:
    sub = df[(df.algo == algo) & (df.suite == suite)].sort_values("seed")
    return sub.iloc[0] if len(sub) else None


def export(figs: list[tuple[go.Figure, Path, int, int]]) -> None:
    """Write PNGs with kaleido (one Chromium for all of them)."""
    import kaleido

    if "BROWSER_PATH" not in os.environ:
        for p in ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"):
            if Path(p).exists():
                os.environ["BROWSER_PATH"] = p
                break
    specs = [{"fig": f, "path": str(p), "opts": {"width": w, "height": h, "scale": 1, "format": "png"}}
             for f, p, w, h in figs]
    try:
        kaleido.write_fig_from_object_sync(specs, cancel_on_error=True)
    except Exception as e:  # noqa: BLE001 — the message must say what to install
        raise ReportError(f"figure export with kaleido failed ({type(e).__name__}: {e}); kaleido needs a "
                          f"Chromium: `apt-get install chromium` or set BROWSER_PATH") from e
    missing = [str(p) for _, p, _, _ in figs if not Path(p).exists()]
    if missing:
        raise ReportError(f"kaleido wrote no file for {missing}")


# ---------------------------------------------------------------------------- results files
_RESULT_FILES = ("reproduce.json", "config.json", "status.json", "metrics.parquet", "evals.parquet",
                 "subtask_stats.parquet", "resumes.json")


def export_results(grid_dir: Path, data_dir: Path) -> Path:
    """Copy the grid's results files (not checkpoints, recordings or rollouts) into ``data_dir``,
    in the grid's own layout, so ``seairl report data_dir`` regenerates the report on a new machine.

    Of the analysis files only the last of each session is kept, with the expert samples' c, true
    phase, scenario, r and f (the Fig. 5 numbers and NMI / ARI); the state-action features that the
    t-SNE needs are kept for the sessions the report draws (seed 0 of SEAIRL / DIGAIL).

    The copy is made in a fresh folder beside ``data_dir`` and then put in its place, so the folder
    holds exactly this grid's files (never sessions or analysis files left from an earlier export, which
    a report rebuilt from it would mix in); an earlier ``data_dir`` is moved to ``.trash/`` beside it,
    never deleted."""
    import shutil

    grid_dir, final_dir = Path(grid_dir).resolve(), Path(data_dir).resolve()
    if grid_dir == final_dir:
        return final_dir
    data_dir = final_dir.with_name(f".{final_dir.name}.export-{os.getpid()}")
    if data_dir.exists():
        shutil.rmtree(data_dir)                 # our own leftover of a crashed export (its name holds our pid)
    data_dir.mkdir(parents=True)
    try:
        _copy_results(grid_dir, data_dir)
    except BaseException:
        shutil.rmtree(data_dir, ignore_errors=True)
        raise
    if final_dir.exists():
        S.move_to_trash(final_dir, final_dir.parent / ".trash")
    os.rename(data_dir, final_dir)
    return final_dir


def _copy_results(grid_dir: Path, data_dir: Path) -> None:
    """The copy :func:`export_results` makes, into the empty folder ``data_dir``."""
    import shutil

    shutil.copy2(grid_dir / "grid.json", data_dir / "grid.json")
    for src in sorted(p.parent for p in grid_dir.glob("*/reproduce.json")):
        dst = data_dir / src.name
        dst.mkdir(exist_ok=True)
        for f in _RESULT_FILES:
            if (src / f).exists():
                shutil.copy2(src / f, dst / f)
        for f in (list((src / "eval").glob("*.json")) + list((src / "transfer").glob("*/*.parquet"))
                  + list((src / "transfer").glob("*/run.json")) + list((src / "transfer").glob("*.json"))):
            (dst / f.relative_to(src)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dst / f.relative_to(src))
        its = S.list_analysis(src)
        cfg = json.loads((src / "config.json").read_text())
        if its and cfg.get("latent_dim", 0) > 0:
            data = S.load_analysis(src, its[-1])
            keep_features = cfg.get("seed") == 0
            arrays = {f"expert/{k}": v for k, v in data["expert"].items()
                      if k != "features" or keep_features}
            S.SessionWriter(dst).write_npz(f"analysis/it{its[-1]:06d}.npz", arrays)


# ---------------------------------------------------------------------------- the report
def write_report(grid_dir: Path, out: Path | None = None, data_dir: Path | None = None,
                 tsne_points: int = 1500, adaptation: Path | None = None, reopt=()) -> Path:
    """Write the Markdown report (+ figures/) and export the results files to ``data_dir``
    (default: docs/results/data/<budget>/); ``adaptation``: a folder of adaptation sessions
    (:mod:`seairl.analysis.adaptation`) whose table and curves become a section; ``reopt``: folders of sessions
    with re-optimisation runs (:mod:`seairl.analysis.reoptimisation`; the grid's own sessions are always read):
    their table becomes a section where there are any."""
    if adaptation is not None and not Path(adaptation).is_dir():
        raise ReportError(f"adaptation folder {adaptation}: no such folder")
    for f in reopt:
        if not Path(f).is_dir():
            raise ReportError(f"re-optimisation folder {f}: no such folder")
    grid, df = read_grid(Path(grid_dir))
    budget = grid.get("budget", "unknown")
    learner = grid.get("learner", "ppo")
    tag = budget + learner_suffix(learner)
    out = Path(out) if out else Path("docs/results") / tag / "report.md"
    data_dir = Path(data_dir) if data_dir else Path("docs/results/data") / tag
    fig_dir = out.parent / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    algos = [a for a in ALL_ALGOS if a in set(df.algo)]
    figs: list[tuple[go.Figure, Path, int, int]] = []
    md: list[str] = []

    def add_fig(fig, name, w, h, caption):
        p = fig_dir / f"{name}.png"
        figs.append((fig, p, w, h))
        md.append(f"![{caption}](figures/{p.name})\n")

    b = grid.get("budget_table", {})
    m = grid.get("machine", {})
    commits = list(dict.fromkeys(r["code_commit"] for r in grid.get("runs", []) if r.get("code_commit") and r.get("ran", 1)))
    commit_txt = (f"Code commit `{commits[0] if commits else m.get('code_commit', 'unknown')}`" if len(commits) <= 1 else
                  "Code commits (the invocations that trained sessions, in order): " + ", ".join(f"`{c}`" for c in commits))
    seeds = df.groupby(["algo", "suite"]).size()
    wall = grid.get("wall_s_total", 0.0)
    learner_txt = learner_class(learner).title
    md += [f"# Reproduction report — budget `{budget}`, learner {learner.upper()}", "",
           f"Generated {time.strftime('%Y-%m-%d %H:%M')} by `seairl report {grid_dir}` from the grid folder "
           f"written by `seairl reproduce --budget {budget}"
           f"{learner_suffix(learner).replace('-', ' --learner ')}`. {commit_txt}.", "",
           f"- **Learner of the adversarial methods**: {learner_txt}.",
           f"- **Machine**: {m.get('cpu', '?')}, {m.get('cores', '?')} cores, {m.get('platform', '?')}, "
           f"torch {m.get('torch', '?')}; {grid.get('workers', '?')} Ray workers "
           f"({grid.get('ray_address', 'local')}).",
           f"- **Wall time of the grid**: {wall / 60:.1f} min over {len(grid.get('runs', []))} invocation(s) "
           f"(sessions: {len(df)} finished; median {df['wall_s'].median():.0f} s, "
           f"sum {df['wall_s'].sum() / 60:.1f} CPU-min).",
           f"- **Seeds**: {int(seeds.min())}–{int(seeds.max())} per (algorithm, suite)"
           + ("" if seeds.min() == seeds.max() else " (see the n in each cell)") + ".",
           "- **Budget** (env steps of the adversarial phase): "
           + ", ".join(f"{s} {v:,}" for s, v in b.get("steps", {}).items())
           + f"; ML5 transfer {b.get('transfer_steps', 0):,} PPO steps; {b.get('demo_episodes', '?')} "
           f"demonstrations per scenario; final evaluation {b.get('final_episodes', '?')} episodes per scenario"
           + (f", at least {b['min_final_episodes']} per suite (one-scenario suites: {b['min_final_episodes']})"
              if b.get("min_final_episodes") else "")
           + " (the paper: 100); BC has no adversarial phase.", ""]
    fails = grid.get("failures", [])
    if fails:
        md += ["**Failed sessions** (after one retry): " + "; ".join(f"`{f['session']}`: {f['error']}"
                                                                    for f in fails), ""]
    md += ["Numbers are mean ± std over seeds of each session's final deterministic evaluation "
           "(c from the posterior's argmax). The paper's numbers are from its Tables I–II "
           "(5 seeds, 100 episodes, budgets not stated). ML5 is our reading of the paper's "
           "Fig. 7b (README): the table's ML5 number is the success on the 5 *transfer* scenarios after PPO on "
           "the frozen learned reward (BC: its cloned policy run zero-shot — BC learns no reward).", "",
           "## Table I — average return", "", table_i(df, algos), "",
           "## Table II — average success rate", "", table_ii(df, algos), ""]
    # a plain-language comparison, computed
    md += ["## SEAIRL against the best baseline", ""]
    for s in SUITE_ORDER:
        if s not in set(df.suite):
            continue
        means = {a: float(_value(df[(df.algo == a) & (df.suite == s)], s).mean()) for a in algos
                 if len(df[(df.algo == a) & (df.suite == s)])}
        if "seairl" not in means or len(means) < 2:
            continue
        best_other = max((a for a in means if a != "seairl"), key=lambda a: means[a])
        verdict = ("beats" if means["seairl"] > means[best_other] else
                   "ties with" if means["seairl"] == means[best_other] else "does not beat")
        paper_best = None
        tab = TABLE_I if s in ("hopper", "walker") else TABLE_II
        pv = {a: (v[s][0] if isinstance(v.get(s), tuple) else v.get(s)) for a, v in tab.items() if s in v}
        if pv:
            paper_best = max(pv, key=lambda a: pv[a])
        md.append(f"- **{s}**: SEAIRL {means['seairl']:.2f} {verdict} the best other row, "
                  f"{ALGO_LABEL[best_other]} {means[best_other]:.2f}"
                  + (f" (paper: best is {ALGO_LABEL[paper_best]})" if paper_best else "") + ".")
    md.append("")

    from .transfer_study import studies_in, study_info, study_markdown, summarise_study
    for name, st in studies_in(Path(grid_dir)).items():
        runs = sorted(Path(grid_dir).glob(f"*-ml5-s*/transfer/{name}/run.json"))
        info = study_info(runs[0]) if runs else {}
        res = summarise_study(Path(grid_dir), name, st["algos"], st["seeds"], st["oracle_from"], **info,
                              machine=f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores")
        md += study_markdown(res, level=2) + [""]

    if adaptation is not None:
        from .adaptation import adaptation_figure, adaptation_markdown, adaptation_runs
        runs = adaptation_runs(Path(adaptation))
        md += adaptation_markdown(runs) + [""]
        if len(runs):
            md.append(f"From `{adaptation}`.\n")
            fig = adaptation_figure(runs)
            if fig is not None:
                add_fig(fig, "adaptation_curves", 1400, 420, "Adaptation curves")
        else:
            md += [f"*(no adaptation sessions in `{adaptation}`)*", ""]

    from .reoptimisation import reopt_markdown, reopt_runs
    re_runs = [r for r in (reopt_runs(Path(f)) for f in (Path(grid_dir), *map(Path, reopt))) if len(r)]
    if re_runs:
        re_runs = pd.concat(re_runs, ignore_index=True)
        md += reopt_markdown(re_runs) + [""]
        if reopt:
            md.append("From " + ", ".join(f"`{f}`" for f in reopt) + ".\n")

    md += ["## Start, peak and end of the adversarial phase", "",
           "From each session's in-training evaluations on its train scenarios (same positions every "
           "time; ML5: the train scenarios, before transfer). start = iteration 0, the pretrained policy; "
           "peak = the best later evaluation (shown, never used to pick a checkpoint); end = the last. "
           "start / BC = the start over BC's final score on the same suite. moved = mean ‖μ_end − μ_start‖ "
           "of the deterministic action on the demonstrations' states (how far fine-tuning moved the "
           "policy; — for sessions that predate it). end vs start: **below** / **above** when the mean of "
           "end − start is beyond one seed std of those paired differences, else within.", "", start_end_table(df, algos), ""]
    paired = paired_start_end_table(df, algos)
    if paired is not None:
        md += ["## Start and end on the final evaluation's protocol (paired)", "",
               "The first checkpoint (iteration 0, the pretrained policy) and the last, each evaluated on the final "
               "evaluation's positions and episodes (`eval/start.json`, `eval/final.json` of each session: the "
               "same seeds, so end − start is a per-episode paired difference; se = its standard error within "
               "one seed, evaluation noise only); seeds above / below by > 2 se = seeds whose own change is beyond "
               "twice its evaluation noise. start / BC, end / BC = the start's and the end's mean over BC's final "
               "evaluation on the same suite and positions (start / BC: the issue-12 check \"every start ≥ 0.9 × BC\" "
               "on these episodes). "
               "end vs start: **below** / **above** when the mean over seeds of end − start is beyond one seed "
               "std of it, else within — the check of issue 12, on more episodes than the in-training "
               "evaluations above.", "", paired, ""]
    md += ["## Fig. 3 — learning curves", ""]
    add_fig(fig3_learning_curves(df, algos), "fig3_learning_curves", 1900, 380, "Fig. 3")
    f4 = fig4_success_per_scenario(df, algos)
    if f4 is not None:
        md += ["## Fig. 4 — success per scenario", ""]
        add_fig(f4, "fig4_success_per_scenario", 1200, 840, "Fig. 4")

    md += ["## Fig. 5 — reward per sub-task: unshaped r vs shaped f (expert data)", "",
           "The paper's claim: the shaped f = r + γΦ'(s',c') − Φ(s,c) puts the sub-tasks' rewards on a "
           "common scale. Spread of the per-c mean reward on expert transitions, final checkpoint "
           "(smaller = more normalised; DIGAIL has no shaping, f = r):", "",
           reward_spread_table(df), ""]
    for suite in ("mt10", "ml5", "fetch"):
        r = _pick(df, "seairl", suite)
        data = _final_analysis(r["path"]) if r is not None else None
        if data is None:
            continue
        exp = {"expert": data["expert"]}
        add_fig(reward_figure(exp, "r", f"SEAIRL {suite} seed {r['seed']}: unshaped r(s,a,c) per c"),
                f"fig5_{suite}_r", 700, 420, f"Fig. 5 {suite} r")
        add_fig(reward_figure(exp, "f", f"SEAIRL {suite} seed {r['seed']}: shaped f per c"),
                f"fig5_{suite}_f", 700, 420, f"Fig. 5 {suite} f")
        break

    md += ["## Fig. 6 — sub-task clusters (t-SNE of expert state-action samples)", ""]
    for algo, suite in (("seairl", "mt10"), ("seairl", "ml5"), ("digail", "mt10")):
        r = _pick(df, algo, suite)
        data = _final_analysis(r["path"]) if r is not None else None
        if data is None:
            continue
        Y, meta = tsne_embedding(data, tsne_points)
        names = S.scenario_names(Path(r["path"]))
        md.append(f"{ALGO_LABEL[algo]}, {suite}, seed {r['seed']}: coloured by scenario, by inferred c, by the "
                  f"expert's true phase.\n")
        for fig, tag in zip(cluster_figures(Y, meta, names), ("scenario", "c", "phase")):
            fig.update_layout(title=f"{ALGO_LABEL[algo]} {suite}: {fig.layout.title.text}")
            add_fig(fig, f"fig6_{algo}_{suite}_{tag}", 560, 420, f"Fig. 6 {algo} {suite} {tag}")

    ag_md, _ = agreement_table(df)
    md += ["## Posterior vs the experts' true phases (NMI / ARI)", "",
           "On expert samples of the final analysis file; phase = index of the scripted expert's branch "
           "(Meta-World, Fetch) or foot contact (Hopper, Walker). 1 = perfect agreement, 0 = chance.", "",
           ag_md, ""]
    md += ["## The posterior against plain clusterings, and its segments", "",
           "`seairl posterior-check` on each session's own demonstrations: NMI(c, phase) of the frozen posterior "
           "beside the best k-means floor (on the actions or on standardised (s, a), K = latent_dim or the number of "
           "phases) on the same rows, and both on each scenario's rows alone, averaged (within a scenario: "
           "blind to how each scenario names its phases); over-segmentation = c's runs per episode over the true "
           "phases'; dead = c values under 2 % of the steps.", "", posterior_floor_table(df), ""]
    md += ["## Per session", "", "start / peak / end: in-training evaluations (see above); final: the "
           "final evaluation of the tables.", "",
           "| session | metric | start | peak | end | final | transfer | moved | wall s | attempts |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    spe = start_peak_end(df).set_index("session") if len(df) else pd.DataFrame()
    for _, r in df.sort_values(["suite", "algo", "seed"]).iterrows():  # noqa: B007
        fmt = ".1f" if r["metric"] == "return" else ".2f"
        final = f"{r['mean_return']:{fmt}}" if r["metric"] == "return" else f"{r['success_rate']:{fmt}}"
        tr = f"{r['transfer_success']:.2f}" if "transfer_success" in r and pd.notna(r.get("transfer_success")) else ""
        sp = spe.loc[r["session"]] if r["session"] in spe.index else None
        spe_cells = " | ".join(f"{sp[k]:{fmt}}" if sp is not None else "—" for k in ("start", "peak", "end"))
        mv = r.get("moved_from_start", np.nan)
        mv = f"{mv:.3f}" if pd.notna(mv) else ""
        md.append(f"| {r['session']} | {r['metric']} | {spe_cells} | {final} | {tr} | {mv} | {r['wall_s']:.0f} "
                  f"| {int(r['attempts'])} |")
    md += ["", f"Results files (metrics, evaluations, final analysis; no checkpoints): "
           f"`{data_dir}` — `seairl report {data_dir}` rebuilds this report from them."]
    export(figs)
    export_results(Path(grid_dir), data_dir)
    df.drop(columns=["path"]).to_csv(data_dir / "sessions.csv", index=False)
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text("\n".join(md) + "\n")
    tmp.replace(out)
    return out
