"""Benchmarks and studies that write results files (``docs/results/``)."""
from __future__ import annotations

import json
from pathlib import Path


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
