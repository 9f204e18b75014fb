"""Expert demonstration datasets: generation, the on-disk layout, and validated loading.

Layout (``.npz``, format ``seairl-demos`` version 1; numpy only, round-trips exactly)
----------------------------------------------------------------------------------
Per transition, ``N`` rows over all episodes, in episode order:

===============  ==============  =====================================================
key              dtype, shape    meaning
===============  ==============  =====================================================
``obs``          f32 (N, S)      s_t
``action``       f32 (N, A)      a_t
``next_obs``     f32 (N, S)      s_{t+1} (the real next state, also at episode ends)
``terminated``   bool (N,)       the MDP ended at s_{t+1} (e.g. Hopper fell)
``truncated``    bool (N,)       the time limit ended the episode at s_{t+1}
``reward``       f32 (N,)        the environment's reward (for reporting only)
``success``      f32 (N,)        the environment's success flag at s_{t+1} (manipulation)
``scenario``     i16 (N,)        index into ``meta["all_scenarios"]``
``episode``      i32 (N,)        episode index
``true_phase``   i16 (N,)        the expert's sub-task phase; **ground truth for
                                 evaluation only — the algorithms never read it**;
                                 optional: -1 = not known (SB3 experts, foreign
                                 datasets; a file without the key reads as all -1)
``meta``         JSON string     format, version, suite, scenarios, phase names,
                                 per-episode return/success, generating command
===============  ==============  =====================================================

Writing is atomic (temp file in the same folder, fsync, rename): an interrupted
run never leaves a file that looks complete.

Other sources (:func:`load_any`): ``minari:<dataset-id>`` reads a local Minari dataset
(:mod:`seairl.data.minari_io`, which also writes one); demonstrations of a Stable-Baselines3
checkpoint come from :func:`seairl.data.sb3.collect_sb3_demos`.
"""
from __future__ import annotations

import json
import os
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

from .dataset import (ARRAY_KEYS, DTYPES, FORMAT, MINARI_PREFIX, NO_GROUND_TRUTH, OPTIONAL_KEYS,  # noqa: F401
                      UNKNOWN_PHASE, VERSION, DatasetError, Demos, demos_from_episodes, has_ground_truth)
from .collector import roll_demos


def _fail(path: Path, what: str) -> DatasetError:
    return DatasetError(f"demonstrations file {path}: {what}")


def save_demos(demos: Demos, path: str | Path) -> Path:
    """Write ``demos`` to ``path`` atomically (temp file + fsync + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(demos.meta, format=FORMAT, version=VERSION)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **demos.arrays())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def load_demos(path: str | Path, suite: str | None = None) -> Demos:
    """Load and validate a demonstrations file; ``suite`` (if given) must match.

    Raises :class:`DatasetError` naming the file and what is wrong.
    """
    path = Path(path)
    if not path.exists():
        raise _fail(path, "does not exist (make one with `seairl demos --suite ... --out ...`)")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "meta" not in z.files:
                raise _fail(path, "has no 'meta' entry: not a seairl demonstrations file")
            meta = json.loads(str(z["meta"]))
            if meta.get("format") != FORMAT:
                raise _fail(path, f"format is {meta.get('format')!r}, expected {FORMAT!r}")
            if meta.get("version") != VERSION:
                raise _fail(path, f"format version {meta.get('version')!r}; this seairl reads "
                                  f"version {VERSION} (regenerate it with `seairl demos`)")
            missing = [k for k in ARRAY_KEYS if k not in z.files and k not in OPTIONAL_KEYS]
            if missing:
                raise _fail(path, f"missing arrays {missing}")
            arrays = {k: z[k] for k in ARRAY_KEYS if k in z.files}
            if "true_phase" not in arrays:
                arrays["true_phase"] = np.full(len(arrays["obs"]), UNKNOWN_PHASE, np.int16)
    except DatasetError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as e:
        raise _fail(path, f"is truncated or corrupt ({type(e).__name__}: {e})") from e
    n = len(arrays["obs"])
    bad = [k for k, v in arrays.items() if len(v) != n]
    if bad:
        raise _fail(path, f"arrays {bad} do not have {n} rows like 'obs'")
    if suite is not None and meta.get("suite") != suite:
        raise _fail(path, f"holds suite {meta.get('suite')!r} demonstrations, not {suite!r}")
    return Demos(**arrays, meta=meta)


def expert_level(path: str | Path) -> dict | None:
    """The demonstrating expert's level from a demonstrations file's metadata alone (no arrays
    read): ``{"mean_return", "mean_success", "episodes"}`` over its kept episodes; None when the
    file is missing or is not a seairl demonstrations file (e.g. a trimmed results copy's
    sessions point at data/ files that are not there). The workbench's reference lines."""
    path = Path(path)
    if not path.is_file() or path.suffix != ".npz":
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
    except (OSError, ValueError, KeyError):
        return None
    return level_of(meta)


