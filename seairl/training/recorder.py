"""What a training run writes into its session folder, apart from the loop itself.

:class:`SessionRecorder` is called by :class:`seairl.training.trainer.Trainer` at fixed points: :meth:`claim`
(the folder and its lock, :func:`seairl.io.sessions.claim_folder`), :meth:`open` (config, status, the
Rerun recording), :meth:`log` (one metrics row per iteration, to the table and
to Rerun), :meth:`evaluate` (the policy's episodes, the first rollout per scenario, the analysis
export), :meth:`save_checkpoint`, and :meth:`close` (or :meth:`abort`, before anything worth
keeping was written). It owns the rows written so far (``metrics``, ``evals``,
``subtask_rows``), so a resumed run continues them (:meth:`resume_rows`).

The analysis export per evaluation (read by the workbench through :mod:`seairl.io.sessions`):

* ``subtask_stats``: per sub-task c, mean/std of the unshaped r and of f on expert and policy
  transitions (Fig. 5: reward normalisation per sub-task);
* ``analysis/it<N>.npz``: up to 2,500 expert and 2,500 policy (s, a) samples with r, f, c, scenario
  and true phase (Fig. 6: the t-SNE of sub-task clusters);
* ``rollouts/it<N>.npz``: the first evaluated rollout of each scenario (c, log Q, r, f, path).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import torch

from ..core.reward import Transitions
from ..io.sessions import (Claim, SessionWriter, check_free, claim_folder, imitation_iteration, read_table,
                           session_trash)


class SessionRecorder:
    """The session folder ``root`` of a run of ``cfg`` (``latent_dim`` K colours c in Rerun).
    Construction writes nothing; :meth:`open` starts writing, :meth:`close` ends it. ``overwrite``:
    a folder that holds a session is moved to the trash when claimed (else :class:`SessionExists`)."""

    def __init__(self, root: Path, cfg, latent_dim: int, overwrite: bool = False):
        self.root, self.cfg, self.latent_dim, self.overwrite = Path(root), cfg, latent_dim, overwrite
        self.metrics: list[dict] = []
        self.evals: list[dict] = []
        self.imitation_target: tuple[str, float] | None = None   # (:func:`seairl.io.sessions.imitation_target`)
        self.subtask_rows: list[dict] = []
        self.writer: SessionWriter | None = None
        self.rerun = None
        self.bar = None
        self._claim: Claim | None = None

    def ways_on(self) -> str:
        return (f"Continue it with `seairl train --resume {self.root}`, train beside it with another "
                f"--session NAME, or pass --overwrite to move it to {session_trash(self.root)}/ (nothing is deleted).")

    def check_free(self) -> None:
        """:class:`~seairl.io.sessions.SessionExists` now, before any work, if the folder is not free."""
        check_free(self.root, overwrite=self.overwrite, ways_on=self.ways_on())

    def claim(self, resume: bool = False) -> None:
        """Take the folder and its lock (``resume``: an existing session's), unless already held."""
        if self._claim is None:
            self._claim = (claim_folder(self.root, resume=True) if resume else
                           claim_folder(self.root, overwrite=self.overwrite, ways_on=self.ways_on()))

    def abort(self, error: BaseException, iteration: int) -> None:
        """A run that failed before its first checkpoint (nothing worth keeping): a folder it made
        is removed; one it took over (resumed) is marked crashed and released."""
        self._close_rerun()
        if self._claim.created:
            self._claim.abandon()
        else:
            if self.writer is not None:
                self.set_status("crashed", iteration=iteration, error=f"{type(error).__name__}: {error}")
            self._claim.release()
        self._claim = None

    def resume_rows(self, iteration: int) -> None:
        """Keep exactly the session's rows up to ``iteration`` (the checkpoint's): none lost before
        it, none duplicated after."""
        def upto(name):
            t = read_table(self.root, name)
            return t[t["iteration"] <= iteration].to_dict("records") if t is not None else []
        self.metrics, self.evals, self.subtask_rows = upto("metrics"), upto("evals"), upto("subtask_stats")

    def open(self, fresh: bool, iteration: int) -> None:
        """Write the config and the status "running"; open the Rerun recording (unless turned off) —
        a resumed run writes a new part with the same recording id, which Rerun merges."""
        from ..io import recording
        self.writer = SessionWriter(self.root)
        self.writer.write_config(dataclasses.asdict(self.cfg))
        self.writer.set_status("running", iteration=iteration)
        if recording.enabled():
            name = "recording.rrd" if fresh else f"recording-from-{iteration:06d}.rrd"
            self.rerun = recording.RerunRecorder(self.root / name, self.cfg.session, self.latent_dim)

    def set_status(self, state: str, **extra) -> None:
        self.writer.set_status(state, **extra)

    def start_progress(self, iteration: int, show: bool = True) -> None:
        """A progress bar over the run's iterations, from ``iteration``; :meth:`log` moves it."""
        from tqdm.auto import tqdm
        cfg = self.cfg
        self.bar = tqdm(total=math.ceil(cfg.steps / (cfg.num_envs * cfg.rollout_steps)), initial=iteration,
                        desc=f"{cfg.algo} {cfg.suite}", unit="it", disable=not show)

    def log(self, row: dict) -> None:
        """One metrics row (``iteration``, ``env_step``, namespaced scalars): the table, Rerun and
        the progress bar (if started)."""
        self.metrics.append(row)
        self.writer.write_metrics(self.metrics)
        if self.rerun is not None:
            self.rerun.log_scalars(row["iteration"], row["env_step"], row)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix({k.split("/")[-1]: f"{v:.2f}" for k, v in row.items()
                                  if k in ("charts/episode_return", "eval/success_rate", "losses/discriminator")
                                  and isinstance(v, float) and not math.isnan(v)})

    def save_checkpoint(self, iteration: int, state: dict) -> Path:
        """The checkpoint; the imitation checkpoint (the first at or after the first evaluation at the
        demonstrations' level, :func:`seairl.io.sessions.imitation_checkpoint`) is never pruned."""
        it = imitation_iteration(self.evals, self.imitation_target) if self.imitation_target else None
        return self.writer.save_checkpoint(iteration, state, protect=it)

    def close(self) -> None:
        """Close the progress bar and the Rerun recording, release the folder's lock."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        self._close_rerun()
        if self._claim is not None:
            self._claim.release()
            self._claim = None

    def _close_rerun(self) -> None:
        if self.rerun is not None:
            self.rerun.close()
            self.rerun = None

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, models, reward, suite, scenarios, expert, iteration: int, env_steps: int,
                 rows: dict | None = None) -> dict:
        """Evaluate the policy (``cfg.eval_episodes`` per scenario, c = argmax Q, mean actions); write
        the evaluation rows, the first rollout per scenario (also to Rerun, every
        ``rerun_rollout_every`` evaluations and at the first and last) and the analysis export of
        ``expert`` (:class:`seairl.core.adversarial.ExpertTransitions`) and the policy's rollout ``rows``
        (:meth:`seairl.core.rollout.Batch.rows`, if any). Returns ``eval/mean_return``, ``eval/success_rate``."""
        from .evaluation import evaluate_policy
        results, traces, envs = evaluate_policy(models, suite, scenarios, self.cfg.eval_episodes,
                                                record=True, keep_envs=True)
        out = self._log_eval(results, iteration, env_steps)
        first = {}
        for r, tr, env in zip(results, traces, envs):
            if r["scenario"] not in first:
                first[r["scenario"]] = (tr, env)
        arrays = {f"{scn}/{k}": np.asarray(tr[k]) for scn, (tr, _) in first.items()
                  for k in ("c", "log_q", "r", "f", "env_reward", "success", "ee", "action")}
        self.writer.write_npz(f"rollouts/it{iteration:06d}.npz", arrays)
        if self.rerun is not None and self._record_rollouts_now(iteration, env_steps):
            from ..io.mujoco_scene import has_mujoco, mujoco_of
            for scn, (tr, env) in first.items():
                self.rerun.log_rollout(iteration, scn, tr, mujoco_of(env)[0] if has_mujoco(env) else None)
        self._write_analysis(models, reward, expert, iteration, env_steps, rows)
        return out                  # (the envs are the evaluation pool's: not closed here)

    def _record_rollouts_now(self, iteration: int, env_steps: int) -> bool:
        k = self.cfg.rerun_rollout_every
        n_eval = len({r["iteration"] for r in self.evals}) - 1
        return iteration == 0 or env_steps >= self.cfg.steps or (k > 0 and n_eval % k == 0)

    def _log_eval(self, results: list[dict], iteration: int, env_steps: int) -> dict:
        for scn in dict.fromkeys(r["scenario"] for r in results):
            rs = [r for r in results if r["scenario"] == scn]
            self.evals.append({"iteration": iteration, "env_step": env_steps, "scenario": scn,
                               "episodes": len(rs), "mean_return": float(np.mean([r["return"] for r in rs])),
                               "std_return": float(np.std([r["return"] for r in rs])),
                               "success_rate": float(np.mean([r["success"] for r in rs]))})
        self.writer.write_evals(self.evals)
        return {"eval/mean_return": float(np.mean([r["return"] for r in results])),
                "eval/success_rate": float(np.mean([r["success"] for r in results]))}

    @torch.no_grad()
    def _write_analysis(self, models, reward, expert, iteration: int, env_steps: int, rows: dict | None) -> None:
        """Per-sub-task statistics of r and f on expert and policy transitions (Fig. 5), and
        state-action samples with scenario / inferred c / true phase for t-SNE (Fig. 6)."""
        m, g, E = models, torch.Generator().manual_seed(iteration), expert
        ei = torch.randperm(len(E), generator=g)[:2500]
        srcs = [("expert", E.s[ei], E.a[ei], E.c[ei], E.s_next[ei], E.c_next[ei],
                 torch.as_tensor(E.scenario[ei.numpy()]).long(), torch.as_tensor(E.true_phase[ei.numpy()]).long())]
        if rows is not None:
            pi = torch.randperm(rows["n"], generator=g)[:2500]
            srcs.append(("policy", rows["s"][pi], rows["a"][pi], rows["c"][pi], rows["s_next"][pi],
                         rows["c_next"][pi], rows["scenario"][pi].long(), torch.full((len(pi),), -1)))
        stats, arrays = [], {}
        for name, s, a, c, sn, cn, scn, phase in srcs:
            c1h, cn1h = m.one_hot(c), m.one_hot(cn)
            r = reward.base(s, a, c1h)
            fval = reward.f(Transitions(s, a, c1h, sn, cn1h))
            for k in sorted(set(c.tolist())):
                sel = c == k
                stats.append({"iteration": iteration, "env_step": env_steps, "source": name, "c": int(k),
                              "n": int(sel.sum()), "r_mean": float(r[sel].mean()), "r_std": float(r[sel].std()),
                              "f_mean": float(fval[sel].mean()), "f_std": float(fval[sel].std())})
            arrays.update({f"{name}/features": torch.cat([s[:, :-1], a], -1).numpy().astype(np.float32),
                           f"{name}/r": r.numpy(), f"{name}/f": fval.numpy(), f"{name}/c": c.numpy(),
                           f"{name}/scenario": scn.numpy(), f"{name}/true_phase": phase.numpy()})
        self.subtask_rows = [r for r in self.subtask_rows if r["iteration"] != iteration] + stats
        self.writer.write_subtask_stats(self.subtask_rows)
        self.writer.write_npz(f"analysis/it{iteration:06d}.npz", arrays)
