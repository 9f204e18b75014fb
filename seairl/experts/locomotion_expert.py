"""Hopper / Walker2d RL experts (SAC actors trained here, weights shipped) with foot-contact phases.

The weights are the deterministic SAC actor exported by
:mod:`seairl.experts.train_locomotion` (``weights/<suite>_sac_actor.npz``):
``a = low + (tanh(W2 relu(W1 relu(W0 s + b0) + b1) + b2) + 1) (high - low) / 2``.
Evaluated in numpy; neither stable-baselines3 nor torch is needed to act.

Phases are read from MuJoCo contacts between the floor and the foot geoms:
Hopper: 0 stance, 1 flight. Walker2d: 0 right-foot stance, 1 left-foot stance,
2 double stance, 3 flight.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
FEET = {"hopper": ("foot_geom",), "walker": ("foot_geom", "foot_left_geom")}
PHASES = {"hopper": ("stance", "flight"),
          "walker": ("right stance", "left stance", "double stance", "flight")}


class LocomotionExpert:
    def __init__(self, suite: str, weights: Path | None = None):
        path = Path(weights) if weights else WEIGHTS_DIR / f"{suite}_sac_actor.npz"
        if not path.exists():
            raise FileNotFoundError(
                f"expert weights {path} are missing; train them with "
                f"`python -m seairl.experts.train_locomotion --suite {suite}`")
        with np.load(path) as z:
            n = sum(1 for k in z.files if k.startswith("W"))
            self.layers = [(z[f"W{i}"], z[f"b{i}"]) for i in range(n)]
            self.low, self.high = z["action_low"], z["action_high"]
            self.meta = json.loads(str(z["meta"]))
        self.suite = suite
        self.phase_names = PHASES[suite]
        self._feet_ids = None

    def reset(self) -> None:
        pass

    def action(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float32)
        for i, (W, b) in enumerate(self.layers):
            x = W @ x + b
            if i < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return (self.low + (np.tanh(x) + 1.0) * 0.5 * (self.high - self.low)).astype(np.float32)

    def phase(self, env) -> int:
        """Foot-contact phase of the environment's current MuJoCo state."""
        u = env.unwrapped
        model, data = u.model, u.data
        import mujoco

        if self._feet_ids is None:
            self._floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
            self._feet_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g)
                              for g in FEET[self.suite]]
        touching = [False] * len(self._feet_ids)
        for c in data.contact[: data.ncon]:
            pair = (c.geom1, c.geom2)
            if self._floor in pair:
                other = pair[1] if pair[0] == self._floor else pair[0]
                if other in self._feet_ids:
                    touching[self._feet_ids.index(other)] = True
        if self.suite == "hopper":
            return 0 if touching[0] else 1
        right, left = touching
        return {(True, False): 0, (False, True): 1, (True, True): 2, (False, False): 3}[(right, left)]

    def act(self, obs: np.ndarray, env) -> tuple[np.ndarray, int]:
        """Action for ``obs`` and the phase of the state ``obs`` came from (read from ``env``)."""
        return self.action(obs), self.phase(env)