def level_of(meta: dict) -> dict | None:
    """``{"mean_return", "mean_success", "episodes"}`` of a demonstrations' metadata (their per-episode
    returns and successes); None when it records no returns."""
    ret, succ = meta.get("episode_return") or [], meta.get("episode_success") or []
    if not ret:
        return None
    return {"mean_return": float(np.mean(ret)), "mean_success": float(np.mean(succ)) if succ else None,
            "episodes": len(ret)}


def demos_digest(path: str | Path) -> str:
    """SHA-1 (12 hex digits) of a demonstrations file's arrays (name, dtype, shape, bytes), not of its
    metadata: two files made by the same command on two machines (another ``created_unix``) share it,
    two sets of demonstrations never do. Results that name their demonstrations by path record it."""
    import hashlib

    h = hashlib.sha1()
    with np.load(Path(path), allow_pickle=False) as z:
        for k in sorted(f for f in z.files if f != "meta"):
            a = np.ascontiguousarray(z[k])
            h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
            h.update(a.tobytes())
    return h.hexdigest()[:12]


def is_minari(spec) -> bool:
    return isinstance(spec, str) and spec.startswith(MINARI_PREFIX)


def load_any(spec: str | Path, suite: str | None = None) -> Demos:
    """A ``.npz`` path (:func:`load_demos`) or ``minari:<dataset-id>`` (a local Minari dataset,
    :func:`seairl.data.minari_io.load_minari`), checked against ``suite`` (:func:`check_demos`) if given."""
    if is_minari(str(spec)):
        from .minari_io import load_minari
        d = load_minari(str(spec)[len(MINARI_PREFIX):], suite=suite)
    else:
        d = load_demos(spec, suite=suite)
    if suite is not None:
        check_demos(d, suite, str(spec))
    return d


_SPACES: dict[str, tuple] = {}


def suite_spaces(suite_name: str):
    """(observation space, action space) of ``suite_name``'s environments (one env built once per process)."""
    if suite_name not in _SPACES:
        from ..envs import get_suite
        suite = get_suite(suite_name)
        env = suite.make_env(suite.scenarios[0])
        try:
            _SPACES[suite_name] = (env.observation_space, env.action_space)
        finally:
            env.close()
    return _SPACES[suite_name]


