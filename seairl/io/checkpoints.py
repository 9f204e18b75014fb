"""Checkpoints and an off-policy learner's replay buffer on disk: names, listing, safe loading."""
from __future__ import annotations

import re
from pathlib import Path


from .folders import SessionError

CKPT_RE = re.compile(r"ckpt-(\d+)\.pt$")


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
