"""Measure each expert on fresh episodes: success per scenario or mean return."""
from __future__ import annotations

import numpy as np


def run_expert_episode(suite, scenario: str, expert, seed: int) -> tuple[float, float, int]:
    """One expert episode; returns (return, success-at-any-step, length)."""
    env = suite.make_env(scenario, seed=seed)
    obs, _ = env.reset(seed=seed)
    expert.reset()
    total, success, n, done = 0.0, 0.0, 0, False
    while not done:
        action, _ = expert.act(obs, env)
        obs, r, term, trunc, info = env.step(action)
        total += r
        success = max(success, float(info.get("success", 0.0)))
        n += 1
        done = term or trunc
    env.close()
    return total, success, n


def evaluate_experts(suite_name: str, episodes: int, seed: int = 10_000) -> dict:
    from seairl.envs import get_suite
    from seairl.experts import get_expert

    suite = get_suite(suite_name)
    out = {"suite": suite_name, "metric": suite.metric, "episodes": episodes, "scenarios": {}}
    for name in suite.all_scenarios:
        expert = get_expert(suite_name, name)
        runs = [run_expert_episode(suite, name, expert, seed + i) for i in range(episodes)]
        rets, succ, lens = map(np.array, zip(*runs))
        out["scenarios"][name] = {"mean_return": float(rets.mean()), "std_return": float(rets.std()),
                                  "success_rate": float(succ.mean()),
                                  "mean_length": float(lens.mean())}
    return out
