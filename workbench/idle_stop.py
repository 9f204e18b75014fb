"""Stop a viewer nobody is looking at: ``python -m workbench.idle_stop --pgid G --port P [--port P2] --idle S``.

The workbench starts one next to every viewer it launches (viser, the Rerun web viewer). Every few seconds it
counts the established TCP connections to the viewer's ports (a browser that shows viser holds its websocket; one
that shows the Rerun web viewer holds the data connection); when there has been none for ``--idle`` seconds —
counted from the start, so a viewer nobody ever opens stops too — it ends the viewer's process group (SIGTERM,
then SIGKILL after 10 s), removes the files named by ``--cleanup`` and exits. It also exits as soon as the group
is gone (the workbench stopped the viewer itself).
"""
from __future__ import annotations

import argparse
import os
import signal
import time
from pathlib import Path

IDLE_S = float(os.environ.get("SEAIRL_VIEWER_IDLE_S", 180))
"""How long a viewer may have no browser connected before it is stopped (``SEAIRL_VIEWER_IDLE_S``; 3 minutes)."""
POLL_S = 2.0


def connected(ports: set[int]) -> int:
    """Established TCP connections whose local end is one of ``ports`` (this machine's, any process)."""
    import psutil
    return sum(1 for c in psutil.net_connections(kind="tcp")
               if c.status == psutil.CONN_ESTABLISHED and c.laddr and c.laddr.port in ports)


def alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:
        return True


def stop(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGTERM)
        for _ in range(100):
            if not alive(pgid):
                return
            time.sleep(0.1)
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def watch(pgid: int, ports: set[int], idle: float, cleanup=(), poll: float = POLL_S) -> str:
    """Block until the group is gone ("gone") or idle for ``idle`` seconds ("idle", the group stopped)."""
    last = time.monotonic()
    while alive(pgid):
        if connected(ports):
            last = time.monotonic()
        elif time.monotonic() - last >= idle:
            stop(pgid)
            for f in cleanup:
                Path(f).unlink(missing_ok=True)
            return "idle"
        time.sleep(poll)
    return "gone"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pgid", type=int, required=True, help="the viewer's process group")
    ap.add_argument("--port", type=int, action="append", required=True, help="a port the viewer serves (repeat)")
    ap.add_argument("--idle", type=float, default=IDLE_S, help="seconds without a connected browser (default %(default)s)")
    ap.add_argument("--cleanup", action="append", default=[], help="a file to remove when the viewer is stopped")
    a = ap.parse_args(argv)
    watch(a.pgid, set(a.port), a.idle, a.cleanup)


if __name__ == "__main__":
    main()
