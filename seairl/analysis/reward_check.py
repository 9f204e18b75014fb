"""Does a session's learned reward rank behaviour like the task, where it was learned? (``seairl reward-check``)

Two measurements on the session's own **train** scenarios, neither of which trains anything:

* **The behaviour ladder.** Episodes of behaviours of known, ordered quality — a uniform-random policy,
  the suite's built-in expert with Gaussian action noise of σ = 1.0, 0.6, 0.3, 0.1, a BC session beside
  this one (if there is one), the session's own policy, and the expert — all on the same start
  positions. Each episode's Σ_t of every reward the learner could be given is set beside its true
  return and success:

  - ``r``       the unshaped r_ξ(s,a,c) (GAIL forms: D's logit);
  - ``f``       the shaped f = r_ξ + γΦ'(s',c') − Φ(s,c) (Sec. IV-B; = r for the GAIL forms);
  - ``r_hat``   r̂ of Eq. 13 (f + λ_q log Q, or the GAIL form's −log(1 − D) + λ_q log Q), unscaled;
  - ``learner`` what the learner actually sees: :meth:`seairl.core.reward.Reward.policy_reward`
    (r̂ / σ plus the absorbing tail at a termination), i.e. what :class:`seairl.LearnedReward` serves.

  Per scenario: Spearman's ρ between Σ reward and the environment's return over all the ladder's
  episodes (and with success), and the random policy's mean Σ as a fraction of the expert's.
  ρ = 1: the reward orders behaviour exactly as the task does. A constant reward has no ranking (ρ is
  undefined, reported as None). Beside it, ρ **at a start position** (``spearman_return_paired``): the
  rungs ranked against each other on the same start position, the mean over positions. A term of Σ reward
  that depends on the start position alone (e.g. a per-step offset read off the goal's coordinates, over a
  fixed horizon) changes no policy's preference, yet it moves whole positions up or down in the pooled ρ;
  here it does not count. Terminations still do: rungs that fall at different times collect a per-step
  offset for different numbers of steps.

* **An EPIC-style distance** (Gleave et al. 2021) between the learned reward and the environment's, on
  the ladder's transitions. Both are canonicalised over the coverage distribution D = the ladder's
  transitions,

      C(R)(s,a,s') = R(s,a,s') + E_{(A,S')~D}[γ R(s',A,S') − R(s,A,S')]   (+ a constant),

  which removes any potential shaping γΦ(s') − Φ(s) exactly; the distance is √((1 − ρ_P)/2) of the
  Pearson ρ_P of the canonical rewards over D: 0 for rewards equal up to shaping and a positive scale,
  1/√2 for uncorrelated ones, 1 for opposed ones. Here the "state" is (s, c): c is the posterior's
  along the episode, kept with its state when a tuple is resampled.

  The environment's reward cannot be evaluated off its own transitions, so (A, S') are drawn as pairs
  (a_j, s'_j) of one transition j, and the environment's reward is taken to be a function of (a, s')
  alone — exact for Meta-World (``evaluate_state(obs', a)``) and Fetch (a function of the achieved goal
  at s'); for Gymnasium's Hopper / Walker2d the forward term Δx/dt reads the x-position before the step,
  which the observation omits (its velocity qvel_x(s') is in it), so there it is an approximation. Under
  that assumption R_env(x, a_j, s'_j) = R_env(s_j, a_j, s'_j) for any x, and C(R_env) = R_env + const.
  Drawing (A, S') jointly rather than independently keeps the key property: C(R + γΦ(s') − Φ(s)) = C(R)
  + const for any coverage distribution.

Nothing here chooses anything; the ladder's start positions are seeds 5,000,000 + 1000 k + j (k the
scenario, j the episode: the tuning positions, apart from training, the curves and the final evaluation), the
same for every rung.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from ..core.reward import Reward, Transitions

CHECK_SEED = 5_000_000
"""The ladder's first start position: the project's tuning positions (5,000,000 + …), on which levers are chosen —
never the final evaluation's (3,000,000 + …) nor the in-training curves' (1,000,000 + …)."""
NOISE_LEVELS = (1.0, 0.6, 0.3, 0.1)
LEARNED = ("r", "f", "r_hat", "learner")
"""The learned rewards a session's check sums (module doc); ``env`` is the truth beside them."""
EPIC_REWARDS = ("r", "f")
"""The rewards the EPIC-style distance is computed for: r̂ and the learner's reward add the policy's
−log π / λ log Q terms, which are functions of the current networks, not of the task."""

