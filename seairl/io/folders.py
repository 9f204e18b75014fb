"""Session folders, whoever writes them: the errors, the writer lock, the trash, claiming a folder, atomic writes.

Safety rules (what :func:`claim_folder` enforces for every writer: ``train``, ``transfer``): a folder that holds
anything is never written into unless the caller resumes it (its old contents can be moved, never deleted, to
``<sessions_dir>/.trash/<name>-<date>/``); a writer holds an exclusive ``flock`` on ``<folder>/.lock`` while it runs
(released by the kernel when the process dies, so a crashed session is resumable at once; a second writer is refused
with the holder's pid); a writer that fails before it wrote anything worth keeping removes the folder it made.
"""
from __future__ import annotations

import fcntl
import json
import os
import shutil
import signal
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd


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
