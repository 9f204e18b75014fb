"""workbench.idle_stop: a viewer with no browser connected stops on its own; one with a browser keeps running."""
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_listening(port, timeout=20):
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.1)
    raise TimeoutError(port)


def _gone(proc, timeout):
    try:
        proc.wait(timeout)
        return True
    except subprocess.TimeoutExpired:
        return False


def test_a_server_stops_once_no_client_is_connected_for_the_idle_limit(tmp_path):
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"], cwd=tmp_path,
                              start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    junk = tmp_path / "served-copy.rrd"
    junk.write_text("x")
    try:
        _wait_listening(port)
        client = socket.create_connection(("127.0.0.1", port))      # a browser holding its connection open
        watchdog = subprocess.Popen([sys.executable, "-m", "workbench.idle_stop", "--pgid", str(server.pid),
                                     "--port", str(port), "--idle", "3", "--cleanup", str(junk)], cwd=ROOT)
        time.sleep(6)                                               # twice the idle limit, connected all along
        assert server.poll() is None and watchdog.poll() is None
        client.close()                                              # the browser goes away
        t0 = time.time()
        assert _gone(server, 15), "the server outlived its idle limit"
        assert time.time() - t0 < 3 + 2 * 2.0 + 2                  # idle + two polls (+ slack)
        assert _gone(watchdog, 5) and not junk.exists()
    finally:
        if server.poll() is None:
            os.killpg(server.pid, signal.SIGKILL)


def test_the_watchdog_exits_when_its_viewer_is_stopped_by_the_workbench(tmp_path):
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"], cwd=tmp_path,
                              start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_listening(port)
    watchdog = subprocess.Popen([sys.executable, "-m", "workbench.idle_stop", "--pgid", str(server.pid),
                                 "--port", str(port), "--idle", "600"], cwd=ROOT)
    time.sleep(1)
    os.killpg(server.pid, signal.SIGTERM)
    server.wait(10)
    assert _gone(watchdog, 10)
