"""Deterministic evaluation: success per scenario (manipulation) or return (locomotion).

Actions are the policy mean; c_t is the posterior's argmax. Episodes of all
scenarios are stepped in lockstep so the networks see one batch per step.
"""
from __future__ import annotations

import numpy as np
import torch

from ..core.rollout import RolloutStepper


@torch.no_grad()
def run_episodes(models, envs: list, seeds: list[int], deterministic: bool = True,
                 record: bool = False, generator=None) -> tuple[list[dict], list[dict]]:
    """Run one episode in each env; returns (summaries, per-step traces if ``record``).

    A trace holds obs, action, c, log Q, r (unshaped reward), f / discriminator output,
    env reward and success per step, and the MuJoCo body poses are *not* included
    (viewers replay the actions).
    """
    m = models
    n = len(envs)
    first = [e.reset(seed=s) for e, s in zip(envs, seeds)]
    obs = np.stack([o for o, _ in first])
    scen = [i["scenario"] for _, i in first]
    # c_t ~ Q then a_t ~ π (argmax / mean when deterministic), (a_{t-1}, c_{t-1}) per env
    stepper = RolloutStepper(m, n, sample_c=not deterministic, sample_a=not deterministic, generator=generator)
    alive = np.ones(n, bool)
    ret = np.zeros(n); succ = np.zeros(n); length = np.zeros(n, int)
    traces = [{k: [] for k in ("obs", "action", "c", "log_q", "r", "f", "env_reward", "success",
                               "ee", "xpos", "xquat")} for _ in range(n)] if record else None
    if record:
        from ..io.mujoco_scene import end_effector, has_mujoco, moving_bodies, mujoco_of
        from ..core.reward import Reward, Transitions
        reward = Reward(m, m.cfg)          # r and f only (unscaled): σ plays no part
        scene = [has_mujoco(e) for e in envs]          # gym: tasks without MuJoCo record no poses
    lows = [e.action_space.low for e in envs]; highs = [e.action_space.high for e in envs]
    while alive.any():
        idx = np.flatnonzero(alive)
        st = stepper.act(obs[idx], rows=idx)
        s, c, lq, c1h, a = st.s, st.c, st.log_q, st.c1h, st.a
        nxt = obs.copy()
        terms = np.zeros(len(idx), bool)
        for j, i in enumerate(idx):
            if record and not scene[i]:
                traces[i]["bodies"] = np.zeros(0, int)
                traces[i]["xpos"].append(np.zeros((0, 3))); traces[i]["xquat"].append(np.zeros((0, 4)))
            elif record:      # the pose of s_t, before acting
                model, data = mujoco_of(envs[i])
                bodies = traces[i].get("bodies")
                if bodies is None:
                    bodies = traces[i]["bodies"] = moving_bodies(model)
                traces[i]["xpos"].append(np.array(data.xpos[bodies]))
                traces[i]["xquat"].append(np.array(data.xquat[bodies]))
            o, r, term, trunc, info = envs[i].step(np.clip(a[j].numpy(), lows[i], highs[i]))
            nxt[i] = o
            ret[i] += r; length[i] += 1
            succ[i] = max(succ[i], float(info.get("success", 0.0)))
            terms[j] = term
            if record:
                tr = traces[i]
                tr["ee"].append(end_effector(envs[i], obs[i]))
                tr["obs"].append(obs[i]); tr["action"].append(a[j].numpy()); tr["c"].append(int(c[j]))
                tr["log_q"].append(float(lq[j])); tr["env_reward"].append(float(r))
                tr["success"].append(float(info.get("success", 0.0)))
            if term or trunc:
                alive[i] = False
        if record:
            s_next = m.norm.features(torch.as_tensor(nxt[idx], dtype=torch.float32),
                                     torch.as_tensor(terms, dtype=torch.float32) if m.cfg.absorbing else None)
            r_unshaped = reward.base(s, a, c1h)
            f = reward.f(Transitions(s, a, c1h, s_next, c1h))
            for j, i in enumerate(idx):
                traces[i]["r"].append(float(r_unshaped[j])); traces[i]["f"].append(float(f[j]))
        stepper.advance(a, c1h, rows=idx)       # episodes end once here: no reset needed
        obs = nxt
    out = [{"scenario_index": int(scen[i]), "return": float(ret[i]), "success": float(succ[i]),
            "length": int(length[i]), "seed": int(seeds[i])} for i in range(n)]
    if record:
        traces = [{k: np.asarray(v) for k, v in tr.items()} for tr in traces]
        for tr, r in zip(traces, out):
            tr["scenario_index"] = r["scenario_index"]
    return out, traces or []


_EVAL_ENVS: dict[tuple[str, str], list] = {}


def eval_envs(suite, scenario: str, n: int) -> list:
    """``n`` evaluation environments of ``scenario``, built once per process and reused.

    Every episode starts with ``reset(seed=…)``, which fixes the whole initial state, so the seed
    an environment was built with does not matter. Building a Meta-World environment costs
    ~0.1 s and ~19 MB that ``close()`` does not give back (measured: 30 built, closed and rebuilt
    grew the process by 570 MB), so building fresh ones at every evaluation made a 150k-step MT10
    session hold 6 GB. Call :func:`close_eval_envs` to drop them."""
    envs = _EVAL_ENVS.setdefault((repr(suite), scenario), [])
    while len(envs) < n:
        envs.append(suite.make_env(scenario, seed=len(envs)))
    return envs[:n]


def close_eval_envs() -> None:
    """Close and forget every pooled evaluation environment of this process."""
    for envs in _EVAL_ENVS.values():
        for e in envs:
            e.close()
    _EVAL_ENVS.clear()


