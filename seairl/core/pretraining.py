"""One pretraining step for every preset (Alg. 1 line 2).

With a posterior (DIGAIL, SEAIRL) this is the VAE of Alg. 1, stopped on held-out likelihood: encoder
Q_ψ(c_t|s_t,a_{t-1},c_{t-1}) run along expert trajectories with c_{t-1} fed back, decoder π_θ(a|s,c), loss
−log π(a_t|s_t,c_t) + β KL(Q ‖ uniform). Without one (GAIL, EAIRL) it is behaviour cloning, −log π(a_t|s_t):
by default the BC row's own recipe on every episode, the log-std from a second fit's held-out residuals
(:func:`bc_row_start`, ``bc_start`` bc_row), or
(``bc_start`` early_stopped, the default until 2026-12-22) the same windowed, early-stopped code as the VAE
with c of width 0 — which on Fetch (20 episodes of 50 steps; two held out) started at 0.80 × BC over 10
seeds, below BC in 9 of them.

How it differs from the whole-episode VAE used before issue 12 (``seairl.core.posterior.pretrain_vae`` at
commit 502a09d):

* **Truncated windows.** A gradient step runs Q along ``window`` steps of ``batch_windows``
  random windows, not along whole 200/1000-step episodes: many cheap steps instead of few slow
  ones. The window's c_{t-1} and a_{t-1} at its first step come from a no-grad pass of the
  current Q along the whole episodes (hard argmax feedback, as at evaluation), refreshed every
  ``eval_every`` steps.
* **The decoder sees a hard one-hot c** (straight-through Gumbel-softmax: the forward pass uses
  the one-hot of the Gumbel sample, the gradient flows through the relaxed sample), which is
  what it gets in rollouts and at evaluation.
* **a_{t-1} fed to Q** (``prev_action``): "policy" = the decoder's own mean action at t−1
  (no gradient), as in evaluation, where Q is fed the policy's own previous action; "expert" =
  the demonstrated a_{t-1} (the paper's VAE). Measured (docs/results/pretraining.md): with the
  expert's a_{t-1} Q learns to read the sub-task off the previous action; in closed loop the
  policy's action follows c, so Q reads back its own c and c stops switching (MT10: 27% of
  evaluation episodes never change c, 3.5% of the expert episodes) and success collapses.
* **Early stopping on held-out demonstrations.** ``heldout`` of the episodes (per scenario) are
  never trained on; every ``eval_every`` steps the held-out −log π is measured with c inferred
  exactly as at evaluation (argmax Q fed back, a_{t-1} per ``prev_action``) and the std at its
  held-out maximum-likelihood value (so the criterion judges the mean action, not how far the
  fitted log-std has shrunk onto the training episodes: with the fitted std, BC stopped on Fetch
  after 1,500 steps at a held-out −log π of −4.9 while its training −log π was −14); training stops
  after ``patience`` evaluations without improvement (or at ``max_steps``) and the best state
  is kept. Evaluations before ``min_steps`` neither stop the fit nor count as its best state:
  held-out likelihood is a proxy, and on Walker2d it peaked after 600 steps while the policy's
  return kept rising (BC stopped there: 2,201 vs 2,810 for the fixed 5,000-step BC row). With a posterior, patience only counts once the Gumbel temperature has reached its
  end value (``temp_steps``).
* **Initial log-std from the fit:** the closed-form maximum-likelihood log-std of the held-out
  residuals a − μ(s,c) per action dimension.
"""
from __future__ import annotations

import copy
import time

import numpy as np
import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from .losses import vae_loss
from .networks import gumbel_softmax
from .posterior import pad_episodes


