"""Demonstrations from a user's Stable-Baselines3 checkpoint (``seairl demos --from-sb3 model.zip``).

The checkpoint (``model.save("model.zip")`` of SAC, TD3 or PPO, an RL-Zoo ``best_model.zip``)
is loaded on the CPU and rolled out in the suite's environments — deterministic actions by
default (``model.predict(obs, deterministic=True)``), clipped to the action bounds. Its
observation and action spaces must match the environment's (shapes and action bounds),
otherwise :class:`ExpertError` names both. The demonstrations have no ground-truth phases
(``true_phase`` = -1). A checkpoint trained behind ``VecNormalize`` needs its statistics,
which a ``.zip`` does not hold: not supported.
"""
from __future__ import annotations

import json
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

from .dataset import ARRAY_KEYS, UNKNOWN_PHASE, DatasetError, Demos, demos_from_episodes

ALGOS = ("sac", "td3", "ppo")


class ExpertError(ValueError):
    """An expert checkpoint that cannot be used (missing, unreadable, spaces of another task)."""


def detect_algo(path: Path) -> str:
    """``sac`` / ``td3`` / ``ppo`` from the policy class recorded in an SB3 ``.zip``."""
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
    except (zipfile.BadZipFile, KeyError, ValueError, OSError) as e:
        raise ExpertError(f"SB3 checkpoint {path}: not a Stable-Baselines3 .zip ({type(e).__name__}: {e})") from e
    # the saved hyperparameters tell the algorithms apart (PPO's policy class is the generic one)
    for key, algo in (("policy_delay", "td3"), ("target_entropy", "sac"), ("clip_range", "ppo")):
        if key in data:
            return algo
    raise ExpertError(f"SB3 checkpoint {path}: cannot tell its algorithm (none of SAC, TD3, PPO's saved "
                      f"settings); pass --algo sac|td3|ppo")


def load_sb3(path: str | Path, algo: str = "auto"):
    """The SB3 model in ``path`` (CPU)."""
    path = Path(path)
    if not path.exists():
        raise ExpertError(f"SB3 checkpoint {path} does not exist")
    try:
        import stable_baselines3 as sb3
    except ImportError as e:
        raise ExpertError("--from-sb3 needs stable-baselines3 (pip install 'seairl[experts]')") from e
    algo = detect_algo(path) if algo == "auto" else algo
    if algo not in ALGOS:
        raise ExpertError(f"--algo {algo!r} is unknown; valid: auto, {', '.join(ALGOS)}")
    cls = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[algo]
    try:
        return cls.load(str(path), device="cpu")
    except Exception as e:
        raise ExpertError(f"SB3 checkpoint {path} does not load as {algo.upper()} "
                          f"({type(e).__name__}: {e}); is --algo right?") from e


def check_spaces(path, model, env, suite_name: str) -> None:
    import gymnasium as gym

    mo, ma = model.observation_space, model.action_space
    eo, ea = env.observation_space, env.action_space
    if not isinstance(ma, gym.spaces.Box):
        raise ExpertError(f"SB3 checkpoint {path}: its action space is {ma}; suite {suite_name} has continuous "
                          f"actions {ea}")
    if not isinstance(mo, gym.spaces.Box) or mo.shape != eo.shape:
        raise ExpertError(f"SB3 checkpoint {path}: its observation space {mo} does not match suite {suite_name}'s "
                          f"{eo} (was it trained on another task?)")
    if ma.shape != ea.shape or not (np.allclose(ma.low, ea.low) and np.allclose(ma.high, ea.high)):
        raise ExpertError(f"SB3 checkpoint {path}: its action space {ma} does not match suite {suite_name}'s {ea}")


def collect_sb3_demos(suite_name: str, model_path: str | Path, episodes_per_scenario: int, algo: str = "auto",
                      seed: int = 0, scenarios: tuple[str, ...] | None = None, deterministic: bool = True,
                      progress: bool = True, drop_falls: bool = False) -> Demos:
    """``episodes_per_scenario`` episodes of the SB3 checkpoint in each scenario of ``suite_name``;
    attempt j of scenario k uses environment seed ``seed + 1000 k + j`` (as :func:`collect_demos`). With
    ``drop_falls`` (locomotion suites) an episode that ends terminated before the time limit is discarded and the
    next seed tried, so the file still holds ``episodes_per_scenario`` episodes per scenario;
    ``meta["discarded_episodes"]`` counts them (an error after 999 attempts of one scenario)."""
    from tqdm.auto import tqdm

    from seairl.envs import get_suite

    if episodes_per_scenario < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes_per_scenario}")
    suite = get_suite(suite_name)
    names = suite.resolve_scenarios(scenarios)
    model = load_sb3(model_path, algo)
    algo_name = type(model).__name__
    episodes, returns, success, discarded = [], [], [], {}
    bar = tqdm(total=len(names) * episodes_per_scenario, desc=f"sb3 {suite_name}", unit="ep", disable=not progress)
    for k, name in enumerate(names):
        env = suite.make_env(name, seed=seed + 1000 * k)
        check_spaces(model_path, model, env, suite_name)
        low, high = env.action_space.low, env.action_space.high
        kept, attempt, discarded[name] = 0, 0, 0
        while kept < episodes_per_scenario:
            if attempt >= 999:
                raise ExpertError(f"SB3 checkpoint {model_path} fell in {discarded[name]} of {attempt} episodes of "
                                  f"{name} (--drop-falls)")
            obs, info = env.reset(seed=seed + 1000 * k + attempt)
            attempt += 1
            rows = {key: [] for key in ARRAY_KEYS if key != "episode"}
            done, total, succ = False, 0.0, 0.0
            while not done:
                a, _ = model.predict(obs, deterministic=deterministic)
                a = np.clip(np.asarray(a, np.float32), low, high)
                nxt, r, term, trunc, info = env.step(a)
                for key, val in (("obs", obs), ("action", a), ("next_obs", nxt), ("terminated", term),
                                 ("truncated", trunc), ("reward", r), ("success", info.get("success", 0.0)),
                                 ("scenario", info["scenario"]), ("true_phase", UNKNOWN_PHASE)):
                    rows[key].append(val)
                total += r
                succ = max(succ, float(info.get("success", 0.0)))
                obs, done = nxt, term or trunc
            if drop_falls and term and not trunc:
                discarded[name] += 1
                continue
            kept += 1
            episodes.append({key: np.asarray(v) for key, v in rows.items()})
            returns.append(total)
            success.append(succ)
            bar.update(1)
            bar.set_postfix(ret=f"{np.mean(returns):.1f}")
        env.close()
    bar.close()
    meta = {"suite": suite_name, "scenarios": list(names), "all_scenarios": list(suite.all_scenarios),
            "episodes_per_scenario": episodes_per_scenario, "seed": seed, "episode_length": suite.episode_length,
            "append_task_id": suite.append_task_id, "phase_names": {}, "episode_return": returns,
            "episode_success": success, "expert": f"stable-baselines3 {algo_name} {Path(model_path).name}",
            "deterministic": deterministic, "drop_falls": drop_falls, "discarded_episodes": discarded,
            "created_unix": time.time(), "command": " ".join(sys.argv)}
    return demos_from_episodes(episodes, meta)


__all__ = ["ExpertError", "collect_sb3_demos", "load_sb3", "DatasetError"]
