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

PAGES = {"sessions": "Sessions & learning curves", "success": "Success per scenario",
         "reward": "Reward normalization", "clusters": "Sub-task clusters (t-SNE)",
         "timeline": "Latent timeline", "compare": "Compare checkpoints", "grid": "Reproduction grid"}
REPO = Path(__file__).resolve().parents[2]
# a page is drawn when Streamlit is idle (IDLE) and one of these is on it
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


IDLE = "[data-testid='stApp'][data-test-script-state='notRunning']"


def time_load(page, url: str, timeout_s: float = 180.0) -> tuple[float, str]:
    """Seconds from navigation until Streamlit reports the script finished (``stApp``'s
    ``data-test-script-state`` = notRunning) with the page's content drawn and stable (the number
    of charts unchanged over one more 100 ms poll); and what was drawn."""
    t0 = time.perf_counter()
    page.goto(url)
    page.wait_for_selector(IDLE, timeout=timeout_s * 1000)
    page.wait_for_selector(DRAWN, timeout=timeout_s * 1000)
    dt = time.perf_counter() - t0
    n = page.locator(".js-plotly-plot").count()
    while True:                                   # charts still being mounted: wait until the count holds
        page.wait_for_timeout(100)
        m = page.locator(".js-plotly-plot").count()
        if m == n and page.locator(IDLE).count():
            break
        n, dt = m, time.perf_counter() - t0
        if dt > timeout_s:
            raise TimeoutError(f"{url} still drawing after {timeout_s:.0f} s")
    if page.locator("[data-testid='stException']").count():
        return dt, "exception"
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
        import json as _json
        if (_json.loads((root / "status.json").read_text()).get("env_steps") or 0) >= env_steps - 8 * 256:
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
    import json as _json
    w.write_config({**_json.loads((root / "config.json").read_text()), "steps": n_it * per_it})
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
             "seconds from navigation until the page's charts (or its message) are drawn and the script is idle. "
             "The first load pays for the caches (Streamlit's, and the t-SNE cache in the session) that the "
             f"later ones hit. Goal: median < {limit_s:g} s. The {long_steps:,}-step session is a tiny real run "
             "whose metrics, evaluations, analysis / rollout files and checkpoint were written again, by the real "
             "writer, as a run of that length leaves them (seairl.bench.workbench.long_session).", ""]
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
