"""Reward normalization per sub-task (paper Fig. 5): unshaped r vs shaped f, per c."""
from pathlib import Path

import streamlit as st

from seairl.analysis.figures import reward_figure, stats_table
from workbench.common import S, session_and_iteration

r, it, _ = session_and_iteration("Reward normalization per sub-task", "analysis", "reward")
st.caption("Fig. 5 of the paper: the unshaped reward r(s,a,c) has a different scale per sub-task; the shaped "
           "f = r + γΦ'(s',c') − Φ(s,c) should make them comparable. Computed on expert and policy transitions.")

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
