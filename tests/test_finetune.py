"""Fine-tuning ingredients of issue 12 (config fields, off by default): the WGAN-GP gradient
penalty, the logit L2, the annealed BC term."""
import pytest
import torch

from conftest import tiny_config
from seairl.core import losses as L
from seairl.core.adversarial import transitions
from seairl.training.trainer import Trainer


def test_gradient_penalty_of_a_linear_logit_is_its_slope_minus_one_squared():
    torch.manual_seed(0)
    w = torch.tensor([3.0, -4.0])             # ‖w‖ = 5 everywhere: penalty (5 − 1)² = 16 at any α
    fn = lambda x: x @ w                       # noqa: E731
    xe, xp = torch.randn(7, 2), torch.randn(7, 2)
    assert float(L.gradient_penalty(fn, xe, xp, torch.rand(7, 1)).detach()) == 16.0
    # and it trains fn: its gradient w.r.t. the weights is 2 (‖w‖ − 1) w / ‖w‖ = 1.6 w
    wt = w.clone().requires_grad_(True)
    L.gradient_penalty(lambda x: x @ wt, xe, xp, torch.rand(7, 1)).backward()
    assert torch.allclose(wt.grad, 1.6 * w)
    # a logit whose slope differs along the line: the penalty is the mean over the interpolates
    fq = lambda x: 0.5 * (x ** 2).sum(-1)      # noqa: E731   ∇ = x, ‖∇‖ = ‖x̂‖
    xe, xp, al = torch.tensor([[2.0, 0.0]]), torch.tensor([[0.0, 0.0]]), torch.tensor([[0.25]])
    assert float(L.gradient_penalty(fq, xe, xp, al).detach()) == (0.5 - 1) ** 2


def _trainer(demo_dir, tmp_path, algo="eairl", **kw):
    tr = Trainer(tiny_config(algo, "hopper", demo_dir, tmp_path, **kw), progress=False)
    tr.pretrain()
    return tr


def test_gradient_penalty_flattens_the_reward_between_expert_and_policy(demo_dir, tmp_path):
    """Same data, same seed: with the penalty the reward's input gradient at interpolates is
    closer to norm 1 than without (the loss is minimised on it)."""
    def slope_after(gp):
        tr = _trainer(demo_dir, tmp_path, algo="gail", grad_penalty=gp, disc_updates=60, disc_lr=3e-3)
        b = tr.collect()
        f = b.rows(tr.models)
        stats = tr.discriminator.update(f, tr.expert, tr.iteration)
        x = torch.cat([tr.expert.s[:256], tr.expert.a[:256], tr.models.one_hot(tr.expert.c[:256])], -1).requires_grad_(True)
        fs, A = tr.expert.s.shape[1], tr.act_dim
        out = tr.models.reward(x[:, :fs], x[:, fs:fs + A], x[:, fs + A:]).sum()
        (g,) = torch.autograd.grad(out, x)
        return float(((g.norm(dim=-1) - 1) ** 2).mean()), stats
    without, s0 = slope_after(0.0)
    with_gp, s1 = slope_after(10.0)
    assert "losses/grad_penalty" in s1 and "losses/grad_penalty" not in s0
    assert with_gp < 0.5 * without, (with_gp, without)


def test_bc_term_anneals_and_pulls_the_policy_to_the_demonstrations(demo_dir, tmp_path):
    tr = _trainer(demo_dir, tmp_path, bc_weight=2.0, bc_anneal_iters=10)
    assert tr.bc_weight_now() == 2.0
    tr.iteration = 5
    assert tr.bc_weight_now() == 1.0
    tr.iteration = 12
    assert tr.bc_weight_now() == 0.0
    whole = _trainer(demo_dir, tmp_path, bc_weight=2.0, bc_anneal_iters=-1, steps=8 * 64)   # 8 iterations
    whole.iteration = 2
    assert whole.bc_weight_now() == 1.5

    def expert_nll_after(bc_weight):
        t = _trainer(demo_dir, tmp_path, bc_weight=bc_weight, ppo_epochs=4)
        t.update(t.collect())
        with torch.no_grad():
            return float(-t.models.policy.log_prob(t.expert.a, t.expert.s, t.models.one_hot(t.expert.c)).mean())
    assert expert_nll_after(5.0) < expert_nll_after(0.0) - 0.05


