"""How long each workbench page takes to draw, in headless Chromium (issue 17).

    seairl bench workbench [--folders docs/results/data/small-recipe0 ...] [--repeats 3]

For every sessions folder: one ``streamlit run workbench/app.py`` server (127.0.0.1, a free
port, stopped at the end) and one headless Chromium (Debian's ``chromium``, driven by
playwright; nothing is downloaded). Each page is opened ``repeats`` times in a fresh browser tab;
a load is timed from ``goto`` until Streamlit reports the script finished (the app's
``data-test-script-state``) with the page's content drawn (its plotly charts, its tables, or a
message where the page has nothing to draw). A folder holding one session of 1M environment
steps is timed too (:func:`long_session`). The first load of a page pays for what is then cached (the server's ``st.cache_data``
and the t-SNE cache in the session), so the JSON keeps every load and the table shows the first
one beside the median. The workbench is run as a subprocess, never imported (the core does not
import the workbench).
"""
from __future__ import annotations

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


def start_server(folder: Path, port: int) -> subprocess.Popen:
    """``streamlit run workbench/app.py`` on 127.0.0.1:``port`` for ``folder``, returned once it listens
    (its own process group: stop it with ``os.killpg``)."""
    app = REPO / "workbench" / "app.py"
    if not app.exists():
        raise SystemExit(f"error: {app} not found (run the benchmark from a checkout of the repository)")
    env = {**os.environ, "SEAIRL_SESSIONS_DIR": str(folder.absolute())}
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


def time_navigation(page, name: str, timeout_s: float = 180.0) -> tuple[float, str]:
    """What a user meets clicking a page in the sidebar of an open workbench (the JavaScript, plotly
    included, already loaded): seconds from the click until that page is drawn and idle."""
    nav, title = PAGES[name]
    link = page.locator("[data-testid='stSidebarNav'] a", has_text=nav).first
    t0 = time.perf_counter()
    link.click()
    return _wait_drawn(page, t0, timeout_s, title)


def measure_folder(folder: Path, repeats: int, pages=tuple(PAGES)) -> dict:
    from playwright.sync_api import sync_playwright

    port = free_port()
    proc = start_server(folder, port)
    out = {}
    try:
        with sync_playwright() as p:
            browser = launch_chromium(p)
            for name in pages:
                url = f"http://127.0.0.1:{port}/" + ("" if name == "sessions" else name)
                loads, drawn = [], []
                for _ in range(repeats):
                    tab = browser.new_page(viewport={"width": 1400, "height": 1000})
                    dt, what = time_load(tab, url)
                    tab.close()
                    loads.append(round(dt, 3)); drawn.append(what)
                out[name] = {"loads_s": loads, "first_s": loads[0], "median_s": statistics.median(loads),
                             "drawn": drawn[-1]}
            # in one open tab: each page reached by a click in the sidebar, from the page before it
            tab = browser.new_page(viewport={"width": 1400, "height": 1000})
            time_load(tab, f"http://127.0.0.1:{port}/")
            for _ in range(repeats):
                for name in [*pages[1:], pages[0]] if len(pages) > 1 else pages:
                    dt, _what = time_navigation(tab, name)
                    out[name].setdefault("navigate_s", []).append(round(dt, 3))
            tab.close()
            for name in pages:
                r = out[name]
                r["navigate_median_s"] = statistics.median(r["navigate_s"])
                print(f"  {name:9s} fresh tab: first {r['first_s']:6.2f} s, median {r['median_s']:6.2f} s; "
                      f"from the sidebar: median {r['navigate_median_s']:6.2f} s  ({r['drawn']})", flush=True)
            browser.close()
    finally:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
    return out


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


def main(out: Path, folders, repeats: int = 3, limit_s: float = 2.0, pages=tuple(PAGES),
         long_steps: int = 1_000_000, scratch: Path = Path("sessions/bench-workbench")) -> dict:
    """Time every page on each of ``folders`` and, with ``long_steps`` > 0, on a folder holding
    one session of that many environment steps (:func:`long_session`, made in ``scratch``)."""
    from seairl.io.sessions import list_sessions

    folders = list(folders)
    if long_steps > 0:
        print(f"making a {long_steps:,}-step session in {scratch} (a tiny real run, extended) ...", flush=True)
        long_session(Path(scratch), long_steps)
        folders.append(Path(scratch))

    res = {"what": "workbench page load in headless Chromium (seconds; goto -> drawn and idle)",
           "date": time.strftime("%Y-%m-%d"), "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                                                        "python": platform.python_version()},
           "repeats": repeats, "limit_s": limit_s, "folders": {}}
    for folder in map(Path, folders):
        if not folder.is_dir():
            raise SystemExit(f"error: --folders: {folder} is not a folder")
        n = len(list_sessions(folder))
        print(f"{folder} ({n} sessions)", flush=True)
        res["folders"][str(folder)] = {"sessions": n, "pages": measure_folder(folder, repeats, pages)}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    lines = ["# Workbench page load (issue 17)", "",
             f"`seairl bench workbench` on {res['date']}, {res['machine']['platform']}, {res['machine']['cpus']} CPUs: "
             f"each page opened {repeats} times in a fresh headless-Chromium tab against one Streamlit server; "
             "seconds from navigation until the page's charts (or its message) are drawn and the script is idle; "
             "and, in one open tab, from a click on the page in the sidebar (the JavaScript already loaded: what "
             "a user moving between pages meets). "
             "The first load pays for the caches (Streamlit's, and the t-SNE cache in the session) that the "
             f"later ones hit. Goal: median < {limit_s:g} s. The {long_steps:,}-step session is a tiny real run "
             "whose metrics, evaluations, analysis / rollout files and checkpoint were written again, by the real "
             "writer, as a run of that length leaves them (seairl.bench.workbench.long_session).", ""]
    for folder, f in res["folders"].items():
        lines += [f"## `{folder}` ({f['sessions']} sessions)", "",
                  "| page | fresh tab: first load (s) | fresh tab: median (s) | sidebar click: median (s) | drawn "
                  f"| < {limit_s:g} s (fresh tab / click) |", "|---|---:|---:|---:|---|---|"]
        for name, r in f["pages"].items():
            ok = lambda v: "yes" if v < limit_s else "**no**"      # noqa: E731
            lines.append(f"| {PAGES[name][0]} | {r['first_s']:.2f} | {r['median_s']:.2f} | {r['navigate_median_s']:.2f} "
                         f"| {r['drawn']} | {ok(r['median_s'])} / {ok(r['navigate_median_s'])} |")
        lines.append("")
    out.with_suffix(".md").write_text("\n".join(lines))
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return res