ACTION_BOX_TOLERANCE = 1e-5
"""How far (absolute) an action may lie outside the action box before a dataset is refused (float rounding)."""


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def check_demos(d: Demos, suite_name: str, source: str) -> None:
    """Refuse (:class:`DatasetError` naming ``source``, the field and the first bad row) demonstrations that
    do not fit ``suite_name``'s task — before any work starts:

    * at least one transition; ``obs`` / ``next_obs`` / ``action`` 2-D floating-point arrays of the suite's
      observation and action sizes, every value finite (``reward`` / ``success`` too);
    * every action inside the suite's action box (± :data:`ACTION_BOX_TOLERANCE`);
    * episode bookkeeping: ``episode`` ids 0, 1, … in order (each episode's rows contiguous), every
      episode ending exactly once (``terminated`` or ``truncated`` on its last row and on no other; a
      :func:`subsample`-d file's time-limited episodes may end on no kept row), never both flags on one row;
    * ``scenario`` ids known to the suite (names in ``meta["all_scenarios"]`` that the suite has), one
      scenario per episode."""
    def fail(what):
        return DatasetError(f"demonstrations {source}: {what}")

    n = len(d.obs)
    if n == 0:
        raise fail("hold no transitions (an empty dataset)")
    obs_space, act_space = suite_spaces(suite_name)
    for key, space in (("obs", obs_space), ("next_obs", obs_space), ("action", act_space)):
        v = getattr(d, key)
        if not np.issubdtype(v.dtype, np.floating):
            raise fail(f"field {key!r} has dtype {v.dtype}; floating-point values are expected")
        want = space.shape[0]
        if v.ndim != 2 or v.shape[1] != want:
            raise fail(f"field {key!r} has shape {v.shape}; suite {suite_name}'s "
                       f"{'actions' if key == 'action' else 'observations'} have {want} dimensions, "
                       f"so ({n}, {want}) is expected")
    for key in ("obs", "next_obs", "action", "reward", "success"):
        v = np.asarray(getattr(d, key), np.float64)
        bad = ~np.isfinite(v.reshape(n, -1)).all(1)
        if bad.any():
            i = _first(bad)
            raise fail(f"field {key!r} holds a non-finite value (NaN or inf) at row {i} (episode {int(d.episode[i])})")
    low, high = act_space.low, act_space.high
    out = ((d.action < low - ACTION_BOX_TOLERANCE) | (d.action > high + ACTION_BOX_TOLERANCE)).any(1)
    if out.any():
        i = _first(out)
        raise fail(f"field 'action' at row {i} (episode {int(d.episode[i])}) is {np.round(d.action[i], 4).tolist()}, "
                   f"outside suite {suite_name}'s action box [{float(low.min()):g}, {float(high.max()):g}]; "
                   f"clip the actions to the box before training on them")
    for key in ("terminated", "truncated"):
        v = getattr(d, key)
        if v.dtype != np.bool_ and not (np.issubdtype(v.dtype, np.integer) and np.isin(v, (0, 1)).all()):
            raise fail(f"field {key!r} has dtype {v.dtype} (values {np.unique(v)[:4].tolist()}); booleans are expected")
    for key in ("episode", "scenario"):
        if not np.issubdtype(getattr(d, key).dtype, np.integer):
            raise fail(f"field {key!r} has dtype {getattr(d, key).dtype}; integers are expected")
    ep = d.episode.astype(np.int64)
    step = np.diff(ep)
    if ep[0] != 0 or (step < 0).any() or (step > 1).any():
        i = 0 if ep[0] != 0 else _first((step < 0) | (step > 1)) + 1
        raise fail(f"field 'episode' is not 0, 1, 2, … in order: row {i} has episode {int(ep[i])} after "
                   f"{'the start' if i == 0 else int(ep[i - 1])} (episodes shuffled or interleaved?)")
    term, trunc = d.terminated.astype(bool), d.truncated.astype(bool)
    if (term & trunc).any():
        i = _first(term & trunc)
        raise fail(f"row {i} (episode {int(ep[i])}) is both terminated and truncated")
    last = np.append(step > 0, True)          # the last row of each episode
    ends = term | trunc
    if (ends & ~last).any():
        i = _first(ends & ~last)
        raise fail(f"episode {int(ep[i])} ends (terminated/truncated) at row {i}, before its last row {i + int(np.flatnonzero(last[i:])[0])}")
    if (last & ~ends).any() and not d.meta.get("subsample"):      # a subsampled episode cut by the time limit
        # keeps only its sampled rows (:func:`subsample`), so its last kept row need not be the one that ended it
        i = _first(last & ~ends)
        raise fail(f"episode {int(ep[i])}'s last row {i} is neither terminated nor truncated (an episode cut short?)")
    names = list(d.meta.get("all_scenarios") or [])
    from ..envs import get_suite
    known = get_suite(suite_name).all_scenarios
    unknown = [x for x in names if x not in known]
    if unknown:
        raise fail(f"meta names scenarios {unknown} that suite {suite_name} does not have (it has {list(known)})")
    sc = d.scenario.astype(np.int64)
    bad = (sc < 0) | (sc >= len(names))
    if bad.any():
        i = _first(bad)
        raise fail(f"field 'scenario' is {int(sc[i])} at row {i}; meta lists {len(names)} scenarios (0 … {len(names) - 1})")
    if (np.diff(sc)[~last[:-1]] != 0).any():
        i = _first(np.append(np.diff(sc) != 0, False) & ~last)
        raise fail(f"episode {int(ep[i])} changes scenario at row {i + 1}")