RewardFn = Callable[[Transitions, torch.Tensor], torch.Tensor]
"""A reward to check: ``fn(transitions, env_reward) -> reward per row``. ``env_reward`` is the
environment's reward of the row's (a, s') (module doc); the learned rewards ignore it."""


@dataclass
class Episode:
    """One ladder episode, the session's posterior run along it: Transitions ``b`` (T rows), the
    environment's reward per step, and the return / success / rung / scenario it is labelled with."""
    rung: str
    scenario: str
    seed: int
    b: Transitions
    env_reward: torch.Tensor
    success: float

    @property
    def env_return(self) -> float:
        return float(self.env_reward.sum())


# --- the rungs ---------------------------------------------------------------------------------------------
class _Random:
    def __init__(self, low, high, seed):
        self.low, self.high, self.rng = low, high, np.random.default_rng(seed)

    def reset(self):
        pass

    def __call__(self, obs, env):
        return self.rng.uniform(self.low, self.high).astype(np.float32)


class _NoisyExpert:
    """The built-in expert's action plus N(0, σ²) per dimension, clipped to the action box (σ = 0: the expert)."""

    def __init__(self, expert, sigma, low, high, seed):
        self.expert, self.sigma, self.low, self.high = expert, sigma, low, high
        self.rng = np.random.default_rng(seed)

    def reset(self):
        self.expert.reset()

    def __call__(self, obs, env):
        a = np.asarray(self.expert.act(obs, env)[0], np.float32)
        if self.sigma:
            a = a + self.rng.normal(0.0, self.sigma, a.shape).astype(np.float32)
        return np.clip(a, self.low, self.high)


class _Policy:
    """A session's policy, deterministic (mean action, c the posterior's argmax), as evaluation runs it."""

    def __init__(self, models, low, high):
        from ..core.rollout import RolloutStepper
        self.models, self.low, self.high = models, low, high
        self.stepper = RolloutStepper(models, 1, sample_c=False, sample_a=False)

    def reset(self):
        self.stepper.reset()

    def __call__(self, obs, env):
        st = self.stepper.act(np.asarray(obs, np.float32)[None])
        self.stepper.advance(st.a, st.c1h)
        return np.clip(st.a[0].numpy(), self.low, self.high)


def _play(env, actor, seed: int) -> dict:
    obs, _ = env.reset(seed=seed)
    actor.reset()
    o, a, r, success, term, done = [obs], [], [], 0.0, False, False
    while not done:
        act = actor(obs, env)
        obs, rew, term, trunc, info = env.step(act)
        o.append(obs); a.append(act); r.append(float(rew))
        success = max(success, float(info.get("success", 0.0)))
        done = term or trunc
    return {"obs": np.asarray(o, np.float32), "action": np.asarray(a, np.float32),
            "env_reward": np.asarray(r, np.float32), "terminated": bool(term), "success": success}


@torch.no_grad()
def _posterior_transitions(models, ep: dict) -> Transitions:
    """The episode as the session's reward reads it: c_t = argmax Q(·|s_t, a_{t−1}, c_{t−1}) along it (as
    :class:`seairl.LearnedReward` infers it), s' with the absorbing state's features where it terminated."""
    from ..core.rollout import RolloutStepper
    obs, act = torch.as_tensor(ep["obs"]), torch.as_tensor(ep["action"])
    T = len(act)
    s_all = models.norm.features(obs)
    stepper = RolloutStepper(models, 1, sample_c=False, sample_a=False)
    c1h, log_q = [], []
    for t in range(T + 1):
        st = stepper.latent(s_all[t:t + 1])
        c1h.append(st.c1h); log_q.append(st.log_q)
        if t < T:
            stepper.advance(act[t:t + 1], st.c1h)
    c1h, log_q = torch.cat(c1h), torch.cat(log_q)
    terminal = torch.zeros(T)
    s_next, cn1h = s_all[1:].clone(), c1h[1:].clone()
    if ep["terminated"]:
        terminal[-1] = 1.0
        if models.cfg.absorbing:       # s' = s_a, which keeps its c (the trainer's convention)
            s_next[-1] = models.absorbing_features(1)[0]
            cn1h[-1] = c1h[T - 1]
    return Transitions(s_all[:-1], act, c1h[:-1], s_next, cn1h, terminal=terminal, log_q=log_q[:-1])


