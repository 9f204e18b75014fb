"""Rerun recording of a session (``recording.rrd``), rerun-sdk pinned to 0.41.0.

* training scalars on the ``iteration`` and ``env_step`` timelines, namespaced as in the
  metrics table (``losses/…``, ``reward/…``, ``posterior/…``, ``eval/…``), with one
  colour and name per sub-task c for per-c series;
* per evaluated rollout, a ``frame`` timeline: transforms of the real MuJoCo bodies (their
  geometry logged once as static shapes/meshes), the end-effector path as line strips
  coloured by c (class ids + annotation context; one strip per run of c), and per-frame
  c, r, f and log Q;
* a default blueprint (3-D view, training time series, latent timeline);
* the file is flushed at every iteration, so it is valid while training runs and after a crash.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..palette import LATENT_RGB, latent_label

APP_ID = "seairl"


def _quat_xyzw(q_wxyz):
    q = np.asarray(q_wxyz, dtype=np.float32)
    return np.concatenate([q[..., 1:], q[..., :1]], -1)


def enabled() -> bool:
    return os.environ.get("SEAIRL_RERUN", "on") != "off"


class Recorder:
    def __init__(self, path: Path, session: str, latent_dim: int):
        import rerun as rr
        import rerun.blueprint as rrb

        self.rr = rr
        self.path = Path(path)
        self.K = latent_dim
        self.rec = rr.RecordingStream(APP_ID, recording_id=session)
        self.rec.save(str(self.path))
        self._scenes: set[str] = set()
        self._frame: dict[str, int] = {}
        self._series_styled: set[str] = set()
        ctx = rr.AnnotationContext([rr.AnnotationInfo(id=k, label=latent_label(k), color=LATENT_RGB[k % 10])
                                    for k in range(max(latent_dim, 1))])
        self.rec.log("rollout", ctx, static=True)
        blueprint = rrb.Blueprint(rrb.Vertical(
            rrb.Horizontal(rrb.Spatial3DView(origin="rollout", name="rollout (coloured by c)"),
                           rrb.Vertical(rrb.TimeSeriesView(origin="eval", name="evaluation"),
                                        rrb.TimeSeriesView(origin="losses", name="losses"),
                                        rrb.TimeSeriesView(origin="reward", name="reward"))),
            rrb.TimeSeriesView(origin="rollout", contents=["rollout/*/latent/**"], name="latent timeline"),
            row_shares=[3, 1]), collapse_panels=False)
        self.rec.send_blueprint(blueprint)
        self.flush()

    def flush(self) -> None:
        self.rec.flush()

    def close(self) -> None:
        """Flush and detach the file sink (nothing more is written to the .rrd)."""
        self.rec.flush()
        self.rec.disconnect()

    def log_scalars(self, iteration: int, env_step: int, row: dict) -> None:
        rr = self.rr
        self.rec.reset_time()
        self.rec.set_time("iteration", sequence=int(iteration))
        self.rec.set_time("env_step", sequence=int(env_step))
        for k, v in row.items():
            if k in ("iteration", "env_step") or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v):
                continue
            path = k
            if path not in self._series_styled:
                self._series_styled.add(path)
                c = _latent_of_key(k)
                if c is not None:
                    self.rec.log(path, rr.SeriesLines(colors=[LATENT_RGB[c % 10]], names=[f"{k.split('/')[0]} {latent_label(c)}"]),
                                 static=True)
            self.rec.log(path, rr.Scalars(float(v)))
        self.flush()

    def _log_scene(self, scenario: str, model) -> None:
        import mujoco

        from .mujoco_scene import visual_geoms
        rr = self.rr
        base = f"rollout/{scenario}/bodies"
        for g in visual_geoms(model):
            b = int(model.geom_bodyid[g])
            path = f"{base}/b{b}/g{g}"
            self.rec.log(path, rr.Transform3D(translation=model.geom_pos[g],
                                              quaternion=_quat_xyzw(model.geom_quat[g])), static=True)
            t, size = int(model.geom_type[g]), model.geom_size[g]
            color = (np.clip(model.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
            T = mujoco.mjtGeom
            if t == T.mjGEOM_BOX:
                shape = rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
            elif t == T.mjGEOM_SPHERE:
                shape = rr.Ellipsoids3D(radii=[size[0]], colors=[color], fill_mode="solid")
            elif t == T.mjGEOM_ELLIPSOID:
                shape = rr.Ellipsoids3D(half_sizes=[size], colors=[color], fill_mode="solid")
            elif t == T.mjGEOM_CAPSULE:
                shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]],
                                      colors=[color])
            elif t == T.mjGEOM_CYLINDER:
                shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color], fill_mode="solid")
            elif t == T.mjGEOM_MESH:
                m = int(model.geom_dataid[g])
                va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
                fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
                shape = rr.Mesh3D(vertex_positions=model.mesh_vert[va:va + vn],
                                  triangle_indices=model.mesh_face[fa:fa + fn], albedo_factor=color)
            elif t == T.mjGEOM_PLANE:
                half = size[:2] if size[0] > 0 else np.array([2.0, 2.0])
                shape = rr.Boxes3D(half_sizes=[[half[0], half[1], 0.001]], colors=[color], fill_mode="solid")
            else:
                continue
            self.rec.log(path, shape, static=True)

    def log_rollout(self, iteration: int, scenario: str, trace: dict, model) -> None:
        """One evaluated rollout: body poses, end-effector path coloured by c, c / r / f / log Q per frame."""
        rr = self.rr
        if scenario not in self._scenes and model is not None:     # None: no MuJoCo model (gym:Pendulum-v1)
            self._log_scene(scenario, model)
            self._scenes.add(scenario)
        base = f"rollout/{scenario}"
        start = self._frame.get(scenario, 0)
        n = len(trace["c"])
        self.rec.reset_time()
        self.rec.set_time("iteration", sequence=int(iteration))
        # path: one strip per run of constant c, class id = c (annotation context colours)
        ee, c = np.asarray(trace["ee"]), np.asarray(trace["c"])
        strips, ids, s0 = [], [], 0
        for t in range(1, n + 1):
            if t == n or c[t] != c[s0]:
                strips.append(ee[s0:min(t + 1, n)]); ids.append(int(c[s0])); s0 = t
        self.rec.set_time("frame", sequence=start)
        self.rec.log(f"{base}/ee_path", rr.LineStrips3D(strips, class_ids=ids, radii=0.004))
        bodies = trace["bodies"]
        for t in range(n):
            self.rec.set_time("frame", sequence=start + t)
            for j, b in enumerate(bodies):
                self.rec.log(f"{base}/bodies/b{b}", rr.Transform3D(translation=trace["xpos"][t][j],
                                                                   quaternion=_quat_xyzw(trace["xquat"][t][j])))
            self.rec.log(f"{base}/ee", rr.Points3D([ee[t]], class_ids=[int(c[t])], radii=0.012))
            self.rec.log(f"{base}/latent/c", rr.Scalars(float(c[t])))
            for k in ("r", "f", "log_q"):
                self.rec.log(f"{base}/latent/{k}", rr.Scalars(float(trace[k][t])))
        self._frame[scenario] = start + n + 10
        self.flush()


def _latent_of_key(k: str):
    import re
    m = re.search(r"(?:^|[/_])c(\d+)(?:_|$)", k)
    return int(m.group(1)) if m else None


def read_recording(path: Path):
    """Chunks of an ``.rrd`` file (rerun's own reader), for tests and tools."""
    import rerun as rr
    return list(rr.chunk.RrdReader(str(path)).stream().to_chunks())
