"""Bad input never starts work (issue 55): every input a user hands a command is checked first.

The matrix: for each input kind — a demonstrations ``.npz`` and a Minari dataset given to ``seairl train``,
a session's ``config.json`` read by ``seairl train --resume``, a Stable-Baselines3 checkpoint given to
``seairl demos --from-sb3``, and the command line's own options — each corruption is tried on the real
command (``seairl.run.cli.main``, in process), and must end with its named error, exit status 2, and
nothing written anywhere under the working folder (``sessions/``, ``data/``, the session resumed).
"""
from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import tiny_config

TINY = ["--num-envs", "2", "--rollout-steps", "32", "--minibatch-size", "32", "--ppo-epochs", "1",
        "--disc-updates", "2", "--eval-episodes", "1", "--pretrain-max-steps", "3", "--bc-iters", "3",
        "--episode-length", "50"]
SCN = ["--scenarios", "door-unlock-v3"]


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def refused(argv, match: str, work: Path, capsys) -> str:
    """Run ``seairl ARGV`` in ``work``; it must exit 2 saying ``match`` and change no file under ``work``."""
    from seairl.run.cli import main
    before = snapshot(work)
    with pytest.raises(SystemExit) as e:
        main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert e.value.code == 2, err
    assert match in err, err
    assert snapshot(work) == before, "a refused command wrote files"
    return err


# --- demonstrations (.npz) ---------------------------------------------------------------------------------
def _mutate(d, case):
    """``d`` (a Demos of ML5) with one corruption; returns (Demos or raw bytes, message the refusal names)."""
    from dataclasses import replace
    i = 7                                     # a row inside the first episode
    a = {k: v.copy() for k, v in d.arrays().items()}
    meta = dict(d.meta)
    if case == "nan-obs":
        a["obs"][i, 3] = np.nan; msg = "field 'obs' holds a non-finite value (NaN or inf) at row 7"
    elif case == "inf-next-obs":
        a["next_obs"][i, 0] = np.inf; msg = "field 'next_obs' holds a non-finite value (NaN or inf) at row 7"
    elif case == "nan-action":
        a["action"][i, 1] = np.nan; msg = "field 'action' holds a non-finite value"
    elif case == "nan-reward":
        a["reward"][i] = np.nan; msg = "field 'reward' holds a non-finite value"
    elif case == "action-3-dims":
        a["action"] = a["action"][:, :3]; msg = "field 'action' has shape"
    elif case == "obs-wrong-dims":
        a["obs"] = a["obs"][:, :-1]; a["next_obs"] = a["next_obs"][:, :-1]; msg = "field 'obs' has shape"
    elif case == "obs-int-dtype":
        a["obs"] = a["obs"].astype(np.int64); msg = "field 'obs' has dtype int64"
    elif case == "action-out-of-box":
        a["action"][i, 0] = 1.5; msg = "outside suite ml5's action box"
    elif case == "flags-not-bool":
        a["terminated"] = a["terminated"].astype(np.float32) * 2; msg = "field 'terminated' has dtype float32"
    elif case == "episode-never-ends":
        end = np.flatnonzero(np.diff(a["episode"]))[0]
        a["terminated"][end] = a["truncated"][end] = False; msg = "is neither terminated nor truncated"
    elif case == "episode-ends-twice":
        a["truncated"][i] = True; msg = "ends (terminated/truncated) at row 7"
    elif case == "terminated-and-truncated":
        end = np.flatnonzero(np.diff(a["episode"]))[0]
        a["terminated"][end] = a["truncated"][end] = True; msg = "both terminated and truncated"
    elif case == "shuffled-episodes":
        sl = d.episode_slices()
        order = [1, 0] + list(range(2, len(sl)))
        a = {k: np.concatenate([v[sl[j]] for j in order]) for k, v in a.items()}; msg = "is not 0, 1, 2, … in order"
    elif case == "unknown-scenario-id":
        a["scenario"][:] = 99; msg = "field 'scenario' is 99 at row 0"
    elif case == "unknown-scenario-name":
        meta["all_scenarios"] = ["no-such-task-v3"] + list(meta["all_scenarios"])[1:]
        msg = "that suite ml5 does not have"
    elif case == "zero-transitions":
        a = {k: v[:0] for k, v in a.items()}; msg = "hold no transitions"
    else:
        raise KeyError(case)
    return replace(d, **a, meta=meta), msg


NPZ_CASES = ["nan-obs", "inf-next-obs", "nan-action", "nan-reward", "action-3-dims", "obs-wrong-dims", "obs-int-dtype",
             "action-out-of-box", "flags-not-bool", "episode-never-ends", "episode-ends-twice",
             "terminated-and-truncated", "shuffled-episodes", "unknown-scenario-id", "unknown-scenario-name",
             "zero-transitions"]
RAW_CASES = {"missing-field": "missing arrays ['next_obs']", "truncated-file": "is truncated or corrupt",
             "empty-file": "is truncated or corrupt", "not-npz": "is truncated or corrupt",
             "wrong-suite": "holds suite 'hopper' demonstrations, not 'ml5'", "rows-mismatch": "do not have",
             "missing-file": "does not exist"}


