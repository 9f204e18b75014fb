"""Plotly figures as pure functions of session data: shared by the workbench pages and
``seairl report`` (which exports them to PNG with kaleido)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ..palette import ALGO_COLOR, ALGO_LABEL, latent_hex, latent_label



def algo_curve(algo: str, x: np.ndarray, mean: np.ndarray, std: np.ndarray | None = None, name: str | None = None,
               showlegend: bool = True) -> list[go.Scatter]:
    """One algorithm's learning curve in its colour: the mean over seeds (lines + markers) and, when
    ``std`` is given, a ± std band behind it. The report's Fig. 3 and the workbench's Sessions page."""
    col = ALGO_COLOR.get(algo, "#333")
    name = name or ALGO_LABEL.get(algo, algo)
    out = []
    if std is not None:
        out.append(go.Scatter(x=np.r_[x, x[::-1]], y=np.r_[mean + std, (mean - std)[::-1]], fill="toself",
                              fillcolor=col, opacity=0.15, line=dict(width=0), name=f"{name} ± std",
                              showlegend=False, hoverinfo="skip"))
    out.append(go.Scatter(x=x, y=mean, mode="lines+markers", line=dict(color=col), name=name, legendgroup=algo,
                          showlegend=showlegend))
    return out


def algo_bars(algo: str, scenarios, mean, std, name: str | None = None, showlegend: bool = True) -> go.Bar:
    """One algorithm's bars per scenario in its colour, mean over seeds ± std. The report's Fig. 4
    and the workbench's Success page."""
    return go.Bar(x=list(scenarios), y=mean, error_y=dict(type="data", array=std), name=name or ALGO_LABEL.get(algo, algo),
                  marker_color=ALGO_COLOR.get(algo), legendgroup=algo, showlegend=showlegend)


REFERENCE_STYLE = {"bc": dict(color=ALGO_COLOR.get("bc", "#888"), dash="dash"),
                   "expert": dict(color="#222222", dash="dot")}


def reference_line(fig: go.Figure, kind: str, y: float | None, label: str) -> go.Figure:
    """A horizontal reference line (BC's result, the expert's level) across ``fig``, labelled at
    its right end; nothing where ``y`` is None or not finite. The workbench's curves and bars."""
    if y is None or not np.isfinite(y):
        return fig
    st = REFERENCE_STYLE[kind]
    fig.add_hline(y=float(y), line=dict(color=st["color"], dash=st["dash"], width=1.5),
                  annotation_text=label, annotation_position="top right", annotation_font_color=st["color"])
    return fig


def reward_figure(data: dict, key: str, title: str) -> go.Figure:
    fig = go.Figure()
    for src in ("expert", "policy"):
        if src not in data:
            continue
        d = data[src]
        for k in sorted(set(d["c"].tolist())):
            sel = d["c"] == k
            fig.add_trace(go.Violin(y=d[key][sel], name=f"{src} {latent_label(k)}", line_color=latent_hex(k),
                                    box_visible=True, meanline_visible=True, opacity=0.9 if src == "expert" else 0.5,
                                    legendgroup=src))
    fig.update_layout(title=title, height=420, showlegend=True, violingap=0.2)
    return fig


def stats_table(data: dict) -> pd.DataFrame:
    out = []
    for src, d in data.items():
        for k in sorted(set(d["c"].tolist())):
            sel = d["c"] == k
            out.append({"source": src, "c": int(k), "n": int(sel.sum()),
                        "r mean": float(d["r"][sel].mean()), "r std": float(d["r"][sel].std()),
                        "f mean": float(d["f"][sel].mean()), "f std": float(d["f"][sel].std())})
    return pd.DataFrame(out)


