"""Rerun recording of a session (``recording.rrd``), rerun-sdk pinned to 0.41.0.

* training scalars on the ``iteration`` and ``env_step`` timelines, namespaced as in the
  metrics table (``losses/…``, ``reward/…``, ``posterior/…``, ``eval/…``), with one
  colour and name per sub-task c for per-c series;
* per evaluated rollout, a ``frame`` timeline: transforms of the real MuJoCo bodies (their
  geometry logged once as static shapes/meshes), the end-effector path as line strips
  coloured by c (class ids + annotation context; one strip per run of c), and per-frame
  c, r, f and log Q;
* a default blueprint (:func:`default_blueprint`), sent again when a scenario's first rollout or a
  wider reach is logged: one tab per scenario with its own 3-D view (origin ``rollout/<scenario>``)
  whose eye frames the workspace (the moving bodies' and end effector's reach along the logged
  rollouts, the box logged as ``rollout/<scenario>/workspace``; MuJoCo's floor plane is logged under
  ``rollout/<scenario>/floor`` and left out of the view, the view's line grid lies on it) above that
  scenario's latent timeline; the training time series beside them; the time panel opens on the
  ``frame`` timeline. :func:`rollout_blueprint` is the same layout opened at one rollout (the
  workbench's Latent timeline page);
* the file is flushed at every iteration, so it is valid while training runs and after a crash.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..palette import LATENT_RGB, latent_label

APP_ID = "seairl"


def _quat_xyzw(q_wxyz):
    q = np.asarray(q_wxyz, dtype=np.float32)
    return np.concatenate([q[..., 1:], q[..., :1]], -1)


def enabled() -> bool:
    return os.environ.get("SEAIRL_RERUN", "on") != "off"


GRID_M = 0.05            # the workspace box is rounded out to this grid (a little wider reach: no new blueprint)
EYE_FOV_Y_DEG = 45.0     # the Rerun 3-D view's vertical field of view (its default eye; measured, not an API value)
EYE_MARGIN_M = 0.1       # geometry beyond the body origins (links' radii, the gripper's fingers)


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box ``lo``..``hi`` (metres, world frame) that a scenario's moving bodies and end
    effector reach in the logged rollouts, rounded out to ``GRID_M``; ``floor``: the height of its
    MuJoCo floor plane (None: no floor)."""
    lo: tuple
    hi: tuple
    floor: float | None = None

    @classmethod
    def of(cls, points, floor=None) -> "Workspace":
        p = np.asarray(points, float).reshape(-1, 3)
        p = p[np.isfinite(p).all(1)]
        if not len(p):
            p = np.zeros((1, 3))
        lo = np.floor(p.min(0) / GRID_M) * GRID_M
        hi = np.ceil(p.max(0) / GRID_M) * GRID_M
        return cls(tuple(np.round(lo, 6).tolist()), tuple(np.round(hi, 6).tolist()), floor)

    def union(self, other: "Workspace") -> "Workspace":
        return Workspace(tuple(np.minimum(self.lo, other.lo).tolist()), tuple(np.maximum(self.hi, other.hi).tolist()),
                         self.floor if self.floor is not None else other.floor)


def workspace_eye(ws: Workspace) -> tuple[np.ndarray, np.ndarray]:
    """(eye position, look target) that frame ``ws``: the target is the box's centre; the eye lies along
    :data:`~seairl.io.mujoco_scene.CAMERA_DIRECTION` (the side `seairl view` looks from) at the
    distance where a sphere of half the box's longest side, widened by ``EYE_MARGIN_M``, fills the vertical
    field of view (the box's corners may leave the view: the reach is rarely a full box)."""
    from .mujoco_scene import CAMERA_DIRECTION
    lo, hi = np.asarray(ws.lo, float), np.asarray(ws.hi, float)
    target = (lo + hi) / 2
    radius = max(0.5 * float(np.max(hi - lo)), 0.15) + EYE_MARGIN_M
    dist = radius / np.sin(np.radians(EYE_FOV_Y_DEG) / 2)
    return target + CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION) * dist, target


