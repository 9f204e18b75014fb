"""Reward normalization per sub-task (paper Fig. 5): unshaped r vs shaped f, per c."""
from pathlib import Path

import pandas as pd
import streamlit as st

from seairl.analysis.figures import ladder_figure, reward_figure, stats_table
from seairl.analysis.reoptimisation import reopt_figure, session_reopt_runs
from seairl.analysis.reward_check import check_summary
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

st.subheader("Does the reward rank behaviour like the task? (reward check)")
checks = S.list_reward_checks(Path(r["path"]))
if not checks:
    st.info("No reward check for this session yet. Run `seairl reward-check " + r["path"] + "` (about a minute on "
            "Meta-World): a ladder of behaviours from a random policy to the expert, each episode's Σ of every "
            "reward the learner could be given beside its true return, Spearman ρ and an EPIC-style distance.")
else:
    name = st.selectbox("Checked checkpoint", checks, index=len(checks) - 1, key="reward_check")
    chk = S.load_reward_check(Path(r["path"]), name)
    st.caption("Rungs run on the session's train scenarios from the same start positions: uniform random, the "
               "built-in expert with Gaussian action noise σ, BC (if a BC session is beside this one), the session's "
               "policy, the expert. ρ: Spearman of Σ reward with the environment's return over the ladder's episodes "
               "(1 = the task's order); at a start position: the rungs ranked on the same start, the mean over "
               "positions (an offset that depends on the start alone does not count). EPIC: distance to the environment's reward after removing potential "
               "shaping (0 = same up to shaping and scale, 0.71 = uncorrelated). random/expert: the random "
               "policy's Σ over the expert's (— where the expert's Σ ≤ 0).")
    st.plotly_chart(ladder_figure(chk), width="stretch")
    summ = pd.DataFrame([{"reward": k, "ρ(Σ, return)": v["spearman_return"],
                          "ρ at a start position": v["spearman_return_paired"], "ρ(Σ, success)": v["spearman_success"],
                          "random / expert": v["random_fraction"], "EPIC": v["epic"]}
                         for k, v in check_summary(chk).items()])
    st.dataframe(summ.style.format(precision=2, na_rep="—"), hide_index=True)

st.subheader("Does the reward train a new policy where it was learned? (re-optimisation)")

reopt = session_reopt_runs(Path(r["path"]))
if not reopt:
    st.info("No re-optimisation run for this session yet. Run `seairl transfer " + r["path"] + " --scenarios train "
            "--init scratch` (a new policy from scratch on the frozen learned reward, on the session's own train "
            "scenarios) and the same with `--reward env --name oracle-…` (the environment's reward, same learner, "
            "start and budget): a reward that means the task trains about as well as the oracle.")
else:
    st.plotly_chart(reopt_figure(reopt), width="stretch")
    st.dataframe(pd.DataFrame(reopt)[["run", "reward", "learner", "init", "steps", "measure", "start", "final",
                                      "paid_ratio", "wall_s"]]
                 .rename(columns={"paid_ratio": "paid, policy / expert"})
                 .style.format(precision=2, na_rep="—"), hide_index=True)
    st.caption("Each run's evaluations on the session's train scenarios (`transfer/<run>/evals.parquet`); start: "
               "iteration 0, final: the last evaluation. reward env = the oracle. Paid: Σ of the frozen reward the "
               "new policy earns over the expert's, from the same start positions (`transfer/<run>/paid.json`): "
               "well above 1 beside a worse policy means the reward is exploited. `seairl report --reopt` tables "
               "them over seeds.")
