"""A numpy snapshot of the networks the rollout queries at every environment step.

During a rollout the trainer calls the observation normaliser, the posterior Q, the policy π
and the value V once per step on a batch of ``num_envs`` (8) rows. At that size torch's
per-operation dispatch (about 5–10 µs per op) costs more than the arithmetic: profiled on
Hopper, those calls took as long as the simulator itself. The same forward passes in numpy
cost a fraction of that. π's and V's first layers read the same input [s, c] and are stacked
into one matrix; their later layers are block-diagonal, so both networks are three matrix
products. The snapshot is refreshed after every update and is tested equal to the torch
modules (``tests/test_networks.py``). It holds no state of its own: the recurrent
(a_{t-1}, c_{t-1}) is :class:`seairl.core.rollout.RolloutStepper`'s, whose fast path this is, and
sampling uses the trainer's numpy generator, which is checkpointed.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .networks import LOG_2PI, MASKED_LOGIT, OBS_CLIP, allowed_next


def _linears(seq: nn.Sequential) -> list[tuple[np.ndarray, np.ndarray]]:
    """(Wᵀ, b) of every Linear of an :func:`seairl.core.networks.mlp` (tanh between them)."""
    out = []
    for layer in seq:
        if isinstance(layer, nn.Linear):
            out.append((layer.weight.detach().numpy().T.copy(), layer.bias.detach().numpy().copy()))
        elif not isinstance(layer, nn.Tanh):
            raise TypeError(f"NumpyActor supports Linear/Tanh MLPs, not {type(layer).__name__}")
    return out


def _forward(layers, x: np.ndarray) -> np.ndarray:
    for i, (w, b) in enumerate(layers):
        x = x @ w + b
        if i < len(layers) - 1:
            np.tanh(x, out=x)
    return x


def _block_diag(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros((a.shape[0] + b.shape[0], a.shape[1] + b.shape[1]), dtype=a.dtype)
    out[:a.shape[0], :a.shape[1]] = a
    out[a.shape[0]:, a.shape[1]:] = b
    return out


class NumpyActor:
    """c_t ~ Q, a_t ~ π and V(s_t, c_t) for a batch of environments, in numpy (float32)."""

    def __init__(self, models):
        self.models = models
        self.K, self.act_dim = models.latent_dim, models.act_dim
        self.eye = np.eye(max(self.K, 1), dtype=np.float32)[:, :self.K]
        self.refresh()

    @torch.no_grad()
    def refresh(self) -> None:
        """Copy the current weights (call after every update of π, V or Q)."""
        m = self.models
        self.mean = m.norm.mean.numpy().astype(np.float32).copy()
        self.std = m.norm.std.numpy().astype(np.float32).copy()
        pol, val = _linears(m.policy.mean_net), _linears(m.value.net)
        if len(pol) != len(val) or any(p[0].shape[1] != v[0].shape[1] for p, v in zip(pol[:-1], val[:-1])):
            raise ValueError("NumpyActor needs π and V with the same hidden layers")
        fused = []
        for i, ((wp, bp), (wv, bv)) in enumerate(zip(pol, val)):
            w = np.concatenate([wp, wv], 1) if i == 0 else _block_diag(wp, wv)
            fused.append((w, np.concatenate([bp, bv])))
        self.pi_v = fused
        self.log_std = m.policy.clamped_log_std().numpy().astype(np.float32).copy()
        self.std_a = np.exp(self.log_std)
        self.logp_const = float(-self.log_std.sum() - 0.5 * LOG_2PI * self.act_dim)
        self.q = _linears(m.posterior.net) if m.posterior is not None else None
        self.order = m.posterior.order if m.posterior is not None else "free"
        self.squash = m.policy.squash

    def features(self, obs: np.ndarray) -> np.ndarray:
        """:meth:`ObsNormalizer.features` with the absorbing flag 0."""
        z = np.clip((obs.astype(np.float32) - self.mean) / self.std, -OBS_CLIP, OBS_CLIP)
        return np.concatenate([z, np.zeros((len(z), 1), np.float32)], 1)

    def act(self, obs: np.ndarray, a_prev: np.ndarray, c_prev: np.ndarray, sample_c: bool,
            rng: np.random.Generator):
        """Returns ``(s, c, log Q(c|·), one_hot(c), a, log π(a|s,c), V(s,c))`` for every row."""
        n = len(obs)
        s = self.features(obs)
        if self.q is not None:
            logits = _forward(self.q, np.concatenate([s, a_prev, c_prev], 1))
            if self.order != "free":
                logits = np.where(allowed_next(c_prev, self.order), logits, np.float32(MASKED_LOGIT))
            logits = logits - logits.max(1, keepdims=True)
            logq = logits - np.log(np.exp(logits).sum(1, keepdims=True))
            if sample_c:       # inverse-CDF sampling of the categorical Q
                cdf = np.cumsum(np.exp(logq), 1)
                c = np.minimum((cdf < rng.random((n, 1)) * cdf[:, -1:]).sum(1), self.K - 1)
            else:
                c = logq.argmax(1)
            lq = logq[np.arange(n), c].astype(np.float32)
        else:
            c, lq = np.zeros(n, dtype=np.int64), np.zeros(n, np.float32)
        c1h = self.eye[c]
        out = _forward(self.pi_v, np.concatenate([s, c1h], 1))
        mean, v = out[:, :self.act_dim], out[:, self.act_dim]
        eps = rng.standard_normal((n, self.act_dim), dtype=np.float32)
        a = mean + self.std_a * eps
        logp = (-0.5 * eps * eps).sum(1) + self.logp_const
        if self.squash:             # a = tanh(u), log π −= Σ log(1 − tanh²u) (networks.log_one_minus_tanh2)
            logp = logp - (2.0 * (np.log(2.0) - a - np.logaddexp(0.0, -2.0 * a))).sum(1)
            a = np.tanh(a)
        return s, c.astype(np.int64), lq, c1h, a.astype(np.float32), logp.astype(np.float32), v.astype(np.float32)
