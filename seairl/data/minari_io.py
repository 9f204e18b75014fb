"""Demonstrations as Farama Minari datasets, both ways (``minari`` 0.5, local datasets only).

Where they live: Minari's own root, ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``. Nothing
here ever downloads: a dataset that is not on disk is an error saying so.

Writing (``seairl demos --suite S --out minari:<dataset-id>``, :func:`save_minari`): one Minari
episode per demonstration episode, HDF5 storage —

=====================  ==================================================================
Minari field           holds
=====================  ==================================================================
``observations``       s_0 … s_T, **including the final observation** (T + 1 rows)
``actions``            a_0 … a_{T-1}
``rewards``            the environment's reward
``terminations``       the MDP ended at s_{t+1} (e.g. Hopper fell)
``truncations``        the time limit ended the episode at s_{t+1}
``infos/true_phase``   int16, T + 1 rows aligned with ``observations``: row t = the expert's
                       phase when it chose a_t (ground truth for evaluation only), the last
                       row -1; -1 everywhere when not known
``infos/scenario``     int16, T + 1 rows: index into the suite's ``all_scenarios``
``infos/success``      float32, T + 1 rows: the success flag observed with s_t (row 0 = 0)
metadata ``seairl_meta``  the JSON ``meta`` of the ``.npz`` format (suite, scenarios, phase
                       names, per-episode return/success, command)
=====================  ==================================================================

The dataset is built in a hidden staging folder under Minari's root and renamed into place,
so an interrupted write never leaves a dataset that looks complete; an existing id is never
overwritten.

Reading (``seairl train --demos minari:<id>``, ``seairl demos --import minari:<id>``,
:func:`load_minari`): any local dataset whose spaces match the suite's environments.
Refused, with an error naming the dataset and the field (and nothing written): discrete (or
other non-Box) actions, image or other non-flat observations, episodes without their final
observation, observation/action shapes or action bounds that differ from the suite's.
Datasets of other tools have no phases (``true_phase`` = -1) and, for one-scenario suites,
no ``infos/scenario`` (scenario 0); a multi-scenario suite needs ``infos/scenario``.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from .dataset import UNKNOWN_PHASE, DatasetError, Demos, demos_from_episodes

META_KEY = "seairl_meta"


def _name(dataset_id: str) -> str:
    return f"Minari dataset {dataset_id!r}"


def dataset_path(dataset_id: str) -> Path:
    from minari.storage.datasets_root_dir import get_dataset_path
    return Path(get_dataset_path(dataset_id))


def _suite_spaces(suite, scenario):
    env = suite.make_env(scenario)
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def save_minari(demos: Demos, dataset_id: str) -> Path:
    """Write ``demos`` as the local Minari dataset ``dataset_id``; returns its folder."""
    import gymnasium as gym
    from minari.data_collector import EpisodeBuffer
    from minari.namespace import create_namespace, list_local_namespaces
    from minari.storage.datasets_root_dir import get_dataset_path
    from minari.utils import create_dataset_from_buffers
    from minari.dataset.minari_dataset import parse_dataset_id

    from seairl.envs import get_suite, gym_id

    name = _name(dataset_id)
    try:
        namespace = parse_dataset_id(dataset_id)[0]
    except Exception as e:
        raise DatasetError(f"{name}: not a valid Minari id ({e}); use (namespace/)name-v<N>, "
                           f"e.g. seairl/mt10-v0") from e
    target = dataset_path(dataset_id)
    if target.exists():
        raise DatasetError(f"{name} already exists at {target}; choose another id (e.g. a new -v<N>) "
                           f"or remove it yourself (`minari delete {dataset_id}`)")
    suite = get_suite(demos.suite)
    obs_space, act_space = _suite_spaces(suite, demos.meta["scenarios"][0])
    buffers = []
    for i, sl in enumerate(demos.episode_slices()):
        obs, nxt = demos.obs[sl], demos.next_obs[sl]
        if len(obs) > 1 and not np.array_equal(obs[1:], nxt[:-1]):
            raise DatasetError(f"{name}: episode {i} of the demonstrations is not one trajectory "
                               f"(next_obs[t] != obs[t+1]); Minari stores observations once")
        T = len(obs)
        infos = {"true_phase": np.concatenate([demos.true_phase[sl], [UNKNOWN_PHASE]]).astype(np.int16),
                 "scenario": np.full(T + 1, int(demos.scenario[sl][0]), np.int16),
                 "success": np.concatenate([[0.0], demos.success[sl]]).astype(np.float32)}
        buffers.append(EpisodeBuffer(id=i, observations=np.concatenate([obs, nxt[-1:]]).astype(np.float32),
                                     actions=demos.action[sl].astype(np.float32),
                                     rewards=demos.reward[sl].astype(np.float32),
                                     terminations=demos.terminated[sl].astype(bool),
                                     truncations=demos.truncated[sl].astype(bool), infos=infos))
    root = Path(get_dataset_path())
    staging = Path(tempfile.mkdtemp(prefix=".seairl-staging-", dir=root))
    old = os.environ.get("MINARI_DATASETS_PATH")
    env_id = gym_id(demos.suite)
    try:
        os.environ["MINARI_DATASETS_PATH"] = str(staging)       # minari writes under its root: ours, hidden
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ds = create_dataset_from_buffers(
                    dataset_id, buffers, env=gym.spec(env_id) if env_id else None,
                    observation_space=obs_space, action_space=act_space,
                    algorithm_name=demos.meta.get("expert", "seairl built-in expert"), author="seairl",
                    author_email="-", code_permalink="seairl " + " ".join(sys.argv[1:]), data_format="hdf5",
                    description=f"seairl demonstrations of suite {demos.suite} "
                                f"(scenarios: {', '.join(demos.meta['scenarios'])})")
                ds.storage.update_metadata({META_KEY: json.dumps(dict(demos.meta, written_unix=time.time()))})
        finally:
            if old is None:
                os.environ.pop("MINARI_DATASETS_PATH", None)
            else:
                os.environ["MINARI_DATASETS_PATH"] = old
        if namespace is not None and namespace not in list_local_namespaces():
            create_namespace(namespace)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.rename(staging / dataset_id, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _check_space(name: str, field: str, space, want, what: str) -> None:
    import gymnasium as gym

    if isinstance(space, gym.spaces.Discrete) or isinstance(space, gym.spaces.MultiDiscrete) \
            or isinstance(space, gym.spaces.MultiBinary):
        raise DatasetError(f"{name}: field {field} is {space}: discrete {what}s are not supported "
                           f"(seairl imitates continuous control: a 1-D Box)")
    if not isinstance(space, gym.spaces.Box):
        raise DatasetError(f"{name}: field {field} is {space}: seairl needs a flat Box {what}")
    if len(space.shape) != 1:
        kind = "image" if len(space.shape) in (2, 3) else "multi-dimensional"
        raise DatasetError(f"{name}: field {field} is {space}: {kind} {what}s are not supported "
                           f"(seairl needs a flat state vector, a 1-D Box)")
    if space.shape != want.shape:
        raise DatasetError(f"{name}: field {field} has shape {space.shape}, the suite's {what}s have "
                           f"{want.shape} ({want})")
    if what == "action" and not (np.allclose(space.low, want.low) and np.allclose(space.high, want.high)):
        raise DatasetError(f"{name}: field {field} has bounds [{space.low}, {space.high}], the suite's "
                           f"actions [{want.low}, {want.high}]")


def load_minari(dataset_id: str, suite: str | None = None) -> Demos:
    """The local Minari dataset ``dataset_id`` as :class:`Demos` of ``suite`` (default: the suite
    seairl recorded in it). Raises :class:`DatasetError` naming the dataset and the field."""
    import minari
    from minari.storage.datasets_root_dir import get_dataset_path

    from seairl.envs import UnknownNameError, get_suite

    name = _name(dataset_id)
    try:
        ds = minari.load_dataset(dataset_id, download=False)
    except FileNotFoundError as e:
        raise DatasetError(f"{name} is not on this machine (looked in {get_dataset_path()}; set "
                           f"MINARI_DATASETS_PATH to its root). seairl never downloads datasets") from e
    except Exception as e:      # a half-written or foreign folder
        raise DatasetError(f"{name} cannot be read ({type(e).__name__}: {e})") from e
    raw = ds.storage.metadata
    try:
        meta = json.loads(raw[META_KEY]) if META_KEY in raw else None
    except (TypeError, ValueError) as e:
        raise DatasetError(f"{name}: field metadata/{META_KEY} is not JSON ({e})") from e
    suite_name = suite or (meta or {}).get("suite")
    if suite_name is None:
        raise DatasetError(f"{name} was not written by seairl and names no suite: pass --suite "
                           f"(e.g. gym:HalfCheetah-v5) to say which environments it matches")
    if meta is not None and suite is not None and meta.get("suite") != suite:
        raise DatasetError(f"{name}: field metadata/{META_KEY} says suite {meta.get('suite')!r}, not {suite!r}")
    try:
        s = get_suite(suite_name)
    except UnknownNameError as e:
        raise DatasetError(f"{name}: {e}") from e
    scenarios = list(meta["scenarios"]) if meta else list(s.scenarios)
    want_obs, want_act = _suite_spaces(s, scenarios[0])
    _check_space(name, "action_space", ds.action_space, want_act, "action")
    _check_space(name, "observation_space", ds.observation_space, want_obs, "observation")
    episodes, returns, succ = [], [], []
    for ep in ds.iterate_episodes():
        i = ep.id
        obs, act = np.asarray(ep.observations), np.asarray(ep.actions)
        T = len(act)
        if T == 0:
            raise DatasetError(f"{name}: episode {i} has no steps (field actions is empty)")
        if len(obs) != T + 1:
            raise DatasetError(f"{name}: episode {i}: field observations has {len(obs)} rows for {T} actions; "
                               f"the final observation is missing (Minari episodes hold T + 1 observations, "
                               f"and imitation needs s' of the last step)")
        if obs.shape[1:] != want_obs.shape or act.shape[1:] != want_act.shape:
            raise DatasetError(f"{name}: episode {i}: fields observations {obs.shape} / actions {act.shape} do not "
                               f"have the shapes of the dataset's spaces")
        infos = ep.infos or {}

        def info(key, default):
            v = infos.get(key)
            if v is None:
                return default
            v = np.asarray(v)
            if len(v) != T + 1:
                raise DatasetError(f"{name}: episode {i}: field infos/{key} has {len(v)} rows, not {T + 1}")
            return v

        phase = info("true_phase", np.full(T + 1, UNKNOWN_PHASE))[:T]
        scn = info("scenario", None)
        if scn is None:
            if len(s.all_scenarios) > 1:
                raise DatasetError(f"{name}: episode {i} has no field infos/scenario, which suite {suite_name} "
                                   f"({len(s.all_scenarios)} scenarios) needs")
            scn = np.zeros(T + 1, np.int16)
        if not (0 <= int(scn[0]) < len(s.all_scenarios)):
            raise DatasetError(f"{name}: episode {i}: field infos/scenario is {int(scn[0])}, suite {suite_name} "
                               f"has scenarios 0..{len(s.all_scenarios) - 1}")
        success = info("success", np.zeros(T + 1))[1:]
        rew = np.asarray(ep.rewards)
        episodes.append({"obs": obs[:-1], "action": act, "next_obs": obs[1:],
                         "terminated": np.asarray(ep.terminations), "truncated": np.asarray(ep.truncations),
                         "reward": rew, "success": success, "scenario": scn[:T], "true_phase": phase})
        returns.append(float(np.sum(rew, dtype=np.float32)))
        succ.append(float(np.max(success)) if len(success) else 0.0)
    if not episodes:
        raise DatasetError(f"{name} holds no episodes")
    if meta is None:
        all_s = s.all_scenarios
        used = sorted({int(e["scenario"][0]) for e in episodes})
        meta = {"suite": suite_name, "scenarios": [all_s[k] for k in used], "all_scenarios": list(all_s),
                "episode_length": s.episode_length, "append_task_id": s.append_task_id, "phase_names": {},
                "episode_return": returns, "episode_success": succ,
                "expert": raw.get("algorithm_name", "unknown"), "command": ""}
    meta = dict(meta, source=f"minari:{dataset_id}")
    return demos_from_episodes(episodes, meta)
