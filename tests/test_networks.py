import torch
from torch.distributions import Normal

from seairl.networks import GaussianPolicy, InverseModel, ObsNormalizer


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
