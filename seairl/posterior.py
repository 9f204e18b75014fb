"""The sub-task posterior Q: VAE pretraining (Alg. 1 line 2) and sequential inference.

The VAE's encoder is Q_ψ(c_t | s_t, a_{t-1}, c_{t-1}) run along each expert trajectory
with c_{t-1} fed back (Gumbel-softmax samples, temperature annealed); its decoder is
the policy π_θ(a|s,c). Loss: −log π(a_t|s_t,c_t) + β KL(Q ‖ uniform) per step.
After pretraining the decoder initialises the policy and Q is frozen.
"""
from __future__ import annotations


import torch
from tqdm.auto import tqdm

from .losses import vae_loss
from .networks import gumbel_softmax


def pad_episodes(feats: torch.Tensor, actions: torch.Tensor, slices: list[slice]):
    """Stack episodes into [B, T_max, ·] with a validity mask [B, T_max]."""
    T = max(sl.stop - sl.start for sl in slices)
    B = len(slices)
    S = torch.zeros(B, T, feats.shape[-1])
    A = torch.zeros(B, T, actions.shape[-1])
    M = torch.zeros(B, T)
    for b, sl in enumerate(slices):
        n = sl.stop - sl.start
        S[b, :n], A[b, :n], M[b, :n] = feats[sl], actions[sl], 1.0
    return S, A, M


def pretrain_vae(posterior, policy, feats, actions, slices, iters: int, lr: float, beta: float,
                 temp_start: float, temp_end: float, seed: int, batch_episodes: int = 64,
                 progress: bool = True, log=None) -> list[dict]:
    """Train Q (encoder) and π (decoder) jointly on expert episodes; returns per-iteration stats."""
    g = torch.Generator().manual_seed(seed)
    S, A, M = pad_episodes(feats, actions, slices)
    B, T, _ = S.shape
    K = posterior.latent_dim
    opt = torch.optim.Adam(list(posterior.parameters()) + list(policy.parameters()), lr=lr, fused=True)
    history = []
    bar = tqdm(range(iters), desc="VAE pretraining", disable=not progress, unit="it")
    for it in bar:
        frac = it / max(iters - 1, 1)
        temp = temp_start * (temp_end / temp_start) ** frac
        idx = torch.randperm(B, generator=g)[:batch_episodes]
        s, a, m = S[idx], A[idx], M[idx]
        a_prev = torch.zeros(len(idx), a.shape[-1])
        c_prev = torch.zeros(len(idx), K)
        logps, logits_all = [], []
        for t in range(T):
            logits = posterior(s[:, t], a_prev, c_prev)
            c = gumbel_softmax(logits, temp, generator=g)
            logps.append(policy.log_prob(a[:, t], s[:, t], c))
            logits_all.append(logits)
            a_prev, c_prev = a[:, t], c
        logp = torch.stack(logps, 1)
        logits = torch.stack(logits_all, 1)
        loss = vae_loss(logp, logits, beta, m)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(list(posterior.parameters()) + list(policy.parameters()), 5.0)
        opt.step()
        with torch.no_grad():
            probs = torch.softmax(logits, -1)
            usage = (probs * m.unsqueeze(-1)).sum((0, 1)) / m.sum()
            ent = -(probs * torch.log_softmax(logits, -1)).sum(-1)
            rec = {"vae/iteration": it, "vae/loss": float(loss.detach()), "vae/temperature": temp,
                   "vae/neg_log_pi": float(-(logp * m).sum() / m.sum()),
                   "vae/posterior_entropy": float((ent * m).sum() / m.sum()),
                   **{f"vae/usage_c{k}": float(usage[k]) for k in range(K)}}
        history.append(rec)
        if it % 20 == 0:
            bar.set_postfix(loss=f"{float(loss.detach()):.3f}", temp=f"{temp:.2f}")
        if log is not None:
            log(rec)
    bar.close()
    return history


@torch.no_grad()
def infer_latents(posterior, feats, actions, slices, next_feats=None):
    """Run Q along each trajectory with hard (argmax) c_{t-1} fed back.

    Returns (c [N] int64, log Q(c_t|·) [N], c_next [N]) for the flat transition rows;
    c_next is c_{t+1} inside an episode and argmax Q(s', a_t, c_t) at its last step.
    """
    K = posterior.latent_dim
    N = feats.shape[0]
    c_out = torch.zeros(N, dtype=torch.long)
    logq_out = torch.zeros(N)
    c_next = torch.zeros(N, dtype=torch.long)
    if K == 0:
        return c_out, logq_out, c_next
    S, A, M = pad_episodes(feats, actions, slices)
    B, T, _ = S.shape
    a_prev = torch.zeros(B, A.shape[-1])
    c_prev = torch.zeros(B, K)
    cs, lqs = [], []
    for t in range(T):
        logits = posterior(S[:, t], a_prev, c_prev)
        lq = torch.log_softmax(logits, -1)
        c = lq.argmax(-1)
        cs.append(c)
        lqs.append(lq.gather(-1, c[:, None])[:, 0])
        a_prev, c_prev = A[:, t], torch.nn.functional.one_hot(c, K).float()
    C, LQ = torch.stack(cs, 1), torch.stack(lqs, 1)
    for b, sl in enumerate(slices):
        n = sl.stop - sl.start
        c_out[sl], logq_out[sl] = C[b, :n], LQ[b, :n]
        c_next[sl.start:sl.stop - 1] = C[b, 1:n]
        if next_feats is not None:
            last = sl.stop - 1
            logits = posterior(next_feats[last:last + 1], actions[last:last + 1],
                               torch.nn.functional.one_hot(C[b, n - 1:n], K).float())
            c_next[last] = logits.argmax(-1)[0]
        else:
            c_next[sl.stop - 1] = C[b, n - 1]
    return c_out, logq_out, c_next