def ladder_actors(suite, models, scenario: str, seed: int, bc_models=None) -> dict:
    """``{rung: actor}`` in ladder order (worst first by construction, not by measurement)."""
    from ..experts import get_expert
    env = suite.make_env(scenario)
    low, high = env.action_space.low, env.action_space.high
    env.close()
    out = {"random": _Random(low, high, seed)}
    for k, sigma in enumerate(NOISE_LEVELS):
        out[f"expert+noise {sigma:g}"] = _NoisyExpert(get_expert(suite.name, scenario), sigma, low, high, seed + 17 * (k + 1))
    if bc_models is not None:
        out["bc"] = _Policy(bc_models, low, high)
    out["policy"] = _Policy(models, low, high)
    out["expert"] = _NoisyExpert(get_expert(suite.name, scenario), 0.0, low, high, seed)
    return out


def collect_ladder(models, suite, scenarios, episodes: int = 2, seed: int = CHECK_SEED, bc_models=None,
                   progress: bool = False) -> list[Episode]:
    """Every rung's ``episodes`` episodes on each scenario (start positions shared by the rungs)."""
    out = []
    todo = [(k, scn) for k, scn in enumerate(scenarios)]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="reward check: ladder", unit="scenario")
    for k, scn in todo:
        base = seed + 1000 * k
        env = suite.make_env(scn, seed=k)     # the positions come from reset(seed=base + j); Meta-World's own
        # construction seed is ×1000 inside the suite and must stay below 2**32
        for rung, actor in ladder_actors(suite, models, scn, base, bc_models).items():
            for j in range(episodes):
                ep = _play(env, actor, base + j)
                out.append(Episode(rung, scn, base + j, _posterior_transitions(models, ep),
                                   torch.as_tensor(ep["env_reward"]), ep["success"]))
        env.close()
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return out


PAID = "paid.json"
"""A re-optimisation run's :func:`paid` (in its folder ``<session>/transfer/<run>/``)."""


def paid(run_dir: Path, episodes: int = 3, oracle: bool = False) -> dict | None:
    """What the frozen reward pays a re-optimised policy, against the expert (issue 50's diagnosis): for a finished
    learned-reward run on the session's train scenarios (``seairl transfer --scenarios train``), ``episodes``
    episodes per scenario of the run's policy (``policy.pt``, deterministic, c the frozen posterior's argmax) and of
    the suite's built-in expert, from the same start positions (the run's evaluation seed + 1000 k + j), each summed
    under what the new policy was trained on (:meth:`seairl.core.reward.Reward.policy_reward` of the checkpoint the
    run froze) beside its return and success. ``ratio`` = the policy's mean Σ / the expert's (None where the expert's
    ≤ 0): well above 1 with a worse return is a reward that is *exploited*; near 1 with a worse return, a policy that
    did not find what the reward pays for. Written to ``<run>/`` :data:`PAID`; None (nothing written) for a
    transfer-scenario run, a suite without a built-in expert, or an oracle run unless ``oracle`` (then: what the
    session's latest learned reward pays the policy the environment's reward trained)."""
    import copy
    import json

    from ..envs import gym_id, session_suite
    from ..experts import get_expert
    from ..io.sessions import load_models, write_json
    from .transfer_study import load_transfer_policy

    run_dir = Path(run_dir)
    info = json.loads((run_dir / "run.json").read_text())
    session = run_dir.parent.parent             # <session>/transfer/<run>
    if info.get("reward") != "learned" and not oracle or info.get("scenarios") != "train":
        return None
    checkpoint = None if info.get("checkpoint", "latest") == "latest" else Path(info["checkpoint"]).name
    models, cfg, st = load_models(session, checkpoint)
    if gym_id(cfg.suite) is not None:
        return None
    fn = learned_rewards(Reward.from_checkpoint(models, cfg, st))["learner"]
    new = copy.deepcopy(models)
    new.policy = load_transfer_policy(run_dir, models)
    suite = session_suite(cfg)
    seed = int(info.get("eval_seed", CHECK_SEED))
    rows = []
    for k, scn in enumerate(suite.resolve_scenarios(cfg.scenarios or None)):
        env = suite.make_env(scn, seed=k)
        low, high = env.action_space.low, env.action_space.high
        for who, actor in (("policy", _Policy(new, low, high)),
                           ("expert", _NoisyExpert(get_expert(suite.name, scn), 0.0, low, high, seed + 1000 * k))):
            for j in range(episodes):
                ep = _play(env, actor, seed + 1000 * k + j)
                rows.append({"who": who, "scenario": scn, "seed": seed + 1000 * k + j,
                             "sum": float(fn(_posterior_transitions(models, ep), None).sum()),
                             "return": float(ep["env_reward"].sum()), "success": ep["success"],
                             "length": int(len(ep["action"]))})
        env.close()
    mean = {w: {m: float(np.mean([r[m] for r in rows if r["who"] == w])) for m in ("sum", "return", "success", "length")}
            for w in ("policy", "expert")}
    out = {"run": run_dir.name, "checkpoint": info.get("checkpoint", "latest"), "episodes_per_scenario": episodes,
           **mean, "ratio": mean["policy"]["sum"] / mean["expert"]["sum"] if mean["expert"]["sum"] > 0 else None,
           "episodes": rows}
    write_json(run_dir / PAID, out)
    return out


