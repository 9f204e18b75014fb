"""Reward transfer (ML5, issue 15): success on the transfer scenarios vs environment steps for every
learned reward, the oracle and the zero-shot policies; adaptation from k demonstrations of the transfer
scenarios (issue 53); the learned reward's correlation with the task; the swapping pattern of c (paper Fig. 7)."""
from pathlib import Path

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import streamlit as st

from seairl.analysis.adaptation import adaptation_inputs
from seairl.analysis.figures import algo_curve, reference_line
from seairl.palette import latent_hex
from workbench.common import S, default_session, no_sessions_message, sessions_dir, usable_sessions

st.title("Reward transfer (ML5)")
root = sessions_dir()
rows = [r for r in usable_sessions(root) if r.get("suite") == "ml5"]
if not rows:
    no_sessions_message(root)
    st.stop()


def _stamp(path: str) -> tuple:
    """What this page reads of a session (its ``transfer/`` results: names, sizes, mtimes); the caches below are
    keyed on it, so a page load reads only what changed."""
    d = Path(path) / "transfer"
    return S.files_stamp([*d.glob("*.json"), *d.glob("*/evals.parquet"), *d.glob("*/run.json")], d)


@st.cache_data(show_spinner=False, max_entries=512)
def runs_of(path: str, stamp: tuple) -> dict:
    return S.transfer_runs(Path(path))


@st.cache_data(show_spinner=False, max_entries=4096)
def file_of(path: str, name: str, stamp: tuple):
    return S.transfer_file(Path(path), name)


@st.cache_data(show_spinner=False, max_entries=16)
def adaptation_of(folder: str, stamp: tuple) -> pd.DataFrame:
    from seairl.analysis.adaptation import adaptation_runs
    return adaptation_runs(Path(folder))


def show_adaptation(adapt: pd.DataFrame) -> None:
    """Issue 53: success on the transfer scenarios vs environment steps per k — each phase-1 session adapted on
    k demonstrations per scenario, the same presets from their own start on the same k, the oracle."""
    from seairl.analysis.adaptation import adaptation_ks, adaptation_table, adaptation_traces
    st.subheader("Adaptation from k demonstrations per transfer scenario")
    ks = adaptation_ks(adapt)
    for col, k in zip(st.columns(len(ks)) if ks else [], ks):
        fig = go.Figure(adaptation_traces(adapt, k))
        fig.update_layout(height=380, title=f"k = {k}", xaxis_title="environment steps",
                          yaxis=dict(range=[0, 1.05], title="success, mean over the transfer scenarios"))
        col.plotly_chart(fig, width="stretch")
    st.dataframe(adaptation_table(adapt), hide_index=True)
    st.caption("Solid: a phase-1 session's networks adapted (`seairl train --start-from`); dashed: the same preset "
               "from its own start on the same k demonstrations (BC: its fit, no adversarial phase); dotted: the "
               "environment's reward from the SEAIRL phase-1 start. Curves: the in-training evaluations; the table: "
               "the start (iteration 0) and the final checkpoint on the sessions' `eval/start.json` / "
               "`eval/final.json` where they have them (`experiments/adapt_study.sh`: the transfer evaluation "
               "positions), mean ± std over seeds; wall time of each run's training. Finished sessions only.")


stamps = {r["path"]: _stamp(r["path"]) for r in rows}
runs = {r["name"]: runs_of(r["path"], stamps[r["path"]]) for r in rows}
names = sorted({n for rs in runs.values() for n in rs if n != "zero-shot" and not n.startswith("oracle-")})
adapt = adaptation_of(str(root), S.files_stamp([f for r in rows for f in adaptation_inputs(r["path"])], Path(root)))
if not names:
    if len(adapt):
        show_adaptation(adapt)
        st.stop()
    st.info(f"None of the {len(rows)} ML5 sessions in `{root}/` has a transfer run yet. Run one with "
            "`seairl transfer SESSION --controls` (a session's reward, the oracle and the zero-shot policies), "
            "`python experiments/transfer_grid.py GRID` (every reward of a grid, 3 seeds), or adapt a session to "
            "the transfer scenarios with `seairl train --start-from SESSION` (`experiments/adapt_study.sh`).")
    st.stop()
