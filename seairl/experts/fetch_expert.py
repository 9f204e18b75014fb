"""A scripted FetchPickAndPlace controller that reports its phase per step.

Phases: 0 reach above the block, 1 descend (gripper open), 2 grasp (close the
gripper in place), 3 carry to the goal. The controller is a small state machine
on the flattened observation (layout in :mod:`seairl.envs.fetch`): a phase only
advances, except that losing the block while carrying sends it back to phase 0.
"""
from __future__ import annotations

import numpy as np

PHASES = ("reach above block", "descend", "grasp", "carry to goal")


class FetchExpert:
    phase_names = PHASES

    def __init__(self, gain: float = 10.0, hover: float = 0.06):
        self.gain, self.hover = gain, hover
        self.phase = 0
        self._grasp_steps = 0

    def reset(self) -> None:
        self.phase, self._grasp_steps = 0, 0

    def act(self, obs: np.ndarray, env=None) -> tuple[np.ndarray, int]:
        grip, block, goal = obs[0:3], obs[3:6], obs[28:31]
        above = block + np.array([0.0, 0.0, self.hover])
        if self.phase == 0 and np.linalg.norm(grip - above) < 0.015:
            self.phase = 1
        if self.phase == 1 and np.linalg.norm(grip - block) < 0.008:
            self.phase, self._grasp_steps = 2, 0
        if self.phase == 2 and self._grasp_steps >= 4:
            self.phase = 3
        if self.phase == 3 and np.linalg.norm(grip - block) > 0.05:   # dropped it
            self.phase = 0
        if self.phase == 0:
            target, gripper = above, 1.0
        elif self.phase == 1:
            target, gripper = block, 1.0
        elif self.phase == 2:
            target, gripper = grip, -1.0
            self._grasp_steps += 1
        else:
            target, gripper = goal, -1.0
        delta = np.clip(self.gain * (target - grip), -1.0, 1.0)
        return np.concatenate([delta, [gripper]]).astype(np.float32), self.phase
