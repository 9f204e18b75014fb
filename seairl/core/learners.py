"""The learner factory: the one module that knows which learners exist (``--learner``).

Every learner — :class:`seairl.core.ppo.PPO` (the paper's, on-policy) and :class:`seairl.core.sac.SAC`
(off-policy, DAC-style) — implements :class:`Learner`, and every caller (the trainer, the transfer phase,
the benchmarks) goes through that interface: no caller asks which learner it holds. What differs between
them is answered by the learner: which rows the reward nets and the policy learn from
(:meth:`Learner.reward_rows`, :meth:`Learner.policy_rows`: the rollout itself, or replayed transitions),
whether it is ready to update, whether it keeps a replay buffer beside its checkpoints, and whether its
π is tanh-squashed.
"""
from __future__ import annotations

from typing import Callable, ClassVar, Protocol

import torch

from .config import check_learner
from .ppo import PPO
from .sac import SAC

LEARNERS: dict[str, type] = {"ppo": PPO, "sac": SAC}
"""``--learner`` name → class."""
DEFAULT_LEARNER = "ppo"


class Learner(Protocol):
    """What the trainer's loop (Alg. 1) and the transfer phase call, for every learner::

        learner.observe(rows)                      # a rollout's flat rows (Batch.rows)
        if learner.ready:
            D = learner.reward_rows(rows, log_pi)  # Ω, Φ, r_ξ learn on these
            P = learner.policy_rows(rows)          # r_learn = Reward.policy_reward(P)
            out = learner.update(P, r_learn, extra_loss)
    """
    title: ClassVar[str]            # how a report names it
    squash: ClassVar[bool]          # π is tanh-squashed (acts in [−1, 1])
    keeps_replay: ClassVar[bool]    # :meth:`replay_state` is written beside every checkpoint
    policy: torch.nn.Module

    @property
    def rollout_steps(self) -> int: ...          # steps per environment collected before each update round
    @property
    def ready(self) -> bool: ...                 # enough experience to update
    @property
    def state_value(self) -> torch.nn.Module | None: ...   # V(s, c) the rollout evaluates (PPO), or None
    def load_start(self, st: dict, **kw) -> None: ...     # what a transfer run keeps of a session checkpoint
    def observe(self, rows: dict) -> None: ...
    def stats(self) -> dict: ...                 # the learner's own metrics of the moment (e.g. the buffer size)
    def reward_rows(self, rows: dict, log_pi: bool = True) -> dict: ...
    def policy_rows(self, rows: dict) -> dict: ...
    def update(self, rows: dict, reward: torch.Tensor,
               extra_loss: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None
               ) -> dict: ...                   # losses/policy, losses/value, losses/entropy (+ its own)
    def state_dict(self) -> dict: ...
    def load_state_dict(self, st: dict) -> None: ...
    def replay_state(self, iteration: int) -> dict | None: ...
    def load_replay_state(self, st: dict) -> None: ...
    def clear_replay(self) -> None: ...             # an empty buffer (a resume with --fresh-buffer)


def learner_class(name: str) -> type:
    """The class behind ``--learner name`` (a ConfigError naming --learner otherwise)."""
    return LEARNERS[check_learner(name)]


def make_learner(name: str, cfg, models, generator: torch.Generator, *, policy=None, value=None,
                 action_box: Callable[[], tuple] | None = None, buffer_keys: dict | None = None) -> Learner:
    """The ``name`` learner on ``policy`` (default: the session's π, ``models.policy``): PPO with V = ``value``
    (default ``models.value``), SAC with its twin critics and replay buffer (``buffer_keys``; ``action_box()``,
    the environment's (low, high), is checked first)."""
    return learner_class(name).build(cfg, models, models.policy if policy is None else policy, generator,
                                     value=value, action_box=action_box, buffer_keys=buffer_keys)


def learner_suffix(name: str) -> str:
    """A folder or tag's tail for a learner: nothing for the default (PPO), ``-<name>`` otherwise."""
    learner_class(name)
    return "" if name == DEFAULT_LEARNER else f"-{name}"