def default_blueprint(workspaces: dict, active: str | None = None, frames: tuple[int, int] | None = None):
    """The recording's layout: one tab per scenario (``active``: the open one; default the first) with the
    scenario's 3-D view, its eye on the workspace (:func:`workspace_eye`), above its latent timeline
    (c, r, f, log Q over the ``frame`` timeline); after them a tab of the training time series (they are on the
    ``iteration`` / ``env_step`` timelines: the time panel is switched to ``iteration`` to read them). The time panel
    opens on ``frame``, so every view the default tab shows has data; ``frames``: a (first, last) frame range it
    selects (one rollout)."""
    import rerun as rr
    import rerun.blueprint as rrb
    tabs = []
    for scn, ws in workspaces.items():
        eye, target = workspace_eye(ws)
        grid = (rrb.LineGrid3D(visible=True, spacing=0.1, plane=rr.components.Plane3D.XY.with_distance(ws.floor))
                if ws.floor is not None else None)
        tabs.append(rrb.Vertical(
            rrb.Spatial3DView(origin=f"rollout/{scn}", contents=["$origin/**", "- $origin/floor/**", "- $origin/workspace"],
                              name=f"{scn}: rollout (path coloured by c)", line_grid=grid,
                              eye_controls=rrb.EyeControls3D(position=eye.tolist(), look_target=target.tolist(),
                                                             eye_up=[0.0, 0.0, 1.0])),
            rrb.TimeSeriesView(origin=f"rollout/{scn}/latent", name=f"{scn}: latent timeline (c, r, f, log Q)"),
            row_shares=[3, 1], name=scn))
    # the per-iteration curves live on the ``iteration`` timeline, which a view cannot follow while the time panel
    # is on ``frame`` (they would draw nothing beside the rollout): they get their own tab, after the scenarios'
    training = rrb.Vertical(rrb.TimeSeriesView(origin="eval", name="evaluation"),
                            rrb.TimeSeriesView(origin="losses", name="losses"),
                            rrb.TimeSeriesView(origin="reward", name="reward"),
                            name="training curves (time panel: iteration)")
    if not tabs:
        tabs = [rrb.Spatial3DView(origin="rollout", name="rollouts")]
    active_tab = list(workspaces).index(active) if active in workspaces else 0
    sel = None if frames is None else rr.encodings.AbsoluteTimeRange(int(frames[0]), int(frames[1]))
    return rrb.Blueprint(rrb.Tabs(*tabs, training, active_tab=active_tab),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline="frame", time_selection=sel))


class RerunRecorder:
    """A session's Rerun recording (``recording.rrd``): per-iteration scalars on the ``iteration`` timeline,
    evaluated rollouts (body poses, the end-effector path, c) on ``frame``; written by
    :class:`seairl.training.recorder.SessionRecorder`."""

    def __init__(self, path: Path, session: str, latent_dim: int):
        import rerun as rr

        self.rr = rr
        self.path = Path(path)
        self.K = latent_dim
        self.rec = rr.RecordingStream(APP_ID, recording_id=session)
        self.rec.save(str(self.path))
        self._scenes: set[str] = set()
        self._frame: dict[str, int] = {}
        self._series_styled: set[str] = set()
        self._workspace: dict[str, Workspace] = {}
        self._sent: dict[str, Workspace] | None = None
        ctx = rr.AnnotationContext([rr.AnnotationInfo(id=k, label=latent_label(k), color=LATENT_RGB[k % 10])
                                    for k in range(max(latent_dim, 1))])
        self.rec.log("rollout", ctx, static=True)
        self.rec.log("rollout", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)     # MuJoCo is z-up
        self._send_blueprint()
        self.flush()

    def _send_blueprint(self) -> None:
        """The default blueprint for the scenes and reaches logged so far (sent only when it changed)."""
        if self._sent == self._workspace:
            return
        self._sent = dict(self._workspace)
        self.rec.send_blueprint(default_blueprint(self._workspace))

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

    def _log_scene(self, scenario: str, model) -> float | None:
        """Static geometry of the scenario's MuJoCo model; the floor plane's height (None: no floor)."""
        import mujoco

        from .mujoco_scene import visual_geoms
        from .mujoco_scene import moving_bodies
        rr = self.rr
        base = f"rollout/{scenario}/bodies"
        # bodies welded to the world never move: their pose once, static (the moving ones get one per frame)
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        moving = set(moving_bodies(model).tolist())
        floor = None
        for b in sorted({int(model.geom_bodyid[g]) for g in visual_geoms(model)} - moving - {0}):
            self.rec.log(f"{base}/b{b}", rr.Transform3D(translation=data.xpos[b], quaternion=_quat_xyzw(data.xquat[b])),
                         static=True)
        for g in visual_geoms(model):
            b = int(model.geom_bodyid[g])
            path = f"{base}/b{b}/g{g}"
            if int(model.geom_type[g]) == mujoco.mjtGeom.mjGEOM_PLANE and b == 0:
                # the floor (MuJoCo's plane, often metres wide): kept out of the default 3-D view, whose
                # line grid lies on it, so that the view frames the robot, not the floor
                path = f"rollout/{scenario}/floor/g{g}"
                floor = float(model.geom_pos[g][2]) if floor is None else max(floor, float(model.geom_pos[g][2]))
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
        return floor

    def log_rollout(self, iteration: int, scenario: str, trace: dict, model) -> None:
        """One evaluated rollout: body poses, end-effector path coloured by c, c / r / f / log Q per frame."""
        rr = self.rr
        floor = self._workspace[scenario].floor if scenario in self._workspace else None
        if scenario not in self._scenes and model is not None:     # None: no MuJoCo model (gym:Pendulum-v1)
            floor = self._log_scene(scenario, model)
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
        # the workspace: the box the moving bodies and the end effector reach in the rollouts so far
        pts = np.concatenate([ee.reshape(-1, 3)] + [np.asarray(x, float).reshape(-1, 3) for x in trace["xpos"]])
        ws = Workspace.of(pts, floor)
        if scenario in self._workspace:
            ws = self._workspace[scenario].union(ws)
        if self._workspace.get(scenario) != ws:
            self._workspace[scenario] = ws
            lo, hi = np.array(ws.lo), np.array(ws.hi)
            self.rec.log(f"{base}/workspace", rr.Boxes3D(centers=[(lo + hi) / 2], half_sizes=[(hi - lo) / 2],
                                                          colors=[(128, 128, 128)], radii=0.002), static=True)
            self._send_blueprint()
        self.flush()


