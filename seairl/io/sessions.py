"""Sessions: the one thing the training core writes and the workbench reads (docs/design.md).

Layout of ``sessions/<name>/``::

    config.json          resolved TrainConfig (with schema_version)
    demos.json           what it learns from: the demonstrations file, episodes per scenario, the rows'
                         SHA-256, the expert's level; and the code (version, git commit, dirty)
    status.json          state (running / finished / crashed), pid, heartbeat, last iteration
    metrics.parquet      one row per iteration (losses/…, reward/…, posterior/…, charts/…)
    evals.parquet        one row per (iteration, scenario) evaluation
    subtask_stats.parquet per-sub-task reward statistics (r and f per c, expert vs policy)
    analysis/it*.npz     r, f, c, scenario, true phase and state-action features of expert /
                         policy samples per evaluation (Fig. 5 statistics, t-SNE of Fig. 6)
    rollouts/it*.npz     one evaluated rollout per scenario (c, log Q, r, f, path)
    checkpoints/ckpt-<iteration>.pt   everything needed to resume (torch, weights_only-safe): the newest 3,
                         every 50th and the imitation checkpoint (:func:`imitation_checkpoint`)
    transfer/<run>/      a frozen-reward run (``seairl transfer``); a re-optimisation's paid.json
    recording.rrd        Rerun recording
    .lock                the writer's lock (an OS file lock; holds the writer's pid)

Every file is written atomically (temp file, fsync, rename). This module is the reading API (the workbench uses
only it, and never needs the lock) and the one import for everything else about sessions, which lives by role in
:mod:`seairl.io.folders` (errors, the writer lock, the trash, claiming a folder, atomic writes),
:mod:`seairl.io.writer` (:class:`SessionWriter`, the trainer's) and :mod:`seairl.io.checkpoints` (checkpoints and
replay buffers).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

# the folders, writer and checkpoint layers, re-exported: ``seairl.io.sessions`` stays the one import for callers
from .checkpoints import (CKPT_RE, ReplayBufferError, checkpoint_name, list_checkpoints, load_checkpoint,  # noqa: F401
                          load_latest_checkpoint, read_replay, replay_path)
from .folders import (LOCK_NAME, TRASH_NAME, Claim, FolderLock, SessionBusy, SessionError, SessionExists,  # noqa: F401
                      _fault_point, _pid_alive, atomic_path, check_free, claim_folder, copy_to_trash, folder_contents, is_locked,
                      move_to_trash, session_trash, write_json, write_table)
from .writer import SessionWriter  # noqa: F401


def load_models(session_dir: str | Path, checkpoint: str | Path | None = None):
    """The session's networks from ``checkpoint`` (:func:`resolve_checkpoint`; default: its latest), frozen,
    eval mode."""
    from ..core.models import Models

    session_dir = Path(session_dir)
    cfg = read_config(session_dir)
    checkpoint = resolve_checkpoint(session_dir, checkpoint)
    if checkpoint is None:
        latest = load_latest_checkpoint(session_dir)
        if latest is None:
            raise SessionError(f"session {session_dir} has no checkpoints")
        st = latest[1]
    else:
        st = load_checkpoint(checkpoint)
    sd = st["models"]
    obs_dim = sd["norm.mean"].shape[0]
    act_dim = sd["policy.log_std"].shape[0]
    models = Models(obs_dim, act_dim, cfg)
    models.load_state_dict(sd)
    models.requires_grad_(False)
    models.eval()
    return models, cfg, st

IMITATION = "imitation"
"""What ``--checkpoint`` takes for a session's imitation checkpoint (:func:`imitation_checkpoint`)."""
IMITATION_FRACTION = 0.9
"""An evaluation imitates the demonstrations when it reaches this fraction of their level."""


def resolve_checkpoint(root: Path, checkpoint: str | Path | None) -> Path | None:
    """The checkpoint file ``checkpoint`` names in session ``root``: None (or "") for the latest (None is
    returned), :data:`IMITATION` for :func:`imitation_checkpoint`, else a path or a file name under
    ``<root>/checkpoints/``; a :class:`SessionError` naming the kept checkpoints if there is no such file."""
    if checkpoint is None or str(checkpoint) == "":
        return None
    root = Path(root)
    if str(checkpoint) == IMITATION:
        return imitation_checkpoint(root)
    path = Path(checkpoint)
    if not path.is_absolute() and not path.exists():
        path = root / "checkpoints" / path
    if not path.exists():
        kept = ", ".join(p.name for p in list_checkpoints(root)) or "none"
        raise SessionError(f"--checkpoint {checkpoint}: no such checkpoint in {root / 'checkpoints'} (kept: {kept}; "
                           f"or --checkpoint {IMITATION})")
    return path


def imitation_target(suite: str, level: dict | None) -> tuple[str, float] | None:
    """``(evals column, value)`` an evaluation must reach to imitate the demonstrations:
    :data:`IMITATION_FRACTION` × their mean return (locomotion) or success rate (manipulation), from
    ``level`` (:func:`seairl.data.demos.level_of`); None where the demonstrations record neither."""
    from ..envs import get_suite

    if not level:
        return None
    if get_suite(suite).metric == "return":
        return "mean_return", IMITATION_FRACTION * float(level["mean_return"])
    if level.get("mean_success") is None:
        return None
    return "success_rate", IMITATION_FRACTION * float(level["mean_success"])


