"""Shared helpers of the workbench pages. Sessions are read only through ``seairl.io.sessions``."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import streamlit as st

from seairl.palette import latent_hex, latent_label
from seairl.io import sessions as S


RESULTS_DATA = Path(__file__).resolve().parent.parent / "docs" / "results" / "data"
OTHER = "another folder …"


def _shown(path: Path) -> str:
    """``path`` relative to the working folder where it lies under it (as a user would type it), else absolute."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def results_folders() -> dict[str, str]:
    """``{label: folder}`` of the committed results copies: ``seairl report``'s docs/results/data/<grid>/ (a
    ``grid.json``) and the studies' (a ``study.json``, e.g. the adaptation study's)."""
    import json
    out = {}
    for d in sorted(RESULTS_DATA.iterdir()) if RESULTS_DATA.is_dir() else []:
        if not d.is_dir():
            continue
        try:
            g = json.loads((d / "grid.json").read_text())
            date, what = (g.get("copied_from") or {}).get("date"), f"{g.get('budget', '?')} grid"
        except (OSError, ValueError):
            try:
                g = json.loads((d / "study.json").read_text())
                date, what = g.get("date"), g.get("study", "study")
            except (OSError, ValueError):
                continue
        n = sum(1 for x in d.iterdir() if (x / "config.json").is_file())
        out[f"{d.name} — committed results ({what}, {n} sessions{', ' + date if date else ''})"] = _shown(d)
    return out


def _picked() -> None:
    ss = st.session_state
    if ss.folder_pick != OTHER:
        ss.sessions_dir_value = ss.folder_choices[ss.folder_pick]


def sessions_dir() -> Path:
    """The folder every page reads: picked in the sidebar among ``sessions/`` (or ``$SEAIRL_SESSIONS_DIR``), each
    committed results folder, or any other; kept across pages and in the URL (``?folder=…``)."""
    ss = st.session_state
    own = os.environ.get("SEAIRL_SESSIONS_DIR", "sessions")
    if "sessions_dir_value" not in ss:          # kept outside widget state: survives page switches
        ss.sessions_dir_value = st.query_params.get("folder") or own
    choices = {f"{own} (your sessions)": own, **results_folders()}
    if ss.sessions_dir_value not in choices.values():
        choices[ss.sessions_dir_value] = ss.sessions_dir_value
    ss.folder_choices = choices
    labels = list(choices) + [OTHER]
    current = next(k for k, v in choices.items() if v == ss.sessions_dir_value)
    if ss.get("folder_pick") not in (current, OTHER):  # set elsewhere (the Grid page) or a folder typed in
        ss.pop("folder_pick", None)
    label = st.sidebar.selectbox("Sessions folder", labels, index=labels.index(current), key="folder_pick",
                                 on_change=_picked)
    if label == OTHER:
        value = st.sidebar.text_input("Folder", value=ss.sessions_dir_value, key="folder_other").strip()
        ss.sessions_dir_value = value or ss.sessions_dir_value
    st.query_params["folder"] = ss.sessions_dir_value
    return Path(ss.sessions_dir_value)


@st.cache_data(show_spinner=False, max_entries=20_000)
def _session_status(path: str, stamp: tuple) -> dict:
    return S.session_status(Path(path))


def session_rows(root: str) -> list[dict]:
    """:func:`seairl.io.sessions.list_sessions` of ``root``, each session's status cached on its
    :func:`~seairl.io.sessions.status_stamp` (only sessions whose files changed are read again)."""
    d = Path(root)
    if not d.exists():
        return []
    return [_session_status(str(p), S.status_stamp(p)) for p in sorted(d.iterdir())
            if p.is_dir() and (p / "config.json").exists()]


def usable_sessions(root: Path, need: str | None = None) -> list[dict]:
    """Sessions that can be read (corrupt ones are reported, not offered)."""
    rows = session_rows(str(root))
    bad = [r for r in rows if r["state"] == "corrupt"]
    for r in bad:
        st.warning(f"Session **{r['name']}** is corrupt and is skipped: {r['error']}")
    ok = [r for r in rows if r["state"] != "corrupt"]
    if need == "analysis":
        ok = [r for r in ok if S.list_analysis(Path(r["path"]))]
    elif need == "rollouts":
        ok = [r for r in ok if S.list_rollouts(Path(r["path"]))]
    return ok


def no_sessions_message(root: Path) -> None:
    st.info(f"No sessions in `{root}/` yet. Train one, e.g. "
            "`seairl train --algo seairl --suite ml5 --steps 40000`, or run `bash scripts/main.sh`.")


POSTERIOR_ALGOS = ("seairl", "digail")       # the presets with a posterior Q (c on every page)


def _modified(r: dict) -> float:
    for name in ("status.json", "config.json"):
        p = Path(r["path"]) / name
        if p.exists():
            return p.stat().st_mtime
    return 0.0


