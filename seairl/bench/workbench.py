"""How long each workbench page takes to draw, in headless Chromium (issue 17).

    seairl bench workbench [--folders docs/results/data/small-recipe0 ...] [--repeats 3]

For every sessions folder: one ``streamlit run workbench/app.py`` server (127.0.0.1, a free
port, stopped at the end) and one headless Chromium (Debian's ``chromium``, driven by
playwright; nothing is downloaded). Each page is opened ``repeats`` times three ways: in a fresh
browser profile (an empty cache: a first visit), in a new tab of one browser that has the app's
JavaScript cached (a user opening another tab), and by a click in the sidebar of an open tab. A
load is timed from ``goto`` (or the click) until Streamlit reports the script finished (the app's
``data-test-script-state``) with the page's content drawn (its plotly charts, its tables, or a
message where the page has nothing to draw). A folder holding one session of 1M environment
steps is timed too (:func:`long_session`), and first of all the framework's floor: a Streamlit app
with the element kinds of our pages and no data read (:data:`FLOOR_APP`), timed the same way.
The first load of a page pays for what is then cached (the server's ``st.cache_data``
and the t-SNE cache in the session), so the JSON keeps every load and the table shows the first
one beside the median. The workbench is run as a subprocess, never imported (the core does not
import the workbench).
"""
from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

# page -> (its title in the sidebar navigation, its st.title)
PAGES = {"sessions": ("Sessions & learning curves", "Sessions & learning curves"),
         "success": ("Success per scenario", "Success per scenario"),
         "reward": ("Reward normalization per sub-task", "Reward normalization per sub-task"),
         "clusters": ("Sub-task clusters (t-SNE)", "Sub-task clusters"),
         "timeline": ("Latent timeline", "Latent timeline"),
         "compare": ("Compare checkpoints", "Compare checkpoints"),
         "transfer": ("Reward transfer", "Reward transfer (ML5)"),
         "grid": ("Reproduction grid", "Reproduction grid")}
REPO = Path(__file__).resolve().parents[2]
# a page is drawn when Streamlit is idle (IDLE) and one of these is on it
DRAWN = (".js-plotly-plot, [data-testid='stAlert'], [data-testid='stException'], "
         "[data-testid='stMarkdownContainer'] table")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _chromium() -> str:
    path = shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(path).exists():
        raise SystemExit("error: seairl bench workbench needs Debian's chromium (apt-get install -y chromium)")
    return path


CHROMIUM_ARGS = ("--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-sync",
                 "--disable-background-networking", "--disable-component-update")
SOFTWARE_WEBGL_ARGS = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader")   # the 3-D viewers, no GPU


def launch_chromium(playwright, webgl: bool = False):
    """Debian's headless Chromium, offline and quiet (no sync, updates or background fetches); with
    ``webgl`` software WebGL (SwiftShader) for the Rerun and viser viewers. Playwright gives every
    launch a fresh temporary profile."""
    return playwright.chromium.launch(executable_path=_chromium(), headless=True,
                                      args=[*CHROMIUM_ARGS, *(SOFTWARE_WEBGL_ARGS if webgl else ())])


