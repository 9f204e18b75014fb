"""scripts/arm_columns.py: the derived columns of the README's "EAIRL from scratch with SAC" table."""
import importlib.util
from pathlib import Path

import pytest

from seairl.io.sessions import write_table

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("arm_columns", ROOT / "scripts" / "arm_columns.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _session(folder: Path, returns: list[float], r_hat: list[float], absorbing: list[float]) -> None:
    folder.mkdir(parents=True)
    write_table(folder / "evals.parquet", [{"iteration": i, "env_step": 10_000 * i, "scenario": "hopper",
                                            "episodes": 5, "mean_return": r, "std_return": 0.0, "success_rate": 0.0}
                                           for i, r in enumerate(returns)])
    write_table(folder / "metrics.parquet", [{"iteration": i, "env_step": 10_000 * i, "reward/r_hat_mean": a,
                                              "reward/absorbing_r_hat": b}
                                             for i, (a, b) in enumerate(zip(r_hat, absorbing))])


def test_columns_hand_computed(tmp_path):
    # seed 0: start 50, then 1,000 (standing still), 40 (a fall), 2,500; seed 1: start 10, then 3,000 three times
    _session(tmp_path / "eairl-sac-s0", [50, 1000, 40, 2500], [-2, -3, -1, -1], [-1, -4, -4, -4])
    _session(tmp_path / "eairl-sac-s1", [10, 3000, 3000, 3000], [-2, -2, -2, -2], [-3, -3, -3, -3])
    r = _script().arm_columns(tmp_path, expert=3000.0)
    assert r["final"] == {"eairl-sac-s0": 2500.0, "eairl-sac-s1": 3000.0}
    assert r["final_mean"] == pytest.approx(2750.0)
    assert r["final_std"] == pytest.approx(250.0)          # the population std, as experiments/sac_vs_ppo.py reports it
    assert r["final_over_expert"] == pytest.approx(2750 / 3000)
    # the start (env_step 0) is left out: seed 0 (1000 + 40 + 2500) / 3, seed 1 3000, then their mean
    assert r["mean_of_evaluations_after_start"] == pytest.approx(((1000 + 40 + 2500) / 3 + 3000) / 2)
    assert r["evaluations"] == 6
    assert r["share_950_1100"] == pytest.approx(1 / 6)
    assert r["share_below_100"] == pytest.approx(1 / 6)
    assert r["share_above_2000"] == pytest.approx(4 / 6)
    assert r["fall_paid_share"] == {"eairl-sac-s0": 0.25, "eairl-sac-s1": 0.0}   # −2 < −1 once in four

    # cut at 20k steps: seed 0 ends at 40 (a fall), seed 1 at 3,000; two evaluations after the start each
    cut = _script().arm_columns(tmp_path, expert=3000.0, until=20_000)
    assert cut["final"] == {"eairl-sac-s0": 40.0, "eairl-sac-s1": 3000.0} and cut["evaluations"] == 4
    assert cut["fall_paid_share"] == {"eairl-sac-s0": 1 / 3, "eairl-sac-s1": 0.0}


def test_a_folder_without_sessions_is_a_clear_error(tmp_path):
    with pytest.raises(SystemExit, match="no session with an evals.parquet"):
        _script().arm_columns(tmp_path, expert=3000.0)


def test_learner_keeps_only_that_learners_sessions(tmp_path):
    from seairl.core.config import preset

    for name, learner, returns in (("eairl-sac-s3", "sac", [20, 3000]), ("eairl-ppo-s3", "ppo", [20, 300])):
        _session(tmp_path / name, returns, [-1, -1], [-2, -2])
        (tmp_path / name / "config.json").write_text(preset("eairl", suite="hopper", learner=learner).to_json())
    mod = _script()
    assert mod.arm_columns(tmp_path, expert=3000.0, learner="sac")["final"] == {"eairl-sac-s3": 3000.0}
    assert mod.arm_columns(tmp_path, expert=3000.0, learner="ppo")["final"] == {"eairl-ppo-s3": 300.0}
    assert len(mod.arm_columns(tmp_path, expert=3000.0)["final"]) == 2
    (tmp_path / "eairl-ppo-s3" / "config.json").unlink()
    with pytest.raises(SystemExit, match="eairl-ppo-s3 has no config.json, so its learner is unknown"):
        mod.arm_columns(tmp_path, expert=3000.0, learner="sac")
