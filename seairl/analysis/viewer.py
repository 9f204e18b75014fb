"""viser rollout viewer: a checkpoint's rollout in the suite's real MuJoCo scene, coloured by c.

``seairl view SESSION [--checkpoint C] [--scenario S] [--compare SESSION2[:CKPT]] [--export F.viser]``

* The scene is the environment's own MuJoCo model, converted to viser meshes by mjviser.
* A timeline slider, play/pause and speed; a scenario picker; the end effector (hand,
  gripper or foot) drawn as a sphere tinted by the current sub-task c; the end-effector
  trail as line segments coloured by c; a legend (palette from :mod:`seairl.palette`).
* ``--compare``: a second server with the other checkpoint's rollout of the same scenario
  and seed; one slider (on the first server) steps both.
* ``--export``: the rollout as a ``.viser`` scene recording that plays in a browser
  without Python (viser's scene serializer).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..palette import latent_hex, latent_label, latent_rgb


@dataclass
class Rollout:
    scenario: str
    c: np.ndarray            # [T] sub-task per frame
    ee: np.ndarray           # [T, 3] end-effector position
    qpos: np.ndarray         # [T, nq]
    qvel: np.ndarray         # [T, nv]
    mocap_pos: np.ndarray    # [T, nmocap, 3]
    mocap_quat: np.ndarray   # [T, nmocap, 4]
    success: float
    env: object              # keeps the MuJoCo model alive

    @property
    def model(self):
        from ..io.mujoco_scene import mujoco_of
        return mujoco_of(self.env)[0]


class ViewerError(ValueError):
    """Bad viewer input (no checkpoint, unknown scenario, ...)."""


def record_rollout(models, suite, scenario: str, seed: int = 1_000_000) -> Rollout:
    """One deterministic episode with c from the posterior, keeping the MuJoCo state per frame."""
    from ..io.mujoco_scene import end_effector, mujoco_of
    from ..core.rollout import RolloutStepper

    env = suite.make_env(scenario, seed=seed)
    obs, _ = env.reset(seed=seed)
    stepper = RolloutStepper(models, 1, sample_c=False, sample_a=False)     # argmax c, mean a
    cs, ee, qp, qv, mp, mq, succ = [], [], [], [], [], [], 0.0
    done = False
    while not done:
        st = stepper.act(obs[None])
        _, data = mujoco_of(env)
        cs.append(int(st.c[0])); ee.append(end_effector(env, obs))
        qp.append(data.qpos.copy()); qv.append(data.qvel.copy())
        mp.append(data.mocap_pos.copy()); mq.append(data.mocap_quat.copy())
        obs, r, term, trunc, info = env.step(np.clip(st.a[0].numpy(), env.action_space.low, env.action_space.high))
        succ = max(succ, float(info.get("success", 0.0)))
        stepper.advance(st.a, st.c1h)
        done = term or trunc
    return Rollout(scenario, np.array(cs), np.array(ee), np.array(qp), np.array(qv), np.array(mp), np.array(mq),
                   succ, env)


def trail_segments(r: Rollout) -> tuple[np.ndarray, np.ndarray]:
    """Line segments (N-1, 2, 3) along the end-effector path, each coloured by the c at its start."""
    pts = np.stack([r.ee[:-1], r.ee[1:]], 1)
    cols = np.array([latent_rgb(c) for c in r.c[:-1]], dtype=np.uint8)
    return pts, np.repeat(cols[:, None, :], 2, 1)


def load(session: str | Path, checkpoint: str | None = None):
    from ..io.sessions import load_models
    from ..io.sessions import SessionError, list_checkpoints
    from ..envs import session_suite

    session = Path(session)
    if not list_checkpoints(session):
        raise ViewerError(f"session {session} has no checkpoints to view (train it first)")
    try:
        models, cfg, _ = load_models(session, checkpoint)
    except SessionError as e:
        raise ViewerError(str(e)) from e
    suite = session_suite(cfg)
    from ..io.mujoco_scene import has_mujoco
    env = suite.make_env(suite.resolve_scenarios(cfg.scenarios or None)[0])
    try:
        if not has_mujoco(env):
            raise ViewerError(f"suite {cfg.suite} has no MuJoCo model, so there is no 3-D scene to draw; the "
                              f"workbench's latent timeline shows its rollouts")
    finally:
        env.close()
    return models, cfg, suite


class SceneView:
    """One viser server showing one rollout at a time."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, label: str = "seairl"):
        import viser
        self.server = viser.ViserServer(host=host, port=port or _free_port(host), label=label, verbose=False)
        self.scene = None
        self.rollout: Rollout | None = None
        self._data = None

    @property
    def port(self) -> int:
        return self.server.get_port()

    def show(self, r: Rollout) -> None:
        import mujoco
        import mjviser

        from ..io.mujoco_scene import CAMERA_DIRECTION
        if self.scene is None or self.rollout is None or self.rollout.scenario != r.scenario:
            self.server.scene.reset()
            self.scene = mjviser.ViserMujocoScene(self.server, r.model, num_envs=1)
            self.scene.camera_tracking_enabled = False      # overlays are in world coordinates
            self._data = mujoco.MjData(r.model)
            center = r.ee.mean(0)
            span = max(float(np.ptp(r.ee, 0).max()), 0.5)
            cam = self.server.initial_camera
            cam.look_at = tuple(center)
            cam.position = tuple(center + CAMERA_DIRECTION * span)
            cam.up = (0.0, 0.0, 1.0)
        self.rollout = r
        pts, cols = trail_segments(r)
        self.trail = self.server.scene.add_line_segments("/seairl/trail", points=pts, colors=cols, thickness=0.006)
        self.set_frame(0)

    def set_frame(self, t: int) -> None:
        import mujoco
        r = self.rollout
        t = int(np.clip(t, 0, len(r.c) - 1))
        d = self._data
        d.qpos[:], d.qvel[:] = r.qpos[t], r.qvel[t]
        if d.mocap_pos.size:
            d.mocap_pos[:], d.mocap_quat[:] = r.mocap_pos[t], r.mocap_quat[t]
        mujoco.mj_forward(r.model, d)
        self.scene.update_from_mjdata(d)
        self.server.scene.add_icosphere("/seairl/end_effector", radius=0.025, color=latent_rgb(r.c[t]),
                                        position=tuple(r.ee[t]))

    def stop(self) -> None:
        self.server.stop()