@contextlib.contextmanager
def rerun_web(rrd: Path):
    """``rerun --serve-web`` of ``rrd`` on 127.0.0.1 (free ports), yielding the viewer's address; the server's
    process group is stopped at exit."""
    import re
    rerun = str(Path(sys.executable).with_name("rerun"))
    proc = subprocess.Popen([rerun, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(free_port()),
                             "--port", str(free_port()), str(rrd)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        url = None
        for line in proc.stdout:
            m = re.search(r"connect at (http://\S+)", line)
            if m:
                url = m.group(1)
                break
        if not url:
            raise RuntimeError(f"rerun --serve-web {rrd} printed no address")
        yield url
    finally:
        os.killpg(proc.pid, 15)
        proc.wait(20)


def strips_without_data(png: bytes, n: int = 6) -> list[int]:
    """The vertical strips (``n`` across a screenshot of the Rerun web viewer) in which nothing coloured is drawn
    between the tab bar and the time panel: a view with no data is grey (its grid, axes and title), a plotted line
    or the robot is not. Measured on the default blueprint (1400x900): 0.3–15 % coloured pixels per strip; the
    blueprint before issue 54's change had the training curves (``iteration`` timeline) in the right quarter,
    empty on ``frame``."""
    import io

    import numpy as np
    from PIL import Image
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    H, W = img.shape[:2]
    band = img[int(0.07 * H):int(0.8 * H)]
    coloured = band.max(-1) - band.min(-1) > 60
    return [k for k in range(n) if coloured[:, k * W // n:(k + 1) * W // n].mean() < 1e-3]


def start_server(folder: Path | None, port: int, app: Path | None = None) -> subprocess.Popen:
    """``streamlit run workbench/app.py`` (or ``app``) on 127.0.0.1:``port`` for ``folder``, returned once
    it listens (its own process group: stop it with :func:`stop_server`)."""
    app = app or REPO / "workbench" / "app.py"
    if not app.exists():
        raise SystemExit(f"error: {app} not found (run the benchmark from a checkout of the repository)")
    env = {**os.environ, **({"SEAIRL_SESSIONS_DIR": str(folder.absolute())} if folder is not None else {})}
    proc = subprocess.Popen([sys.executable, "-m", "streamlit", "run", str(app), "--server.headless", "true",
                             "--server.address", "127.0.0.1", "--server.port", str(port),
                             "--browser.gatherUsageStats", "false"], env=env, cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return proc
        except OSError:
            if proc.poll() is not None:
                raise SystemExit(f"error: the workbench server exited ({proc.returncode}) before it listened")
            time.sleep(0.3)
    proc.kill()
    raise SystemExit("error: the workbench server did not listen within 60 s")


def machine() -> dict:
    """What a browser benchmark's results file says about the machine it ran on."""
    return {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()}


def stop_server(proc: subprocess.Popen) -> None:
    """Stop a server of :func:`start_server` (its process group): SIGTERM, SIGKILL after 10 s."""
    os.killpg(proc.pid, 15)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)


# The framework's floor: a Streamlit app with the element kinds of the workbench's pages and no data
# read at all, timed the same way. What it takes is what Streamlit and plotly's JavaScript cost on this
# machine, which no page of ours can go below.
FLOOR_APP = '''"""Streamlit's floor for the workbench's pages (seairl.bench.workbench): no data is read."""
import pandas as pd
import plotly.graph_objects as go
import streamlit as st

st.set_page_config(page_title="floor", layout="wide")


def text():
    st.title("Floor: a title and a table")
    st.markdown("| a | b |\\n|---|---|\\n| 1 | 2 |")


def chart():
    st.title("Floor: a title and one chart")
    st.plotly_chart(go.Figure(go.Scatter(x=[0, 1, 2], y=[0, 1, 0])), width="stretch")


def page():
    st.title("Floor: a chart page")
    st.sidebar.selectbox("Sessions folder", ["sessions (your sessions)", "a results folder"])
    st.selectbox("Session", ["a", "b"])
    st.plotly_chart(go.Figure(go.Scatter(x=[0, 1, 2], y=[0, 1, 0])), width="stretch")
    st.dataframe(pd.DataFrame({"a": [1, 2], "b": [3, 4]}), hide_index=True)


st.navigation([st.Page(text, title="Floor: text", url_path="floor-text", default=True),
               st.Page(chart, title="Floor: one chart", url_path="floor-chart"),
               st.Page(page, title="Floor: chart page", url_path="floor-page")]).run()
'''
# page -> (its title in the sidebar navigation, its st.title); the first is the app's default page
FLOOR_PAGES = {"floor-text": ("Floor: text", "Floor: a title and a table"),
               "floor-chart": ("Floor: one chart", "Floor: a title and one chart"),
               "floor-page": ("Floor: chart page", "Floor: a chart page")}
FLOOR_WHAT = {"floor-text": "st.title + a Markdown table",
              "floor-chart": "st.title + one st.plotly_chart (3 points)",
              "floor-page": "st.title + sidebar text input + select box + one st.plotly_chart + one st.dataframe "
                            "(the element kinds of a chart page)"}


IDLE = "[data-testid='stApp'][data-test-script-state='notRunning']"
SETTLE_S = 1.5      # no new chart for this long (and the script idle): the page is drawn


def _wait_drawn(page, t0: float, timeout_s: float, title: str | None = None) -> tuple[float, str]:
    """Wait until the page (its ``title`` heading, when given) is drawn, the script idle and the
    number of drawn charts unchanged for ``SETTLE_S``; seconds from ``t0`` to the last change, and
    what was drawn."""
    if title is not None:
        page.locator("h1", has_text=title).first.wait_for(timeout=timeout_s * 1000)
    page.wait_for_selector(IDLE, timeout=timeout_s * 1000)
    page.wait_for_selector(DRAWN, timeout=timeout_s * 1000)
    dt = time.perf_counter() - t0
    # plotly's code is a lazily loaded chunk: a chart is drawn some time after the script finished.
    # Its time is when the number of drawn charts last changed, once it has held for SETTLE_S.
    n, held = page.locator(".js-plotly-plot").count(), 0.0
    while held < SETTLE_S:
        page.wait_for_timeout(100)
        m = page.locator(".js-plotly-plot").count()
        if m != n or not page.locator(IDLE).count():
            n, held, dt = m, 0.0, time.perf_counter() - t0
        else:
            held += 0.1
        if time.perf_counter() - t0 > timeout_s:
            raise TimeoutError(f"page still drawing after {timeout_s:.0f} s")
    if page.locator("[data-testid='stException']").count():
        return dt, "exception"
    if n:
        return dt, f"{n} charts"
    n = page.locator("[data-testid='stMarkdownContainer'] table").count()
    return dt, f"{n} tables" if n else "message"


def time_load(page, url: str, timeout_s: float = 180.0) -> tuple[float, str]:
    """A fresh load: seconds from ``goto`` until Streamlit reports the script finished (``stApp``'s
    ``data-test-script-state`` = notRunning) with the page's content drawn and stable."""
    t0 = time.perf_counter()
    page.goto(url)
    return _wait_drawn(page, t0, timeout_s)


def time_navigation(page, nav: str, title: str, timeout_s: float = 180.0) -> tuple[float, str]:
    """What a user meets clicking a page in the sidebar of an open workbench (the JavaScript, plotly
    included, already loaded): seconds from the click on ``nav`` until the page titled ``title`` is
    drawn and idle."""
    link = page.locator("[data-testid='stSidebarNav'] a", has_text=nav).first
    t0 = time.perf_counter()
    link.click()
    return _wait_drawn(page, t0, timeout_s, title)


VIEWPORT = {"width": 1400, "height": 1000}


def measure_folder(folder: Path | None, repeats: int, pages=tuple(PAGES), app: Path | None = None,
                   titles: dict | None = None) -> dict:
    """Every page of ``pages`` timed three ways against one server: ``loads_s``, each load in a
    fresh browser profile (an empty cache: a first visit); ``navigate_s``, a click in the sidebar of
    an open tab; ``warm_s``, each load in a new tab of the browser profile that the clicks ran in
    (its cache holds the app's JavaScript: a user opening another tab)."""
    from playwright.sync_api import sync_playwright

    titles = titles or PAGES
    port = free_port()
    proc = start_server(folder, port, app)
    url = lambda name: f"http://127.0.0.1:{port}/" + ("" if name == next(iter(titles)) else name)  # noqa: E731
    out = {}
    try:
        with sync_playwright() as p:
            browser = launch_chromium(p)
            for name in pages:
                loads, drawn = [], []
                for _ in range(repeats):
                    tab = browser.new_page(viewport=VIEWPORT)          # its own context: an empty cache
                    dt, what = time_load(tab, url(name))
                    tab.close()
                    loads.append(round(dt, 3)); drawn.append(what)
                out[name] = {"loads_s": loads, "first_s": loads[0], "median_s": statistics.median(loads),
                             "drawn": drawn[-1]}
            # one profile for the rest, so its cache is shared: in one open tab, each page reached by a
            # click in the sidebar from the page before it (this fills the cache with every page's code) ...
            ctx = browser.new_context(viewport=VIEWPORT)
            tab = ctx.new_page()
            time_load(tab, url(pages[0]))
            current = pages[0]
            for _ in range(repeats):
                for name in [*pages[1:], pages[0]]:
                    if name == current:         # one page measured: leave it for another first, untimed
                        time_navigation(tab, *next(t for k, t in titles.items() if k != name))
                    dt, _what = time_navigation(tab, *titles[name])
                    out[name].setdefault("navigate_s", []).append(round(dt, 3))
                    current = name
            tab.close()
            # ... then each page loaded in a new tab of that browser
            for name in pages:
                for _ in range(repeats):
                    tab = ctx.new_page()
                    dt, _what = time_load(tab, url(name))
                    tab.close()
                    out[name].setdefault("warm_s", []).append(round(dt, 3))
            ctx.close()
            for name in pages:
                r = out[name]
                r["warm_median_s"] = statistics.median(r["warm_s"])
                r["navigate_median_s"] = statistics.median(r["navigate_s"])
                print(f"  {name:11s} empty cache: first {r['first_s']:5.2f} s, median {r['median_s']:5.2f} s; "
                      f"new tab: median {r['warm_median_s']:5.2f} s; from the sidebar: median "
                      f"{r['navigate_median_s']:5.2f} s  ({r['drawn']})", flush=True)
            browser.close()
    finally:
        stop_server(proc)
    return out


def measure_floor(repeats: int, pages=tuple(FLOOR_PAGES)) -> dict:
    """The pages of :data:`FLOOR_APP` timed as :func:`measure_folder` times ours."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        app = Path(tmp) / "floor.py"
        app.write_text(FLOOR_APP)
        return measure_folder(None, repeats, tuple(pages), app=app, titles=FLOOR_PAGES)


def long_session(folder: Path, env_steps: int = 1_000_000, eval_every: int = 10) -> Path:
    """A session of ``env_steps`` environment steps for the page timings, synthesised with the
    real writer: a tiny real SEAIRL session on two ML5 scenarios is trained (seconds), then its
    metrics and evaluations are extended row by row to ``env_steps`` (the trainer's defaults:
    2,048 steps per iteration) and its analysis / rollout files and checkpoint are written again
    at every ``eval_every``-th iteration, as a run of that length leaves them. The numbers repeat
    the tiny run's; only the sizes are a long run's. Returns the session's folder."""
    import numpy as np
    import pandas as pd

    from seairl.core.config import preset
    from seairl.data.demos import collect_demos, save_demos
    from seairl.io.sessions import SessionWriter, list_checkpoints, load_checkpoint, read_table
    from seairl.training.trainer import Trainer

    folder = Path(folder)
    demos = folder / "_demos" / "ml5.npz"
    if not demos.exists():
        save_demos(collect_demos("ml5", 2, scenarios=("door-unlock-v3", "button-press-topdown-v3"), progress=False),
                   demos)
    name = f"seairl-ml5-{env_steps // 1000}k"
    root = folder / name
    if (root / "status.json").exists():
        if (json.loads((root / "status.json").read_text()).get("env_steps") or 0) >= env_steps - 8 * 256:
            return root                                   # made by an earlier run of this benchmark
        raise SystemExit(f"error: {root} exists but is not a finished {env_steps:,}-step benchmark session; "
                         "move it away")
    cfg = preset("seairl", suite="ml5", scenarios=("door-unlock-v3", "button-press-topdown-v3"), seed=0, steps=2 * 2 * 32,
                 num_envs=2, rollout_steps=32, minibatch_size=32, ppo_epochs=1, disc_updates=1, pretrain_max_steps=3,
                 eval_episodes=1, eval_every=1, checkpoint_every=1, demos=str(demos), sessions_dir=str(folder),
                 session=name)
    Trainer(cfg, progress=False).train()
    per_it = 8 * 256
    n_it = env_steps // per_it
    m, ev = read_table(root, "metrics"), read_table(root, "evals")
    last_m, last_ev = m[m["iteration"] == m["iteration"].max()], ev[ev["iteration"] == ev["iteration"].max()]
    rows = pd.concat([last_m] * n_it, ignore_index=True)
    rows["iteration"] = np.arange(n_it)
    rows["env_step"] = (np.arange(n_it) + 1) * per_it
    if "wall_time" in rows:
        rows["wall_time"] = np.arange(n_it) * 2.0
    eval_its = list(range(0, n_it, eval_every)) + [n_it - 1]
    evs = pd.concat([last_ev.assign(iteration=i, **({"env_step": i * per_it} if "env_step" in last_ev else {}))
                     for i in eval_its], ignore_index=True)
    # the trainer has finished and released the folder; this benchmark's own scratch session
    w = SessionWriter(root)
    w.write_config({**json.loads((root / "config.json").read_text()), "steps": n_it * per_it})
    w.write_metrics(rows)
    w.write_evals(evs)
    for sub in ("analysis", "rollouts"):
        src = sorted((root / sub).glob("it*.npz"))[-1]
        with np.load(src, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        for i in eval_its:
            w.write_npz(f"{sub}/it{i:06d}.npz", arrays)
        for p in (root / sub).glob("it*.npz"):          # the tiny run's own iterations (this scratch session)
            if int(p.stem[2:]) not in eval_its:
                p.unlink()
    w.save_checkpoint(n_it - 1, load_checkpoint(list_checkpoints(root)[-1]))
    w.set_status("finished", iteration=n_it - 1, env_steps=n_it * per_it)
    return root


def _table(pages: dict, titles: dict, limit_s: float, what: dict | None = None, floor_s: float | None = None,
           gap_s: float = 0.5) -> list[str]:
    """One row per page; with ``floor_s`` (the floor page's new-tab median) the issue-54 measures too:
    (a) a sidebar click < ``limit_s`` and (b) a new tab within ``gap_s`` of the floor."""
    ok = lambda v: "yes" if v < limit_s else "**no**"      # noqa: E731
    head = ("| page | empty cache: first (s) | empty cache: median (s) | new tab: median (s) "
            f"| sidebar click: median (s) | drawn | < {limit_s:g} s (empty cache / new tab / click) |")
    rule = "|---|---:|---:|---:|---:|---|---|"
    if floor_s is not None:
        head += f" new tab − floor (s) | (a) click < {limit_s:g} s | (b) new tab ≤ floor + {gap_s:g} s |"
        rule += "---:|---|---|"
    lines = [head, rule]
    for name, r in pages.items():
        label = titles[name][0] + (f" ({what[name]})" if what else "")
        row = (f"| {label} | {r['first_s']:.2f} | {r['median_s']:.2f} | {r['warm_median_s']:.2f} "
               f"| {r['navigate_median_s']:.2f} | {r['drawn']} "
               f"| {ok(r['median_s'])} / {ok(r['warm_median_s'])} / {ok(r['navigate_median_s'])} |")
        if floor_s is not None:
            gap = r["warm_median_s"] - floor_s
            row += (f" {gap:+.2f} | {ok(r['navigate_median_s'])} | "
                    f"{'yes' if gap <= gap_s else '**no**'} |")
        lines.append(row)
    return lines + [""]


def verdict(res: dict, limit_s: float, gap_s: float = 0.5) -> dict | None:
    """Issue 54's two measures over every folder's pages: (a) the worst sidebar-click median against
    ``limit_s``; (b) the worst new-tab median minus the floor page's (``floor-page``) new-tab median,
    measured in the same run, against ``gap_s``. None without the floor page."""
    fl = (res.get("floor") or {}).get("pages", {}).get("floor-page")
    rows = [(folder, name, r) for folder, f in res["folders"].items() for name, r in f["pages"].items()]
    if not fl or not rows:
        return None
    click = max(rows, key=lambda x: x[2]["navigate_median_s"])
    tab = max(rows, key=lambda x: x[2]["warm_median_s"])
    gap = tab[2]["warm_median_s"] - fl["warm_median_s"]
    return {"floor_new_tab_s": fl["warm_median_s"],
            "a_worst_click_s": click[2]["navigate_median_s"], "a_worst_click_page": f"{click[0]}: {click[1]}",
            "a_met": click[2]["navigate_median_s"] < limit_s,
            "b_worst_new_tab_s": tab[2]["warm_median_s"], "b_worst_new_tab_page": f"{tab[0]}: {tab[1]}",
            "b_gap_s": gap, "b_met": gap <= gap_s,
            "b_pages_missed": [f"{f}: {n}" for f, n, r in rows if r["warm_median_s"] - fl["warm_median_s"] > gap_s]}


def main(out: Path, folders, repeats: int = 3, limit_s: float = 2.0, pages=tuple(PAGES),
         long_steps: int = 1_000_000, scratch: Path = Path("sessions/bench-workbench"), floor=tuple(FLOOR_PAGES)) -> dict:
    """Time every page on each of ``folders`` and, with ``long_steps`` > 0, on a folder holding
    one session of that many environment steps (:func:`long_session`, made in ``scratch``); first
    the framework's floor, the pages ``floor`` of :data:`FLOOR_APP` (``()``: skip it)."""
    from seairl.io.sessions import list_sessions

    folders = list(map(Path, folders))
    for folder in folders:
        if not folder.is_dir():
            raise SystemExit(f"error: --folders: {folder} is not a folder")
    if long_steps > 0:
        print(f"making a {long_steps:,}-step session in {scratch} (a tiny real run, extended) ...", flush=True)
        long_session(Path(scratch), long_steps)
        folders.append(Path(scratch))

    res = {"what": "workbench page load in headless Chromium (seconds; goto -> drawn and idle)",
           "date": time.strftime("%Y-%m-%d"), "machine": machine(),
           "repeats": repeats, "limit_s": limit_s, "folders": {}}
    if floor:
        print("the framework's floor (Streamlit + plotly, no data)", flush=True)
        res["floor"] = {"what": {k: FLOOR_WHAT[k] for k in floor}, "pages": measure_floor(repeats, floor)}
    for folder in folders:
        n = len(list_sessions(folder))
        print(f"{folder} ({n} sessions)", flush=True)
        res["folders"][str(folder)] = {"sessions": n, "pages": measure_folder(folder, repeats, pages)}
    res["verdict"] = verdict(res, limit_s)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    lines = ["# Workbench page load (issue 17)", "",
             f"`seairl bench workbench` on {res['date']}, {res['machine']['platform']}, {res['machine']['cpus']} CPUs, "
             "one Streamlit server per folder, headless Chromium; seconds from navigation until the page's charts "
             "(or its message) are drawn and the script is idle. Each page is opened three ways, "
             f"{repeats} times each: in a fresh browser profile (**empty cache**: a first visit, every JavaScript "
             "chunk fetched and compiled), in a **new tab** of one browser that has loaded the workbench once (its "
             "cache holds the JavaScript: a user opening another tab), and by a **sidebar click** in an open tab "
             "(what a user moving between pages meets). The first load pays for the caches (Streamlit's, and the "
             f"t-SNE cache in the session) that the later ones hit. Goal: median < {limit_s:g} s. The "
             f"{long_steps:,}-step session is a tiny real run whose metrics, evaluations, analysis / rollout files "
             "and checkpoint were written again, by the real writer, as a run of that length leaves them "
             "(seairl.bench.workbench.long_session).", ""]
    v = res["verdict"]
    if v:
        yn = lambda b: "**met**" if b else "**not met**"      # noqa: E731
        lines += ["## The two measures (issue 54)", "",
                  f"- (a) a page reached from the sidebar in an open tab < {limit_s:g} s on every page: worst "
                  f"{v['a_worst_click_s']:.2f} s ({v['a_worst_click_page']}), {yn(v['a_met'])}.",
                  f"- (b) a page opened in a new tab within 0.5 s of the floor page's new tab "
                  f"({v['floor_new_tab_s']:.2f} s, this run): worst {v['b_worst_new_tab_s']:.2f} s "
                  f"({v['b_worst_new_tab_page']}), {v['b_gap_s']:+.2f} s, {yn(v['b_met'])}"
                  + (f"; missed on {len(v['b_pages_missed'])} page(s): {', '.join(v['b_pages_missed'])}."
                     if v["b_pages_missed"] else "."), ""]
    floor_s = v["floor_new_tab_s"] if v else None
    if floor:
        lines += ["## The framework's floor (no data read)", "",
                  "A three-page Streamlit app (seairl.bench.workbench.FLOOR_APP) with the element kinds of our pages "
                  "and nothing else, timed the same way: what Streamlit's and plotly's JavaScript cost on this "
                  "machine, below which no page of ours can go.", "",
                  *_table(res["floor"]["pages"], FLOOR_PAGES, limit_s, FLOOR_WHAT)]
    for folder, f in res["folders"].items():
        lines += [f"## `{folder}` ({f['sessions']} sessions)", "", *_table(f["pages"], PAGES, limit_s, floor_s=floor_s)]
    out.with_suffix(".md").write_text("\n".join(lines))
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return res
