"""Every loss against hand-computed numbers, signs and conventions included."""
import math

import numpy as np
import pytest
import torch

from seairl.core import losses as L


def t(*x):
    return torch.tensor(x, dtype=torch.float64)


def test_shaped_reward_eq():
    # f = r + γ Φ'(s') − Φ(s)
    f = L.shaped_reward(t(1.0, -2.0), phi=t(0.5, 1.0), phi_next_target=t(2.0, 4.0), gamma=0.9)
    assert torch.allclose(f, t(1.0 + 0.9 * 2.0 - 0.5, -2.0 + 0.9 * 4.0 - 1.0))
    # a terminal s' (no absorbing state) drops Φ'(s')
    f = L.shaped_reward(t(1.0), t(0.5), t(2.0), 0.9, done=t(1.0))
    assert torch.allclose(f, t(0.5))


def test_airl_discriminator_matches_eq10():
    f, log_pi = t(0.3), t(-1.2)
    z = L.airl_logit(f, log_pi)
    D = math.exp(0.3) / (math.exp(0.3) + math.exp(-1.2))
    assert torch.allclose(torch.sigmoid(z), t(D))
    assert torch.allclose(z, t(1.5))


def test_discriminator_bce_labels_expert_one():
    zE, zP = t(2.0, 0.0), t(-1.0, 1.0)
    expect = (-math.log(torch.sigmoid(t(2.0)).item()) - math.log(0.5)) / 2 \
        + (-math.log(1 - torch.sigmoid(t(-1.0)).item()) - math.log(1 - torch.sigmoid(t(1.0)).item())) / 2
    assert abs(L.discriminator_loss(zE, zP).item() - expect) < 1e-12
    # convention: a discriminator that says "expert" (large z) on expert data and "policy"
    # (small z) on policy data has lower loss than the reverse
    assert L.discriminator_loss(t(5.0), t(-5.0)) < L.discriminator_loss(t(-5.0), t(5.0))


def test_gail_rewards():
    z = t(0.0, 2.0)
    # D = sigmoid(z): −log(1 − D) and log D
    D = torch.sigmoid(z)
    assert torch.allclose(L.gail_reward(z, "neg_log_one_minus_d"), -torch.log(1 - D))
    assert torch.allclose(L.gail_reward(z, "log_d"), torch.log(D))
    assert (L.gail_reward(z, "neg_log_one_minus_d") > 0).all()
    assert (L.gail_reward(z, "log_d") < 0).all()


def test_policy_reward_eq13_sign_of_posterior_bonus():
    f, log_q = t(1.0, 1.0), t(-0.1, -2.0)
    r = L.policy_reward("airl", f, log_q, lambda_q=0.5)
    assert torch.allclose(r, t(1.0 - 0.05, 1.0 - 1.0))
    # DIGAIL's released code rewards *low* log Q; the paper rewards high log Q: the
    # transition the posterior is sure about must get more reward
    assert r[0] > r[1]
    z = t(0.0)
    assert torch.allclose(L.policy_reward("gail", z, t(-1.0), 0.1), t(math.log(2) - 0.1))
    with pytest.raises(ValueError):
        L.policy_reward("bogus", z, z, 0.1)


def test_running_scale_and_learner_reward_by_hand():
    """σ: std of the first rollout's r̂, then 0.9 σ + 0.1 std; the learner's reward is r̂ / σ plus the
    absorbing tail γ V(s_a) / σ at terminal steps only."""
    r1, r2 = t(1.0, 2.0, 4.0), t(0.0, 0.0, 3.0)
    s1 = L.running_scale(0.0, r1)
    assert s1 == pytest.approx(float(np.std([1.0, 2.0, 4.0], ddof=1)))
    assert L.running_scale(s1, r2) == pytest.approx(0.9 * s1 + 0.1 * float(np.std([0.0, 0.0, 3.0], ddof=1)))
    assert L.running_scale(0.0, t(2.0, 2.0)) == pytest.approx(1e-3)          # floored, never 0
    term, v_abs = t(0.0, 0.0, 1.0), t(0.0, 0.0, 10.0)
    got = L.learner_reward(r1, term, v_abs, 0.9, scale=2.0)
    assert torch.allclose(got, t(0.5, 1.0, 2.0 + 0.9 * 10.0 / 2.0))
    assert torch.allclose(L.learner_reward(r1, None, None, 0.9, scale=2.0), r1 / 2.0)


