"""Sessions: the one thing the training core writes and the workbench reads (DESIGN.md §5).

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

Every file is written atomically (temp file, fsync, rename). The reading API is the
module-level functions at the bottom; the workbench uses only those.
"""
from __future__ import annotations

import json
import os
import re
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

CKPT_RE = re.compile(r"ckpt-(\d+)\.pt$")


class SessionError(ValueError):
    """A session folder or file that cannot be read; the message names the file."""


@contextmanager
def atomic_path(path: Path):
    """Yield a temp path beside ``path``; on success fsync it and rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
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
    """Writes one session folder; used by the trainer only."""

    def __init__(self, root: Path):
        self.root = Path(root)
        (self.root / "checkpoints").mkdir(parents=True, exist_ok=True)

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

        path = self.root / "checkpoints" / f"ckpt-{iteration:06d}.pt"
        with atomic_path(path) as tmp:
            torch.save(state, tmp)
        ckpts = list_checkpoints(self.root)
        for old in ckpts[:-keep]:
            if int(CKPT_RE.search(old.name).group(1)) % 50 != 0:
                old.unlink(missing_ok=True)
        return path


def list_checkpoints(root: Path) -> list[Path]:
    d = Path(root) / "checkpoints"
    if not d.exists():
        return []
    found = [p for p in d.iterdir() if CKPT_RE.search(p.name)]
    return sorted(found, key=lambda p: int(CKPT_RE.search(p.name).group(1)))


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
def read_config(root: Path):
    """The session's resolved :class:`TrainConfig` (newer schema versions are refused)."""
    from .config import SCHEMA_VERSION, TrainConfig

    path = Path(root) / "config.json"
    if not path.exists():
        raise SessionError(f"{path} does not exist: not a session folder")
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SessionError(f"{path} is not valid JSON ({e})") from e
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
        st = json.loads(st_path.read_text()) if st_path.exists() else {"state": "unknown"}
        state = st.get("state", "unknown")
        if state == "running" and not _pid_alive(st.get("pid")):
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
        ck = list_checkpoints(root)
        info["checkpoints"] = len(ck)
        if ck:
            load_checkpoint(ck[-1])
    except (SessionError, json.JSONDecodeError) as e:
        info.update(state="corrupt", error=str(e))
    return info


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
    from .envs import get_suite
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
