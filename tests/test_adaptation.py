"""Adaptation from an earlier session (issue 53): ``seairl train --start-from SESSION`` on new scenarios'
demonstrations starts from that session's networks instead of pretraining, refuses a session whose networks
cannot fit before anything is written, and only reads the session it starts from."""
from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
import torch
from conftest import tiny_config

NEW = ("door-lock-v3",)          # an ML5 transfer scenario: none of the phase-1 session's demonstrations


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(folder).rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def phase1(demo_dir, tmp_path_factory):
    """A tiny finished SEAIRL session on ML5's train scenarios, and one demonstration of a transfer scenario."""
    from seairl.data.demos import collect_demos, save_demos
    from seairl.training.trainer import Trainer
    d = tmp_path_factory.mktemp("adapt")
    Trainer(tiny_config("seairl", "ml5", demo_dir, d / "sessions", session="phase1"), progress=False).train()
    new = d / "new_demos.npz"
    save_demos(collect_demos("ml5", 1, progress=False, scenarios=NEW), new)
    return d / "sessions" / "phase1", new


def test_adaptation_starts_from_the_sessions_networks_and_never_writes_into_it(phase1, demo_dir, tmp_path, monkeypatch):
    import seairl.training.trainer as T
    from seairl.io.sessions import list_checkpoints, load_checkpoint, read_config
    root, new = phase1
    before = snapshot(root)
    start = load_checkpoint(list_checkpoints(root)[-1])

    def no_pretraining(*a, **k):
        raise AssertionError("an adaptation run fitted a start of its own")
    monkeypatch.setattr(T, "initialise", no_pretraining)
    cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path, session="adapted", scenarios=NEW, demos=str(new),
                      start_from=str(root))
    tr = T.Trainer(cfg, progress=False)
    tr.train()
    out = tmp_path / "adapted"
    assert read_config(out).start_from == str(list_checkpoints(root)[-1].absolute())      # which file, recorded
    first = load_checkpoint(list_checkpoints(out)[0])                  # iteration 0: before any update
    assert first["iteration"] == 0
    for k, v in start["models"].items():                               # every network and the normaliser
        if k.startswith("potential_target."):                          # Φ' ← Φ at the start, as after pretraining
            v = start["models"][k.replace("potential_target.", "potential.")]
        assert torch.equal(first["models"][k], v), k
    last = load_checkpoint(list_checkpoints(out)[-1])
    assert last["iteration"] > 0
    posterior = [k for k in start["models"] if k.startswith("posterior.")]
    assert posterior and all(torch.equal(last["models"][k], start["models"][k]) for k in posterior)   # Q frozen
    assert not all(torch.equal(last["models"][k], start["models"][k]) for k in start["models"] if k.startswith("reward."))
    assert first["reward_scale"] == pytest.approx(start["reward_scale"])     # σ carried over
    assert tr.expert is not None and len(tr.expert) == len(tr.demos.obs)     # the new demonstrations, labelled
    assert snapshot(root) == before                                    # the earlier session: only read


def test_a_session_whose_networks_cannot_fit_is_refused_before_any_folder(phase1, demo_dir, tmp_path, capsys):
    from seairl.core.config import ConfigError
    from seairl.run.cli import main
    from seairl.training.trainer import Trainer
    root, new = phase1
    before = snapshot(root)
    cases = [(dict(suite="mt10", scenarios=(), demos=str(demo_dir / "mt10_demos.npz")), "suite 'ml5'"),
             (dict(latent_dim=2), "latent_dim 3"),
             (dict(algo_preset="gail"), "algo 'seairl'"),
             (dict(start_from=str(tmp_path / "nowhere")), "not a session"),
             (dict(start_from=str(root / "checkpoints" / "ckpt-999999.pt")), "no such checkpoint"),
             (dict(init="scratch"), "--init pretrained")]
    for over, says in cases:
        algo = over.pop("algo_preset", "seairl")
        kw = {**dict(session="never", scenarios=NEW, demos=str(new), start_from=str(root)), **over}
        with pytest.raises(ConfigError, match="start-from") as e:
            Trainer(tiny_config(algo, kw.pop("suite", "ml5"), demo_dir, tmp_path, **kw), progress=False)
        assert says in str(e.value), (over, str(e.value))
        assert not (tmp_path / "never").exists()
    with pytest.raises(SystemExit) as e:                               # the command line: exit 2, named
        main(["train", "--suite", "ml5", "--scenarios", *NEW, "--demos", str(new), "--sessions-dir", str(tmp_path),
              "--session", "never", "--start-from", str(tmp_path / "nowhere")])
    assert e.value.code == 2 and "--start-from" in capsys.readouterr().err
    assert not (tmp_path / "never").exists() and snapshot(root) == before


def test_a_resumed_adaptation_session_continues_from_its_own_checkpoint(phase1, demo_dir, tmp_path):
    """Resuming reads the adaptation session's checkpoint; the earlier session is not needed any more."""
    import shutil

    from seairl.training.trainer import Trainer
    root, new = phase1
    copy = tmp_path / "copy-of-phase1"
    shutil.copytree(root, copy)
    cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path, session="adapted", scenarios=NEW, demos=str(new),
                      start_from=str(copy), steps=64)
    Trainer(cfg, progress=False).train()
    shutil.rmtree(copy)
    tr = Trainer.resume(tmp_path / "adapted", progress=False, steps=128)
    assert tr.iteration > 0                     # from its own checkpoint, not from the (deleted) earlier session
    tr.train()
    assert tr.env_steps >= 128



