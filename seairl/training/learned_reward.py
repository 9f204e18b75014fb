"""The public wrapper that serves a session's learned reward to any RL library.

>>> env = LearnedReward.from_session("sessions/seairl-ml5-s0", env=get_suite("ml5").make_env(transfer=True))

The wrapper replaces the environment's reward with the session's
:meth:`seairl.core.reward.Reward.policy_reward` (with the session's σ at the checkpoint), running
the session's frozen posterior Q for c. Any RL library can train on it (stable-baselines3,
cleanrl, ...). With ``append_latent=True`` (default) the one-hot c_t the posterior inferred is
appended to the observation, so a c-conditioned policy can use it. The environment's own reward
stays in ``info["env_reward"]``, the unscaled r̂ in ``info["r_hat"]``.

Termination: the session modelled it with an absorbing state, so the terminal step's reward
includes the absorbing tail γ · V(s_a) (:func:`seairl.core.losses.learner_reward`); a library that stops
bootstrapping at ``terminated`` then sees exactly the return the trainer saw.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from ..core.reward import Reward, Transitions
from ..core.rollout import RolloutStepper
from ..io.sessions import load_models


class LearnedReward(gym.Wrapper):
    """Replace the reward with a session's :meth:`Reward.policy_reward` and expose the posterior's c."""

    def __init__(self, env: gym.Env, reward: Reward, append_latent: bool = True, sample_latent: bool = False):
        super().__init__(env)
        if not isinstance(reward, Reward):
            raise TypeError(f"LearnedReward takes a seairl.core.reward.Reward (Reward.from_checkpoint(*load_models(...))), "
                            f"not {type(reward).__name__}")
        self.reward = reward
        self.models = models = reward.models
        self.append_latent = append_latent and models.latent_dim > 0
        self.sample_latent = sample_latent
        K = models.latent_dim
        if self.append_latent:
            low = np.concatenate([env.observation_space.low, np.zeros(K, np.float32)])
            high = np.concatenate([env.observation_space.high, np.ones(K, np.float32)])
            self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._s = None
        # the c ~ Q half of the rollout step (the policy acting on this env is the caller's)
        self._stepper = RolloutStepper(models, 1, sample_c=sample_latent, sample_a=False)

    @classmethod
    def from_session(cls, session_dir, env: gym.Env | None = None, checkpoint=None, **kw) -> "LearnedReward":
        """Build from ``sessions/<name>`` at ``checkpoint`` (a file under its checkpoints/, or "imitation":
        :func:`seairl.io.sessions.imitation_checkpoint`; default: the latest); ``env`` defaults to the session's
        suite and scenarios."""
        models, cfg, st = load_models(session_dir, checkpoint)
        if env is None:
            from ..envs import session_suite
            env = session_suite(cfg).make_env(cfg.scenarios or None)
        return cls(env, Reward.from_checkpoint(models, cfg, st), **kw)

    def _feat(self, obs, absorbing=False):
        t = torch.as_tensor(np.asarray(obs, np.float32))[None]
        return self.models.norm.features(t, torch.tensor([float(absorbing)]))

    def _infer(self, s):
        st = self._stepper.latent(s)
        return st.c, st.log_q

    def _obs(self, obs):
        if not self.append_latent:
            return obs
        return np.concatenate([obs, self.models.one_hot(self._c)[0].numpy()]).astype(np.float32)

    @property
    def latent(self) -> int:
        """The sub-task c_t the posterior assigned to the current observation."""
        return int(self._c[0])

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self._stepper.reset()              # a_{t-1} = 0, c_{t-1} = 0
        self._s = self._feat(obs)
        self._c, self._lq = self._infer(self._s)
        info["latent"] = self.latent
        return self._obs(obs), info

    @torch.no_grad()
    def step(self, action):
        m = self.models
        obs, env_r, term, trunc, info = self.env.step(action)
        a = torch.as_tensor(np.asarray(action, np.float32))[None]
        absorbing = bool(term) and m.cfg.absorbing
        s_next = self._feat(obs, absorbing)
        c1h = m.one_hot(self._c)
        self._stepper.advance(a, c1h)
        c_next, lq_next = self._infer(self._feat(obs))
        cn1h = c1h if absorbing else m.one_hot(c_next)
        b = Transitions(self._s, a, c1h, s_next, cn1h, terminal=torch.tensor([float(term)]), log_q=self._lq)
        r_hat = self.reward.r_hat(b)
        r = self.reward.policy_reward(b, r_hat=r_hat)
        info["env_reward"] = env_r
        info["r_hat"] = float(r_hat[0])
        self._s, self._c, self._lq = self._feat(obs), c_next, lq_next
        info["latent"] = self.latent
        return self._obs(obs), float(r[0]), term, trunc, info
