"""Read the real MuJoCo scene of any suite's environment: model/data, moving bodies, geoms."""
from __future__ import annotations

import numpy as np


def mujoco_of(env):
    """(model, data) of the MuJoCo simulation behind a suite environment."""
    u = env.unwrapped
    if hasattr(u, "unwrapped_task_env"):          # Meta-World: the current scenario's env
        u = u.unwrapped_task_env
    return u.model, u.data


def end_effector(env, obs) -> np.ndarray:
    """The point whose path we draw: the hand / gripper (manipulation) or the foot (locomotion)."""
    model, data = mujoco_of(env)
    import mujoco
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "foot")
    if bid >= 0 and model.nbody < 20:             # Hopper / Walker2d
        return np.array(data.xpos[bid])
    return np.asarray(obs[:3], dtype=np.float64)  # Meta-World hand / Fetch grip position


def moving_bodies(model) -> np.ndarray:
    """Bodies not welded to the world (they need a pose per frame)."""
    return np.array([b for b in range(1, model.nbody)
                     if model.body_weldid[b] != 0 or model.body_mocapid[b] >= 0], dtype=int)


def visual_geoms(model):
    """Geoms to draw: visible (alpha > 0), in MuJoCo's default visual groups 0-2."""
    return [g for g in range(model.ngeom) if model.geom_rgba[g, 3] > 0 and model.geom_group[g] <= 2]
