"""The Streamlit workbench on small real sessions made by the fixtures (no hand-written data)."""
import base64
from contextlib import contextmanager
import json
import re
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import chromium_page, load_experiment, needs_chromium, tiny_config
from seairl.bench.workbench import free_port, strips_without_data
from seairl.training.trainer import Trainer

PAGES = ["sessions", "success", "reward", "clusters", "timeline", "compare"]
ARTIFACTS = Path(__file__).resolve().parent.parent / "artifacts"


@pytest.fixture(scope="module")
def sessions_root(demo_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("wb_sessions")
    for algo in ("seairl", "gail"):
        cfg = tiny_config(algo, "ml5", demo_dir, root, session=f"wb-{algo}", steps=3 * 64)
        os.environ["SEAIRL_RERUN"] = "on" if algo == "seairl" else "off"    # one session with a recording
        try:
            Trainer(cfg, progress=False).train()
        finally:
            os.environ["SEAIRL_RERUN"] = "off"
    from seairl.analysis.reward_check import reward_check
    reward_check(root / "wb-seairl", episodes=1)       # the Reward page's ladder (wb-gail has none: its hint)
    from seairl.training.transfer import transfer      # the Reward page's re-optimisation runs (wb-gail: none)
    for reward, name in (("learned", "reopt"), ("env", "oracle-reopt")):
        transfer(root / "wb-seairl", steps=64, init="scratch", reward=reward, eval_every=1, eval_episodes=1,
                 progress=False, scenarios="train", eval_seed=5_000_000, name=name)
    from seairl.analysis.posterior_check import posterior_check
    posterior_check(root / "wb-seairl")                # the Clusters page's floors, the Timeline's phase strip
    return root


def figures(at):
    out = []
    for el in at.get("plotly_chart"):
        out.append(json.loads(el.proto.spec))
    return out


def decode(arr):
    if isinstance(arr, dict) and "bdata" in arr:
        return np.frombuffer(base64.b64decode(arr["bdata"]), dtype=arr["dtype"])
    return np.asarray(arr)


def run_page(page, root, timeout=120):
    from streamlit.testing.v1 import AppTest
    os.environ["SEAIRL_SESSIONS_DIR"] = str(root)
    at = AppTest.from_file(str(Path(__file__).resolve().parent.parent / "workbench" / "app.py"),
                           default_timeout=timeout)
    at.run()
    at.switch_page(f"views/{page}.py")
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def test_sessions_page(sessions_root):
    at = run_page("sessions", sessions_root)
    names = {t["name"] for f in figures(at) for t in f["data"]}
    assert {"gail (n=1)", "seairl (n=1)"} <= names
    seairl = next(t for f in figures(at) for t in f["data"] if t["name"] == "seairl (n=1)")
    assert len(decode(seairl["x"])) == 4          # evaluations at iterations 0..3


def test_success_page(sessions_root):
    at = run_page("success", sessions_root)
    bars = [t for f in figures(at) for t in f["data"] if t["type"] == "bar"]
    assert {b["name"] for b in bars} == {"gail", "seairl"}
    assert set(bars[0]["x"]) <= {"door-unlock-v3", "button-press-topdown-v3", "drawer-close-v3",
                                 "window-close-v3", "faucet-close-v3"}
    assert any("paper ml5" in str(df.value.columns.tolist()) for df in at.dataframe)


def test_success_page_compares_the_papers_ml5_number_with_transfer_success(sessions_root, tmp_path):
    """The paper's ML5 number is success on the transfer scenarios after transfer: it sits beside
    our transfer runs, never beside our success on the ML5 train scenarios."""
    import pandas as pd

    from seairl.training.transfer import transfer
    root = tmp_path / "with-transfer"
    shutil.copytree(sessions_root / "wb-seairl", root / "wb-seairl")
    transfer(root / "wb-seairl", steps=64, eval_every=0, progress=False)
    t = pd.read_parquet(root / "wb-seairl" / "transfer" / "phase1" / "evals.parquet")
    want = float(t[t.iteration == t.iteration.max()]["success_rate"].mean())
    at = run_page("success", root)
    (tab,) = [df.value for df in at.dataframe if "paper ml5" in df.value.columns]
    row = tab[tab.method == "seairl"].iloc[0]
    assert row["ours ml5 (transfer scenarios, after transfer)"] == pytest.approx(want, abs=1e-3)
    assert row["transfer runs"] == 1
    assert "ours ml5" not in tab.columns          # no unlabelled train-scenario number beside the paper's


def test_reward_page(sessions_root):
    at = run_page("reward", sessions_root)
    assert at.selectbox(key="reward_session").value == "wb-seairl"
    figs = figures(at)
    assert len(figs) == 4
    names = {t["name"] for t in figs[1]["data"]}
    assert any(n.startswith("expert c=") for n in names) and any(n.startswith("policy c=") for n in names)
    # the reward check's ladder: one line per reward, every rung, the environment's return ranked perfectly
    ladder = figs[2]["data"]
    assert {t["name"].split("  (")[0] for t in ladder} == {"environment's return (truth)", "Σ r (unshaped)",
                                                           "Σ f (shaped)", "Σ r̂ (Eq. 13)", "Σ what the learner sees"}
    assert all(list(t["x"])[0] == "random" and list(t["x"])[-1] == "expert" for t in ladder)
    tab, reopt = [d.value for d in at.dataframe][1:]
    assert tab.set_index("reward").loc["env", "ρ(Σ, return)"] == pytest.approx(1.0)
    assert tab.set_index("reward").loc["env", "ρ at a start position"] == pytest.approx(1.0)
    # the re-optimisation runs: the learned reward's and the oracle's curves (dotted), their start and final success
    curves = {t["name"]: t for t in figs[3]["data"]}
    assert set(curves) == {"reopt", "oracle-reopt"} and curves["oracle-reopt"]["line"]["dash"] == "dot"
    from seairl.io.sessions import read_table
    ev = read_table(sessions_root / "wb-seairl" / "transfer" / "reopt", "evals")
    last = ev[ev["iteration"] == ev["iteration"].max()]["success_rate"].mean()
    assert reopt.set_index("run").loc["reopt", "final"] == pytest.approx(last)
    assert list(decode(curves["reopt"]["y"]))[-1] == pytest.approx(last)
    at.selectbox(key="reward_session").set_value("wb-gail").run()
    assert not at.exception and len(figures(at)) == 2
    assert any("seairl reward-check" in i.value for i in at.info)
    assert any("--scenarios train" in i.value for i in at.info)


def test_clusters_page(sessions_root):
    at = run_page("clusters", sessions_root, timeout=180)
    figs = figures(at)
    assert len(figs) == 3
    assert any(t["name"].startswith("c=") for t in figs[1]["data"])
    assert any(t["name"].startswith("phase ") for t in figs[2]["data"])
    labels = [m.label for m in at.metric]
    assert "NMI(c, phase)" in labels and "ARI(c, phase)" in labels
    # the posterior check: c beside the k-means floors, and its segments
    assert "c − best floor (NMI)" in labels and "switches per 100 steps" in labels
    assert "NMI(c, phase) within a scenario" in labels and "c − best floor, within" in labels
    tab = [d.value for d in at.dataframe][-1]
    assert tab["labels"].iloc[0] == "posterior c" and tab["labels"].str.startswith("kmeans(").sum() >= 2


def test_tsne_is_computed_once_per_analysis_file_and_cached_in_the_session(sessions_root, tmp_path):
    from seairl.analysis.figures import session_tsne
    from seairl.io.sessions import list_analysis
    root = tmp_path / "wb-seairl"
    # without the cache the clusters page test may have left in the shared fixture
    shutil.copytree(sessions_root / "wb-seairl", root, ignore=shutil.ignore_patterns("cache"))
    it = list_analysis(root)[-1]
    Y, meta = session_tsne(root, it, 300)
    (cache,) = (root / "cache").iterdir()
    assert cache.name == f"tsne-it{it:06d}-n300-expert-s0.npz"
    # a second call reads the file (the embedding is not recomputed: its content is what was written)
    with np.load(cache) as z:
        z_y = z["Y"].copy()
    np.savez(cache, **{**dict(np.load(cache)), "Y": z_y + 1.0})
    Y2, meta2 = session_tsne(root, it, 300)
    assert np.array_equal(Y2, Y + 1.0) and all(np.array_equal(meta[k], meta2[k]) for k in meta)
    # a changed analysis file invalidates it; a copy of the session keeps it
    shutil.copytree(root, tmp_path / "copy")
    Y3, _ = session_tsne(tmp_path / "copy", it, 300)
    assert np.array_equal(Y3, Y + 1.0)
    a = root / "analysis" / f"it{it:06d}.npz"
    data = dict(np.load(a))
    before = a.read_bytes()
    np.savez_compressed(a, **data)                # the same arrays, other bytes
    if a.read_bytes() == before:
        np.savez(a, **data)
    assert a.read_bytes() != before
    Y4, _ = session_tsne(root, it, 300)
    assert np.array_equal(Y4, Y)                  # recomputed (deterministic), not the edited cache
    # where the cache cannot be written (here: a file named cache/), computed anyway, no error
    ro = tmp_path / "ro"
    shutil.copytree(sessions_root / "wb-seairl", ro, ignore=shutil.ignore_patterns("cache"))
    (ro / "cache").write_text("not a folder")
    Y5, _ = session_tsne(ro, it, 300)
    assert np.array_equal(Y5, Y) and (ro / "cache").read_text() == "not a folder"


def test_pages_open_on_the_newest_posterior_session_and_say_why_a_trimmed_copy_shows_nothing(sessions_root, tmp_path):
    from workbench.common import default_session
    root = tmp_path / "s"
    for name in ("a-gail", "b-seairl", "c-digail", "d-gail"):          # written in this order
        shutil.copytree(sessions_root / ("wb-seairl" if "seairl" in name or "digail" in name else "wb-gail"),
                        root / name)
        cfg = json.loads((root / name / "config.json").read_text())
        if "digail" in name:
            cfg.update(algo="digail")
        (root / name / "config.json").write_text(json.dumps(cfg))
        time.sleep(0.02)
        (root / name / "status.json").touch()
    from seairl.io.sessions import list_sessions
    rows = list_sessions(root)
    assert rows[default_session(rows)]["name"] == "b-seairl"          # SEAIRL before DIGAIL, before newer GAIL
    (root / "b-seairl" / "status.json").touch()
    rows = [r for r in list_sessions(root) if r["name"] != "b-seairl"]
    assert rows[default_session(rows)]["name"] == "c-digail"
    rows = [r for r in rows if r["algo"] == "gail"]
    assert rows[default_session(rows)]["name"] == "d-gail"            # no posterior: the newest
    # a results copy without rollouts: the page says so (not "no sessions")
    trimmed = tmp_path / "trimmed"
    shutil.copytree(sessions_root / "wb-seairl", trimmed / "wb-seairl", ignore=shutil.ignore_patterns("rollouts"))
    at = run_page("timeline", trimmed)
    assert any("has no saved rollouts" in i.value and "trimmed" in i.value for i in at.info), [i.value for i in at.info]


def test_bc_and_the_expert_are_reference_lines_on_the_curves_and_bars(sessions_root, demo_dir, tmp_path):
    """BC (no adversarial phase) is a horizontal line at its final evaluation, not a dot at step 0;
    the expert's level (the demonstrations' mean success) is another."""
    import pandas as pd
    root = tmp_path / "refs"
    for name in ("wb-gail", "wb-seairl"):
        shutil.copytree(sessions_root / name, root / name, ignore=shutil.ignore_patterns("cache"))
    Trainer(tiny_config("bc", "ml5", demo_dir, root, session="wb-bc", bc_iters=20, steps=0), progress=False).train()
    e = pd.read_parquet(root / "wb-bc" / "evals.parquet")
    bc = float(e[e.iteration == e.iteration.max()]["success_rate"].mean())
    from seairl.data.demos import load_demos
    meta = load_demos(demo_dir / "ml5_demos.npz").meta
    expert = float(np.mean(meta["episode_success"]))
    for page in ("sessions", "success"):
        at = run_page(page, root)
        fig = figures(at)[0]
        lines = {a["text"].split(" (")[0].split(",")[0]: (sh["y0"], sh["y1"])
                 for sh, a in zip(fig["layout"]["shapes"], fig["layout"]["annotations"])}
        assert lines["BC"] == pytest.approx((bc, bc)), (page, lines)
        assert lines["expert"] == pytest.approx((expert, expert)), (page, lines)
        if page == "sessions":             # BC is not a curve any more
            assert not any(t["name"].startswith("bc") for t in fig["data"]), [t["name"] for t in fig["data"]]


def test_timeline_page(sessions_root):
    at = run_page("timeline", sessions_root)
    fig = figures(at)[0]
    cs = [t for t in fig["data"] if t["name"].startswith("c=")]
    assert cs and sum(len(decode(t["x"])) for t in cs) == 50       # one point per frame of the rollout (tiny_config's horizon)
    strip = figures(at)[1]                                           # the expert's c above its true phases
    rows = {t["y"][0] if isinstance(t["y"], list) else decode(t["y"])[0] for t in strip["data"]}
    assert rows == {"c (posterior)", "true phase"} and "expert's first demonstration" in strip["layout"]["title"]["text"]


def _get(url):
    import urllib.request
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status


def test_timeline_buttons_open_viser_and_rerun(sessions_root):
    at = run_page("timeline", sessions_root)
    assert at.selectbox(key="timeline_session").value == "wb-seairl"   # the default: newest with a posterior
    at.selectbox(key="timeline_session").set_value("wb-gail").run()
    at.selectbox(key="timeline_session").set_value("wb-seairl").run()
    at.button(key="open_viser").click().run()
    at.button(key="open_rerun").click().run()
    try:
        assert not at.error, [e.value for e in at.error]
        for key in ("viser_url", "rerun_url"):
            url = at.session_state[key]
            assert url.startswith("http://127.0.0.1:") and _get(url) == 200, key
        copy = at.session_state["rerun_proc"]["cleanup"][0]
        assert copy.is_file() and "seairl-rerun" in str(copy)      # the served copy, not the session's file
    finally:
        from workbench.common import stop_background
        for k in ("viser_proc", "rerun_proc"):
            if k in at.session_state:
                stop_background(at.session_state[k]["proc"], at.session_state[k].get("cleanup", ()))
    assert not copy.exists(), "the temporary recording copy outlived its viewer"
    # nothing it started is left running (rerun's launcher starts the real binary as a child)
    import subprocess as sp
    left = sp.run(["pgrep", "-f", f"--web-viewer-port {url.split(':')[2].split('?')[0]}"], capture_output=True, text=True)
    assert left.stdout.strip() == "", "the Rerun web viewer is still running"


def test_compare_page(sessions_root):
    at = run_page("compare", sessions_root)
    assert len(figures(at)) == 4
    assert any("B − A" in df.value.columns for df in at.dataframe)


def test_empty_corrupt_and_running(sessions_root, tmp_path):
    at = run_page("sessions", tmp_path / "nothing-here")
    assert any("No sessions" in i.value for i in at.info)
    root = tmp_path / "mixed"
    shutil.copytree(sessions_root / "wb-seairl", root / "good")
    shutil.copytree(sessions_root / "wb-gail", root / "broken")
    shutil.copytree(sessions_root / "wb-gail", root / "live")
    (root / "broken" / "config.json").write_text("{ not json")
    st = json.loads((root / "live" / "status.json").read_text())
    st.update(state="running", pid=os.getpid())
    (root / "live" / "status.json").write_text(json.dumps(st))
    from seairl.io.sessions import FolderLock
    lock = FolderLock(root / "live").acquire()          # a live writer holds the session's lock
    try:
        at = run_page("sessions", root)
    finally:
        lock.release()
    assert any("broken" in w.value and "cannot be read" in w.value for w in at.warning)
    assert any("live" in i.value and "still training" in i.value for i in at.info)
    for page in PAGES[1:]:
        at = run_page(page, root, timeout=180)
        assert any("broken" in w.value for w in at.warning)


@needs_chromium
def test_every_page_in_headless_chromium(sessions_root, tmp_path):
    from playwright.sync_api import sync_playwright
    port = free_port()
    env = {**os.environ, "SEAIRL_SESSIONS_DIR": str(sessions_root)}
    proc = subprocess.Popen([sys.executable, "-m", "streamlit", "run", "workbench/app.py", "--server.headless", "true",
                             "--server.address", "127.0.0.1", "--server.port", str(port),
                             "--browser.gatherUsageStats", "false"], env=env,
                            cwd=Path(__file__).resolve().parent.parent, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    ARTIFACTS.mkdir(exist_ok=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.5)
        with sync_playwright() as p:
            page = chromium_page(p, 1400, 1000, webgl=False)    # a fresh temporary profile
            for name in PAGES:
                url = f"http://127.0.0.1:{port}/" + ("" if name == "sessions" else name)
                page.goto(url)
                page.wait_for_selector(".js-plotly-plot", timeout=120_000)
                if name == "reward":        # the reward check's ladder is the third chart
                    page.wait_for_function("document.querySelectorAll('.js-plotly-plot').length >= 3", timeout=120_000)
                    assert page.get_by_text("Behaviour ladder").count() >= 1
                page.wait_for_timeout(1500)
                assert page.locator('[data-testid="stException"]').count() == 0, name
                page.screenshot(path=str(ARTIFACTS / f"workbench-{name}.png"), full_page=True)
            page.context.browser.close()
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


@needs_chromium
def test_chart_floor_times_chart_libraries_in_headless_chromium(tmp_path):
    """python experiments/chart_floor.py: a real Streamlit server and browser; each kind's element is drawn
    (a wait on it times out otherwise), both ways of loading are timed, the table compares with plotly's row."""
    main = load_experiment("chart_floor").main
    out = tmp_path / "chart_floor.json"
    main(out, repeats=1, kinds=("plotly", "vega"))
    pages = json.loads(out.read_text())["pages"]
    assert set(pages) == {"plotly", "vega"}
    for r in pages.values():
        assert len(r["empty_cache_s"]) == 1 and len(r["new_tab_s"]) == 1, r
        assert all(0 < t < 120 for t in r["empty_cache_s"] + r["new_tab_s"]), r
    md = out.with_suffix(".md").read_text()
    assert "| one st.plotly_chart, 3 points (what the workbench uses) |" in md and "| 1.00 |" in md
    assert "| one st.line_chart (Vega-Lite), 3 points |" in md
    with pytest.raises(SystemExit, match="--kinds: 'bokeh' is unknown"):
        main(out, repeats=1, kinds=("bokeh",))


def test_bench_verdict_reads_the_click_and_the_new_tab_against_this_runs_floor():
    """Issue 54's measures: (a) the worst sidebar click < 2 s; (b) the worst new tab within 0.5 s of the floor
    page's new tab of the same run (not of an earlier one)."""
    from seairl.bench.workbench import verdict
    page = lambda tab, click: {"warm_median_s": tab, "navigate_median_s": click}      # noqa: E731
    res = {"floor": {"pages": {"floor-page": page(3.0, 0.3)}},
           "folders": {"A": {"pages": {"sessions": page(3.4, 1.9), "grid": page(3.6, 0.5)}},
                       "B": {"pages": {"compare": page(4.1, 0.6)}}}}
    v = verdict(res, 2.0)
    assert v["a_met"] and v["a_worst_click_s"] == 1.9 and v["a_worst_click_page"] == "A: sessions"
    assert not v["b_met"] and v["b_worst_new_tab_page"] == "B: compare" and abs(v["b_gap_s"] - 1.1) < 1e-9
    assert v["b_pages_missed"] == ["A: grid", "B: compare"]
    res["floor"]["pages"]["floor-page"]["warm_median_s"] = 3.7
    assert verdict(res, 2.0)["b_met"] and verdict(res, 1.5)["a_met"] is False
    assert verdict({"folders": res["folders"]}, 2.0) is None         # no floor measured: no verdict


@pytest.mark.slow
@needs_chromium
def test_bench_workbench_times_pages_in_headless_chromium(sessions_root, tmp_path):
    """`seairl bench workbench` (seairl.bench.workbench): real server, real browser, results files."""
    from seairl.bench.workbench import main
    out = tmp_path / "workbench_load.json"
    long = tmp_path / "long"
    res = main(out, [sessions_root], repeats=1, pages=("sessions",), long_steps=20 * 2048, scratch=long,
               floor=("floor-page",))
    saved = json.loads(out.read_text())["folders"]
    floor = json.loads(out.read_text())["floor"]["pages"]
    assert set(floor) == {"floor-page"} and floor["floor-page"]["drawn"] == "1 charts", floor
    for r in floor.values():
        assert all(0 < t < 120 for t in r["loads_s"] + r["warm_s"] + r["navigate_s"]), r
    assert set(saved) == {str(sessions_root), str(long)} and res["folders"][str(sessions_root)]["sessions"] == 2
    for folder in saved.values():
        for name, r in folder["pages"].items():
            assert set(folder["pages"]) == {"sessions"}
            assert len(r["loads_s"]) == 1 and all(0 < t < 120 for t in r["loads_s"]), (name, r)
            assert len(r["navigate_s"]) == 1 and all(0 < t < 120 for t in r["navigate_s"]), (name, r)
            assert len(r["warm_s"]) == 1 and all(0 < t < 120 for t in r["warm_s"]), (name, r)
            assert r["drawn"].endswith("charts"), (name, r)          # the charts were drawn, not an error
    v = json.loads(out.read_text())["verdict"]       # issue 54's (a) and (b), against the floor of this run
    assert v["floor_new_tab_s"] == floor["floor-page"]["warm_median_s"]
    worst = max(r["warm_median_s"] for f in saved.values() for r in f["pages"].values())
    assert v["b_worst_new_tab_s"] == worst and abs(v["b_gap_s"] - (worst - v["floor_new_tab_s"])) < 1e-9
    assert v["b_met"] == (v["b_gap_s"] <= 0.5) and v["a_met"] == (v["a_worst_click_s"] < 2.0)
    md = out.with_suffix(".md").read_text()
    assert "## The two measures (issue 54)" in md and "new tab − floor (s)" in md
    # the long session reads as a finished run of that length, written by the real writer
    from seairl.io.sessions import list_analysis, read_table, session_status
    (root,) = [p for p in long.iterdir() if (p / "config.json").exists()]
    st = session_status(root)
    assert st["state"] == "finished" and st["env_steps"] == 20 * 2048 and st["steps"] == 20 * 2048
    assert list(read_table(root, "metrics")["iteration"]) == list(range(20))
    assert list_analysis(root) == [0, 10, 19]
    md = out.with_suffix(".md").read_text()
    assert "| Sessions & learning curves |" in md and "sidebar click" in md
    assert "new tab: median" in md and "| Floor: chart page (st.title + sidebar" in md


GRID = Path(__file__).resolve().parent.parent / "docs" / "results" / "data" / "small-recipe0"


def test_grid_page_shows_the_reports_tables_and_opens_a_session_elsewhere():
    """The Grid page on the committed 75-session grid: Tables I-II and start/peak/end are exactly
    `seairl report`'s for the same folder; a selected session opens on the other pages."""
    from seairl.analysis.report import read_grid, start_end_table, start_peak_end, table_i, table_ii
    from seairl.core.config import ALL_ALGOS
    _, df = read_grid(GRID)
    algos = [a for a in ALL_ALGOS if a in set(df.algo)]
    at = run_page("grid", GRID)
    md = [m.value for m in at.markdown]
    for want in (table_i(df, algos), table_ii(df, algos), start_end_table(df, algos)):
        assert want in md
    assert "| SEAIRL |" in table_ii(df, algos) and "(n=3)" in table_ii(df, algos)
    (tab,) = [d.value for d in at.dataframe]
    spe = start_peak_end(df)
    assert len(tab) == len(spe) == 75
    row = tab.index[tab["session"] == "seairl-mt10-s1"][0]
    at.session_state["grid_sessions"] = {"selection": {"rows": [int(row)], "columns": [], "cells": []}}
    at.run()
    assert any("**seairl-mt10-s1**" in m.value for m in at.markdown)
    at.switch_page("views/reward.py")
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.selectbox(key="reward_session").value == "seairl-mt10-s1"


PAIRED_GRID = GRID.parent / "small-paired"


def test_grid_page_shows_the_paired_start_end_table_of_a_grid_that_has_it():
    """The committed grid with the paired start/end evaluation (2026-12-21): the Grid page shows the report's
    paired table; a grid from before it (no start_score) has no such table, and no error."""
    from seairl.analysis.report import paired_start_end_table, read_grid
    from seairl.core.config import ALL_ALGOS
    _, df = read_grid(PAIRED_GRID)
    algos = [a for a in ALL_ALGOS if a in set(df.algo)]
    want = paired_start_end_table(df, algos)
    assert want is not None and re.search(r"^\| SEAIRL \| walker \| 50 \| ", want, re.M)
    at = run_page("grid", PAIRED_GRID)
    assert not at.exception, [e.value for e in at.exception]
    assert want in [m.value for m in at.markdown]
    assert any("at least 50 per suite" in c.value for c in at.caption)
    _, old = read_grid(GRID)
    assert paired_start_end_table(old, algos) is None
    at = run_page("grid", GRID)
    assert not at.exception and not any(h.value.startswith("Start and end on the final") for h in at.subheader)


@contextmanager
def _browser_on(root, width: int = 1600, height: int = 1400, scale: float = 1.0):
    """A workbench server on ``root`` (seairl.bench.workbench's starter) and a headless-Chromium page
    with software WebGL (the 3-D viewers) of ``width`` × ``height`` CSS pixels at device pixel ratio ``scale``;
    both stopped on exit."""
    from playwright.sync_api import sync_playwright
    from seairl.bench.workbench import start_server
    port = free_port()
    proc = start_server(root, port)
    try:
        with sync_playwright() as p:
            page = chromium_page(p, width, height, scale=scale)
            yield page, port
            page.context.browser.close()
    finally:
        os.killpg(proc.pid, 15)
        proc.wait(20)


def _rgb(png: bytes) -> np.ndarray:
    import io
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(float)


def _is_nonblank(img: np.ndarray) -> bool:
    return bool(img.std() > 10 and len(np.unique(img.reshape(-1, 3).astype(int) // 16, axis=0)) > 20)


def _poll(take, done, seconds: float, what: str | None):
    """``take()`` every second until ``done(result)`` or ``seconds`` have passed; returns the last result (the
    caller's assertions then say what is wrong), or fails with ``what`` if given. Software WebGL under load takes
    from under a second (idle) to tens of seconds to draw a new frame."""
    deadline = time.time() + seconds
    while True:
        got = take()
        ok = done(got)                  # once: ``done`` may keep state (the settled check compares with its last look)
        if ok or time.time() > deadline:
            assert what is None or ok, f"{what} after {seconds} s"
            return got
        time.sleep(1.0)


@pytest.mark.slow
@needs_chromium
def test_compare_page_embeds_both_rollouts_stepped_by_one_slider(sessions_root):
    """Compare: the two checkpoints' 3-D rollouts side by side in the page (two viser iframes of one
    `seairl view --compare` process); A's frame slider moves both; leaving the page stops it.
    A 1000 × 800 page (viser's panels then sit in the lower half of its canvas; the looks compare the upper 45 %): software WebGL draws every frame of
    both canvases on the CPU, and at 1600 × 1400 the four canvas screenshots took 40 of the test's 160 s
    beside three training runs (1000 × 800: 9 of 72 s). At device pixel ratio 0.5 (a quarter of the pixels, the
    same layout) and with the views polled until settled instead of fixed waits of 6 s and 4 s: 54-68 s against
    76 s alone and idle (settled = two equal looks then; three now); beside one core of synthetic load 92 s
    against 177 s, one run each (2026-12-24). A look is one clipped page screenshot after one script call
    (:func:`_two_views`), not two element screenshots each after Playwright's scroll and box calls: every such
    call waits for a renderer busy drawing both canvases, 25 s a look under load; beside one core of synthetic
    load 95 s against 196-239 s (three runs), idle 57 s against 60 s (2026-12-25, late)."""
    with _browser_on(sessions_root, 1000, 800, scale=0.5) as (page, port):
        page.goto(f"http://127.0.0.1:{port}/compare")
        page.get_by_role("button", name="Show both rollouts in 3-D").click(timeout=120_000)
        # a fresh tab opened at a page's URL runs the app (its navigation), not the page's script alone
        assert page.locator("[data-testid='stSidebarNav'] a", has_text="Compare checkpoints").count() == 1
        page.wait_for_selector("iframe[title='st.iframe']", timeout=120_000)
        page.wait_for_function("document.querySelectorAll(\"iframe[title='st.iframe']\").length == 2",
                               timeout=120_000)
        page.wait_for_selector("[data-testid='stApp'][data-test-script-state='notRunning']", timeout=120_000)
        frames = page.locator("iframe[title='st.iframe']")
        for i in range(2):       # (no scrolling: the page may still be laying out; screenshots scroll)
            frames.nth(i).content_frame.locator("canvas").first.wait_for(timeout=90_000)
        # each look compares the views' upper 45 %, the 3-D scene above viser's panel in this 1000 × 800 layout
        # (viser's canvas fills its iframe under the panel; A's slider handle, in A's panel, moves with the key)
        boxes = page.evaluate(_SCROLL_TO_VIEWS)
        inside = [{"x": 0, "y": 0, "width": b["width"], "height": 0.45 * b["height"]} for b in boxes]
        shots = lambda: _two_views(page, inside)  # noqa: E731
        # settled: both views drawn and unchanged over the last three looks (a view still loading meshes would
        # differ from its next frame without the slider, which would make the check below vacuous)
        looks = []

        def settled(imgs):
            looks.append(list(imgs))
            return len(looks) >= 3 and all(_is_nonblank(a) and np.abs(a - b).mean() <= 0.5 and np.abs(b - c).mean() <= 0.5
                                           for a, b, c in zip(*looks[-3:]))
        before = _poll(shots, settled, 120, "3-D views that are blank or never settle")
        assert all(_is_nonblank(x) for x in before), "a blank 3-D view"
        slider = frames.nth(0).content_frame.get_by_role("slider").first
        slider.press("End")                              # (focuses it first) the last frame of the rollout
        moved = lambda imgs: all(np.abs(a - b).mean() > 0.5 for a, b in zip(imgs, before))  # noqa: E731
        after = _poll(shots, moved, 60, None)
        for side, b, a in zip("AB", before, after):
            assert _is_nonblank(a) and np.abs(a - b).mean() > 0.5, f"{side}'s view did not move with A's slider"
        page.screenshot(path=str(ARTIFACTS / "workbench-compare-3d.png"), full_page=True)
        # leaving the page stops the viewer process
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_selector("[data-testid='stApp'][data-test-script-state='notRunning']", timeout=60_000)
    out = subprocess.run(["pgrep", "-f", f"seairl.cli view {sessions_root}"], capture_output=True, text=True)
    assert not out.stdout.strip(), f"the compare viewer still runs: {out.stdout}"


# scrolls the two embedded views into the viewport and returns their boxes (CSS pixels, relative to the viewport):
# one round trip, where each of Playwright's element calls waits for a renderer busy drawing WebGL (~5 s under load)
_SCROLL_TO_VIEWS = """() => {
    const views = [...document.querySelectorAll("iframe[title='st.iframe']")].slice(0, 2);
    views[0].scrollIntoView({block: "center"});
    return views.map(v => { const r = v.getBoundingClientRect(); return {x: r.x, y: r.y, width: r.width, height: r.height}; });
}"""


def _two_views(page, inside: list[dict]) -> list[np.ndarray]:
    """The region ``inside[i]`` (a box relative to the i-th embedded view's, CSS pixels) of each of the two views, as
    RGB images cut from one screenshot of the page around both: software WebGL draws the whole page for every
    capture, so one capture costs what each of two element screenshots did (see the Compare test's docstring)."""
    views = page.evaluate(_SCROLL_TO_VIEWS)
    regions = [{"x": v["x"] + r["x"], "y": v["y"] + r["y"], "width": min(r["width"], v["width"] - r["x"]),
                "height": min(r["height"], v["height"] - r["y"])} for v, r in zip(views, inside)]
    x0, y0 = min(b["x"] for b in regions), min(b["y"] for b in regions)
    x1, y1 = max(b["x"] + b["width"] for b in regions), max(b["y"] + b["height"] for b in regions)
    view = page.viewport_size
    assert x0 >= 0 and y0 >= 0 and x1 <= view["width"] and y1 <= view["height"], f"the views {regions} do not fit in {view}"
    img = _rgb(page.screenshot(clip={"x": x0, "y": y0, "width": x1 - x0, "height": y1 - y0}, timeout=120_000))
    scale = img.shape[1] / (x1 - x0)                   # image pixels per CSS pixel (the device pixel ratio)
    out = []
    px = lambda v: int(round(v * scale))  # noqa: E731
    for b in regions:                                  # (start and end rounded alike: never past the image's edge)
        cut = img[px(b["y"] - y0):px(b["y"] + b["height"] - y0), px(b["x"] - x0):px(b["x"] + b["width"] - x0)]
        assert all(abs(n - px(d)) <= 1 for n, d in zip(cut.shape, (b["height"], b["width"]))), (cut.shape, b)
        out.append(cut)
    return out


def _rerun_canvas_drawn(frame) -> None:
    """Waits until the Rerun web viewer in ``frame`` (a page or an iframe's content) shows its canvas: its
    wasm downloaded, compiled and started. Under load this took > 90 s (CI's machine, 92dbda6: the canvas still
    hidden at 90 s), so 240 s; a timeout reports what the viewer's page says (loading, or an error)."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    try:
        frame.locator("canvas").first.wait_for(timeout=240_000)
    except PlaywrightTimeout:
        text = frame.locator("body").inner_text(timeout=10_000)[:500]
        raise AssertionError(f"the Rerun viewer drew no canvas in 240 s; its page says: {text!r}") from None


@pytest.mark.slow
@needs_chromium
def test_timeline_page_embeds_the_rerun_viewer_framed_on_the_robot(sessions_root):
    """Latent timeline: the session's Rerun recording served on demand (the copy trimmed to the chosen rollout and
    the training curves, ``rerun --serve-web``) and embedded in the page: the web viewer's iframe loads, draws its
    canvas, and every strip of it comes to show data (:func:`strips_without_data`; the blueprint before issue 54
    left the right quarter's three plots empty). Its default blueprint (:func:`seairl.io.recording.default_blueprint`,
    the one the training recording carries too) frames the 3-D view on the workspace, not on MuJoCo's 8 m floor
    plane: the Sawyer arm's red covers > 1 % of the view (measured: 2.8 % in this 1140 x 640 iframe, 6.0 % on a
    1400 x 900 page of the whole recording, 0.16 % there with the blueprint framed on the floor). One browser test
    for both (each loads the viewer's wasm: 80-200 s under software WebGL)."""
    with _browser_on(sessions_root) as (page, port):
        page.goto(f"http://127.0.0.1:{port}/timeline")
        page.get_by_role("button", name="Serve the Rerun web viewer").click(timeout=120_000)
        assert page.locator("[data-testid='stSidebarNav'] a", has_text="Latent timeline").count() == 1
        page.get_by_role("heading", name="Rerun recording").wait_for(timeout=120_000)
        page.wait_for_selector("[data-testid='stApp'][data-test-script-state='notRunning']", timeout=120_000)
        frame = page.locator("iframe[title='st.iframe']").last
        _rerun_canvas_drawn(frame.content_frame)
        src = frame.get_attribute("src")
        assert src.startswith("http://127.0.0.1:")
        deadline, empty, fraction = time.time() + 300, None, 0.0
        while time.time() < deadline and (empty != [] or fraction <= 0.01):   # under load: 45-100 s
            page.wait_for_timeout(2000)                                      # (docs/results/rerun_viewer_load*)
            png = frame.screenshot(timeout=180_000)
            empty, fraction = strips_without_data(png), _sawyer_fraction(png)
        ARTIFACTS.mkdir(exist_ok=True)
        (ARTIFACTS / "rerun-recording-default-blueprint.png").write_bytes(png)
        page.screenshot(path=str(ARTIFACTS / "workbench-timeline-rerun.png"), full_page=True, timeout=180_000)
        assert empty == [], f"strips {empty} of 6 across the embedded viewer draw no data"
        assert fraction > 0.01, f"the robot covers {fraction:.2%} of the 3-D view (framed on the floor?)"


SEPARATOR_RGB = np.array([223, 223, 223])    # the Rerun viewer's (light theme) 1-px line between views


def _view_box(img: np.ndarray, seed: tuple[int, int], win: int = 80) -> tuple[int, int, int, int]:
    """(top, bottom, left, right) of the Rerun view around pixel ``seed`` (y, x): the nearest rows and
    columns that are the viewer's separator line over most of a ``2 win``-pixel window."""
    sep = np.abs(img - SEPARATOR_RGB).max(-1) <= 3
    y, x = seed
    colf, rowf = sep[max(y - win, 0):y + win].mean(0), sep[:, max(x - win, 0):x + win].mean(1)
    right = next((c for c in range(x, sep.shape[1]) if colf[c] > 0.9), sep.shape[1])
    left = next((c for c in range(x, -1, -1) if colf[c] > 0.9), -1) + 1
    bottom = next((r for r in range(y, sep.shape[0]) if rowf[r] > 0.9), sep.shape[0])
    top = next((r for r in range(y, -1, -1) if rowf[r] > 0.9), -1) + 1
    return top, bottom, left, right


def _sawyer_fraction(png: bytes) -> float:
    """Fraction of the 3-D view (the top-left view of the Rerun viewer, its title bar left out) drawn in
    the Sawyer arm's red (R above G and B by more than 40)."""
    import io
    from PIL import Image
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    top, bottom, left, right = _view_box(img, seed=(200, 300))
    v = img[top + 30:bottom, left:right]
    return float(((v[..., 0] - v[..., 1] > 40) & (v[..., 0] - v[..., 2] > 40)).mean())


@needs_chromium
def test_a_viewer_whose_browser_disconnects_stops_within_the_idle_limit(sessions_root, monkeypatch):
    """The viser viewer the Latent timeline page starts, with the watchdog the page starts beside it
    (:func:`workbench.common.start_watchdog`): kept while a browser shows it, gone within the idle limit once the
    browser is closed."""
    from playwright.sync_api import sync_playwright
    from workbench.common import start_watchdog
    idle = 8
    monkeypatch.setenv("SEAIRL_VIEWER_IDLE_S", str(idle))
    proc = subprocess.Popen([sys.executable, "-m", "seairl.cli", "view", str(sessions_root / "wb-seairl"),
                             "--scenario", "door-unlock-v3"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        url, t0 = None, time.time()
        while url is None and time.time() - t0 < 180:
            m = re.search(r"viser viewer: (http://\S+)", proc.stdout.readline())
            url = m.group(1) if m else None
        assert url, "the viewer printed no URL"
        watchdog = start_watchdog(proc, [url])
        with sync_playwright() as p:
            page = chromium_page(p, 1000, 800)
            page.goto(url)
            page.wait_for_selector("canvas", timeout=120_000)
            time.sleep(idle + 6)                                 # past the limit, a browser connected all along
            assert proc.poll() is None, "the viewer stopped while a browser showed it"
            page.context.browser.close()
        t0 = time.time()
        proc.wait(idle + 20)
        assert time.time() - t0 <= idle + 20
        watchdog.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)


def test_the_sidebar_picks_a_committed_results_folder_and_every_page_reads_it(sessions_root):
    """The sidebar's folder picker lists the user's sessions folder and every committed results folder
    (docs/results/data/<grid>/); choosing one changes what every page reads, and the URL keeps it."""
    from streamlit.testing.v1 import AppTest
    from workbench.common import RESULTS_DATA
    os.environ["SEAIRL_SESSIONS_DIR"] = str(sessions_root)
    results = RESULTS_DATA / "small-fetch160k"
    ours = {p.name for p in sessions_root.iterdir() if (p / "config.json").is_file()}
    theirs = {p.name for p in results.iterdir() if (p / "config.json").is_file()}
    at = AppTest.from_file(str(Path(__file__).resolve().parent.parent / "workbench" / "app.py"), default_timeout=180)
    at.run()
    pick = at.sidebar.selectbox(key="folder_pick")
    label = next(o for o in pick.options if o.startswith("small-fetch160k — committed results"))
    assert pick.value.endswith("(your sessions)") and f"{len(theirs)} sessions" in label
    pick.set_value(label).run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.query_params["folder"] in ([str(results)], [os.path.relpath(results)], str(results), os.path.relpath(results))
    for page, key in (("reward", "reward_session"), ("clusters", "clusters_session"), ("timeline", "timeline_session"),
                      ("compare", "cmp_session_A")):
        at.switch_page(f"views/{page}.py").run()
        assert not at.exception, (page, [e.value for e in at.exception])
        sel = [s for s in at.selectbox if s.key == key]
        if sel:                                   # the page found sessions it can show in the results folder
            assert set(sel[0].options) <= theirs and not set(sel[0].options) & ours, page
        else:                                     # trimmed copies: the page says so instead
            assert at.info, page
    at.switch_page("views/sessions.py").run()
    assert not at.exception
    shown = " ".join(str(d.value.to_string()) for d in at.dataframe) + " ".join(m.value for m in at.markdown)
    assert any(n in shown for n in theirs) and not any(n in shown for n in ours), "the Sessions page still reads sessions/"
