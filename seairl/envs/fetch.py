"""FetchPickAndPlace-v4 (gymnasium-robotics), dict observation flattened; metric: success."""
from __future__ import annotations

import gymnasium as gym
import numpy as np

from .base import SeededOnce

# Flattened observation layout: observation(25) | achieved_goal(3) | desired_goal(3).
# observation = grip_pos(0:3) object_pos(3:6) object_rel_pos(6:9) gripper_state(9:11)
#               object_rot(11:14) object_velp(14:17) object_velr(17:20) grip_velp(20:23)
#               gripper_vel(23:25)
OBS_DIM = 31
GOAL_SLICE = slice(28, 31)


class FetchEnv(SeededOnce):
    def __init__(self, suite, scenarios, seed: int):
        import gymnasium_robotics
        gym.register_envs(gymnasium_robotics)
        env = gym.make("FetchPickAndPlace-v4", max_episode_steps=suite.episode_length)
        super().__init__(env, seed)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)

    @staticmethod
    def flatten(obs: dict) -> np.ndarray:
        return np.concatenate([obs["observation"], obs["achieved_goal"],
                               obs["desired_goal"]]).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        obs, info = self._reset_inner(seed, options)
        info["scenario"] = 0
        info["success"] = float(info.get("is_success", 0.0))
        return self.flatten(obs), info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        info["scenario"] = 0
        info["success"] = float(info.get("is_success", 0.0))
        return self.flatten(obs), float(r), term, trunc, info