def split_episodes(episode_scenario: np.ndarray, heldout: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, held-out) episode indices: per scenario round(heldout × n) episodes held out,
    at least one where a scenario has two or more episodes, none where it has one."""
    rng = np.random.default_rng(seed + 424242)
    train, val = [], []
    for s in np.unique(episode_scenario):
        eps = np.flatnonzero(episode_scenario == s)
        eps = eps[rng.permutation(len(eps))]
        k = 0 if len(eps) < 2 else min(max(1, int(round(heldout * len(eps)))), len(eps) - 1)
        if heldout <= 0:
            k = 0
        val += eps[:k].tolist(); train += eps[k:].tolist()
    return np.sort(np.array(train, dtype=int)), np.sort(np.array(val, dtype=int))


def _st_gumbel(logits: torch.Tensor, temp: float, generator) -> torch.Tensor:
    """Straight-through Gumbel-softmax: one-hot forward, relaxed-sample gradient."""
    y = gumbel_softmax(logits, temp, generator)
    hard = F.one_hot(y.argmax(-1), logits.shape[-1]).to(y.dtype)
    return hard - y.detach() + y


@torch.no_grad()
def closed_pass(posterior, policy, S, A, M, prev_action: str):
    """Run Q along padded episodes [B, T, ·] with hard argmax c fed back (as at evaluation).

    Returns (log π(a_t|s_t,c_t) [B,T], mean μ(s_t,c_t) [B,T,A], c_prev one-hot [B,T,K],
    a_prev [B,T,A], c [B,T]) — the inputs Q saw at each step and what the decoder did."""
    B, T, _ = S.shape
    act_dim = A.shape[-1]
    if posterior is None:
        c0 = torch.zeros(B, T, 0)
        mean = policy.mean_net(torch.cat([S, c0], -1))
        logp = policy.log_prob(A, S, c0)
        return logp, mean, c0, torch.zeros(B, T, act_dim), torch.zeros(B, T, dtype=torch.long)
    K = posterior.latent_dim
    a_prev = torch.zeros(B, act_dim); c_prev = torch.zeros(B, K)
    means, cps, aps, cs = [], [], [], []
    for t in range(T):
        cps.append(c_prev); aps.append(a_prev)
        c = posterior(S[:, t], a_prev, c_prev).argmax(-1)
        c1 = F.one_hot(c, K).float()
        mu = policy.mean_net(torch.cat([S[:, t], c1], -1))
        means.append(mu); cs.append(c)
        a_prev = A[:, t] if prev_action == "expert" else policy.to_action(mu)
        c_prev = c1
    st = lambda xs: torch.stack(xs, 1)
    means = st(means)
    return policy.log_prob_of_mean(A, means), means, st(cps), st(aps), st(cs)


def _nll(logp, M) -> float:
    return float(-(logp * M).sum() / M.sum().clamp_min(1.0))


def profile_nll(A, mean, M) -> float:
    """Per-step −log π of the actions with each dimension's std at its maximum-likelihood value
    on these rows (a scale-free measure of the mean fit: 0.5 Σ_d log(2π e MSE_d))."""
    sq = (((A - mean) ** 2) * M[..., None]).sum((0, 1)) / M.sum().clamp_min(1)
    return float(0.5 * (sq.clamp_min(1e-8).log() + 1 + np.log(2 * np.pi)).sum())


def decoder_state(s: torch.Tensor, s_first: torch.Tensor, state_dropout: float, g: torch.Generator) -> torch.Tensor:
    """What the VAE's decoder sees of the window states ``s`` [B, W, d]: each row and step is zeroed (the features'
    mean) with probability ``state_dropout``, so c, not the state, has to explain those actions. ``s_first`` [B, d]
    is each window's episode's first state (unused here; the seam a study replaces)."""
    return s * (torch.rand(s.shape[:-1], generator=g) >= state_dropout).float()[..., None]


def pretrain_policy(policy, posterior, feats: torch.Tensor, actions: torch.Tensor, slices: list[slice],
                    episode_scenario: np.ndarray, *, lr: float = 2e-3, window: int = 4,
                    batch_windows: int = 128, max_steps: int = 10_000, min_steps: int = 0, eval_every: int = 100,
                    patience: int = 8, heldout: float = 0.1, beta: float = 0.01,
                    temp_start: float = 2.0, temp_end: float = 0.5, temp_steps: int = 1000,
                    prev_action: str = "policy", state_dropout: float = 0.0, seed: int = 0, progress: bool = True,
                    log=None) -> dict:
    """Fit π (and Q, when given) to the demonstrations; see the module docstring.

    Returns a summary: steps, best_step, stopped ("patience" / "max_steps"), seconds,
    heldout_neg_log_pi (best, with log-std of the fit), train/held-out episode counts,
    log_std (the initial log-std set from the held-out residuals) and the per-evaluation
    history (step, held-out −log π, train loss, temperature, c switch rate). ``state_dropout``: the probability that a
    window row's decoder input has its state zeroed (Q still reads it; the held-out measure sees every state)."""
    if prev_action not in ("policy", "expert"):
        raise ValueError(f"prev_action must be 'policy' or 'expert' (got {prev_action!r})")
    t0 = time.time()
    g = torch.Generator().manual_seed(seed)
    S, A, M = pad_episodes(feats, actions, slices)
    tr_eps, va_eps = split_episodes(np.asarray(episode_scenario), heldout, seed)
    if len(va_eps) == 0:          # nothing to hold out: stop on the training episodes themselves
        va_eps = tr_eps
    St, At, Mt = S[tr_eps], A[tr_eps], M[tr_eps]
    Sv, Av, Mv = S[va_eps], A[va_eps], M[va_eps]
    Bt, T, _ = St.shape
    K = posterior.latent_dim if posterior is not None else 0
    W = max(1, min(window, T))
    params = list(policy.parameters()) + (list(posterior.parameters()) if posterior is not None else [])
    opt = torch.optim.Adam(params, lr=lr)
    # window starts: uniform over the training transitions
    rows = Mt.nonzero()                                   # [n, 2] (episode, t)
    ar = torch.arange(W)
    best, best_state, best_step, bad, stopped = float("inf"), None, 0, 0, "max_steps"
    history = []
    ctx_c = ctx_a = None

    # The held-out measurement and the context refresh are one closed pass over the held-out and the
    # training episodes together (the pass is sequential in t, so its cost is its length, not its batch:
    # two passes cost twice one; Hopper's 1,000-step episodes made them ~20 % of the fit).
    separate = K > 0 and not (len(va_eps) == len(tr_eps) and np.array_equal(va_eps, tr_eps))
    nv = len(va_eps)
    Sj, Aj, Mj = (torch.cat([Sv, St]), torch.cat([Av, At]), torch.cat([Mv, Mt])) if separate else (Sv, Av, Mv)

    def heldout_and_refresh():
        """Held-out (log π, μ, c) with the current networks, and the training windows' context refreshed."""
        nonlocal ctx_c, ctx_a
        lp, mu, cp, ap, cv = closed_pass(posterior, policy, Sj, Aj, Mj, prev_action)
        if K > 0:
            ctx_c, ctx_a = (cp[nv:], ap[nv:]) if separate else (cp, ap)
        return lp[:nv], mu[:nv], cv[:nv]

    def temperature(step):
        return temp_start * (temp_end / temp_start) ** min(step / max(temp_steps, 1), 1.0)

    heldout_and_refresh()             # the first windows' context
    bar = tqdm(range(max_steps), desc="pretraining", disable=not progress, unit="it")
    loss_v = float("nan")
    for step in bar:
        pick = rows[torch.randint(len(rows), (batch_windows,), generator=g)]
        e, t_start = pick[:, 0], pick[:, 1]
        tt = (t_start[:, None] + ar[None]).clamp_max(T - 1)          # [B, W]
        ee = e[:, None].expand_as(tt)
        s, a = St[ee, tt], At[ee, tt]
        m = Mt[ee, tt] * (t_start[:, None] + ar[None] < T).float()
        if K == 0:
            logp = policy.log_prob(a, s, torch.zeros(*s.shape[:-1], 0))
            loss = -(logp * m).sum() / m.sum()
        else:
            temp = temperature(step)
            c_prev, a_prev = ctx_c[e, t_start], ctx_a[e, t_start]
            logps, logits_all = [], []
            s_dec = decoder_state(s, St[e, 0], state_dropout, g) if state_dropout > 0 else s
            for j in range(W):
                logits = posterior(s[:, j], a_prev, c_prev)
                c = _st_gumbel(logits, temp, g)
                mu = policy.mean_net(torch.cat([s_dec[:, j], c], -1))
                logps.append(policy.log_prob_of_mean(a[:, j], mu))
                logits_all.append(logits)
                a_prev = a[:, j] if prev_action == "expert" else policy.to_action(mu).detach()
                c_prev = c
            loss = vae_loss(torch.stack(logps, 1), torch.stack(logits_all, 1), beta, m)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 5.0)
        opt.step()
        loss_v = float(loss.detach())
        last = step == max_steps - 1
        if (step + 1) % eval_every == 0 or last:
            lp, mu, cv = heldout_and_refresh()
            nll = profile_nll(policy.pre_squash(Av), mu, Mv)
            sw = float(((cv[:, 1:] != cv[:, :-1]).float() * Mv[:, 1:]).sum() / Mv[:, 1:].sum().clamp_min(1)) if K else 0.0
            rec = {"pretrain/step": step + 1, "pretrain/heldout_neg_log_pi": nll, "pretrain/train_loss": loss_v,
                   "pretrain/temperature": temperature(step) if K else 0.0, "pretrain/heldout_switch_rate": sw}
            history.append(rec)
            if log is not None:
                log(rec)
            eligible = step + 1 >= min(min_steps, max_steps)   # no stopping, no best state before min_steps
            counting = eligible and (K == 0 or step + 1 >= temp_steps)
            if eligible and nll < best:
                best, best_step, bad = nll, step + 1, 0
                best_state = (copy.deepcopy(policy.state_dict()),
                              copy.deepcopy(posterior.state_dict()) if K else None)
            elif counting:
                bad += 1
            bar.set_postfix(heldout=f"{nll:.3f}", best=f"{best:.3f}")
            if counting and bad >= patience:
                stopped = "patience"
                break
    bar.close()
    steps = step + 1
    if best_state is not None:
        policy.load_state_dict(best_state[0])
        if K:
            posterior.load_state_dict(best_state[1])
    return {"steps": steps, "best_step": best_step, "stopped": stopped, "seconds": time.time() - t0,
            "heldout_neg_log_pi": heldout_log_std(policy, posterior, Sv, Av, Mv, prev_action),
            "train_episodes": int(len(tr_eps)), "heldout_episodes": int(len(va_eps)),
            "log_std": policy.log_std.detach().tolist(), "history": history}