# --- the rewards ---------------------------------------------------------------------------------------------
def learned_rewards(reward: Reward) -> dict[str, RewardFn]:
    """The session's rewards (module doc) as :data:`RewardFn`; ``learner`` is
    :meth:`Reward.policy_reward`, exactly what the learner (and :class:`seairl.LearnedReward`) gets."""
    return {"r": lambda b, e: reward.base(b.s, b.a, b.c1h),
            "f": lambda b, e: reward.f(b),
            "r_hat": lambda b, e: reward.r_hat(b),
            "learner": lambda b, e: reward.policy_reward(b)}


def ensemble_rewards(members: list[dict[str, RewardFn]]) -> dict[str, RewardFn]:
    """The mean of several checkpoints' :func:`learned_rewards`, per reward and transition (lever (c) of issue 50:
    an average of the last N discriminators instead of the final one)."""
    return {k: (lambda b, e, k=k: torch.stack([m[k](b, e) for m in members]).mean(0)) for k in members[0]}


def env_reward() -> RewardFn:
    """The environment's own reward, as a :data:`RewardFn` (the known answer: ρ = 1, EPIC 0)."""
    return lambda b, e: e


# --- the numbers ---------------------------------------------------------------------------------------------
def _spearman(x, y) -> float | None:
    from scipy.stats import spearmanr
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    return float(spearmanr(x, y)[0])


def _mean_known(vals) -> float | None:
    """The mean of the values that are not None (None if none is)."""
    vals = [v for v in vals if v is not None]
    return float(np.mean(vals)) if vals else None


def paired_spearman(rows: list[dict], key: str) -> float | None:
    """ρ at a start position (module doc): Spearman of ``row[key]`` with ``row["env_return"]`` over the rungs of
    each start position (rows of one scenario sharing a ``seed``), the mean over positions (None if no position
    ranks: a constant reward)."""
    return _mean_known(_spearman([r[key] for r in rows if r["seed"] == sd], [r["env_return"] for r in rows if r["seed"] == sd])
                       for sd in dict.fromkeys(r["seed"] for r in rows))


def check_summary(chk: dict) -> dict:
    """``chk["summary"]`` of a stored check, with ρ at a start position computed from its episodes where the check
    was written before that measure (the same numbers :func:`check` gives now)."""
    out = {}
    for name, v in chk["summary"].items():
        v = dict(v)
        if "spearman_return_paired" not in v:
            v["spearman_return_paired"] = _mean_known(
                paired_spearman([r for r in chk["episodes"] if r["scenario"] == scn], f"sum_{name}")
                for scn in dict.fromkeys(r["scenario"] for r in chk["episodes"]))
        out[name] = v
    return out


def _cat(bs: list[Transitions]) -> Transitions:
    return Transitions(*(torch.cat([getattr(b, k) for b in bs]) for k in ("s", "a", "c1h", "s_next", "cn1h")),
                       terminal=torch.cat([b.terminal for b in bs]), log_q=torch.cat([b.log_q for b in bs]))


def _rows(b: Transitions, idx) -> Transitions:
    return Transitions(b.s[idx], b.a[idx], b.c1h[idx], b.s_next[idx], b.cn1h[idx],
                       terminal=b.terminal[idx], log_q=b.log_q[idx])


