"""The package's layers (docs/design.md, "Layers"): each subpackage of ``seairl`` imports only the ones
below it, and nothing in ``seairl`` imports the workbench. Read from the source (every import
statement, including the lazy ones inside functions), so a new upward import fails here."""
from __future__ import annotations

import ast
from pathlib import Path

import seairl

# bottom up; a layer may import any layer before it
LAYERS = ("palette", "envs", "experts", "data", "core", "io", "training", "analysis", "bench", "run", "cli")
ROOT = Path(seairl.__file__).parent


def imported_modules(path: Path) -> set[str]:
    """Every absolute module name an import statement in ``path`` names (relative ones resolved)."""
    rel = path.relative_to(ROOT.parent).with_suffix("").parts          # ('seairl', 'core', 'reward')
    package = rel[:-1]                     # a module's package; for __init__.py ('seairl', 'core', '__init__') -> seairl.core
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join([*package[:len(package) - node.level + 1], *([node.module] if node.module else [])])
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def layer_of(module_parts: tuple[str, ...]) -> str:
    return module_parts[1] if len(module_parts) > 1 else "__init__"


def test_every_layer_imports_only_the_layers_below_it():
    upward = []
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        if parts[-1] == "__init__" and len(parts) == 2:
            continue                       # seairl/__init__.py: the lazy top-level API may name any layer
        me = layer_of(parts)
        assert me in LAYERS, f"{path}: subpackage {me!r} is not in docs/design.md's layer list; add it to LAYERS"
        for name in imported_modules(path):
            p = name.split(".")
            if p[0] == "workbench":
                upward.append(f"{path.relative_to(ROOT.parent)} imports the workbench ({name})")
            if p[0] != "seairl" or len(p) < 2 or p[1] == me or p[1] not in LAYERS:
                continue
            if LAYERS.index(p[1]) > LAYERS.index(me):
                upward.append(f"{path.relative_to(ROOT.parent)} ({me}) imports {name} ({p[1]}, a higher layer)")
    assert not upward, "\n".join(sorted(set(upward)))


def test_the_checker_sees_relative_and_lazy_imports():
    # the checker itself: a relative import inside a function is resolved to its absolute name
    f = ROOT / "core" / "reward.py"
    names = imported_modules(f)
    assert "seairl.core.losses" in names               # `from . import losses as L`
    names = imported_modules(ROOT / "training" / "evaluation.py")
    assert "seairl.io.sessions.load_models" in names   # a lazy `from ..io.sessions import load_models`


def test_the_data_readers_share_the_format_module_and_do_not_import_each_other():
    """demos.py (.npz) reaches minari_io.py only lazily, and minari_io.py / sb3.py import the format from
    dataset.py, never demos.py: no import circle between the readers."""
    import ast
    from pathlib import Path
    data = Path(__file__).resolve().parent.parent / "seairl" / "data"
    for name in ("minari_io.py", "sb3.py", "dataset.py"):
        tree = ast.parse((data / name).read_text())
        mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 1}
        assert "demos" not in mods, name
    tree = ast.parse((data / "dataset.py").read_text())
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level >= 1]


def test_no_workbench_module_shadows_an_installed_package():
    """`streamlit run workbench/app.py` puts workbench/ first on sys.path: a module there named like an installed
    package (workbench/watchdog.py once hid Streamlit's file watcher `watchdog`, and no page ever ran) breaks it."""
    import importlib.util
    import sys
    from pathlib import Path
    wb = Path(__file__).resolve().parent.parent / "workbench"
    names = {p.stem for p in wb.glob("*.py")} | {p.name for p in wb.iterdir() if (p / "__init__.py").exists()}
    saved = sys.path[:]
    try:
        sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != wb]
        clash = [n for n in sorted(names - {"__init__"}) if n not in sys.modules.get("workbench", sys).__dict__
                 and importlib.util.find_spec(n) is not None and "workbench" not in str(importlib.util.find_spec(n).origin)]
    finally:
        sys.path[:] = saved
    assert not clash, f"workbench/ modules named like installed packages: {clash}"


LEARNER_MODULES = {"core/learners.py", "core/ppo.py", "core/sac.py"}     # the factory and the learners themselves


