"""Sessions: the one thing the training core writes and the workbench reads (docs/design.md).

Layout of ``sessions/<name>/``::

    config.json          resolved TrainConfig (with schema_version)
    status.json          state (running / finished / crashed), pid, heartbeat, last iteration
    metrics.parquet      one row per iteration (losses/…, reward/…, posterior/…, charts/…)
    evals.parquet        one row per (iteration, scenario) evaluation
    subtask_stats.parquet per-sub-task reward statistics (r and f per c, expert vs policy)
    analysis/it*.npz     r, f, c, scenario, true phase and state-action features of expert /
                         policy samples per evaluation (Fig. 5 statistics, t-SNE of Fig. 6)
    rollouts/it*.npz     one evaluated rollout per scenario (c, log Q, r, f, path)
    checkpoints/ckpt-<iteration>.pt   everything needed to resume (torch, weights_only-safe)
    recording.rrd        Rerun recording
    .lock                the writer's lock (an OS file lock; holds the writer's pid)

Every file is written atomically (temp file, fsync, rename). The reading API is the
module-level functions at the bottom; the workbench uses only those, and never needs the lock.

Safety rules (what :func:`claim_folder` enforces for every writer: ``train``, ``transfer``):

* a folder that holds anything is never written into unless the caller resumes it; the old
  contents can be moved (never deleted) to ``<sessions_dir>/.trash/<name>-<date>/`` on request;
* a writer holds an exclusive ``flock`` on ``<folder>/.lock`` while it runs; the kernel releases
  it when the process dies (SIGKILL included), so a crashed session is resumable at once, and a
  second writer is refused with the holder's pid;
* a writer that fails before it wrote anything worth keeping removes the folder it made
  (:meth:`Claim.abandon`).
"""
from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import signal
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

CKPT_RE = re.compile(r"ckpt-(\d+)\.pt$")


class SessionError(ValueError):
    """A session folder or file that cannot be read; the message names the file."""


class SessionBusy(SessionError):
    """Another process holds the folder's writer lock."""


class SessionExists(SessionError):
    """The folder already holds a session (or other files) and the caller did not say what to do."""


LOCK_NAME = ".lock"
TRASH_NAME = ".trash"


def _fault_point(name: str) -> None:
    """Fault injection for the reliability tests: ``SEAIRL_FAULT_KILL=<point>:<n>`` SIGKILLs this
    process the n-th time it reaches ``<point>`` (``ckpt-write``: a checkpoint's temp file is
    written but not yet renamed; ``table-write``: the same for a Parquet table). Unset: no-op."""
    spec = os.environ.get("SEAIRL_FAULT_KILL")
    if not spec or not spec.startswith(name + ":"):
        return
    _FAULT_COUNTS[name] = _FAULT_COUNTS.get(name, 0) + 1
    if _FAULT_COUNTS[name] >= int(spec.split(":", 1)[1]):
        os.kill(os.getpid(), signal.SIGKILL)


_FAULT_COUNTS: dict[str, int] = {}


class FolderLock:
    """An exclusive, non-blocking ``flock`` on ``<folder>/.lock`` that records the holder's pid.

    The kernel drops the lock when the holding process exits or is killed, so a stale lock file
    never blocks anyone. The lock file is never unlinked while in use (that would let two
    processes lock two different files of the same name).
    """

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.fd: int | None = None

    def acquire(self, record: bool = True) -> "FolderLock":
        """Take the lock or raise :class:`SessionBusy` naming the pid that holds it; ``record``
        writes this process's pid into the lock file (:meth:`record` does it later, so a folder
        that is only inspected is left byte-for-byte as it was).
        Raises FileNotFoundError if the folder does not exist (any more)."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            pid = self.holder()
            who = f"pid {pid}" if pid else "another process"
            raise SessionBusy(f"{self.folder} is being written by {who} (it holds {self.path}); "
                              f"wait for it to finish or stop it, or choose another name") from None
        try:           # the folder was moved or removed between open and flock: not ours
            same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            raise FileNotFoundError(f"{self.folder} was moved or removed while it was being locked")
        self.fd = fd
        if record:
            self.record()
        return self

    def record(self) -> None:
        """Write this process's pid into the held lock file."""
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)

    def holder(self) -> int | None:
        """The pid recorded by the current holder (None if not readable yet)."""
        for _ in range(20):       # the holder writes its pid right after taking the lock
            try:
                txt = self.path.read_text().strip()
            except OSError:
                return None
            if txt.isdigit():
                return int(txt)
            time.sleep(0.05)
        return None

    def release(self) -> None:
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None


