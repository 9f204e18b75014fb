"""Latent timeline of an evaluated rollout (paper Fig. 8): c, log Q, r and f over time."""
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import streamlit as st
from plotly.subplots import make_subplots

from workbench.figures import timeline_figure
from workbench.common import S, latent_hex, latent_label, no_sessions_message, pick_session, sessions_dir, usable_sessions


st.title("Latent timeline")
root = sessions_dir()
rows = usable_sessions(root, need="rollouts")
if not rows:
    no_sessions_message(root)
    st.stop()
c1, c2, c3 = st.columns(3)
with c1:
    r = pick_session(rows, "timeline_session")
its = S.list_rollouts(Path(r["path"]))
with c2:
    it = st.select_slider("Checkpoint (iteration)", options=its, value=its[-1], key="timeline_it")
rolls = S.load_rollouts(Path(r["path"]), it)
with c3:
    scenario = st.selectbox("Scenario", list(rolls))
roll = rolls[scenario]
st.plotly_chart(timeline_figure(roll, f"{r['name']} @ iteration {it}: {scenario} "
                                      f"(success {'yes' if roll['success'].max() > 0 else 'no'})"),
                width="stretch")

st.subheader("Open this rollout elsewhere")
rrd = Path(r["path"]) / "recording.rrd"
st.markdown(f"**Rerun recording:** `rerun {rrd}` (desktop) or `rerun --serve-web --bind 127.0.0.1 {rrd}` "
            "(web viewer on localhost); scrub the `frame` timeline to this rollout.")
if rrd.exists():
    st.download_button("Download recording.rrd", data=rrd.read_bytes(), file_name=f"{r['name']}.rrd")
st.markdown(f"**3-D viewer (viser):** `seairl view {r['path']} --scenario {scenario}` — "
            "not built yet (issue 6), so there is no button here.")
