"""The rollout step written once (seairl.core.rollout): the recurrent state (a_{t-1}, c_{t-1}), its reset
at episode ends, the real s' at the end of an episode, and the backends agreeing."""
import gymnasium as gym
import numpy as np
import torch

from seairl.core.rollout import RolloutStepper, step_envs


def _models(K=3, obs_dim=7, act_dim=3):
    from seairl.core.config import preset
    from seairl.core.models import Models
    cfg = preset("seairl" if K else "gail", suite="hopper")
    torch.manual_seed(0)
    m = Models(obs_dim, act_dim, cfg)
    m.norm.fit(torch.randn(100, obs_dim) * 2 + 1)
    return m


def test_stepper_feeds_back_a_and_c_and_resets_them_where_an_episode_ended():
    m = _models()
    st = RolloutStepper(m, 2, sample_c=False, sample_a=False)
    obs = np.random.default_rng(0).normal(size=(3, 2, 7)).astype(np.float32)
    s0 = st.act(obs[0])
    # the first step reads a_{t-1} = 0, c_{t-1} = 0; later steps read the previous step's a and c
    c, _ = m.posterior_step(m.norm.features(torch.as_tensor(obs[0])), torch.zeros(2, 3), torch.zeros(2, 3), False)
    assert torch.equal(s0.c, c)
    assert torch.allclose(s0.a, m.policy.dist(s0.s, s0.c1h).mean)
    st.advance(s0.a, s0.c1h, done=np.array([True, False]))
    assert torch.all(st.a_prev[0] == 0) and torch.all(st.c_prev[0] == 0)      # env 0 started again
    assert torch.equal(st.a_prev[1], s0.a[1]) and torch.equal(st.c_prev[1], s0.c1h[1])
    s1 = st.act(obs[1])
    s_feat = m.norm.features(torch.as_tensor(obs[1]))
    want, _ = m.posterior_step(s_feat, st.a_prev, st.c_prev, False)
    assert torch.equal(s1.c, want)
    # rows: a subset acts and advances; the others keep their state
    prev1 = st.a_prev[1].clone()
    st.advance(s1.a[:1], s1.c1h[:1], rows=np.array([0]))
    assert torch.equal(st.a_prev[0], s1.a[0]) and torch.equal(st.a_prev[1], prev1)


@torch.no_grad()
def test_fast_numpy_path_matches_the_torch_modules():
    """With the same a_{t-1}, c_{t-1}: the numpy snapshot's c (argmax), log Q, and log π of its own
    sampled action agree with the torch networks."""
    m = _models()
    fast = RolloutStepper(m, 4, sample_c=False, sample_a=True, fast=True, rng=np.random.default_rng(0))
    obs = np.random.default_rng(1).normal(size=(4, 7)).astype(np.float32)
    for _ in range(3):
        step = fast.act(obs)
        s = m.norm.features(torch.as_tensor(obs))
        c, lq = m.posterior_step(s, torch.as_tensor(fast.a_prev), torch.as_tensor(fast.c_prev), False)
        assert np.array_equal(step.c, c.numpy())
        np.testing.assert_allclose(step.log_q, lq.numpy(), rtol=1e-5, atol=1e-6)
        c1h = m.one_hot(c)
        lp = m.policy.log_prob(torch.as_tensor(step.a), s, c1h)
        np.testing.assert_allclose(step.logp, lp.numpy(), rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(step.value, m.value(s, c1h).numpy(), rtol=1e-4, atol=1e-5)
        fast.advance(step.a, step.c1h, done=np.array([False, True, False, False]))
        assert not fast.c_prev[1].any() and fast.c_prev[0].any()


def test_step_envs_returns_the_real_next_state_where_an_episode_ended():
    envs = gym.vector.SyncVectorEnv([lambda: gym.wrappers.TimeLimit(gym.make("Pendulum-v1"), 2)] * 2,
                                    autoreset_mode="SameStep")
    envs.reset(seed=0)
    e = step_envs(envs, np.zeros((2, 1), np.float32))
    assert not e.done.any() and e.real_next is e.obs
    e = step_envs(envs, np.full((2, 1), 5.0, np.float32))        # clipped to the action space (±2)
    assert e.truncated.all() and e.done.all()
    np.testing.assert_array_equal(e.real_next, np.stack(e.info["final_obs"]))
    assert not np.allclose(e.real_next, e.obs)                    # obs already starts the next episode
    envs.close()
