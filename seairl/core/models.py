"""The networks of one session (their state dict is the checkpoint's ``models``). The reward
built from them is composed in :class:`seairl.core.reward.Reward`."""
from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import nn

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
        # squashed (a = tanh(u)) where the learner says so (SAC's); PPO's, the paper's, is not
        from .learners import DEFAULT_LEARNER, learner_class
        self.policy = GaussianPolicy(feat, K, act_dim, h, cfg.init_log_std,
                                     squash=learner_class(getattr(cfg, "learner", DEFAULT_LEARNER)).squash)
        self.value = StateLatentNet(feat, K, h)
        self.posterior = Posterior(feat, act_dim, K, tuple(getattr(cfg, "posterior_hidden", ())) or h,
                                   getattr(cfg, "posterior_order", "free")) if K > 0 else None
        # c enters the reward only where the preset says so (SEAIRL's r(s,a,c); DIGAIL's D is D(s,a))
        self.reward = RewardNet(feat, K if cfg.spec.reward_sees_c else 0, act_dim, hr)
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
