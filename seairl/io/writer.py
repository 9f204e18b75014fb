"""The one writer of a session folder (the trainer's): config, status, tables, analysis files, checkpoints."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from .checkpoints import CKPT_RE, checkpoint_name, list_checkpoints, replay_path
from .folders import atomic_path, write_json, write_table


def code_version() -> dict:
    """The code that writes a session: ``{"seairl": version, "commit": git HEAD or None, "dirty": bool or None}``;
    commit / dirty are read from the git checkout the package runs from (None for an installed copy, or where git
    is missing or slow)."""
    import subprocess

    from .. import __version__
    here = Path(__file__).resolve().parent
    out = {"seairl": __version__, "commit": None, "dirty": None}
    try:
        git = lambda cwd, *a: subprocess.run(["git", "-C", str(cwd), *a], capture_output=True,  # noqa: E731
                                             text=True, timeout=10, check=True).stdout.strip()
        top = Path(git(here, "rev-parse", "--show-toplevel"))
        if (top / "seairl" / "io" / "writer.py").resolve() != Path(__file__).resolve():
            return out                           # a git folder above an installed copy, not this package's checkout
        out["commit"] = git(top, "rev-parse", "HEAD")
        out["dirty"] = bool(git(top, "status", "--porcelain", "--untracked-files=no", "--", "seairl"))
    except (OSError, subprocess.SubprocessError):
        pass
    return out


class SessionWriter:
    """Writes one session folder; used by the trainer only. Make it with :func:`claim_folder`
    first (the writer assumes the folder is this process's)."""

    def __init__(self, root: Path):
        self.root = Path(root)      # sub-folders are made by the first file written into them

    def write_config(self, cfg_dict: dict) -> None:
        write_json(self.root / "config.json", cfg_dict)

    def write_demos(self, summary: dict) -> None:
        """``demos.json``: what the session learns from (:func:`seairl.data.demos.demos_summary`, its rows'
        fingerprint included) and, under ``code``, what learns from it (:func:`code_version`), so that two
        sessions of one command that differ can say whether their inputs did."""
        write_json(self.root / "demos.json", {**summary, "code": code_version()})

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

    def save_checkpoint(self, iteration: int, state: dict, keep: int = 3, protect: int | None = None) -> Path:
        """Write ``checkpoints/ckpt-<iteration>.pt`` atomically; keep the newest ``keep``, every iteration
        that is a multiple of 50 and, given ``protect`` (an iteration), the first checkpoint at or after it
        (the imitation checkpoint: :func:`seairl.io.sessions.imitation_checkpoint`); older ones are pruned."""
        import torch

        path = self.root / "checkpoints" / checkpoint_name(iteration)
        with atomic_path(path) as tmp:
            torch.save(state, tmp)
        ckpts = list_checkpoints(self.root)
        its = [int(CKPT_RE.search(p.name).group(1)) for p in ckpts]
        kept = next((i for i in its if i >= protect), None) if protect is not None else None
        for old, i in zip(ckpts[:-keep], its):
            if i % 50 != 0 and i != kept:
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
