"""The posterior check (``seairl posterior-check``): known answers on labels whose structure is known, the command."""
import re

import numpy as np
import pytest

from conftest import tiny_config


def _episodes(n_ep=4, T=60, seed=0):
    """Episodes of three phases (20 steps each); actions cluster by phase, states drift."""
    rng = np.random.default_rng(seed)
    phase = np.tile(np.repeat([0, 1, 2], T // 3), n_ep)
    episode = np.repeat(np.arange(n_ep), T)
    centres = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0]])
    action = centres[phase] + 0.05 * rng.normal(size=(len(phase), 4))
    obs = rng.normal(size=(len(phase), 6))
    return phase, episode, obs, action, np.zeros(len(phase), int)


def test_labels_equal_to_the_phases_score_one_and_chattering_labels_are_caught():
    from seairl.analysis.posterior_check import check, runs_per_episode
    phase, episode, obs, action, scenario = _episodes()
    assert runs_per_episode(phase, episode).tolist() == [3, 3, 3, 3]
    exact = check(phase, phase, scenario, episode, obs, action, K=3)
    assert exact["posterior"]["nmi"] == pytest.approx(1.0) and exact["segments"]["over_segmentation"] == pytest.approx(1.0)
    assert exact["segments"]["switches_per_100_steps"] == pytest.approx(100 * 2 / 59)
    assert exact["segments"]["dead_values"] == 0 and exact["best_floor_nmi"] == pytest.approx(1.0)   # k-means on a finds them
    assert exact["floors"].keys() >= {"kmeans(a) K=3", "kmeans(s,a) K=3"}
    chatter = np.arange(len(phase)) % 2                             # switches every step, one value never used
    bad = check(chatter, phase, scenario, episode, obs, action, K=3)
    assert bad["segments"]["switches_per_100_steps"] == pytest.approx(100.0)
    assert bad["segments"]["over_segmentation"] == pytest.approx(20.0)
    assert bad["segments"]["dead_values"] == 1 and bad["posterior"]["nmi"] < 0.05
    assert bad["nmi_above_best_floor"] < -0.9
    unknown = check(phase, np.full(len(phase), -1), scenario, episode, obs, action, K=3)
    assert unknown["has_ground_truth"] is False and "posterior" not in unknown
    assert unknown["segments"]["over_segmentation"] is None


def test_segments_found_in_each_scenario_but_named_differently_score_one_within_a_scenario():
    """The pooled NMI scores c against the phase index shared across scenarios; within a scenario it does not
    matter which value of c names which phase. Two scenarios, the second's phases renamed: pooled < 0.6, within 1;
    chattering labels stay near 0 within too; the per-scenario floors (k-means on the actions) find the phases."""
    from seairl.analysis.posterior_check import check
    phase, episode, obs, action, _ = _episodes()
    scenario = episode // 2
    renamed = np.where(scenario == 1, (phase + 1) % 3, phase)
    out = check(renamed, phase, scenario, episode, obs, action, K=3)
    assert out["posterior"]["nmi"] < 0.6
    w = out["within_scenario"]
    assert w["scenarios"] == 2 and w["nmi"] == pytest.approx(1.0) and w["best_floor_nmi"] == pytest.approx(1.0)
    assert set(w["per_scenario"]) == {"0", "1"} and all(v["phases"] == 3 for v in w["per_scenario"].values())
    chatter = check(np.arange(len(phase)) % 2, phase, scenario, episode, obs, action, K=3)["within_scenario"]
    assert chatter["nmi"] < 0.05 and chatter["nmi_above_best_floor"] < -0.9
    one_phase = check(np.zeros(len(phase), int), np.zeros(len(phase), int), scenario, episode, obs, action, K=3)
    assert one_phase["within_scenario"] is None          # NMI is undefined on a scenario of one phase


