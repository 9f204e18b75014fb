"""No command ever destroys or mixes a session (issue 11): real `seairl` processes, real files.

* training into a folder that holds a session is refused, the old one byte-for-byte unchanged;
  ``--overwrite`` moves it, whole, to ``<sessions>/.trash/``;
* two writers of one session: exactly one runs, the other is refused naming the holder's pid;
* a failed start (bad demonstrations, scenario, number; Ctrl-C before the first checkpoint)
  leaves ``sessions/`` as it was;
* fault injection: a run SIGKILLed at random moments (and inside checkpoint / table writes)
  always reads as crashed, resumes at once and ends with one metrics row per iteration.
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from seairl.io.sessions import is_locked, list_checkpoints, read_table, session_status

TINY = ["--num-envs", "2", "--rollout-steps", "32", "--minibatch-size", "32", "--ppo-epochs", "1",
        "--disc-updates", "2", "--eval-episodes", "1", "--checkpoint-every", "1",
        "--pretrain-max-steps", "3", "--bc-iters", "3"]   # the fits are not what these tests are about (~20 s a start)


def seairl(*args, env=None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "seairl.cli", *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, "SEAIRL_RERUN": "off", **(env or {})}, timeout=300, **kw)


def _default_sigint():
    # a background job's SIGINT is ignored (SIG_IGN is inherited, and Python keeps it): restore the
    # default so the child installs its KeyboardInterrupt handler, as in a terminal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(*args, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "seairl.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "SEAIRL_RERUN": "off", **(env or {})},
                            preexec_fn=_default_sigint)


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative path -> sha256); missing folder -> {}."""
    folder = Path(folder)
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def train_args(demo_dir, sessions, session, suite="ml5", steps=128, extra=()):
    scen = ["--scenarios", "door-unlock-v3"] if suite == "ml5" else []
    return ["train", "--algo", "gail", "--suite", suite, *scen, "--demos", demo_dir / f"{suite}_demos.npz",
            "--sessions-dir", sessions, "--session", session, "--steps", steps, *TINY, *extra]


def test_training_twice_into_one_name_is_refused_and_overwrite_moves_the_old_session(demo_dir, tmp_path):
    sessions = tmp_path / "sessions"
    r = seairl(*train_args(demo_dir, sessions, "run"))
    assert r.returncode == 0, r.stderr
    before = snapshot(sessions / "run")
    assert "metrics.parquet" in before and any(k.startswith("checkpoints/") for k in before)
    # the same command again: refused, naming the folder and the three ways on
    r = seairl(*train_args(demo_dir, sessions, "run", steps=64))
    assert r.returncode == 2
    assert f"{sessions / 'run'} already holds a session" in r.stderr
    for way in ("--resume", "--session", "--overwrite"):
        assert way in r.stderr
    assert snapshot(sessions / "run") == before              # byte for byte
    assert not (sessions / ".trash").exists()
    # --overwrite: the old session is in .trash/, whole; the new one is a fresh run
    r = seairl(*train_args(demo_dir, sessions, "run", steps=64, extra=["--overwrite"]))
    assert r.returncode == 0, r.stderr
    trashed = list((sessions / ".trash").iterdir())
    assert len(trashed) == 1 and trashed[0].name.startswith("run-")
    assert snapshot(trashed[0]) == before
    assert list(read_table(sessions / "run", "metrics")["iteration"]) == [0, 1]
    assert [p.name for p in list_checkpoints(sessions / "run")] == ["ckpt-000000.pt", "ckpt-000001.pt"]
    # the trash is not a session: listing shows the one session
    r = seairl("sessions", "--sessions-dir", sessions)
    assert r.returncode == 0 and r.stdout.count("finished") == 1 and ".trash" not in r.stdout


