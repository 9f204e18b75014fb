"""The README and docs/ stay true: short README with the two commands first, every link resolves, the command
reference is what `--help` prints."""
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")


def _anchors(md: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", md.read_text(), flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, flags=re.M)}


def _docs():
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_readme_is_short_and_starts_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    first_block = re.search(r"```bash\n(.*?)```", text, flags=re.S).group(1).splitlines()
    assert first_block[0].startswith("bash scripts/main.sh") and first_block[1].startswith("bash scripts/test.sh")
    assert (ROOT / ".ci" / "run").read_text().strip().endswith("exec bash scripts/test.sh")


def test_every_link_in_the_readme_and_docs_resolves():
    bad = []
    for md in _docs():
        text = re.sub(r"```.*?```", "", md.read_text(), flags=re.S)
        for m in LINK.finditer(text):
            target = m.group(1) or m.group(2)
            if re.match(r"[a-z]+:", target):          # http(s):, mailto:
                continue
            path, _, anchor = target.partition("#")
            dest = (md.parent / path).resolve() if path else md
            if not dest.exists():
                bad.append(f"{md.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                bad.append(f"{md.relative_to(ROOT)}: {target} (no such heading)")
    assert not bad, "\n".join(bad)


def test_nothing_points_outside_the_repository_or_at_a_missing_design_document():
    for p in [*_docs(), *ROOT.glob("seairl/**/*.py"), *ROOT.glob("tests/*.py"), *ROOT.glob("workbench/**/*.py")]:
        text = p.read_text()
        assert "DESIGN.md" not in text or p.name == "test_docs.py", p
        assert "../shared" not in text or p.name == "test_docs.py", p


def test_the_command_reference_is_what_help_prints():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import cli_reference
    finally:
        sys.path.pop(0)
    want = cli_reference.render()
    have = (ROOT / "docs" / "cli.md").read_text()
    assert have == want, "docs/cli.md is out of date: run `.venv/bin/python scripts/cli_reference.py`"


def test_train_help_shows_the_common_options_and_help_all_shows_every_one(capsys):
    import dataclasses
    from seairl.core.config import TrainConfig
    from seairl.run.cli import COMMON_TRAIN_OPTIONS, PRESET_FIELDS, main
    main(["train", "--help"])
    short = capsys.readouterr().out
    shown = [line.split()[0] for line in short.splitlines() if line.startswith("  --")]
    assert 10 <= len(shown) <= 20 and "--algo" in shown and "--help-all" in short
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    assert set(COMMON_TRAIN_OPTIONS) <= names
    text = (ROOT / "docs" / "cli.md").read_text()           # --help-all, generated
    listed = lambda n: re.search(rf"^  --{n.replace('_', '-')}(\s|,|$)", text, re.M) is not None   # an option line
    assert all(listed(n) for n in names - set(PRESET_FIELDS)), [n for n in names - set(PRESET_FIELDS) if not listed(n)]
    assert not any(listed(n) for n in PRESET_FIELDS)          # set by --algo / the file, not options
