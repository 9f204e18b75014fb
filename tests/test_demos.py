import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from seairl.data.demos import ARRAY_KEYS, DatasetError, collect_demos, load_demos, save_demos


@pytest.fixture(scope="module")
def ml5_demos():
    return collect_demos("ml5", 1, seed=3, progress=False)


def test_round_trip_exact(ml5_demos, tmp_path):
    p = save_demos(ml5_demos, tmp_path / "d.npz")
    back = load_demos(p, suite="ml5")
    for k in ARRAY_KEYS:
        a, b = getattr(ml5_demos, k), getattr(back, k)
        assert a.dtype == b.dtype and np.array_equal(a, b), k
    assert back.meta["phase_names"] == ml5_demos.meta["phase_names"]
    assert back.meta["version"] == 1 and back.meta["suite"] == "ml5"


def test_fingerprint_names_the_rows_learned_from(ml5_demos):
    """The same rows give the same SHA-256 whatever else the set carries (reward, success, true phase, meta); one
    changed action or one episode fewer gives another."""
    import dataclasses

    from seairl.data.demos import fingerprint, select_episodes
    d = ml5_demos
    same = dataclasses.replace(d, reward=d.reward * 0, true_phase=d.true_phase * 0 - 1, meta={**d.meta, "x": 1})
    assert fingerprint(d) == fingerprint(same) and len(fingerprint(d)) == 64
    moved = d.action.copy()
    moved[3, 0] += 1e-3
    assert fingerprint(dataclasses.replace(d, action=moved)) != fingerprint(d)
    assert fingerprint(select_episodes(d, [0, 1, 2, 3])) != fingerprint(d)


def test_contents(ml5_demos):
    d = ml5_demos
    assert d.num_episodes == 5 and len(d) == 5 * 200
    assert set(d.meta["scenarios"]) == set(d.meta["all_scenarios"][:5])
    assert np.all(d.meta["episode_success"])
    for sl in d.episode_slices():
        np.testing.assert_array_equal(d.obs[sl][1:], d.next_obs[sl][:-1])
        assert d.truncated[sl][-1] and not d.truncated[sl][:-1].any()
    assert len(np.unique(d.true_phase)) >= 2