def is_locked(folder: Path) -> bool:
    """Whether a live process holds ``folder``'s writer lock (readers never need the lock; this
    asks without taking it, via /proc/locks where available, else by the recorded pid)."""
    path = Path(folder) / LOCK_NAME
    try:
        ino = os.stat(path).st_ino
    except FileNotFoundError:
        return False
    try:
        for line in Path("/proc/locks").read_text().splitlines():
            parts = line.split()
            if len(parts) >= 6 and parts[1] == "FLOCK" and parts[5].split(":")[-1] == str(ino):
                return True
        return False
    except OSError:
        txt = path.read_text().strip() if path.exists() else ""
        return txt.isdigit() and _pid_alive(int(txt))


def folder_contents(folder: Path) -> list[str]:
    """Names in ``folder`` other than its lock file (empty if it does not exist)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.name != LOCK_NAME)


def _trash_destination(path: Path, trash_dir: Path, label: str | None) -> Path:
    """A free name ``trash_dir/<label>-<YYYYmmdd-HHMMSS>[-i][.suffix]`` for ``path`` (never an existing one)."""
    trash_dir.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    suffix = path.suffix if path.is_file() else ""
    base = f"{label or (path.stem if suffix else path.name)}-{stamp}"
    dst, i = trash_dir / f"{base}{suffix}", 1
    while dst.exists():
        dst, i = trash_dir / f"{base}-{i}{suffix}", i + 1
    return dst


def move_to_trash(path: Path, trash_dir: Path, label: str | None = None) -> Path:
    """Move ``path`` (a folder or file) to ``trash_dir/<label>-<YYYYmmdd-HHMMSS>[.suffix]`` (never
    deletes); returns where it went."""
    path = Path(path)
    dst = _trash_destination(path, Path(trash_dir), label)
    os.rename(path, dst)        # same file system: atomic
    return dst


def copy_to_trash(path: Path, trash_dir: Path, label: str | None = None) -> Path:
    """Copy the file ``path`` to the trash as :func:`move_to_trash` names it, leaving ``path`` in place
    (for a file about to be replaced atomically, so it is never missing); returns the copy."""
    import shutil

    path = Path(path)
    dst = _trash_destination(path, Path(trash_dir), label)
    shutil.copy2(path, dst)
    return dst


def session_trash(root: Path) -> Path:
    """The trash folder of the sessions folder that holds ``root``."""
    return Path(root).parent / TRASH_NAME


@dataclass
class Claim:
    """A folder this process writes, with its lock held (:func:`claim_folder`)."""

    folder: Path
    lock: FolderLock
    created: bool
    """True if this process made the folder (or found it empty): abandoning it removes it."""
    made_parents: tuple[Path, ...] = ()
    trashed: Path | None = None
    """Where the folder's previous contents went (``overwrite``), else None."""

    def release(self) -> None:
        self.lock.release()

    def abandon(self) -> None:
        """Undo the claim of a writer that failed before writing anything worth keeping: a folder
        this process made is removed (with the parents it made, if empty); a resumed one is kept."""
        if self.created and self.folder.exists():
            shutil.rmtree(self.folder, ignore_errors=True)
            for p in self.made_parents:
                try:
                    p.rmdir()
                except OSError:
                    break
        self.release()


