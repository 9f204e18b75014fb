import numpy as np
import pytest
import torch
from torch.distributions import Normal

from seairl.core.networks import GaussianPolicy, InverseModel, ObsNormalizer


def test_fused_policy_ops_match_torch_normal():
    torch.manual_seed(0)
    p = GaussianPolicy(5, 2, 3, (8,), -0.3)
    s, c = torch.randn(6, 5), torch.eye(2)[torch.tensor([0, 1, 0, 1, 1, 0])]
    a, logp, mean = p.sample(s, c)
    d = p.dist(s, c)
    assert torch.allclose(mean, d.mean)
    assert torch.allclose(logp, d.log_prob(a).sum(-1), atol=1e-5)
    lp, ent = p.log_prob_entropy(a, s, c)
    assert torch.allclose(lp, d.log_prob(a).sum(-1), atol=1e-5)
    assert torch.allclose(ent, d.entropy().sum(-1), atol=1e-6)


def test_absorbing_features_and_normalizer():
    n = ObsNormalizer(3)
    n.fit(torch.tensor([[0.0, 1.0, 2.0], [2.0, 3.0, 6.0]]))
    f = n.features(torch.tensor([[1.0, 2.0, 4.0]]))
    assert torch.allclose(f, torch.tensor([[0.0, 0.0, 0.0, 0.0]]))
    f = n.features(torch.tensor([[5.0, 5.0, 5.0]]), torch.tensor([1.0]))
    assert torch.allclose(f, torch.tensor([[0.0, 0.0, 0.0, 1.0]])), "absorbing: zero features, flag 1"


def test_inverse_model_std_is_the_ml_estimate():
    om = InverseModel(2, 0, 2, (4,))
    for _ in range(200):
        om.set_std_from_errors(torch.tensor([0.25, 4.0]))
    assert torch.allclose(om.log_std.exp(), torch.tensor([0.5, 2.0]), atol=1e-3)
    s = torch.zeros(1, 2)
    a = om.mean(s, torch.zeros(1, 0), s).detach()
    lp = om.log_prob(a, s, torch.zeros(1, 0), s)
    assert torch.allclose(lp, Normal(a, om.log_std.exp()).log_prob(a).sum(-1))


def _models(K, obs_dim=7, act_dim=3):
    from seairl.core.config import preset
    from seairl.core.models import Models
    algo = "seairl" if K else "gail"
    cfg = preset(algo, suite="hopper", **({"latent_dim": K} if K else {}))
    m = Models(obs_dim, act_dim, cfg)
    torch.manual_seed(1)
    m.norm.fit(torch.randn(100, obs_dim) * 3 + 1)
    return m




@pytest.mark.parametrize("K", [0, 3])
def test_numpy_actor_equals_the_torch_networks(K):
    from seairl.core.actor import NumpyActor
    m = _models(K)
    actor = NumpyActor(m)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(8, 7)).astype(np.float32) * 4
    a_prev = rng.normal(size=(8, 3)).astype(np.float32)
    c_prev = np.eye(K, dtype=np.float32)[rng.integers(0, K, 8)] if K else np.zeros((8, 0), np.float32)
    s, c, lq, c1h, a, logp, v = actor.act(obs, a_prev, c_prev, False, np.random.default_rng(5))
    st = m.norm.features(torch.as_tensor(obs))
    assert np.allclose(s, st.numpy(), atol=1e-6)
    c_t, lq_t = m.posterior_step(st, torch.as_tensor(a_prev), torch.as_tensor(c_prev), sample=False)
    assert np.array_equal(c, c_t.numpy()) and np.allclose(lq, lq_t.numpy(), atol=1e-5)
    c1h_t = m.one_hot(c_t)
    assert np.array_equal(c1h, c1h_t.numpy())
    with torch.no_grad():
        assert np.allclose(v, m.value(st, c1h_t).numpy(), atol=1e-5)
        assert np.allclose(logp, m.policy.log_prob(torch.as_tensor(a), st, c1h_t).numpy(), atol=1e-4)
        noise = np.random.default_rng(5).standard_normal((8, 3), dtype=np.float32)   # argmax c draws nothing
        mean = m.policy.dist(st, c1h_t).mean.numpy()
        assert np.allclose(a, mean + np.exp(m.policy.log_std.numpy()) * noise, atol=1e-5)
    # refresh() picks up new weights
    with torch.no_grad():
        m.value.net[0].bias.add_(1.0)
    actor.refresh()
    v2 = actor.act(obs, a_prev, c_prev, False, np.random.default_rng(5))[-1]
    with torch.no_grad():
        assert np.allclose(v2, m.value(st, c1h_t).numpy(), atol=1e-5) and not np.allclose(v2, v)


def test_numpy_actor_samples_c_from_q():
    from seairl.core.actor import NumpyActor
    m = _models(3)
    with torch.no_grad():                      # a posterior with clearly unequal probabilities
        m.posterior.net[-1].bias.copy_(torch.tensor([1.5, 0.0, -1.0]))
        m.posterior.net[-1].weight.mul_(0.0)
    actor = NumpyActor(m)
    n = 20_000
    obs = np.zeros((n, 7), np.float32)
    c = actor.act(obs, np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32), True,
                  np.random.default_rng(0))[1]
    p = torch.softmax(torch.tensor([1.5, 0.0, -1.0]), 0).numpy()
    freq = np.bincount(c, minlength=3) / n
    assert np.allclose(freq, p, atol=0.015), (freq, p)


