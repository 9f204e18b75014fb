"""Transfer phase (ML5): PPO on a session's frozen learned reward, in scenarios without demonstrations.

The environments are the suite's transfer scenarios wrapped in
:class:`seairl.training.learned_reward.LearnedReward` (exactly the public wrapper), so the policy sees
r̂ from the frozen reward, potential and posterior, and the posterior's c in its
observation. The policy starts from the phase-1 policy (``init="phase1"``: its sub-task
skills are what should recombine) or from scratch (the control). The metric is
success on the transfer scenarios. Results go to ``<session>/transfer/<init>/``.
"""
from __future__ import annotations

import copy
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

from ..core.config import transfer_ppo_config
from ..envs import get_suite
from .evaluation import evaluate_policy
from ..core.networks import GaussianPolicy, StateLatentNet
from ..core.ppo import PPO, LearnerBatch
from ..core.reward import Reward
from ..io.sessions import load_models
from .learned_reward import LearnedReward
from ..core.rollout import step_envs
from ..io.sessions import claim_folder, session_trash, write_table


class _WrappedFn:
    def __init__(self, suite, reward, seed):
        self.suite, self.reward, self.seed = suite, reward, seed

    def __call__(self):
        return LearnedReward(self.suite.make_env(transfer=True, seed=self.seed), self.reward)


def transfer(session_dir: Path, steps: int = 100_000, init: str = "phase1", seed: int = 0,
             eval_every: int = 10, eval_episodes: int | None = None, progress: bool = True,
             checkpoint=None, final_episodes: int | None = None, name: str | None = None,
             overwrite: bool = False) -> dict:
    """PPO on the transfer scenarios; evaluates every ``eval_every`` iterations with ``eval_episodes``
    per scenario and at the end with ``final_episodes`` (default: the same).

    Results go to ``<session>/transfer/<name>/`` (default name: ``init``), claimed like a session
    (:func:`seairl.io.sessions.claim_folder`): an existing folder is refused unless ``overwrite`` moves
    it to the sessions folder's ``.trash/``; its lock is held while the run goes; a run that fails
    before its first evaluation is written removes the folder it made."""
    from ..core.config import check_range
    check_range("steps", steps, 1)
    check_range("eval_every", eval_every, 0)
    models, cfg, st = load_models(session_dir, checkpoint)
    # PPO sees Reward.policy_reward, r̂ / σ as in phase 1 (σ: the session's running reward scale at the
    # checkpoint), so the phase-1 value net it may start from is on the scale of the returns it now fits
    reward = Reward.from_checkpoint(models, cfg, st)
    suite = get_suite(cfg.suite)
    if not suite.transfer_scenarios:
        raise ValueError(f"session {session_dir} is on suite {cfg.suite!r}, which has no transfer "
                         f"scenarios (only ml5 has)")
    torch.manual_seed(seed)
    if init not in ("phase1", "scratch"):
        raise ValueError(f"--init must be 'phase1' or 'scratch', got {init!r}")
    session_dir = Path(session_dir)
    name = name or init
    from ..core.config import check_session_name
    check_session_name(name, "--name")
    out_dir = session_dir / "transfer" / name
    claim = claim_folder(out_dir, overwrite=overwrite, what="transfer run", trash_dir=session_trash(session_dir),
                         trash_label=f"{session_dir.name}-transfer-{name}",
                         ways_on=f"Choose another --name, or --overwrite to move it to {session_trash(session_dir)}/ "
                                 f"(nothing is deleted).")
    try:
        return _transfer(reward, cfg, suite, out_dir, steps, init, seed, eval_every, eval_episodes, progress,
                         final_episodes)
    except BaseException:
        if not (out_dir / "evals.parquet").exists():
            claim.abandon()     # nothing written yet worth keeping: the folder this run made goes
        raise
    finally:
        claim.release()