def timeline_figure(roll: dict, title: str) -> go.Figure:
    c = roll["c"].astype(int)
    t = np.arange(len(c))
    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.04,
                        subplot_titles=("sub-task c", "log Q(c_t | s_t, a_{t-1}, c_{t-1})", "r (unshaped)", "f (shaped)"))
    for k in sorted(set(c.tolist())):
        sel = c == k
        fig.add_trace(go.Scatter(x=t[sel], y=c[sel], mode="markers", marker=dict(color=latent_hex(k), size=6,
                                 symbol="square"), name=latent_label(k)), row=1, col=1)
    colours = [latent_hex(k) for k in c]             # each step's marker in its c's colour: one trace per panel
    for i, key in enumerate(("log_q", "r", "f"), start=2):
        fig.add_trace(go.Scatter(x=t, y=roll[key], mode="lines+markers", line=dict(color="#444"),
                                 marker=dict(color=colours, size=3), name=key, showlegend=False), row=i, col=1)
    succ = np.flatnonzero(roll["success"] > 0)
    if len(succ):
        fig.add_vline(x=int(succ[0]), line_dash="dash", line_color="green")
    fig.update_layout(height=650, title=title, xaxis4_title="frame")
    return fig




SCENARIO_PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                    "#bcbd22", "#17becf"]