def _latent_of_key(k: str):
    import re
    m = re.search(r"(?:^|[/_])c(\d+)(?:_|$)", k)
    return int(m.group(1)) if m else None


def read_recording(path: Path) -> list:
    """Every chunk of the ``.rrd`` file at ``path`` in the order written (rerun's own reader; the whole
    recording in memory, a few tens of MB for a long session)."""
    import rerun as rr
    return list(rr.chunk.RrdReader(str(path)).stream().to_chunks())


def recorded_rollouts(path: Path, chunks: list | None = None
                      ) -> tuple[dict[str, Workspace], dict[str, dict[int, tuple[int, int]]]]:
    """What a recording holds of its rollouts: each scenario's workspace (as last logged; floor from its
    floor plane) and, per scenario, ``{iteration: (first frame, last frame)}`` of each logged rollout.
    ``chunks``: the recording's chunks already read (:func:`read_recording`), instead of reading ``path``."""
    spaces, floors, frames = {}, {}, {}
    for ch in (read_recording(path) if chunks is None else chunks):
        parts = ch.entity_path.strip("/").split("/")
        if len(parts) < 3 or parts[0] != "rollout":
            continue
        scn, what = parts[1], parts[2]
        if what == "workspace" and ch.is_static:
            d = ch.to_record_batch().to_pydict()
            c, h = np.asarray(d["Boxes3D:centers"][-1][0]), np.asarray(d["Boxes3D:half_sizes"][-1][0])
            spaces[scn] = (tuple(np.round(c - h, 6).tolist()), tuple(np.round(c + h, 6).tolist()))
        elif what == "floor" and ch.is_static:
            d = ch.to_record_batch().to_pydict()
            for t in d.get("Transform3D:translation", []):
                if t:
                    floors[scn] = max(floors.get(scn, -np.inf), float(t[0][2]))
        elif parts[2:] == ["latent", "c"] and not ch.is_static:
            d = ch.to_record_batch().to_pydict()
            per = frames.setdefault(scn, {})
            for it, f in zip(d["iteration"], d["frame"]):
                a, b = per.get(int(it), (f, f))
                per[int(it)] = (min(a, f), max(b, f))
    ws = {s: Workspace(lo, hi, floors.get(s)) for s, (lo, hi) in spaces.items()}
    return ws, {s: dict(sorted(v.items())) for s, v in frames.items()}