@torch.no_grad()
def canonical(fn: RewardFn, b: Transitions, env_r: torch.Tensor, gamma: float, rows: np.ndarray,
              samples: np.ndarray) -> torch.Tensor:
    """C(R) of the module doc at transitions ``rows`` of ``b``, the expectation over the transitions
    ``samples`` (pairs (a_j, s'_j)), less its constant −γ E[R(S,A,S')] (which no Pearson ρ sees)."""
    n, m = len(rows), len(samples)
    own = fn(_rows(b, rows), env_r[rows])
    j = np.tile(samples, n)                                   # (A, S') = (a_j, s'_j, c'_j), n × m rows

    def expect(s, c1h):                                       # E_j R((s, c), a_j, (s'_j, c'_j)) per row
        x = Transitions(s.repeat_interleave(m, 0), b.a[j], c1h.repeat_interleave(m, 0), b.s_next[j], b.cn1h[j],
                        terminal=b.terminal[j], log_q=torch.zeros(n * m))
        return fn(x, env_r[j]).view(n, m).mean(1)

    return own + gamma * expect(b.s_next[rows], b.cn1h[rows]) - expect(b.s[rows], b.c1h[rows])


def epic_distance(fn: RewardFn, episodes: list[Episode], gamma: float, rows: int = 1000, samples: int = 64,
                  seed: int = 0) -> float | None:
    """√((1 − ρ_P)/2) between C(``fn``) and the environment's reward on the episodes' transitions (module
    doc); None where either is constant on them (no direction to compare)."""
    b, e = _cat([ep.b for ep in episodes]), torch.cat([ep.env_reward for ep in episodes])
    rng = np.random.default_rng(seed)
    N = len(e)
    idx = rng.choice(N, min(rows, N), replace=False)
    smp = rng.choice(N, min(samples, N), replace=False)
    x = canonical(fn, b, e, gamma, idx, smp).double().numpy()
    y = e[idx].double().numpy()               # C(R_env) = R_env + const (module doc)
    if np.ptp(x) < 1e-9 * max(1.0, np.abs(x).max()) or np.ptp(y) == 0:
        return None
    rho = float(np.corrcoef(x, y)[0, 1])
    return float(np.sqrt(max(0.0, 1.0 - rho) / 2.0))


@torch.no_grad()
def check(episodes: list[Episode], rewards: dict[str, RewardFn], gamma: float, epic: tuple[str, ...] = EPIC_REWARDS,
          seed: int = 0) -> dict:
    """The ladder's table and the numbers of the module doc for each reward in ``rewards``.

    Returns ``{"episodes": [row per episode: rung, scenario, seed, env_return, success, length, sum_<name>],
    "rungs": [ladder order], "scenarios": {scn: {name: {spearman_return, spearman_return_paired, spearman_success,
    random_fraction, epic}}}, "summary": {name: the same, the mean over scenarios (None where every scenario's is None)}}``.
    ``random_fraction`` is the random policy's mean Σ / the expert's (None where the expert's Σ ≤ 0: a
    fraction of a non-positive sum says nothing)."""
    rows = []
    for ep in episodes:
        row = {"rung": ep.rung, "scenario": ep.scenario, "seed": ep.seed, "env_return": ep.env_return,
               "success": ep.success, "length": len(ep.env_reward)}
        for name, fn in rewards.items():
            row[f"sum_{name}"] = float(fn(ep.b, ep.env_reward).sum())
        rows.append(row)
    rungs = list(dict.fromkeys(ep.rung for ep in episodes))
    per: dict[str, dict] = {}
    for scn in dict.fromkeys(ep.scenario for ep in episodes):
        rs = [r for r in rows if r["scenario"] == scn]
        eps = [ep for ep in episodes if ep.scenario == scn]
        per[scn] = {}
        for name, fn in rewards.items():
            sums = [r[f"sum_{name}"] for r in rs]
            rand = [r[f"sum_{name}"] for r in rs if r["rung"] == "random"]
            expert = [r[f"sum_{name}"] for r in rs if r["rung"] == "expert"]
            frac = None
            if rand and expert and np.mean(expert) > 0:
                frac = float(np.mean(rand) / np.mean(expert))
            per[scn][name] = {"spearman_return": _spearman(sums, [r["env_return"] for r in rs]),
                              "spearman_return_paired": paired_spearman(rs, f"sum_{name}"),
                              "spearman_success": _spearman(sums, [r["success"] for r in rs]),
                              "random_fraction": frac,
                              "epic": epic_distance(fn, eps, gamma, seed=seed) if name in epic else None}
    summary = {}
    for name in rewards:
        summary[name] = {}
        for key in ("spearman_return", "spearman_return_paired", "spearman_success", "random_fraction", "epic"):
            summary[name][key] = _mean_known(per[s][name][key] for s in per)
    return {"episodes": rows, "rungs": rungs, "scenarios": per, "summary": summary}


