"""The sub-task posterior Q: sequential inference along trajectories (its VAE pretraining,
Alg. 1 line 2, is seairl/core/pretraining.py).

Q_ψ(c_t | s_t, a_{t-1}, c_{t-1}) is run along each trajectory with c_{t-1} fed back. After
pretraining the decoder initialises the policy and Q is frozen.
"""
from __future__ import annotations


import torch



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
