"""Benchmarks and studies that write results files (``docs/results/``)."""
from __future__ import annotations

import json
from pathlib import Path


def write_results(res: dict, out: Path, write_md) -> None:
    """``res`` to ``<out>.json`` and, through ``write_md(res, path)``, ``<out>.md``; prints the latter."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    write_md(res, out.with_suffix(".md"))
    print(out.with_suffix(".md").read_text())
