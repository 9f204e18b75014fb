"""Success per scenario for each algorithm (paper Fig. 4) and Table II beside ours; for suites whose
metric is the return (hopper, walker, gym:<EnvId>) the final return per scenario instead."""
from pathlib import Path

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import streamlit as st

from seairl.analysis.figures import algo_bars, reference_line
from seairl.analysis.paper import TABLE_II
from workbench.common import S, evals, mtime, no_sessions_message, references, sessions_dir, usable_sessions

st.title("Success per scenario")
root = sessions_dir()
rows = [r for r in usable_sessions(root) if r.get("suite")]
if not rows:
    no_sessions_message(root)
    st.stop()
suites = sorted({r["suite"] for r in rows}, key=lambda s: (s not in ("fetch", "mt10", "ml5"), s))
suite = st.selectbox("Suite", suites)
by_return = suite not in ("fetch", "mt10", "ml5")     # locomotion and gym:<EnvId>: the metric is the return
key = "mean_return" if by_return else "success_rate"
final = []
for r in rows:
    if r["suite"] != suite:
        continue
    e = evals(r["path"], mtime(r["path"], "evals"))
    if e is None or not len(e):
        continue
    last = e[e["iteration"] == e["iteration"].max()]
    for _, row in last.iterrows():
        final.append({"algo": r["algo"], "session": r["name"], "scenario": row["scenario"],
                      key: row[key], "episodes": row["episodes"]})
if not final:
    st.info("No evaluations yet.")
    st.stop()
df = pd.DataFrame(final)
agg = df.groupby(["algo", "scenario"])[key].agg(["mean", "std", "count"]).reset_index()
fig = go.Figure()
for algo, g in agg.groupby("algo"):
    fig.add_trace(algo_bars(algo, g["scenario"], g["mean"], g["std"].fillna(0), name=algo))
ref = references(rows, suite, key)
reference_line(fig, "bc", ref["bc"], f"BC, mean over scenarios (n={ref['bc_n']})")
reference_line(fig, "expert", ref["expert"], f"expert ({ref['expert_episodes']} demonstrations)")
if by_return:
    fig.update_layout(barmode="group", yaxis=dict(title="return (final evaluation)"), height=450,
                      title=f"{suite}: episode return (its metric) per scenario, mean over seeds")
else:
    fig.update_layout(barmode="group", yaxis=dict(range=[0, 1.05], title="success rate (final evaluation)"),
                      height=450, title=f"{suite}: success per scenario (mean over seeds)")
st.plotly_chart(fig, width="stretch")
if by_return:
    st.caption(f"{suite} reports the episode return, not a success flag (Table I of the paper for hopper/walker). "
               "Mean over seeds of the final deterministic evaluation (c from the posterior).")
    st.stop()

st.subheader("Table II: the paper's numbers beside ours")
ours = df.groupby(["algo", "session"])["success_rate"].mean().groupby("algo").agg(["mean", "std", "count"])
transfer = {}           # ML5: the paper's number is success on the *transfer* scenarios after transfer
if suite == "ml5":
    for r in rows:
        if r["suite"] != suite:
            continue
        t = S.transfer_results(Path(r["path"])).get("phase1")
        if t is not None and len(t):
            transfer.setdefault(r["algo"], []).append(float(t[t["iteration"] == t["iteration"].max()]["success_rate"].mean()))
tab = []
for algo in ["gail", "digail", "eairl", "seairl", "bc"]:
    paper = TABLE_II.get(algo, {}).get(suite)
    o = ours.loc[algo] if algo in ours.index else None
    row = {"method": algo, f"paper {suite}": paper}
    if suite == "ml5":
        tr = transfer.get(algo, [])
        row["ours ml5 (transfer scenarios, after transfer)"] = round(float(np.mean(tr)), 3) if tr else None
        row["transfer runs"] = len(tr)
        row["ours ml5 train scenarios (not the paper's number)"] = None if o is None else round(float(o["mean"]), 3)
    else:
        row[f"ours {suite}"] = None if o is None else round(float(o["mean"]), 3)
        row["ours std over seeds"] = None if o is None or o["count"] < 2 else round(float(o["std"]), 3)
    row["seeds"] = 0 if o is None else int(o["count"])
    tab.append(row)
st.dataframe(pd.DataFrame(tab), hide_index=True)
st.caption("Ours: mean over seeds of the final deterministic evaluation (c from the posterior). "
           "The paper evaluates 100 episodes at its own budget; ours are at whatever budget the sessions ran."
           + (" ML5: the paper's number is the success on the five transfer scenarios after training a policy on "
              "the frozen learned reward, so it is compared with our transfer runs (`seairl transfer SESSION`, "
              "`transfer/phase1/`); the bars above are the *train* scenarios." if suite == "ml5" else ""))
