"""viser viewer on real checkpoints made by the fixtures."""
import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import chromium_page, needs_chromium, tiny_config
from seairl.bench.workbench import free_port
from seairl.envs import SUITES
from seairl.palette import latent_rgb
from seairl.training.trainer import Trainer
from seairl.analysis.viewer import Viewer, ViewerError, trail_segments

ARTIFACTS = Path(__file__).resolve().parent.parent / "artifacts"


@pytest.fixture(scope="module")
def suite_sessions(demo_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("view_sessions")
    out = {}
    for suite in SUITES:
        cfg = tiny_config("seairl", suite, demo_dir, root, session=f"view-{suite}", steps=64, pretrain_max_steps=3)
        Trainer(cfg, progress=False).train()
        out[suite] = root / cfg.session
    return out


@pytest.mark.parametrize("suite", list(SUITES))
def test_viewer_builds_every_suite_and_trail_colours_follow_c(suite, suite_sessions):
    v = Viewer(suite_sessions[suite], port=0)
    try:
        assert v.view.port > 0 and v.view.scene is not None
        r = v.rollout
        assert len(r.c) == len(r.ee) > 1
        pts, cols = trail_segments(r)
        expect = np.array([latent_rgb(c) for c in r.c[:-1]], np.uint8)
        assert np.array_equal(cols[:, 0], expect) and np.array_equal(cols[:, 1], expect)
        # what the server holds is what we computed
        assert np.array_equal(np.asarray(v.view.trail.colors).reshape(-1, 2, 3)[:, 0], expect)
        assert np.allclose(np.asarray(v.view.trail.points).reshape(-1, 2, 3), pts, atol=1e-6)
        v.set_frame(len(r.c) // 2)
    finally:
        v.stop()


def test_compare_two_checkpoints_same_scenario_and_seed(suite_sessions):
    s = suite_sessions["ml5"]
    ck = sorted((s / "checkpoints").glob("*.pt"))[0].name
    v = Viewer(s, compare=f"{s}:{ck}", scenario="drawer-close-v3")
    try:
        assert v.view2 is not None and v.view2.port != v.view.port
        assert v.rollout2.scenario == v.rollout.scenario == "drawer-close-v3"
        assert np.allclose(v.rollout.ee[0], v.rollout2.ee[0]), "same seed: the same start"
        v.set_frame(5)
        v.load_scenario("door-unlock-v3")
        assert v.rollout2.scenario == "door-unlock-v3"
    finally:
        v.stop()


def test_export_viser_recording(suite_sessions, tmp_path):
    v = Viewer(suite_sessions["fetch"])
    try:
        out = v.export(tmp_path / "rollout.viser")
    finally:
        v.stop()
    assert out.stat().st_size > 10_000


def test_errors_leave_no_server(suite_sessions, tmp_path):
    before = {t.name for t in threading.enumerate()}
    empty = tmp_path / "no-ckpt"
    shutil.copytree(suite_sessions["ml5"], empty)
    shutil.rmtree(empty / "checkpoints")
    (empty / "checkpoints").mkdir()
    with pytest.raises(ViewerError, match="has no checkpoints"):
        Viewer(empty)
    with pytest.raises(ViewerError, match="unknown scenario 'push-v3'.*valid: door-unlock-v3"):
        Viewer(suite_sessions["ml5"], scenario="push-v3")
    # a failure after the servers started (here: the rollout cannot be recorded) stops them: the
    # ports are free again and no server thread is left
    import socket

    import seairl.analysis.viewer as V
    ports = [free_port()]

    def broken(*a, **kw):
        raise RuntimeError("simulated rollout failure")
    orig = V.record_rollout
    V.record_rollout = broken
    try:
        with pytest.raises(RuntimeError, match="simulated rollout failure"):
            Viewer(suite_sessions["ml5"], compare=str(suite_sessions["ml5"]), port=ports[0])
    finally:
        V.record_rollout = orig
    time.sleep(0.5)
    assert {t.name for t in threading.enumerate()} <= before | {"MainThread"}
    with socket.socket() as s:
        s.bind(("127.0.0.1", ports[0]))           # the first server's port is free again


@needs_chromium
def test_viewer_page_draws_in_headless_chromium(suite_sessions):
    from PIL import Image
    from playwright.sync_api import sync_playwright
    v = Viewer(suite_sessions["ml5"])
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "viewer-ml5.png"
    try:
        with sync_playwright() as p:
            page = chromium_page(p, 1000, 700)
            page.goto(f"http://127.0.0.1:{v.view.port}")
            page.wait_for_selector("canvas", timeout=60_000)
            page.wait_for_timeout(8000)
            page.screenshot(path=str(shot))
            page.context.browser.close()
    finally:
        v.stop()
    img = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    canvas = img[:, : int(img.shape[1] * 0.7)]         # the 3-D view (the GUI panel is on the right)
    assert canvas.std() > 10, "the 3-D canvas is blank"
    assert len(np.unique(canvas.reshape(-1, 3).astype(int) // 16, axis=0)) > 20