@pytest.fixture()
def work(tmp_path, monkeypatch):
    w = tmp_path / "work"
    (w / "sessions").mkdir(parents=True)
    (w / "data").mkdir()
    monkeypatch.chdir(w)
    return w


def _train(demos, session="bad"):
    return ["train", "--algo", "gail", "--suite", "ml5", *SCN, "--demos", demos, "--sessions-dir", "sessions",
            "--session", session, "--steps", "64", *TINY]


@pytest.mark.parametrize("case", NPZ_CASES)
def test_a_corrupt_demonstrations_file_is_refused_before_any_folder(case, demo_dir, work, tmp_path, capsys):
    from seairl.data.demos import load_demos, save_demos
    bad, msg = _mutate(load_demos(demo_dir / "ml5_demos.npz"), case)
    path = save_demos(bad, tmp_path / "inputs" / f"{case}.npz")
    err = refused(_train(path), msg, work, capsys)
    assert str(path) in err                                  # the file is named
    assert not (work / "sessions" / "bad").exists()


@pytest.mark.parametrize("case", sorted(RAW_CASES))
def test_an_unreadable_demonstrations_file_is_refused_before_any_folder(case, demo_dir, work, tmp_path, capsys):
    src = demo_dir / "ml5_demos.npz"
    path = tmp_path / "inputs" / f"{case}.npz"
    path.parent.mkdir(exist_ok=True)
    if case == "missing-field":
        with np.load(src) as z:
            np.savez(path, **{k: z[k] for k in z.files if k != "next_obs"})
    elif case == "rows-mismatch":
        with np.load(src) as z:
            np.savez(path, **{k: (z[k][:-1] if k == "reward" else z[k]) for k in z.files})
    elif case == "truncated-file":
        path.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    elif case == "empty-file":
        path.write_bytes(b"")
    elif case == "not-npz":
        path.write_text("obs,action\n1,2\n")
    elif case == "wrong-suite":
        shutil.copy(demo_dir / "hopper_demos.npz", path)
    refused(_train(path), RAW_CASES[case], work, capsys)


# --- a Minari dataset --------------------------------------------------------------------------------------
@pytest.fixture()
def minari_path(tmp_path, monkeypatch):
    root = tmp_path / "minari"
    root.mkdir()
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


@pytest.mark.parametrize("case", ["nan-obs", "action-out-of-box", "unknown-scenario-id"])
def test_a_corrupt_minari_dataset_is_refused_before_any_folder(case, demo_dir, work, minari_path, capsys):
    from seairl.data.demos import load_demos
    from seairl.data.minari_io import save_minari
    bad, msg = _mutate(load_demos(demo_dir / "ml5_demos.npz"), case)
    if case == "nan-obs":                   # Minari stores s_0 … s_T once: a NaN in s_0 keeps one trajectory
        bad.obs[7, 3] = bad.next_obs[6, 3]
        bad.obs[0, 3] = np.nan
        msg = "field 'obs' holds a non-finite value (NaN or inf) at row 0"
    if case == "unknown-scenario-id":
        msg = "infos/scenario is 99"          # the Minari reader's own check, before ours
    save_minari(bad, f"seairl/bad-{case}-v0")
    refused(_train(f"minari:seairl/bad-{case}-v0"), msg, work, capsys)


def test_a_missing_minari_dataset_and_one_of_another_suite_are_refused(demo_dir, work, minari_path, capsys):
    from seairl.data.demos import load_demos
    from seairl.data.minari_io import save_minari
    refused(_train("minari:seairl/nothing-v0"), "is not on this machine", work, capsys)
    save_minari(load_demos(demo_dir / "hopper_demos.npz"), "seairl/hopper-v0")
    refused(_train("minari:seairl/hopper-v0"), "says suite 'hopper', not 'ml5'", work, capsys)


# --- a resumed session's config.json -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def finished_session(demo_dir, tmp_path_factory):
    from seairl.training.trainer import Trainer
    root = tmp_path_factory.mktemp("bad_input_sessions")
    cfg = tiny_config("gail", "ml5", demo_dir, root, session="done", steps=3 * 64, scenarios=("door-unlock-v3",))
    Trainer(cfg, progress=False).train()
    return root / "done"


