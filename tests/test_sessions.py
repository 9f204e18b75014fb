import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import torch

from conftest import tiny_config
from seairl.io.recording import read_recording
from seairl.io.sessions import (SessionError, is_locked, list_checkpoints, list_sessions, load_checkpoint,
                             read_config, read_table, session_status)
from seairl.training.trainer import Trainer


@pytest.fixture(scope="module")
def recorded_session(demo_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("rec")
    os.environ["SEAIRL_RERUN"] = "on"
    try:
        cfg = tiny_config("seairl", "ml5", demo_dir, root, session="rec-seairl")
        Trainer(cfg, progress=False).train()
    finally:
        os.environ["SEAIRL_RERUN"] = "off"
    return root / cfg.session


def test_recording_holds_the_logged_scalars_and_path_class_ids(recorded_session):
    chunks = read_recording(recorded_session / "recording.rrd")
    metrics = read_table(recorded_session, "metrics")
    found = {}
    for ch in chunks:
        if ch.entity_path == "/losses/discriminator" and not ch.is_static:
            d = ch.to_record_batch().to_pydict()
            for it, v in zip(d["iteration"], d["Scalars:scalars"]):
                found[it] = v[0]
    assert found, "no losses/discriminator scalars in the recording"
    for it, v in found.items():
        assert v == pytest.approx(float(metrics.loc[metrics.iteration == it, "losses/discriminator"].iloc[0]), rel=1e-6)
    # the rollout path of the last evaluation: class ids = the runs of c in the saved rollout
    roll = np.load(recorded_session / "rollouts" / "it000002.npz")
    c = roll["door-unlock-v3/c"]
    runs = [int(c[0])] + [int(b) for a, b in zip(c[:-1], c[1:]) if a != b]
    strips = []
    for ch in chunks:
        if ch.entity_path == "/rollout/door-unlock-v3/ee_path":
            d = ch.to_record_batch().to_pydict()
            strips += list(zip(d["iteration"], d["LineStrips3D:class_ids"]))
    assert (2, runs) in [(it, list(ids)) for it, ids in strips]
    # body transforms of real MuJoCo bodies on the frame timeline, geometry static
    kinds = {(ch.entity_path.split("/")[3] if ch.entity_path.count("/") >= 3 else "", ch.is_static) for ch in chunks
             if ch.entity_path.startswith("/rollout/door-unlock-v3/bodies")}
    assert ("bodies", True) in kinds and ("bodies", False) in kinds


def test_sigkill_then_resume_keeps_metrics_continuous(demo_dir, tmp_path):
    cfg = tiny_config("eairl", "ml5", demo_dir, tmp_path, steps=40 * 64, eval_every=0, checkpoint_every=3,
                      session="killed")
    cfg_path = tmp_path / "cfg.json"
    import dataclasses
    cfg_path.write_text(json.dumps(dataclasses.asdict(cfg)))
    code = ("import json, sys; from seairl.core.config import TrainConfig; from seairl.training.trainer import Trainer\n"
            f"cfg = TrainConfig.from_dict(json.load(open({str(cfg_path)!r})))\n"
            "Trainer(cfg, progress=False).train()\n")
    proc = subprocess.Popen([sys.executable, "-c", code], env={**os.environ, "SEAIRL_RERUN": "on"})
    root = tmp_path / "killed"
    deadline = time.time() + 300
    while time.time() < deadline:
        try:
            m = pd.read_parquet(root / "metrics.parquet")
            if len(m) >= 8:
                break
        except Exception:
            pass
        time.sleep(0.2)
    # the recording is readable while the run is going (flushed every iteration) ...
    live = {it for ch in read_recording(root / "recording.rrd") if ch.entity_path == "/losses/discriminator"
            for it in ch.to_record_batch().to_pydict()["iteration"]}
    assert live, "no scalars in the recording of a running session"
    assert is_locked(root)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert session_status(root)["state"] == "crashed"
    assert not is_locked(root)              # the kernel released the lock with the process: resumable at once
    # ... and after the crash
    after_kill = {it for ch in read_recording(root / "recording.rrd") if ch.entity_path == "/losses/discriminator"
                  for it in ch.to_record_batch().to_pydict()["iteration"]}
    assert live <= after_kill
    ck = list_checkpoints(root)[-1]
    ck_iter = int(load_checkpoint(ck)["iteration"])
    before = read_table(root, "metrics")
    tr = Trainer.resume(root, progress=False, steps=(ck_iter + 4) * 64)
    assert tr.iteration == ck_iter and is_locked(root)       # the resumed writer holds the lock
    tr.train()
    after = read_table(root, "metrics")
    assert list(after["iteration"]) == list(range(0, ck_iter + 5))            # continuous, no duplicates
    pd.testing.assert_frame_equal(after[after.iteration <= ck_iter].reset_index(drop=True),
                                  before[before.iteration <= ck_iter].reset_index(drop=True)[after.columns.intersection(before.columns)],
                                  check_like=True)
    final = load_checkpoint(list_checkpoints(root)[-1])
    assert final["iteration"] == ck_iter + 4
    assert session_status(root)["state"] == "finished"


def test_corrupt_files_are_named_and_listing_still_works(demo_dir, tmp_path):
    good = tiny_config("gail", "ml5", demo_dir, tmp_path, session="good")
    Trainer(good, progress=False).train()
    for name in ("badckpt", "badmetrics", "newer"):
        Trainer(tiny_config("gail", "ml5", demo_dir, tmp_path, session=name), progress=False).train()
    ck = list_checkpoints(tmp_path / "badckpt")[-1]
    ck.write_bytes(ck.read_bytes()[:1000])
    with pytest.raises(SessionError, match=f"checkpoint {ck}.*corrupt or truncated"):
        load_checkpoint(ck)
    mp = tmp_path / "badmetrics" / "metrics.parquet"
    mp.write_bytes(mp.read_bytes()[:200])
    with pytest.raises(SessionError, match="metrics.parquet is corrupt or half-written"):
        read_table(tmp_path / "badmetrics", "metrics")
    cp = tmp_path / "newer" / "config.json"
    d = json.loads(cp.read_text()); d["schema_version"] = 99; cp.write_text(json.dumps(d))
    with pytest.raises(SessionError, match="config.json has schema_version 99"):
        read_config(tmp_path / "newer")
    rows = {r["name"]: r for r in list_sessions(tmp_path)}
    assert rows["good"]["state"] == "finished"
    for name in ("badckpt", "badmetrics", "newer"):
        assert rows[name]["state"] == "corrupt" and name in rows[name]["error"]


def test_a_checkpoint_pruned_while_being_read_is_not_corruption(demo_dir, tmp_path, monkeypatch):
    """A running session prunes old checkpoints as it writes new ones, so the newest file a reader
    listed can be gone when it opens it (seen: ``seairl sessions`` called a running session corrupt
    on a loaded machine). Readers list again; a checkpoint that is there and does not load stays an error."""
    import seairl.io.sessions as S
    from seairl.training.evaluation import evaluate_session

    root = tmp_path / "run"
    Trainer(tiny_config("gail", "ml5", demo_dir, tmp_path, session="run"), progress=False).train()
    real = S.list_checkpoints
    newest = real(root)[-1]
    calls = {"n": 0}

    def listing_that_raced(r):        # the first listing of each read names a file pruned just after
        calls["n"] += 1
        found = real(r)
        return found + [found[-1].with_name("ckpt-999999.pt")] if calls["n"] % 2 else found

    monkeypatch.setattr(S, "list_checkpoints", listing_that_raced)
    assert S.load_latest_checkpoint(root)[0] == newest
    calls["n"] = 0
    st = S.session_status(root)
    assert st["state"] == "finished", st
    calls["n"] = 1      # the next listing races
    m, _, ck = S.load_models(root)
    assert ck["iteration"] == S.load_checkpoint(newest)["iteration"]
    calls["n"] = 1
    out = evaluate_session(root, None, 1, 0, name="raced")
    assert out["checkpoint"] == newest.name and out["iteration"] == S.load_checkpoint(newest)["iteration"]
    monkeypatch.setattr(S, "list_checkpoints", real)
    newest.write_bytes(newest.read_bytes()[:1000])      # there, but truncated: still corrupt
    with pytest.raises(SessionError, match="corrupt or truncated"):
        S.load_latest_checkpoint(root)


def test_pickled_objects_in_checkpoints_are_refused(tmp_path):
    class Evil:
        def __reduce__(self):
            return (os.system, ("echo pwned",))
    p = tmp_path / "ckpt-000001.pt"
    torch.save({"models": {}, "payload": Evil()}, p)
    with pytest.raises(SessionError, match="refusing to unpickle"):
        load_checkpoint(p)


def test_sessions_cli_lists(recorded_session):
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "sessions", "--sessions-dir",
                        str(recorded_session.parent)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "rec-seairl" in r.stdout and "finished" in r.stdout


def test_recording_knows_each_rollouts_frames_and_workspace(recorded_session):
    """recorded_rollouts reads back, per scenario, the frames of each logged rollout and the workspace box
    its 3-D view is framed on; rollout_blueprint opens the one at or before an iteration."""
    from seairl.io.recording import recorded_rollouts, rollout_blueprint, workspace_eye
    rrd = recorded_session / "recording.rrd"
    spaces, frames = recorded_rollouts(rrd)
    roll = np.load(recorded_session / "rollouts" / "it000002.npz")
    scenarios = sorted({k.split("/")[0] for k in roll.files})
    assert sorted(spaces) == sorted(frames) == scenarios
    for scn in scenarios:
        first, last = frames[scn][2]
        assert last - first + 1 == len(roll[f"{scn}/c"])
        ee = roll[f"{scn}/ee"]
        lo, hi = np.array(spaces[scn].lo), np.array(spaces[scn].hi)
        assert (ee >= lo - 1e-6).all() and (ee <= hi + 1e-6).all(), scn
        eye, target = workspace_eye(spaces[scn])
        assert (lo <= target).all() and (target <= hi).all() and eye[2] > target[2]
    its = list(frames[scenarios[0]])
    _, it, fr = rollout_blueprint(rrd, scenarios[0], its[-1] + 100)
    assert it == its[-1] and fr == frames[scenarios[0]][it]
    with pytest.raises(ValueError, match="no rollout of scenario 'nope'"):
        rollout_blueprint(rrd, "nope", 0)


def test_the_served_copy_holds_one_rollout_and_the_training_curves(recorded_session):
    """Issue 54: the Latent timeline page serves a copy of the recording trimmed to what its view reads (the chosen
    rollout's scenario and frames, the training curves; that scenario's tab alone), which the web viewer loads
    sooner; the session's recording is not touched."""
    from seairl.io.recording import read_recording, recorded_rollouts, serve_copy_at_rollout
    rrd = recorded_session / "recording.rrd"
    before = rrd.read_bytes()
    _, frames = recorded_rollouts(rrd)
    scn = sorted(frames)[-1]
    its = list(frames[scn])
    out, it = serve_copy_at_rollout(rrd, scn, its[-1], "test-copy")
    try:
        assert it == its[-1] and rrd.read_bytes() == before
        _, kept = recorded_rollouts(out)
        assert kept == {scn: {it: frames[scn][it]}}            # one rollout, its frames unchanged
        ents = {ch.entity_path for ch in read_recording(out)}
        full = {ch.entity_path for ch in read_recording(rrd)}
        curves = {e for e in full if not e.startswith("/rollout")}
        assert curves and curves <= ents                          # the training curves are all there
        assert not any(e.startswith("/rollout/") and not e.startswith(f"/rollout/{scn}") for e in ents)
        assert out.stat().st_size < rrd.stat().st_size
        from seairl.io.recording import rollout_chunks
        assert len(read_recording(out)) < len(list(rollout_chunks(rrd, scn, it)))       # compacted
        import rerun as rr
        (bp_store,) = rr.chunk.RrdReader(str(out)).blueprints()      # its own blueprint only
        assert bp_store.application_id == "seairl"
    finally:
        out.unlink()


def test_the_status_stamp_changes_with_what_the_status_reads(recorded_session, tmp_path):
    """The workbench caches each session's status on :func:`status_stamp`: the stamp changes when the status,
    the evaluations or the newest checkpoint change, and while a session says running it changes with the
    time (its writer's death shows); a finished session's stays put."""
    import shutil

    import seairl.io.sessions as S
    root = tmp_path / "copy"
    shutil.copytree(recorded_session, root)
    stamp = S.status_stamp(root)
    assert S.status_stamp(root) == stamp
    ck = list_checkpoints(root)[-1]
    shutil.copy(ck, ck.with_name("ckpt-999999.pt"))
    assert S.status_stamp(root) != stamp
    stamp = S.status_stamp(root)
    st = json.loads((root / "status.json").read_text())
    (root / "status.json").write_text(json.dumps({**st, "state": "running", "pid": 0}))
    running = S.status_stamp(root)
    assert running != stamp and session_status(root)["state"] == "crashed"
    time.sleep(1.1)
    assert S.status_stamp(root) != running


def test_sac_sigkill_then_resume_restores_its_buffer_at_the_checkpoint(demo_dir, tmp_path):
    """A SAC session SIGKILLed mid-run resumes like a PPO one: from its last checkpoint, with the
    replay buffer written beside that checkpoint (exactly the transitions collected up to it), and
    its metrics continue without gaps or duplicates."""
    import dataclasses
    cfg = tiny_config("eairl", "ml5", demo_dir, tmp_path, steps=60 * 64, eval_every=0, checkpoint_every=3,
                      session="killed-sac", learner="sac", sac_warmup_steps=64, sac_batch=32, disc_batch=32,
                      sac_utd=0.25)
    cfg_path = tmp_path / "cfg.json"
    cfg_path.write_text(json.dumps(dataclasses.asdict(cfg)))
    code = ("import json; from seairl.core.config import TrainConfig; from seairl.training.trainer import Trainer\n"
            f"Trainer(TrainConfig.from_dict(json.load(open({str(cfg_path)!r}))), progress=False).train()\n")
    proc = subprocess.Popen([sys.executable, "-c", code], env={**os.environ, "SEAIRL_RERUN": "off"})
    root = tmp_path / "killed-sac"
    deadline = time.time() + 300
    while time.time() < deadline:
        try:
            if len(pd.read_parquet(root / "metrics.parquet")) >= 11:
                break
        except Exception:
            pass
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert session_status(root)["state"] == "crashed" and not is_locked(root)
    ck_iter = int(load_checkpoint(list_checkpoints(root)[-1])["iteration"])
    assert ck_iter >= 9
    tr = Trainer.resume(root, progress=False, steps=(ck_iter + 4) * 64)
    assert tr.iteration == ck_iter and len(tr.learner.buffer) == ck_iter * 64
    tr.train()
    after = read_table(root, "metrics")
    assert list(after["iteration"]) == list(range(0, ck_iter + 5))
    assert len(tr.learner.buffer) == (ck_iter + 4) * 64 and session_status(root)["state"] == "finished"


def test_the_default_tab_of_the_recording_shows_only_views_with_data_on_frame():
    """Issue 54: the time panel opens on ``frame``; a view of the per-iteration curves (``iteration`` timeline)
    beside the rollout would draw nothing there, so the curves have their own tab, after the scenarios'; the open
    tab (the chosen scenario) holds its 3-D view and latent timeline, both logged on ``frame``."""
    from seairl.io.recording import Workspace, default_blueprint
    ws = {"a": Workspace((0, 0, 0), (1, 1, 1), 0.0), "b": Workspace((0, 0, 0), (1, 1, 1), 0.0)}
    bp = default_blueprint(ws, active="b")
    tabs = bp.root_container
    assert [getattr(t, "name", None) for t in tabs.contents][:2] == ["a", "b"] and tabs.active_tab == 1

    def origins(c):
        return [str(v.origin) for v in c.contents] if hasattr(c, "contents") else [str(c.origin)]
    assert all(o.startswith("rollout/b") for o in origins(tabs.contents[1]))
    assert sorted(origins(tabs.contents[-1])) == ["eval", "losses", "reward"]
    assert not any(o in ("eval", "losses", "reward") for t in tabs.contents[:-1] for o in origins(t))


def test_the_first_evaluation_at_the_demonstrations_level_after_the_start():
    from seairl.io.sessions import imitation_iteration
    target = ("mean_return", 90.0)
    rows = [{"iteration": i, "scenario": s, "mean_return": v}
            for i, vals in ((0, (10, 20)), (10, (95, 70)), (20, (100, 90)), (30, (200, 200))) for s, v in zip("ab", vals)]
    assert imitation_iteration(rows, target) == 20               # the mean over the scenarios: 82.5 at 10, 95 at 20
    assert imitation_iteration(pd.DataFrame(rows), ("mean_return", 300.0)) is None      # never
    assert imitation_iteration([{**r, "mean_return": 99.0} if r["iteration"] == 0 else r for r in rows], target) is None
    assert imitation_iteration([], target) is None


def test_the_trainer_keeps_the_imitation_checkpoint_and_checkpoint_imitation_finds_it(demo_dir, tmp_path, monkeypatch):
    """The first checkpoint at or after the first evaluation at 0.9 × the demonstrations' level survives the
    pruning (newest 3 and every 50th); ``--checkpoint imitation`` resolves to it, and says why where there is none."""
    import seairl.training.recorder as R
    from seairl.io.sessions import IMITATION, imitation_checkpoint, resolve_checkpoint
    from seairl.training.evaluation import evaluate_session

    # the tiny policy never reaches the expert: the recorder is told the crossing happened at iteration 2
    monkeypatch.setattr(R, "imitation_iteration", lambda evals, target: 2 if any(r["iteration"] >= 2 for r in evals) else None)
    Trainer(tiny_config("gail", "hopper", demo_dir, tmp_path, session="run", steps=6 * 64), progress=False).train()
    root = tmp_path / "run"
    assert [p.name for p in list_checkpoints(root)] == [f"ckpt-{i:06d}.pt" for i in (0, 2, 4, 5, 6)]
    demos_json = json.loads((root / "demos.json").read_text())
    level = demos_json["expert_level"]["mean_return"]
    # what it learned from and with: the rows' fingerprint (seairl.data.demos.fingerprint) and the code
    from seairl.data.demos import fingerprint, load_training_demos
    from seairl.envs import session_suite
    cfg = tiny_config("gail", "hopper", demo_dir, tmp_path, session="run", steps=6 * 64)
    rows = load_training_demos(cfg.demos, cfg.suite, session_suite(cfg).resolve_scenarios(None))
    assert demos_json["sha256"] == fingerprint(rows)
    code = demos_json["code"]
    assert code["seairl"] and (code["commit"] is None or len(code["commit"]) == 40) and code["dirty"] in (None, True, False)

    real = read_table(root, "evals")

    def evals(at_level):             # the session's evaluations, with these iterations at the expert's return
        t = real.copy()
        t.loc[t["iteration"].isin(at_level), "mean_return"] = level
        t.to_parquet(root / "evals.parquet")

    evals({2, 3})
    assert imitation_checkpoint(root).name == "ckpt-000002.pt" == resolve_checkpoint(root, IMITATION).name
    assert evaluate_session(root, IMITATION, 1, 0)["checkpoint"] == "ckpt-000002.pt"
    evals({3})                       # crossed at 3; the first checkpoint at or after it (3) was pruned
    with pytest.raises(SessionError, match=r"iteration 3 .* was not kept \(kept: ckpt-000000.pt, ckpt-000002.pt"):
        imitation_checkpoint(root)
    evals({0})
    with pytest.raises(SessionError, match=r"its start \(iteration 0\) already reached 0.9 × the demonstrations' "
                                           r"mean return .* no imitation checkpoint"):
        imitation_checkpoint(root)
    evals(set())
    with pytest.raises(SessionError, match="no evaluation reached 0.9 × the demonstrations' mean return"):
        resolve_checkpoint(root, IMITATION)
    with pytest.raises(SessionError, match=r"--checkpoint ckpt-000003.pt: no such checkpoint .*kept: ckpt-000000.pt"):
        resolve_checkpoint(root, "ckpt-000003.pt")


def test_code_version_reads_this_checkout_and_its_local_changes(tmp_path, monkeypatch):
    """:func:`seairl.io.writer.code_version` in a git checkout: its HEAD, and ``dirty`` exactly when a tracked file
    under ``seairl/`` differs from it (a copy of the package in a scratch repository, changed once)."""
    import shutil
    import subprocess

    import seairl.io.writer as W
    git = lambda *a: subprocess.run(["git", "-C", str(tmp_path), *a], check=True, capture_output=True,  # noqa: E731
                                    text=True).stdout.strip()
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    (tmp_path / "seairl" / "io").mkdir(parents=True)
    copy = tmp_path / "seairl" / "io" / "writer.py"
    shutil.copy(W.__file__, copy)
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x")
    monkeypatch.setattr(W, "__file__", str(copy))
    got = W.code_version()
    assert got["commit"] == git("rev-parse", "HEAD") and got["dirty"] is False
    copy.write_text(copy.read_text() + "\n# changed\n")
    assert W.code_version()["dirty"] is True
    (tmp_path / "notes.txt").write_text("untracked, outside seairl/")
    monkeypatch.setattr(W, "__file__", str(tmp_path / "elsewhere" / "writer.py"))   # not this checkout's package
    assert W.code_version()["commit"] is None
