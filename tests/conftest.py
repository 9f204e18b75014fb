import atexit
import os
import shutil
import tempfile
from pathlib import Path

# our Rerun recorder is off in tests unless a test turns it on (speed); the tests of the
# recording itself set SEAIRL_RERUN=on
os.environ.setdefault("SEAIRL_RERUN", "off")
os.environ.setdefault("OMP_NUM_THREADS", "1")
# Stable-Baselines3's learn() makes an (empty) log folder $TMPDIR/SB3-<date> for every model unless
# SB3_LOGDIR names one: the tests' SB3 runs log to stdout only, so one folder of the run's own, removed at exit
if "SB3_LOGDIR" not in os.environ:
    os.environ["SB3_LOGDIR"] = tempfile.mkdtemp(prefix="seairl-tests-sb3-")
    atexit.register(shutil.rmtree, os.environ["SB3_LOGDIR"], True)

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: skips a browser test, saying how to get the browser, where Debian's Chromium is not installed
needs_chromium = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian chromium is not installed "
                                    "(apt-get install -y chromium chromium-driver; scripts/test.sh does it)")


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory):
    """Real expert demonstrations of every suite (small), made once per test run."""
    from seairl.data.demos import collect_demos, save_demos

    d = tmp_path_factory.mktemp("demos")
    for suite, n in (("hopper", 2), ("walker", 2), ("fetch", 4), ("mt10", 1), ("ml5", 2)):
        save_demos(collect_demos(suite, n, progress=False), d / f"{suite}_demos.npz")
    return d


def tiny_config(algo, suite, demo_dir, sessions_dir, **kw):
    from seairl.core.config import preset

    # Meta-World in 50-step episodes (--episode-length; 0 = the suite's own, 200): its evaluations were most of a
    # tiny session's time. Hopper / Walker2d keep theirs (the absorbing-state tests need a random policy to fall).
    base = dict(suite=suite, seed=0, steps=2 * 2 * 32, num_envs=2, rollout_steps=32, minibatch_size=32,
                episode_length=50 if suite in ("mt10", "ml5") else 0,
                ppo_epochs=2, disc_updates=2, inverse_model_updates=2, pretrain_max_steps=3, bc_iters=20, eval_episodes=1,
                eval_every=1, checkpoint_every=1, demos=str(demo_dir / f"{suite}_demos.npz"),
                sessions_dir=str(sessions_dir), session=f"{algo}-{suite}".replace(":", "-"))
    if kw.get("learner") == "sac":        # PPO's options are refused with SAC
        del base["minibatch_size"], base["ppo_epochs"]
    elif algo in ("seairl", "eairl"):     # off: their default's 2,048 random-policy transitions (1,024 steps of 2 envs)
        base["disc_random_negatives"] = 0  # are tested on their own (test_reward_check.py)
    base.update(kw)
    return preset(algo, **base)


def chromium_page(playwright, width: int, height: int, webgl: bool = True, scale: float = 1.0):
    """A page in headless Chromium (seairl.bench.workbench's launcher; software WebGL unless ``webgl`` is
    False) whose every step without its own timeout waits 120 s, not Playwright's 30 s: a fresh-clone run
    beside two training sessions timed out reading an iframe's src and focusing viser's slider after their
    canvases had drawn. ``scale`` is the device pixel ratio (0.5: a quarter of the pixels for the same CSS layout).
    Closing the page's ``.context.browser`` ends it."""
    from seairl.bench.workbench import launch_chromium
    page = launch_chromium(playwright, webgl=webgl).new_page(viewport={"width": width, "height": height},
                                                                 device_scale_factor=scale)
    page.set_default_timeout(120_000)
    return page


def pytest_collection_modifyitems(config, items):
    """The slow tests first (a stable sort: otherwise collection order), so that pytest-xdist's
    `--dist load` hands them out round-robin at the start and no worker is left with one of
    them at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(autouse=True)
def _restore_main_module():
    """Streamlit's AppTest runs the app as ``__main__`` and leaves it there: a later test in the same
    worker that spawns processes (async vector envs) then had its children re-run the workbench script
    (``'Page' object has no attribute '_title'``). Every test gets the ``__main__`` it started with back."""
    import sys
    main = sys.modules.get("__main__")
    yield
    if main is not None and sys.modules.get("__main__") is not main:
        sys.modules["__main__"] = main


def load_experiment(name: str):
    """A study script of ``experiments/`` (not a package: each runs as ``python experiments/<name>.py``) as a module."""
    import importlib.util
    import sys
    path = Path(__file__).resolve().parent.parent / "experiments" / f"{name}.py"
    if str(path.parent) not in sys.path:        # its siblings (_common, finetune) import as the script's would,
        sys.path.append(str(path.parent))       # also lazily inside functions; last, so nothing installed is shadowed
    spec = importlib.util.spec_from_file_location(f"experiments_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
