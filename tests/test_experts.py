import collections

import numpy as np
import pytest

from seairl.envs import get_suite
from seairl.experts import get_expert
from seairl.experts.evaluate import run_expert_episode
from seairl.experts.locomotion_expert import WEIGHTS_DIR

MANIPULATION = sorted({("mt10", s) for s in get_suite("mt10").scenarios}
                      | {("ml5", s) for s in get_suite("ml5").all_scenarios
                         if s not in get_suite("mt10").scenarios}
                      | {("fetch", "pick-and-place")})
EPISODES = 10
# Meta-World's own scripted peg-insert-side policy fails on some positions: measured here
# 0.78 (seeds 7000-7059) and 0.675 (seeds 5000-5039), so it gets more episodes and a floor
# of 0.55 (docs/guide.md, "Experts"); every other expert is held to 0.9 over 10 episodes.
SUCCESS_FLOOR = {"peg-insert-side-v3": 0.55}
EPISODES_FOR = {"peg-insert-side-v3": 30}


@pytest.mark.parametrize("suite_name,scenario", MANIPULATION)
def test_scripted_expert_success(suite_name, scenario):
    suite = get_suite(suite_name)
    expert = get_expert(suite_name, scenario)
    n = EPISODES_FOR.get(scenario, EPISODES)
    success = [run_expert_episode(suite, scenario, expert, seed=5000 + i)[1] for i in range(n)]
    assert np.mean(success) >= SUCCESS_FLOOR.get(scenario, 0.9), f"{scenario}: {success}"


@pytest.mark.parametrize("suite_name,scenario", [("mt10", "pick-place-v3"), ("mt10", "drawer-open-v3"),
                                                 ("ml5", "door-lock-v3"), ("fetch", "pick-and-place")])
def test_phases_follow_the_expert_branches(suite_name, scenario):
    suite = get_suite(suite_name)
    env = suite.make_env(scenario, seed=1)
    expert = get_expert(suite_name, scenario)
    obs, _ = env.reset(seed=1)
    expert.reset()
    phases = []
    for _ in range(suite.episode_length):
        a, p = expert.act(obs, env)
        phases.append(p)
        obs, *_ = env.step(a)
    assert phases[0] == 0, "every expert starts by reaching"
    assert len(set(phases)) >= 2 and max(phases) < len(expert.phase_names)
    # phases come in long runs (sub-tasks), not per-step noise
    switches = sum(a != b for a, b in zip(phases, phases[1:]))
    assert switches <= 10


# From what the shipped experts measured (docs/guide.md, "Experts"): hopper 3,273 ± 4 -> floor 2,600
# (0.8x); walker 3,283 ± 670 over 10 episodes, one of the three test episodes falls (1,846) so
# the 3-episode mean here is 2,931 -> floor 2,300.
LOCOMOTION_FLOORS = {"hopper": 2600.0, "walker": 2300.0}


@pytest.mark.parametrize("suite_name", ["hopper", "walker"])
def test_locomotion_expert_return_and_contacts(suite_name):
    if not (WEIGHTS_DIR / f"{suite_name}_sac_actor.npz").exists():
        pytest.fail(f"{suite_name} expert weights are not shipped")
    suite = get_suite(suite_name)
    expert = get_expert(suite_name, suite_name)
    env = suite.make_env(seed=0)
    rets = []
    phases = collections.Counter()
    for ep in range(3):
        obs, _ = env.reset(seed=20_000 + ep)
        total, done = 0.0, False
        while not done:
            a, p = expert.act(obs, env)
            phases[p] += 1
            obs, r, term, trunc, _ = env.step(a)
            total += r
            done = term or trunc
        rets.append(total)
    assert np.mean(rets) >= LOCOMOTION_FLOORS[suite_name], rets
    assert len(phases) >= 2, f"foot-contact phases never change: {phases}"