def rollout_blueprint(path: Path, scenario: str, iteration: int, only_scenario: bool = False,
                      chunks: list | None = None):
    """The default blueprint of the recording at ``path`` opened at one rollout: ``scenario``'s tab, the
    ``frame`` timeline with the frames of its rollout at ``iteration`` selected (the recording holds every
    ``rerun_rollout_every``-th evaluation's: the one at or before ``iteration``, else the first after);
    ``only_scenario``: that scenario's tab alone (and the training curves' tab); ``chunks`` as in
    :func:`recorded_rollouts`. Returns (blueprint, the rollout's iteration, (first frame, last frame))."""
    ws, frames = recorded_rollouts(path, chunks)
    if scenario not in frames:
        have = ", ".join(frames) or "none"
        raise ValueError(f"the recording {path} has no rollout of scenario {scenario!r} (its scenarios: {have})")
    its = list(frames[scenario])
    before = [i for i in its if i <= iteration]
    it = before[-1] if before else its[0]
    if only_scenario:
        ws = {scenario: ws[scenario]} if scenario in ws else {}
    return default_blueprint(ws, active=scenario, frames=frames[scenario][it]), it, frames[scenario][it]


def rollout_chunks(path: Path, scenario: str, iteration: int, chunks: list | None = None):
    """The chunks of the recording at ``path`` that a view of one rollout reads: everything outside
    ``rollout/`` (the training curves, the annotation context), ``scenario``'s static scene, and its temporal
    chunks that hold ``iteration`` (one rollout; the recorder flushes each evaluation's rollout on its own,
    so a chunk of another evaluation holds none of its rows). ``chunks`` as in :func:`recorded_rollouts`."""
    mine = f"/rollout/{scenario}/"
    for ch in (read_recording(path) if chunks is None else chunks):
        p = ch.entity_path if ch.entity_path.endswith("/") else ch.entity_path + "/"
        if not p.startswith("/rollout/") or p == "/rollout/":
            yield ch
        elif p.startswith(mine) and (ch.is_static or "iteration" not in ch.timeline_names
                                     or iteration in set(ch.to_record_batch().column("iteration").to_pylist())):
            yield ch


def serve_copy_at_rollout(path: Path, scenario: str, iteration: int, name: str) -> tuple[Path, int]:
    """A temporary copy of the recording at ``path`` that opens at one rollout, for ``rerun --serve-web``: the
    chunks that rollout's view reads (:func:`rollout_chunks`: its scenario's scene and frames, the training
    curves; a tenth of a five-scenario recording or less, which the web viewer loads that much sooner),
    followed by :func:`rollout_blueprint` for that scenario alone made active (the viewer applies the last
    blueprint it reads; a separate ``.rbl`` beside the ``.rrd`` loses the race to the recording's own),
    playing the rollout's frames in a loop. Written under the system's temporary folder, never beside
    the session (the session's files are not touched). Returns (copy, the rollout's iteration)."""
    import tempfile

    import rerun as rr

    reader = rr.chunk.RrdReader(str(path))
    chunks = list(reader.stream().to_chunks())     # the chunks read once, for the blueprint and the copy (in memory)
    bp, it, _ = rollout_blueprint(path, scenario, iteration, only_scenario=True, chunks=chunks)
    bp.time_panel.play_state = "playing"      # (rerun.blueprint.components.PlayState / LoopMode values)
    bp.time_panel.loop_mode = "selection"
    folder = Path(tempfile.gettempdir()) / "seairl-rerun"
    folder.mkdir(exist_ok=True)
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)
    out = folder / f"{safe}-it{it:06d}.rrd"
    rec_ids = [e.recording_id for e in reader.recordings()]
    rec = rr.RecordingStream(APP_ID, recording_id=rec_ids[0] if rec_ids else safe)
    rec.save(str(out))
    # compacted (the rollout's ~900 per-frame chunks into ~140): the web viewer's cost is per chunk
    rec.send_chunks(rr.chunk.LazyChunkStream.from_iter(rollout_chunks(path, scenario, it, chunks))
                    .collect(optimize=rr.chunk.OptimizationProfile.LIVE))
    rec.send_blueprint(bp, make_active=True)            # the copy's only blueprint
    rec.flush()
    rec.disconnect()
    return out, it