def heldout_log_std(policy, posterior, Sv, Av, Mv, prev_action: str = "policy") -> float:
    """Set π's log-std to the maximum-likelihood value of the held-out residuals a − μ(s, c) per action
    dimension (c inferred as at evaluation) and return the held-out per-step −log π with it."""
    lp, mu, _, _, _ = closed_pass(posterior, policy, Sv, Av, Mv, prev_action)
    sq = (((policy.pre_squash(Av) - mu) ** 2) * Mv[..., None]).sum((0, 1)) / Mv.sum().clamp_min(1)
    with torch.no_grad():
        policy.log_std.copy_((0.5 * sq.clamp_min(1e-8).log()).clamp(-5, 2))
    lp, _, _, _, _ = closed_pass(posterior, policy, Sv, Av, Mv, prev_action)
    return _nll(lp, Mv)


def behaviour_cloning(policy, feats: torch.Tensor, actions: torch.Tensor, iters: int, generator: torch.Generator,
                      progress: bool = True, lr: float = 1e-3, batch: int = 256) -> float:
    """The BC row's fit (``--algo bc``): ``iters`` Adam steps of −log π(a|s) on ``batch`` rows drawn uniformly
    from (``feats``, ``actions``), no c (width 0), no early stopping. Returns the last batch's −log π."""
    opt = torch.optim.Adam(policy.parameters(), lr=lr, fused=True)
    c = torch.zeros(len(actions), 0)
    loss = torch.tensor(float("nan"))
    for _ in tqdm(range(iters), desc="behaviour cloning", unit="it", disable=not progress):
        idx = torch.randint(len(actions), (batch,), generator=generator)
        loss = -policy.log_prob(actions[idx], feats[idx], c[idx]).mean()
        opt.zero_grad(); loss.backward(); opt.step()
    return float(loss.detach())