prefer = [n for n in names if n.startswith("study-")]
name = st.selectbox("Transfer run", names, index=names.index(prefer[-1]) if prefer else 0,
                    help="the folder under transfer/: `phase1` is the grid's PPO run; `study-<learner>-<init>-<steps>` "
                         "the transfer study's")


def curve(ev: pd.DataFrame) -> pd.Series:
    return ev.groupby("env_step")["success_rate"].mean()


by_algo: dict[str, list[pd.Series]] = {}
oracle: list[pd.Series] = []
bc, wall = [], {}
for r in rows:
    rs = runs[r["name"]]
    if name in rs:
        by_algo.setdefault(r["algo"], []).append(curve(rs[name]["evals"]))
        if rs[name]["run"]:
            wall.setdefault(r["algo"], []).append(rs[name]["run"].get("wall_time_s", np.nan) / 60)
    if f"oracle-{name}" in rs:
        oracle.append(curve(rs[f"oracle-{name}"]["evals"]))
    z = rs.get("zero-shot")
    if z is not None and (z["evals"]["policy"] == "bc").any():
        bc.append(float(z["evals"][z["evals"]["policy"] == "bc"]["success_rate"].mean()))

fig = go.Figure()
table = []


def add(label, algo, cs, dash=None):
    steps = sorted(set().union(*[set(c.index) for c in cs]))
    m = np.array([np.mean([c[x] for c in cs if x in c.index]) for x in steps])
    s = np.array([np.std([c[x] for c in cs if x in c.index]) for x in steps])
    traces = algo_curve(algo, np.array(steps), m, s if len(cs) > 1 else None, name=f"{label} (n={len(cs)})")
    if dash:
        for t in traces:
            t.line.dash = dash
    fig.add_traces(traces)
    finals = [float(c.iloc[-1]) for c in cs]
    table.append({"reward": label, "seeds": len(cs), "start (zero-shot)": round(float(np.mean([c.iloc[0] for c in cs])), 3),
                  "final": round(float(np.mean(finals)), 3), "final std": round(float(np.std(finals)), 3),
                  "wall min per run": round(float(np.nanmean(wall.get(algo, [np.nan]))), 1) if label == algo else None})


for algo in ("gail", "digail", "eairl", "seairl"):
    if algo in by_algo:
        add(algo, algo, by_algo[algo])
if oracle:
    add("oracle (env reward)", "expert", oracle, dash="dot")
reference_line(fig, "bc", float(np.mean(bc)) if bc else None, f"BC zero-shot (n={len(bc)})")
fig.update_layout(height=430, xaxis_title="environment steps of the new policy",
                  yaxis=dict(range=[0, 1.05], title="success, mean over the 5 transfer scenarios"),
                  title=f"Transfer success vs steps: {name}")
st.plotly_chart(fig, width="stretch")
st.dataframe(pd.DataFrame(table), hide_index=True)
st.caption("One multi-scenario policy per run, trained only on the frozen reward (c from the frozen posterior). "
           "The oracle learns from the environment's reward with the same learner, start and budget: where it "
           "fails, the budget is too small to tell anything about the learned rewards. Final = the last "
           "evaluation (no best-checkpoint picking).")

if len(adapt):
    show_adaptation(adapt)

st.subheader("Does the learned reward rank behaviour like the task does?")


