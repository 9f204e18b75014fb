"""Experts that also say which sub-task (phase) they are in.

``expert.act(obs, env) -> (action, phase)``; ``expert.phase_names`` names the phases.
The phase is ground truth for evaluation only: the algorithms never read it.
"""
from __future__ import annotations


def get_expert(suite: str, scenario: str):
    """The expert of ``scenario`` in ``suite`` (a name from :mod:`seairl.envs`)."""
    from seairl.envs import get_suite

    from seairl.envs import UnknownNameError, gym_id

    s = get_suite(suite)
    s.scenario_index(scenario)
    if gym_id(suite) is not None:
        raise UnknownNameError(f"suite {suite} has no built-in expert; bring one: "
                               f"`seairl demos --suite {suite} --from-sb3 MODEL.zip --episodes N --out FILE`")
    if suite in ("hopper", "walker"):
        from .locomotion_expert import LocomotionExpert
        return LocomotionExpert(suite)
    if suite == "fetch":
        from .fetch_expert import FetchExpert
        return FetchExpert()
    from .metaworld_expert import MetaWorldExpert
    return MetaWorldExpert(scenario)