def test_two_concurrent_writers_exactly_one_runs(demo_dir, tmp_path):
    sessions = tmp_path / "sessions"
    args = train_args(demo_dir, sessions, "dup", suite="hopper", steps=12 * 64)
    a, b = popen(*args), popen(*args)
    outs = {}
    for p in (a, b):
        out, err = p.communicate(timeout=300)
        outs[p.pid] = (p.returncode, out, err)
    codes = sorted(rc for rc, _, _ in outs.values())
    assert codes[0] == 0 and codes[1] != 0, outs
    (winner,) = [pid for pid, (rc, _, _) in outs.items() if rc == 0]
    (loser,) = [pid for pid, (rc, _, _) in outs.items() if rc != 0]
    assert f"being written by pid {winner}" in outs[loser][2], outs[loser][2]
    m = read_table(sessions / "dup", "metrics")
    assert list(m["iteration"]) == list(range(13))           # one row per iteration, one run's
    assert session_status(sessions / "dup")["state"] == "finished"
    # resuming a running session is refused the same way
    c = popen(*train_args(demo_dir, sessions, "busy", suite="hopper", steps=400 * 64))
    try:
        deadline = time.time() + 120
        while not (sessions / "busy" / "checkpoints").exists() and time.time() < deadline:
            time.sleep(0.1)
        assert is_locked(sessions / "busy")
        r = seairl("train", "--resume", sessions / "busy")
        assert r.returncode == 2 and f"being written by pid {c.pid}" in r.stderr, r.stderr
        assert session_status(sessions / "busy")["state"] == "running"
    finally:
        c.kill(); c.wait()
    assert session_status(sessions / "busy")["state"] == "crashed" and not is_locked(sessions / "busy")


def test_a_failed_start_leaves_sessions_unchanged(demo_dir, tmp_path):
    sessions = tmp_path / "sessions"
    # into a missing sessions folder: nothing may appear
    bad = [(["--demos", demo_dir / "fetch_demos.npz"], "holds suite 'fetch'"),
           (["--scenarios", "no-such-v3"], "unknown scenario 'no-such-v3'"),
           (["--steps", "-5"], "--steps must be >= 0 (got -5)"),
           (["--gamma", "1.5"], "--gamma must be in (0, 1)"),
           (["--session", "../escape"], "--session '../escape' must be a folder name")]
    # (every other numeric option: test_every_numeric_option_is_range_checked_by_name, in process)
    for extra, msg in bad:
        r = seairl(*train_args(demo_dir, sessions, "bad"), *extra)
        assert r.returncode == 2 and msg in r.stderr, (extra, r.stderr)
        assert not sessions.exists(), extra
    # beside an existing session: the folder is byte-for-byte as it was
    assert seairl(*train_args(demo_dir, sessions, "keep")).returncode == 0
    before = snapshot(sessions)
    for extra, msg in bad[:3]:
        r = seairl(*train_args(demo_dir, sessions, "bad"), *extra)
        assert r.returncode == 2 and msg in r.stderr, (extra, r.stderr)
    for extra, msg in ((["--episodes", "0"], "--episodes must be >= 1"),
                       (["--name", "x/y"], "--name 'x/y' must be a folder name")):
        r = seairl("eval", sessions / "keep", *extra)
        assert r.returncode == 2 and msg in r.stderr, r.stderr
    assert snapshot(sessions) == before
    # Ctrl-C before the first checkpoint (here: during a long VAE pretraining) removes the folder it made
    args = train_args(demo_dir, sessions, "interrupted", extra=["--pretrain-max-steps", "100000", "--pretrain-patience", "100000"])
    args[2] = "digail"
    p = popen(*args)
    deadline = time.time() + 120
    while not (sessions / "interrupted" / "config.json").exists() and time.time() < deadline:
        time.sleep(0.05)
    assert (sessions / "interrupted" / "config.json").exists()
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=60) != 0
    assert snapshot(sessions) == before and not (sessions / "interrupted").exists()


