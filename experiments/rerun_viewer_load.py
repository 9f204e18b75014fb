"""How long the Rerun web viewer the Latent timeline page serves takes to show its data (issue 54).

For one session's ``recording.rrd`` and one rollout (scenario, iteration), two served copies, each opened
``--repeats`` times in headless Chromium (software WebGL, 1400x900) with ``rerun --serve-web``, alternating:

* ``full``: the whole recording with the rollout's blueprint appended (what the page served before issue 54);
* ``full, compacted``: the same chunks merged into fewer, larger ones (rerun's ``OptimizationProfile.LIVE``),
  with the same blueprint;
* ``trimmed``: :func:`seairl.io.recording.serve_copy_at_rollout` (that rollout's scenario and frames and the
  training curves, compacted, that scenario's tab alone).

A load is timed from ``goto`` until the viewer's canvas is drawn, and until every strip of the viewer has data
(:func:`seairl.bench.workbench.strips_without_data`; at most ``--limit-s``). What else runs on the machine is
written beside (its load average): run it with the machine busy to measure the busy case.

    python experiments/rerun_viewer_load.py SESSION SCENARIO ITERATION OUT [--repeats 3] [--limit-s 300]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results  # noqa: E402


def full_copy(rrd: Path, scenario: str, iteration: int, folder: Path) -> Path:
    """The served copy as it was before issue 54: the whole recording, the rollout's blueprint appended."""
    from seairl.io.recording import APP_ID, rollout_blueprint
    bp, it, _ = rollout_blueprint(rrd, scenario, iteration)
    bp.time_panel.play_state = "playing"
    bp.time_panel.loop_mode = "selection"
    out, rbl = folder / "full.rrd", folder / "full.rbl"
    bp.save(APP_ID, rbl)
    with open(out, "wb") as dst:
        with open(rrd, "rb") as src:
            shutil.copyfileobj(src, dst)
        dst.write(rbl.read_bytes())
    return out


def full_compacted(rrd: Path, scenario: str, iteration: int, folder: Path) -> Path:
    """The whole recording compacted, the rollout's blueprint sent after it."""
    import rerun as rr

    from seairl.io.recording import APP_ID, rollout_blueprint
    bp, it, _ = rollout_blueprint(rrd, scenario, iteration)
    bp.time_panel.play_state = "playing"
    bp.time_panel.loop_mode = "selection"
    out = folder / "full-compacted.rrd"
    rec = rr.RecordingStream(APP_ID, recording_id="viewer-load-study")
    rec.save(str(out))
    rec.send_chunks(rr.chunk.RrdReader(str(rrd)).stream().collect(optimize=rr.chunk.OptimizationProfile.LIVE))
    rec.send_blueprint(bp, make_active=True)
    rec.flush()
    rec.disconnect()
    return out


def time_viewer(rrd: Path, limit_s: float) -> dict:
    from playwright.sync_api import sync_playwright

    from seairl.bench.workbench import launch_chromium, rerun_web, strips_without_data
    with rerun_web(rrd) as url, sync_playwright() as p:
        browser = launch_chromium(p, webgl=True)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        t0 = time.perf_counter()
        page.goto(url)
        page.locator("canvas").first.wait_for(timeout=limit_s * 1000)
        canvas = time.perf_counter() - t0
        drawn, empty = None, None
        while time.perf_counter() - t0 < limit_s:
            empty = strips_without_data(page.screenshot(timeout=limit_s * 1000))
            if not empty:
                drawn = time.perf_counter() - t0
                break
            page.wait_for_timeout(250)
        browser.close()
    return {"canvas_s": round(canvas, 2), "drawn_s": None if drawn is None else round(drawn, 2),
            "empty_strips_at_limit": [] if drawn is not None else empty}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("session", type=Path)
    ap.add_argument("scenario")
    ap.add_argument("iteration", type=int)
    ap.add_argument("out", type=Path)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--limit-s", type=float, default=300.0)
    a = ap.parse_args()
    rrd = a.session / "recording.rrd"
    if not rrd.exists():
        raise SystemExit(f"error: {rrd} does not exist")
    from seairl.bench.workbench import machine
    from seairl.io.recording import serve_copy_at_rollout
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        trimmed, it = serve_copy_at_rollout(rrd, a.scenario, a.iteration, "viewer-load-study")
        trim_s = time.perf_counter() - t
        full = full_copy(rrd, a.scenario, a.iteration, Path(tmp))
        copies = {"full": full, "full, compacted": full_compacted(rrd, a.scenario, a.iteration, Path(tmp)),
                  "trimmed": trimmed}
        loads = {k: [] for k in copies}
        load_avg = []
        for _ in range(a.repeats):
            for k, path in copies.items():
                load_avg.append(os.getloadavg()[0])
                r = time_viewer(path, a.limit_s)
                print(k, r, flush=True)
                loads[k].append(r)
        sizes = {k: p.stat().st_size for k, p in copies.items()}
        from seairl.io.recording import read_recording
        # the appended blueprint breaks the file's footer for rerun's reader (the viewer reads on): its source's
        chunks = {k: len(read_recording(rrd if k == "full" else p)) for k, p in copies.items()}
        trimmed.unlink()
    res = {"what": "Rerun web viewer load, the Latent timeline page's served copy: full recording vs trimmed "
                   "(seconds from goto to the canvas and to every strip drawn)",
           "date": time.strftime("%Y-%m-%d"), "machine": machine(), "session": str(a.session),
           "scenario": a.scenario, "iteration": it, "repeats": a.repeats, "limit_s": a.limit_s,
           "load_average_1min": load_avg, "bytes": sizes, "chunks": chunks, "trim_s": round(trim_s, 2), "loads": loads}
    res["median_drawn_s"] = {k: (statistics.median(x["drawn_s"] for x in v) if all(x["drawn_s"] for x in v)
                                 else None) for k, v in loads.items()}

    def md(r, path):
        la = r["load_average_1min"]
        lines = ["# Rerun web viewer load: the served copy (issue 54)", "",
                 f"{r['what']}. `experiments/rerun_viewer_load.py` on {r['date']}, {r['machine']['platform']}, "
                 f"{r['machine']['cpus']} CPUs, headless Chromium with software WebGL, 1400x900; session "
                 f"`{r['session']}`, scenario `{r['scenario']}`, rollout of iteration {r['iteration']}; "
                 f"{r['repeats']} loads per copy, alternating; 1-minute load average during the loads "
                 f"{min(la):.1f}–{max(la):.1f} (2 cores). Making the trimmed copy took {r['trim_s']:.1f} s.", "",
                 "| copy | size (MB) | chunks | canvas: median (s) | every strip drawn: median (s) | each load (s) |",
                 "|---|---:|---:|---:|---:|---|"]
        for k, v in r["loads"].items():
            d = r["median_drawn_s"][k]
            lines.append(f"| {k} | {r['bytes'][k] / 1e6:.1f} | {r['chunks'][k]} | {statistics.median(x['canvas_s'] for x in v):.1f} | "
                         f"{'not in ' + str(int(r['limit_s'])) + ' s' if d is None else f'{d:.1f}'} | "
                         + ", ".join('—' if x['drawn_s'] is None else f"{x['drawn_s']:.1f}" for x in v) + " |")
        path.write_text("\n".join(lines) + "\n")

    write_results(res, a.out, md)


if __name__ == "__main__":
    main()
