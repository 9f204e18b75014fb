"""A reproduction grid (`seairl reproduce`) as a page: Tables I–II with mean ± std, n and the
paper's numbers beside (the very functions `seairl report` writes them with), each session's
start / peak / end, and a session picked here opened on the other pages."""
from pathlib import Path

import streamlit as st

from seairl.analysis.report import (ReportError, paired_start_end_table, read_grid, start_end_table, start_peak_end,
                                   table_i, table_ii)
from seairl.core.config import ALL_ALGOS
from seairl.io import sessions as S
from workbench.common import sessions_dir

st.title("Reproduction grid")
root = sessions_dir()


def grid_folders(base: Path) -> list[str]:
    """Folders holding a grid.json: the sessions folder itself, its sub-folders, the committed results."""
    found = []
    for d in [base, *sorted(p for p in base.glob("*") if p.is_dir()),
              *sorted(Path("docs/results/data").glob("*"))]:
        if (d / "grid.json").exists() and str(d) not in found:
            found.append(str(d))
    return found


options = grid_folders(root)
if not options:
    st.info(f"No reproduction grid under `{root}/` (a folder with a grid.json). Run one with "
            "`seairl reproduce --budget small`, or open `docs/results/data/small` in the sidebar.")
    st.stop()
folder = Path(st.selectbox("Grid folder", options, key="grid_folder"))


@st.cache_data(show_spinner=False, max_entries=16)
def _read(folder: str, stamp: tuple):
    """The grid, its sessions and their start / peak / end (every session's evals read once), cached
    on the folder and ``stamp`` (its grid.json and reproduce.json files: a finished session adds one)."""
    grid, df = read_grid(Path(folder))
    return grid, df, start_peak_end(df)


try:
    grid, df, spe_all = _read(str(folder), S.files_stamp([folder / "grid.json", *folder.glob("*/reproduce.json")]))
except ReportError as e:
    st.error(str(e))
    st.stop()
algos = [a for a in ALL_ALGOS if a in set(df.algo)]
b = grid.get("budget_table", {})
st.caption(f"budget `{grid.get('budget', '?')}`: {len(df)} finished sessions, "
           f"code `{grid.get('machine', {}).get('code_commit', '?')[:10]}`; steps "
           + ", ".join(f"{s} {v:,}" for s, v in b.get("steps", {}).items())
           + f"; final evaluation {b.get('final_episodes', '?')} episodes per scenario"
           + (f", at least {b['min_final_episodes']} per suite" if b.get("min_final_episodes") else "")
           + " (the paper: 100).")

st.subheader("Table I — average return")
st.markdown(table_i(df, algos))
st.subheader("Table II — average success rate")
st.markdown(table_ii(df, algos))
st.caption("Mean ± std over seeds (n = seeds) of each session's final evaluation; the paper's numbers beside "
           "(5 seeds, 100 episodes, budgets not stated). ML5: success on the 5 transfer scenarios after PPO on "
           "the frozen learned reward (BC: zero-shot). The same tables as `seairl report`.")

st.subheader("Start, peak and end of the adversarial phase")
st.markdown(start_end_table(df, algos, spe_all))
st.caption("From the in-training evaluations (the same positions each time).")
paired = paired_start_end_table(df, algos)
if paired is not None:
    st.subheader("Start and end on the final evaluation's protocol (paired)")
    st.markdown(paired)
    st.caption("The first and the last checkpoint on the final evaluation's positions and episodes: end − start "
               "is paired per episode (se within one seed). The same table as `seairl report`.")

st.subheader("Sessions")
spe = spe_all
if len(spe):
    spe = spe.sort_values(["suite", "algo", "seed"]).reset_index(drop=True)
    pick = st.dataframe(spe, hide_index=True, width="stretch", on_select="rerun", selection_mode="single-row",
                        key="grid_sessions")
    rows = pick.selection.rows if pick is not None and hasattr(pick, "selection") else []
    if rows:
        name = spe.iloc[rows[0]]["session"]
        # the other pages read this folder and open on this session
        st.session_state.sessions_dir_value = str(folder)
        for key in ("timeline_session", "reward_session", "clusters_session", "cmp_session_A", "cmp_session_B"):
            st.session_state[key] = name
        st.markdown(f"**{name}** — open it on:")
        cols = st.columns(4)
        here = Path(__file__).resolve().parent
        for col, (page, title) in zip(cols, [("sessions", "Sessions & curves"), ("reward", "Reward per sub-task"),
                                             ("clusters", "Sub-task clusters"), ("timeline", "Latent timeline")]):
            col.page_link(str(here / f"{page}.py"), label=title)
    else:
        st.caption("Select a row to open that session on the other pages.")