def imitation_iteration(evals, target: tuple[str, float]) -> int | None:
    """The first evaluation after the start (iteration > 0) whose mean over the scenarios reaches
    ``target`` (:func:`imitation_target`); None if none has yet, or if the start (iteration 0) already
    had — a policy that starts at the demonstrations' level (a BC start) has no imitation point.
    ``evals``: the evaluation rows (a DataFrame or a list of dicts)."""
    column, value = target
    ev = pd.DataFrame(evals)
    if ev.empty:
        return None
    per = ev.groupby("iteration")[column].mean().sort_index()
    if 0 in per.index and per.loc[0] >= value:
        return None
    hit = per[(per.index > 0) & (per >= value)]
    return int(hit.index[0]) if len(hit) else None


def imitation_checkpoint(root: Path) -> Path:
    """The session's *imitation checkpoint*: the first checkpoint written at or after the first evaluation
    whose mean reaches :data:`IMITATION_FRACTION` × the demonstrations' level (:func:`imitation_iteration`).
    Its reward is the one learned while the policy first imitated the expert, before the discriminator
    specialised on a policy near it (AIRL transfers an early reward too: Fu et al. 2018, App. D.3). The
    trainer never prunes it. A :class:`SessionError` saying why where there is none: the demonstrations
    record no level, the start was already there, no evaluation got there, or the checkpoint was not kept
    (a session trained before the trainer kept it)."""
    from ..data.demos import expert_level

    root = Path(root)
    cfg = read_config(root)
    level = (read_demos(root) or {}).get("expert_level") or expert_level(cfg.demos)
    target = imitation_target(cfg.suite, level)
    what = f"--checkpoint {IMITATION} ({root})"
    if target is None:
        raise SessionError(f"{what}: its demonstrations ({cfg.demos}) record no per-episode returns or successes, "
                           f"so there is no level to reach; name a checkpoint file instead")
    column, value = target
    measure = "mean return" if column == "mean_return" else "success rate"
    ev = read_table(root, "evals")
    it = imitation_iteration(ev if ev is not None else [], target)
    if it is None:
        per = ev.groupby("iteration")[column].mean() if ev is not None and len(ev) else pd.Series(dtype=float)
        if 0 in per.index and per.loc[0] >= value:
            raise SessionError(f"{what}: its start (iteration 0) already reached {IMITATION_FRACTION:g} × the "
                               f"demonstrations' {measure} ({per.loc[0]:,.2f} ≥ {value:,.2f}), so it has no imitation "
                               f"checkpoint (a BC start); name a checkpoint file instead")
        best = f"; its best: {per.max():,.2f} at iteration {int(per.idxmax())}" if len(per) else ""
        raise SessionError(f"{what}: no evaluation reached {IMITATION_FRACTION:g} × the demonstrations' {measure} "
                           f"({value:,.2f}){best}")
    every = max(int(cfg.checkpoint_every), 1)
    after = [p for p in list_checkpoints(root) if int(CKPT_RE.search(p.name).group(1)) >= it]
    if not after or int(CKPT_RE.search(after[0].name).group(1)) - it >= every:
        kept = ", ".join(p.name for p in list_checkpoints(root)) or "none"
        raise SessionError(f"{what}: the first checkpoint at or after iteration {it} (the first evaluation at "
                           f"{IMITATION_FRACTION:g} × the demonstrations' {measure}) was not kept (kept: {kept}); "
                           f"sessions trained since 2026-12-25 keep it")
    return after[0]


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


def read_demos(root: Path) -> dict | None:
    """A session's ``demos.json`` (the file it learned from, the expert's episodes per scenario, transitions);
    None for a session written before it existed."""
    p = Path(root) / "demos.json"
    try:
        return json.loads(p.read_text())
    except FileNotFoundError:
        return None
    except ValueError as e:
        raise SessionError(f"{p}: not valid JSON ({e})") from None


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


_STATUS_INPUTS = ("config.json", "status.json", "evals.parquet", "metrics.parquet")


def files_stamp(paths, relative_to: Path | None = None) -> tuple:
    """(name, mtime, size) of each of ``paths`` that exists, sorted — a cheap key for a cache of what was read
    from them: equal stamps, same files. Names are relative to ``relative_to`` where given. A file that
    vanishes between listing and stat is left out."""
    out = []
    for p in map(Path, paths):
        try:
            s = p.stat()
        except OSError:
            continue
        out.append((str(p.relative_to(relative_to) if relative_to is not None else p), s.st_mtime_ns, s.st_size))
    return tuple(sorted(out))


def status_stamp(root: Path) -> tuple:
    """What :func:`session_status` reads, cheaply (sizes and mtimes of its files, the newest checkpoint): equal
    stamps give the same status, so a reader may cache the status on ``(root, stamp)``. A session whose status
    says running gets the time too (to the second), so that its writer's death is seen."""
    root = Path(root)
    out = [files_stamp([root / n for n in _STATUS_INPUTS], root)]
    ck = list_checkpoints(root)
    if ck:
        try:
            s = ck[-1].stat()
            out.append((ck[-1].name, len(ck), s.st_mtime_ns, s.st_size))
        except OSError:
            out.append(("vanished", time.time()))
    try:
        running = json.loads((root / "status.json").read_text()).get("state") == "running"
    except (OSError, ValueError, AttributeError):
        running = True                     # no or half-written status: look again next time
    if running:
        out.append(int(time.time()))
    return tuple(out)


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
    """The session's transfer runs (``seairl transfer``, ``python experiments/transfer_grid.py``) by folder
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