def claim_folder(folder: Path, *, resume: bool = False, overwrite: bool = False,
                 what: str = "session", ways_on: str | None = None, trash_label: str | None = None,
                 trash_dir: Path | None = None) -> Claim:
    """Take ``folder`` for writing, enforcing the safety rules of this module.

    * ``resume``: the folder must exist; its lock is taken (SessionBusy if held).
    * otherwise the folder must not exist or be empty; if it holds anything, ``overwrite``
      moves it to the trash (after taking its lock, so a running writer's folder is never moved),
      else :class:`SessionExists` names the folder and ``ways_on``.
    """
    folder = Path(folder)
    trash_dir = Path(trash_dir) if trash_dir is not None else session_trash(folder)
    if resume:
        if not folder.is_dir():
            raise SessionError(f"{folder} does not exist: nothing to resume")
        lock = FolderLock(folder).acquire()
        _remove_stale_temp_files(folder)
        return Claim(folder, lock, created=False)
    trashed = None
    for _ in range(10):         # retried only when another process moves/removes the folder meanwhile
        if folder.is_dir() and folder_contents(folder):
            try:
                lock = FolderLock(folder).acquire(record=False)
            except FileNotFoundError:
                continue
            if not folder_contents(folder):        # emptied meanwhile (another writer abandoned it)
                lock.record()
                return Claim(folder, lock, created=True)
            if not overwrite:
                lock.release()
                check_free(folder, what=what, ways_on=ways_on)     # raises SessionExists
            trashed = move_to_trash(folder, trash_dir, trash_label)
            lock.release()
            print(f"moved the old {what} {folder} to {trashed}")
            continue
        made = []
        p = folder.parent
        while not p.exists():
            made.append(p)
            p = p.parent
        folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            folder.mkdir()
        except FileExistsError:
            pass                # exists (empty, or just made by another process): lock decides
        try:
            lock = FolderLock(folder).acquire()
        except FileNotFoundError:
            continue
        if folder_contents(folder):     # another writer got there first and wrote into it
            lock.release()
            continue
        return Claim(folder, lock, created=True, made_parents=tuple(made), trashed=trashed)
    raise SessionError(f"could not claim {folder}: other processes keep changing it")


def check_free(folder: Path, *, overwrite: bool = False, what: str = "session", ways_on: str | None = None) -> None:
    """Fail early, before any work, where :func:`claim_folder` would refuse: the folder's writer is
    running (:class:`SessionBusy`), or it holds something and ``overwrite`` is off (:class:`SessionExists`)."""
    folder = Path(folder)
    if is_locked(folder):
        pid = FolderLock(folder).holder()
        raise SessionBusy(f"{folder} is being written by {'pid ' + str(pid) if pid else 'another process'}; "
                          f"wait for it to finish or stop it, or choose another name")
    contents = folder_contents(folder)
    if contents and not overwrite:
        raise SessionExists(f"{folder} already holds a {what} ({', '.join(contents[:6])}"
                            f"{', ...' if len(contents) > 6 else ''}); nothing was changed. "
                            + (ways_on or f"Choose another name, or --overwrite to move the old one to "
                                          f"{session_trash(folder)}/"))


def _remove_stale_temp_files(folder: Path) -> None:
    """Remove temp files left by a killed writer (``.<name>.tmp-<pid>`` of a dead pid)."""
    for p in Path(folder).rglob(".*.tmp-*"):
        pid = p.name.rsplit(".tmp-", 1)[-1]
        if pid.isdigit() and not _pid_alive(int(pid)):
            p.unlink(missing_ok=True)


