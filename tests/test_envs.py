import numpy as np
import pytest

from seairl.envs import SUITES, UnknownNameError, get_suite


@pytest.mark.parametrize("name", list(SUITES))
def test_suite_env_contract(name):
    suite = get_suite(name)
    env = suite.make_env(seed=0)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert 0 <= info["scenario"] < len(suite.all_scenarios)
    steps = 0
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        steps += 1
        done = term or trunc
        if suite.metric == "success":
            assert info["success"] in (0.0, 1.0)
    assert steps <= suite.episode_length
    if suite.metric == "success":       # manipulation never terminates early: fixed horizon
        assert steps == suite.episode_length and trunc


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs_draw_every_scenario(mode):
    suite = get_suite("mt10")
    envs = suite.make_vec(2, seed=0, mode=mode)
    seen = []
    for s in range(40):
        _, info = envs.reset(seed=s)
        seen += [int(i) for i in info["scenario"]]
    envs.close()
    # 80 seeded draws over 10 scenarios: every one appears, none dominates (a fixed or stuck draw fails)
    counts = np.bincount(seen, minlength=10)
    assert (counts >= 1).all() and counts.max() <= 20, counts


def test_single_scenario_and_positions_randomized():
    suite = get_suite("mt10")
    env = suite.make_env("push-v3", seed=0)
    firsts = {tuple(np.round(env.reset()[0][4:7], 4)) for _ in range(5)}
    assert len(firsts) == 5, "object position must be re-drawn each reset"
    o1, _ = env.reset(seed=7)
    o2, _ = env.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)


def test_task_id_option():
    suite = get_suite("ml5", append_task_id=True)
    env = suite.make_env("door-lock-v3", seed=0)
    obs, info = env.reset()
    assert obs.shape == (39 + 10,)
    assert obs[39 + suite.scenario_index("door-lock-v3")] == 1.0 and obs[39:].sum() == 1.0
    assert get_suite("ml5").make_env(seed=0).observation_space.shape == (39,)


def test_unknown_names_list_valid_ones():
    with pytest.raises(UnknownNameError, match="valid: hopper, walker, fetch, mt10, ml5"):
        get_suite("cheetah")
    with pytest.raises(UnknownNameError, match="push-v3"):
        get_suite("mt10").make_env("push-v2")
    with pytest.raises(UnknownNameError, match="no transfer"):
        get_suite("mt10").make_env(transfer=True)


def test_ml5_transfer_scenarios_are_separate():
    suite = get_suite("ml5")
    assert len(suite.scenarios) == 5 and len(suite.transfer_scenarios) == 5
    assert not set(suite.scenarios) & set(suite.transfer_scenarios)
    env = suite.make_env(transfer=True, seed=0)
    for s in range(5):
        _, info = env.reset(seed=s)
        assert suite.all_scenarios[info["scenario"]] in suite.transfer_scenarios
