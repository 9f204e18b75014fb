"""The demonstrations' format, shared by every reader and writer: :class:`Demos`, its arrays and dtypes, and
:class:`DatasetError`. The ``.npz`` layout is documented in :mod:`seairl.data.demos`; this module imports nothing of
the package, so the ``.npz`` (:mod:`seairl.data.demos`), Minari (:mod:`seairl.data.minari_io`) and SB3
(:mod:`seairl.data.sb3`) modules all build on it without importing each other."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FORMAT = "seairl-demos"
VERSION = 1
ARRAY_KEYS = ("obs", "action", "next_obs", "terminated", "truncated", "reward", "success",
              "scenario", "episode", "true_phase")
OPTIONAL_KEYS = ("true_phase",)          # a file without it has no ground truth: read as -1
UNKNOWN_PHASE = -1
MINARI_PREFIX = "minari:"


class DatasetError(ValueError):
    """A demonstration file that is missing, truncated, of another version or suite."""


@dataclass
class Demos:
    """An expert dataset. ``true_phase`` is kept apart from what the algorithms read."""

    obs: np.ndarray
    action: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    reward: np.ndarray
    success: np.ndarray
    scenario: np.ndarray
    episode: np.ndarray
    true_phase: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.obs)

    @property
    def suite(self) -> str:
        return self.meta["suite"]

    @property
    def num_episodes(self) -> int:
        return int(self.episode.max()) + 1 if len(self.episode) else 0

    def episode_slices(self) -> list[slice]:
        """Row ranges of each episode, in order."""
        if not len(self.episode):
            return []
        bounds = np.flatnonzero(np.diff(self.episode)) + 1
        starts = np.concatenate([[0], bounds])
        ends = np.concatenate([bounds, [len(self.episode)]])
        return [slice(int(a), int(b)) for a, b in zip(starts, ends)]

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in ARRAY_KEYS}

    @property
    def has_true_phases(self) -> bool:
        """Whether any transition carries a ground-truth phase (``true_phase >= 0``)."""
        return has_ground_truth(self.true_phase)


def has_ground_truth(true_phase) -> bool:
    """Whether ``true_phase`` holds any known phase (-1 = not known)."""
    return bool(np.any(np.asarray(true_phase) >= 0))


NO_GROUND_TRUTH = "no ground truth in this dataset"
"""What every page / report section that scores c against true phases shows instead of a number."""



def demos_from_episodes(episodes: list[dict], meta: dict) -> Demos:
    """Concatenate per-episode columns (keys of :data:`ARRAY_KEYS` but ``episode``) into a
    :class:`Demos`, numbering episodes in order, with the file's dtypes."""
    cols: dict[str, list] = {k: [] for k in ARRAY_KEYS}
    for i, ep in enumerate(episodes):
        n = len(ep["obs"])
        for k in ARRAY_KEYS:
            cols[k].append(np.full(n, i) if k == "episode" else np.asarray(ep[k]))
    arrays = {}
    for k, dt in DTYPES.items():
        if cols[k]:
            arrays[k] = np.concatenate(cols[k]).astype(dt)
        else:
            arrays[k] = np.zeros((0,), dt)
    return Demos(**arrays, meta=meta)


DTYPES = {"obs": np.float32, "action": np.float32, "next_obs": np.float32,
          "terminated": bool, "truncated": bool, "reward": np.float32,
          "success": np.float32, "scenario": np.int16, "episode": np.int32,
          "true_phase": np.int16}


