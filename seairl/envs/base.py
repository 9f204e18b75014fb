"""One interface over the paper's five benchmark suites.

A :class:`Suite` names its scenarios, the metric it reports (``return`` for
locomotion, ``success`` for manipulation), its episode length and observation
options, and builds single or vectorized gymnasium environments.

Every environment built here:

* has a flat ``float32`` Box observation (Fetch's dict observation is
  concatenated ``observation | achieved_goal | desired_goal``);
* puts ``info["scenario"]`` (index into :attr:`Suite.all_scenarios`) and, for
  manipulation suites, ``info["success"]`` (0/1 at this step) into every info;
* is truncated at :attr:`Suite.episode_length` steps.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Literal, Sequence

import gymnasium as gym
import numpy as np


class UnknownNameError(ValueError):
    """An unknown suite or scenario name; the message lists the valid ones."""


@dataclass(frozen=True)
class Suite:
    """A benchmark suite of the paper (§V) and the one place for its options.

    Attributes:
        name: the suite's short name (``hopper``, ``walker``, ``fetch``, ``mt10``, ``ml5``).
        scenarios: the scenarios demonstrations and training use.
        transfer_scenarios: ML5 only: the scenarios of the transfer phase (no demonstrations).
        metric: ``"return"`` (locomotion) or ``"success"`` (manipulation).
        episode_length: fixed horizon; environments truncate here.
        append_task_id: append a one-hot scenario id to the observation (default off:
            the paper learns without task labels).
        early_termination: whether episodes may end before the horizon (Hopper and
            Walker2d fall). Imitation training keeps it and models termination with an
            absorbing state (see :mod:`seairl.training.trainer`); ``False`` turns every episode
            into a fixed horizon instead.
    """

    name: str
    scenarios: tuple[str, ...]
    metric: Literal["return", "success"]
    episode_length: int
    builder: Callable[..., gym.Env] = field(repr=False, compare=False)
    transfer_scenarios: tuple[str, ...] = ()
    append_task_id: bool = False
    early_termination: bool = True

    @property
    def all_scenarios(self) -> tuple[str, ...]:
        """Train scenarios followed by transfer scenarios; ``info['scenario']`` indexes this."""
        return self.scenarios + self.transfer_scenarios

    def scenario_index(self, scenario: str) -> int:
        if scenario not in self.all_scenarios:
            raise UnknownNameError(
                f"unknown scenario {scenario!r} for suite {self.name!r}; "
                f"valid: {', '.join(self.all_scenarios)}")
        return self.all_scenarios.index(scenario)

    def resolve_scenarios(self, scenarios: Sequence[str] | str | None = None,
                          transfer: bool = False) -> tuple[str, ...]:
        """Validate scenario names; ``None`` means all train (or transfer) scenarios."""
        if scenarios is None:
            chosen = self.transfer_scenarios if transfer else self.scenarios
            if transfer and not chosen:
                raise UnknownNameError(f"suite {self.name!r} has no transfer scenarios "
                                       f"(only ml5 has)")
            return chosen
        if isinstance(scenarios, str):
            scenarios = (scenarios,)
        for s in scenarios:
            self.scenario_index(s)
        return tuple(scenarios)

    def make_env(self, scenarios: Sequence[str] | str | None = None, seed: int = 0,
                 transfer: bool = False) -> gym.Env:
        """One environment. With several scenarios, each reset draws one uniformly."""
        names = self.resolve_scenarios(scenarios, transfer)
        env = self.builder(suite=self, scenarios=names, seed=seed)
        if not self.early_termination:
            env = NoEarlyTermination(env)
        if self.append_task_id:
            env = TaskIdObservation(env, len(self.all_scenarios))
        return env

    def make_vec(self, num_envs: int, scenarios: Sequence[str] | str | None = None,
                 seed: int = 0, transfer: bool = False,
                 mode: Literal["sync", "async"] = "sync",
                 autoreset: str = "SameStep") -> gym.vector.VectorEnv:
        """``num_envs`` environments in gymnasium's vector API (sync or async workers).

        Sub-environment ``i`` is seeded ``seed + i``. Autoreset defaults to
        same-step: a step that ends an episode returns the next episode's first
        observation, and the real last observation is in ``info["final_obs"]``
        (what imitation needs for s').
        """
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        names = self.resolve_scenarios(scenarios, transfer)
        fns = [_EnvFn(self, names, seed + i) for i in range(num_envs)]
        if mode == "sync":
            return gym.vector.SyncVectorEnv(fns, autoreset_mode=autoreset)
        if mode == "async":
            return gym.vector.AsyncVectorEnv(fns, context="spawn", autoreset_mode=autoreset)
        raise ValueError(f"mode must be 'sync' or 'async', got {mode!r}")

    def with_options(self, **changes) -> "Suite":
        import dataclasses
        return dataclasses.replace(self, **changes)


class _EnvFn:
    """Picklable environment constructor for AsyncVectorEnv."""

    def __init__(self, suite: Suite, scenarios: tuple[str, ...], seed: int):
        self.suite, self.scenarios, self.seed = suite, scenarios, seed

    def __call__(self) -> gym.Env:
        return self.suite.make_env(self.scenarios, seed=self.seed)


class SeededOnce(gym.Wrapper):
    """A wrapper whose first ``reset()`` without a seed uses the ``seed`` it was built with; later
    unseeded resets continue the environment's own random stream (gymnasium's convention)."""

    def __init__(self, env: gym.Env, seed: int):
        super().__init__(env)
        self._seed, self._seeded = seed, False

    def _reset_inner(self, seed=None, options=None):
        """The wrapped env's ``reset`` with the build seed on the first unseeded call: (obs, info)."""
        if seed is None and not self._seeded:
            seed = self._seed
        self._seeded = True
        return self.env.reset(seed=seed, options=options)


class NoEarlyTermination(gym.Wrapper):
    """Fixed horizon: ``terminated`` is never reported; the time limit still truncates."""

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return obs, r, False, trunc, info


class TaskIdObservation(gym.ObservationWrapper):
    """Append a one-hot of ``info['scenario']`` to the observation (off by default)."""

    def __init__(self, env: gym.Env, num_scenarios: int):
        super().__init__(env)
        self.num_scenarios = num_scenarios
        low = np.concatenate([env.observation_space.low, np.zeros(num_scenarios, np.float32)])
        high = np.concatenate([env.observation_space.high, np.ones(num_scenarios, np.float32)])
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._scenario = 0

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self._scenario = info["scenario"]
        return self.observation(obs), info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        self._scenario = info["scenario"]
        return self.observation(obs), r, term, trunc, info

    def observation(self, obs):
        one_hot = np.zeros(self.num_scenarios, np.float32)
        one_hot[self._scenario] = 1.0
        return np.concatenate([obs, one_hot]).astype(np.float32)
