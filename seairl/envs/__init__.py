"""The paper's five benchmark suites behind one interface (see :mod:`seairl.envs.base`).

>>> from seairl.envs import get_suite
>>> suite = get_suite("mt10")
>>> envs = suite.make_vec(2)              # each reset draws one of the 10 scenarios
>>> env = suite.make_env("push-v3", seed=3)
"""
from __future__ import annotations

from .base import Suite, TaskIdObservation, UnknownNameError
from .fetch import FetchEnv
from .locomotion import LocomotionEnv
from .metaworld_suites import ML5_TRAIN, ML5_TRANSFER, MT10, MetaWorldEnv

SUITES: dict[str, Suite] = {
    "hopper": Suite("hopper", ("hopper",), "return", 1000, LocomotionEnv),
    "walker": Suite("walker", ("walker",), "return", 1000, LocomotionEnv),
    "fetch": Suite("fetch", ("pick-and-place",), "success", 50, FetchEnv),
    # Meta-World's own horizon is 500; every scripted expert finishes well inside
    # 200 steps (measured, see README), and a shorter horizon keeps training cheap.
    "mt10": Suite("mt10", MT10, "success", 200, MetaWorldEnv),
    "ml5": Suite("ml5", ML5_TRAIN, "success", 200, MetaWorldEnv, transfer_scenarios=ML5_TRANSFER),
}


def get_suite(name: str, **options) -> Suite:
    """The suite called ``name``; keyword options (e.g. ``append_task_id=True``) override its defaults."""
    if name not in SUITES:
        raise UnknownNameError(f"unknown suite {name!r}; valid: {', '.join(SUITES)}")
    suite = SUITES[name]
    return suite.with_options(**options) if options else suite


__all__ = ["SUITES", "Suite", "UnknownNameError", "TaskIdObservation", "MetaWorldEnv", "get_suite"]
