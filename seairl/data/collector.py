"""The one demonstrations collector: episodes of any actor (a built-in expert, an SB3 checkpoint) in a suite's
scenarios, in the layout of :mod:`seairl.data.dataset`. Imports only the format module, so every reader can use it."""
from __future__ import annotations

import numpy as np

from .dataset import ARRAY_KEYS


def roll_demos(suite, names, episodes_per_scenario: int, seed: int, actor, discard, give_up,
               progress: bool = True, desc: str = "demos"):
    """``episodes_per_scenario`` kept episodes of each scenario in ``names`` of ``suite`` (used by the built-in
    experts' :func:`seairl.data.demos.collect_demos` and by :func:`seairl.data.sb3.collect_sb3_demos`).
    ``actor(name, env)`` gives the scenario's actor (``reset()``, ``act(obs, env) -> (action, phase)``); attempt
    ``j`` of scenario ``k`` uses environment seed ``seed + 1000 k + j``; an episode for which
    ``discard(terminated, truncated, success)`` holds is dropped and the next seed tried;
    ``give_up(name, discarded, attempts)`` is the error raised after 999 attempts of one scenario. Returns (episodes
    as :func:`seairl.data.dataset.demos_from_episodes` takes them, their returns, their successes, the discarded
    count per scenario)."""
    from tqdm.auto import tqdm

    episodes, returns, success, discarded = [], [], [], {}
    bar = tqdm(total=len(names) * episodes_per_scenario, desc=desc, unit="ep", disable=not progress)
    for k, name in enumerate(names):
        env = suite.make_env(name, seed=seed + 1000 * k)
        act = actor(name, env)
        kept, attempt, discarded[name] = 0, 0, 0
        while kept < episodes_per_scenario:
            if attempt >= 999:
                raise give_up(name, discarded[name], attempt)
            obs, info = env.reset(seed=seed + 1000 * k + attempt)
            attempt += 1
            rows: dict[str, list] = {key: [] for key in ARRAY_KEYS if key != "episode"}
            act.reset()
            total, succ, done = 0.0, 0.0, False
            while not done:
                action, phase = act.act(obs, env)
                nxt, r, term, trunc, info = env.step(action)
                for key, val in (("obs", obs), ("action", action), ("next_obs", nxt),
                                 ("terminated", term), ("truncated", trunc), ("reward", r),
                                 ("success", info.get("success", 0.0)),
                                 ("scenario", info["scenario"]), ("true_phase", phase)):
                    rows[key].append(val)
                total += r
                succ = max(succ, float(info.get("success", 0.0)))
                obs, done = nxt, term or trunc
            if discard(term, trunc, succ):
                discarded[name] += 1
                continue
            kept += 1
            episodes.append({key: np.asarray(v) for key, v in rows.items()})
            returns.append(total)
            success.append(succ)
            bar.update(1)
            bar.set_postfix(ret=f"{np.mean(returns):.1f}", success=f"{np.mean(success):.2f}")
        env.close()
    bar.close()
    return episodes, returns, success, discarded