def test_posterior_width_is_its_own_field():
    """``posterior_hidden`` sizes Q alone; empty = the policy's ``hidden`` (the layout before it)."""
    from seairl.core.config import ConfigError, preset
    from seairl.core.models import Models

    widths = lambda net: [m.out_features for m in net.modules() if isinstance(m, torch.nn.Linear)]
    m = Models(5, 2, preset("seairl", suite="ml5", hidden=(32, 32)))
    assert widths(m.posterior.net) == [32, 32, 3] and widths(m.policy.mean_net) == [32, 32, 2]
    m = Models(5, 2, preset("seairl", suite="ml5", hidden=(32, 32), posterior_hidden=(8,)))
    assert widths(m.posterior.net) == [8, 3] and widths(m.policy.mean_net) == [32, 32, 2]
    with pytest.raises(ConfigError, match="--posterior-hidden"):
        preset("seairl", suite="ml5", posterior_hidden=(0,))


def test_tanh_is_tanh_with_exact_first_and_second_derivatives():
    """The networks' Tanh (2·sigmoid(2x) − 1, faster than torch's CPU tanh) is tanh: values within
    2·10⁻⁷ in float32 over ±20 (saturating to exactly ±1), the gradient 1 − tanh², and the second
    derivative the gradient penalty's double backward needs (gradgradcheck in float64)."""
    from seairl.core.networks import Tanh, mlp
    x = torch.linspace(-20, 20, 40001)
    assert (Tanh()(x) - torch.tanh(x)).abs().max() <= 2e-7
    assert Tanh()(torch.tensor([-1e4, 1e4])).tolist() == [-1.0, 1.0]
    xg = torch.linspace(-6, 6, 101, dtype=torch.float64, requires_grad=True)
    g, = torch.autograd.grad(Tanh()(xg).sum(), xg)
    assert torch.allclose(g, 1 - torch.tanh(xg.detach()) ** 2, atol=1e-12)
    assert torch.autograd.gradgradcheck(Tanh(), (xg[::10].detach().clone().requires_grad_(True),))
    assert isinstance(mlp(3, (4,), 1)[1], torch.nn.Tanh)      # NumpyActor and old state dicts read it


def test_left_to_right_posterior_starts_at_0_and_only_stays_or_advances():
    """``--posterior-order left-to-right``: c_0 = 0; after c_{t−1} = k only k or k + 1 (K − 1 absorbing), in the torch
    Q, its log-probabilities and the rollout's numpy Q alike, argmax and sampled; free leaves every value open."""
    from seairl.core.actor import NumpyActor
    from seairl.core.config import ConfigError, preset
    from seairl.core.models import Models
    from seairl.core.networks import allowed_next

    eye = np.eye(4, dtype=np.float32)
    rows = np.concatenate([np.zeros((1, 4), np.float32), eye])        # t = 0, then c_{t−1} = 0, 1, 2, 3
    want = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [0, 1, 1, 0], [0, 0, 1, 1], [0, 0, 0, 1]], bool)
    assert np.array_equal(allowed_next(rows, "left-to-right"), want)
    assert np.array_equal(allowed_next(torch.as_tensor(rows), "left-to-right").numpy(), want)
    assert allowed_next(rows, "free").all()
    m = Models(7, 3, preset("seairl", suite="fetch", latent_dim=4, posterior_order="left-to-right"))
    torch.manual_seed(1)
    m.norm.fit(torch.randn(100, 7))
    with torch.no_grad():                      # Q prefers the value each row forbids most: the mask must win
        m.posterior.net[-1].bias.copy_(torch.tensor([-5.0, -5.0, -5.0, 5.0]))
    n = 4000
    c_prev = rows[np.arange(n) % 5]
    obs, a_prev = np.zeros((n, 7), np.float32), np.zeros((n, 3), np.float32)
    actor = NumpyActor(m)
    for sample in (False, True):
        c = actor.act(obs, a_prev, c_prev, sample, np.random.default_rng(0))[1]
        assert want[np.arange(n) % 5, c].all()
        assert set(c[np.arange(n) % 5 == 2]) == ({1, 2} if sample else {2})      # after c = 1: stay or advance
        c_t, lq = m.posterior_step(m.norm.features(torch.as_tensor(obs)), torch.as_tensor(a_prev),
                                   torch.as_tensor(c_prev), sample=sample, generator=torch.Generator().manual_seed(0))
        assert want[np.arange(n) % 5, c_t.numpy()].all() and torch.isfinite(lq).all()
    c, lq = actor.act(obs[:5], a_prev[:5], rows, False, np.random.default_rng(0))[1:3]
    c_t, lq_t = m.posterior_step(m.norm.features(torch.as_tensor(obs[:5])), torch.as_tensor(a_prev[:5]),
                                 torch.as_tensor(rows), sample=False)
    assert np.array_equal(c, c_t.numpy()) and np.allclose(lq, lq_t.numpy(), atol=1e-5)
    assert np.array_equal(c, [0, 1, 2, 3, 3])
    with pytest.raises(ConfigError, match="--posterior-order"):
        preset("gail", suite="fetch", posterior_order="left-to-right")
