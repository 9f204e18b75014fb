"""Does the sub-task posterior find the sub-tasks? (``seairl posterior-check``)

On a session's own demonstrations (the expert episodes it was trained on, restricted to its scenarios), the
frozen posterior Q is run along every episode as the trainer labels them (c_t = argmax Q(·|s_t, a_{t−1},
c_{t−1}), :func:`seairl.core.posterior.infer_latents`), and c is set beside the expert's true phases:

* **agreement**: NMI and ARI of c with the true phase (the phase index, as the report's), and NMI with
  (scenario, phase) pairs;
* **floors**: the same scores of clusterings that know nothing about time or sub-tasks, on the same rows —
  k-means on the actions, and on standardised (s, a), each with K = the session's latent_dim and with K = the
  number of true phases (seeded, n_init 4). A posterior that does not clear them finds no more structure than
  a plain clustering of the data;
* **within a scenario**: the same NMI and floors on each scenario's rows alone (scenarios with two or more
  phases), averaged over scenarios. The pooled NMI scores c against the phase *index*, which says that branch k
  of one scripted expert is the same sub-task as branch k of another; a c that finds every scenario's segments
  but names them differently from one scenario to the next scores low there and 1 here. The floors are
  fitted per scenario too (K = latent_dim and K = that scenario's number of phases);
* **segments** per episode: the number of runs of c and of the true phase (their ratio is the
  over-segmentation; 1 = as many segments as phases), c's switches per 100 steps, and the share of the
  expert's steps each c value takes (a value under 2 % is "dead").

Rows whose phase is unknown (−1: SB3 experts, other tools' datasets) are left out of the phase scores; a
dataset without any phase gets ``has_ground_truth: False`` and no agreement numbers. Nothing is chosen here.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

DEAD_SHARE = 0.02


def runs_per_episode(x: np.ndarray, episode: np.ndarray) -> np.ndarray:
    """The number of runs (maximal constant stretches) of ``x`` in each episode, in episode order."""
    x, episode = np.asarray(x), np.asarray(episode)
    new = np.ones(len(x), bool)
    new[1:] = (x[1:] != x[:-1]) | (episode[1:] != episode[:-1])
    _, idx = np.unique(episode, return_inverse=True)
    return np.bincount(idx, weights=new).astype(int)


def segment_metrics(c: np.ndarray, phase: np.ndarray, episode: np.ndarray, K: int) -> dict:
    """Segments of c against the true phases' (module doc), over every episode."""
    c, phase, episode = np.asarray(c), np.asarray(phase), np.asarray(episode)
    seg_c = runs_per_episode(c, episode)
    known = phase >= 0
    seg_p = runs_per_episode(phase, episode) if known.all() else None
    _, idx = np.unique(episode, return_inverse=True)
    steps = np.bincount(idx)
    share = np.bincount(c, minlength=max(K, 1)) / len(c)
    return {"c_segments_per_episode": float(seg_c.mean()),
            "phase_segments_per_episode": None if seg_p is None else float(seg_p.mean()),
            "over_segmentation": None if seg_p is None else float(np.mean(seg_c / seg_p)),
            "switches_per_100_steps": float(100 * np.sum(seg_c - 1) / np.sum(np.maximum(steps - 1, 1))),
            "c_share": [float(x) for x in share],
            "dead_values": int(np.sum(share < DEAD_SHARE))}


def agreement(labels: np.ndarray, phase: np.ndarray, scenario: np.ndarray) -> dict:
    """NMI / ARI of ``labels`` with the true phase on the rows whose phase is known: ``nmi`` / ``ari`` against the
    phase index alone (shared sub-tasks share an index across scenarios; the report's NMI(c, phase)), and
    ``nmi_scenario_phase`` against (scenario, phase) pairs."""
    from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score
    phase = np.asarray(phase)
    known = phase >= 0
    if not known.any():
        return {"nmi": None, "ari": None, "nmi_scenario_phase": None}
    lab, ph = np.asarray(labels)[known], phase[known]
    joint = np.asarray(scenario)[known].astype(np.int64) * 100 + ph
    return {"nmi": float(normalized_mutual_info_score(ph, lab)), "ari": float(adjusted_rand_score(ph, lab)),
            "nmi_scenario_phase": float(normalized_mutual_info_score(joint, lab))}


