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

from .dataset import UNKNOWN_PHASE, DatasetError, Demos, demos_from_episodes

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


class _SB3Actor:
    """An SB3 model as a demonstrations actor (:func:`seairl.data.collector.roll_demos`): its action clipped to the
    environment's bounds, no phase."""

    def __init__(self, model, env, deterministic: bool):
        self.model, self.deterministic = model, deterministic
        self.low, self.high = env.action_space.low, env.action_space.high

    def reset(self) -> None:
        pass

    def act(self, obs, env=None):
        a, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.clip(np.asarray(a, np.float32), self.low, self.high), UNKNOWN_PHASE


def collect_sb3_demos(suite_name: str, model_path: str | Path, episodes_per_scenario: int, algo: str = "auto",
                      seed: int = 0, scenarios: tuple[str, ...] | None = None, deterministic: bool = True,
                      progress: bool = True, drop_falls: bool = False) -> Demos:
    """``episodes_per_scenario`` episodes of the SB3 checkpoint in each scenario of ``suite_name``;
    attempt j of scenario k uses environment seed ``seed + 1000 k + j`` (the one collector,
    :func:`seairl.data.collector.roll_demos`). With ``drop_falls`` (locomotion suites) an episode that ends terminated
    before the time limit is discarded and the next seed tried, so the file still holds ``episodes_per_scenario``
    episodes per scenario; ``meta["discarded_episodes"]`` counts them (an error after 999 attempts of one scenario)."""
    from seairl.envs import get_suite

    from .collector import roll_demos

    if episodes_per_scenario < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes_per_scenario}")
    suite = get_suite(suite_name)
    names = suite.resolve_scenarios(scenarios)
    model = load_sb3(model_path, algo)

    def actor(name, env):
        check_spaces(model_path, model, env, suite_name)
        return _SB3Actor(model, env, deterministic)

    def give_up(name, n, attempts):
        return ExpertError(f"SB3 checkpoint {model_path} fell in {n} of {attempts} episodes of {name} (--drop-falls)")

    episodes, returns, success, discarded = roll_demos(
        suite, names, episodes_per_scenario, seed, actor, lambda term, trunc, succ: drop_falls and term and not trunc,
        give_up, progress, f"sb3 {suite_name}")
    meta = {"suite": suite_name, "scenarios": list(names), "all_scenarios": list(suite.all_scenarios),
            "episodes_per_scenario": episodes_per_scenario, "seed": seed, "episode_length": suite.episode_length,
            "append_task_id": suite.append_task_id, "phase_names": {}, "episode_return": returns,
            "episode_success": success, "expert": f"stable-baselines3 {type(model).__name__} {Path(model_path).name}",
            "deterministic": deterministic, "drop_falls": drop_falls, "discarded_episodes": discarded,
            "created_unix": time.time(), "command": " ".join(sys.argv)}
    return demos_from_episodes(episodes, meta)


__all__ = ["ExpertError", "collect_sb3_demos", "load_sb3", "DatasetError"]