def save_any(demos: Demos, spec: str | Path) -> str:
    """Write to a ``.npz`` path or to ``minari:<dataset-id>``; returns where it went."""
    if is_minari(str(spec)):
        from .minari_io import save_minari
        return str(save_minari(demos, str(spec)[len(MINARI_PREFIX):]))
    return str(save_demos(demos, spec))


def subsample(demos: Demos, every: int, seed: int = 0) -> Demos:
    """DAC's few-demonstration protocol (Kostrikov et al. 2019, after GAIL's): keep every
    ``every``-th transition of each episode from a random offset in [0, every) (drawn per episode
    with ``seed``), and always the episode's terminal transition, which carries the absorbing-state
    information (an episode cut by the time limit keeps only its sampled rows). Each kept row keeps
    its own real s_{t+1} and flags, so (s, a, s') and terminated/truncated stay exact; what is lost is
    the sequence: consecutive kept rows are ``every`` steps apart. GAIL/EAIRL/BC read transitions
    only; the posterior methods (DIGAIL/SEAIRL) read each episode's kept rows as a sequence with a
    time step of ``every`` (our interpretation: the paper has no few-demonstration setting).
    ``meta["subsample"]`` records what was done; the per-episode returns stay the full episodes'."""
    if every < 1:
        raise DatasetError(f"--subsample must be >= 1 (got {every})")
    if every == 1:
        return demos
    rng = np.random.default_rng(seed)
    keep = []
    for sl in demos.episode_slices():
        n = sl.stop - sl.start
        off = int(rng.integers(min(every, n)))
        rows = set(range(sl.start + off, sl.stop, every))
        if demos.terminated[sl.stop - 1]:
            rows.add(sl.stop - 1)
        keep += sorted(rows)
    keep = np.asarray(keep, int)
    meta = dict(demos.meta, subsample={"every": int(every), "seed": int(seed), "transitions_before": len(demos)})
    return Demos(**{k: getattr(demos, k)[keep] for k in ARRAY_KEYS}, meta=meta)


def select_episodes(demos: Demos, chosen, **meta) -> Demos:
    """The episodes ``chosen`` (indices into ``demos.episode``) of ``demos``, renumbered 0.. in order, with
    the per-episode metadata (returns, successes) restricted to them, ``meta["episodes_per_scenario"]``
    made true again (the kept count, or the per-scenario counts where they differ) and ``meta`` added."""
    chosen = sorted(int(e) for e in chosen)
    rows = np.isin(demos.episode, chosen)
    renum = {e: i for i, e in enumerate(chosen)}
    arr = {k: getattr(demos, k)[rows] for k in ARRAY_KEYS}
    arr["episode"] = np.array([renum[int(e)] for e in arr["episode"]], demos.episode.dtype)
    out = dict(demos.meta)
    for key in ("episode_return", "episode_success"):
        if isinstance(out.get(key), list) and len(out[key]) == demos.num_episodes:
            out[key] = [out[key][e] for e in chosen]
    per = {int(k): len(np.unique(arr["episode"][arr["scenario"] == k])) for k in np.unique(demos.scenario)}
    counts = sorted(set(per.values()))
    out["episodes_per_scenario"] = counts[0] if len(counts) == 1 else [per[k] for k in sorted(per)]
    out.update(meta)
    return Demos(**arr, meta=out)