def bc_row_start(policy, feats: torch.Tensor, actions: torch.Tensor, slices: list[slice], episode_scenario: np.ndarray,
                 *, iters: int, heldout: float, seed: int, progress: bool = True) -> dict:
    """GAIL's / EAIRL's start with ``bc_start`` bc_row: the mean is :func:`behaviour_cloning` (the BC row's
    recipe) on **every** demonstration; the log-std is that of a second fit of the same recipe from the same
    initial weights on :func:`split_episodes`' training episodes only, set to the maximum-likelihood value of
    its residuals on the held-out episodes (:func:`heldout_log_std`) — the error the recipe makes on episodes it
    did not see, as the VAE's start gets it. (Fitting the mean on the training episodes alone started Fetch
    at 0.88 × BC over 10 seeds: two of its 20 episodes held out.) Both fits draw from their own
    generator seeded with ``seed`` (as :func:`pretrain_policy`): presets that share networks share this start.
    Returns a summary in :func:`pretrain_policy`'s layout (stopped = "fixed": no early stopping; history empty;
    heldout_neg_log_pi of the held-out fit)."""
    t0 = time.time()
    tr_eps, va_eps = split_episodes(np.asarray(episode_scenario), heldout, seed)
    S, A, M = pad_episodes(feats, actions, slices)
    if len(va_eps):             # the held-out fit, from the same initial weights: only its log-std is kept
        part = copy.deepcopy(policy)
        keep = M[tr_eps] > 0                      # the training episodes' rows, in order
        behaviour_cloning(part, S[tr_eps][keep], A[tr_eps][keep], iters, torch.Generator().manual_seed(seed), progress)
        nll = heldout_log_std(part, None, S[va_eps], A[va_eps], M[va_eps])
    train_nll = behaviour_cloning(policy, feats, actions, iters, torch.Generator().manual_seed(seed), progress)
    if len(va_eps):
        with torch.no_grad():
            policy.log_std.copy_(part.log_std)
    else:                       # nothing to hold out: the std from the demonstrations' own residuals
        nll = heldout_log_std(policy, None, S, A, M)
    return {"steps": int(iters), "best_step": int(iters), "stopped": "fixed", "seconds": time.time() - t0,
            "heldout_neg_log_pi": nll, "train_neg_log_pi_last_batch": train_nll,
            "train_episodes": int(len(tr_eps)), "heldout_episodes": int(len(va_eps)),
            "log_std": policy.log_std.detach().tolist(), "history": []}


