"""Sub-task clusters (paper Fig. 6): t-SNE of state-action samples coloured by scenario, by
inferred c and by the expert's true phase; agreement of c with the true phases (NMI, ARI)."""
from pathlib import Path

import streamlit as st

from seairl.analysis.figures import cluster_figures, phase_agreement, session_tsne
from seairl.data.demos import NO_GROUND_TRUTH
from workbench.common import S, analysis_has_features, has_features, session_and_iteration

r, it, extra = session_and_iteration("Sub-task clusters", "analysis", "clusters", columns=3, prefer=has_features)
with extra[0]:
    n_points = st.slider("Points", 500, 5000, 2000, step=500)
include_policy = st.checkbox("Include policy samples", value=False)


@st.cache_data(show_spinner="Running t-SNE (once per checkpoint; cached in the session's cache/) …")
def embed(path: str, iteration: int, n: int, with_policy: bool, mtime: float):
    return session_tsne(Path(path), iteration, n, with_policy)


src = Path(r["path"]) / "analysis" / f"it{int(it):06d}.npz"
if not analysis_has_features(r["path"], it):
    st.info(f"**{r['name']}** @ iteration {it} has no state-action features to embed: results copies "
            "(`seairl report`'s docs/results/data/) keep them only for seed 0 of each SEAIRL / DIGAIL row "
            "(the sessions the report draws). Pick a `-s0` session, or open a full sessions folder.")
    st.stop()
Y, m = embed(r["path"], it, n_points, include_policy, src.stat().st_mtime if src.exists() else 0.0)
names = S.scenario_names(Path(r["path"]))
cols = st.columns(3)
for col, fig in zip(cols, cluster_figures(Y, m, names)):
    col.plotly_chart(fig, width="stretch")

expert = m["source"] == "expert"
agree = phase_agreement(m["c"][expert], m["true_phase"][expert], m["scenario"][expert])
if agree["has_ground_truth"]:
    a, b, cc, d = st.columns(4)
    a.metric("NMI(c, phase)", f"{agree['nmi_phase']:.3f}")
    b.metric("ARI(c, phase)", f"{agree['ari_phase']:.3f}")
    cc.metric("NMI(c, scenario×phase)", f"{agree['nmi_scenario_phase']:.3f}")
    d.metric("NMI(c, scenario)", f"{agree['nmi_scenario']:.3f}")
    st.caption("Phase = index of the scripted expert's branch (0 = the first, typically 'reach'); shared sub-tasks "
               "across scenarios have the same index. Scores are on expert samples only (those with a known phase); "
               "1 = perfect agreement, 0 = chance.")
else:
    st.info(f"NMI / ARI of c against the true phases: **{NO_GROUND_TRUTH}** (its expert's phases are not "
            f"known: true_phase = -1, e.g. a Stable-Baselines3 expert or another tool's Minari dataset).")
    st.metric("NMI(c, scenario)", f"{agree['nmi_scenario']:.3f}")

st.subheader("Does c beat a plain clustering? (posterior check)")
checks = S.list_checks(Path(r["path"]), "posterior_check")
if not checks:
    st.info("No posterior check for this session yet. Run `seairl posterior-check " + r["path"] + "` (seconds): "
            "c along the session's own demonstrations against the true phases, beside k-means floors on the same "
            "rows, and c's segments per episode.")
else:
    import pandas as pd  # noqa: E402
    chk = S.load_check(Path(r["path"]), checks[-1], "posterior_check")
    seg = chk["segments"]
    if chk["has_ground_truth"]:
        rows = [{"labels": "posterior c", **chk["posterior"]}] + [{"labels": k, **v} for k, v in chk["floors"].items()]
        st.dataframe(pd.DataFrame(rows).rename(columns={"nmi": "NMI(·, phase)", "ari": "ARI(·, phase)",
                                                        "nmi_scenario_phase": "NMI(·, scenario×phase)"})
                     .style.format(precision=3), hide_index=True)
        a, b, c_, d = st.columns(4)
        a.metric("c − best floor (NMI)", f"{chk['nmi_above_best_floor']:+.3f}")
        b.metric("segments / episode: c vs phases", f"{seg['c_segments_per_episode']:.1f} vs "
                                                     f"{seg['phase_segments_per_episode']:.1f}")
        c_.metric("switches per 100 steps", f"{seg['switches_per_100_steps']:.1f}")
        d.metric("dead c values (< 2 % of steps)", f"{seg['dead_values']} of {chk['latent_dim']}")
        if (w := chk.get("within_scenario")) is not None:       # (checks written before it have none)
            a, b, c_ = st.columns([1, 1, 2])
            a.metric("NMI(c, phase) within a scenario", f"{w['nmi']:.3f}")
            b.metric("c − best floor, within", f"{w['nmi_above_best_floor']:+.3f}")
            over = "One scenario" if w["scenarios"] == 1 else f"Mean over {w['scenarios']} scenarios"
            c_.caption(f"{over}, each scored and clustered on its own rows: blind to "
                       "how c names each scenario's phases, where the pooled NMI scores c against the phase index "
                       "(branch k of one scripted expert counts as the same sub-task as branch k of another).")
    else:
        st.info(f"Agreement and floors: **{NO_GROUND_TRUTH}**.")
        st.metric("switches per 100 steps", f"{seg['switches_per_100_steps']:.1f}")
    st.caption(f"On {chk['rows']} rows of {chk['episodes']} demonstration episodes (`{chk['demos']}`), checkpoint "
               f"{chk['checkpoint']}. Floors: k-means on the actions and on standardised (s, a), knowing nothing "
               "about time or sub-tasks; a posterior below them finds less structure than they do. Share of each c: "
               + " / ".join(f"c={i}: {x:.1%}" for i, x in enumerate(seg["c_share"])) + ".")
