"""Write docs/cli.md, the command reference, from every subcommand's own `--help` (a test checks it is current).

    .venv/bin/python scripts/cli_reference.py          # rewrite docs/cli.md
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import sys
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "docs" / "cli.md"
WIDTH = "100"


def help_text(command: str) -> str:
    """``seairl COMMAND --help`` (``train``: ``--help-all``, every option) as printed at a 100-column terminal,
    without colour."""
    os.environ["COLUMNS"], os.environ["NO_COLOR"], os.environ["TERM"] = WIDTH, "1", "dumb"
    from seairl.run.cli import main
    buf, argv0 = io.StringIO(), sys.argv[0]
    sys.argv[0] = "seairl"                   # the program name tyro prints
    try:
        with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):
            main([command, "--help-all" if command == "train" else "--help"])
    finally:
        sys.argv[0] = argv0
    text = re.sub(r"\x1b\[[0-9;]*m", "", buf.getvalue())
    return "\n".join(line.rstrip() for line in text.splitlines()).strip() + "\n"


def commands() -> list[str]:
    from seairl.run.cli import COMMANDS
    return ["train", *COMMANDS]


def render() -> str:
    parts = ["# Command reference", "",
             "Generated from each subcommand's `--help` by `python scripts/cli_reference.py` (a test fails when it is "
             "out of date). Usage and examples: [guide.md](guide.md).", ""]
    parts += [f"- [`seairl {c}`](#seairl-{c})" for c in commands()] + [""]
    for c in commands():
        parts += [f"## seairl {c}", "", "```text", help_text(c).rstrip(), "```", ""]
    return "\n".join(parts)


if __name__ == "__main__":
    OUT.write_text(render())
    print(f"wrote {OUT}")