def initialise(models, demos, cfg, generator: torch.Generator, progress: bool = True) -> tuple[float | None, dict | None]:
    """Alg. 1 line 2 for a session's ``models`` on its ``demos``: with a posterior :func:`pretrain_policy`
    (the VAE), without one (GAIL, EAIRL) :func:`bc_row_start` (``bc_start`` bc_row: the BC row's fit on every
    episode, log-std from a held-out fit) or :func:`pretrain_policy` with K = 0
    (``bc_start`` early_stopped); then π keeps the fit (``init`` pretrained) or is put back to its random
    init (``init`` scratch, where GAIL / EAIRL fit nothing; Q stays pretrained); the posterior is frozen from
    here on. ``--algo bc`` keeps its fixed-length fit on every episode (:func:`behaviour_cloning`,
    ``bc_iters`` steps, batch 256, lr 1e-3), the reference row. Returns (−log π of the fit —
    held-out for :func:`pretrain_policy`, the last batch's for bc; None without a fit, the fit's summary)."""
    m, d = models, demos
    feats = m.norm.features(torch.as_tensor(d.obs))
    acts = torch.as_tensor(d.action)
    neg_log_pi, summary = None, None
    if cfg.algo == "bc":       # behaviour cloning: maximum likelihood on the expert's (s, a)
        neg_log_pi = behaviour_cloning(m.policy, feats, acts, cfg.bc_iters, generator, progress)
    elif m.posterior is None and cfg.init == "pretrained" and cfg.bc_start == "bc_row":
        slices = d.episode_slices()
        summary = bc_row_start(m.policy, feats, acts, slices, np.array([d.scenario[sl.start] for sl in slices]),
                               iters=cfg.bc_iters, heldout=cfg.pretrain_heldout, seed=cfg.seed, progress=progress)
        neg_log_pi = summary["heldout_neg_log_pi"]
    elif m.posterior is not None or cfg.init == "pretrained":
        init_state = {k: v.clone() for k, v in m.policy.state_dict().items()}
        slices = d.episode_slices()
        summary = pretrain_policy(
            m.policy, m.posterior, feats, acts, slices, np.array([d.scenario[sl.start] for sl in slices]),
            lr=cfg.pretrain_lr, window=cfg.pretrain_window, batch_windows=cfg.pretrain_batch_windows,
            max_steps=cfg.pretrain_max_steps, min_steps=cfg.pretrain_min_steps, eval_every=cfg.pretrain_eval_every,
            patience=cfg.pretrain_patience, heldout=cfg.pretrain_heldout, beta=cfg.vae_beta,
            temp_start=cfg.vae_temp_start, temp_end=cfg.vae_temp_end, temp_steps=cfg.vae_temp_steps,
            prev_action=cfg.vae_prev_action, state_dropout=cfg.vae_state_dropout, seed=cfg.seed, progress=progress)
        neg_log_pi = summary["heldout_neg_log_pi"]
        if cfg.init == "scratch":          # Alg. 1: Q pretrained, π initialised afresh
            m.policy.load_state_dict(init_state)
    if m.posterior is not None:
        m.posterior.requires_grad_(False)       # frozen from here on (Alg. 1)
    return neg_log_pi, summary
