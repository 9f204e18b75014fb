"""Compare two checkpoints (same or different sessions) side by side, differences highlighted."""
from pathlib import Path

import pandas as pd
import streamlit as st

from seairl.analysis.figures import reward_figure, stats_table, timeline_figure
from workbench.common import S, evals, metrics, mtime, no_sessions_message, pick_session, sessions_dir, usable_sessions

st.title("Compare checkpoints")
root = sessions_dir()
rows = usable_sessions(root, need="analysis")
if not rows:
    no_sessions_message(root)
    st.stop()

picked = []
for side, col in zip("AB", st.columns(2)):
    with col:
        st.subheader(f"Checkpoint {side}")
        r = pick_session(rows, f"cmp_session_{side}")
        its = S.list_analysis(Path(r["path"]))
        default = its[0] if side == "A" else its[-1]
        it = st.select_slider("Iteration", options=its, value=default, key=f"cmp_it_{side}")
        picked.append((r, it))

(ra, ia), (rb, ib) = picked


def metric_row(r, it):
    m = metrics(r["path"], mtime(r["path"], "metrics"))
    if m is None:
        return pd.Series(dtype=float)
    row = m[m["iteration"] <= it].iloc[-1]
    return row[[c for c in m.columns if c.split("/")[0] in ("losses", "reward", "eval", "charts", "posterior")]]


st.subheader("Metrics at the checkpoint")
ma, mb = metric_row(ra, ia), metric_row(rb, ib)
cmp = pd.DataFrame({"A": ma, "B": mb})
cmp["B − A"] = cmp["B"] - cmp["A"]
def highlight(v):
    if not isinstance(v, (int, float)) or v != v or abs(v) < 1e-9:
        return ""
    return "background-color: #c8e6c9" if v > 0 else "background-color: #ffcdd2"


st.dataframe(cmp.style.format(precision=3, na_rep="").map(highlight, subset=["B − A"]),
             width="stretch")


def success_at(r, it):
    e = evals(r["path"], mtime(r["path"], "evals"))
    if e is None:
        return pd.Series(dtype=float)
    e = e[e["iteration"] == e[e["iteration"] <= it]["iteration"].max()]
    return e.set_index("scenario")[metric_key]


metric_key = "success_rate" if ra.get("suite") in ("fetch", "mt10", "ml5") else "mean_return"
st.subheader("Success per scenario" if metric_key == "success_rate" else "Return per scenario")
sa, sb = success_at(ra, ia), success_at(rb, ib)
sc = pd.DataFrame({"A": sa, "B": sb})
sc["B − A"] = sc["B"] - sc["A"]
st.dataframe(sc.style.format(precision=2, na_rep="").map(highlight, subset=["B − A"]),
             width="stretch")

st.subheader("Reward normalization per sub-task (expert transitions)")

cols = st.columns(2)
for col, (r, it), side in zip(cols, picked, "AB"):
    data = S.load_analysis(Path(r["path"]), it)
    col.plotly_chart(reward_figure(data, "f", f"{side}: f per c — {r['name']} @ {it}"), width="stretch",
                     key=f"cmp_reward_{side}")
    col.dataframe(stats_table(data).style.format(precision=3), hide_index=True)

st.subheader("Latent timelines")

scen_a = set(S.load_rollouts(Path(ra["path"]), ia)) if ia in S.list_rollouts(Path(ra["path"])) else set()
scen_b = set(S.load_rollouts(Path(rb["path"]), ib)) if ib in S.list_rollouts(Path(rb["path"])) else set()
common = sorted(scen_a & scen_b)
if not common:
    st.info("The two checkpoints share no evaluated scenario with a saved rollout.")
else:
    scenario = st.selectbox("Scenario", common, key="cmp_scenario")
    import sys

    from workbench.common import launch_background, nearest_checkpoint
    cka, ckb = nearest_checkpoint(ra["path"], ia), nearest_checkpoint(rb["path"], ib)
    if cka and ckb and st.button("Show both rollouts in 3-D (one frame slider, in A's panel)", key="open_viser_cmp"):
        urls = launch_background("viser_cmp_proc", [sys.executable, "-m", "seairl.cli", "view", ra["path"],
                                                    "--checkpoint", cka, "--scenario", scenario,
                                                    "--compare", f"{rb['path']}:{ckb}"], r"viser viewer: (http://\S+)",
                                 count=2)
        if urls:
            st.session_state.viser_cmp_url = urls
    elif not (cka and ckb):
        st.info("A 3-D view needs a checkpoint at or before both iterations; older ones may have been pruned.")
    urls = st.session_state.get("viser_cmp_url")
    if urls:
        import streamlit.components.v1 as components
        vcols = st.columns(2)
        for col, url, side, ck in zip(vcols, urls, "AB", (cka, ckb)):
            with col:
                st.caption(f"{side}: checkpoint `{ck}`, {scenario} — [{url}]({url})"
                           + (" — its **frame** slider steps both views" if side == "A" else ""))
                components.iframe(url, height=520)
    cols = st.columns(2)
    for col, (r, it), side in zip(cols, picked, "AB"):
        roll = S.load_rollouts(Path(r["path"]), it)[scenario]
        col.plotly_chart(timeline_figure(roll, f"{side}: {r['name']} @ {it}"), width="stretch",
                         key=f"cmp_tl_{side}")
