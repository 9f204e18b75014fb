"""The reproduction grid on a local 2-CPU Ray instance (smoke budget) and its report."""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from seairl.core.config import BUDGETS, ConfigError
from seairl.run.reproduce import make_jobs, run_grid

pytestmark = pytest.mark.skipif(not Path("/usr/bin/chromium").exists(), reason="kaleido needs Debian's chromium")


def test_grid_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="--budget 'huge' is unknown; valid: smoke, small, full"):
        make_jobs("huge", ["hopper"], ["gail"], 1, tmp_path)
    with pytest.raises(ConfigError, match="--suites: 'atari' is unknown"):
        make_jobs("smoke", ["atari"], ["gail"], 1, tmp_path)
    with pytest.raises(ConfigError, match="--algos: 'ppo' is unknown"):
        make_jobs("smoke", ["hopper"], ["ppo"], 1, tmp_path)
    jobs = make_jobs("small", ["hopper", "ml5"], ["gail", "bc"], 3, tmp_path)
    assert len(jobs) == 12 and {j.name for j in jobs} >= {"gail-hopper-s2", "bc-ml5-s0"}
    cfg = next(j for j in jobs if j.name == "gail-hopper-s0").config()
    assert cfg.steps == BUDGETS["small"].steps["hopper"] and cfg.eval_every >= 1
    assert next(j for j in jobs if j.algo == "bc").config().steps == 0
    # in-training evaluations: >= 10 episodes per suite (Fetch/Hopper have one scenario), else the budget's 3
    small = {j.suite: j.config().eval_episodes for j in make_jobs("small", ["hopper", "fetch", "ml5", "mt10"], ["gail"], 1, tmp_path)}
    assert small == {"hopper": 10, "fetch": 10, "ml5": 3, "mt10": 3}, small
    # --learner sac: every budget's configs validate (its PPO-only overrides go to PPO sessions only)
    from seairl.core.config import ALL_ALGOS, SUITE_ORDER
    from seairl.run.reproduce import grid_folder
    for budget in BUDGETS:
        for j in make_jobs(budget, SUITE_ORDER, ALL_ALGOS, 1, tmp_path, learner="sac"):
            assert j.config().learner == ("ppo" if j.algo == "bc" else "sac")
    # the smoke budget caps the random negatives of the presets that have them; the others keep theirs
    neg = {(b, j.algo): j.config().disc_random_negatives for b in ("smoke", "small")
           for j in make_jobs(b, ["hopper"], ["seairl", "eairl", "gail"], 1, tmp_path)}
    assert neg == {("smoke", "seairl"): 128, ("smoke", "eairl"): 128, ("smoke", "gail"): 0,
                   ("small", "seairl"): 2048, ("small", "eairl"): 2048, ("small", "gail"): 0}, neg
    assert grid_folder(tmp_path, "small", "sac").name == "reproduce-small-sac"
    assert grid_folder(tmp_path, "small").name == "reproduce-small"


def _png_not_blank(path: Path) -> bool:
    from PIL import Image
    im = np.asarray(Image.open(path).convert("L"), dtype=float)
    return im.shape[0] > 100 and im.std() > 5