def evaluate_policy(models, suite, scenarios, episodes: int, seed: int = 1_000_000,
                    record: bool = False, keep_envs: bool = False):
    """``episodes`` deterministic episodes of each scenario (seeds ``seed + 1000 k + j``, the same
    positions at every evaluation so learning curves compare like with like). The environments
    come from this process's pool (:func:`eval_envs`); ``keep_envs`` also returns them (the
    caller may read their MuJoCo models, and must not close them)."""
    envs, seeds, names = [], [], []
    for k, name in enumerate(scenarios):
        envs += eval_envs(suite, name, episodes)
        for j in range(episodes):
            seeds.append(seed + 1000 * k + j)
            names.append(name)
    results, traces = run_episodes(models, envs, seeds, record=record)
    for r, name in zip(results, names):
        r["scenario"] = name
    if keep_envs:
        return results, traces, envs
    return results, traces


def evaluate_session(session, checkpoint: str | None = None, episodes: int = 10, seed: int = 3_000_000,
                     transfer: bool = False, name: str | None = None, models=None, overwrite: bool = False) -> dict:
    """Evaluate a session's checkpoint (``seairl eval``) and write ``<session>/eval/<name>.json``.

    Success rate / mean ± std return per scenario over ``episodes`` deterministic episodes each
    (seeds ``seed + j``, apart from the training and in-training evaluation seeds). With
    ``transfer`` the suite's transfer scenarios are used; ``models`` replaces the checkpoint's
    networks (the transfer phase passes its trained policy). An existing result of the same name
    is refused (:class:`~seairl.io.sessions.SessionExists`, checked before evaluating) unless
    ``overwrite``, which moves it to the sessions folder's ``.trash/``."""
    from pathlib import Path

    from ..envs import session_suite
    from ..io.sessions import (SessionExists, checkpoint_name, load_models, move_to_trash, resolve_checkpoint,
                               session_trash, write_json)

    session = Path(session)
    checkpoint = resolve_checkpoint(session, checkpoint or None)      # "imitation": its file
    m, cfg, st = load_models(session, checkpoint)
    # named after the checkpoint that was read (a running session may have written a newer one since)
    ckpt = checkpoint.name if checkpoint else checkpoint_name(st["iteration"])
    name = name or (Path(ckpt).stem + ("-transfer" if transfer else ""))
    from ..core.config import check_session_name
    check_session_name(name, "--name")
    dst = session / "eval" / f"{name}.json"
    if dst.exists() and not overwrite:
        raise SessionExists(f"{dst} exists (an earlier evaluation); nothing was changed. Choose another "
                            f"--name, or --overwrite to move the old result to {session_trash(session)}/")
    models = models or m
    suite = session_suite(cfg)
    scen = suite.transfer_scenarios if transfer else suite.resolve_scenarios(cfg.scenarios or None)
    res, _ = evaluate_policy(models, suite, scen, episodes, seed)
    per = {}
    for s in scen:
        rs = [r for r in res if r["scenario"] == s]
        per[s] = {"success_rate": float(np.mean([r["success"] for r in rs])),
                  "mean_return": float(np.mean([r["return"] for r in rs])),
                  "std_return": float(np.std([r["return"] for r in rs]))}
    out = {"session": str(session), "checkpoint": ckpt, "iteration": int(st["iteration"]),
           "episodes": episodes, "seed": seed, "metric": suite.metric, "transfer": transfer, "scenarios": per,
           "mean_success_rate": float(np.mean([v["success_rate"] for v in per.values()])),
           "mean_return": float(np.mean([r["return"] for r in res])),
           "std_return": float(np.std([r["return"] for r in res])),
           # every episode in (scenario, j) order — seed ``seed + 1000 k + j`` — so two evaluations of one session
           # on the same positions pair episode by episode (the grid's start and final)
           "per_episode": [{"scenario": r["scenario"], "return": float(r["return"]), "success": float(r["success"])}
                           for r in res]}
    if dst.exists():        # overwrite: the old result goes to the trash, never deleted
        move_to_trash(dst, session_trash(session), f"{session.name}-eval-{name}")
    write_json(dst, out)
    return out


@torch.no_grad()
def policy_movement(session, start: str | None = None, end: str | None = None) -> float:
    """How far the adversarial phase moved the policy from its start: the mean ‖μ_end(s, c) −
    μ_start(s, c)‖ of the deterministic actions over the session's demonstration states (c: the
    frozen posterior's pseudo-labels along each demonstration). ``start``/``end``: checkpoint file
    names (default: the first and the last)."""
    from pathlib import Path

    from ..data.demos import load_any
    from ..core.posterior import infer_latents
    from ..io.sessions import load_models
    from ..io.sessions import list_checkpoints

    session = Path(session)
    ck = list_checkpoints(session)
    m0, cfg, _ = load_models(session, start or ck[0].name)
    m1, _, _ = load_models(session, end or ck[-1].name)
    d = load_any(cfg.demos, suite=cfg.suite)          # a .npz or minari:<dataset-id>
    s = m0.norm.features(torch.as_tensor(d.obs))
    if m0.posterior is not None:
        c, _, _ = infer_latents(m0.posterior, s, torch.as_tensor(d.action), d.episode_slices())
    else:
        c = torch.zeros(len(s), dtype=torch.long)
    c1h = m0.one_hot(c)
    return float((m1.policy.mean_action(s, c1h) - m0.policy.mean_action(s, c1h)).norm(dim=-1).mean())
