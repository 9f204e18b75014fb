"""What a transfer run's learned reward measures (issue 15 items 4-5), read from sessions.

* :func:`reward_correlation` — does the learned reward rank behaviour like the task does? On
  transfer-scenario rollouts of the scripted expert, the phase-1 policy run zero-shot and a transfer
  run's trained policy (``transfer/<name>/policy.pt``), the Pearson and Spearman correlation between
  the session's r̂ (:class:`seairl.training.learned_reward.LearnedReward`'s ``info["r_hat"]``, the
  reward before ÷σ) and the environment's reward per step, and between the episode sums of r̂ and
  the episode's environment return and success.
* :func:`latent_swap` — the paper's Fig. 7: the posterior's c along an expert rollout of each train
  scenario beside its transfer scenario (the "swapping pattern": the transfer scenario recombines
  the train scenario's sub-tasks, so its c sequence should be the train one's reordered), with the
  expert's true phases beside c.

Both are deterministic given their seeds (the transfer evaluation seeds' range is not used:
3,000,000 + …), and neither chooses anything: they describe a finished session.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..core.networks import GaussianPolicy

STUDY_SEED = 3_000_000


def _episode(env, act, seed: int) -> dict:
    """One episode of ``env`` (a LearnedReward) with ``act(obs, env) -> action``."""
    obs, info = env.reset(seed=seed)
    r_hat, env_r, c, success = [], [], [info.get("latent", 0)], 0.0
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(act(obs, env))
        r_hat.append(info["r_hat"]); env_r.append(float(info["env_reward"])); c.append(info.get("latent", 0))
        success = max(success, float(info.get("success", 0.0)))
        done = term or trunc
    return {"r_hat": np.array(r_hat), "env_reward": np.array(env_r), "c": np.array(c[:-1]), "success": success}


def _policy_actor(models, policy: GaussianPolicy):
    S, K = models.obs_dim, models.latent_dim

    @torch.no_grad()
    def act(obs, env):
        o = torch.as_tensor(np.asarray(obs, np.float32))[None]
        s = models.norm.features(o[:, :S])
        c1h = o[:, S:S + K] if K else torch.zeros(1, 0)
        return policy.mean_action(s, c1h)[0].numpy()
    return act


def _expert_actor(scenario: str):
    from ..experts.metaworld_expert import MetaWorldExpert
    ex = MetaWorldExpert(scenario)

    def act(obs, env):
        return ex.act(np.asarray(obs)[:39])[0]
    return act


def load_transfer_policy(run_dir: Path, models) -> GaussianPolicy:
    """The policy a transfer run trained (``policy.pt``), on the session's feature/latent sizes."""
    st = torch.load(Path(run_dir) / "policy.pt", weights_only=True)
    hidden = tuple(w.shape[0] for k, w in st["policy"].items() if k.startswith("mean_net") and k.endswith("weight"))[:-1]
    pol = GaussianPolicy(models.obs_dim + 1, models.latent_dim, models.act_dim, hidden, 0.0, squash=st["squash"])
    pol.load_state_dict(st["policy"])
    return pol.eval()


def _corr(x, y) -> dict:
    from scipy.stats import pearsonr, spearmanr
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return {"pearson": None, "spearman": None, "n": int(len(x))}
    return {"pearson": float(pearsonr(x, y)[0]), "spearman": float(spearmanr(x, y)[0]), "n": int(len(x))}