def correlation_table(file_name: str):
    """Mean over sessions of each (algo, rollouts) row of the correlation files ``transfer/<file_name>``."""
    corr = []
    for r in rows:
        c = file_of(r["path"], file_name, stamps[r["path"]])
        if c is None:
            continue
        for pol, v in c["policies"].items():
            corr.append({"algo": r["algo"], "session": r["name"], "rollouts": pol, "success": v["success"],
                         "Σr̂ per episode": v["mean_r_hat_return"],
                         "step Pearson": v["step"]["pearson"], "step Spearman": v["step"]["spearman"],
                         "episode Σr̂ vs return (Spearman)": v["episode_env_return"]["spearman"],
                         "episode Σr̂ vs success (Spearman)": v["episode_success"]["spearman"]})
    if not corr:
        return None
    df = pd.DataFrame(corr)
    num = [c for c in df.columns if c not in ("algo", "session", "rollouts")]
    return df.groupby(["algo", "rollouts"])[num].mean().round(3).reset_index()


tab = correlation_table(f"{name}-reward-correlation.json")
if tab is not None:
    st.dataframe(tab, hide_index=True)
    st.caption("r̂ (before ÷σ) vs the environment's reward on transfer-scenario rollouts of the scripted expert, "
               "the phase-1 policy zero-shot and the trained policy; `all` pools them. Mean over sessions.")
else:
    st.info("No reward correlations for this run yet (`python experiments/transfer_grid.py` writes them).")
tab = correlation_table("reward-correlation-train.json")
if tab is not None:
    st.markdown("**The control, on the train scenarios** (where each reward was learned)")
    st.dataframe(tab, hide_index=True)
    st.caption("The same on the train scenarios: the expert, the phase-1 policy and a random policy. A reward that "
               "ranks behaviour here but not on the transfer scenarios does not transfer; one that fails here "
               "is no task reward at all.")

st.subheader("The swapping pattern (Fig. 7)")
swaps = {r["path"]: file_of(r["path"], "latent-swap.json", stamps[r["path"]]) for r in rows}
with_swap = [r for r in rows if swaps[r["path"]] is not None]
if not with_swap:
    st.info("No swapping pattern yet (`python experiments/transfer_grid.py` writes it for the SEAIRL sessions).")
    st.stop()
pick = with_swap[st.selectbox("Session", range(len(with_swap)), index=default_session(with_swap),
                              format_func=lambda i: with_swap[i]["name"], key="swap_session")]
swap = swaps[pick["path"]]
# one heatmap (a row per sequence, a colour per value) instead of a subplot of bars per sequence and value: the
# same picture at one trace, which the browser draws in a fraction of the time (issue 54)
labels, seqs = [], []
for p in swap:
    for role in ("train", "transfer"):
        for key in ("c", "phase"):
            labels.append(f"{p[role]['scenario']} {key}")
            seqs.append(np.asarray(p[role][key], dtype=float))
z = np.full((len(seqs), max(len(q) for q in seqs)), np.nan)
for i, q in enumerate(seqs):
    z[i, :len(q)] = np.where(q >= 0, q, np.nan)             # a step without a known phase is left blank
n = int(np.nanmax(z)) + 1 if np.isfinite(z).any() else 1
scale = [x for k in range(n) for x in ((k / n, latent_hex(k)), ((k + 1) / n, latent_hex(k)))]
fig = go.Figure(go.Heatmap(z=z, y=labels, x=np.arange(z.shape[1]), zmin=-0.5, zmax=n - 0.5, colorscale=scale,
                           showscale=False, xgap=0, ygap=1, hovertemplate="%{y}: %{z} at step %{x}<extra></extra>"))
fig.update_yaxes(autorange="reversed", tickfont_size=9)
fig.update_layout(height=22 * len(labels) + 110, xaxis_title="step of the expert episode",
                  title=f"{pick['name']}: c and the true phase along one expert episode of each train scenario and "
                        "its transfer scenario")
st.plotly_chart(fig, width="stretch")
st.caption("Each pair: the train scenario (demonstrated) and its transfer scenario (never demonstrated), which "
           "recombines the same sub-tasks. Colours of c are the posterior's sub-tasks; phase colours are the "
           "scripted expert's own branches (their numbering is the expert's, not c's).")
