"""Figures shared by several pages (pure functions of session data)."""
import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from seairl.palette import latent_hex, latent_label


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
    for i, key in enumerate(("log_q", "r", "f"), start=2):
        fig.add_trace(go.Scatter(x=t, y=roll[key], mode="lines", line=dict(color="#444"), name=key,
                                 showlegend=False), row=i, col=1)
        for k in sorted(set(c.tolist())):          # colour the background by c
            sel = np.where(c == k, roll[key], np.nan)
            fig.add_trace(go.Scatter(x=t, y=sel, mode="markers", marker=dict(color=latent_hex(k), size=3),
                                     showlegend=False, name=f"{key} {latent_label(k)}"), row=i, col=1)
    succ = np.flatnonzero(roll["success"] > 0)
    if len(succ):
        fig.add_vline(x=int(succ[0]), line_dash="dash", line_color="green")
    fig.update_layout(height=650, title=title, xaxis4_title="frame")
    return fig