def floors(obs: np.ndarray, action: np.ndarray, phase: np.ndarray, scenario: np.ndarray, ks, seed: int = 0) -> dict:
    """k-means floors (module doc): ``{"kmeans(a) K=k": {nmi, ari}, "kmeans(s,a) K=k": {...}}``."""
    from sklearn.cluster import KMeans
    sa = np.concatenate([obs, action], 1).astype(np.float64)
    sa = (sa - sa.mean(0)) / np.maximum(sa.std(0), 1e-8)
    out = {}
    for k in sorted(set(int(k) for k in ks if 2 <= k <= len(action))):      # (k-means needs k rows at least)
        for name, x in (("kmeans(a)", action.astype(np.float64)), ("kmeans(s,a)", sa)):
            lab = KMeans(n_clusters=k, n_init=4, random_state=seed).fit_predict(x)
            out[f"{name} K={k}"] = agreement(lab, phase, scenario)
    return out


def nmi_per_scenario(labels, phase, scenario) -> dict[str, float]:
    """NMI of ``labels`` with the phase on each scenario's rows of known phase, for the scenarios with two or more
    phases (NMI is undefined with one): {scenario id: NMI}."""
    from sklearn.metrics import normalized_mutual_info_score as nmi
    labels, phase, scenario = np.asarray(labels), np.asarray(phase), np.asarray(scenario)
    out = {}
    for s in np.unique(scenario):
        m = (scenario == s) & (phase >= 0)
        if len(np.unique(phase[m])) >= 2:
            out[str(int(s))] = float(nmi(phase[m], labels[m]))
    return out


def within_scenario(c, phase, scenario, obs, action, K: int, seed: int = 0) -> dict | None:
    """NMI of ``c`` with the phase on each scenario's rows alone, beside the best k-means floor fitted on those rows
    (on the actions and on standardised (s, a), K = ``K`` and K = the scenario's number of phases), averaged over
    the scenarios with two or more known phases (NMI is undefined with one); None if there is no such scenario."""
    phase, scenario = np.asarray(phase), np.asarray(scenario)
    per = {}
    for s, score in nmi_per_scenario(c, phase, scenario).items():
        m = (scenario == int(s)) & (phase >= 0)
        n_ph = len(np.unique(phase[m]))
        fl = floors(np.asarray(obs)[m], np.asarray(action)[m], phase[m], scenario[m], (K, n_ph), seed)
        per[s] = {"phases": n_ph, "nmi": score,
                  "best_floor_nmi": max(v["nmi"] for v in fl.values())}      # (n_ph ≤ rows: never empty)
    if not per:
        return None
    ours, best = (float(np.mean([v[k] for v in per.values()])) for k in ("nmi", "best_floor_nmi"))
    return {"scenarios": len(per), "nmi": ours, "best_floor_nmi": best, "nmi_above_best_floor": ours - best,
            "per_scenario": per}


def expert_latents(models, cfg):
    """(the session's demonstrations restricted to its scenarios, c [N] along their episodes)."""
    from ..core.adversarial import ExpertTransitions
    from ..data.demos import load_training_demos
    from ..envs import session_suite
    scenarios = session_suite(cfg).resolve_scenarios(cfg.scenarios or None)
    d = load_training_demos(cfg.demos, cfg.suite, scenarios)
    return d, ExpertTransitions.label(models, d, cfg.absorbing).c.numpy()     # the trainer's own pseudo-labels


def check(c, phase, scenario, episode, obs, action, K: int, seed: int = 0) -> dict:
    """Agreement, floors and segments (module doc) of labels ``c`` on these rows."""
    phase = np.asarray(phase)
    has = bool((phase >= 0).any())
    n_phases = int(len(np.unique(phase[phase >= 0]))) if has else 0
    per_scn = [len(np.unique(phase[(np.asarray(scenario) == s) & (phase >= 0)])) for s in np.unique(scenario)]
    out = {"has_ground_truth": has, "latent_dim": K, "phases": n_phases,
           "phases_per_scenario": int(max(per_scn)) if has else 0,
           "segments": segment_metrics(c, phase, episode, K)}
    if has:
        out["posterior"] = agreement(c, phase, scenario)
        out["floors"] = floors(obs, action, phase, scenario, (K, out["phases_per_scenario"], n_phases), seed)
        best = max(v["nmi"] for v in out["floors"].values()) if out["floors"] else None
        out["best_floor_nmi"] = best
        out["nmi_above_best_floor"] = None if best is None else out["posterior"]["nmi"] - best
        out["within_scenario"] = within_scenario(c, phase, scenario, obs, action, K, seed)
    return out


