"""The learned reward, composed once.

:class:`Reward` is the one place the reward is put together from a session's networks and config
(in the spirit of imitation's ``ShapedRewardNet``): a base r_ξ(s,a[,c]), shaped by the potential
Φ_φ(s,c) and its target copy Φ_φ'(s',c') for the AIRL form (Sec. IV-B) and unshaped for the GAIL
form, chosen once from ``cfg.reward_form``. It gives

* :meth:`Reward.logit` — the discriminator's logit z, D = sigmoid(z) (Eq. 10), for the BCE;
* :meth:`Reward.r_hat` — r̂ of Eq. 13, unscaled (what analysis and the figures show);
* :meth:`Reward.policy_reward` — **exactly what the learner optimises**: r̂ divided by the running
  scale σ, plus the absorbing-state tail at terminal steps. The trainer's PPO, the transfer phase
  and :class:`seairl.training.learned_reward.LearnedReward` (so any RL library) all take their
  reward from it.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from . import losses as L


@dataclass
class Transitions:
    """Transitions (s, a, c, s', c') as the reward reads them; rows along the first axis.

    ``c1h``/``cn1h`` are one-hot c_t and c' ([n, K], K = 0 without a latent); ``s_next`` holds the
    absorbing state's features where the episode terminated and the session uses one."""
    s: torch.Tensor
    a: torch.Tensor
    c1h: torch.Tensor
    s_next: torch.Tensor
    cn1h: torch.Tensor
    terminal: torch.Tensor | None = None   # 1 where the environment terminated at s' (None: never)
    log_q: torch.Tensor | None = None      # log Q(c_t|s_t,a_{t-1},c_{t-1}) (None: 0)
    log_pi: torch.Tensor | None = None     # log π(a|s,c) at collection (None: the current π's)

    def __len__(self) -> int:
        return self.s.shape[0]


