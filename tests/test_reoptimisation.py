"""Re-optimisation where the reward was learned (issue 50, item 2): ``seairl transfer --scenarios train`` on any
suite, and its reader (seairl.analysis.reoptimisation) and report section."""
import json

import pytest

from conftest import tiny_config
from seairl.core.config import ConfigError
from seairl.io.sessions import read_table
from seairl.training.trainer import Trainer


@pytest.fixture(scope="module")
def hopper_session(demo_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("reopt")
    cfg = tiny_config("eairl", "hopper", demo_dir, root)
    Trainer(cfg, progress=False).train()
    return root / cfg.session


def test_a_hopper_reward_is_re_optimised_on_its_train_scenario_beside_the_oracle(hopper_session, capsys):
    """Hopper has no transfer scenarios: the transfer scenarios are refused (naming --scenarios train), the train
    scenario runs for the learned reward and the oracle (the CLI reads the suite from the session), and the reader
    pairs them per session with the suite's measure, the return."""
    from seairl.analysis.reoptimisation import reopt_markdown, reopt_runs, reopt_table
    from seairl.run.cli import transfer_
    from seairl.training.transfer import transfer

    with pytest.raises(ConfigError, match="--scenarios train"):
        transfer(hopper_session, steps=64, progress=False)
    assert not (hopper_session / "transfer").exists() or not any((hopper_session / "transfer").iterdir())
    for reward in ("learned", "env"):
        transfer_(hopper_session, steps=128, init="scratch", reward=reward, eval_every=0, eval_episodes=1,
                  eval_seed=5_000_000, scenarios="train", name=f"{'oracle-' if reward == 'env' else ''}re")
    capsys.readouterr()
    finals = {}
    for name in ("re", "oracle-re"):
        run = json.loads((hopper_session / "transfer" / name / "run.json").read_text())
        ev = read_table(hopper_session / "transfer" / name, "evals")
        assert run["scenarios"] == "train" and set(ev["scenario"]) == {"hopper"}
        last = ev[ev["iteration"] == ev["iteration"].max()]
        assert run["final_return"] == pytest.approx(float(last["mean_return"].mean()))
        finals[name] = run["final_return"]
        if name == "re":
            last_re = last
    runs = reopt_runs(hopper_session.parent)
    assert sorted(runs["reward"]) == ["env", "learned"] and set(runs["measure"]) == {"return"}
    assert runs.set_index("run").loc["re", "final"] == pytest.approx(finals["re"])
    ck = runs.set_index("run")["checkpoint"]                                  # whose reward the run froze
    assert ck["re"] == "latest" and ck.isna()["oracle-re"]
    t = reopt_table(runs)
    assert len(t) == 1 and t.iloc[0]["n"] == 1
    assert t.iloc[0]["ratio_mean"] == pytest.approx(finals["re"] / finals["oracle-re"])
    md = "\n".join(reopt_markdown(runs))
    assert "| hopper | eairl | ppo | 128 | return | 1 |" in md
    # what the frozen reward pays the new policy against the expert (paid.json): the learned run only; its policy
    # episodes are the run's own final evaluation (same positions, same deterministic policy)
    assert not (hopper_session / "transfer" / "oracle-re" / "paid.json").exists()
    from seairl.analysis.reward_check import paid as paid_fn
    assert paid_fn(hopper_session / "transfer" / "oracle-re") is None
    on_oracle = paid_fn(hopper_session / "transfer" / "oracle-re", episodes=1, oracle=True)   # the learned reward on the oracle's policy
    assert on_oracle["expert"]["sum"] == pytest.approx(json.loads((hopper_session / "transfer" / "re" / "paid.json").read_text())
                                                       ["episodes"][3]["sum"])       # the same expert episode, the same reward
    paid = json.loads((hopper_session / "transfer" / "re" / "paid.json").read_text())
    pol = [e for e in paid["episodes"] if e["who"] == "policy"]
    assert [e["seed"] for e in pol] == [5_000_000 + j for j in range(3)]
    assert pol[0]["return"] == pytest.approx(float(last_re["mean_return"].iloc[0]), rel=1e-4)
    assert paid["expert"]["return"] > 2000 > paid["policy"]["return"]        # the built-in expert hops; a 128-step policy falls
    assert paid["ratio"] == pytest.approx(paid["policy"]["sum"] / paid["expert"]["sum"])
    assert runs.set_index("run").loc["re", "paid_ratio"] == pytest.approx(paid["ratio"])
    assert t.iloc[0]["paid"] == f"{paid['ratio']:.2f}" and f"| {t.iloc[0]['paid']} |" in md           # (n = 1: no ±)


def test_the_reader_leaves_out_unreadable_sessions(tmp_path):
    """A folder whose config cannot be read is left out; no runs give an empty table and a section that says so;
    a missing folder is an error naming it."""
    from seairl.analysis.reoptimisation import reopt_markdown, reopt_runs
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "config.json").write_text("{not json")
    runs = reopt_runs(tmp_path)
    assert len(runs) == 0
    assert "*(no re-optimisation runs)*" in reopt_markdown(runs)
    with pytest.raises(Exception, match="no such folder"):
        reopt_runs(tmp_path / "missing")


