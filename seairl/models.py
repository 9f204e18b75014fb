"""The networks of one session, and the discriminator/reward computations shared by
the trainer and :class:`seairl.reward.LearnedReward`."""
from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import nn

from .losses import airl_logit, policy_reward, shaped_reward
from .networks import GaussianPolicy, InverseModel, ObsNormalizer, Posterior, RewardNet, StateLatentNet


class Models(nn.Module):
    """π, V, r, Φ (+ target Φ'), Ω and Q of one session (Q only when K > 0)."""

    def __init__(self, obs_dim: int, act_dim: int, cfg):
        super().__init__()
        feat, K, h = obs_dim + 1, cfg.latent_dim, tuple(cfg.hidden)
        hr = tuple(getattr(cfg, "reward_hidden", h))
        self.obs_dim, self.act_dim, self.latent_dim = obs_dim, act_dim, K
        self.cfg = cfg
        self.norm = ObsNormalizer(obs_dim)
        # π, V and Q first: presets that share them (GAIL/EAIRL, DIGAIL/SEAIRL) draw the same initial
        # weights from the same seed whatever their reward/potential nets look like
        self.policy = GaussianPolicy(feat, K, act_dim, h, cfg.init_log_std)
        self.value = StateLatentNet(feat, K, h)
        self.posterior = Posterior(feat, act_dim, K, h) if K > 0 else None
        # c enters the reward only where the preset says so (SEAIRL's r(s,a,c); DIGAIL's D is D(s,a))
        self.reward = RewardNet(feat, K if getattr(cfg, "reward_latent", True) else 0, act_dim, hr)
        self.potential = StateLatentNet(feat, K, hr)
        self.potential_target = copy.deepcopy(self.potential).requires_grad_(False)
        self.inverse = InverseModel(feat, K, act_dim, hr)

    # --- latent helpers ---
    def one_hot(self, c: torch.Tensor) -> torch.Tensor:
        if self.latent_dim == 0:
            return torch.zeros(*c.shape, 0)
        return F.one_hot(c.long(), self.latent_dim).float()

    def absorbing_features(self, n: int) -> torch.Tensor:
        return self.norm.features(torch.zeros(n, self.obs_dim), torch.ones(n))

    def sync_target(self) -> None:
        self.potential_target.load_state_dict(self.potential.state_dict())

    # --- the discriminator ---
    def potential_terms(self, s, c1h, s_next, c_next1h) -> tuple[torch.Tensor, torch.Tensor]:
        """(Φ_φ(s,c), Φ_φ'(s',c')): the shaping terms of f."""
        return self.potential(s, c1h), self.potential_target(s_next, c_next1h)

    def disc_out(self, s, a, c1h, s_next, c_next1h, done=None, phi=None) -> torch.Tensor:
        """What the policy reward is built from: f (airl) or the logit of D (gail).

        ``phi``: :meth:`potential_terms` of these transitions if the caller has them (with
        empowerment Φ is trained by l_I, so it is a constant while D and r̂ are computed)."""
        r = self.reward(s, a, c1h)
        if self.cfg.reward_form == "gail":
            return r
        phi_s, phi_next = phi if phi is not None else self.potential_terms(s, c1h, s_next, c_next1h)
        return shaped_reward(r, phi_s, phi_next, self.cfg.gamma, done)

    def disc_logit_offset(self, s, a, c1h, s_next, c_next1h, done=None, log_pi=None, phi=None) -> torch.Tensor:
        """The logit of D (expert = 1) is z = r_ξ(s,a,c) + this offset:
        airl z = f − log π(a|s,c) (Eq. 10), so the offset is γ(1 − done) Φ'(s',c') − Φ(s,c) − log π(a|s,c)
        (f of Sec. IV-B); gail z = r_ξ(s,a,c), offset 0.

        Φ is trained by l_I and π is fixed while D learns, so this is a constant per sample.
        ``log_pi``: log π(a|s,c) if the caller has it; ``phi``: as in :meth:`disc_out`."""
        if self.cfg.reward_form == "gail":
            return torch.zeros(s.shape[:-1])
        phi_s, phi_next = phi if phi is not None else self.potential_terms(s, c1h, s_next, c_next1h)
        if log_pi is None:
            with torch.no_grad():
                log_pi = self.policy.log_prob(a, s, c1h)
        return airl_logit(shaped_reward(torch.zeros_like(phi_s), phi_s, phi_next, self.cfg.gamma, done),
                          log_pi.detach())

    @torch.no_grad()
    def policy_reward(self, s, a, c1h, s_next, c_next1h, log_q, done=None, phi=None) -> torch.Tensor:
        """r̂ for these transitions: :func:`seairl.losses.policy_reward` on this session's nets."""
        out = self.disc_out(s, a, c1h, s_next, c_next1h, done, phi)
        lq = self.cfg.lambda_q if self.latent_dim > 0 else 0.0
        return policy_reward(self.cfg.reward_form, out, log_q, lq, self.cfg.gail_reward)

    @torch.no_grad()
    def absorbing_value(self, c1h: torch.Tensor) -> torch.Tensor:
        """Exact value of the absorbing state: r̂(s_a, 0, c, s_a, c) / (1 − γ) (self-loop forever)."""
        n = c1h.shape[0]
        s_abs = self.absorbing_features(n)
        r = self.policy_reward(s_abs, torch.zeros(n, self.act_dim), c1h, s_abs, c1h, torch.zeros(n))
        return r / (1.0 - self.cfg.gamma)

    # --- acting ---
    @torch.no_grad()
    def posterior_step(self, s, a_prev, c_prev1h, sample: bool, generator=None):
        """c_t ~ Q(·|s_t, a_{t-1}, c_{t-1}) (or argmax); returns (c, log Q(c_t|·))."""
        n = s.shape[0]
        if self.posterior is None:
            return torch.zeros(n, dtype=torch.long), torch.zeros(n)
        logq = torch.log_softmax(self.posterior(s, a_prev, c_prev1h), -1)
        if sample:
            c = torch.multinomial(logq.exp(), 1, generator=generator)[:, 0]
        else:
            c = logq.argmax(-1)
        return c, logq.gather(-1, c[:, None])[:, 0]