def test_weighted_gradient_penalty_is_the_weighted_mean_over_pairs():
    fq = lambda x: 0.5 * (x ** 2).sum(-1)      # noqa: E731   ∇ = x̂: ‖∇‖ 3 and 1 at these rows (any α)
    x = torch.tensor([[3.0, 0.0], [0.0, 1.0]])
    al = torch.rand(2, 1)
    assert float(L.gradient_penalty(fq, x, x, al).detach()) == (4.0 + 0.0) / 2
    assert float(L.gradient_penalty(fq, x, x, al, weight=torch.tensor([1.0, 3.0])).detach()) == 4.0 * 1 / 4


def test_gradient_penalty_on_the_absorbing_rows_bounds_their_reward(demo_dir, tmp_path, monkeypatch):
    """``grad_penalty_absorbing``: the penalty's policy side takes the absorbing self-loops too (their
    absorbing flag 1, weighted as in the BCE), and the shaped reward at s_a — which D only ever sees
    as policy, so only the penalty bounds it — ends far nearer the living rows' than without."""
    seen = []
    real = L.gradient_penalty

    def spy(fn, x_e, x_p, alpha, target=1.0, weight=None):
        seen.append((x_p.detach().clone(), None if weight is None else weight.clone()))
        return real(fn, x_e, x_p, alpha, target, weight)

    def after(flag):
        tr = _trainer(demo_dir, tmp_path, algo="eairl", grad_penalty=10.0, grad_penalty_absorbing=flag,
                      disc_updates=400, disc_lr=1e-2, rollout_steps=256)
        f = tr.collect().rows(tr.models)
        n_term = int(f["terminal"].sum())
        assert n_term > 0, "the test needs rollouts that terminate (a random Hopper policy falls)"
        seen.clear()
        monkeypatch.setattr(L, "gradient_penalty", spy)
        stats = tr.discriminator.update(f, tr.expert, tr.iteration)
        monkeypatch.setattr(L, "gradient_penalty", real)
        flag_col = tr.expert.s.shape[1] - 1                     # the absorbing flag: the last feature
        x_p, w = seen[-1]
        n_abs = int((x_p[:, flag_col] == 1).sum())
        living = float(tr.reward.r_hat(transitions(f)).mean())
        return n_abs, w, n_term, stats["reward/absorbing_r_hat"], living
    n_off, w_off, _, abs_off, living_off = after(False)
    n_on, w_on, n_term, abs_on, living_on = after(True)
    assert n_off == 0 and w_off is None
    from seairl.core.config import ConfigError, preset
    preset("eairl", suite="hopper", learner="sac", grad_penalty_absorbing=True)        # SAC's penalty 10: accepted
    with pytest.raises(ConfigError, match=r"--grad-penalty-absorbing .* needs --grad-penalty > 0 \(got 0\)"):
        preset("eairl", suite="hopper", grad_penalty_absorbing=True)                   # PPO: no penalty by default
    with pytest.raises(ConfigError, match=r"needs --grad-penalty > 0 \(got 10\) and --absorbing \(got --no-absorbing\)"):
        preset("eairl", suite="hopper", learner="sac", grad_penalty_absorbing=True, absorbing=False)
    assert n_on == n_term and w_on is not None and bool((w_on[-n_on:] >= w_on[0]).all())
    gap_off, gap_on = living_off - abs_off, living_on - abs_on
    assert gap_off > 0 and abs(gap_on) < 0.5 * gap_off, (abs_off, living_off, abs_on, living_on)
