"""How long each workbench page takes to draw, in headless Chromium (issue 17).

    seairl bench workbench [--folders docs/results/data/small-recipe0 ...] [--repeats 3]

For every sessions folder: one ``streamlit run workbench/app.py`` server (127.0.0.1, a free
port, stopped at the end) and one headless Chromium (Debian's ``chromium``, driven by
playwright; nothing is downloaded). Each page is opened ``repeats`` times in a fresh browser tab;
a load is timed from ``goto`` until Streamlit reports the script finished (no "running" status
widget) with the page's content drawn (a plotly chart, or a message where the page has nothing
to draw). The first load of a page pays for what is then cached (the server's ``st.cache_data``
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

PAGES = {"sessions": "Sessions & learning curves", "success": "Success per scenario",
         "reward": "Reward normalization", "clusters": "Sub-task clusters (t-SNE)",
         "timeline": "Latent timeline", "compare": "Compare checkpoints", "grid": "Reproduction grid"}
REPO = Path(__file__).resolve().parents[2]
# a page is drawn when Streamlit is idle and one of these is on it
DRAWN = (".js-plotly-plot, [data-testid='stAlert'], [data-testid='stException'], "
         "[data-testid='stMarkdownContainer'] table")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _chromium() -> str:
    path = shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(path).exists():
        raise SystemExit("error: seairl bench workbench needs Debian's chromium (apt-get install -y chromium)")
    return path


def _server(folder: Path, port: int) -> subprocess.Popen:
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


def time_load(page, url: str, timeout_s: float = 180.0) -> tuple[float, str]:
    """Seconds from navigation until the page is drawn and Streamlit idle; and what was drawn."""
    t0 = time.perf_counter()
    page.goto(url)
    page.wait_for_selector(DRAWN, timeout=timeout_s * 1000)
    # idle: the status widget ("Running...") absent on two polls 100 ms apart
    quiet = 0
    while quiet < 2:
        if time.perf_counter() - t0 > timeout_s:
            raise TimeoutError(f"{url} still running after {timeout_s:.0f} s")
        running = page.locator("[data-testid='stStatusWidget']").count() > 0
        quiet = 0 if running else quiet + 1
        page.wait_for_timeout(100)
    dt = time.perf_counter() - t0 - 0.1          # the last idle poll's wait is not the page's
    if page.locator("[data-testid='stException']").count():
        return dt, "exception"
    n = page.locator(".js-plotly-plot").count()
    if n:
        return dt, f"{n} charts"
    n = page.locator("[data-testid='stMarkdownContainer'] table").count()
    return dt, f"{n} tables" if n else "message"


def measure_folder(folder: Path, repeats: int, pages=tuple(PAGES)) -> dict:
    from playwright.sync_api import sync_playwright

    port = _free_port()
    proc = _server(folder, port)
    out = {}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=_chromium(), headless=True, args=[
                "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"])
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
                print(f"  {name:9s} first {loads[0]:6.2f} s  median {out[name]['median_s']:6.2f} s  ({drawn[-1]})",
                      flush=True)
            browser.close()
    finally:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
    return out


def main(out: Path, folders, repeats: int = 3, limit_s: float = 2.0, pages=tuple(PAGES)) -> dict:
    from seairl.io.sessions import list_sessions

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
    lines = [f"# Workbench page load (issue 17)", "",
             f"`seairl bench workbench` on {res['date']}, {res['machine']['platform']}, {res['machine']['cpus']} CPUs: "
             f"each page opened {repeats} times in a fresh headless-Chromium tab against one Streamlit server; "
             "seconds from navigation until the page's charts (or its message) are drawn and the script is idle. "
             "The first load pays for the caches (Streamlit's, and the t-SNE cache in the session) that the "
             f"later ones hit. Goal: median < {limit_s:g} s.", ""]
    for folder, f in res["folders"].items():
        lines += [f"## `{folder}` ({f['sessions']} sessions)", "", "| page | first load (s) | median (s) | drawn | < "
                  f"{limit_s:g} s |", "|---|---:|---:|---|---|"]
        for name, r in f["pages"].items():
            lines.append(f"| {PAGES[name]} | {r['first_s']:.2f} | {r['median_s']:.2f} | {r['drawn']} | "
                         f"{'yes' if r['median_s'] < limit_s else '**no**'} |")
        lines.append("")
    out.with_suffix(".md").write_text("\n".join(lines))
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return res
