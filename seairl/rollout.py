"""The rollout step, written once: c_t ~ Q_ψ(·|s_t, a_{t-1}, c_{t-1}), then a_t ~ π_θ(·|s_t, c_t).

:class:`RolloutStepper` owns the recurrent state of a batch of environments — the previous action
a_{t-1} and sub-task c_{t-1} the posterior reads (zero at an episode's first step) — and its reset
where an episode ends. It runs on one of two backends, chosen when it is made:

* ``fast=True``: the numpy snapshot :class:`seairl.actor.NumpyActor` (training rollouts: a torch op
  per environment step costs more than the arithmetic at 8 rows); call :meth:`RolloutStepper.refresh`
  after the networks change. Sampling draws from a numpy generator.
* ``fast=False``: the torch modules themselves (evaluation, the viewer, :class:`seairl.reward.LearnedReward`),
  with an optional torch generator.

Without a posterior (K = 0) c is 0 and its one-hot has width 0, so the same code runs for every preset.
:func:`step_envs` steps a gymnasium vector environment and returns the *real* s' of every row (the
``final_obs`` of rows that just ended, not the next episode's first observation) with their success.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class Step:
    """One step's quantities for the rows acted on: numpy arrays (fast backend) or tensors (torch)."""
    s: object          # features of s_t [n, F]
    c: object          # c_t [n] (int)
    log_q: object      # log Q(c_t | s_t, a_{t-1}, c_{t-1}) [n] (0 without a posterior)
    c1h: object        # one-hot c_t [n, K]
    a: object = None   # a_t [n, A], unclipped (None from :meth:`RolloutStepper.latent`)
    logp: object = None  # log π(a_t | s_t, c_t) [n] (fast backend; torch: sampled actions only)
    value: object = None  # V(s_t, c_t) [n] (fast backend only)


class RolloutStepper:
    """c ~ Q then a ~ π for ``n`` environments, holding (a_{t-1}, c_{t-1}) per row.

    ``sample_c``: c_t drawn from Q (else its argmax); ``sample_a``: a_t drawn from π (else its mean).
    ``rows`` (an index array) acts on / advances a subset, e.g. the episodes still running."""

    def __init__(self, models, n: int, *, sample_c: bool, sample_a: bool, fast: bool = False,
                 rng: np.random.Generator | None = None, generator: torch.Generator | None = None):
        self.models, self.n = models, n
        self.sample_c, self.sample_a, self.fast = sample_c, sample_a, fast
        self.rng, self.generator = rng, generator
        if fast:
            from .actor import NumpyActor
            if not sample_a:
                raise ValueError("the numpy fast path samples actions (training rollouts)")
            if rng is None:
                raise ValueError("the numpy fast path needs a numpy generator (rng)")
            self.actor = NumpyActor(models)
        self.reset()

    # --- the recurrent state ---
    def reset(self, rows=None) -> None:
        """a_{t-1} = 0 and c_{t-1} = 0 (an episode's first step) for ``rows`` (default: all)."""
        m = self.models
        if rows is None:
            if self.fast:
                self.a_prev = np.zeros((self.n, m.act_dim), np.float32)
                self.c_prev = np.zeros((self.n, m.latent_dim), np.float32)
            else:
                self.a_prev = torch.zeros(self.n, m.act_dim)
                self.c_prev = torch.zeros(self.n, m.latent_dim)
        else:
            self.a_prev[rows] = 0
            self.c_prev[rows] = 0

    def advance(self, a, c1h, done=None, rows=None) -> None:
        """After stepping: a_{t-1} ← a_t, c_{t-1} ← c_t, and back to zero where ``done`` (the
        environment started a new episode there)."""
        if done is not None and np.any(done):
            keep = (~np.asarray(done)).astype(np.float32)[:, None]
            if not self.fast:
                keep = torch.from_numpy(keep)
            a, c1h = a * keep, c1h * keep
        if rows is None:
            self.a_prev, self.c_prev = a, c1h
        else:
            self.a_prev[rows] = a
            self.c_prev[rows] = c1h

    def refresh(self) -> None:
        """Copy the current weights into the numpy snapshot (fast backend; a no-op otherwise)."""
        if self.fast:
            self.actor.refresh()

    # --- acting ---
    def features(self, obs):
        """s_t's network input (absorbing flag 0) from raw observations [n, obs_dim]."""
        if self.fast:
            return self.actor.features(np.asarray(obs))
        return self.models.norm.features(torch.as_tensor(np.asarray(obs), dtype=torch.float32))

    @torch.no_grad()
    def latent(self, s: torch.Tensor, rows=None) -> Step:
        """c_t ~ Q(·|s_t, a_{t-1}, c_{t-1}) (or its argmax) for feature rows ``s`` (torch backend)."""
        if self.fast:
            raise ValueError("latent() is the torch backend's; the fast path infers c inside act()")
        a_prev = self.a_prev if rows is None else self.a_prev[rows]
        c_prev = self.c_prev if rows is None else self.c_prev[rows]
        c, lq = self.models.posterior_step(s, a_prev, c_prev, sample=self.sample_c, generator=self.generator)
        return Step(s, c, lq, self.models.one_hot(c))

    @torch.no_grad()
    def act(self, obs, rows=None) -> Step:
        """c_t, then a_t, for the observations ``obs`` of ``rows`` (default: all ``n``)."""
        if self.fast:
            a_prev = self.a_prev if rows is None else self.a_prev[rows]
            c_prev = self.c_prev if rows is None else self.c_prev[rows]
            s, c, lq, c1h, a, logp, v = self.actor.act(np.asarray(obs), a_prev, c_prev, self.sample_c, self.rng)
            return Step(s, c, lq, c1h, a, logp, v)
        st = self.latent(self.features(obs), rows)
        dist = self.models.policy.dist(st.s, st.c1h)
        if self.sample_a:
            st.a = dist.sample()
            st.logp = dist.log_prob(st.a).sum(-1)
        else:
            st.a = dist.mean
        return st


@dataclass
class EnvStep:
    """What :func:`step_envs` returns; ``real_next`` is s' of every row (``final_obs`` where it ended)."""
    obs: np.ndarray
    real_next: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    done: np.ndarray
    success: np.ndarray
    info: dict


def step_envs(envs, action: np.ndarray) -> EnvStep:
    """Step a gymnasium vector environment (same-step autoreset) with ``action`` clipped to its
    action space. Rows that ended have their real s' from ``info["final_obs"]`` and their success
    from ``info["final_info"]`` (the returned ``obs`` already starts their next episode)."""
    low, high = envs.single_action_space.low, envs.single_action_space.high
    obs, r, term, trunc, info = envs.step(np.clip(action, low, high))
    done = term | trunc
    real_next = obs
    success = np.asarray(info.get("success", np.zeros(len(done))), dtype=float)
    if done.any():
        real_next, success = np.array(obs, copy=True), success.copy()
        for i in np.flatnonzero(done):
            real_next[i] = info["final_obs"][i]
            if "final_info" in info and "success" in info["final_info"]:
                success[i] = info["final_info"]["success"][i]
    return EnvStep(obs, real_next, r, term, trunc, done, success, info)
