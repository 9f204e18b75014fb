"""What the study scripts share."""
import json
from pathlib import Path

import numpy as np


def pm(xs, fmt=".2f"):
    """``mean ± std`` (ddof 0) of the values that are not None; the value alone for one; ``—`` for none."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    return f"{np.mean(xs):{fmt}} ± {np.std(xs):.2f}" if len(xs) > 1 else f"{xs[0]:{fmt}}"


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