def check_demos(demos, c, K: int, seed: int = 0) -> dict:
    """:func:`check` of labels ``c`` on the rows of a demonstrations set (its phases, scenarios, episodes, s, a)."""
    d = demos
    return check(c, d.true_phase, d.scenario, d.episode, d.obs, d.action, K, seed)


def pretrained(cfg):
    """A :class:`~seairl.training.trainer.Trainer` of ``cfg`` after :meth:`~seairl.training.trainer.Trainer.pretrain`
    alone (Q fitted and frozen, the expert's rows labelled; no adversarial step, nothing written but the session
    folder's start), its rollout collector closed."""
    from ..training.trainer import Trainer
    tr = Trainer(cfg, progress=False)
    try:
        tr.pretrain()
    finally:
        tr.collector.close()
    return tr


def check_trainer(trainer, seed: int = 0) -> dict:
    """:func:`check` of a trainer's posterior after :meth:`~seairl.training.trainer.Trainer.pretrain`: c as the trainer
    labelled its demonstrations (its ``expert`` transitions), without writing a session's check."""
    return check_demos(trainer.demos, trainer.expert.c.numpy(), trainer.models.latent_dim, seed)


def posterior_check(session, checkpoint: str | None = None, overwrite: bool = False, seed: int = 0) -> dict:
    """``seairl posterior-check``: :func:`check` on the session's demonstrations, with one episode per scenario's
    c and true-phase sequences (the Latent timeline's strip), written to
    ``<session>/posterior_check/<checkpoint>.json``; an existing result is refused (before any work) unless
    ``overwrite``, which moves it to the sessions folder's ``.trash/``. The posterior is frozen after
    pretraining (Alg. 1), so every checkpoint of a session gives the same c."""
    from ..io.sessions import (SessionError, SessionExists, checkpoint_name, load_models, move_to_trash,
                               read_config, resolve_checkpoint, session_trash, write_json)
    session = Path(session)
    if read_config(session).latent_dim == 0:
        raise SessionError(f"{session} has no sub-task posterior to check (latent_dim 0)")
    checkpoint = resolve_checkpoint(session, checkpoint or None)      # "imitation": its file
    models, cfg, st = load_models(session, checkpoint)
    name = checkpoint.stem if checkpoint else Path(checkpoint_name(st["iteration"])).stem
    dst = session / "posterior_check" / f"{name}.json"
    if dst.exists() and not overwrite:
        raise SessionExists(f"{dst} exists (an earlier posterior check); nothing was changed. "
                            f"Add --overwrite to move the old result to {session_trash(session)}/")
    d, c = expert_latents(models, cfg)
    out = check_demos(d, c, models.latent_dim, seed)
    names = list(d.meta["all_scenarios"])
    strips = {}
    for sl in d.episode_slices():
        scn = names[int(d.scenario[sl.start])]
        if scn not in strips:
            strips[scn] = {"c": c[sl].tolist(), "true_phase": d.true_phase[sl].astype(int).tolist(),
                           "phase_names": list((d.meta.get("phase_names") or {}).get(scn, []))
                           if isinstance(d.meta.get("phase_names"), dict) else []}
    out.update({"session": str(session), "algo": cfg.algo, "suite": cfg.suite, "checkpoint": name,
                "iteration": int(st["iteration"]), "demos": cfg.demos,
                "episodes": int(d.num_episodes), "rows": int(len(d)), "strips": strips})
    if dst.exists():
        move_to_trash(dst, session_trash(session), f"{session.name}-posterior-check-{name}")
    write_json(dst, out)
    return out
