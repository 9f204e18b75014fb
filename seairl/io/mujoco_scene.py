"""Read the real MuJoCo scene of any suite's environment: model/data, moving bodies, geoms.

Every built-in suite is MuJoCo; a ``gym:<EnvId>`` suite is where its task is (the
``gymnasium[mujoco]`` tasks). :func:`has_mujoco` tells; :func:`mujoco_of` raises
:class:`NoMuJoCoScene` otherwise."""
from __future__ import annotations

import numpy as np


class NoMuJoCoScene(ValueError):
    """The environment has no MuJoCo model (e.g. gym:Pendulum-v1): nothing to draw in 3-D."""


def _mujoco_env(env):
    u = env.unwrapped
    if hasattr(u, "unwrapped_task_env"):          # Meta-World: the current scenario's env
        u = u.unwrapped_task_env
    return u


def has_mujoco(env) -> bool:
    import mujoco
    u = _mujoco_env(env)
    return isinstance(getattr(u, "model", None), mujoco.MjModel) and isinstance(getattr(u, "data", None), mujoco.MjData)


def mujoco_of(env):
    """(model, data) of the MuJoCo simulation behind a suite environment."""
    u = _mujoco_env(env)
    if not has_mujoco(env):
        spec = getattr(u, "spec", None)
        raise NoMuJoCoScene(f"environment {getattr(spec, 'id', type(u).__name__)} has no MuJoCo model")
    return u.model, u.data


def _gym_env(env):
    from ..envs.gym_suite import GymEnv
    e = env
    while e is not None:
        if isinstance(e, GymEnv):
            return e
        e = getattr(e, "env", None)
    return None


def end_effector(env, obs) -> np.ndarray:
    """The point whose path we draw: the hand / gripper (manipulation), the foot (Hopper /
    Walker2d) or the root body (``gym:`` tasks; the origin where there is no MuJoCo model)."""
    g = _gym_env(env)
    if g is not None:
        p = g.trail_point()
        return np.zeros(3) if p is None else p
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


# The side from which both viewers look at the workspace (x, y, z; MuJoCo is z-up): in front of and
# to the right of the robot, above it. `seairl view` puts its camera at centre + span * this;
# the Rerun recording's 3-D views look along it at the bodies' reach (recording.workspace_eye).
CAMERA_DIRECTION = np.array([1.2, -1.6, 1.0])