def learner_branches(source: str) -> list[str]:
    """Where ``source`` asks which learner it holds: ``isinstance(…, PPO/SAC)``, a comparison of something
    named ``*learner*`` with a learner's name (``learner == "sac"``, ``cfg.learner in ("ppo",)``), or an import of
    the learner classes themselves (they are built by :func:`seairl.core.learners.make_learner`)."""
    from seairl.core.learners import LEARNERS
    names, classes = set(LEARNERS), {c.__name__ for c in LEARNERS.values()}
    found = []

    def mentions_learner(node) -> bool:
        return any(isinstance(n, ast.Name) and "learner" in n.id.lower() or
                   isinstance(n, ast.Attribute) and "learner" in n.attr.lower() for n in ast.walk(node))

    def learner_names(node) -> bool:
        return any(isinstance(n, ast.Constant) and n.value in names for n in ast.walk(node))

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "isinstance" \
                and len(node.args) == 2 and any(isinstance(n, ast.Name) and n.id in classes for n in ast.walk(node.args[1])):
            found.append(f"line {node.lineno}: isinstance(…, {ast.unparse(node.args[1])})")
        elif isinstance(node, ast.Compare) and any(isinstance(op, (ast.Eq, ast.NotEq, ast.In, ast.NotIn)) for op in node.ops):
            sides = [node.left, *node.comparators]
            if any(mentions_learner(s) for s in sides) and any(learner_names(s) for s in sides):
                found.append(f"line {node.lineno}: {ast.unparse(node)}")
        elif isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("seairl")) \
                and any(a.name in classes for a in node.names):       # ours (not stable_baselines3's SAC)
            found.append(f"line {node.lineno}: imports {', '.join(a.name for a in node.names if a.name in classes)}")
    return found


def test_no_module_asks_which_learner_it_holds():
    """Issue 51: every caller goes through the learner interface (seairl/core/learners.py); no module of the
    package outside the factory and the learners branches on the learner's name or class."""
    bad = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel not in LEARNER_MODULES and (hits := learner_branches(path.read_text())):
            bad[rel] = hits
    assert not bad, bad


def test_the_learner_branch_checker_sees_each_kind():
    src = '''
from ..core.sac import SAC
if isinstance(tr.learner, SAC): pass
if cfg.learner == "sac": pass
rate = 90 if self.learner != "ppo" else 1
ok = learner in ("ppo", "sac")
fine = cfg.learner_name_of_something_else == "gail"
'''
    hits = learner_branches(src)
    assert sorted(h.split(":")[0] for h in hits) == ["line 2", "line 3", "line 4", "line 5", "line 6"], hits


def calls_to(source: str, names: set[str]) -> set[str]:
    """The names in ``names`` that ``source`` calls (as ``f(...)`` or ``x.f(...)``)."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
            if name in names:
                out.add(name)
    return out


def test_one_training_loop_and_one_collector():
    """Issue 51: every run that trains a policy (a session, the transfer phase, its oracle, the re-optimisation
    check) goes through seairl.training.loop.train_loop; only the collector steps vector environments
    (step_envs), and nothing but the loop iterates on environment steps."""
    callers, steppers, loops = set(), set(), set()
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        src = path.read_text()
        if "train_loop" in calls_to(src, {"train_loop"}):
            callers.add(rel)
        if calls_to(src, {"step_envs"}):
            steppers.add(rel)
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.While) and "env_steps" in ast.unparse(node.test):
                loops.add(rel)
    assert callers == {"training/trainer.py", "training/transfer.py"}, callers
    assert steppers == {"core/rollout.py"}, steppers
    assert loops == {"training/loop.py"}, loops
    assert calls_to("run.collector.step_envs(x)\nstep_envs(e, a)", {"step_envs"}) == {"step_envs"}   # the checker sees both forms


def test_the_library_never_imports_an_experiment():
    """Issue 51: studies live in experiments/ and use the library; nothing in seairl/ imports them."""
    names = {p.stem for p in (ROOT.parent / "experiments").glob("*.py")}
    bad = [f"{p.relative_to(ROOT)}: {m}" for p in sorted(ROOT.rglob("*.py")) for m in imported_modules(p)
           if m.split(".")[0] in names or m.startswith("experiments")]
    assert not bad, bad