class Reward:
    """The reward of one session (networks from :class:`seairl.core.models.Models`), composed once.

    ``scale`` is the running σ of :func:`seairl.core.losses.running_scale` (0 = not yet set, which acts
    as 1); the trainer updates it, a frozen reward (transfer, :class:`LearnedReward`) keeps the checkpoint's."""

    def __init__(self, models, cfg, scale: float = 0.0):
        self.models = models
        self.shaped = cfg.reward_form == "airl"     # f = r + γΦ' − Φ (Sec. IV-B); gail: r_ξ is D's logit
        if cfg.reward_form not in ("airl", "gail"):
            raise ValueError(f"unknown reward form {cfg.reward_form!r}")
        self.reward_form, self.gail_form = cfg.reward_form, cfg.gail_reward
        self.gamma = cfg.gamma
        self.lambda_q = cfg.lambda_q if models.latent_dim > 0 else 0.0
        self.absorbing = cfg.absorbing
        self.normalize = cfg.normalize_rewards
        self.scale = float(scale)

    @classmethod
    def from_checkpoint(cls, models, cfg, state: dict) -> "Reward":
        """The frozen reward of a checkpoint, with its σ (old checkpoints without one: σ = 1)."""
        reward = cls(models, cfg)
        reward.load_state(state)
        return reward

    def load_state(self, state: dict) -> None:
        """σ from a checkpoint's state (``reward_scale``)."""
        self.scale = float(state.get("reward_scale") or 0.0)

    @property
    def sigma(self) -> float:
        """The σ r̂ is divided by: the running scale, or 1 (``normalize_rewards`` off, or not yet set)."""
        return self.scale if self.normalize and self.scale else 1.0

    # --- pieces ---
    def done(self, b: Transitions) -> torch.Tensor:
        """1 where s' ends the return (Φ'(s') = 0): a termination without an absorbing state; with one,
        s' = s_a carries on and keeps its potential."""
        if b.terminal is None or self.absorbing:
            return torch.zeros(b.s.shape[:-1])
        return b.terminal

    def base(self, s, a, c1h) -> torch.Tensor:
        """r_ξ(s,a,c) (or r_ξ(s,a) where the reward takes no c): the unshaped reward."""
        return self.models.reward(s, a, c1h)

    def potential_terms(self, b: Transitions) -> tuple[torch.Tensor, torch.Tensor]:
        """(Φ_φ(s,c), Φ_φ'(s',c')): the online potential on s, the target copy on s'."""
        m = self.models
        return m.potential(b.s, b.c1h), m.potential_target(b.s_next, b.cn1h)

    def f(self, b: Transitions, phi=None) -> torch.Tensor:
        """f = r_ξ(s,a,c) + γ(1 − done) Φ_φ'(s',c') − Φ_φ(s,c) for the AIRL form (Sec. IV-B); the
        unshaped r_ξ (D's logit) for the GAIL form. ``phi``: :meth:`potential_terms` of these
        transitions if the caller has them (Φ is trained by l_I, a constant while D and r̂ are computed)."""
        r = self.base(b.s, b.a, b.c1h)
        if not self.shaped:
            return r
        phi_s, phi_next = phi if phi is not None else self.potential_terms(b)
        return L.shaped_reward(r, phi_s, phi_next, self.gamma, self.done(b))

    def logit_offset(self, b: Transitions, phi=None) -> torch.Tensor:
        """The logit of D is z = r_ξ(s,a,c) + this offset: airl z = f − log π(a|s,c) (Eq. 10), so the
        offset is γ(1 − done) Φ'(s',c') − Φ(s,c) − log π(a|s,c); gail z = r_ξ, offset 0.

        Φ is trained by l_I and π is fixed while D learns, so it is a constant per sample (the
        trainer computes it once per iteration). log π is ``b.log_pi`` or the current π's."""
        if not self.shaped:
            return torch.zeros(b.s.shape[:-1])
        phi_s, phi_next = phi if phi is not None else self.potential_terms(b)
        log_pi = b.log_pi
        if log_pi is None:
            with torch.no_grad():
                log_pi = self.models.policy.log_prob(b.a, b.s, b.c1h)
        return L.airl_logit(L.shaped_reward(torch.zeros_like(phi_s), phi_s, phi_next, self.gamma, self.done(b)),
                            log_pi.detach())

    def logit(self, b: Transitions, phi=None) -> torch.Tensor:
        """The discriminator's logit z, D = sigmoid(z), expert = 1 (Eqs. 10-11): f − log π (airl) or
        r_ξ (gail). Differentiable in r_ξ."""
        return self.base(b.s, b.a, b.c1h) + self.logit_offset(b, phi)

    # --- what the policy sees ---
    @torch.no_grad()
    def r_hat(self, b: Transitions, phi=None) -> torch.Tensor:
        """r̂ (Eq. 13, :func:`seairl.core.losses.policy_reward`): f + λ_q log Q (airl), −log(1 − D) or
        log D + λ_q log Q (gail); unscaled, no absorbing tail."""
        log_q = b.log_q if b.log_q is not None else torch.zeros(b.s.shape[:-1])
        return L.policy_reward(self.reward_form, self.f(b, phi), log_q, self.lambda_q, self.gail_form)

    @torch.no_grad()
    def absorbing_value(self, c1h: torch.Tensor) -> torch.Tensor:
        """V(s_a) = r̂(s_a, 0, c, s_a, c) / (1 − γ): the absorbing state loops on itself forever (unscaled)."""
        m, n = self.models, c1h.shape[0]
        s_abs = m.absorbing_features(n)
        r = self.r_hat(Transitions(s_abs, torch.zeros(n, m.act_dim), c1h, s_abs, c1h))
        return r / (1.0 - self.gamma)

    @torch.no_grad()
    def absorbing_r_hat(self) -> float:
        """r̂ per step at s_a, mean over the sub-tasks (what each step of a termination's tail earns, unscaled)."""
        K = self.models.latent_dim
        return float(self.absorbing_value(torch.eye(K) if K else torch.zeros(1, 0)).mean()) * (1.0 - self.gamma)

    def update_scale(self, r_hat: torch.Tensor) -> None:
        """Move the running σ with a rollout's r̂ (:func:`seairl.core.losses.running_scale`; only with
        ``normalize_rewards``)."""
        if self.normalize:
            self.scale = L.running_scale(self.scale, r_hat)

    @torch.no_grad()
    def policy_reward(self, b: Transitions, phi=None, r_hat: torch.Tensor | None = None,
                      update_scale: bool = False) -> torch.Tensor:
        """**The** reward the learner optimises (:func:`seairl.core.losses.learner_reward`):

        r_learn = r̂ / σ + γ · terminal · V(s_a) / σ   (r̂ of Eq. 13; the tail only with an absorbing state).

        ``update_scale`` first moves the running σ with this batch's r̂ (the trainer, once per
        rollout); ``r_hat``: :meth:`r_hat` of ``b`` if the caller already has it."""
        if r_hat is None:
            r_hat = self.r_hat(b, phi)
        if update_scale:
            self.update_scale(r_hat)
        tail = None
        if self.absorbing and b.terminal is not None:
            tail = torch.zeros_like(r_hat)
            tmask = b.terminal.bool()
            if tmask.any():
                tail[tmask] = self.absorbing_value(b.c1h[tmask])
        return L.learner_reward(r_hat, b.terminal if tail is not None else None, tail, self.gamma, self.sigma)
