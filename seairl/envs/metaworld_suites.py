"""Meta-World MT10 and our ML5 (docs/guide.md (suites)); metric: success.

Each scenario is a Meta-World v3 task with the goal observable (39-d observation)
and object/goal positions drawn afresh at every reset from the task's own
random-reset space, seeded per environment (so demonstrations and evaluation
come from the same distribution but never share positions unless seeds collide).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np

MT10 = ("reach-v3", "push-v3", "pick-place-v3", "door-open-v3", "drawer-open-v3",
        "drawer-close-v3", "button-press-topdown-v3", "peg-insert-side-v3",
        "window-open-v3", "window-close-v3")

# ML5 is our reading of the paper's Fig. 7b / Fig. 8 (see docs/guide.md): five train
# scenarios, each paired with a transfer scenario that recombines its sub-tasks.
ML5_PAIRS = (("door-unlock-v3", "door-lock-v3"),
             ("button-press-topdown-v3", "button-press-v3"),
             ("drawer-close-v3", "drawer-open-v3"),
             ("window-close-v3", "window-open-v3"),
             ("faucet-close-v3", "faucet-open-v3"))
ML5_TRAIN = tuple(a for a, _ in ML5_PAIRS)
ML5_TRANSFER = tuple(b for _, b in ML5_PAIRS)


def make_task_env(task: str, seed: int, episode_length: int):
    """A raw Meta-World v3 env with goal observable and unfrozen, seeded random resets."""
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE as ENVS

    env = ENVS[f"{task}-goal-observable"](seed=seed)
    env._freeze_rand_vec = False
    env.seeded_rand_vec = True
    env.max_path_length = episode_length
    return env


class MetaWorldEnv(gym.Env):
    """One or several Meta-World scenarios; each reset draws a scenario, then positions."""

    metadata = {"render_modes": []}

    def __init__(self, suite, scenarios, seed: int):
        self.suite = suite
        self.names = tuple(scenarios)
        self.indices = [suite.all_scenarios.index(s) for s in self.names]
        self.episode_length = suite.episode_length
        self._envs: dict[str, object] = {}
        self.np_random = np.random.default_rng(seed)
        self._base_seed = seed
        self.current = self._env(self.names[0])
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (39,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
        self._t = 0
        self._k = 0

    def _env(self, name: str):
        if name not in self._envs:
            self._envs[name] = make_task_env(name, self._base_seed * 1000 + len(self._envs),
                                             self.episode_length)
        return self._envs[name]

    def prebuild(self) -> None:
        """Construct every scenario's simulator now instead of at its first reset."""
        for name in self.names:
            self._env(name)

    @property
    def unwrapped_task_env(self):
        """The raw Meta-World env of the current scenario (MuJoCo model/data for viewers)."""
        return self.current

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
            for i, e in enumerate(self._envs.values()):
                e.seed(seed * 1000 + i)
        self._k = int(self.np_random.integers(len(self.names)))
        self.current = self._env(self.names[self._k])
        obs, info = self.current.reset()
        self._t = 0
        return obs.astype(np.float32), {"scenario": self.indices[self._k], "success": 0.0}

    def step(self, action):
        obs, r, term, trunc, info = self.current.step(np.asarray(action, np.float32))
        self._t += 1
        trunc = bool(trunc) or self._t >= self.episode_length
        out = {"scenario": self.indices[self._k], "success": float(info.get("success", 0.0))}
        return obs.astype(np.float32), float(r), bool(term), trunc, out
