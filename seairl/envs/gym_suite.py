"""Any Gymnasium continuous-control task as a suite: ``get_suite("gym:<EnvId>")``.

``gym:HalfCheetah-v5``, ``gym:Ant-v5``, ``gym:Swimmer-v5``, ``gym:Pendulum-v1``, … — every
registered id whose action space is a 1-D :class:`~gymnasium.spaces.Box` and whose observation
is a flat Box, or a goal dict ``observation | achieved_goal | desired_goal`` (gymnasium-robotics'
``FetchReach-v4``…), flattened in that order as the fetch suite is (``info["is_success"]`` becomes
``info["success"]``). The suite has one scenario (the id), metric = episode return, and the episode
length of the id's own ``TimeLimit`` (``max_episode_steps`` in its spec). Episodes that end
early (``terminated``: Ant, Hopper-like tasks falling) are kept and modelled with the absorbing
state exactly as the built-in Hopper suite is (:mod:`seairl.training.trainer`). There is no built-in
expert: bring demonstrations (``seairl demos --suite gym:<EnvId> --from-sb3 model.zip ...`` or a
Minari dataset, see :mod:`seairl.data.minari_io`). Environments with a MuJoCo model (the
``gymnasium[mujoco]`` tasks) are drawn by the viewer and the Rerun recording through it; the
trail follows the root body (``torso`` where there is one).
"""
from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np

from .base import SeededOnce, Suite, UnknownNameError

PREFIX = "gym:"
LIST_HINT = 'list the registered ids with `python -c "import gymnasium; gymnasium.pprint_registry()"`'


def _register_plugins() -> None:
    """Ids of gymnasium-robotics (Fetch…, AntMaze…) are registered when it is imported."""
    try:
        import gymnasium_robotics
        gym.register_envs(gymnasium_robotics)
    except Exception:       # optional: a failing plugin must not hide the user's own error
        pass


def _spec(env_id: str):
    try:
        return gym.spec(env_id)
    except gym.error.Error:
        _register_plugins()
    try:
        return gym.spec(env_id)
    except gym.error.Error as e:
        raise UnknownNameError(f"--suite gym:{env_id}: {env_id!r} is not a registered Gymnasium id ({e}); "
                               f"{LIST_HINT}") from e


GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")


def _is_goal_dict(space) -> bool:
    return (isinstance(space, gym.spaces.Dict) and set(space.spaces) == set(GOAL_KEYS)
            and all(isinstance(space[k], gym.spaces.Box) and len(space[k].shape) == 1 for k in GOAL_KEYS))


def check_spaces(env_id: str, obs_space, act_space) -> None:
    """A seairl suite needs a flat Box (or goal-dict) observation and a 1-D Box (continuous) action."""
    if not isinstance(act_space, gym.spaces.Box) or len(act_space.shape) != 1:
        raise UnknownNameError(f"--suite gym:{env_id}: its action space is {act_space}; seairl needs a "
                               f"continuous-control task (a 1-D Box action space)")
    if _is_goal_dict(obs_space):
        return
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise UnknownNameError(f"--suite gym:{env_id}: its observation space is {obs_space}; seairl needs "
                               f"a flat (1-D Box) observation, not images or dicts")


@functools.lru_cache(maxsize=64)
def gym_suite(env_id: str) -> Suite:
    """The suite of the Gymnasium id ``env_id`` (validated; built once per process)."""
    if not env_id:
        raise UnknownNameError(f"--suite gym: needs an id, e.g. gym:HalfCheetah-v5; {LIST_HINT}")
    spec = _spec(env_id)
    if spec.max_episode_steps is None:
        raise UnknownNameError(f"--suite gym:{env_id}: its spec has no time limit (max_episode_steps is "
                               f"None); seairl needs the episode length of a TimeLimit")
    env = gym.make(env_id)
    try:
        check_spaces(env_id, env.observation_space, env.action_space)
    finally:
        env.close()
    return Suite(PREFIX + env_id, (env_id,), "return", int(spec.max_episode_steps), GymEnv)


def gym_id(suite_name: str) -> str | None:
    """``HalfCheetah-v5`` for ``gym:HalfCheetah-v5``; None for the built-in suites."""
    return suite_name[len(PREFIX):] if suite_name.startswith(PREFIX) else None


class GymEnv(SeededOnce):
    """Float32 observations, ``info['scenario'] = 0``, the suite's time limit.

    With ``early_termination=False`` the task is asked not to terminate where it has MuJoCo's
    ``terminate_when_unhealthy`` switch (and :class:`~seairl.envs.base.NoEarlyTermination` hides
    the flag in any case)."""

    def __init__(self, suite, scenarios, seed: int):
        env_id = scenarios[0]
        kw = dict(max_episode_steps=suite.episode_length)
        _spec(env_id)           # registers plugin ids in a fresh (e.g. AsyncVectorEnv worker) process
        env = None
        if not suite.early_termination:
            try:
                env = gym.make(env_id, terminate_when_unhealthy=False, **kw)
            except TypeError:
                env = None
        env = env or gym.make(env_id, **kw)
        super().__init__(env, seed)
        self._goal = _is_goal_dict(env.observation_space)
        dim = sum(env.observation_space[k].shape[0] for k in GOAL_KEYS) if self._goal else \
            env.observation_space.shape[0]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)

    def reset(self, *, seed=None, options=None):
        obs, info = self._reset_inner(seed, options)
        return self._obs(obs), self._info(info)

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return self._obs(obs), float(r), term, trunc, self._info(info)

    def _obs(self, obs) -> np.ndarray:
        if self._goal:
            obs = np.concatenate([obs[k] for k in GOAL_KEYS])
        return np.asarray(obs, dtype=np.float32)

    def _info(self, info: dict) -> dict:
        info["scenario"] = 0
        if "is_success" in info:
            info["success"] = float(info["is_success"])
        return info

    def trail_point(self) -> np.ndarray | None:
        """World position of the root body (``torso`` if named so); None without a MuJoCo model."""
        u = self.env.unwrapped
        model, data = getattr(u, "model", None), getattr(u, "data", None)
        if model is None or data is None or not hasattr(data, "xpos"):
            return None
        import mujoco
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        return np.array(data.xpos[bid if bid >= 0 else min(1, model.nbody - 1)])