def default_session(rows: list[dict], prefer=None) -> int:
    """Index of the session a page opens on: among those ``prefer(row)`` accepts (all when None
    or when it accepts none), the newest (last written) one with a posterior (SEAIRL first, then
    DIGAIL), else the newest of all."""
    ok = [prefer is None or bool(prefer(r)) for r in rows]
    if not any(ok):
        ok = [True] * len(rows)

    def rank(i):
        r = rows[i]
        algo = r.get("algo")
        return (ok[i], algo in POSTERIOR_ALGOS, algo == "seairl", _modified(r), r["name"])
    return max(range(len(rows)), key=rank) if rows else 0


def analysis_has_features(path, iteration: int) -> bool:
    """Whether a session's analysis file at ``iteration`` holds the expert features (the t-SNE's
    input; results copies keep them for seed 0 only). Reads the file's directory, not its arrays."""
    try:
        with np.load(Path(path) / "analysis" / f"it{int(iteration):06d}.npz") as z:
            return "expert/features" in z.files
    except (OSError, ValueError):
        return False


def has_features(r: dict) -> bool:
    """:func:`analysis_has_features` of the session's last analysis file."""
    its = S.list_analysis(Path(r["path"]))
    return bool(its) and analysis_has_features(r["path"], its[-1])


def pick_session(rows: list[dict], key: str, label: str = "Session", index: int | None = None, prefer=None) -> dict:
    names = [r["name"] for r in rows]
    if st.session_state.get(key) not in names:        # a value set elsewhere (the Grid page) is kept if valid
        st.session_state.pop(key, None)
        kw = {"index": default_session(rows, prefer) if index is None else index}
    else:
        kw = {}
    name = st.selectbox(label, names, key=key, **kw)
    return next(r for r in rows if r["name"] == name)


def state_badge(r: dict) -> str:
    return r["state"]


@st.cache_data(show_spinner=False)
def metrics(path: str, mtime: float) -> pd.DataFrame | None:
    return S.read_table(Path(path), "metrics")


@st.cache_data(show_spinner=False)
def evals(path: str, mtime: float) -> pd.DataFrame | None:
    return S.read_table(Path(path), "evals")


def mtime(path: str, name: str) -> float:
    p = Path(path) / f"{name}.parquet"
    return p.stat().st_mtime if p.exists() else 0.0


def latent_colors(K: int) -> dict[int, str]:
    return {k: latent_hex(k) for k in range(max(K, 1))}


__all__ = ["S", "latent_hex", "latent_label", "np", "pd", "st"]


# the processes the pages start (session-state key -> the key of its URL)
BACKGROUND_KEYS = {"viser_proc": "viser_url", "rerun_proc": "rerun_url", "viser_cmp_proc": "viser_cmp_url"}
_STARTED: list = []                                                  # every one, for the exit handler


def launch_background(key: str, cmd: list[str], ready_text: str, timeout: float = 60.0, count: int = 1,
                      cleanup=()):
    """Start ``cmd`` once per browser session (kept in session state) and return the URL it prints
    (``count`` > 1: the first ``count`` URLs, as a list).

    Used for the viser viewer and the Rerun web viewer; a new request replaces the old process.
    The process is stopped when the user opens a page that does not show it (:func:`leave_page`)
    and when the workbench exits; the temporary files in ``cleanup`` (e.g. the recording copy the
    Rerun viewer serves) are removed with it.
    """
    import re
    import subprocess
    import time

    ss = st.session_state
    old = ss.get(key)
    if old is not None and old["cmd"] == cmd and old["proc"].poll() is None:
        return old["url"]
    if old is not None:
        stop_background(old["proc"], old.get("cleanup", ()))
    # its own process group: `rerun` is a launcher that starts the real binary as a child
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    _register_exit_handler()
    proc.cleanup = [Path(c) for c in cleanup]
    _STARTED.append(proc)
    urls, t0, lines = [], time.time(), []
    while time.time() - t0 < timeout and len(urls) < count:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        lines.append(line)
        m = re.search(ready_text, line)
        if m:
            urls.append(m.group(1))
    if len(urls) < count:
        stop_background(proc, proc.cleanup)
        st.error("could not start: " + " ".join(cmd) + "\n\n" + "".join(lines[-10:]))
        return None
    url = urls[0] if count == 1 else urls
    ss[key] = {"cmd": cmd, "proc": proc, "url": url, "cleanup": proc.cleanup,
               "watchdog": start_watchdog(proc, urls, proc.cleanup)}
    return url


