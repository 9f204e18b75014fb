"""Sub-task clusters (paper Fig. 6): t-SNE of state-action samples coloured by scenario, by
inferred c and by the expert's true phase; agreement of c with the true phases (NMI, ARI)."""
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import streamlit as st
from sklearn.manifold import TSNE
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score

from workbench.common import S, latent_hex, latent_label, session_and_iteration

r, it, extra = session_and_iteration("Sub-task clusters", "analysis", "clusters", columns=3)
with extra[0]:
    n_points = st.slider("Points", 500, 5000, 2000, step=500)
include_policy = st.checkbox("Include policy samples", value=False)


@st.cache_data(show_spinner="Running t-SNE …")
def embed(path: str, iteration: int, n: int, with_policy: bool):
    data = S.load_analysis(Path(path), iteration)
    parts = [("expert", data["expert"])] + ([("policy", data["policy"])] if with_policy and "policy" in data else [])
    feats, meta = [], []
    per = n // len(parts)
    rng = np.random.default_rng(0)
    for src, d in parts:
        idx = rng.permutation(len(d["c"]))[:per]
        feats.append(d["features"][idx])
        meta.append({"source": np.array([src] * len(idx)), "c": d["c"][idx], "scenario": d["scenario"][idx],
                     "true_phase": d["true_phase"][idx]})
    X = np.concatenate(feats)
    X = (X - X.mean(0)) / (X.std(0) + 1e-6)
    Y = TSNE(n_components=2, init="pca", random_state=0, max_iter=500, perplexity=30).fit_transform(X)
    m = {k: np.concatenate([d[k] for d in meta]) for k in meta[0]}
    return Y, m


Y, m = embed(r["path"], it, n_points, include_policy)
names = S.scenario_names(Path(r["path"]))
expert = m["source"] == "expert"


def scatter(labels, title, color_of, name_of):
    fig = go.Figure()
    for lab in sorted(set(labels.tolist()), key=str):
        sel = labels == lab
        fig.add_trace(go.Scattergl(x=Y[sel, 0], y=Y[sel, 1], mode="markers", marker=dict(size=4, color=color_of(lab)),
                                   name=name_of(lab)))
    fig.update_layout(title=title, height=420, xaxis=dict(showticklabels=False), yaxis=dict(showticklabels=False))
    return fig


palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
phase_lab = np.where(expert, m["true_phase"], -1)
cols = st.columns(3)
cols[0].plotly_chart(scatter(m["scenario"], "coloured by scenario", lambda s: palette[int(s) % 10],
                             lambda s: names[int(s)]), width="stretch")
cols[1].plotly_chart(scatter(m["c"], "coloured by inferred c", latent_hex, latent_label), width="stretch")
cols[2].plotly_chart(scatter(phase_lab, "coloured by true expert phase",
                             lambda p: "#cccccc" if p < 0 else palette[(int(p) + 3) % 10],
                             lambda p: "policy (no label)" if p < 0 else f"phase {int(p)}"), width="stretch")

c, phase, scn = m["c"][expert], m["true_phase"][expert], m["scenario"][expert]
joint = scn.astype(np.int64) * 100 + phase
a, b, cc, d = st.columns(4)
a.metric("NMI(c, phase)", f"{normalized_mutual_info_score(phase, c):.3f}")
b.metric("ARI(c, phase)", f"{adjusted_rand_score(phase, c):.3f}")
cc.metric("NMI(c, scenario×phase)", f"{normalized_mutual_info_score(joint, c):.3f}")
d.metric("NMI(c, scenario)", f"{normalized_mutual_info_score(scn, c):.3f}")
st.caption("Phase = index of the scripted expert's branch (0 = the first, typically 'reach'); shared sub-tasks across "
           "scenarios have the same index. Scores are on expert samples only; 1 = perfect agreement, 0 = chance.")