def test_inverse_model_loss_eq8():
    pred = t(1.0, 2.0).reshape(1, 2).repeat(2, 1)
    a = torch.tensor([[0.0, 0.0], [1.0, 4.0]], dtype=torch.float64)
    # |pred − a|² per sample: 1 + 4 = 5 and 0 + 4 = 4 → mean 4.5
    assert L.inverse_model_loss(pred, a).item() == pytest.approx(4.5)


def test_empowerment_loss_eq9_and_gradient_directions():
    log_omega, log_pi, phi = t(-1.0), t(-2.0), t(0.5)
    # (log Ω − (log π + Φ))² = (−1 − (−1.5))² = 0.25
    assert L.empowerment_loss(log_omega, log_pi, phi).item() == pytest.approx(0.25)
    phi = t(0.5).requires_grad_()
    L.empowerment_loss(log_omega, log_pi, phi).backward()
    # d/dΦ (x − Φ − lp)² = −2 (x − lp − Φ) = −2 · 0.5 = −1: gradient descent raises Φ towards log Ω − log π
    assert phi.grad.item() == pytest.approx(-1.0)


def test_gae_hand_computed():
    # one env, three steps, γ = 0.5, λ = 0.5; episode ends (truncated) after step 1
    r = t(1.0, 2.0, 3.0).reshape(3, 1)
    v = t(0.5, 1.0, 1.5).reshape(3, 1)
    v_next = t(1.0, 4.0, 2.0).reshape(3, 1)     # V(s'_t); at step 1 the truncated s' has V = 4
    term = t(0.0, 0.0, 1.0).reshape(3, 1)
    end = t(0.0, 1.0, 1.0).reshape(3, 1)
    adv, ret = L.gae(r, v, v_next, term, end, gamma=0.5, lam=0.5)
    d2 = 3.0 - 1.5                      # terminal: no bootstrap
    d1 = 2.0 + 0.5 * 4.0 - 1.0          # truncated: bootstrap V(s'), but cut the recursion
    d0 = 1.0 + 0.5 * 1.0 - 0.5
    expect = [d0 + 0.25 * d1, d1, d2]
    assert torch.allclose(adv[:, 0], t(*expect))
    assert torch.allclose(ret, adv + v)


def test_ppo_clip_loss_hand_computed():
    old = t(0.0, 0.0, 0.0)
    new = torch.log(t(1.5, 0.5, 1.1))
    adv = t(1.0, -1.0, 2.0)
    # ratio 1.5, A>0 → clipped at 1.2 → 1.2; ratio 0.5, A<0 → min(−0.5, −0.8) = −0.8; ratio 1.1 → 2.2
    expect = -(1.2 - 0.8 + 2.2) / 3
    assert L.ppo_clip_loss(new, old, adv, clip=0.2).item() == pytest.approx(expect)


def test_vae_loss_and_kl_to_uniform():
    logits = torch.log(t(0.5, 0.25, 0.25)).reshape(1, 3)
    kl = 0.5 * math.log(0.5 * 3) + 2 * 0.25 * math.log(0.25 * 3)
    assert L.kl_to_uniform(logits).item() == pytest.approx(kl)
    assert L.kl_to_uniform(torch.zeros(1, 3, dtype=torch.float64)).item() == pytest.approx(0.0, abs=1e-12)
    logp = t(-1.0, -3.0)
    lg = torch.zeros(2, 3, dtype=torch.float64)
    lg[1] = logits[0]
    mask = t(1.0, 0.0)
    # masked: only the first step counts: −(−1) + β·0
    assert L.vae_loss(logp, lg, 0.1, mask).item() == pytest.approx(1.0)
    assert L.vae_loss(logp, lg, 0.1).item() == pytest.approx((1.0 + 3.0 + 0.1 * kl) / 2)


def test_discriminator_weights():
    zE, zP = t(0.0), t(1.0, -1.0)
    sp = torch.nn.functional.softplus
    w = t(3.0, 1.0)
    expect = sp(t(0.0)) + (3 * sp(t(1.0)) + sp(t(-1.0))) / 4
    assert torch.allclose(L.discriminator_loss(zE, zP, w), expect)
    assert torch.allclose(L.discriminator_loss(zE, zP, t(1.0, 1.0)), L.discriminator_loss(zE, zP))


def test_gail_logit_reward_is_log_d_minus_log_one_minus_d():
    z = torch.tensor([-3.0, 0.0, 2.5])
    d = torch.sigmoid(z)
    assert torch.allclose(L.gail_reward(z, "logit"), torch.log(d) - torch.log(1 - d), atol=1e-5)