def test_a_run_from_scratch_takes_the_learners_from_scratch_rates():
    """``seairl transfer --init scratch`` with the session's own learner: a session that started pretrained (PPO at
    its fine-tuning rates, 1e-4 x 4 epochs) gives the from-scratch run PPO's from-scratch rates (3e-4 x 10), as
    ``seairl train --init scratch`` would; the phase-1 start and a session trained from scratch keep their own; SAC,
    whose defaults do not depend on the start, keeps the session's."""
    from seairl.core.config import FINETUNE_RATES, SCRATCH_RATES, preset, transfer_config
    cfg = preset("seairl", suite="ml5")
    assert (cfg.lr, cfg.ppo_epochs) == (FINETUNE_RATES["lr"], FINETUNE_RATES["ppo_epochs"])
    t = transfer_config(cfg, "ppo", "scratch")
    assert (t.lr, t.ppo_epochs) == (SCRATCH_RATES["lr"], SCRATCH_RATES["ppo_epochs"])
    assert transfer_config(cfg, "ppo", "phase1") == cfg
    own = preset("seairl", suite="ml5", init="scratch", lr=5e-5)
    assert transfer_config(own, "ppo", "scratch") == own
    sac = preset("seairl", suite="ml5", learner="sac", sac_lr=1e-3)
    assert transfer_config(sac, "sac", "scratch") == sac


def test_transfer_freezes_the_checkpoint_it_is_given(hopper_session, capsys):
    """``seairl transfer --checkpoint`` (AIRL's App. D.3: transfer an earlier reward): a missing checkpoint is refused
    before any folder is made, naming it; a given one is recorded in run.json and appended to the default name, and
    its reward is the one the new policy is trained on (the first rollout's learned reward differs from the latest
    checkpoint's, the same seed and start otherwise)."""
    from seairl.io.sessions import SessionError
    from seairl.run.cli import transfer_

    kw = dict(steps=64, init="scratch", eval_every=0, eval_episodes=1, eval_seed=5_000_000, scenarios="train")
    with pytest.raises(SessionError, match="--checkpoint ckpt-999999.pt: no such checkpoint"):
        transfer_(hopper_session, checkpoint="ckpt-999999.pt", **kw)
    assert not (hopper_session / "transfer").exists() or not any("999999" in p.name for p in (hopper_session / "transfer").iterdir())
    transfer_(hopper_session, checkpoint="ckpt-000000.pt", **kw)
    transfer_(hopper_session, name="latest", **kw)
    capsys.readouterr()
    run = json.loads((hopper_session / "transfer" / "scratch-train-ckpt-000000" / "run.json").read_text())
    assert run["checkpoint"] == "ckpt-000000.pt"
    first = {n: read_table(hopper_session / "transfer" / n, "metrics").iloc[0] for n in ("scratch-train-ckpt-000000", "latest")}
    assert first["scratch-train-ckpt-000000"]["reward/r_hat_mean"] != pytest.approx(first["latest"]["reward/r_hat_mean"])
