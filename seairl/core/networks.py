"""The five networks of the paper's Fig. 2, plus PPO's value net (docs/method.md).

Every network takes the sub-task latent ``c`` as a one-hot of width K; with
K = 0 (GAIL, EAIRL) that is an empty tensor, so "no c" is the same code path.
Observations reach the networks already normalised (see :class:`ObsNormalizer`),
with the absorbing-state flag as the last feature.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn
from torch.distributions import Normal

LOG_2PI = math.log(2 * math.pi)


class Tanh(nn.Tanh):
    """tanh as 2·sigmoid(2x) − 1: the same function (|difference| ≤ 2·10⁻⁷ in float32), plain autograd ops
    (so the gradient penalty's double backward is exact). torch's own CPU tanh calls MKL VML's
    high-accuracy vsTanh, measured on this project's 2-core AMD machine at 11 % of an EAIRL + SAC Hopper training process
    (py-spy --native) and 4× slower than sigmoid on [256, 256] (forward + backward: 1.6×). A subclass of
    ``nn.Tanh``: no parameters, the same state dicts, and :class:`seairl.core.actor.NumpyActor` reads it."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(x * 2.0) * 2.0 - 1.0


def mlp(inp: int, hidden: tuple[int, ...], out: int, act=Tanh) -> nn.Sequential:
    layers, d = [], inp
    for h in hidden:
        layers += [nn.Linear(d, h), act()]
        d = h
    layers.append(nn.Linear(d, out))
    return nn.Sequential(*layers)


OBS_CLIP = 10.0
"""Standardised observations are clipped to ±OBS_CLIP."""


class ObsNormalizer(nn.Module):
    """Fixed standardisation fitted to the expert's observations; appends the absorbing flag.

    ``features(s, absorbing)`` = ``[(s - μ) / σ, absorbing]``. The absorbing state is
    all-zero features with flag 1 (DAC, Kostrikov et al. 2019).
    """

    def __init__(self, obs_dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(obs_dim))
        self.register_buffer("std", torch.ones(obs_dim))
        self.obs_dim = obs_dim

    def fit(self, obs: torch.Tensor) -> None:
        self.mean.copy_(obs.mean(0))
        self.std.copy_(obs.std(0).clamp_min(1e-3))

    def features(self, obs: torch.Tensor, absorbing: torch.Tensor | None = None) -> torch.Tensor:
        z = ((obs - self.mean) / self.std).clamp(-OBS_CLIP, OBS_CLIP)
        if absorbing is None:
            absorbing = torch.zeros(obs.shape[:-1], dtype=obs.dtype)
        absorbing = absorbing.to(obs.dtype).unsqueeze(-1)
        return torch.cat([z * (1 - absorbing), absorbing], -1)


ACTION_EPS = 1e-3
"""A squashed policy reads a given action a (a demonstration's, a stored one) as u = atanh(a) with a
clipped to ±(1 − ACTION_EPS): scripted experts act at exactly ±1, where atanh is infinite."""


def log_one_minus_tanh2(u: torch.Tensor) -> torch.Tensor:
    """log(1 − tanh²u) = 2 (log 2 − u − softplus(−2u)), stable for large |u| (the tanh Jacobian)."""
    return 2.0 * (math.log(2.0) - u - torch.nn.functional.softplus(-2.0 * u))


class GaussianPolicy(nn.Module):
    """π_θ(a|s,c): Gaussian with an MLP mean and a state-independent log-std.

    ``squash`` (the off-policy learner's, ``--learner sac``): a = tanh(u), u ~ N(μ(s,c), σ) — SAC's
    bounded actions in the box [−1, 1], log π(a) = log N(u) − Σ log(1 − tanh²u); μ and σ live in
    u-space, the deterministic action is tanh(μ). Without it (PPO, the paper's) a = u and the
    environment clips. Every reader of the policy goes through these methods, so both kinds work
    everywhere (rollouts, evaluation, pretraining, the BC term, the AIRL logit)."""

    def __init__(self, feat_dim: int, latent_dim: int, act_dim: int, hidden, init_log_std: float,
                 squash: bool = False):
        super().__init__()
        self.mean_net = mlp(feat_dim + latent_dim, hidden, act_dim)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        self.squash = bool(squash)

    def clamped_log_std(self) -> torch.Tensor:
        """The log-std every method uses, kept in [-5, 2]."""
        return self.log_std.clamp(-5, 2)

    def pre_squash(self, a: torch.Tensor) -> torch.Tensor:
        """u of a given action: atanh(a) (a clipped to ±(1 − ACTION_EPS)) when squashed, else a."""
        return torch.atanh(a.clamp(-1 + ACTION_EPS, 1 - ACTION_EPS)) if self.squash else a

    def to_action(self, u: torch.Tensor) -> torch.Tensor:
        """a of a pre-squash value: tanh(u) when squashed, else u."""
        return torch.tanh(u) if self.squash else u

    def dist(self, s: torch.Tensor, c: torch.Tensor) -> Normal:
        """The Gaussian over u (= the action when not squashed)."""
        mean = self.mean_net(torch.cat([s, c], -1))
        return Normal(mean, self.clamped_log_std().exp().expand_as(mean))

    def mean_action(self, s: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        """The deterministic action: μ(s,c), or tanh(μ(s,c)) when squashed."""
        return self.to_action(self.mean_net(torch.cat([s, c], -1)))

    def log_prob(self, a: torch.Tensor, s: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return self.log_prob_entropy(a, s, c)[0]

    # Fused versions of dist().sample()/log_prob()/entropy(): the same numbers without building
    # a Distribution object per call (they are on the rollout's and PPO's hot paths).
    def sample(self, s: torch.Tensor, c: torch.Tensor, generator=None):
        """a ~ π(·|s,c), reparameterised (differentiable in θ); returns (a, log π(a|s,c), μ(s,c))."""
        mean = self.mean_net(torch.cat([s, c], -1))
        log_std = self.clamped_log_std()
        eps = torch.randn(mean.shape, generator=generator)
        u = mean + log_std.exp() * eps
        logp = (-0.5 * eps.pow(2) - log_std - 0.5 * LOG_2PI).sum(-1)
        if not self.squash:
            return u, logp, mean
        return torch.tanh(u), logp - log_one_minus_tanh2(u).sum(-1), mean

    def log_prob_of_mean(self, a: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
        """log π(a|s,c) for rows whose mean μ(s,c) is already computed."""
        log_std = self.clamped_log_std()
        u = self.pre_squash(a)
        z = (u - mean) * torch.exp(-log_std)
        logp = (-0.5 * z.pow(2) - log_std - 0.5 * LOG_2PI).sum(-1)
        return logp - log_one_minus_tanh2(u).sum(-1) if self.squash else logp

    def log_prob_entropy(self, a: torch.Tensor, s: torch.Tensor, c: torch.Tensor):
        """(log π(a|s,c), H) per row; H is the Gaussian's entropy (of u when squashed: the squashed
        entropy has no closed form, and only PPO, which is never squashed, reads it)."""
        mean = self.mean_net(torch.cat([s, c], -1))
        log_std = self.clamped_log_std()
        logp = self.log_prob_of_mean(a, mean)
        ent = (0.5 + 0.5 * LOG_2PI + log_std).sum().expand(logp.shape)
        return logp, ent


class StateLatentNet(nn.Module):
    """A scalar function of (s, c): the value V(s,c) and the potential Φ_φ(s,c)."""

    def __init__(self, feat_dim: int, latent_dim: int, hidden):
        super().__init__()
        self.net = mlp(feat_dim + latent_dim, hidden, 1)

    def forward(self, s, c):
        return self.net(torch.cat([s, c], -1)).squeeze(-1)


class RewardNet(nn.Module):
    """r_ξ(s,a,c) (SEAIRL) or r_ξ(s,a) (``latent_dim`` 0: GAIL, EAIRL, and DIGAIL, whose discriminator
    is D(s,a) as in the DIGAIL paper). For the GAIL forms its output is the discriminator logit.
    ``forward`` always takes c and ignores it when the net has no latent input."""

    def __init__(self, feat_dim: int, latent_dim: int, act_dim: int, hidden):
        super().__init__()
        self.latent_dim = latent_dim
        self.net = mlp(feat_dim + act_dim + latent_dim, hidden, 1)

    def forward(self, s, a, c):
        return self.net(torch.cat([s, a, c[..., :self.latent_dim]], -1)).squeeze(-1)


class InverseModel(nn.Module):
    """Ω_ϕ(a|s,c,s'): Gaussian; the mean is trained by l_q (Eq. 8, MSE).

    MSE is the Gaussian maximum-likelihood problem with the variance profiled out;
    the per-dimension variance is set to its closed-form ML value (the mean squared
    error of the latest fit), so ``log_prob`` is the log-likelihood Eq. 9 needs.
    """

    def __init__(self, feat_dim: int, latent_dim: int, act_dim: int, hidden):
        super().__init__()
        self.net = mlp(2 * feat_dim + latent_dim, hidden, act_dim)
        self.register_buffer("log_std", torch.zeros(act_dim))

    def mean(self, s, c, s_next):
        return self.net(torch.cat([s, c, s_next], -1))

    def set_std_from_errors(self, sq_err_per_dim: torch.Tensor, momentum: float = 0.9) -> None:
        new = 0.5 * sq_err_per_dim.clamp_min(1e-6).log()
        self.log_std.mul_(momentum).add_((1 - momentum) * new)

    def log_prob(self, a, s, c, s_next):
        mean = self.mean(s, c, s_next)
        std = self.log_std.exp().expand_as(mean)
        return Normal(mean, std).log_prob(a).sum(-1)


MASKED_LOGIT = -1e4
"""The logit of a value the posterior's order forbids: its probability underflows to 0 (no NaN in log Q's
softmax or a KL term, no gradient)."""


def allowed_next(c_prev, order: str):
    """Which c_t an ``order`` allows after ``c_prev`` ([..., K] one-hot; all zero at t = 0), as a bool [..., K]
    (torch or numpy, as given). free: every value; left-to-right: c_0 = 0, then c_{t−1} or c_{t−1} + 1 (the last
    value absorbing)."""
    xp = torch if isinstance(c_prev, torch.Tensor) else np
    K = c_prev.shape[-1]
    if order == "free":
        return xp.ones(c_prev.shape, dtype=bool) if xp is np else torch.ones_like(c_prev, dtype=torch.bool)
    if order != "left-to-right":
        raise ValueError(f"unknown posterior order {order!r}")
    first = c_prev.sum(-1) < 0.5
    prev = c_prev.argmax(-1)
    k = xp.arange(K) if xp is np else torch.arange(K, device=c_prev.device)
    nxt = (prev + 1).clip(max=K - 1) if xp is torch else np.minimum(prev + 1, K - 1)
    stay_or_next = (k == prev[..., None]) | (k == nxt[..., None])
    return xp.where(first[..., None], k == 0, stay_or_next)


class Posterior(nn.Module):
    """Q_ψ(c_t | s_t, a_{t-1}, c_{t-1}): categorical over K sub-tasks (logits).

    At t = 0, a_{-1} = 0 and c_{-1} = 0 (an all-zero one-hot: "no previous sub-task"). ``order``
    (:func:`allowed_next`) masks the values it forbids after c_{t−1} to :data:`MASKED_LOGIT`.
    """

    def __init__(self, feat_dim: int, act_dim: int, latent_dim: int, hidden, order: str = "free"):
        super().__init__()
        self.latent_dim, self.order = latent_dim, order
        self.net = mlp(feat_dim + act_dim + latent_dim, hidden, latent_dim)

    def forward(self, s, a_prev, c_prev):
        logits = self.net(torch.cat([s, a_prev, c_prev], -1))
        if self.order == "free":
            return logits
        return torch.where(allowed_next(c_prev, self.order), logits, torch.full_like(logits, MASKED_LOGIT))


def gumbel_softmax(logits: torch.Tensor, temperature: float, generator=None) -> torch.Tensor:
    """Relaxed one-hot sample (Jang et al. 2017): softmax((logits + g) / τ), g ~ Gumbel(0,1)."""
    u = torch.rand(logits.shape, generator=generator).clamp(1e-10, 1 - 1e-10)
    g = -torch.log(-torch.log(u))
    return torch.softmax((logits + g) / temperature, -1)