def reward_correlation(session_dir: Path, run: str | None = None, episodes: int = 2, seed: int = STUDY_SEED) -> dict:
    """Correlations of the session's r̂ with the task on transfer-scenario rollouts (module doc):
    ``episodes`` per scenario for each of ``expert``, ``zero_shot`` (the phase-1 policy) and, with
    ``run`` (a folder name under ``transfer/``), ``trained``. Returns per policy the mean r̂, env
    return and success, and ``step`` (r̂ vs env reward, all steps pooled) / ``episode`` (Σ r̂ vs env
    return and vs success, all episodes pooled) correlations, plus the same pooled over all policies
    (``all``) — the ranking across behaviours of different quality is the question."""
    from ..envs import get_suite
    from ..io.sessions import load_models
    from ..training.learned_reward import LearnedReward

    models, cfg, _ = load_models(session_dir)
    suite = get_suite(cfg.suite)
    reward = LearnedReward.from_session(session_dir, env=suite.make_env(transfer=True)).reward
    actors = {"expert": None, "zero_shot": _policy_actor(models, models.policy)}
    if run:
        actors["trained"] = _policy_actor(models, load_transfer_policy(Path(session_dir) / "transfer" / run, models))
    eps: dict[str, list] = {k: [] for k in actors}
    for k, scn in enumerate(suite.transfer_scenarios):
        env = LearnedReward(suite.make_env(scn, seed=seed + 1000 * k, transfer=True), reward)
        for name, act in actors.items():
            act = act or _expert_actor(scn)
            for j in range(episodes):
                eps[name].append({**_episode(env, act, seed + 1000 * k + j), "scenario": scn})
        env.close()

    def summary(es):
        step_r = np.concatenate([e["r_hat"] for e in es]); step_env = np.concatenate([e["env_reward"] for e in es])
        ep_r = [e["r_hat"].sum() for e in es]
        return {"episodes": len(es), "mean_r_hat_return": float(np.mean(ep_r)),
                "mean_env_return": float(np.mean([e["env_reward"].sum() for e in es])),
                "success": float(np.mean([e["success"] for e in es])),
                "step": _corr(step_r, step_env),
                "episode_env_return": _corr(ep_r, [e["env_reward"].sum() for e in es]),
                "episode_success": _corr(ep_r, [e["success"] for e in es])}
    out = {name: summary(es) for name, es in eps.items()}
    out["all"] = summary([e for es in eps.values() for e in es])
    return {"session": str(session_dir), "algo": cfg.algo, "run": run, "episodes_per_scenario": episodes,
            "policies": out}


def runs(c) -> list[list[int]]:
    """Run-length encoding of a sequence: [[value, length], ...]."""
    c = list(np.asarray(c).tolist())
    out: list[list[int]] = []
    for x in c:
        if out and out[-1][0] == x:
            out[-1][1] += 1
        else:
            out.append([int(x), 1])
    return out


def latent_swap(session_dir: Path, seed: int = STUDY_SEED) -> list[dict]:
    """Fig. 7: per (train, transfer) pair of the suite, one expert episode of each with the
    posterior's c (argmax) and the expert's true phase at every step (run-length encoded in
    ``c_runs`` / ``phase_runs``; the full sequences in ``c`` / ``phase``)."""
    from ..envs import get_suite
    from ..envs.metaworld_suites import ML5_PAIRS
    from ..experts.metaworld_expert import MetaWorldExpert
    from ..io.sessions import load_models, read_config
    from ..training.learned_reward import LearnedReward

    cfg = read_config(session_dir)
    if cfg.suite != "ml5":
        raise ValueError(f"the swapping pattern is ML5's (train/transfer pairs); session {session_dir} is {cfg.suite}")
    models, _, _ = load_models(session_dir)
    if not models.latent_dim:
        raise ValueError(f"session {session_dir} ({cfg.algo}) has no posterior: no c to show")
    suite = get_suite("ml5")
    reward = LearnedReward.from_session(session_dir, env=suite.make_env(transfer=True)).reward
    out = []
    for k, pair in enumerate(ML5_PAIRS):
        row = {"pair": list(pair)}
        for role, scn in zip(("train", "transfer"), pair):
            env = LearnedReward(suite.make_env(scn, seed=seed + 1000 * k, transfer=role == "transfer"), reward)
            ex = MetaWorldExpert(scn)
            obs, info = env.reset(seed=seed + 1000 * k)
            c, phase, success, done = [], [], 0.0, False
            while not done:
                a, ph = ex.act(np.asarray(obs)[:39])
                c.append(info["latent"]); phase.append(int(ph))
                obs, _, term, trunc, info = env.step(a)
                success = max(success, float(info.get("success", 0.0)))
                done = term or trunc
            env.close()
            row[role] = {"scenario": scn, "c": c, "phase": phase, "c_runs": runs(c), "phase_runs": runs(phase),
                         "success": success, "phase_names": list(ex.phase_names)}
        out.append(row)
    return out
