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