@contextmanager
def atomic_path(path: Path):
    """Yield a temp path beside ``path``; on success fsync it and rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        _fault_point("ckpt-write" if path.suffix == ".pt" else "table-write" if path.suffix == ".parquet"
                     else "file-write")
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_json(path: Path, obj) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=_json_default))


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def write_table(path: Path, rows: list[dict] | pd.DataFrame) -> None:
    df = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(rows)
    with atomic_path(path) as tmp:
        df.to_parquet(tmp, index=False)


class SessionWriter:
    """Writes one session folder; used by the trainer only. Make it with :func:`claim_folder`
    first (the writer assumes the folder is this process's)."""

    def __init__(self, root: Path):
        self.root = Path(root)      # sub-folders are made by the first file written into them

    def write_config(self, cfg_dict: dict) -> None:
        write_json(self.root / "config.json", cfg_dict)

    def set_status(self, state: str, **extra) -> None:
        write_json(self.root / "status.json", {"state": state, "pid": os.getpid(),
                                               "heartbeat": time.time(), **extra})

    def write_metrics(self, rows: list[dict]) -> None:
        write_table(self.root / "metrics.parquet", rows)

    def write_evals(self, rows: list[dict]) -> None:
        write_table(self.root / "evals.parquet", rows)

    def write_subtask_stats(self, rows: list[dict]) -> None:
        write_table(self.root / "subtask_stats.parquet", rows)

    def write_npz(self, relpath: str, arrays: dict[str, np.ndarray]) -> None:
        """Write ``arrays`` to ``<session>/<relpath>`` atomically (rollouts/, analysis/)."""
        with atomic_path(self.root / relpath) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

    def save_checkpoint(self, iteration: int, state: dict, keep: int = 3) -> Path:
        """Write ``checkpoints/ckpt-<iteration>.pt`` atomically; keep the newest ``keep`` and
        every iteration that is a multiple of 50 (older ones are pruned)."""
        import torch

        path = self.root / "checkpoints" / checkpoint_name(iteration)
        with atomic_path(path) as tmp:
            torch.save(state, tmp)
        ckpts = list_checkpoints(self.root)
        for old in ckpts[:-keep]:
            if int(CKPT_RE.search(old.name).group(1)) % 50 != 0:
                old.unlink(missing_ok=True)
        return path


    def replay_path(self, iteration: int) -> Path:
        return replay_path(self.root, iteration)

    def save_replay(self, iteration: int, state: dict) -> Path:
        """Write an off-policy learner's replay buffer as of ``iteration`` atomically (before that
        iteration's checkpoint; :meth:`prune_replay` after it)."""
        import torch

        path = self.replay_path(iteration)
        with atomic_path(path) as tmp:
            torch.save(state, tmp)
        return path

    def prune_replay(self, keep_iteration: int) -> None:
        """Remove every replay buffer but ``keep_iteration``'s (call after its checkpoint is written:
        the newest checkpoint always has its buffer)."""
        keep = self.replay_path(keep_iteration)
        for p in (self.root / "replay").glob("buffer-*.pt"):
            if p != keep:
                p.unlink(missing_ok=True)


def replay_path(root: Path, iteration: int) -> Path:
    """``<session>/replay/buffer-<iteration>.pt``: an off-policy learner's replay buffer as of that checkpoint."""
    return Path(root) / "replay" / f"buffer-{iteration:06d}.pt"


class ReplayBufferError(SessionError):
    """A resumed off-policy session's replay buffer is missing or unreadable (``--fresh-buffer`` goes on
    without it)."""


def read_replay(root: Path, iteration: int) -> dict:
    """The replay buffer written with checkpoint ``iteration``; :class:`ReplayBufferError` if it is
    missing, unreadable or of another iteration."""
    import torch

    path = replay_path(root, iteration)
    if not path.exists():
        raise ReplayBufferError(f"the replay buffer {path} of checkpoint {iteration} is missing")
    try:
        st = torch.load(path, weights_only=True)
        found = int(st["iteration"])
    except Exception as e:      # a truncated or foreign file
        raise ReplayBufferError(f"the replay buffer {path} cannot be read ({type(e).__name__}: {e})") from e
    if found != int(iteration):
        raise ReplayBufferError(f"the replay buffer {path} is of iteration {found}, the checkpoint of {iteration}")
    return st


def checkpoint_name(iteration: int) -> str:
    """The file name of iteration ``iteration``'s checkpoint (matches :data:`CKPT_RE`)."""
    return f"ckpt-{int(iteration):06d}.pt"


def list_checkpoints(root: Path) -> list[Path]:
    d = Path(root) / "checkpoints"
    if not d.exists():
        return []
    found = [p for p in d.iterdir() if CKPT_RE.search(p.name)]
    return sorted(found, key=lambda p: int(CKPT_RE.search(p.name).group(1)))


def load_latest_checkpoint(root: Path, tries: int = 5) -> tuple[Path, dict] | None:
    """(path, state) of the session's newest checkpoint, or None without one. A running session
    prunes old checkpoints as it writes new ones (:meth:`SessionWriter.save_checkpoint`), so the
    newest file listed may be gone by the time it is read: then the folder is listed again. Only a
    checkpoint that is there and does not load is an error (:class:`SessionError`)."""
    for _ in range(tries):
        ck = list_checkpoints(root)
        if not ck:
            return None
        try:
            return ck[-1], load_checkpoint(ck[-1])
        except SessionError:
            if ck[-1].exists():
                raise
    raise SessionError(f"{Path(root) / 'checkpoints'}: the newest checkpoint vanished {tries} times while being read")


def load_checkpoint(path: Path) -> dict:
    """Load a checkpoint with ``weights_only=True``: pickled Python objects are refused."""
    import pickle

    import torch

    path = Path(path)
    if not path.exists():
        raise SessionError(f"checkpoint {path} does not exist")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        raise SessionError(f"checkpoint {path} holds objects other than tensors and plain "
                           f"containers; refusing to unpickle it ({str(e).splitlines()[0]})") from e
    except Exception as e:  # truncated zip, bad magic number, ...
        raise SessionError(f"checkpoint {path} is corrupt or truncated "
                           f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from e


# ---------------------------------------------------------------------- reading API

def load_models(session_dir: str | Path, checkpoint: str | Path | None = None):
    """The session's networks from ``checkpoint`` (default: its latest), frozen, eval mode."""
    from ..core.models import Models

    session_dir = Path(session_dir)
    cfg = read_config(session_dir)
    if checkpoint is None:
        latest = load_latest_checkpoint(session_dir)
        if latest is None:
            raise SessionError(f"session {session_dir} has no checkpoints")
        st = latest[1]
    else:
        checkpoint = Path(checkpoint)
        if not checkpoint.is_absolute() and not checkpoint.exists():
            checkpoint = session_dir / "checkpoints" / checkpoint
        st = load_checkpoint(checkpoint)
    sd = st["models"]
    obs_dim = sd["norm.mean"].shape[0]
    act_dim = sd["policy.log_std"].shape[0]
    models = Models(obs_dim, act_dim, cfg)
    models.load_state_dict(sd)
    models.requires_grad_(False)
    models.eval()
    return models, cfg, st

RESUMES = "resumes.json"
"""Every resume of a session from a checkpoint, in order: the iteration it went on from, the total
environment steps before and after (``--resume --steps N`` rewrites config.json's), and whether
the SAC replay buffer was lost and restarted empty (``--fresh-buffer``)."""


def append_resume(root: Path, entry: dict) -> None:
    """Add one resume to ``<root>/resumes.json`` (atomically; earlier entries kept)."""
    path = Path(root) / RESUMES
    entries = read_resumes(root)
    write_json(path, entries + [dict(entry, time=time.strftime("%Y-%m-%d %H:%M:%S"))])


def read_resumes(root: Path) -> list[dict]:
    """The session's resumes (:data:`RESUMES`); [] for one never resumed."""
    path = Path(root) / RESUMES
    if not path.exists():
        return []
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SessionError(f"{path} is not valid JSON ({e})") from e


def read_config(root: Path):
    """The session's resolved :class:`TrainConfig` (newer schema versions are refused)."""
    from ..core.config import SCHEMA_VERSION, TrainConfig

    path = Path(root) / "config.json"
    if not path.exists():
        raise SessionError(f"{path} does not exist: not a session folder")
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SessionError(f"{path} is not valid JSON ({e})") from e
    if not isinstance(d, dict):
        raise SessionError(f"{path} holds a JSON {type(d).__name__}, not the object of a session's settings")
    v = d.get("schema_version")
    if not isinstance(v, int) or v > SCHEMA_VERSION:
        raise SessionError(f"{path} has schema_version {v!r}; this seairl reads up to "
                           f"{SCHEMA_VERSION} (upgrade seairl to read it)")
    try:
        return TrainConfig.from_dict(d)
    except (TypeError, ValueError) as e:
        raise SessionError(f"{path}: {e}") from e


def read_table(root: Path, name: str) -> pd.DataFrame | None:
    """``metrics``, ``evals`` or ``subtask_stats`` as a DataFrame (None if not written yet)."""
    path = Path(root) / f"{name}.parquet"
    if not path.exists():
        return None
    try:
        return pd.read_parquet(path)
    except Exception as e:
        raise SessionError(f"{path} is corrupt or half-written ({type(e).__name__}: {e})") from e


def session_status(root: Path) -> dict:
    """State of a session: running / finished / crashed / corrupt, with the reason if corrupt.

    A session whose status says running but whose process is gone is reported crashed.
    """
    root = Path(root)
    info = {"name": root.name, "path": str(root)}
    try:
        cfg = read_config(root)
        info.update(algo=cfg.algo, suite=cfg.suite, seed=cfg.seed, steps=cfg.steps)
        st_path = root / "status.json"
        # no status yet: its writer was stopped right after writing the config, or is about to write it
        st = json.loads(st_path.read_text()) if st_path.exists() else {"state": "running"}
        state = st.get("state", "unknown")
        if state == "running" and not _writer_alive(root, st.get("pid")):
            state = "crashed"
        info.update(state=state, iteration=st.get("iteration"), env_steps=st.get("env_steps"),
                    error=st.get("error"))
        for name in ("metrics", "evals"):
            read_table(root, name)
        ev = read_table(root, "evals")
        if ev is not None and len(ev):
            per_iter = ev.groupby("iteration")["success_rate"].mean()
            info["best_success"] = float(per_iter.max())
            info["final_success"] = float(per_iter.iloc[-1])
            info["final_return"] = float(ev.groupby("iteration")["mean_return"].mean().iloc[-1])
        info["checkpoints"] = len(list_checkpoints(root))
        load_latest_checkpoint(root)        # the newest checkpoint loads (a running session prunes old ones)
    except (SessionError, json.JSONDecodeError) as e:
        info.update(state="corrupt", error=str(e))
    return info


def _writer_alive(root: Path, pid) -> bool:
    """A session written with a lock is alive while its lock is held (immune to pid reuse);
    older sessions, without a lock file, by their recorded pid."""
    if (Path(root) / LOCK_NAME).exists():
        return is_locked(root)
    return _pid_alive(pid)


def _pid_alive(pid) -> bool:
    if not isinstance(pid, int):
        return False
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:
        return True


def list_sessions(sessions_dir: Path = Path("sessions")) -> list[dict]:
    """Every session folder under ``sessions_dir`` with its status (corrupt ones included)."""
    d = Path(sessions_dir)
    if not d.exists():
        return []
    return [session_status(p) for p in sorted(d.iterdir()) if p.is_dir() and (p / "config.json").exists()]


def _iteration_files(root: Path, sub: str) -> list[int]:
    d = Path(root) / sub
    if not d.exists():
        return []
    return sorted(int(p.stem[2:]) for p in d.glob("it*.npz"))


def list_analysis(root: Path) -> list[int]:
    """Iterations at which reward statistics / embeddings were written."""
    return _iteration_files(root, "analysis")


def list_rollouts(root: Path) -> list[int]:
    """Iterations at which evaluated rollouts were saved."""
    return _iteration_files(root, "rollouts")


def _load_npz_tree(path: Path) -> dict:
    if not path.exists():
        raise SessionError(f"{path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            out: dict = {}
            for k in z.files:
                head, leaf = k.rsplit("/", 1)
                out.setdefault(head, {})[leaf] = z[k]
            return out
    except SessionError:
        raise
    except Exception as e:
        raise SessionError(f"{path} is corrupt ({type(e).__name__}: {e})") from e


def load_analysis(root: Path, iteration: int) -> dict:
    """``{"expert"|"policy": {features, r, f, c, scenario, true_phase}}`` at ``iteration``.

    ``r`` is the unshaped reward r_ξ(s,a,c), ``f`` the shaped f (AIRL forms) or the
    discriminator logit (GAIL forms); ``true_phase`` is -1 for policy samples.
    """
    return _load_npz_tree(Path(root) / "analysis" / f"it{int(iteration):06d}.npz")


def load_rollouts(root: Path, iteration: int) -> dict:
    """``{scenario: {c, log_q, r, f, env_reward, success, ee, action}}``: one evaluated rollout
    per scenario at ``iteration`` (deterministic actions, c from the posterior)."""
    return _load_npz_tree(Path(root) / "rollouts" / f"it{int(iteration):06d}.npz")


def scenario_names(root: Path) -> tuple[str, ...]:
    """All scenario names of the session's suite (what ``scenario`` indices refer to)."""
    from ..envs import get_suite
    return get_suite(read_config(root).suite).all_scenarios


def transfer_results(root: Path) -> dict[str, pd.DataFrame]:
    """``{init: evals table}`` of the session's transfer runs (``seairl transfer``)."""
    out = {}
    d = Path(root) / "transfer"
    if d.exists():
        for sub in sorted(d.iterdir()):
            t = read_table(sub, "evals")
            if t is not None:
                out[sub.name] = t
    return out


def transfer_runs(root: Path) -> dict[str, dict]:
    """The session's transfer runs (``seairl transfer``, ``python -m seairl.bench.transfer``) by folder
    name: ``{"evals": the curve table, "run": run.json or None}``; the zero-shot control's evals carry
    a ``policy`` column."""
    out = {}
    d = Path(root) / "transfer"
    if d.exists():
        for sub in sorted(p for p in d.iterdir() if p.is_dir()):
            t = read_table(sub, "evals")
            if t is None:
                continue
            run = sub / "run.json"
            out[sub.name] = {"evals": t, "run": json.loads(run.read_text()) if run.is_file() else None}
    return out


CHECKS = ("reward_check", "posterior_check")
"""The check results a session may hold: ``seairl reward-check`` / ``seairl posterior-check``, one JSON per checkpoint."""


def list_checks(root: Path, kind: str = "reward_check") -> list[str]:
    """Names of the session's checks of ``kind`` (:data:`CHECKS`: ``<kind>/<checkpoint>.json``), oldest checkpoint first."""
    if kind not in CHECKS:
        raise ValueError(f"kind: one of {CHECKS}, not {kind!r}")
    d = Path(root) / kind
    return sorted(p.stem for p in d.glob("*.json")) if d.is_dir() else []


def list_reward_checks(root: Path) -> list[str]:
    """:func:`list_checks` of the reward checks."""
    return list_checks(root, "reward_check")


def load_reward_check(root: Path, name: str) -> dict:
    """One reward check (:func:`seairl.analysis.reward_check.reward_check`'s result) by name."""
    return load_check(root, name, "reward_check")


def load_check(root: Path, name: str, kind: str) -> dict:
    """One check of ``kind`` (:data:`CHECKS`) by name: :func:`seairl.analysis.reward_check.reward_check`'s or
    :func:`seairl.analysis.posterior_check.posterior_check`'s result."""
    if kind not in CHECKS:
        raise ValueError(f"kind: one of {CHECKS}, not {kind!r}")
    p = Path(root) / kind / f"{name}.json"
    try:
        return json.loads(p.read_text())
    except FileNotFoundError:
        raise SessionError(f"{p} does not exist") from None
    except (OSError, ValueError) as e:
        raise SessionError(f"{p} is corrupt ({type(e).__name__}: {e})") from e


def transfer_file(root: Path, name: str):
    """A JSON result beside the transfer runs (``transfer/<name>``: a reward correlation, the latent
    swap), or None if there is none."""
    p = Path(root) / "transfer" / name
    return json.loads(p.read_text()) if p.is_file() else None