def _free_port(host: str) -> int:
    import socket
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def legend_html(K: int) -> str:
    items = "".join(f'<span style="display:inline-block;width:12px;height:12px;background:{latent_hex(k)};'
                    f'margin:0 4px 0 10px"></span>{latent_label(k)}' for k in range(max(K, 1)))
    return f'<div style="font-size:13px">sub-task {items}</div>'


class Viewer:
    """The interactive viewer (one or two synced servers)."""

    def __init__(self, session, checkpoint=None, scenario=None, compare=None, seed: int = 1_000_000,
                 host: str = "127.0.0.1", port: int = 0):
        self.models, self.cfg, self.suite = load(session, checkpoint)
        self.seed = seed
        scen = self.suite.resolve_scenarios(self.cfg.scenarios or None)
        if self.suite.transfer_scenarios:
            scen = scen + self.suite.transfer_scenarios
        if scenario is not None and scenario not in scen:
            raise ViewerError(f"unknown scenario {scenario!r} for session {session} (suite {self.cfg.suite}); "
                              f"valid: {', '.join(scen)}")
        self.scenarios = scen
        self.scenario = scenario or scen[0]
        self.other = None
        if compare:
            sess2, _, ck2 = str(compare).partition(":")
            m2, cfg2, suite2 = load(sess2, ck2 or None)
            if cfg2.suite != self.cfg.suite:
                raise ViewerError(f"--compare session {sess2} is on suite {cfg2.suite!r}, not {self.cfg.suite!r}")
            self.other = (m2, suite2)
        self.view = self.view2 = None
        try:        # a failure once a server runs (a rollout that cannot be recorded, ...) stops the servers
            self.view = SceneView(host, port, label=f"seairl {Path(session).name}")
            self.view2 = SceneView(host, 0, label=f"seairl compare {Path(str(compare)).name}") if compare else None
            self._playing = False
            self._build_gui()
            self.load_scenario(self.scenario)
        except BaseException:
            self.stop()
            raise

    # -- rollouts
    def load_scenario(self, scenario: str) -> None:
        self.scenario = scenario
        self.rollout = record_rollout(self.models, self.suite, scenario, self.seed)
        self.view.show(self.rollout)
        if self.view2 is not None:
            self.rollout2 = record_rollout(self.other[0], self.other[1], scenario, self.seed)
            self.view2.show(self.rollout2)
        n = len(self.rollout.c) if self.view2 is None else max(len(self.rollout.c), len(self.rollout2.c))
        self.slider.max = n - 1
        self.slider.value = 0
        self.status.content = (f"**{scenario}** — {n} frames, success: "
                               f"{'yes' if self.rollout.success else 'no'}"
                               + ("" if self.view2 is None else f" · compare: {'yes' if self.rollout2.success else 'no'}"))

    def set_frame(self, t: int) -> None:
        self.view.set_frame(t)
        if self.view2 is not None:
            self.view2.set_frame(t)

    # -- gui
    def _build_gui(self) -> None:
        gui = self.view.server.gui
        self.status = gui.add_markdown("loading …")
        gui.add_html(legend_html(self.models.latent_dim))
        self.scenario_dd = gui.add_dropdown("scenario", options=list(self.scenarios), initial_value=self.scenario
                                            if self.scenario in self.scenarios else self.scenarios[0])
        self.slider = gui.add_slider("frame", min=0, max=1, step=1, initial_value=0)
        self.play = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_slider("speed (frames/s)", min=1, max=120, step=1, initial_value=30)
        if self.view2 is not None:
            gui.add_markdown(f"Compare view: http://127.0.0.1:{self.view2.port} (steps with this slider)")

        @self.slider.on_update
        def _(_):
            self.set_frame(int(self.slider.value))

        @self.scenario_dd.on_update
        def _(_):
            self.load_scenario(self.scenario_dd.value)

        def loop():
            while not self._stop:
                if self.play.value:
                    nxt = int(self.slider.value) + 1
                    self.slider.value = 0 if nxt > self.slider.max else nxt
                time.sleep(1.0 / max(1, self.speed.value))

        self._stop = False
        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()

    def urls(self) -> list[str]:
        out = [f"http://127.0.0.1:{self.view.port}"]
        if self.view2 is not None:
            out.append(f"http://127.0.0.1:{self.view2.port}")
        return out

    def export(self, path: Path, fps: float = 30.0) -> Path:
        """Write the current rollout as a ``.viser`` scene recording (plays without Python)."""
        ser = self.view.server.get_scene_serializer()
        for t in range(len(self.rollout.c)):
            self.view.set_frame(t)
            ser.insert_sleep(1.0 / fps)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(ser.serialize())
        return path

    def stop(self) -> None:
        self._stop = True
        for v in (self.view, self.view2):
            if v is not None:
                v.stop()
