"""The paper's five benchmark suites behind one interface (see :mod:`seairl.envs.base`),
and any Gymnasium continuous-control task as ``gym:<EnvId>`` (:mod:`seairl.envs.gym_suite`).

>>> from seairl.envs import get_suite
>>> suite = get_suite("mt10")
>>> envs = suite.make_vec(2)              # each reset draws one of the 10 scenarios
>>> env = suite.make_env("push-v3", seed=3)
>>> get_suite("gym:HalfCheetah-v5").episode_length
1000
"""
from __future__ import annotations

from .base import Suite, TaskIdObservation, UnknownNameError
from .fetch import FetchEnv
from .gym_suite import LIST_HINT, PREFIX as GYM_PREFIX, gym_id, gym_suite
from .locomotion import LocomotionEnv
from .metaworld_suites import ML5_TRAIN, ML5_TRANSFER, MT10, MetaWorldEnv

SUITES: dict[str, Suite] = {
    "hopper": Suite("hopper", ("hopper",), "return", 1000, LocomotionEnv),
    "walker": Suite("walker", ("walker",), "return", 1000, LocomotionEnv),
    "fetch": Suite("fetch", ("pick-and-place",), "success", 50, FetchEnv),
    # Meta-World's own horizon is 500; every scripted expert finishes well inside
    # 200 steps (measured, see docs/guide.md), and a shorter horizon keeps training cheap.
    "mt10": Suite("mt10", MT10, "success", 200, MetaWorldEnv),
    "ml5": Suite("ml5", ML5_TRAIN, "success", 200, MetaWorldEnv, transfer_scenarios=ML5_TRANSFER),
}


def get_suite(name: str, **options) -> Suite:
    """The suite called ``name`` (one of :data:`SUITES` or ``gym:<EnvId>``); keyword options
    (e.g. ``append_task_id=True``) override its defaults; ``episode_length=0`` keeps the suite's own horizon
    (what ``--episode-length 0`` means to `seairl train` and `seairl demos`)."""
    if options.get("episode_length") == 0:
        del options["episode_length"]
    if isinstance(name, str) and name.startswith(GYM_PREFIX):
        suite = gym_suite(name[len(GYM_PREFIX):])
    elif name not in SUITES:
        raise UnknownNameError(f"unknown suite {name!r}; valid: {', '.join(SUITES)}, or gym:<EnvId> for any "
                               f"Gymnasium continuous-control task (e.g. gym:HalfCheetah-v5; {LIST_HINT})")
    else:
        suite = SUITES[name]
    return suite.with_options(**options) if options else suite


def session_suite(cfg) -> Suite:
    """The suite of a session's :class:`~seairl.core.config.TrainConfig`, at its ``episode_length`` (0 = the
    suite's own): the one place a session's environments come from — training, evaluation, transfer, viewers."""
    return get_suite(cfg.suite, episode_length=cfg.episode_length)


def suite_slug(name: str) -> str:
    """``name`` as one file-name part: ``gym:HalfCheetah-v5`` -> ``gym-HalfCheetah-v5``."""
    return name.replace(":", "-").replace("/", "-")


__all__ = ["SUITES", "session_suite", "suite_slug", "gym_id", "Suite", "UnknownNameError", "TaskIdObservation", "MetaWorldEnv", "get_suite"]
