"""Hopper-v5 and Walker2d-v5 (gymnasium MuJoCo), metric: episode return."""
from __future__ import annotations

import gymnasium as gym
import numpy as np

from .base import SeededOnce

ENV_IDS = {"hopper": "Hopper-v5", "walker": "Walker2d-v5"}


class LocomotionEnv(SeededOnce):
    """Float32 observations, ``info['scenario'] = 0``, fixed time limit of the suite."""

    def __init__(self, suite, scenarios, seed: int):
        env = gym.make(ENV_IDS[suite.name], max_episode_steps=suite.episode_length,
                       terminate_when_unhealthy=suite.early_termination)
        super().__init__(env, seed)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, env.observation_space.shape,
                                                np.float32)

    def reset(self, *, seed=None, options=None):
        obs, info = self._reset_inner(seed, options)
        info["scenario"] = 0
        return obs.astype(np.float32), info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        info["scenario"] = 0
        return obs.astype(np.float32), float(r), term, trunc, info
