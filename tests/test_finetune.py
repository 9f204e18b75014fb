"""Fine-tuning ingredients of issue 12 (config fields, off by default): the WGAN-GP gradient
penalty, the logit L2, discriminator replay of earlier rollouts, the annealed BC term."""
import torch

from conftest import tiny_config
from seairl.core import losses as L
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


def test_discriminator_replay_keeps_earlier_rollouts_and_survives_resume(demo_dir, tmp_path):
    cfg = tiny_config("eairl", "hopper", demo_dir, tmp_path, disc_replay=3, steps=4 * 64)
    tr = Trainer(cfg, progress=False)
    tr.train()
    assert len(tr.discriminator.replay) == 2            # the two rollouts before the latest
    assert all(len(o["s"]) == 64 for o in tr.discriminator.replay)
    tr2 = Trainer.resume(tmp_path / cfg.session, progress=False, steps=5 * 64)
    assert len(tr2.discriminator.replay) == 2
    assert torch.equal(tr2.discriminator.replay[0]["s"], tr.discriminator.replay[0]["s"])
    tr2.train()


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
