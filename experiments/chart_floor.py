"""What one chart costs a Streamlit page on this machine, by chart library (issue 17's "< 2 s" floor).

    python experiments/chart_floor.py [--repeats 5] [--out docs/results/chart_floor.json]

`seairl bench workbench` measured that Streamlit + plotly's own floor — a page with a title and one
3-point ``st.plotly_chart``, no data read — is above 2 s on a new tab here, so no chart page of the
workbench can reach issue 17's "< 2 s" there with plotly. This benchmark times the alternatives a
planner would weigh, in one Streamlit app (no data read) served on 127.0.0.1 and opened in headless
Chromium (Debian's, as the workbench benchmark): a text page, one plotly chart, the same chart as
Vega-Lite (``st.line_chart``, Streamlit's built-in charts), the same plotly figure as a static PNG
(rendered once by kaleido on the server, ``st.image``), and a 3,000-point scatter in plotly and in
Vega-Lite (the t-SNE page's size). Each page is loaded ``repeats`` times in a fresh browser profile
(**empty cache**) and ``repeats`` times in a new tab of one profile that has loaded every page once
(**new tab**). A load is timed from ``goto`` until Streamlit reports the script finished and the
page's element is visible (an image: decoded) — the first appearance, without the workbench
benchmark's 1.5-s "nothing changed" settle, so compare the rows of one run with each other (the
plotly row is the reference), not with ``workbench_load.md``'s numbers. The core does not import
the workbench; this file only starts Streamlit as a subprocess.
"""
from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from seairl.bench.workbench import IDLE, VIEWPORT, free_port, launch_chromium, machine, start_server, stop_server

APP = '''"""experiments/chart_floor.py: one chart per page, no data read."""
import numpy as np
import pandas as pd
import plotly.graph_objects as go
import streamlit as st

st.set_page_config(page_title="chart floor", layout="wide")
X, Y = [0, 1, 2], [0, 1, 0]
rng = np.random.default_rng(0)
CLOUD = pd.DataFrame({"x": rng.normal(size=3000), "y": rng.normal(size=3000)})


def text():
    st.title("text")
    st.markdown("| a | b |\\n|---|---|\\n| 1 | 2 |")


def plotly_line():
    st.title("plotly")
    st.plotly_chart(go.Figure(go.Scatter(x=X, y=Y)), width="stretch")


def vega_line():
    st.title("vega")
    st.line_chart(pd.DataFrame({"x": X, "y": Y}), x="x", y="y")


@st.cache_data
def png() -> bytes:
    return go.Figure(go.Scatter(x=X, y=Y)).to_image(format="png", width=700, height=400)


def image():
    st.title("image")
    st.image(png())


def plotly_scatter():
    st.title("plotly scatter")
    st.plotly_chart(go.Figure(go.Scattergl(x=CLOUD.x, y=CLOUD.y, mode="markers")), width="stretch")


def vega_scatter():
    st.title("vega scatter")
    st.scatter_chart(CLOUD, x="x", y="y")


st.navigation([st.Page(text, title="text", url_path="text", default=True),
               st.Page(plotly_line, title="plotly", url_path="plotly"),
               st.Page(vega_line, title="vega", url_path="vega"),
               st.Page(image, title="image", url_path="image"),
               st.Page(plotly_scatter, title="plotly scatter", url_path="plotly-scatter"),
               st.Page(vega_scatter, title="vega scatter", url_path="vega-scatter")]).run()
'''
IMG = "[data-testid='stImage'] img, [data-testid='stFullScreenFrame'] img"
# page -> (what it draws, the element that is there once it is drawn)
KINDS = {"text": ("st.title + a Markdown table (no chart)", "[data-testid='stMarkdownContainer'] table"),
         "plotly": ("one st.plotly_chart, 3 points (what the workbench uses)", ".js-plotly-plot .main-svg"),
         "vega": ("one st.line_chart (Vega-Lite), 3 points", ".vega-embed canvas, .vega-embed svg"),
         "image": ("the same plotly figure as a PNG (kaleido, once), st.image", IMG),
         "plotly-scatter": ("st.plotly_chart, 3,000-point Scattergl", ".js-plotly-plot .main-svg"),
         "vega-scatter": ("st.scatter_chart (Vega-Lite), 3,000 points", ".vega-embed canvas, .vega-embed svg")}


def _load(tab, url: str, selector: str, timeout_s: float = 120.0) -> float:
    """Seconds from ``goto`` until the script is idle and ``selector`` is visible (an image: decoded)."""
    t0 = time.perf_counter()
    tab.goto(url)
    tab.wait_for_selector(IDLE, timeout=timeout_s * 1000)
    tab.wait_for_selector(selector, timeout=timeout_s * 1000, state="visible")
    if selector == IMG:
        tab.wait_for_function(f"() => {{ const i = document.querySelector({json.dumps(IMG)}); "
                              "return i && i.complete && i.naturalWidth > 0; }", timeout=timeout_s * 1000)
    return time.perf_counter() - t0