@pytest.mark.slow
def test_smoke_grid_resume_retry_and_report(tmp_path, monkeypatch):
    """The smoke grid end to end: 4 sessions on Ray (one fails once and is retried), the other
    21 in this process (``workers=0``, one fails once and is retried there too), a third call
    that skips all 25, and the report built from the sessions and again from its results files."""
    monkeypatch.setenv("SEAIRL_RERUN", "off")
    monkeypatch.chdir(tmp_path)                      # demonstrations go to tmp_path/data
    # gail-hopper-s0 fails once (Ray retries it); nothing else is touched
    monkeypatch.setenv("SEAIRL_GRID_FAULT", "gail-hopper-s0")
    grid = run_grid("smoke", suites=("hopper", "ml5"), algos=("gail", "seairl"), workers=2,
                    sessions_dir=tmp_path / "sessions", progress=False)
    gdir = tmp_path / "sessions" / "reproduce-smoke"
    assert grid["failures"] == [], grid["failures"]
    assert len(list(gdir.glob("*/reproduce.json"))) == 4
    retried = json.loads((gdir / "gail-hopper-s0" / "reproduce.json").read_text())
    assert retried["attempts"] == 2
    ml5 = json.loads((gdir / "seairl-ml5-s0" / "reproduce.json").read_text())
    assert ml5["code_commit"]                        # each session records the code it ran
    assert set(ml5["transfer_per_scenario"]) == {"door-lock-v3", "button-press-v3", "drawer-open-v3",
                                                 "window-open-v3", "faucet-open-v3"}
    assert (gdir / "seairl-ml5-s0" / "transfer" / "phase1" / "evals.parquet").exists()
    # the start (iteration 0) evaluated on the final evaluation's positions: end − start paired per episode
    for name, key, score in (("seairl-ml5-s0", "success", "mean_success_rate"), ("gail-hopper-s0", "return", "mean_return")):
        rj = json.loads((gdir / name / "reproduce.json").read_text())
        st = json.loads((gdir / name / "eval" / "start.json").read_text())
        fi = json.loads((gdir / name / "eval" / "final.json").read_text())
        assert st["checkpoint"] == "ckpt-000000.pt" and st["seed"] == fi["seed"] and st["episodes"] == fi["episodes"]
        assert [e["scenario"] for e in st["per_episode"]] == [e["scenario"] for e in fi["per_episode"]]
        assert len(fi["per_episode"]) == fi["episodes"] * len(fi["scenarios"]) == rj["paired_episodes"]
        assert rj["start_score"] == pytest.approx(st[score]) and rj["end_score"] == pytest.approx(fi[score])
        diff = np.mean([b[key] - a[key] for a, b in zip(st["per_episode"], fi["per_episode"])])
        assert rj["end_minus_start"] == pytest.approx(diff)

    # the rest of the grid in this process: the 4 finished sessions are skipped, a failure is retried
    monkeypatch.setenv("SEAIRL_GRID_FAULT", "eairl-walker-s0")
    grid = run_grid("smoke", workers=0, sessions_dir=tmp_path / "sessions", progress=False)
    assert grid["failures"] == [], grid["failures"]
    assert grid["runs"][-1]["skipped"] == 4 and grid["runs"][-1]["ran"] == 21
    assert len(list(gdir.glob("*/reproduce.json"))) == 25
    assert json.loads((gdir / "eairl-walker-s0" / "reproduce.json").read_text())["attempts"] == 2

    # a third invocation skips every finished session (no Ray, no training)
    monkeypatch.delenv("SEAIRL_GRID_FAULT")
    again = run_grid("smoke", workers=2, sessions_dir=tmp_path / "sessions", progress=False)
    assert again["runs"][-1]["skipped"] == 25 and again["runs"][-1]["ran"] == 0
    assert len(again["runs"]) == 3 and all("code_commit" in r for r in again["runs"])

    # an adaptation session (issue 53) started from the grid's SEAIRL ML5 session, for the report's section
    import dataclasses

    from seairl.data.demos import collect_demos, save_demos
    from seairl.io.sessions import read_config
    from seairl.training.trainer import Trainer
    save_demos(collect_demos("ml5", 1, progress=False, scenarios=("door-lock-v3",)), tmp_path / "new.npz")
    cfg = dataclasses.replace(read_config(gdir / "seairl-ml5-s0"), scenarios=("door-lock-v3",),
                              demos=str(tmp_path / "new.npz"), start_from=str(gdir / "seairl-ml5-s0"),
                              session="adapt-seairl", sessions_dir=str(tmp_path / "adapt"))
    Trainer(cfg, progress=False).train()

    # a re-optimisation run (issue 50) on the grid's EAIRL Hopper session and its oracle: the report reads the grid's own
    from seairl.training.transfer import transfer
    for reward in ("learned", "env"):
        transfer(gdir / "eairl-hopper-s0", steps=64, init="scratch", reward=reward, eval_every=0, eval_episodes=1,
                 progress=False, scenarios="train", eval_seed=5_000_000)

    from seairl.analysis.report import write_report
    out = write_report(gdir, tmp_path / "docs" / "report.md", tmp_path / "docs" / "data", tsne_points=300,
                       adaptation=tmp_path / "adapt")
    text = out.read_text()
    reopt = text.split("## Re-optimisation where the reward was learned")[1].split("\n## ")[0]
    assert re.search(r"^\| hopper \| eairl \| ppo \| 64 \| return \| 1 \| -?[\d.]+ \| -?[\d.]+ \| ", reopt, re.M), reopt
    adapt = text.split("## Few-demonstration adaptation (ML5 transfer scenarios)")[1].split("\n## ")[0]
    assert re.search(r"^\| 1 \| adapted seairl \| 1 \| [\d.]+ \| [\d.]+ \| ", adapt, re.M), adapt
    for table in ("## Table I", "## Table II"):
        section = text.split(table)[1].split("\n## ")[0]
        for algo in ("GAIL", "DIGAIL", "EAIRL", "SEAIRL", "BC"):
            assert re.search(rf"^\| {algo} \|", section, re.M), (table, algo)
    spe = text.split("## Start, peak and end of the adversarial phase")[1].split("\n## ")[0]
    for algo in ("GAIL", "DIGAIL", "EAIRL", "SEAIRL"):
        for suite in ("hopper", "walker", "fetch", "mt10", "ml5"):
            assert re.search(rf"^\| {algo} \| {suite} \| ", spe, re.M), (algo, suite)
    assert "| BC |" not in spe                       # BC has no adversarial phase: it is the reference
    paired = text.split("## Start and end on the final evaluation's protocol (paired)")[1].split("\n## ")[0]
    for algo in ("GAIL", "DIGAIL", "EAIRL", "SEAIRL"):
        for suite in ("hopper", "walker", "fetch", "mt10", "ml5"):
            assert re.search(rf"^\| {algo} \| {suite} \| \d+ \| .* \| s0: [+-]", paired, re.M), (algo, suite)
    assert "| BC |" not in paired
    per_session = text.split("## Per session")[1]
    assert re.search(r"^\| seairl-fetch-s0 \| success \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \|\s*\| \d\.\d{3} \|",
                     per_session, re.M), per_session[:600]
    agree = text.split("NMI / ARI)")[1]
    for algo in ("DIGAIL", "SEAIRL"):
        for suite in ("hopper", "walker", "fetch", "mt10", "ml5"):
            assert re.search(rf"^\| {algo} \| {suite} \| \d", agree, re.M), (algo, suite)
    floors = text.split("## The posterior against plain clusterings, and its segments")[1].split("\n## ")[0]
    for algo in ("DIGAIL", "SEAIRL"):
        for suite in ("hopper", "walker", "fetch", "mt10", "ml5"):
            assert re.search(rf"^\| {algo} \| {suite} \| 1 \| [\d.]+ \(n=1\) \| [\d.]+ \(n=1\) \| [+-]", floors, re.M), \
                (algo, suite, floors)
    figs = re.findall(r"!\[[^]]*\]\((figures/[^)]+\.png)\)", text)
    names = {Path(f).stem for f in figs}
    assert {"fig3_learning_curves", "fig4_success_per_scenario", "fig5_mt10_r", "fig5_mt10_f", "adaptation_curves",
            "fig6_seairl_mt10_c", "fig6_seairl_mt10_phase", "fig6_seairl_mt10_scenario"} <= names
    for f in figs:
        assert _png_not_blank(out.parent / f), f
    # the results files alone rebuild the report (what docs/results/data/ is for)
    data = tmp_path / "docs" / "data"
    assert not list(data.rglob("*.pt")) and not list(data.rglob("*.rrd"))
    out2 = write_report(data, tmp_path / "docs2" / "report.md", data, tsne_points=300)
    assert out2.read_text().split("## Table II")[1].split("## SEAIRL")[0] == \
        text.split("## Table II")[1].split("## SEAIRL")[0]