FINGERPRINTED = ("obs", "action", "next_obs", "terminated", "truncated", "scenario", "episode")
"""The rows :func:`fingerprint` hashes: what the algorithms read of a demonstrations set (not its reward, success
or true phase, which only reports use)."""


def fingerprint(demos: Demos) -> str:
    """SHA-256 (hex) of the rows a session learns from (:data:`FINGERPRINTED`, each array's dtype, shape and bytes
    in that order): two sessions with the same fingerprint were given the same demonstrations, whatever the file
    was called or held besides."""
    import hashlib
    h = hashlib.sha256()
    for key in FINGERPRINTED:
        x = np.ascontiguousarray(getattr(demos, key))
        h.update(f"{key}:{x.dtype.str}:{x.shape};".encode())
        h.update(x.tobytes())
    return h.hexdigest()


def demos_summary(demos: Demos, path: str = "") -> dict:
    """What a session learned from (its ``demos.json``): the file, the expert's episodes per scenario name,
    the number of transitions, the rows' :func:`fingerprint` and (where the file records them) the expert's level
    over those episodes (:func:`level_of`)."""
    names = list(demos.meta.get("all_scenarios") or [])
    per = {}
    for k in np.unique(demos.scenario):
        per[names[int(k)] if int(k) < len(names) else str(int(k))] = int(len(np.unique(demos.episode[demos.scenario == k])))
    out = {"file": str(path), "episodes_per_scenario": per, "transitions": int(len(demos.scenario)),
           "sha256": fingerprint(demos)}
    level = level_of(demos.meta)
    return out if level is None else {**out, "expert_level": level}


def first_episodes(demos: Demos, per_scenario: int) -> Demos:
    """The first ``per_scenario`` episodes of each scenario (episode indices renumbered 0..)."""
    chosen = []
    for k in np.unique(demos.scenario):
        chosen += np.unique(demos.episode[demos.scenario == k])[:per_scenario].tolist()
    return select_episodes(demos, chosen)


def fell(demos: Demos) -> list[int]:
    """The episodes that end in a termination before the time limit: on a locomotion suite (metric
    ``return``: Hopper, Walker2d, gym: ids) the robot fell, the only way its episodes end early."""
    return [int(demos.episode[sl.start]) for sl in demos.episode_slices()
            if demos.terminated[sl.stop - 1] and not demos.truncated[sl.stop - 1]]


def drop_falls(demos: Demos) -> Demos:
    """``demos`` without the episodes in which the expert fell (:func:`fell`), as the manipulation suites
    discard the expert's failed episodes (:func:`collect_demos`); ``meta["dropped_falls"]`` records which
    episodes went and their returns, so the file says how good its expert really was. A
    :class:`DatasetError` if every episode fell. Our interpretation for DAC's few-demonstration protocol
    (issue 14): a demonstration that falls is not a demonstration of walking, and "0.9 of the expert"
    needs an expert level that one fall in four episodes does not move by a quarter."""
    gone = set(fell(demos))
    if len(gone) == demos.num_episodes:
        raise DatasetError(f"every one of the {demos.num_episodes} demonstration episodes ends in a fall "
                           "(terminated before the time limit): nothing is left after --drop-falls")
    rets = demos.meta.get("episode_return")
    record = {"episodes": sorted(gone), "of": demos.num_episodes,
              "returns": [float(rets[e]) for e in sorted(gone)] if isinstance(rets, list)
              and len(rets) == demos.num_episodes else None}
    return select_episodes(demos, [e for e in range(demos.num_episodes) if e not in gone], dropped_falls=record)


