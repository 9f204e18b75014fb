"""The PPO update shared by the adversarial trainer and the transfer phase."""
from __future__ import annotations

from typing import Callable

import torch

from . import losses as L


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
        for start in range(0, n - mb + 1, mb):
            idx = perm[start:start + mb]
            logp, entropy = policy.log_prob_entropy(a[idx], s[idx], c1h[idx])
            A_ = adv[idx]
            if cfg.normalize_advantages:
                A_ = (A_ - A_.mean()) / (A_.std() + 1e-8)
            l_clip = L.ppo_clip_loss(logp, old_logp[idx], A_, cfg.clip)
            l_v = ((value(s[idx], c1h[idx]) - ret[idx]) ** 2).mean()
            ent = entropy.mean()
            loss = l_clip + cfg.value_coef * l_v - cfg.lambda_h * ent
            if extra_loss is not None:
                loss = loss + extra_loss(idx, logp)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
            opt.step()
    out["losses/policy"], out["losses/value"], out["losses/entropy"] = l_clip, l_v, ent
    return out
