"""The training loop, written once: collect a rollout, update, log, evaluate every ``eval_every``
iterations and at the end, checkpoint every ``checkpoint_every`` — until ``steps`` environment steps.

Every run that trains a policy goes through :func:`train_loop`, with its rollouts from the one
collector (:class:`seairl.core.rollout.Collector`) and its updates through the one learner interface
(:class:`seairl.core.learners.Learner`):

* a session (:class:`seairl.training.trainer.Trainer`): Alg. 1, the reward learned as it goes;
* a run on a frozen reward (:class:`seairl.training.transfer.FrozenRewardRun`): the transfer phase,
  its environment-reward oracle and the re-optimisation check on the train scenarios — the same loop
  with nothing but the policy learning.

What differs between them is what a :class:`Run` does in its steps, not the loop.
"""
from __future__ import annotations

import time
from typing import Protocol

from ..core.adversarial import finite
from ..core.rollout import Batch, Collector


class Run(Protocol):
    """What :func:`train_loop` drives."""
    iteration: int                 # updates done (0 = the start)
    env_steps: int                 # environment steps collected
    wall_time: float               # seconds trained, over every process that ran this run
    collector: Collector

    def collect(self) -> Batch: ...                       # one rollout with the current networks (counts env_steps)
    def update(self, batch: Batch) -> dict: ...          # the iteration's learning; its metrics
    def after_update(self) -> None: ...                  # e.g. Φ' ← Φ every target_sync_every iterations
    def evaluate(self, batch: Batch, last: bool) -> dict: ...   # the evaluation metrics ("eval/…")
    def log(self, row: dict) -> None: ...                # one metrics row per iteration
    def save(self) -> None: ...                          # a checkpoint


def train_loop(run: Run, steps: int, eval_every: int, checkpoint_every: int = 0, t_start: float | None = None) -> dict:
    """Iterate ``run`` until it has ``steps`` environment steps; returns the last row. An evaluation every
    ``eval_every`` iterations (0: only at the end) and at the end; a checkpoint every ``checkpoint_every``
    iterations (0: none before the end) and at the end. ``t_start``: when the run's clock started (a resumed session's
    is ``time.time() − wall_time``)."""
    t_start = time.time() - run.wall_time if t_start is None else t_start
    row: dict = {}
    while run.env_steps < steps:
        t0 = time.time()
        batch = run.collect()
        t1 = time.time()
        stats = run.update(batch)
        run.iteration += 1
        run.after_update()
        run.wall_time = time.time() - t_start
        row = {"iteration": run.iteration, "env_step": run.env_steps, "wall_time": run.wall_time,
               "time/rollout_s": t1 - t0, "time/update_s": time.time() - t1,
               **run.collector.episode_stats(), **stats}
        last = run.env_steps >= steps
        if (eval_every and run.iteration % eval_every == 0) or last:
            row.update(run.evaluate(batch, last))
        run.log(row)
        if last or (checkpoint_every and run.iteration % checkpoint_every == 0):
            run.save()
    return row


def learner_metrics(out: dict, iteration: int, policy) -> dict:
    """A learner update's returns as metrics: its three losses (a non-finite one raises
    :class:`seairl.core.adversarial.TrainingDiverged`), its own numbers, and π's mean log σ."""
    return {"losses/policy": finite("policy", out.pop("losses/policy"), iteration),
            "losses/value": finite("value", out.pop("losses/value"), iteration),
            "losses/entropy": float(out.pop("losses/entropy").detach()),
            "policy/log_std_mean": float(policy.log_std.detach().mean()),
            **out}