@pytest.fixture(scope="module")
def study(phase1, demo_dir, tmp_path_factory):
    """A folder as ``experiments/adapt_study.sh`` leaves it (tiny): the phase-1 session with an environment-reward
    oracle run named as the study names it and another oracle, a session adapted from it and one from scratch,
    both on one demonstration of a transfer scenario, each with its final evaluation."""
    import shutil

    from seairl.training.evaluation import evaluate_session
    from seairl.training.trainer import Trainer
    from seairl.training.transfer import transfer
    root, new = phase1
    folder = tmp_path_factory.mktemp("study")
    shutil.copytree(root, folder / "phase1", ignore=shutil.ignore_patterns("recording*.rrd"))
    for name, start in (("adapt-seairl", str(root)), ("scratch-seairl", "")):
        Trainer(tiny_config("seairl", "ml5", demo_dir, folder, session=name, scenarios=NEW, demos=str(new),
                            start_from=start), progress=False).train()
        evaluate_session(folder / name, episodes=1, seed=2_000_000, name="final")
    ran = transfer(folder / "phase1", steps=64, eval_every=1, eval_episodes=1, progress=False, reward="env",
                   name="oracle-adapt-1k")
    transfer(folder / "phase1", steps=64, eval_every=1, eval_episodes=1, progress=False, reward="env",
             name="oracle-other")              # another oracle (not the study's name): no row
    return folder, new, ran


def test_the_adaptation_reader_finds_adapted_and_scratch_rows_with_their_k_and_the_oracle(study):
    """``seairl.analysis.adaptation``: a session on transfer scenarios is a row — adapted if it started from
    another session, else from scratch — with k the demonstrations per scenario it learned from (its
    demos.json); a phase-1 session's ``oracle-adapt*`` transfer run is the oracle; a train-scenario session is
    no row. The table and the mean curves read the same rows."""
    import json

    import pandas as pd

    from seairl.analysis.adaptation import adaptation_runs, adaptation_table, mean_curves
    from seairl.io.sessions import SessionError, read_demos
    folder, new, ran = study
    got = read_demos(folder / "adapt-seairl")
    assert {k: v for k, v in got.items() if k not in ("expert_level", "sha256", "code")} == {
        "file": str(new), "episodes_per_scenario": {NEW[0]: 1}, "transitions": got["transitions"]}
    runs = adaptation_runs(folder)
    assert sorted(runs["row"]) == ["adapted seairl", "from scratch seairl", "oracle"]
    rows = runs.set_index("row")
    assert rows.loc["adapted seairl", "k"] == 1 and rows.loc["from scratch seairl", "k"] == 1
    assert rows.loc["oracle", "final"] == ran["final_success"] and pd.isna(rows.loc["oracle", "k"])
    final = json.loads((folder / "adapt-seairl" / "eval" / "final.json").read_text())["mean_success_rate"]
    assert rows.loc["adapted seairl", "final"] == final                 # the final evaluation's, not the curve's
    assert rows.loc["adapted seairl", "curve"][0][0] == 0 and rows.loc["adapted seairl", "env_steps"] > 0
    table = adaptation_table(runs)
    assert list(table["row"]) == ["adapted seairl", "from scratch seairl", "oracle"]
    with pytest.raises(SessionError, match="no such folder"):
        adaptation_runs(folder / "nowhere")
    assert set(mean_curves(runs)) == {(1, "adapted seairl"), (1, "from scratch seairl"), (None, "oracle")}


def test_a_session_the_reader_cannot_read_is_left_out_not_fatal(study, tmp_path):
    """A broken demos.json, status.json or evals table in one session of the folder leaves that session out
    of the rows; the rest are read."""
    import shutil

    from seairl.analysis.adaptation import adaptation_runs
    folder, _, _ = study
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    for name, f in (("adapt-seairl", "demos.json"), ("scratch-seairl", "status.json")):
        (copy / name / f).write_text("{not json")
    assert sorted(adaptation_runs(copy)["row"]) == ["oracle"]
    shutil.copytree(folder / "adapt-seairl", copy / "adapt-again")
    (copy / "adapt-again" / "evals.parquet").write_bytes(b"not parquet")
    assert sorted(adaptation_runs(copy)["row"]) == ["oracle"]


def test_the_reward_transfer_page_shows_the_adaptation_curves_per_k(study):
    """The Reward transfer page on an adaptation folder with no frozen-reward run: one chart per k with the
    adapted, from-scratch and oracle curves, and the table of :func:`adaptation_table`."""
    import json

    from test_workbench import run_page

    from seairl.analysis.adaptation import adaptation_runs, adaptation_table
    folder, _, _ = study
    at = run_page("transfer", folder)
    assert any("Adaptation from k demonstrations" in h.value for h in at.subheader)
    (fig,) = [json.loads(el.proto.spec) for el in at.get("plotly_chart")]
    assert fig["layout"]["title"]["text"] == "k = 1"
    names = {t["name"] for t in fig["data"] if t.get("showlegend", True) is not False}
    assert names == {"adapted seairl (n=1)", "from scratch seairl (n=1)", "oracle (n=1)"}
    want = adaptation_table(adaptation_runs(folder))
    assert at.dataframe[0].value.to_dict("records") == want.to_dict("records")