def reward_check(session, checkpoint: str | None = None, episodes: int = 2, seed: int = CHECK_SEED,
                 bc_session: Path | str | None = None, overwrite: bool = False, progress: bool = False,
                 ensemble: int = 1) -> dict:
    """``seairl reward-check``: the ladder and EPIC of the module doc for a session's checkpoint (default
    the latest), written to ``<session>/reward_check/<checkpoint>.json``. An existing result is refused
    (before any episode runs) unless ``overwrite``, which moves it to the sessions folder's ``.trash/``.
    ``ensemble`` N > 1: the rewards are the mean of the N newest checkpoints' up to that one
    (:func:`ensemble_rewards`; the ladder's policy rung is still that checkpoint's policy), written to
    ``<checkpoint>-ensemble<N>.json``; refused unless the session kept N checkpoints there.
    ``bc_session``: the BC rung's session (default: a BC session beside this one with its suite and seed,
    found by :func:`seairl.training.transfer.find_bc_session`; none: no BC rung). Needs no lock."""
    from ..core.config import check_range
    from ..envs import session_suite
    from ..experts import get_expert
    from ..io.sessions import (SessionError, SessionExists, checkpoint_name, load_models, move_to_trash,
                               resolve_checkpoint, session_trash, write_json)
    from ..training.transfer import find_bc_session

    from ..io.checkpoints import list_checkpoints

    check_range("episodes", episodes, 1)
    check_range("seed", seed, 0)
    check_range("ensemble", ensemble, 1)
    session = Path(session)
    checkpoint = resolve_checkpoint(session, checkpoint or None)      # "imitation": its file
    models, cfg, st = load_models(session, checkpoint)
    ckpt = checkpoint.stem if checkpoint else checkpoint_name(st["iteration"]).split(".")[0]
    members = []
    if ensemble > 1:
        kept = [p for p in list_checkpoints(session) if p.stem <= ckpt]
        if len(kept) < ensemble:
            raise SessionError(f"--ensemble {ensemble}: {session}/checkpoints holds {len(kept)} checkpoint(s) up to "
                               f"{ckpt} ({', '.join(p.stem for p in kept) or 'none'}); nothing was run")
        members = kept[-ensemble:]
    dst = session / "reward_check" / (f"{ckpt}-ensemble{ensemble}.json" if members else f"{ckpt}.json")
    if dst.exists() and not overwrite:
        raise SessionExists(f"{dst} exists (an earlier reward check); nothing was changed. "
                            f"Add --overwrite to move the old result to {session_trash(session)}/")
    if cfg.algo == "bc":
        raise SessionError(f"{session} is a BC session: it learned no reward to check")
    suite = session_suite(cfg)
    scenarios = suite.resolve_scenarios(cfg.scenarios or None)
    get_expert(suite.name, scenarios[0])       # a suite without a built-in expert is refused here, before any work
    bc_models = None
    bc_path = Path(bc_session) if bc_session else find_bc_session(session)
    if bc_path is not None:
        bc_models, bc_cfg, _ = load_models(bc_path)
        if bc_cfg.suite != cfg.suite:
            raise SessionError(f"--bc-session {bc_path} was trained on {bc_cfg.suite!r}, not {cfg.suite!r}")
    reward = Reward.from_checkpoint(models, cfg, st)
    rewards = learned_rewards(reward)
    if members:         # Q and the normaliser are frozen after pretraining: every member reads the same c and s
        rewards = ensemble_rewards([learned_rewards(Reward.from_checkpoint(*load_models(session, p))) for p in members])
    eps = collect_ladder(models, suite, scenarios, episodes, seed, bc_models, progress)
    res = check(eps, {**rewards, "env": env_reward()}, cfg.gamma)
    out = {"session": str(session), "algo": cfg.algo, "suite": cfg.suite, "checkpoint": ckpt,
           "ensemble": [p.stem for p in members] or None,
           "iteration": int(st["iteration"]), "episodes_per_rung": episodes, "seed": seed,
           "bc_session": str(bc_path) if bc_path else None, "noise_levels": list(NOISE_LEVELS),
           "reward_form": cfg.reward_form, "sigma": reward.sigma, **res}
    if dst.exists():
        move_to_trash(dst, session_trash(session), f"{session.name}-reward-check-{dst.stem}")
    write_json(dst, out)
    return out
