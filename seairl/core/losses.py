"""Every loss of the trainer as a pure function of tensors (no modules, no state).

Conventions, pinned by ``tests/test_losses.py``:

* **Discriminator labels: expert = 1, policy = 0.** D is the probability that a
  transition is the expert's. The paper's Eq. 11 as printed maximises
  E_π[log D] + E_E[log(1 - D)], i.e. the opposite labelling, which contradicts its
  own Eq. 10 (D = e^f / (e^f + π) grows with the reward f, and the reward must be
  high on the expert). We follow Eq. 10 and AIRL (Fu et al. 2018).
* Sums over action dimensions happen in the networks (log-probs are per sample).
"""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F


def shaped_reward(r: torch.Tensor, phi: torch.Tensor, phi_next_target: torch.Tensor,
                  gamma: float, done: torch.Tensor | None = None) -> torch.Tensor:
    """f = r_ξ(s,a,c) + γ Φ_φ'(s',c') − Φ_φ(s,c)  (Sec. IV-B; Φ' is the target potential).

    ``done`` (1 where s' is terminal and there is no absorbing state) zeroes Φ'(s').
    """
    if done is None:
        done = torch.zeros_like(r)
    return r + gamma * (1.0 - done) * phi_next_target - phi


def airl_logit(f: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
    """z = f − log π(a|s,c), so that D = e^f / (e^f + π) = sigmoid(z)  (Eq. 10)."""
    return f - log_pi


def discriminator_loss(expert_logit: torch.Tensor, policy_logit: torch.Tensor,
                       policy_weight: torch.Tensor | None = None) -> torch.Tensor:
    """Binary cross-entropy with expert = 1, policy = 0 (Eq. 11, labels as in Eq. 10):

    L_D = −E_E[log D] − E_π[log(1 − D)] = E_E[softplus(−z)] + E_π[softplus(z)].

    ``policy_weight`` weights policy samples (the expectation becomes a weighted mean):
    an absorbing sample stands for every step left to the horizon after termination.
    """
    if policy_weight is None:
        return F.softplus(-expert_logit).mean() + F.softplus(policy_logit).mean()
    w = policy_weight / policy_weight.sum()
    return F.softplus(-expert_logit).mean() + (w * F.softplus(policy_logit)).sum()


def gradient_penalty(fn, x_expert: torch.Tensor, x_policy: torch.Tensor, alpha: torch.Tensor,
                     target: float = 1.0, weight: torch.Tensor | None = None) -> torch.Tensor:
    """WGAN-GP's penalty (Gulrajani et al. 2017; DAC, Kostrikov et al. 2019, weight 10):

    E[(‖∇_x̂ fn(x̂)‖₂ − target)²] at x̂ = α x_E + (1 − α) x_π, α ~ U(0, 1) per row,

    which keeps the discriminator's logit Lipschitz along the lines between expert and policy
    samples (Orsini et al. 2021: a Lipschitz discriminator matters for adversarial imitation).
    ``fn`` maps rows [n, d] to logits [n]; the graph is kept so the penalty trains fn. ``weight``
    [n] makes the expectation a weighted mean over the pairs (the policy side's weights, as in
    :func:`discriminator_loss`)."""
    x = (alpha * x_expert + (1 - alpha) * x_policy).detach().requires_grad_(True)
    (g,) = torch.autograd.grad(fn(x).sum(), x, create_graph=True)
    pen = (g.norm(dim=-1) - target) ** 2
    return pen.mean() if weight is None else (weight / weight.sum() * pen).sum()


def gail_reward(logit: torch.Tensor, form: str = "neg_log_one_minus_d") -> torch.Tensor:
    """GAIL's policy reward from D = sigmoid(logit): −log(1 − D) = softplus(z), log D = −softplus(−z), or
    their sum log D − log(1 − D) = z, the logit itself (DAC's and AIRL's reward; signed, so it can say both
    "more of this" and "less of this")."""
    if form == "neg_log_one_minus_d":
        return F.softplus(logit)
    if form == "log_d":
        return -F.softplus(-logit)
    if form == "logit":
        return logit
    raise ValueError(f"unknown gail reward form {form!r}")


def policy_reward(reward_form: str, disc_out: torch.Tensor, log_q: torch.Tensor,
                  lambda_q: float, gail_form: str = "neg_log_one_minus_d") -> torch.Tensor:
    """**The** reward PPO optimises (Eq. 13, ``eq:alternativeWay``) — the only place it is computed.

    * ``airl`` (EAIRL, SEAIRL): ``disc_out`` is the shaped reward f, and
      r̂ = f(s,a,c,s',c') + λ_q · log Q_ψ(c_t | s_t, a_{t-1}, c_{t-1}).
      The −log π of the AIRL policy objective (Eq. 12) is *not* in r̂: it enters PPO as the
      entropy bonus λ_h H(π), exactly as Eq. 13 writes it; −λ_I l_I enters the policy loss.
    * ``gail`` (GAIL, DIGAIL): ``disc_out`` is the logit of D(s,a,c), and
      r̂ = −log(1 − D) (or log D) + λ_q · log Q.

    With no latent (GAIL, EAIRL) ``log_q`` is 0 and λ_q is irrelevant.
    """
    if reward_form == "airl":
        base = disc_out
    elif reward_form == "gail":
        base = gail_reward(disc_out, gail_form)
    else:
        raise ValueError(f"unknown reward form {reward_form!r}")
    return base + lambda_q * log_q


def running_scale(prev: float, r_hat: torch.Tensor) -> float:
    """The running reward scale σ the learner divides r̂ by (``normalize_rewards``):
    σ ← std(r̂) at the first rollout (``prev`` 0), then σ ← 0.9 σ + 0.1 std(r̂); std ≥ 1e-3.
    No shift: adding a constant would change what ending an episode is worth."""
    std = float(r_hat.std().clamp_min(1e-3))
    return 0.9 * prev + 0.1 * std if prev else std


def learner_reward(r_hat: torch.Tensor, terminal: torch.Tensor | None, absorbing_value: torch.Tensor | None,
                   gamma: float, scale: float = 1.0) -> torch.Tensor:
    """What the learner optimises per transition, from r̂ (Eq. 13):

    r_learn = r̂ / σ + γ · terminal · V(s_a) / σ,   V(s_a) = r̂(s_a, 0, c, s_a, c) / (1 − γ),

    the second term being the absorbing-state tail (DAC, Kostrikov et al. 2019): a terminal
    transition enters s_a, which loops on itself forever, so the return after it is exactly
    γ V(s_a). With the tail in the reward the learner cuts its bootstrap at ``terminal`` (as for a
    real termination) and sees the return the absorbing chain would give. ``terminal`` /
    ``absorbing_value`` None: no tail (no absorbing state). σ = 1 without ``normalize_rewards``."""
    r = r_hat / scale
    if terminal is None or absorbing_value is None:
        return r
    return r + gamma * terminal * (absorbing_value / scale)


def soft_bellman_target(reward: torch.Tensor, terminal: torch.Tensor, q_next: torch.Tensor,
                        log_pi_next: torch.Tensor, alpha: float, gamma: float) -> torch.Tensor:
    """SAC's critic target (Haarnoja et al. 2018, clipped double-Q of TD3):

    y = r_learn + γ (1 − terminal) [min_j Q'_j(s', c', a') − α log π(a'|s', c')],   a' ~ π(·|s', c'),

    ``q_next`` [2, n] the twin target critics at (s', c', a'). ``terminal`` cuts the bootstrap: with an
    absorbing state the return after a termination is already in r_learn (the tail γ V(s_a),
    :func:`learner_reward`); a truncation is not terminal and bootstraps from the real s'."""
    v = q_next.min(0).values - alpha * log_pi_next
    return reward + gamma * (1.0 - terminal) * v


def sac_critic_loss(q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Σ_j E[(Q_j(s, c, a) − y)²] over the twin critics (``q`` [2, n], ``target`` [n], no gradient)."""
    return ((q - target.detach()) ** 2).mean(-1).sum()


def cql_penalty(q_data: torch.Tensor, q_sampled: torch.Tensor, log_density: torch.Tensor) -> torch.Tensor:
    """CQL(H)'s critic regulariser (Kumar et al. 2020, Eq. 4 with the importance-sampled log-sum-exp of
    their SAC code), summed over the twin critics:

    Σ_j E_s[ log Σ_k exp(Q_j(s, a_k) − log μ(a_k)) − Q_j(s, a_data) ],

    ``q_sampled`` [2, n, N] at N actions a_k per state drawn from proposal densities μ (uniform on the box
    and the current π), ``log_density`` [n, N] their log μ(a_k) (no gradient), ``q_data`` [2, n] at the
    replayed actions. It pushes Q down where the actor can go and up where the data are, so the actor
    cannot climb Q's extrapolation off the replayed actions."""
    return (torch.logsumexp(q_sampled - log_density.detach(), -1) - q_data).mean(-1).sum()


def sac_actor_loss(q_pi: torch.Tensor, log_pi: torch.Tensor, alpha: float) -> torch.Tensor:
    """E[α log π(ã|s,c) − min_j Q_j(s, c, ã)], ã = μ(s,c) + σ ε reparameterised (``q_pi`` [2, n])."""
    return (alpha * log_pi - q_pi.min(0).values).mean()


def sac_temperature_loss(log_alpha: torch.Tensor, log_pi: torch.Tensor, target_entropy: float) -> torch.Tensor:
    """−E[log α (log π(ã|s,c) + H̄)]: α rises when the entropy −E[log π] is below the target H̄."""
    return -(log_alpha * (log_pi.detach() + target_entropy)).mean()


def inverse_model_loss(pred_action_mean: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """l_q = |Ω_ϕ(â | s, c, s') − a|²  (Eq. 8): squared error summed over action dims, batch mean."""
    return ((pred_action_mean - action) ** 2).sum(-1).mean()


def empowerment_loss(log_omega: torch.Tensor, log_pi: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """l_I = (log Ω(a|s,c,s') − (log π(a|s,c) + Φ_φ(s,c)))²  (Eq. 9), batch mean.

    Its gradient trains Φ (pass ``log_pi`` detached) and, weighted by λ_I, the
    policy (pass ``phi`` detached). ``log_omega`` is always detached by the caller.
    """
    return ((log_omega - (log_pi + phi)) ** 2).mean()


def gae(rewards: torch.Tensor, values: torch.Tensor, next_values: torch.Tensor,
        terminal: torch.Tensor, episode_end: torch.Tensor, gamma: float, lam: float):
    """Generalised advantage estimation over a [T, N] rollout.

    δ_t = r_t + γ (1 − terminal_t) V(s'_t) − V(s_t);  A_t = δ_t + γ λ (1 − end_t) A_{t+1}.
    ``next_values`` holds V(s'_t) for every step (the real s' also at truncations);
    ``terminal`` zeroes the bootstrap, ``episode_end`` (terminal or truncated) cuts the
    recursion. Returns (advantages, returns = advantages + values).
    """
    # δ for all steps at once; the backward recursion runs over numpy rows (a torch op per
    # step costs more than the arithmetic on [N] rows)
    delta = (rewards + gamma * (1.0 - terminal) * next_values - values).detach().cpu().numpy()
    carry = (gamma * lam * (1.0 - episode_end)).detach().cpu().numpy()
    adv = np.empty_like(delta)
    last = np.zeros_like(delta[0])
    for t in range(delta.shape[0] - 1, -1, -1):
        last = delta[t] + carry[t] * last
        adv[t] = last
    adv = torch.from_numpy(adv).to(rewards.device)
    return adv, adv + values


def ppo_clip_loss(log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor,
                  clip: float) -> torch.Tensor:
    """PPO's clipped surrogate, as a loss: −E[min(ρ A, clip(ρ, 1 − ε, 1 + ε) A)], ρ = π/π_old."""
    ratio = torch.exp(log_prob - old_log_prob)
    return -torch.min(ratio * advantages, ratio.clamp(1 - clip, 1 + clip) * advantages).mean()


def kl_to_uniform(logits: torch.Tensor) -> torch.Tensor:
    """KL(Q ‖ Uniform(K)) = Σ_c Q(c) log Q(c) + log K, per row."""
    logq = torch.log_softmax(logits, -1)
    return (logq.exp() * logq).sum(-1) + math.log(logits.shape[-1])


def vae_loss(decoder_log_prob: torch.Tensor, posterior_logits: torch.Tensor, beta: float,
             mask: torch.Tensor | None = None) -> torch.Tensor:
    """Posterior pretraining (Alg. 1 line 2): −log π(a|s,c) + β KL(Q(c|s,a_prev,c_prev) ‖ uniform).

    The paper writes the prior as N(0, I); for a categorical c the matching prior is the
    uniform categorical (docs/method.md). ``mask`` averages over valid (unpadded) steps.
    """
    per_step = -decoder_log_prob + beta * kl_to_uniform(posterior_logits)
    if mask is None:
        return per_step.mean()
    return (per_step * mask).sum() / mask.sum().clamp_min(1.0)
