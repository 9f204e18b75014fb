"""Latent timeline of an evaluated rollout (paper Fig. 8): c, log Q, r and f over time."""
from pathlib import Path

import streamlit as st

from seairl.analysis.figures import phase_strip_figure, timeline_figure
from workbench.common import S, session_and_iteration


r, it, extra = session_and_iteration("Latent timeline", "rollouts", "timeline", columns=3)
rolls = S.load_rollouts(Path(r["path"]), it)
with extra[0]:
    scenario = st.selectbox("Scenario", list(rolls))
roll = rolls[scenario]
st.plotly_chart(timeline_figure(roll, f"{r['name']} @ iteration {it}: {scenario} "
                                      f"(success {'yes' if roll['success'].max() > 0 else 'no'})"),
                width="stretch")

checks = S.list_checks(Path(r["path"]), "posterior_check")
strip = S.load_check(Path(r["path"]), checks[-1], "posterior_check")["strips"].get(scenario) if checks else None
if strip and any(p >= 0 for p in strip["true_phase"]):
    st.plotly_chart(phase_strip_figure(strip, f"The expert's first demonstration of {scenario}: c and the true phase"),
                    width="stretch")
elif not checks:
    st.caption(f"`seairl posterior-check {r['path']}` adds the expert's true phases as a strip under c here.")

st.subheader("Open this rollout elsewhere")
import sys  # noqa: E402

from workbench.common import free_port, launch_background, nearest_checkpoint  # noqa: E402

ck = nearest_checkpoint(r["path"], it)
c1, c2 = st.columns(2)
with c1:
    st.markdown(f"**3-D viewer (viser)** — checkpoint `{ck}`, scenario `{scenario}`")
    if ck is None:
        st.info("No checkpoint at or before this iteration is kept.")
    elif st.button("Open in the viser viewer", key="open_viser"):
        url = launch_background("viser_proc", [sys.executable, "-m", "seairl.cli", "view", r["path"],
                                               "--checkpoint", ck, "--scenario", scenario],
                                r"viser viewer: (http://\S+)")
        if url:
            st.session_state.viser_url = url
    if st.session_state.get("viser_url"):
        st.markdown(f"[Open the viewer in its own tab]({st.session_state.viser_url}) — shown below")
with c2:
    rrd = Path(r["path"]) / "recording.rrd"
    st.markdown(f"**Rerun recording** — this rollout (scenario `{scenario}`, its frames selected and played on "
                f"the `frame` timeline) and the training curves (their own tab): a copy of just what this view "
                f"shows, which the web viewer loads sooner than the whole recording")
    if rrd.exists():
        if st.button("Serve the Rerun web viewer", key="open_rerun"):
            from seairl.io.recording import serve_copy_at_rollout
            try:
                view, rec_it = serve_copy_at_rollout(rrd, scenario, it, f"{r['name']}-{scenario}")
            except ValueError as e:
                st.error(str(e))
            else:
                if rec_it != it:
                    st.info(f"The recording keeps every `rerun_rollout_every`-th evaluation's rollout: "
                            f"it opens at iteration {rec_it}'s.")
                port = free_port()
                url = launch_background("rerun_proc", [str(Path(sys.executable).with_name("rerun")), "--serve-web",
                                                       "--bind", "127.0.0.1", "--web-viewer-port", str(port),
                                                       "--port", str(free_port()), str(view)],
                                        r"connect at (http://\S+)", cleanup=[view])
                if url:
                    st.session_state.rerun_url = url
        if st.session_state.get("rerun_url"):
            st.markdown(f"[Open the Rerun viewer in its own tab]({st.session_state.rerun_url}) — shown below")
        st.caption(f"the whole recording (every scenario and kept rollout), on the desktop: `rerun {rrd}`")
        st.download_button("Download recording.rrd", data=rrd.read_bytes(), file_name=f"{r['name']}.rrd")
    else:
        st.info("This session has no Rerun recording (it was trained with SEAIRL_RERUN=off).")

# the started viewers, embedded (each stops when another page is opened)
import streamlit.components.v1 as components  # noqa: E402

for key, title, height in (("viser_url", "3-D rollout (viser)", 560), ("rerun_url", "Rerun recording", 640)):
    if st.session_state.get(key):
        st.subheader(title)
        components.iframe(st.session_state[key], height=height)