def test_eval_and_transfer_never_replace_results(demo_dir, tmp_path):
    sessions = tmp_path / "sessions"
    assert seairl(*train_args(demo_dir, sessions, "t", steps=64)).returncode == 0
    root = sessions / "t"
    r = seairl("eval", root, "--episodes", "1", "--name", "first")
    assert r.returncode == 0, r.stderr
    first = snapshot(root / "eval")
    r = seairl("eval", root, "--episodes", "2", "--name", "first")
    assert r.returncode == 2 and "eval/first.json exists" in r.stderr and "--overwrite" in r.stderr
    assert snapshot(root / "eval") == first
    r = seairl("eval", root, "--episodes", "2", "--name", "first", "--overwrite")
    assert r.returncode == 0 and json.loads((root / "eval" / "first.json").read_text())["episodes"] == 2
    (old,) = (sessions / ".trash").glob("t-eval-first-*.json")
    assert hashlib.sha256(old.read_bytes()).hexdigest() == first["first.json"]
    # transfer: the transfer/<name>/ folder follows the session rules
    targs = ["transfer", root, "--steps", "64", "--eval-every", "0"]
    r = seairl(*targs)
    assert r.returncode == 0, r.stderr
    done = snapshot(root / "transfer" / "phase1")
    r = seairl(*targs)
    assert r.returncode == 2 and "transfer/phase1 already holds a transfer run" in r.stderr
    assert snapshot(root / "transfer" / "phase1") == done
    assert seairl(*targs, "--overwrite").returncode == 0
    (moved,) = (sessions / ".trash").glob("t-transfer-phase1-*")
    assert snapshot(moved) == done
    r = seairl(*targs[:3], "0")
    assert r.returncode == 2 and "--steps must be >= 1" in r.stderr


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:RRD file has no footer")      # a killed writer's recording part
def test_fault_injection_kills_at_random_moments_never_corrupt(demo_dir, tmp_path):
    """≥ 20 SIGKILLs of one session at random moments, some inside a checkpoint's or a table's
    write (``SEAIRL_FAULT_KILL``); after each the session reads as crashed (never corrupt), the
    next start resumes it at once, and at the end the metrics hold one row per iteration."""
    sessions = tmp_path / "sessions"
    root = sessions / "faulty"
    fresh = train_args(demo_dir, sessions, "faulty", suite="hopper", steps=100_000 * 64,
                       extra=["--eval-every", "3"])
    rng = np.random.default_rng(0)
    outcomes: Counter = Counter()
    trials = 20
    for trial in range(trials):
        resumed = (root / "config.json").exists()
        args = ["train", "--resume", root] if resumed else fresh
        env = {"SEAIRL_RERUN": "on"}
        if trial % 4 == 1:
            env["SEAIRL_FAULT_KILL"] = f"ckpt-write:{int(rng.integers(1, 4))}"
        elif trial % 4 == 3:
            env["SEAIRL_FAULT_KILL"] = f"table-write:{int(rng.integers(1, 6))}"
        tmp_before = set(root.rglob(".*.tmp-*"))
        m = read_table(root, "metrics") if (root / "metrics.parquet").exists() else None
        rows_before = 0 if m is None else len(m)
        p = popen(*args, env=env)
        if "SEAIRL_FAULT_KILL" in env:
            rc = p.wait(timeout=120)
            kind = "injected in " + env["SEAIRL_FAULT_KILL"].split(":")[0]
        else:
            if trial == 0:          # the first: as soon as the session exists (before its first checkpoint)
                deadline = time.time() + 60
                while not (root / "config.json").exists() and time.time() < deadline:
                    time.sleep(0.01)
            else:
                time.sleep(float(rng.uniform(0.3, 4.0)))
            p.kill()
            rc = p.wait(timeout=60)
            kind = "random moment"
        err = p.stderr.read()
        assert rc == -signal.SIGKILL, (trial, rc, err[-2000:])
        assert not is_locked(root)                   # the kernel released it with the process
        if not (root / "config.json").exists():
            outcomes[f"{kind}: before the session existed"] += 1
            continue
        st = session_status(root)
        assert st["state"] == "crashed", (trial, st)  # never "corrupt", never "running"
        m = read_table(root, "metrics")
        rows = 0 if m is None else len(m)
        if m is not None:
            assert list(m["iteration"]) == list(range(len(m))), (trial, list(m["iteration"]))
        if not list_checkpoints(root):
            stage = "before the first checkpoint"
        elif rows <= rows_before and resumed:
            stage = "while starting (before it wrote a row)"
        else:
            stage = "while training"
        if set(root.rglob(".*.tmp-*")) - tmp_before:
            stage += ", its temp file left"
        outcomes[f"{kind}: {stage}"] += 1
    # the last start continues to a few iterations past the last checkpoint and finishes
    last = int(list_checkpoints(root)[-1].stem.split("-")[1]) if list_checkpoints(root) else 0
    r = seairl("train", "--resume", root, "--steps", (last + 2) * 64)
    assert r.returncode == 0, r.stderr[-2000:]
    m = read_table(root, "metrics")
    assert list(m["iteration"]) == list(range(last + 3))
    assert session_status(root)["state"] == "finished"
    assert not list(root.rglob(".*.tmp-*"))          # temp files of killed writers were cleaned
    from seairl.io.recording import read_recording
    for rrd in root.glob("recording*.rrd"):         # every part of the recording still reads
        read_recording(rrd)
    print(f"\nfault injection: {trials} kills, outcomes:")
    for k, v in sorted(outcomes.items()):
        print(f"  {v:3d}  {k}")
    assert sum(outcomes.values()) == trials
    # the first kill lands before the first checkpoint (sometimes inside the config/status write)
    assert sum(v for k, v in outcomes.items() if k.startswith("random moment: before the first checkpoint")) == 1
    assert sum(v for k, v in outcomes.items() if k.startswith("injected") and "temp file left" in k) >= 8