def collect_demos(suite_name: str, episodes_per_scenario: int, seed: int = 0,
                  scenarios: tuple[str, ...] | None = None, progress: bool = True,
                  keep_failed: bool = False, drop_falls: bool = False, episode_length: int = 0) -> Demos:
    """Roll out the suite's experts: ``episodes_per_scenario`` episodes of each scenario, each truncated at
    ``episode_length`` steps (0 = the suite's own horizon; recorded in ``meta["episode_length"]``).

    Attempt ``j`` of scenario ``k`` uses environment seed ``seed + 1000 * k + j``;
    the expert acts deterministically. ML5 demonstrations cover its train scenarios only.
    On manipulation suites an episode whose expert never succeeds is discarded and
    the next seed tried (unless ``keep_failed``); ``meta["discarded_episodes"]``
    counts them per scenario, so the dataset says how good its expert really was. With ``drop_falls``
    (locomotion suites) an episode in which the expert falls is discarded the same way (:func:`drop_falls`).
    """
    from seairl.envs import get_suite, gym_id
    from seairl.experts import get_expert

    get_suite(suite_name)               # an unknown name / gym id is an error naming it first
    if gym_id(suite_name) is not None:
        raise DatasetError(f"suite {suite_name} has no built-in expert: make demonstrations with "
                           f"`seairl demos --suite {suite_name} --from-sb3 MODEL.zip --episodes N --out FILE.npz` "
                           f"or bring a Minari dataset (`--demos minari:<dataset-id>`)")
    if episodes_per_scenario < 1:
        raise ValueError(f"--episodes-per-scenario must be >= 1, got {episodes_per_scenario}")
    if episode_length < 0:
        raise ValueError(f"--episode-length must be >= 0 (0 = the suite's own), got {episode_length}")
    suite = get_suite(suite_name, episode_length=episode_length)
    names = suite.resolve_scenarios(scenarios)
    phase_names = {}

    def actor(name, env):
        expert = get_expert(suite_name, name)
        phase_names[name] = list(expert.phase_names)
        return expert

    def discard(term, trunc, succ):
        return (suite.metric == "success" and succ < 1.0 and not keep_failed) or (drop_falls and term and not trunc)

    def give_up(name, n, attempts):
        short = f" in {suite.episode_length}-step episodes (--episode-length; --keep-failed keeps them)" \
            if episode_length else ""
        return RuntimeError(f"expert of {name} failed {n} of {attempts} episodes{short}")

    episodes, ep_returns, ep_success, discarded = roll_demos(suite, names, episodes_per_scenario, seed, actor,
                                                             discard, give_up, progress, f"demos {suite_name}")
    meta = {"suite": suite_name, "scenarios": list(names), "all_scenarios": list(suite.all_scenarios),
            "episodes_per_scenario": episodes_per_scenario, "seed": seed,
            "episode_length": suite.episode_length, "append_task_id": suite.append_task_id,
            "phase_names": phase_names, "episode_return": ep_returns,
            "episode_success": ep_success, "discarded_episodes": discarded,
            "keep_failed": keep_failed, "drop_falls": drop_falls, "created_unix": time.time(),
            "command": " ".join(sys.argv)}
    return demos_from_episodes(episodes, meta)


def default_demos_path(suite_name: str) -> Path:
    """``data/<suite>_demos.npz``: where a config without ``demos`` reads its demonstrations."""
    from seairl.envs import suite_slug
    return Path(f"data/{suite_slug(suite_name)}_demos.npz")