def test_the_reports_floor_table_shows_the_within_scores_and_a_dash_for_checks_written_before_them(tmp_path):
    """The report's posterior table reads each session's stored check: the within-scenario columns from a check
    that has them, "—" from one written before them (no ``within_scenario`` key), both rows in one table."""
    import json

    import pandas as pd

    from seairl.analysis.posterior_check import check
    from seairl.analysis.report import posterior_floor_table
    phase, episode, obs, action, _ = _episodes()
    chk = check(phase, phase, episode // 2, episode, obs, action, K=3)
    rows = []
    for seed, keep in ((0, True), (1, False)):
        d = tmp_path / f"seairl-ml5-s{seed}" / "posterior_check"
        d.mkdir(parents=True)
        (d / "ckpt-000001.json").write_text(json.dumps(chk if keep else {k: v for k, v in chk.items()
                                                                         if k != "within_scenario"}))
        rows.append({"algo": "seairl", "suite": "ml5", "seed": seed, "path": str(d.parent), "session": d.parent.name})
    table = posterior_floor_table(pd.DataFrame(rows))
    header, _, row = table.splitlines()[:3]
    cells = dict(zip([h.strip() for h in header.split("|")], [c.strip() for c in row.split("|")]))
    assert cells["n"] == "2" and cells["within a scenario: c"] == "1.000 (n=1)" == cells["within: best floor"]
    assert cells["NMI(c, phase)"] == "1.000 ± 0.000 (n=2)"
    old_only = posterior_floor_table(pd.DataFrame(rows[1:])).splitlines()[2]
    assert [c.strip() for c in old_only.split("|")][7:9] == ["—", "—"]


def test_posterior_check_command_writes_once_and_refuses_a_session_without_a_posterior(demo_dir, tmp_path, capsys):
    from seairl.io.sessions import list_checks, load_check
    from seairl.run.cli import main
    from seairl.training.trainer import Trainer
    for algo in ("seairl", "gail"):
        Trainer(tiny_config(algo, "ml5", demo_dir, tmp_path, session=f"pc-{algo}", steps=64), progress=False).train()
    main(["posterior-check", str(tmp_path / "pc-seairl")])
    out = capsys.readouterr().out
    assert "NMI(c, phase)" in out and "best floor" in out and "switches per 100 steps" in out
    assert re.search(r"^within a scenario \(mean of [2-5];.* NMI\(c, phase\) [01]\.\d{3} +best floor", out, re.M), out
    (name,) = list_checks(tmp_path / "pc-seairl", "posterior_check")
    chk = load_check(tmp_path / "pc-seairl", name, "posterior_check")
    assert chk["has_ground_truth"] and 0.0 <= chk["posterior"]["nmi"] <= 1.0 and chk["latent_dim"] == 3
    from seairl.envs import get_suite
    assert chk["strips"] and set(chk["strips"]) <= set(get_suite("ml5").scenarios)     # one episode per scenario
    assert abs(sum(chk["segments"]["c_share"]) - 1) < 1e-9
    with pytest.raises(SystemExit) as e:
        main(["posterior-check", str(tmp_path / "pc-seairl")])
    assert e.value.code == 2 and "--overwrite" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["posterior-check", str(tmp_path / "pc-gail")])
    assert e.value.code == 2 and "no sub-task posterior" in capsys.readouterr().err
    assert not (tmp_path / "pc-gail" / "posterior_check").exists()


def test_the_removed_sticky_prior_option_is_refused_by_name_in_an_old_config(demo_dir, tmp_path):
    """``vae_stickiness`` was measured on the posterior check and lost (docs/findings.md, "Removed options")."""
    import dataclasses
    from seairl.core.config import ConfigError, TrainConfig
    d = dataclasses.asdict(tiny_config("seairl", "ml5", demo_dir, tmp_path))
    assert TrainConfig.from_dict({**d, "vae_stickiness": 0.0}).algo == "seairl"
    with pytest.raises(ConfigError, match="removed options .*vae_stickiness"):
        TrainConfig.from_dict({**d, "vae_stickiness": 0.95})


class BarMissed(AssertionError):
    """Issue 52's bar not met (the strict xfail below expects exactly this, not an assertion of a dependency)."""


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=BarMissed,
                   reason="issue 52: the posterior does not yet beat a k-means floor nor keep to the true phases")
def test_the_posterior_finds_the_phases_of_a_tiny_ml5_session(tmp_path):
    """Issue 52's bar on a tiny real session, failing on today's posterior (strict xfail: a posterior that meets it
    makes this test fail until the marker is removed; any error but :class:`BarMissed` fails it at once).

    SEAIRL's pretraining with the preset's defaults (random negatives off: they do not touch c) on two ML5 train
    scenarios whose scripted experts report their phase (door-unlock, button-press-topdown; 10 demonstrations
    each), run for 2,500 steps (the default's minimum before it may stop on held-out likelihood); c as the trainer labels the expert's rows. Asserted: NMI(c, phase)
    ≥ the best k-means floor + 0.1 and over-segmentation ≤ 2 (K = 3 is above the two phase indices these experts
    report, so the bar allows a c value under 2 % of the steps). Measured 2026-12-24, seeds 0 / 1 / 2: NMI 0.33 / 0.22 / 0.43 against the floor 0.56
    (k-means on the actions), over-segmentation 3.15 / 2.76 / 2.43 (4.4 true-phase segments per episode), shares
    of the smallest value 0.22 / 0.17 / 0.22, 33 s a run; with the pretraining run to its own stopping point
    (3,300-5,500 steps, 43-67 s): NMI 0.28 / 0.22 / 0.41, over-segmentation 3.15 / 2.76 / 3.58."""
    from seairl.analysis.posterior_check import check_trainer, pretrained
    from seairl.core.config import preset
    from seairl.data.demos import collect_demos, save_demos
    scen = ("door-unlock-v3", "button-press-topdown-v3")
    save_demos(collect_demos("ml5", 10, scenarios=scen, progress=False), tmp_path / "ml5.npz")
    cfg = preset("seairl", suite="ml5", scenarios=scen, seed=0, demos=str(tmp_path / "ml5.npz"),
                 pretrain_max_steps=2500, disc_random_negatives=0, sessions_dir=str(tmp_path), session="posterior")
    out = check_trainer(pretrained(cfg))
    if not (out["phases"] == 2 and out["latent_dim"] == 3):      # not the bar: a broken harness fails the test
        raise ValueError(f"expected 2 phases and K = 3, got {out['phases']} and {out['latent_dim']}")
    seg = out["segments"]
    if out["nmi_above_best_floor"] < 0.1:
        raise BarMissed(f"NMI(c, phase) {out['posterior']['nmi']:.2f}, best floor {out['best_floor_nmi']:.2f}")
    if seg["over_segmentation"] > 2.0:
        raise BarMissed(f"segments: {seg}")