def test_every_numeric_option_is_range_checked_by_name():
    """In process (fast): each field of RANGES below its lower bound is refused, naming --the-field."""
    from seairl.core.config import RANGES, SAC_ONLY, ConfigError, preset

    for field, (low, high, low_inclusive, _) in RANGES.items():
        learner = {"learner": "sac"} if field in SAC_ONLY else {}      # the other learner's options are refused
        if low is not None:         # (unbounded fields, e.g. --sac-alpha: only the finite check)
            bad = low - 1 if low_inclusive else low
            with pytest.raises(ConfigError, match=f"--{field.replace('_', '-')} must be"):
                preset("seairl", suite="ml5", **learner, **{field: bad})
        with pytest.raises(ConfigError, match=f"--{field.replace('_', '-')} must be a finite number"):
            preset("seairl", suite="ml5", **learner, **{field: float("nan")})
    with pytest.raises(ConfigError, match="--hidden must be"):
        preset("gail", suite="ml5", hidden=(64, 0))
    with pytest.raises(ConfigError, match="--steps must be >= 1 for --algo gail"):
        preset("gail", suite="ml5", steps=0)
    preset("bc", suite="ml5")           # bc trains with --steps 0


def test_the_trash_never_replaces_what_it_already_holds(tmp_path):
    """Two copies (or moves) of a file of one name within the same second get two names: the second
    never replaces the first (``seairl demos --overwrite`` once copied to a name made of the second
    alone, so two overwrites within a second kept only the later old file)."""
    from seairl.io.sessions import copy_to_trash, move_to_trash

    f, trash = tmp_path / "demos.npz", tmp_path / ".trash"
    f.write_text("first")
    a = copy_to_trash(f, trash)
    f.write_text("second")
    b = copy_to_trash(f, trash)
    f.write_text("third")
    c = move_to_trash(f, trash)
    assert len({a, b, c}) == 3 and not f.exists()
    assert [p.read_text() for p in (a, b, c)] == ["first", "second", "third"]
    assert all(p.parent == trash and p.suffix == ".npz" and p.name.startswith("demos-") for p in (a, b, c))
