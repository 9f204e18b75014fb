"""The learned reward as a reusable part: a gymnasium wrapper built from a session.

>>> env = LearnedReward.from_session("sessions/seairl-ml5-s0", env=get_suite("ml5").make_env(transfer=True))

The wrapper replaces the environment's reward with the session's r̂ (Eq. 13; computed by
:meth:`seairl.models.Models.policy_reward`, the same function the trainer's PPO uses),
running the session's frozen posterior Q for c. Any RL library can train on it
(stable-baselines3, cleanrl, ...). With ``append_latent=True`` (default) the one-hot
c_t the posterior inferred is appended to the observation, so a c-conditioned policy
can use it. The environment's own reward stays in ``info["env_reward"]``.

Termination: the session modelled it with an absorbing state, so the terminal step's
reward includes the absorbing tail γ · r̂(s_a)/(1 − γ); a library that stops
bootstrapping at ``terminated`` then sees exactly the return the trainer saw.
"""
from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch


def load_models(session_dir: str | Path, checkpoint: str | Path | None = None):
    """The session's networks from ``checkpoint`` (default: its latest), frozen, eval mode."""
    from .models import Models
    from .sessions import SessionError, list_checkpoints, load_checkpoint, read_config

    session_dir = Path(session_dir)
    cfg = read_config(session_dir)
    if checkpoint is None:
        ckpts = list_checkpoints(session_dir)
        if not ckpts:
            raise SessionError(f"session {session_dir} has no checkpoints")
        checkpoint = ckpts[-1]
    checkpoint = Path(checkpoint)
    if not checkpoint.is_absolute() and not checkpoint.exists():
        checkpoint = session_dir / "checkpoints" / checkpoint
    st = load_checkpoint(checkpoint)
    sd = st["models"]
    obs_dim = sd["norm.mean"].shape[0]
    act_dim = sd["policy.log_std"].shape[0]
    models = Models(obs_dim, act_dim, cfg)
    models.load_state_dict(sd)
    models.requires_grad_(False)
    models.eval()
    return models, cfg, st


class LearnedReward(gym.Wrapper):
    """Replace the reward with a session's learned r̂ and expose the posterior's c."""

    def __init__(self, env: gym.Env, models, append_latent: bool = True, sample_latent: bool = False):
        super().__init__(env)
        self.models = models
        self.append_latent = append_latent and models.latent_dim > 0
        self.sample_latent = sample_latent
        K = models.latent_dim
        if self.append_latent:
            low = np.concatenate([env.observation_space.low, np.zeros(K, np.float32)])
            high = np.concatenate([env.observation_space.high, np.ones(K, np.float32)])
            self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._s = None

    @classmethod
    def from_session(cls, session_dir, env: gym.Env | None = None, checkpoint=None, **kw) -> "LearnedReward":
        """Build from ``sessions/<name>``; ``env`` defaults to the session's suite and scenarios."""
        models, cfg, _ = load_models(session_dir, checkpoint)
        if env is None:
            from .envs import get_suite
            env = get_suite(cfg.suite).make_env(cfg.scenarios or None)
        return cls(env, models, **kw)

    def _feat(self, obs, absorbing=False):
        t = torch.as_tensor(np.asarray(obs, np.float32))[None]
        return self.models.norm.features(t, torch.tensor([float(absorbing)]))

    def _infer(self, s):
        c, lq = self.models.posterior_step(s, self._a_prev, self._c_prev, self.sample_latent)
        return c, lq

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
        m = self.models
        self._a_prev = torch.zeros(1, m.act_dim)
        self._c_prev = torch.zeros(1, m.latent_dim)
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
        self._a_prev, self._c_prev = a, c1h
        c_next, lq_next = self._infer(self._feat(obs))
        cn1h = c1h if absorbing else m.one_hot(c_next)
        done = torch.tensor([float(term and not m.cfg.absorbing)])
        r = m.policy_reward(self._s, a, c1h, s_next, cn1h, self._lq, done)
        if absorbing:
            r = r + m.cfg.gamma * m.absorbing_value(c1h)
        info["env_reward"] = env_r
        self._s, self._c, self._lq = self._feat(obs), c_next, lq_next
        info["latent"] = self.latent
        return self._obs(obs), float(r[0]), term, trunc, info