CONFIG_CASES = {
    "truncated-json": (lambda t: t[: len(t) // 2], "is not valid JSON"),
    "empty-file": (lambda t: "", "is not valid JSON"),
    "newer-schema": (lambda t: json.dumps({**json.loads(t), "schema_version": 999}), "schema_version 999"),
    "steps-not-a-number": (lambda t: json.dumps({**json.loads(t), "steps": "many"}), "steps"),
    "nan-learning-rate": (lambda t: json.dumps({**json.loads(t), "lr": float("nan")}), "--lr"),
    "unknown-suite": (lambda t: json.dumps({**json.loads(t), "suite": "nosuchsuite"}), "nosuchsuite"),
    "negative-steps": (lambda t: json.dumps({**json.loads(t), "steps": -5}), "--steps"),
    "not-an-object": (lambda t: "[1, 2, 3]", "config.json"),
}


@pytest.mark.parametrize("case", sorted(CONFIG_CASES))
def test_a_corrupt_config_json_is_refused_on_resume_and_the_session_is_untouched(case, finished_session, work, capsys):
    sess = work / "sessions" / "done"
    shutil.copytree(finished_session, sess)
    edit, msg = CONFIG_CASES[case]
    cfg = sess / "config.json"
    cfg.write_text(edit(cfg.read_text()))
    refused(["train", "--resume", sess], msg, work, capsys)


# --- a Stable-Baselines3 checkpoint --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sb3_wrong(tmp_path_factory):
    """SB3 SAC checkpoints (never trained) whose spaces do not fit Hopper: Pendulum's (3 obs, 1 action), and one
    with Hopper's 11 observations but 2 actions."""
    import gymnasium as gym
    from stable_baselines3 import SAC

    class Two(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (11,), np.float32)
        action_space = gym.spaces.Box(-1, 1, (2,), np.float32)

        def reset(self, seed=None, options=None):
            return np.zeros(11, np.float32), {}

        def step(self, a):
            return np.zeros(11, np.float32), 0.0, False, False, {}

    d = tmp_path_factory.mktemp("sb3_wrong")
    SAC("MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs=dict(net_arch=[8]), device="cpu").save(d / "pendulum.zip")
    SAC("MlpPolicy", Two(), policy_kwargs=dict(net_arch=[8]), device="cpu").save(d / "two_actions.zip")
    return d


@pytest.mark.parametrize("case, msg", [("pendulum", "its observation space"), ("two_actions", "its action space"),
                                       ("empty", "not a Stable-Baselines3 .zip"), ("truncated", "not a Stable-Baselines3 .zip"),
                                       ("text", "not a Stable-Baselines3 .zip"), ("missing", "does not exist")])
def test_a_bad_sb3_checkpoint_is_refused_before_any_file(case, msg, sb3_wrong, work, tmp_path, capsys):
    path = tmp_path / "inputs" / f"{case}.zip"
    path.parent.mkdir(exist_ok=True)
    if case in ("pendulum", "two_actions"):
        shutil.copy(sb3_wrong / f"{case}.zip", path)
    elif case == "empty":
        path.write_bytes(b"")
    elif case == "truncated":
        src = (sb3_wrong / "pendulum.zip").read_bytes()
        path.write_bytes(src[: len(src) // 3])
    elif case == "text":
        path.write_text("not a model")
    refused(["demos", "--suite", "hopper", "--from-sb3", path, "--episodes", "1", "--out", "data/x.npz"], msg,
            work, capsys)


# --- the command line's options ------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, msg", [
    (["--steps", "-1"], "--steps"),
    (["--algo", "nosuch"], "--algo 'nosuch' is unknown"),
    (["--scenarios", "no-such-task-v3"], "no-such-task-v3"),
    (["--gamma", "1.5"], "--gamma"),
])
def test_a_bad_option_is_refused_before_any_folder(argv, msg, demo_dir, work, capsys):
    base = _train(demo_dir / "ml5_demos.npz")
    refused(base + argv, msg, work, capsys)


# --- resume from the newest readable checkpoint --------------------------------------------------------------
def test_resume_with_a_truncated_newest_checkpoint_names_it_and_resumes_from_an_older_one_on_request(
        finished_session, work, capsys):
    from seairl.io.sessions import list_checkpoints, read_resumes, read_table
    from seairl.run.cli import main
    sess = work / "sessions" / "done"
    shutil.copytree(finished_session, sess)
    ckpts = list_checkpoints(sess)
    assert len(ckpts) >= 2, ckpts
    newest, older = ckpts[-1], ckpts[-2]
    old_it = int(older.stem.split("-")[1])
    content = newest.read_bytes()
    newest.write_bytes(content[: len(content) // 2])
    truncated = newest.read_bytes()
    err = refused(["train", "--resume", sess], f"--from-checkpoint {old_it}", work, capsys)
    assert newest.name in err and "corrupt or truncated" in err
    # an iteration with no checkpoint is refused, nothing moved
    refused(["train", "--resume", sess, "--from-checkpoint", "12345"], "does not exist", work, capsys)
    steps = int(json.loads((sess / "config.json").read_text())["steps"])
    main(["train", "--resume", str(sess), "--from-checkpoint", str(old_it), "--steps", str(steps + 64)])
    out = capsys.readouterr().out
    assert f"moved {newest.name}" in out
    kept = [p for p in (work / "sessions" / ".trash").rglob("*.pt") if p.read_bytes() == truncated]
    assert len(kept) == 1                                     # the truncated file kept aside, not deleted
    its = read_table(sess, "metrics")["iteration"].tolist()
    assert its == list(range(its[0], its[-1] + 1))            # one row per iteration: continued from old_it
    assert its[-1] > int(newest.stem.split("-")[1]) - 1 and its.count(old_it + 1) == 1
    assert read_resumes(sess)[-1]["from_iteration"] == old_it
