"""Reward normalization per sub-task (paper Fig. 5): unshaped r vs shaped f, per c."""
from pathlib import Path

import pandas as pd
import plotly.graph_objects as go
import streamlit as st

from workbench.figures import reward_figure, stats_table
from workbench.common import S, latent_hex, latent_label, no_sessions_message, pick_session, sessions_dir, usable_sessions

st.title("Reward normalization per sub-task")
st.caption("Fig. 5 of the paper: the unshaped reward r(s,a,c) has a different scale per sub-task; the shaped "
           "f = r + γΦ'(s',c') − Φ(s,c) should make them comparable. Computed on expert and policy transitions.")
root = sessions_dir()
rows = usable_sessions(root, need="analysis")
if not rows:
    no_sessions_message(root)
    st.stop()
c1, c2 = st.columns(2)
with c1:
    r = pick_session(rows, "reward_session")
its = S.list_analysis(Path(r["path"]))
with c2:
    it = st.select_slider("Checkpoint (iteration)", options=its, value=its[-1])


data = S.load_analysis(Path(r["path"]), it)
gail_form = r.get("algo") in ("gail", "digail")
cols = st.columns(2)
cols[0].plotly_chart(reward_figure(data, "r", "unshaped r(s,a,c)" + (" = D logit" if gail_form else "")),
                     width="stretch")
cols[1].plotly_chart(reward_figure(data, "f", "shaped f(s,a,c,s',c')" if not gail_form else
                                   "GAIL/DIGAIL have no shaping: f = r"), width="stretch")
tab = stats_table(data)
st.dataframe(tab.style.format(precision=3), hide_index=True)
exp = tab[tab.source == "expert"]
if len(exp) > 1:
    spread_r = exp["r mean"].max() - exp["r mean"].min()
    spread_f = exp["f mean"].max() - exp["f mean"].min()
    st.metric("Spread of per-c means on expert data: r → f", f"{spread_f:.3f}", delta=f"{spread_f - spread_r:+.3f} vs r",
              delta_color="inverse")