def _transfer(reward, cfg, suite, out_dir, steps, init, seed, eval_every, eval_episodes, progress,
              final_episodes) -> dict:
    models, scale = reward.models, reward.sigma
    K, S, A = models.latent_dim, models.obs_dim, models.act_dim
    feat = S + 1
    gen = torch.Generator().manual_seed(seed)
    if init == "phase1":
        policy, value = copy.deepcopy(models.policy), copy.deepcopy(models.value)
    else:
        policy = GaussianPolicy(feat, K, A, tuple(cfg.hidden), cfg.init_log_std, squash=models.policy.squash)
        value = StateLatentNet(feat, K, tuple(cfg.hidden))
    policy.requires_grad_(True); value.requires_grad_(True)
    cfg = transfer_ppo_config(cfg, init)            # a SAC session's transfer: PPO's rollouts and rates
    learner = PPO(policy, value, cfg, gen)          # the learner of phase 1 (seairl.core.ppo) for PPO sessions
    eval_models = copy.copy(models)
    eval_models.policy = policy                    # Q still drives c at evaluation
    N, T = cfg.num_envs, learner.rollout_steps
    envs = gym.vector.SyncVectorEnv([_WrappedFn(suite, reward, seed * 10_000 + i) for i in range(N)],
                                    autoreset_mode="SameStep")
    episodes = eval_episodes or cfg.eval_episodes
    metrics, evals = [], []

    def run_eval(it, env_steps, n=episodes):
        res, _ = evaluate_policy(eval_models, suite, suite.transfer_scenarios, n, seed=2_000_000)
        for scn in suite.transfer_scenarios:
            rs = [r for r in res if r["scenario"] == scn]
            evals.append({"iteration": it, "env_step": env_steps, "scenario": scn, "episodes": len(rs),
                          "success_rate": float(np.mean([r["success"] for r in rs])),
                          "mean_return": float(np.mean([r["return"] for r in rs]))})
        write_table(out_dir / "evals.parquet", evals)
        return float(np.mean([r["success"] for r in res]))

    def split(o):
        o = torch.as_tensor(o, dtype=torch.float32)
        return models.norm.features(o[:, :S]), o[:, S:]

    obs, _ = envs.reset(seed=seed)
    succ0 = run_eval(0, 0)
    metrics.append({"iteration": 0, "env_step": 0, "eval/success_rate": succ0})
    iters = math.ceil(steps / (N * T))
    bar = tqdm(range(1, iters + 1), desc=f"transfer ({init})", disable=not progress)
    env_steps, t0 = 0, time.time()
    for it in bar:
        buf = {k: [] for k in ("s", "c", "a", "logp", "v", "r", "v_next", "term", "end")}
        for _ in range(T):
            with torch.no_grad():
                s, c1h = split(obs)
                if policy.squash:           # a SAC session's squashed π (a = tanh(u))
                    a, logp, _ = policy.sample(s, c1h)
                else:
                    dist = policy.dist(s, c1h)
                    a = dist.sample()
                    logp = dist.log_prob(a).sum(-1)
                v = value(s, c1h)
            e = step_envs(envs, a.numpy())          # real s' (final_obs) where an episode ended
            r, term, done = e.reward, e.terminated, e.done
            with torch.no_grad():
                sn, cn = split(e.real_next)
                v_next = value(sn, cn)
            for k, x in (("s", s), ("c", c1h), ("a", a), ("logp", logp), ("v", v),
                         ("r", torch.as_tensor(r, dtype=torch.float32)), ("v_next", v_next),
                         ("term", torch.as_tensor(term, dtype=torch.float32)),
                         ("end", torch.as_tensor(done, dtype=torch.float32))):
                buf[k].append(x)
            obs = e.obs
        env_steps += N * T
        B = {k: torch.stack(v) for k, v in buf.items()}
        # B["r"] is Reward.policy_reward (÷σ, absorbing tail at terminal steps): the bootstrap is cut there
        flat = lambda x: x.reshape(N * T, *x.shape[2:])
        st = learner.update(LearnerBatch(flat(B["s"]), flat(B["c"]), flat(B["a"]), flat(B["logp"]), B["r"], B["v"],
                                         B["term"], B["end"], v_next=B["v_next"]))
        row = {"iteration": it, "env_step": env_steps, "wall_time": time.time() - t0,
               "reward/r_hat_mean": float(B["r"].mean()) * scale, "reward/scale": scale,
               **{k: float(v.detach()) for k, v in st.items()}}
        if (eval_every and it % eval_every == 0) or it == iters:
            row["eval/success_rate"] = run_eval(it, env_steps, final_episodes or episodes if it == iters else episodes)
            bar.set_postfix(success=f"{row['eval/success_rate']:.2f}")
        metrics.append(row)
        write_table(out_dir / "metrics.parquet", metrics)
    envs.close()
    return {"init": init, "initial_success": succ0, "final_success": metrics[-1]["eval/success_rate"],
            "out": str(out_dir)}