@pytest.mark.slow
def test_failed_session_is_retried_once_and_reported(tmp_path, monkeypatch):
    monkeypatch.setenv("SEAIRL_RERUN", "off")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SEAIRL_GRID_FAULT", "bc-hopper-s0!")
    grid = run_grid("smoke", suites=("hopper",), algos=("bc",), workers=2,
                    sessions_dir=tmp_path / "sessions", progress=False)
    assert [f["session"] for f in grid["failures"]] == ["bc-hopper-s0"]
    assert "injected fault" in grid["failures"][0]["error"]
    assert grid["sessions"]["bc-hopper-s0"]["state"] == "failed"
    sess = tmp_path / "sessions" / "reproduce-smoke" / "bc-hopper-s0"
    assert json.loads((sess.parent / ".attempts" / "bc-hopper-s0.json").read_text())["attempts"] == 2
    assert not (sess / "reproduce.json").exists()
    # the same without Ray (workers=0): two attempts, then reported
    grid = run_grid("smoke", suites=("hopper",), algos=("bc",), workers=0,
                    sessions_dir=tmp_path / "sessions", progress=False)
    assert [f["session"] for f in grid["failures"]] == ["bc-hopper-s0"]
    assert json.loads((sess.parent / ".attempts" / "bc-hopper-s0.json").read_text())["attempts"] == 4
    # the CLI exits non-zero and names the session
    from seairl.run.cli import main
    with pytest.raises(SystemExit, match="bc-hopper-s0"):
        main(["reproduce", "--budget", "smoke", "--suites", "hopper", "--algos", "bc",
              "--sessions-dir", str(tmp_path / "sessions")])


def test_final_evaluation_has_at_least_the_budgets_episodes_per_suite():
    """The small budget's final (and paired start) evaluation: 10 episodes per scenario, at least 50 per suite —
    a one-scenario suite (Hopper, Walker2d, Fetch) gets 50, MT10's ten scenarios 10 each."""
    from seairl.run.reproduce import final_episodes

    small = BUDGETS["small"]
    assert [final_episodes(small, s) for s in ("hopper", "walker", "fetch", "mt10")] == [50, 50, 50, 10]
    assert final_episodes(BUDGETS["smoke"], "hopper") == 1 and final_episodes(BUDGETS["full"], "fetch") == 100