def measure(repeats: int = 5, kinds=tuple(KINDS)) -> dict:
    """{kind: {"empty_cache_s": [...], "new_tab_s": [...], medians}}; rounds interleave the kinds, so a
    slow moment of the machine falls on all of them."""
    from playwright.sync_api import sync_playwright

    for k in kinds:
        if k not in KINDS:
            raise SystemExit(f"error: --kinds: {k!r} is unknown; valid: {', '.join(KINDS)}")
    if repeats < 1:
        raise SystemExit(f"error: --repeats must be >= 1 (got {repeats})")
    out = {k: {"empty_cache_s": [], "new_tab_s": []} for k in kinds}
    with tempfile.TemporaryDirectory() as tmp:
        app = Path(tmp) / "chart_floor_app.py"
        app.write_text(APP)
        port = free_port()
        proc = start_server(None, port, app)
        url = lambda k: f"http://127.0.0.1:{port}/" + ("" if k == "text" else k)   # noqa: E731
        try:
            with sync_playwright() as p:
                browser = launch_chromium(p)

                def rounds(key: str, new_tab) -> None:
                    for _ in range(repeats):
                        for k in kinds:
                            tab = new_tab()
                            out[k][key].append(round(_load(tab, url(k), KINDS[k][1]), 3))
                            tab.close()

                rounds("empty_cache_s", lambda: browser.new_page(viewport=VIEWPORT))   # its own context each
                ctx = browser.new_context(viewport=VIEWPORT)
                tab = ctx.new_page()
                for k in kinds:                                           # fill the profile's cache, untimed
                    _load(tab, url(k), KINDS[k][1])
                tab.close()
                rounds("new_tab_s", ctx.new_page)
                ctx.close()
                browser.close()
        finally:
            stop_server(proc)
    for k, r in out.items():
        r["empty_cache_median_s"] = statistics.median(r["empty_cache_s"])
        r["new_tab_median_s"] = statistics.median(r["new_tab_s"])
        print(f"  {k:15s} empty cache median {r['empty_cache_median_s']:5.2f} s; new tab median "
              f"{r['new_tab_median_s']:5.2f} s", flush=True)
    return out


def main(out: Path, repeats: int = 5, kinds=tuple(KINDS), limit_s: float = 2.0) -> dict:
    pages = measure(repeats, kinds)          # checks --kinds and --repeats first
    res = {"what": "one chart per Streamlit page by chart library, headless Chromium (seconds; goto -> "
                   "script idle and the element visible)",
           "date": time.strftime("%Y-%m-%d"),
           "machine": machine(),
           "repeats": repeats, "limit_s": limit_s, "kinds": {k: KINDS[k][0] for k in kinds}, "pages": pages}
    ref = res["pages"].get("plotly")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    ok = lambda v: "yes" if v < limit_s else "**no**"      # noqa: E731
    lines = ["# One chart per Streamlit page, by chart library (issue 17's floor)", "",
             f"`python experiments/chart_floor.py --repeats {repeats}` on {res['date']}, "
             f"{res['machine']['platform']}, {res['machine']['cpus']} CPUs, headless Chromium. Seconds from `goto` "
             "until the script is idle and the page's element is visible (first appearance; the workbench "
             "benchmark adds a 1.5-s settle, so compare rows of this table with each other). Empty cache = a "
             "fresh browser profile; new tab = a profile that has loaded every page once. Module docstring: "
             "what each page holds.", "",
             "| page | empty cache: median (s) | new tab: median (s) | new tab / plotly's | "
             f"< {limit_s:g} s (empty / new tab) |",
             "|---|---:|---:|---:|---|"]
    for k, r in res["pages"].items():
        ratio = f"{r['new_tab_median_s'] / ref['new_tab_median_s']:.2f}" if ref else "—"
        lines.append(f"| {KINDS[k][0]} | {r['empty_cache_median_s']:.2f} | {r['new_tab_median_s']:.2f} | {ratio} "
                     f"| {ok(r['empty_cache_median_s'])} / {ok(r['new_tab_median_s'])} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--repeats", type=int, default=5, help="loads per page and way (default 5)")
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), help=f"pages to time (default all: {', '.join(KINDS)})")
    ap.add_argument("--out", type=Path, default=Path("docs/results/chart_floor.json"),
                    help="results JSON; a .md table is written beside it (default docs/results/chart_floor.json)")
    a = ap.parse_args()
    main(a.out, a.repeats, tuple(a.kinds))
