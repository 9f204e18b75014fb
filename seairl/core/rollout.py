"""The rollout step, written once: c_t ~ Q_ψ(·|s_t, a_{t-1}, c_{t-1}), then a_t ~ π_θ(·|s_t, c_t).

:class:`RolloutStepper` owns the recurrent state of a batch of environments — the previous action
a_{t-1} and sub-task c_{t-1} the posterior reads (zero at an episode's first step) — and its reset
where an episode ends. It runs on one of two backends, chosen when it is made:

* ``fast=True``: the numpy snapshot :class:`seairl.core.actor.NumpyActor` (training rollouts: a torch op
  per environment step costs more than the arithmetic at 8 rows); call :meth:`RolloutStepper.refresh`
  after the networks change. Sampling draws from a numpy generator.
* ``fast=False``: the torch modules themselves (evaluation, the viewer, :class:`seairl.training.learned_reward.LearnedReward`),
  with an optional torch generator.

Without a posterior (K = 0) c is 0 and its one-hot has width 0, so the same code runs for every preset.
:func:`step_envs` steps a gymnasium vector environment and returns the *real* s' of every row (the
``final_obs`` of rows that just ended, not the next episode's first observation) with their success.
:class:`Collector` runs both for the trainer: one rollout of ``T`` steps in each of its environments,
returned as a :class:`Batch` (with c' and the absorbing flag), and the episodes that ended in it.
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
        pol = self.models.policy
        if pol.squash:                  # SAC's π: a = tanh(u)
            if self.sample_a:
                st.a, st.logp, _ = pol.sample(st.s, st.c1h, generator=self.generator)
            else:
                st.a = pol.mean_action(st.s, st.c1h)
            return st
        dist = pol.dist(st.s, st.c1h)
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


@dataclass
class Batch:
    """One training rollout, ``[T, N, ·]`` time-major (:meth:`Collector.collect`); ``s``, ``s_next``
    are features (``s_next`` = the absorbing state where the episode terminated, with one)."""
    s: torch.Tensor; a: torch.Tensor; c: torch.Tensor; logp: torch.Tensor; value: torch.Tensor
    log_q: torch.Tensor; s_next: torch.Tensor; c_next: torch.Tensor
    terminal: torch.Tensor; end: torch.Tensor          # [T, N] floats
    T: int; N: int
    steps_left: torch.Tensor | None = None             # [T, N] horizon − steps taken so far
    scenario: torch.Tensor | None = None               # [T, N] index into suite.all_scenarios
    env_reward: torch.Tensor | None = None             # [T, N] the environment's own reward (controls only)

    def flat(self, x):
        return x.reshape(self.T * self.N, *x.shape[2:])

    def rows(self, models) -> dict:
        """Flat rows ``[T·N, ·]`` of the rollout, with one-hot ``c1h``/``cn1h`` and ``n``: what the
        discriminator, Ω/Φ, the learner's reward (:mod:`seairl.core.adversarial`) and the learner
        (:meth:`seairl.core.learners.Learner.observe`) read."""
        f = {k: self.flat(getattr(self, k)) for k in ("s", "a", "c", "s_next", "c_next", "terminal", "end", "log_q",
                                                      "logp", "value", "steps_left", "scenario", "env_reward")}
        f["c1h"], f["cn1h"] = models.one_hot(f["c"]), models.one_hot(f["c_next"])
        f["n"] = self.T * self.N
        return f


class Collector:
    """The trainer's environments and rollouts: ``cfg.num_envs`` environments of ``scenarios``
    (made at the first :meth:`collect`, or :meth:`start`), stepped with the numpy fast path of a
    :class:`RolloutStepper` (c_t ~ Q sampled if ``cfg.posterior_sample``, a_t ~ π). ``episode_log``
    holds every finished episode's return, length and success. ``uniform_actions``: the same rows of a
    uniform-random policy (the discriminator's extra negatives, ``disc_random_negatives``)."""

    def __init__(self, models, suite, scenarios, cfg, rng: np.random.Generator, uniform_actions: bool = False):
        self.models, self.suite, self.scenarios, self.cfg, self.rng = models, suite, scenarios, cfg, rng
        self.uniform_actions = uniform_actions      # act uniformly in the action box instead of with π (c still ~ Q)
        self.envs = None
        self.episode_log: list[dict] = []

    def start(self, iteration: int):
        """Make the environments (seeded by ``iteration``: a resumed run gets fresh positions) if
        they are not there yet; returns them."""
        if self.envs is None:
            cfg, N = self.cfg, self.cfg.num_envs
            self.envs = self.suite.make_vec(N, self.scenarios, seed=cfg.seed * 10_000 + 7919 * iteration,
                                            mode=cfg.env_mode)
            obs, info = self.envs.reset(seed=cfg.seed * 10_000 + iteration)
            self._obs = obs
            self._scn = np.asarray(info["scenario"]).copy()
            # (a_{t-1}, c_{t-1}) per env, reset where an episode ends; the numpy fast path
            self.stepper = RolloutStepper(self.models, N, sample_c=cfg.posterior_sample, sample_a=True, fast=True,
                                          rng=self.rng)
            self._ep_ret, self._ep_len, self._ep_succ = np.zeros(N), np.zeros(N, dtype=int), np.zeros(N)
        return self.envs

    @torch.no_grad()
    def collect(self, T: int, iteration: int, env_steps: int) -> Batch:
        """``T`` steps of every environment with the current networks; ``env_steps`` (before this
        rollout) stamps the episodes that end in it. c' is c_{t+1} inside an episode; at episode ends
        (and the rollout's last step) the posterior's argmax at s' given (a_t, c_t); at terminal steps
        with an absorbing state c' = c (s_a keeps the sub-task)."""
        cfg, m = self.cfg, self.models
        envs = self.start(iteration)
        N, K = cfg.num_envs, m.latent_dim
        S, A, C, LP, V, LQ, SN, TERM, END, LEFT, SCN, ER = ([] for _ in range(12))
        stepper = self.stepper
        stepper.refresh()               # numpy snapshot of normaliser, Q, π, V with the current weights
        for t in range(T):
            st = stepper.act(self._obs)                       # c_t ~ Q, a_t ~ π
            if self.uniform_actions:                          # a uniform-random policy's rows (logp: π's, unused)
                space = envs.single_action_space
                st.a = self.rng.uniform(space.low, space.high, st.a.shape).astype(np.float32)
            SCN.append(self._scn)
            e = step_envs(envs, st.a)
            done = e.done
            self._scn = np.asarray(e.info["scenario"]).copy()
            S.append(st.s); A.append(st.a); C.append(st.c); LP.append(st.logp); V.append(st.value); LQ.append(st.log_q)
            SN.append(np.asarray(e.real_next, dtype=np.float32)); TERM.append(e.terminated); END.append(done)
            self._ep_ret += e.reward; self._ep_len += 1; ER.append(e.reward)
            LEFT.append(self.suite.episode_length - self._ep_len)
            self._ep_succ = np.maximum(self._ep_succ, e.success)
            for i in np.flatnonzero(done):
                self.episode_log.append({"return": float(self._ep_ret[i]), "length": int(self._ep_len[i]),
                                         "success": float(self._ep_succ[i]), "env_step": env_steps + (t + 1) * N})
                self._ep_ret[i] = 0; self._ep_len[i] = 0; self._ep_succ[i] = 0
            stepper.advance(st.a, st.c1h, done)
            self._obs = e.obs
        S, A, C, LP, V, LQ = (torch.from_numpy(np.stack(x)) for x in (S, A, C, LP, V, LQ))
        # s' features for the whole rollout in one call (the absorbing flag where terminal)
        term_all = torch.as_tensor(np.stack(TERM), dtype=torch.float32)
        SN = m.norm.features(torch.as_tensor(np.stack(SN)), term_all if cfg.absorbing else None)
        b = Batch(S, A, C, LP, V, LQ, SN, torch.zeros(T, N, dtype=torch.long),
                  term_all, torch.as_tensor(np.stack(END), dtype=torch.float32), T, N,
                  torch.as_tensor(np.stack(LEFT), dtype=torch.float32), torch.as_tensor(np.stack(SCN)),
                  torch.as_tensor(np.stack(ER), dtype=torch.float32))
        b.c_next[:-1] = b.c[1:]
        boundary = b.end.bool().clone()
        boundary[-1] = True
        if K > 0 and boundary.any():
            idx = boundary.nonzero(as_tuple=True)
            cn, _ = m.posterior_step(b.s_next[idx], b.a[idx], m.one_hot(b.c[idx]), sample=False)
            b.c_next[idx] = cn
        b.c_next[b.terminal.bool()] = b.c[b.terminal.bool()]
        return b

    def episode_stats(self, last: int = 20) -> dict:
        """Mean return and success of the last ``last`` finished episodes (NaN before the first)."""
        recent = self.episode_log[-last:]
        return {"charts/episode_return": float(np.mean([e["return"] for e in recent])) if recent else np.nan,
                "charts/episode_success": float(np.mean([e["success"] for e in recent])) if recent else np.nan}

    def close(self) -> None:
        if self.envs is not None:
            self.envs.close()
            self.envs = None
