"""Sessions and learning curves grouped by algorithm, mean ± std over seeds (paper Fig. 3)."""

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import streamlit as st

from seairl.analysis.figures import algo_curve, reference_line
from workbench.common import (metrics, mtime, no_sessions_message, references, session_rows, sessions_dir,
                              state_badge)

st.title("Sessions & learning curves")
root = sessions_dir()
rows = session_rows(str(root))
if not rows:
    no_sessions_message(root)
    st.stop()

table = pd.DataFrame([{"session": r["name"], "status": state_badge(r), "algo": r.get("algo"), "suite": r.get("suite"),
                       "seed": r.get("seed"), "steps": r.get("steps"), "iteration": r.get("iteration"),
                       "env steps done": r.get("env_steps"), "best success": r.get("best_success"),
                       "final return": r.get("final_return"), "problem": r.get("error") or ""} for r in rows])
st.dataframe(table, hide_index=True, width="stretch")
for r in rows:
    if r["state"] == "corrupt":
        st.warning(f"**{r['name']}** cannot be read: {r['error']}")
    elif r["state"] == "running":
        st.info(f"**{r['name']}** is still training (iteration {r.get('iteration')}); its curves update live.")
    elif r["state"] == "crashed":
        st.error(f"**{r['name']}** stopped without finishing ({r.get('error') or 'process gone'}); "
                 f"resume it with `seairl train --resume {r['path']}`.")

ok = [r for r in rows if r["state"] != "corrupt"]
suites = sorted({r["suite"] for r in ok})
if not suites:
    st.stop()
c1, c2, c3, c4 = st.columns(4)
suite = c1.selectbox("Suite", suites)
xaxis = c2.radio("x axis", ["env steps", "wall time (s)"], horizontal=True)
metric_name = c3.selectbox("Metric", ["eval/success_rate", "eval/mean_return", "charts/episode_return",
                                       "charts/episode_success", "losses/discriminator"],
                           index=0 if suite in ("fetch", "mt10", "ml5") else 1)
smooth = c4.slider("Smoothing (points)", 1, 20, 1)

xcol = "env_step" if xaxis == "env steps" else "wall_time"
fig = go.Figure()
for algo in sorted({r["algo"] for r in ok if r["suite"] == suite and r["algo"] != "bc"}):   # BC: a line below
    curves = []
    for r in ok:
        if r["suite"] != suite or r["algo"] != algo:
            continue
        m = metrics(r["path"], mtime(r["path"], "metrics"))
        if m is None or metric_name not in m or xcol not in m:
            continue
        d = m[[xcol, metric_name]].dropna()
        if len(d) < 1:
            continue
        y = d[metric_name].rolling(smooth, min_periods=1).mean().to_numpy()
        curves.append((d[xcol].to_numpy(), y))
    if not curves:
        continue
    grid = np.linspace(0, min(c[0].max() for c in curves), 50) if len(curves) > 1 else curves[0][0]
    ys = np.array([np.interp(grid, x, y) for x, y in curves])
    mean, std = ys.mean(0), ys.std(0)
    for t in algo_curve(algo, grid, mean, std if len(curves) > 1 else None, name=f"{algo} (n={len(curves)})"):
        fig.add_trace(t)
ref_key = {"eval/success_rate": "success_rate", "eval/mean_return": "mean_return"}.get(metric_name)
if ref_key:      # BC has no adversarial phase (its one evaluation is the reference), the expert is the demonstrations
    ref = references(ok, suite, ref_key)
    reference_line(fig, "bc", ref["bc"], f"BC (n={ref['bc_n']})")
    reference_line(fig, "expert", ref["expert"], f"expert ({ref['expert_episodes']} demonstrations)")
fig.update_layout(xaxis_title=xaxis, yaxis_title=metric_name, height=450, legend_title="algorithm",
                  title=f"{suite}: {metric_name}, mean ± std over seeds")
st.plotly_chart(fig, width="stretch")
