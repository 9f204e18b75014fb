"""SEAIRL workbench: ``streamlit run workbench/app.py``."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import streamlit as st

st.set_page_config(page_title="SEAIRL workbench", layout="wide")
HERE = Path(__file__).resolve().parent
pages = [
    st.Page(str(HERE / "pages" / "sessions.py"), title="Sessions & learning curves", icon=":material/show_chart:", default=True),
    st.Page(str(HERE / "pages" / "success.py"), title="Success per scenario", icon=":material/bar_chart:"),
    st.Page(str(HERE / "pages" / "reward.py"), title="Reward normalization per sub-task", icon=":material/balance:"),
    st.Page(str(HERE / "pages" / "clusters.py"), title="Sub-task clusters (t-SNE)", icon=":material/scatter_plot:"),
    st.Page(str(HERE / "pages" / "timeline.py"), title="Latent timeline", icon=":material/timeline:"),
    st.Page(str(HERE / "pages" / "compare.py"), title="Compare checkpoints", icon=":material/compare:"),
    st.Page(str(HERE / "pages" / "grid.py"), title="Reproduction grid", icon=":material/table:"),
]
st.navigation(pages).run()
