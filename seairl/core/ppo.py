"""The on-policy learner of the paper (Alg. 1): PPO behind the learner interface
(:class:`seairl.core.learners.Learner`, shared with :class:`seairl.core.sac.SAC`).

A learner turns what the reward says about collected transitions into policy updates; it knows
nothing of the discriminator, the potential or the posterior. The trainer's loop, for every learner:

    learner.observe(rows)                             # the rollout's flat rows (seairl.core.rollout)
    D = learner.reward_rows(rows, log_pi)             # PPO: the rollout itself
    ... update Ω, Φ, r_ξ on D ...
    P = learner.policy_rows(rows)                     # PPO: the rollout itself
    r = reward.policy_reward(P)                       # seairl.core.reward: r̂ / σ + absorbing tail
    stats = learner.update(P, r, extra_loss)

:class:`PPO`: GAE(λ) on the rollout, then clipped-surrogate epochs with the value loss and the
entropy bonus λ_h H(π).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from . import losses as L


@dataclass
class LearnerBatch:
    """One rollout as the learner sees it. Flat rows (``[T·N, ·]``, time-major): ``s``, ``c1h``, ``a``,
    ``logp`` (log π at collection); ``[T, N]``: ``reward`` (what the learner optimises,
    :meth:`seairl.core.reward.Reward.policy_reward`), ``value`` (V(s_t, c_t) at collection), ``terminal``
    (cut the bootstrap: the absorbing tail, if any, is in ``reward``) and ``end`` (terminal or
    truncated: cut the advantage recursion). V(s', c') comes from ``v_next`` ([T, N]) if given, else
    from the learner's value net on ``s_next``/``cn1h`` (flat rows, the real s' also at truncations)."""
    s: torch.Tensor
    c1h: torch.Tensor
    a: torch.Tensor
    logp: torch.Tensor
    reward: torch.Tensor
    value: torch.Tensor
    terminal: torch.Tensor
    end: torch.Tensor
    s_next: torch.Tensor | None = None
    cn1h: torch.Tensor | None = None
    v_next: torch.Tensor | None = None


class PPO:
    """PPO on π_θ(a|s,c) and V(s,c) with one Adam over both (``cfg.lr``); ``generator`` shuffles the
    minibatches. Checkpoint state: ``{"opt_policy": Adam state}`` (the key older checkpoints hold)."""
    title = "PPO (the paper's on-policy learner)"
    squash = False          # π is the unsquashed Gaussian
    keeps_replay = False    # nothing beside the checkpoint
    ready = True            # updates after every rollout

    def __init__(self, policy, value, cfg, generator: torch.Generator, lr: float | None = None):
        self.policy, self.value, self.cfg, self.generator = policy, value, cfg, generator
        self.opt = torch.optim.Adam(list(policy.parameters()) + list(value.parameters()),
                                    lr=cfg.lr if lr is None else lr, fused=True)

    @classmethod
    def build(cls, cfg, models, policy, generator: torch.Generator, *, value=None, **_) -> "PPO":
        """The factory's constructor (:func:`seairl.core.learners.make_learner`): V is ``value`` (a module, or a
        function making one) or the session's."""
        if value is None:
            value = models.value
        elif not isinstance(value, torch.nn.Module):
            value = value()
        return cls(policy, value, cfg, generator)

    @property
    def state_value(self):
        """V(s, c), which the rollout evaluates at collection."""
        return self.value

    def load_start(self, st: dict, **_) -> None:
        """Start from a session checkpoint ``st``: nothing beyond V, which the factory was given."""

    @property
    def rollout_steps(self) -> int:
        """Environment steps per env collected before each update (on-policy: one rollout)."""
        return self.cfg.rollout_steps

    # ------------------------------------------------------------------ the learner interface
    def observe(self, rows: dict) -> None:
        """On-policy: nothing is kept beyond the rollout being learned from."""

    def stats(self) -> dict:
        return {}

    def reward_rows(self, rows: dict, log_pi: bool = True) -> dict:
        """The rows the reward nets learn from: the rollout itself (its ``logp`` is the collecting π's, the current one)."""
        return rows

    def policy_rows(self, rows: dict) -> dict:
        """The rows the policy learns from: the rollout itself (whatever the reward updates left in it, e.g. ``phi``)."""
        return rows

    def replay_state(self, iteration: int) -> None:
        return None

    def load_replay_state(self, st: dict) -> None:
        raise ValueError("PPO keeps no replay buffer")

    def clear_replay(self) -> None:
        """Nothing to clear."""

    def update(self, rows: dict, reward: torch.Tensor,
               extra_loss: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None) -> dict:
        """GAE, then ``cfg.ppo_epochs`` epochs of :func:`ppo_update` on a rollout: flat time-major
        ``rows`` (``s``, ``c1h``, ``a``, ``logp``, ``value``, ``terminal``, ``end`` and ``s_next``/``cn1h``
        or ``v_next``; :meth:`seairl.core.rollout.Batch.rows`) with ``reward`` their r_learn. ``extra_loss(idx, log_prob)`` is added to each minibatch's loss (e.g.
        λ_I l_I). Returns the last minibatch's losses (tensors)."""
        b = self.batch(rows, reward)
        adv, ret = self.advantages(b)
        return ppo_update(self.policy, self.value, self.opt, b.s, b.c1h, b.a, b.logp, adv, ret, self.cfg,
                          self.generator, extra_loss)

    def batch(self, rows: dict, reward: torch.Tensor) -> LearnerBatch:
        """Flat rows of ``T = rollout_steps`` steps of N environments (time-major) as a :class:`LearnerBatch`."""
        T = self.rollout_steps
        n = len(rows["s"])
        if n % T:
            raise ValueError(f"PPO learns from whole rollouts of {T} steps per environment; got {n} rows")
        tn = lambda x: None if x is None else x.reshape(T, n // T)
        return LearnerBatch(rows["s"], rows["c1h"], rows["a"], rows["logp"], tn(reward), tn(rows["value"]),
                            tn(rows["terminal"]), tn(rows["end"]), s_next=rows.get("s_next"), cn1h=rows.get("cn1h"),
                            v_next=tn(rows.get("v_next")))

    def advantages(self, b: LearnerBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE(γ, λ) over the [T, N] rollout (:func:`seairl.core.losses.gae`); returns flat (A, returns)."""
        with torch.no_grad():
            shape = b.reward.shape
            v_next = b.v_next if b.v_next is not None else self.value(b.s_next, b.cn1h).view(shape)
            adv, ret = L.gae(b.reward, b.value, v_next, b.terminal, b.end, self.cfg.gamma, self.cfg.gae_lambda)
        n = b.s.shape[0]
        return adv.reshape(n), ret.reshape(n)

    def state_dict(self) -> dict:
        return {"opt_policy": self.opt.state_dict()}

    def load_state_dict(self, st: dict) -> None:
        self.opt.load_state_dict(st["opt_policy"])


def ppo_update(policy, value, opt, s, c1h, a, old_logp, adv, ret, cfg, generator,
               extra_loss: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None) -> dict:
    """``cfg.ppo_epochs`` epochs of minibatch PPO: clipped surrogate + value MSE − λ_h H(π)
    (+ ``extra_loss(idx, log_prob)``, e.g. λ_I l_I). Returns the last minibatch's losses."""
    n = s.shape[0]
    params = list(policy.parameters()) + list(value.parameters())
    out = {}
    mb = min(cfg.minibatch_size, n)
    for _ in range(cfg.ppo_epochs):
        perm = torch.randperm(n, generator=generator)
        # one gather per tensor and epoch; the minibatches are then contiguous slices (views)
        sP, cP, aP, lpP, advP, retP = s[perm], c1h[perm], a[perm], old_logp[perm], adv[perm], ret[perm]
        for start in range(0, n - mb + 1, mb):
            sl = slice(start, start + mb)
            idx = perm[sl]
            logp, entropy = policy.log_prob_entropy(aP[sl], sP[sl], cP[sl])
            A_ = advP[sl]
            if cfg.normalize_advantages:
                A_ = (A_ - A_.mean()) / (A_.std() + 1e-8)
            l_clip = L.ppo_clip_loss(logp, lpP[sl], A_, cfg.clip)
            l_v = ((value(sP[sl], cP[sl]) - retP[sl]) ** 2).mean()
            ent = entropy.mean()
            loss = l_clip + cfg.value_coef * l_v - cfg.lambda_h * ent
            if extra_loss is not None:
                loss = loss + extra_loss(idx, logp)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm, foreach=True)
            opt.step()
    out["losses/policy"], out["losses/value"], out["losses/entropy"] = l_clip, l_v, ent
    return out
