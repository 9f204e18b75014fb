"""What the study scripts share."""
import json
from pathlib import Path

import numpy as np


def pm(xs, fmt=".2f", std_fmt=".2f"):
    """``mean ± std`` (ddof 0) of the values that are not None; the value alone for one; ``—`` for none."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    return f"{np.mean(xs):{fmt}} ± {np.std(xs):{std_fmt}}" if len(xs) > 1 else f"{xs[0]:{fmt}}"


def posterior_row(out: dict) -> dict:
    """What a posterior study's row keeps of :func:`seairl.analysis.posterior_check.check_trainer`'s answer."""
    seg = out["segments"]
    return {"nmi": out["posterior"]["nmi"], "best_floor_nmi": out["best_floor_nmi"],
            "above_floor": out["nmi_above_best_floor"], "over_segmentation": seg["over_segmentation"],
            "switches_per_100": seg["switches_per_100_steps"], "dead_values": seg["dead_values"], "c_share": seg["c_share"]}


def by_suite_and_arm(rows: list[dict], arms) -> list[tuple[str, str, list[dict]]]:
    """(suite, arm, its rows) for every suite (sorted) and arm (in ``arms``' order) that has rows."""
    out = []
    for suite in sorted({r["suite"] for r in rows}):
        for arm in arms:
            rs = [r for r in rows if r["suite"] == suite and r["arm"] == arm]
            if rs:
                out.append((suite, arm, rs))
    return out


def study_args(argv: list[str]) -> tuple[Path, Path, dict, list[tuple[str, str]]]:
    """``WORKDIR OUT "suite=demos.npz" ... [--key=value ...]`` as (workdir, out, {"--key": value}, [(suite, demos)])."""
    opts = dict(a.split("=", 1) for a in argv[2:] if a.startswith("--"))
    suites = [tuple(a.split("=", 1)) for a in argv[2:] if not a.startswith("--")]
    return Path(argv[0]), Path(argv[1]), opts, suites


def cached_row(dst: Path, compute) -> dict:
    """A study run's row: read from ``dst`` if an earlier run wrote it (resumable), else ``compute()``, written
    there and printed."""
    if dst.exists():
        return json.loads(dst.read_text())
    row = compute()
    dst.write_text(json.dumps(row))
    print(json.dumps(row), flush=True)
    return row


def pick_check(checks: list[str], want: str | None = None) -> str | None:
    """Which of a session's stored checks (oldest first) a summary reads: ``want`` a name, or a suffix starting with
    "-" (the newest ending with it, e.g. ``-ensemble3``); by default the newest check of a single checkpoint (no
    ``-ensemble`` in its name). None where there is none."""
    if want and want.startswith("-"):
        checks = [c for c in checks if c.endswith(want)]
    elif want:
        checks = [c for c in checks if c == want]
    else:
        checks = [c for c in checks if "-ensemble" not in c]
    return checks[-1] if checks else None


def results_paths(out: Path) -> tuple[Path, Path]:
    """(``<out>.json``, ``<out>.md``): ``out`` may end in .json or .md (either names the pair); any other
    dot stays in the name (``…-cqlweight0.5`` → ``…-cqlweight0.5.json``)."""
    out = Path(out)
    base = out.with_suffix("") if out.suffix in (".json", ".md") else out
    return Path(f"{base}.json"), Path(f"{base}.md")


def write_results(res: dict, out: Path, write_md) -> None:
    """``res`` to ``<out>.json`` and, through ``write_md(res, path)``, ``<out>.md``; prints the latter.
    ``out`` may end in .json or .md (either names the pair); any other dot stays in the name
    (``…-cqlweight0.5`` → ``…-cqlweight0.5.json``). Both are written atomically."""
    js, md = results_paths(out)
    js.parent.mkdir(parents=True, exist_ok=True)
    from seairl.io.sessions import atomic_path
    with atomic_path(js) as tmp:                  # a crash never leaves half a results file
        tmp.write_text(json.dumps(res, indent=1))
    with atomic_path(md) as tmp:
        write_md(res, tmp)
    print(md.read_text())