def test_missing_truncated_wrong_version_other_suite(ml5_demos, tmp_path):
    with pytest.raises(DatasetError, match="nope.npz.*does not exist"):
        load_demos(tmp_path / "nope.npz")
    p = save_demos(ml5_demos, tmp_path / "d.npz")
    raw = p.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DatasetError, match="cut.npz.*truncated or corrupt"):
        load_demos(cut)
    with pytest.raises(DatasetError, match="holds suite 'ml5'.*not 'mt10'"):
        load_demos(p, suite="mt10")
    old = tmp_path / "old.npz"
    import json
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta")))
    meta["version"] = 99
    np.savez(old, meta=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(DatasetError, match="old.npz.*version 99"):
        load_demos(old)


def test_interrupted_write_leaves_no_complete_looking_file(tmp_path):
    out = tmp_path / "big.npz"
    code = ("import sys; from seairl.data import demos as D\n"
            "import numpy as np, time\n"
            "orig = np.savez\n"
            "def slow(f, **kw):\n"
            "    f.write(b'PK partial'); f.flush(); print('writing', flush=True); time.sleep(60)\n"
            "D.np.savez = slow\n"
            "d = D.collect_demos('fetch', 1, progress=False)\n"
            f"D.save_demos(d, {str(out)!r})\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists()


@pytest.mark.parametrize("suite", ["hopper", "walker", "fetch", "mt10", "ml5"])
def test_cli_demos_every_suite(suite, tmp_path):
    out = tmp_path / f"{suite}.npz"
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--suite", suite,
                        "--episodes-per-scenario", "1", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    d = load_demos(out, suite=suite)
    assert d.num_episodes == len(d.meta["scenarios"])


def test_cli_errors_are_clear(tmp_path):
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--suite", "mt10",
                        "--scenario", "push-v9", "--out", str(tmp_path / "x.npz")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "push-v9" in r.stderr and "valid:" in r.stderr


def test_ensure_demos_makes_only_the_default_file_and_the_trainer_only_reads(ml5_demos, tmp_path, monkeypatch):
    """`seairl train` (and Python callers) make data/<suite>_demos.npz with ensure_demos; the trainer
    itself never makes demonstrations: a missing file is an error naming it and how to make it."""
    from seairl.core.config import preset
    from seairl.data.demos import ensure_demos, load_training_demos
    from seairl.training.trainer import Trainer

    monkeypatch.chdir(tmp_path)
    cfg = preset("gail", suite="ml5", demo_episodes_per_scenario=1, sessions_dir=str(tmp_path / "s"))
    assert cfg.demos == "data/ml5_demos.npz"
    with pytest.raises(DatasetError, match=r"data/ml5_demos.npz: does not exist .*ensure_demos"):
        Trainer(cfg, progress=False)
    assert not (tmp_path / "data").exists()
    elsewhere = preset("gail", suite="ml5", demos=str(tmp_path / "other.npz"))
    ensure_demos(elsewhere, progress=False)             # not the default file: left to the trainer's error
    assert not (tmp_path / "other.npz").exists()
    with pytest.raises(DatasetError, match="other.npz: does not exist .*seairl demos --suite ml5"):
        Trainer(elsewhere, progress=False)
    ensure_demos(cfg, progress=False)
    d = load_demos(tmp_path / "data" / "ml5_demos.npz", suite="ml5")
    assert d.num_episodes == 5
    mtime = (tmp_path / "data" / "ml5_demos.npz").stat().st_mtime_ns
    ensure_demos(cfg, progress=False)                   # an existing file is kept
    assert (tmp_path / "data" / "ml5_demos.npz").stat().st_mtime_ns == mtime
    assert Trainer(cfg, progress=False).demos.num_episodes == 5
    # restricted to the configured scenarios; a scenario without episodes is named
    p = save_demos(ml5_demos, tmp_path / "d.npz")
    one = load_training_demos(str(p), "ml5", ("door-unlock-v3",))
    assert set(np.array(one.meta["all_scenarios"])[one.scenario]) == {"door-unlock-v3"} and one.num_episodes == 1
    with pytest.raises(DatasetError, match="no episodes of \\['door-lock-v3'\\]"):
        load_training_demos(str(p), "ml5", ("door-unlock-v3", "door-lock-v3"))
    with pytest.raises(DatasetError, match="no built-in expert"):
        ensure_demos(preset("gail", suite="gym:InvertedPendulum-v5"), progress=False)


def test_demos_never_replace_a_file_and_reused_default_files_hold_what_their_name_says(ml5_demos, tmp_path,
                                                                                       monkeypatch):
    """`seairl demos --out X.npz` refuses an existing X (sessions name their demonstrations by path);
    --overwrite moves the old file to .trash/ first. A default file the project reuses by its name
    (data/<suite>_demos.npz) that holds other demonstrations — another episode count, subsampled, fewer
    scenarios — is an error naming it, not silently trained on under the config's 20 per scenario."""
    from seairl.core.config import preset
    from seairl.data.demos import check_made_demos, ensure_demos, subsample

    out = tmp_path / "mine.npz"
    save_demos(ml5_demos, out)
    before = out.read_bytes()
    cmd = [sys.executable, "-m", "seairl.cli", "demos", "--suite", "ml5", "--scenario", "door-unlock-v3",
           "--episodes-per-scenario", "1", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "mine.npz already exists" in r.stderr and "--overwrite" in r.stderr, r.stderr[-800:]
    assert out.read_bytes() == before
    r = subprocess.run(cmd + ["--overwrite"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    trashed = list((tmp_path / ".trash").glob("mine-*.npz"))
    assert len(trashed) == 1 and trashed[0].read_bytes() == before
    assert load_demos(out, suite="ml5").num_episodes == 1

    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    default = tmp_path / "data" / "ml5_demos.npz"
    save_demos(ml5_demos, default)                      # 1 episode per scenario
    ensure_demos(preset("gail", suite="ml5", demo_episodes_per_scenario=1), progress=False)   # as asked: fine
    with pytest.raises(DatasetError, match=r"data/ml5_demos.npz: .*holds 1 episodes per scenario \(this run asks for 20\)"):
        ensure_demos(preset("gail", suite="ml5"), progress=False)
    save_demos(subsample(ml5_demos, 20, seed=0), default)
    with pytest.raises(DatasetError, match="subsampled"):
        ensure_demos(preset("gail", suite="ml5", demo_episodes_per_scenario=1), progress=False)
    save_demos(load_training_demos_one(ml5_demos), default)
    with pytest.raises(DatasetError, match="scenarios \\['door-unlock-v3'\\]"):
        check_made_demos(default, "ml5", 1)
    # a file under another name is the user's own choice: never checked
    ensure_demos(preset("gail", suite="ml5", demos=str(out)), progress=False)


def load_training_demos_one(demos):
    """``demos`` restricted to its first scenario, with its metadata saying so (as `--scenario` makes it)."""
    from seairl.data.demos import Demos

    names = np.array(demos.meta["all_scenarios"])[demos.scenario]
    keep = names == demos.meta["scenarios"][0]
    return Demos(**{k: getattr(demos, k)[keep] for k in ARRAY_KEYS},
                 meta=dict(demos.meta, scenarios=[demos.meta["scenarios"][0]]))


def test_subsample_keeps_exact_transitions_and_the_terminal_one(demo_dir, tmp_path):
    """DAC's protocol: every k-th transition of each episode from a random offset < k, each with its
    own real s' and flags, plus every terminal transition (its absorbing information); the CLI
    writes it with --episodes N --subsample k and a training session reads it."""
    import subprocess
    import sys
    from seairl.data.demos import load_demos, subsample
    d = load_demos(demo_dir / "hopper_demos.npz")
    d.terminated[d.episode_slices()[0].stop - 1] = True        # make episode 0 end in a termination
    sub = subsample(d, 20, seed=3)
    assert sub.meta["subsample"] == {"every": 20, "seed": 3, "transitions_before": len(d)}
    assert sub.num_episodes == d.num_episodes
    for e, sl in enumerate(d.episode_slices()):
        full_obs = d.obs[sl]
        kept = sub.obs[sub.episode == e]
        idx = [int(np.flatnonzero((full_obs == o).all(1))[0]) for o in kept]
        off, n = idx[0], len(full_obs)
        want = list(range(off, n, 20))
        if d.terminated[sl.stop - 1] and want[-1] != n - 1:
            want.append(n - 1)                                   # the terminal transition is always kept
        assert 0 <= off < 20 and idx == want
        for j, i in enumerate(idx):          # s, a, s' and the flags are the original row's
            for k in ("action", "next_obs", "terminated", "truncated", "reward"):
                np.testing.assert_array_equal(getattr(sub, k)[sub.episode == e][j], getattr(d, k)[sl][i])
        if d.terminated[sl.stop - 1]:
            assert idx[-1] == len(full_obs) - 1 and sub.terminated[sub.episode == e][-1]
    assert sub.meta["episode_return"] == d.meta["episode_return"]
    out = tmp_path / "few.npz"
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--import", str(demo_dir / "hopper_demos.npz"),
                        "--episodes", "1", "--subsample", "20", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    few = load_demos(out)
    n0 = d.episode_slices()[0].stop                              # episode 0 of the file (untouched on disk)
    assert few.num_episodes == 1 and len(few) in (n0 // 20, n0 // 20 + 1)
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--import", str(out), "--subsample", "0",
                        "--out", str(tmp_path / "bad.npz")], capture_output=True, text=True)
    assert r.returncode != 0 and "subsample" in r.stderr
    from conftest import tiny_config
    from seairl.training.trainer import Trainer
    for algo in ("gail", "seairl"):          # both kinds of preset train on subsampled demonstrations
        cfg = tiny_config(algo, "hopper", demo_dir, tmp_path / "s", demos=str(out), session=f"{algo}-few")
        Trainer(cfg, progress=False).train()
        assert (tmp_path / "s" / f"{algo}-few" / "checkpoints").is_dir()


def test_drop_falls_leaves_out_the_experts_falls_and_says_so(demo_dir, tmp_path, monkeypatch):
    """--drop-falls (DAC's few-demonstration protocol on Walker2d, whose expert falls in 3 of 20 episodes):
    the episodes that end terminated before the time limit go, every other episode's rows stay exactly as
    they were (renumbered), the file records which went with their returns, and its episodes-per-scenario
    count is the kept one — so neither it nor a `--episodes N` cut (which used to keep the old count) passes
    for a default file. On a manipulation suite the option is an error naming it."""
    from seairl.data.demos import check_made_demos, drop_falls, fell, first_episodes
    d = load_demos(demo_dir / "hopper_demos.npz")
    assert d.num_episodes == 2
    sl0, sl1 = d.episode_slices()
    d.terminated[sl0.stop - 1], d.truncated[sl0.stop - 1] = True, False        # episode 0: a fall
    d.terminated[sl1.stop - 1], d.truncated[sl1.stop - 1] = False, True        # episode 1: the time limit
    assert fell(d) == [0]
    kept = drop_falls(d)
    assert kept.num_episodes == 1 and kept.meta["episodes_per_scenario"] == 1
    assert kept.meta["dropped_falls"] == {"episodes": [0], "of": 2, "returns": [d.meta["episode_return"][0]]}
    assert kept.meta["episode_return"] == [d.meta["episode_return"][1]]
    np.testing.assert_array_equal(kept.obs, d.obs[sl1])
    assert (kept.episode == 0).all()
    d.truncated[sl0.stop - 1] = True                    # terminated and truncated at once: not a fall
    assert fell(d) == []
    d.truncated[sl0.stop - 1] = False
    d.terminated[sl1.stop - 1], d.truncated[sl1.stop - 1] = True, False
    with pytest.raises(DatasetError, match="every one of the 2 .* ends in a fall"):
        drop_falls(d)

    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    default = tmp_path / "data" / "hopper_demos.npz"
    save_demos(first_episodes(load_demos(demo_dir / "hopper_demos.npz"), 1), default)
    with pytest.raises(DatasetError, match=r"holds 1 episodes per scenario \(this run asks for 2\)"):
        check_made_demos(default, "hopper", 2)
    src = tmp_path / "fallen.npz"
    d.terminated[sl1.stop - 1], d.truncated[sl1.stop - 1] = False, True   # episode 0 falls again
    save_demos(d, src)
    out = tmp_path / "data" / "walked.npz"
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--import", str(src), "--drop-falls",
                        "--episodes", "1", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "left out 1 of 2 episodes in which the expert fell" in r.stdout, r.stderr[-1500:]
    walked = load_demos(out)
    np.testing.assert_array_equal(walked.obs, d.obs[sl1])
    default.write_bytes(out.read_bytes())
    with pytest.raises(DatasetError, match="fell left out"):
        check_made_demos(default, "hopper", 1)
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--suite", "mt10", "--drop-falls",
                        "--episodes", "1", "--out", str(tmp_path / "mt.npz")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode != 0 and "--drop-falls is for locomotion suites" in r.stderr, r.stderr[-1500:]
    assert not (tmp_path / "mt.npz").exists()


def test_episode_length_truncates_the_experts_episodes(ml5_demos, tmp_path):
    """`seairl demos --episode-length N`: every episode of the built-in expert ends at N steps (Meta-World never
    terminates), and the file says so; with --import / --from-sb3 it is refused, naming both options."""
    out = tmp_path / "short.npz"
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--suite", "ml5", "--scenario", "door-unlock-v3",
                        "--episodes", "2", "--episode-length", "40", "--keep-failed", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    d = load_demos(out, suite="ml5")
    assert d.meta["episode_length"] == 40 and d.num_episodes == 2
    assert [s.stop - s.start for s in d.episode_slices()] == [40, 40]
    assert ml5_demos.meta["episode_length"] == 200            # 0: the suite's own
    save_demos(ml5_demos, tmp_path / "full.npz")
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "demos", "--import", str(tmp_path / "full.npz"),
                        "--episode-length", "40", "--out", str(tmp_path / "x.npz")], capture_output=True, text=True)
    assert r.returncode == 2 and "--episode-length" in r.stderr and "--import" in r.stderr, r.stderr[-1000:]
    with pytest.raises(ValueError, match="--episode-length must be >= 0"):
        collect_demos("ml5", 1, episode_length=-3, progress=False)