def tsne_embedding(data: dict, n_points: int = 2000, with_policy: bool = False, seed: int = 0):
    """2-D t-SNE of state-action features from an analysis file (Fig. 6).

    Returns ``(Y, meta)`` with ``meta`` holding source / c / scenario / true_phase per point
    (true_phase is -1 on policy samples, which have no label)."""
    from sklearn.manifold import TSNE

    parts = [("expert", data["expert"])] + ([("policy", data["policy"])] if with_policy and "policy" in data else [])
    feats, meta = [], []
    per = n_points // len(parts)
    rng = np.random.default_rng(seed)
    for src, d in parts:
        idx = rng.permutation(len(d["c"]))[:per]
        feats.append(d["features"][idx])
        meta.append({"source": np.array([src] * len(idx)), "c": d["c"][idx], "scenario": d["scenario"][idx],
                     "true_phase": d["true_phase"][idx]})
    X = np.concatenate(feats)
    X = (X - X.mean(0)) / (X.std(0) + 1e-6)
    perplexity = float(min(30, max(2, (len(X) - 1) // 3)))
    Y = TSNE(n_components=2, init="pca", random_state=seed, max_iter=500, perplexity=perplexity).fit_transform(X)
    return Y, {k: np.concatenate([d[k] for d in meta]) for k in meta[0]}


TSNE_CACHE_VERSION = 1


def _digest(path) -> list[int]:
    """[size, SHA-1 as four int32 words] of a file (a content key that survives copies and clones)."""
    import hashlib
    h = hashlib.sha1()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return [path.stat().st_size, *np.frombuffer(h.digest()[:16], dtype=np.int32).tolist()]


def session_tsne(session, iteration: int, n_points: int = 2000, with_policy: bool = False, seed: int = 0):
    """:func:`tsne_embedding` of a session's analysis file, computed once and cached beside it.

    The cache is ``<session>/cache/tsne-it<iteration>-n<n>-<expert|expert+policy>-s<seed>.npz``
    (written atomically; nothing else of the session is touched), valid while the analysis file
    has the content it had (size and SHA-1, so a copied or cloned session keeps its cache); a
    folder that cannot be written is read as usual and the embedding simply recomputed. Returns ``(Y, meta)`` as :func:`tsne_embedding`."""
    from pathlib import Path

    from ..io.sessions import atomic_path, load_analysis

    session = Path(session)
    src = session / "analysis" / f"it{int(iteration):06d}.npz"
    key = f"tsne-it{int(iteration):06d}-n{int(n_points)}-{'expert+policy' if with_policy else 'expert'}-s{seed}.npz"
    cache = session / "cache" / key
    stamp = np.array([TSNE_CACHE_VERSION, *_digest(src)] if src.exists() else [], dtype=np.int64)
    if src.exists() and cache.exists():
        try:
            with np.load(cache, allow_pickle=False) as z:
                if np.array_equal(z["stamp"], stamp):
                    return z["Y"], {k[5:]: z[k] for k in z.files if k.startswith("meta_")}
        except (OSError, ValueError, KeyError):
            pass                                          # a damaged cache file: recomputed and replaced
    Y, meta = tsne_embedding(load_analysis(session, iteration), n_points, with_policy, seed)
    try:
        with atomic_path(cache) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, Y=Y, stamp=stamp, **{f"meta_{k}": np.asarray(v) for k, v in meta.items()})
    except OSError:
        pass                                              # read-only folder: not cached
    return Y, meta


def cluster_scatter(Y: np.ndarray, labels: np.ndarray, title: str, color_of, name_of, height: int = 420) -> go.Figure:
    fig = go.Figure()
    for lab in sorted(set(labels.tolist()), key=str):
        sel = labels == lab
        fig.add_trace(go.Scattergl(x=Y[sel, 0], y=Y[sel, 1], mode="markers",
                                   marker=dict(size=4, color=color_of(lab)), name=name_of(lab)))
    fig.update_layout(title=title, height=height, xaxis=dict(showticklabels=False), yaxis=dict(showticklabels=False))
    return fig


def cluster_figures(Y: np.ndarray, meta: dict, scenario_names) -> list[go.Figure]:
    """The three panels of Fig. 6: coloured by scenario, by inferred c, by the expert's true phase
    (a dataset without phases: the third panel says so, its points grey)."""
    from ..data.demos import NO_GROUND_TRUTH
    phase = np.where(meta["source"] == "expert", meta["true_phase"], -1)
    known = bool(np.any(phase >= 0))
    return [
        cluster_scatter(Y, meta["scenario"], "coloured by scenario",
                        lambda s: SCENARIO_PALETTE[int(s) % 10], lambda s: scenario_names[int(s)]),
        cluster_scatter(Y, meta["c"], "coloured by inferred c", latent_hex, latent_label),
        cluster_scatter(Y, phase, "coloured by true expert phase" if known else f"true expert phase: {NO_GROUND_TRUTH}",
                        lambda p: "#cccccc" if p < 0 else SCENARIO_PALETTE[(int(p) + 3) % 10],
                        lambda p: ("policy (no label)" if known else NO_GROUND_TRUTH) if p < 0 else f"phase {int(p)}"),
    ]


def phase_agreement(c: np.ndarray, phase: np.ndarray, scenario: np.ndarray) -> dict[str, float]:
    """Agreement of the inferred c with the expert's true phases on expert samples (1 = perfect, 0 = chance).

    Scored on the samples whose phase is known (``phase >= 0``); ``has_ground_truth`` is False (and
    the phase scores NaN) when there is none — a dataset without phases (SB3 experts, Minari datasets
    of other tools), which callers show as :data:`seairl.data.demos.NO_GROUND_TRUTH`, not a number."""
    from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score

    c, phase, scenario = np.asarray(c), np.asarray(phase), np.asarray(scenario)
    nmi_scenario = float(normalized_mutual_info_score(scenario, c)) if len(c) else float("nan")
    known = phase >= 0
    if not known.any():
        nan = float("nan")
        return {"has_ground_truth": False, "nmi_phase": nan, "ari_phase": nan, "nmi_scenario_phase": nan,
                "nmi_scenario": nmi_scenario}
    c, phase, scenario = c[known], phase[known], scenario[known]
    joint = scenario.astype(np.int64) * 100 + phase
    return {"has_ground_truth": True,
            "nmi_phase": float(normalized_mutual_info_score(phase, c)),
            "ari_phase": float(adjusted_rand_score(phase, c)),
            "nmi_scenario_phase": float(normalized_mutual_info_score(joint, c)),
            "nmi_scenario": nmi_scenario}


LADDER_STYLE = {"env": dict(color="#222222", dash="solid", width=3), "r": dict(color="#1f77b4", dash="dot", width=2),
                "f": dict(color="#2ca02c", dash="dash", width=2), "r_hat": dict(color="#d62728", dash="dashdot", width=2),
                "learner": dict(color="#9467bd", dash="solid", width=2)}
LADDER_LABEL = {"env": "environment's return (truth)", "r": "Σ r (unshaped)", "f": "Σ f (shaped)",
                "r_hat": "Σ r̂ (Eq. 13)", "learner": "Σ what the learner sees"}


def ladder_figure(check: dict) -> go.Figure:
    """The reward check's ladder (:mod:`seairl.analysis.reward_check`): per rung (worst behaviour first),
    the mean over scenarios of each reward's Σ per episode, standardised per scenario (z-score over that
    scenario's ladder episodes) so rewards of different scales share one axis; the environment's
    return is the line every learned reward should follow. Hover: the mean raw Σ."""
    df = pd.DataFrame(check["episodes"])
    names = [k[4:] for k in df.columns if k.startswith("sum_")]
    fig = go.Figure()
    for name in names:
        col = "env_return" if name == "env" else f"sum_{name}"
        z = df.groupby("scenario")[col].transform(lambda x: (x - x.mean()) / x.std(ddof=0) if x.std(ddof=0) > 0 else 0 * x)
        per = df.assign(z=z).groupby("rung", sort=False).agg(z=("z", "mean"), raw=(col, "mean")).reindex(check["rungs"])
        rho = check["summary"].get(name, {}).get("spearman_return")
        label = LADDER_LABEL.get(name, name) + ("" if name == "env" or rho is None else f"  (ρ = {rho:+.2f})")
        fig.add_trace(go.Scatter(x=list(per.index), y=per["z"], mode="lines+markers", name=label,
                                 line=LADDER_STYLE.get(name, {}), customdata=per["raw"],
                                 hovertemplate="%{x}: mean Σ %{customdata:.3g} (z %{y:.2f})<extra></extra>"))
    fig.update_layout(title="Behaviour ladder: Σ reward per episode (z-score per scenario)", height=420,
                      xaxis_title="behaviour (random, the expert with less and less noise, BC, the session's policy, the expert)", yaxis_title="Σ reward, standardised",
                      legend=dict(orientation="h", y=-0.3))
    return fig


PHASE_GREYS = ("#d9d9d9", "#969696", "#525252", "#252525", "#bdbdbd", "#737373")


def phase_strip_figure(strip: dict, title: str) -> go.Figure:
    """One expert episode (:mod:`seairl.analysis.posterior_check`'s ``strips``): the posterior's c per step
    (latent colours) above the expert's true phase (greys), so segments and chattering can be read side by side."""
    c, ph = np.asarray(strip["c"]), np.asarray(strip["true_phase"])
    t = np.arange(len(c))
    names = strip.get("phase_names") or []
    fig = go.Figure()
    for k in sorted(set(c.tolist())):
        sel = c == k
        fig.add_trace(go.Scatter(x=t[sel], y=["c (posterior)"] * int(sel.sum()), mode="markers", name=latent_label(k),
                                 marker=dict(symbol="square", size=9, color=latent_hex(k)), legendgroup="c"))
    for p in sorted(set(ph.tolist())):
        sel = ph == p
        label = names[p] if 0 <= p < len(names) else ("unknown" if p < 0 else f"phase {p}")
        fig.add_trace(go.Scatter(x=t[sel], y=["true phase"] * int(sel.sum()), mode="markers", name=label,
                                 marker=dict(symbol="square", size=9, color=PHASE_GREYS[p % len(PHASE_GREYS)]),
                                 legendgroup="phase"))
    fig.update_layout(title=title, height=230, xaxis_title="step", yaxis=dict(categoryorder="array",
                      categoryarray=["true phase", "c (posterior)"]), margin=dict(t=50, b=40))
    return fig