def test_start_end_verdict_uses_the_paired_spread():
    from seairl.analysis.report import start_end_verdict
    assert start_end_verdict([-0.3, -0.2, -0.25]) == "**below**"        # a consistent drop
    assert start_end_verdict([0.1, 0.12, 0.08]) == "**above**"
    assert start_end_verdict([-0.5, 0.4, 0.0]) == "within"             # mean −0.03 inside its spread
    assert start_end_verdict([0.0, 0.0, 0.0]) == "within"
    assert start_end_verdict([-0.01]) == "**below**"                   # one seed: any change counts


def test_exported_results_hold_exactly_the_grid_and_keep_the_old_copy(tmp_path):
    """`seairl report` exports a grid's results files to docs/results/data/<budget>/: the folder then
    holds exactly that grid (a session of an earlier export is not left behind to be mixed into a report
    rebuilt from it), and the earlier folder is moved to .trash/ beside it, not deleted."""
    import json

    from seairl.analysis.report import export_results

    grid = tmp_path / "grid"
    for name in ("gail-ml5-s0", "bc-ml5-s0"):
        (grid / name).mkdir(parents=True)
        (grid / name / "reproduce.json").write_text("{}")
        (grid / name / "config.json").write_text(json.dumps({"latent_dim": 0, "seed": 0}))
    (grid / "grid.json").write_text(json.dumps({"budget": "small", "run": 1}))
    data = tmp_path / "docs" / "data" / "small"
    assert export_results(grid, data) == data.resolve()
    assert sorted(p.name for p in data.iterdir()) == ["bc-ml5-s0", "gail-ml5-s0", "grid.json"]
    import shutil
    shutil.rmtree(grid / "bc-ml5-s0")
    (grid / "grid.json").write_text(json.dumps({"budget": "small", "run": 2}))
    export_results(grid, data)
    assert sorted(p.name for p in data.iterdir()) == ["gail-ml5-s0", "grid.json"]
    assert json.loads((data / "grid.json").read_text())["run"] == 2
    old = list((data.parent / ".trash").iterdir())
    assert len(old) == 1 and (old[0] / "bc-ml5-s0" / "config.json").is_file()
    assert json.loads((old[0] / "grid.json").read_text())["run"] == 1
    assert not [p for p in data.parent.iterdir() if p.name.startswith(".small.export")]


def test_a_grid_made_under_another_budget_table_is_refused(tmp_path, monkeypatch):
    """`seairl reproduce` into a grid folder whose grid.json records another table for the same budget
    name is refused before anything runs (its finished sessions would be skipped and reported under
    today's table), and grid.json is left as it was."""
    import dataclasses

    from seairl.core.config import BUDGETS, ConfigError

    monkeypatch.chdir(tmp_path)
    gdir = tmp_path / "sessions" / "reproduce-smoke"
    gdir.mkdir(parents=True)
    table = json.loads(json.dumps(dataclasses.asdict(BUDGETS["smoke"])))
    (gdir / "grid.json").write_text(json.dumps({"budget": "smoke", "budget_table": dict(table, demo_episodes=7)}))
    before = (gdir / "grid.json").read_text()
    with pytest.raises(ConfigError, match=r"grid.json: this grid's sessions were made with another table .*demo_episodes"):
        run_grid("smoke", suites=("ml5",), algos=("bc",), workers=0, sessions_dir=tmp_path / "sessions", progress=False)
    assert (gdir / "grid.json").read_text() == before


def test_paired_table_prints_start_and_end_over_bc():
    """The paired table's start / BC and end / BC: each preset's mean over seeds divided by BC's final mean on
    the same suite (issue 12's "every start >= 0.9 x BC", on the final evaluation's episodes)."""
    import pandas as pd

    from seairl.analysis.report import paired_start_end_table
    rows = [dict(algo="bc", suite="fetch", seed=k, metric="success", success_rate=v, mean_return=-40.0)
            for k, v in enumerate((0.4, 0.5, 0.6))]
    rows += [dict(algo="gail", suite="fetch", seed=k, metric="success", success_rate=e, mean_return=-40.0,
                  start_score=s, end_score=e, end_minus_start=e - s, end_minus_start_se=0.05, paired_episodes=50)
             for k, (s, e) in enumerate(((0.40, 0.50), (0.45, 0.45), (0.50, 0.55)))]
    table = paired_start_end_table(pd.DataFrame(rows), ["gail", "bc"])
    head, _, row = table.splitlines()
    assert "| start / BC | end / BC |" in head
    cells = [c.strip() for c in row.split("|")]
    assert cells[1:3] == ["GAIL", "fetch"] and cells[9:11] == ["0.90", "1.00"], cells
