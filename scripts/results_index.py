"""Write docs/results/README.md: one line per results file (its own heading), grouped.

    .venv/bin/python scripts/results_index.py
"""
from pathlib import Path

R = Path(__file__).resolve().parent.parent / "docs" / "results"
GROUPS = {"The reproduction grid (seairl report)": lambda n: "/report.md" in n,
          "The reward check and reward transfer": lambda n: n.startswith(("reward_check", "transfer")),
          "Pretraining, fine-tuning, starts": lambda n: n.startswith(("pretraining", "finetune", "fetch_")),
          "The off-policy learner (SAC studies)": lambda n: n.startswith("sac_"),
          "Machine, throughput, workbench": lambda n: n.startswith(("env_", "training_", "workbench", "chart_", "experts"))}


def heading(p: Path) -> str:
    return next((l.lstrip("# ").strip() for l in p.read_text().splitlines() if l.startswith("#")), p.stem)


def main() -> None:
    items = [(p.name, heading(p)) for p in sorted(R.glob("*.md")) if p.name != "README.md"]
    items += [(f"{d.name}/report.md", heading(d / "report.md")) for d in sorted(x for x in R.iterdir() if x.is_dir())
              if (d / "report.md").exists()]
    lines = ["# Results index", "",
             "Every results file here was written by a command of this repository (its own header says which, with "
             "the date and machine); the write-ups that interpret them are in the [findings log](../findings.md). The "
             "current grid is [small-fetch160k/report.md](small-fetch160k/report.md). Superseded results are kept "
             "where the findings cite them; anything removed is reachable through git history "
             "(`git log --stat -- docs/results/`). Regenerate this index with `python scripts/results_index.py`.", "",
             "`data/` holds each report's tables (the workbench's Grid and Transfer pages read them).", ""]
    done: set[str] = set()
    for group, match in list(GROUPS.items()) + [("Other", lambda n: True)]:
        sel = [(n, h) for n, h in items if match(n) and n not in done]
        if sel:
            lines += [f"## {group}", ""] + [f"- [{n}]({n}) — {h}" for n, h in sel] + [""]
            done.update(n for n, _ in sel)
    (R / "README.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