def check_made_demos(path: str | Path, suite: str, episodes_per_scenario: int) -> None:
    """A demonstrations file the project makes and then reuses by its name (``data/<suite>_demos.npz``,
    the grid's ``data/<suite>_demos_<n>ep.npz``) must hold what its name promises: the suite's expert
    demonstrations of all its train scenarios, ``episodes_per_scenario`` each, not subsampled — else a
    run (and its config.json, the grid's report) would say 20 demonstrations where it trained on, e.g.,
    4 subsampled ones written over that name. A :class:`DatasetError` naming the file, what it holds
    and what to do; a file without that metadata (imported, SB3-made) is refused the same way."""
    from seairl.envs import get_suite

    d = load_demos(path, suite=suite)
    m = d.meta
    held = m.get("episodes_per_scenario")
    want_scen = set(get_suite(suite).scenarios)
    problems = []
    if held != episodes_per_scenario:
        problems.append(f"{held} episodes per scenario (this run asks for {episodes_per_scenario})")
    if m.get("subsample"):
        problems.append(f"every {m['subsample'].get('every')}th transition only (subsampled)")
    if m.get("dropped_falls") or m.get("drop_falls"):
        problems.append("the expert's episodes that fell left out (--drop-falls)")
    if set(m.get("scenarios", [])) != want_scen:
        problems.append(f"scenarios {sorted(m.get('scenarios', []))} (the suite's: {sorted(want_scen)})")
    if problems:
        raise DatasetError(
            f"demonstrations file {path}: the file this run reuses by its name holds " + "; ".join(problems)
            + f". To train on other demonstrations, write them under their own name and pass it: `seairl demos --suite "
              f"{suite} --episodes-per-scenario {episodes_per_scenario} --out data/{Path(path).stem}_{episodes_per_scenario}ep.npz` "
              f"and `--demos` that file (a file under another name is never checked); to have this default made again "
              f"with {episodes_per_scenario} per scenario, move {path} away — other runs reuse it under this name.")


def ensure_demos(cfg, progress: bool = True) -> None:
    """Make ``cfg.demos`` if it is the suite's default file (:func:`default_demos_path`) and missing:
    ``cfg.demo_episodes_per_scenario`` episodes per scenario of the built-in expert. What ``seairl train``
    (and the grid, the benches) call before building a :class:`seairl.training.trainer.Trainer`, which only reads
    demonstrations. Any other missing file is left to the trainer's error naming it; a ``gym:`` suite has
    no built-in expert (:class:`DatasetError` saying how to bring demonstrations)."""
    from seairl.envs import gym_id

    spec = cfg.demos or str(default_demos_path(cfg.suite))
    if is_minari(spec) or Path(spec).absolute() != default_demos_path(cfg.suite).absolute():
        return
    if Path(spec).exists():
        if gym_id(cfg.suite) is None:       # a gym: suite's default file is the user's own (no built-in expert)
            check_made_demos(spec, cfg.suite, cfg.demo_episodes_per_scenario)
        return
    if gym_id(cfg.suite) is not None:
        raise DatasetError(f"{spec} does not exist and suite {cfg.suite} has no built-in expert to "
                           f"make it: pass --demos (a .npz from `seairl demos --suite {cfg.suite} "
                           f"--from-sb3 MODEL.zip --episodes N --out FILE.npz`, or minari:<dataset-id>)")
    print(f"making default demonstrations {spec} ({cfg.demo_episodes_per_scenario} episodes per scenario)")
    save_demos(collect_demos(cfg.suite, cfg.demo_episodes_per_scenario, progress=progress), spec)


def load_training_demos(spec: str, suite: str, scenarios) -> Demos:
    """The demonstrations a session trains on: ``spec`` (a ``.npz`` or ``minari:<dataset-id>``,
    :func:`load_any`) of ``suite``, restricted to the episodes of ``scenarios`` (each must have some).
    A missing file is a :class:`DatasetError` naming it and how to make it."""
    if not is_minari(spec) and not Path(spec).exists():
        how = ("`seairl train` makes it, or call seairl.data.demos.ensure_demos(cfg) first"
               if Path(spec) == default_demos_path(suite) else f"make one with `seairl demos --suite {suite} --out {spec}`")
        raise _fail(Path(spec), f"does not exist ({how})")
    d = load_any(spec, suite=suite)
    names = np.array(d.meta["all_scenarios"])[d.scenario]
    missing = set(scenarios) - set(names)
    if missing:
        raise DatasetError(f"demonstrations {spec} have no episodes of {sorted(missing)}")
    keep = np.isin(names, scenarios)
    for k in ("obs", "action", "next_obs", "terminated", "truncated", "scenario", "episode", "true_phase"):
        setattr(d, k, getattr(d, k)[keep])
    return d