def start_watchdog(proc, urls, cleanup=()):
    """:mod:`workbench.idle_stop` for ``proc``'s group, watching every port in ``urls`` (a browser showing the viewer
    holds a connection to one of them): the viewer stops on its own once no browser has been connected for
    ``SEAIRL_VIEWER_IDLE_S`` seconds (3 minutes), even if the workbench itself is gone."""
    import re
    import subprocess
    import sys
    ports = sorted({int(p) for p in re.findall(r"127\.0\.0\.1:(\d+)", " ".join(urls))})
    args = [sys.executable, "-m", "workbench.idle_stop", "--pgid", str(proc.pid)]
    for p in ports:
        args += ["--port", str(p)]
    for f in cleanup:
        args += ["--cleanup", str(f)]
    return subprocess.Popen(args, cwd=Path(__file__).resolve().parent.parent, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def leave_page(keep: tuple[str, ...] = ()) -> None:
    """Called at the top of every page: stop the background viewers this page does not show."""
    ss = st.session_state
    for key, url_key in BACKGROUND_KEYS.items():
        if key not in keep and ss.get(key) is not None:
            stop_background(ss[key]["proc"], ss[key].get("cleanup", ()))
            ss[key] = None
            ss.pop(url_key, None)


_EXIT_HANDLER = []


def _register_exit_handler() -> None:
    if not _EXIT_HANDLER:
        import atexit
        atexit.register(lambda: [stop_background(p, getattr(p, "cleanup", ())) for p in _STARTED])
        _EXIT_HANDLER.append(True)


def stop_background(proc, cleanup=()) -> None:
    """Stop a process started by :func:`launch_background` and everything it started, then remove
    its temporary files ``cleanup``."""
    try:
        _kill_group(proc)
    finally:
        for f in cleanup:
            Path(f).unlink(missing_ok=True)


def _kill_group(proc) -> None:
    import os
    import signal
    try:       # the whole group, even when the launcher itself has exited (rerun starts a child)
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(10)
    except ProcessLookupError:
        pass
    except Exception:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def free_port() -> int:
    import socket
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def nearest_checkpoint(path: str, iteration: int) -> str | None:
    """The newest checkpoint at or before ``iteration`` (older ones may have been pruned)."""
    best = None
    for p in S.list_checkpoints(Path(path)):
        it = int(S.CKPT_RE.search(p.name).group(1))
        if it <= iteration:
            best = p.name
    return best


def session_and_iteration(title: str, need: str, key: str, columns: int = 2, prefer=None):
    """The header every per-checkpoint page shares: title, session picker, iteration slider.

    ``need`` is ``"analysis"`` or ``"rollouts"`` (which per-iteration files the page reads);
    ``prefer``: which sessions the default pick favours (:func:`default_session`).
    Returns (session row, iteration, the remaining columns for page-specific controls).
    Stops the page with a message when there is nothing to show.
    """
    st.title(title)
    root = sessions_dir()
    rows = usable_sessions(root, need=need)
    if not rows:
        n = len([r for r in session_rows(str(root)) if r["state"] != "corrupt"])
        if n:
            what = "analysis files (reward statistics, embeddings)" if need == "analysis" else "saved rollouts"
            st.info(f"{'This session has' if n == 1 else f'These {n} sessions have'} no {what}, which this page "
                    f"shows: results copies (`seairl report`'s docs/results/data/) are trimmed to their tables. "
                    "Train a session, or open a full sessions folder in the sidebar.")
        else:
            no_sessions_message(root)
        st.stop()
    cols = st.columns(columns)
    with cols[0]:
        r = pick_session(rows, f"{key}_session", prefer=prefer)
    its = S.list_analysis(Path(r["path"])) if need == "analysis" else S.list_rollouts(Path(r["path"]))
    with cols[1]:
        it = st.select_slider("Checkpoint (iteration)", options=its, value=its[-1], key=f"{key}_it")
    return r, it, cols[2:]


def references(rows: list[dict], suite: str, key: str) -> dict:
    """The reference levels drawn on the curves and bars of ``suite``: BC's final evaluation
    (``key`` = success_rate or mean_return; mean over scenarios, then over BC sessions) and the
    expert's level from the sessions' demonstrations file (when it can be read from here)."""
    from seairl.data.demos import expert_level

    bc = []
    for r in rows:
        if r.get("suite") != suite or r.get("algo") != "bc":
            continue
        e = evals(r["path"], mtime(r["path"], "evals"))
        if e is not None and len(e) and key in e:
            bc.append(float(e[e["iteration"] == e["iteration"].max()][key].mean()))
    expert, demos = None, None
    for r in rows:
        if r.get("suite") == suite:
            try:
                demos = S.read_config(Path(r["path"])).demos
            except Exception:        # noqa: BLE001 — a session whose config cannot be read has no reference
                continue
            if demos and not demos.startswith("minari:"):
                expert = expert_level(demos)
            break
    level = None if expert is None else expert["mean_success" if key == "success_rate" else "mean_return"]
    return {"bc": float(np.mean(bc)) if bc else None, "bc_n": len(bc), "expert": level,
            "expert_episodes": None if expert is None else expert["episodes"], "demos": demos}

