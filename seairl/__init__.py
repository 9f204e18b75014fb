"""SEAIRL: situational empowerment-based adversarial IRL, with GAIL, DIGAIL and EAIRL as presets."""
from __future__ import annotations

__version__ = "0.1.0"


def __getattr__(name):
    # lazy, so `import seairl` stays cheap (no torch / mujoco until needed)
    if name == "LearnedReward":
        from .training.learned_reward import LearnedReward
        return LearnedReward
    if name in ("TrainConfig", "preset"):
        from .core import config
        return getattr(config, name)
    if name == "Trainer":
        from .training.trainer import Trainer
        return Trainer
    if name == "ensure_demos":      # make the default demonstrations file before Trainer(cfg) reads it
        from .data.demos import ensure_demos
        return ensure_demos
    raise AttributeError(name)


__all__ = ["LearnedReward", "TrainConfig", "Trainer", "ensure_demos", "preset"]
