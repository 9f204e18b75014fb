"""SEAIRL workbench: ``streamlit run workbench/app.py``."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import streamlit as st

st.set_page_config(page_title="SEAIRL workbench", layout="wide")
HERE = Path(__file__).resolve().parent
# the pages live in views/, not pages/: Streamlit treats a pages/ folder beside the main script as
# the old multipage layout, and a fresh tab opened at /compare then ran that page's script alone
# (no navigation, no page config)
pages = [
    st.Page(str(HERE / "views" / "sessions.py"), title="Sessions & learning curves", icon=":material/show_chart:", default=True),
    st.Page(str(HERE / "views" / "success.py"), title="Success per scenario", icon=":material/bar_chart:"),
    st.Page(str(HERE / "views" / "reward.py"), title="Reward normalization per sub-task", icon=":material/balance:"),
    st.Page(str(HERE / "views" / "clusters.py"), title="Sub-task clusters (t-SNE)", icon=":material/scatter_plot:"),
    st.Page(str(HERE / "views" / "timeline.py"), title="Latent timeline", icon=":material/timeline:"),
    st.Page(str(HERE / "views" / "compare.py"), title="Compare checkpoints", icon=":material/compare:"),
    st.Page(str(HERE / "views" / "transfer.py"), title="Reward transfer", icon=":material/swap_horiz:"),
    st.Page(str(HERE / "views" / "grid.py"), title="Reproduction grid", icon=":material/table:"),
]
page = st.navigation(pages)
# a viewer started on one page is stopped when the user opens another
from workbench.common import leave_page  # noqa: E402

leave_page(keep={"Latent timeline": ("viser_proc", "rerun_proc"),
                 "Compare checkpoints": ("viser_cmp_proc",)}.get(page.title, ()))
page.run()
