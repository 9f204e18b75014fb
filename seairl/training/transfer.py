"""Transfer phase (ML5, issue 15): a new policy trained on a session's frozen learned reward in the
scenarios it never saw demonstrations of, with the controls that say what the number means.

The policy sees r̂ / σ from the frozen reward, potential and posterior
(:meth:`seairl.core.reward.Reward.policy_reward`) and the frozen posterior's argmax c beside the state:
what :class:`seairl.training.learned_reward.LearnedReward` (the public wrapper) serves one environment,
computed here for the vector of environments in one batch (:class:`TransferRollout`; a test pins it
to the wrapper step by step). **One multi-scenario policy** is trained for the
five transfer scenarios together (each reset draws one, as in phase 1), not one per scenario.

* ``learner``: any of :data:`seairl.core.learners.LEARNERS`, through the learner interface the trainer uses:
  ``ppo`` (:class:`seairl.core.ppo.PPO`) or ``sac`` (:class:`seairl.core.sac.SAC`, the frozen reward stored
  with each transition, since nothing in it moves).
* ``init``: ``phase1`` — the phase-1 policy (its sub-task skills are what should recombine; PPO also
  starts from the phase-1 value net, SAC on a SAC session from its critics); a PPO session's
  unsquashed policy becomes SAC's tanh-squashed one with the same mean net and log-std (the
  iteration-0 evaluation measures that start) — or ``scratch`` (a random policy).
* ``reward``: ``learned`` (the session's r̂), or ``env`` — the **oracle control**: the same learner,
  start, posterior c and budget on the environment's own reward, divided by its standard deviation
  over the first rollout (frozen) so it is on the O(1) scale the learned reward has. It says whether
  the budget is enough at all.
* ``sac_set``: ``FIELD=VALUE`` pairs for SAC's config fields in this run (e.g. ``sac_cql_weight=5``).
* ``scenarios="train"``: the same run on the session's train scenarios — a tuning harness, so
  transfer settings are chosen without looking at a transfer scenario.

Written to ``<session>/transfer/<name>/``: ``evals.parquet`` (the curve: success and return per
transfer scenario at every evaluation), ``metrics.parquet`` (one row per iteration), ``run.json``
(what ran, the start and the end) and ``policy.pt`` (the trained policy, for the reward-correlation
study, :mod:`seairl.analysis.transfer_study`). Evaluations use their own seeds (2,000,000 + …); nothing
here is chosen by them.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from ..core import configure_torch
from ..core.config import transfer_config
from ..envs import session_suite
from .evaluation import evaluate_policy
from ..core.networks import GaussianPolicy, StateLatentNet
from ..core.learners import learner_class, make_learner
from .trainer import action_box
from ..core.reward import Reward, Transitions
from ..io.sessions import load_models, atomic_path, write_json
from ..core.rollout import RolloutStepper, step_envs
from ..io.sessions import claim_folder, session_trash, write_table

INITS = ("phase1", "scratch")
REWARDS = ("learned", "env")
SCENARIO_SETS = ("transfer", "train")
TRANSFER_EVAL_SEED = 2_000_000


@dataclasses.dataclass(frozen=True)
class TransferOptions:
    """What a transfer run does beyond learner, start and reward: its scenarios and ``sac_set``'s
    FIELD=VALUE pairs (see :func:`transfer`'s docstring)."""
    scenarios: str = "transfer"
    sac_set: tuple = ()

    def sac_overrides(self) -> dict:
        """``sac_set``'s FIELD=VALUE pairs as {field: value} (SAC's own config fields only, typed as the
        field; errors name --sac-set and the pair)."""
        import dataclasses as dc

        from ..core.config import RANGES, SAC_ONLY, ConfigError, TrainConfig, check_range
        types = {f.name: f.type for f in dc.fields(TrainConfig)}
        out, fields = {}, list(SAC_ONLY)
        for kv in self.sac_set:
            k, sep, v = str(kv).partition("=")
            k = k.strip().replace("-", "_")
            if not sep or k not in fields:
                raise ConfigError(f"--sac-set {kv!r}: expected FIELD=VALUE with FIELD one of {', '.join(fields)}")
            kind = str(types[k])
            try:
                if "bool" in kind:
                    if v.lower() not in ("true", "false", "1", "0"):
                        raise ValueError(v)
                    out[k] = v.lower() in ("true", "1")
                else:
                    out[k] = int(v) if "int" in kind else float(v)
            except ValueError:
                raise ConfigError(f"--sac-set {kv!r}: {v!r} is not a {kind}") from None
            if k in RANGES:
                try:
                    check_range(k, out[k], *RANGES[k])
                except ConfigError as e:
                    raise ConfigError(f"--sac-set {kv!r}: {e}") from None
        return out

    def checked(self, learner: str) -> "TransferOptions":
        """These options validated for ``learner`` (errors name the option)."""
        from ..core.config import LEARNER_FIELDS, ConfigError
        from ..core.learners import learner_class
        learner_class(learner)
        if self.scenarios not in SCENARIO_SETS:
            raise ValueError(f"scenarios must be one of {', '.join(SCENARIO_SETS)}, got {self.scenarios!r}")
        if self.sac_set:
            own = set(LEARNER_FIELDS[learner])
            if not own & set(self.sac_overrides()):
                raise ConfigError(f"--sac-set sets SAC's config fields; --learner {learner} has none")
        return self

    def suffix(self) -> str:
        """The folder name's tail: ``-<field><value>`` per ``--sac-set`` pair, then ``-train``."""
        return ("".join(f"-{k.removeprefix('sac_').replace('_', '')}{v:g}" if not isinstance(v, bool)
                        else f"-{k.removeprefix('sac_').replace('_', '')}{int(v)}" for k, v in self.sac_overrides().items())
                + ("-train" if self.scenarios == "train" else ""))

    def record(self, steps: int) -> dict:
        """What run.json says of them."""
        return {"scenarios": self.scenarios, "sac_set": self.sac_overrides()}


def default_name(init: str, learner: str = "ppo", reward: str = "learned",
                 options: TransferOptions = TransferOptions()) -> str:
    """``transfer/<name>/`` of a run: ``<init>`` for PPO on the learned reward (the grid's), else
    ``[oracle-]<learner>-<init>``; then :meth:`TransferOptions.suffix`."""
    from ..core.learners import DEFAULT_LEARNER
    plain = learner == DEFAULT_LEARNER and reward == "learned"
    name = init if plain else f"{'oracle-' if reward == 'env' else ''}{learner}-{init}"
    return name + options.suffix()


def _claim(session_dir: Path, name: str, overwrite: bool, what: str):
    """Claim ``<session>/transfer/<name>/`` like a session (:func:`seairl.io.sessions.claim_folder`)."""
    return claim_folder(session_dir / "transfer" / name, overwrite=overwrite, what=what,
                        trash_dir=session_trash(session_dir), trash_label=f"{session_dir.name}-transfer-{name}",
                        ways_on=f"Choose another --name, or --overwrite to move it to {session_trash(session_dir)}/ "
                                f"(nothing is deleted).")


def _scenario_rows(res: list[dict], scenarios, **extra) -> list[dict]:
    """One row per scenario of evaluation results ``res``: episodes, success rate, mean return."""
    rows = []
    for scn in scenarios:
        rs = [r for r in res if r["scenario"] == scn]
        rows.append({**extra, "scenario": scn, "episodes": len(rs),
                     "success_rate": float(np.mean([r["success"] for r in rs])),
                     "mean_return": float(np.mean([r["return"] for r in rs]))})
    return rows


def transfer(session_dir: Path, steps: int = 100_000, init: str = "phase1", seed: int = 0,
             eval_every: int = 10, eval_episodes: int | None = None, progress: bool = True,
             checkpoint=None, final_episodes: int | None = None, name: str | None = None,
             overwrite: bool = False, learner: str = "ppo", reward: str = "learned",
             eval_seed: int = TRANSFER_EVAL_SEED, scenarios: str = "transfer", sac_set=()) -> dict:
    """Train a policy with ``learner`` on ``reward`` (``learned``, or ``env`` = the oracle) in the
    transfer scenarios from ``init``; evaluates at the start, every ``eval_every`` iterations with
    ``eval_episodes`` per scenario and at the end with ``final_episodes`` (default: the same), on
    positions drawn from ``eval_seed`` (the reported runs' 2,000,000; a budget search uses other, tuning
    positions, so no reported evaluation is looked at).

    ``scenarios="train"`` runs the same thing on the session's *train* scenarios instead (its
    demonstrated ones): a tuning harness, so that a transfer-phase setting can be chosen where choosing
    looks at no transfer scenario. ``sac_set`` (SAC): ``FIELD=VALUE`` strings setting any of SAC's config
    fields (:data:`SAC_ONLY`, e.g. ``sac_cql_weight=5``) for this run, validated as the session's config
    is; ``sac_init_alpha`` there also restarts a SAC session's saved temperature at that value.

    Results go to ``<session>/transfer/<name>/`` (default: :func:`default_name`), claimed like a session
    (:func:`seairl.io.sessions.claim_folder`): an existing folder is refused unless ``overwrite`` moves
    it to the sessions folder's ``.trash/``; its lock is held while the run goes; a run that fails
    before its first evaluation is written removes the folder it made."""
    from ..core.config import ConfigError, check_range
    check_range("steps", steps, 1)
    check_range("eval_every", eval_every, 0)
    if isinstance(sac_set, str):
        sac_set = (sac_set,)
    opts = TransferOptions(scenarios, tuple(sac_set)).checked(learner)
    models, cfg, st = load_models(session_dir, checkpoint)
    if cfg.algo == "bc":
        raise ConfigError(f"session {session_dir} is behaviour cloning (--algo bc): it learned no reward to transfer. "
                         f"Its policy's zero-shot success is a control: `seairl transfer OTHER_SESSION --controls "
                         f"--bc {session_dir}`")
    # PPO sees Reward.policy_reward, r̂ / σ as in phase 1 (σ: the session's running reward scale at the
    # checkpoint), so the phase-1 value net it may start from is on the scale of the returns it now fits
    learned = Reward.from_checkpoint(models, cfg, st)
    suite = session_suite(cfg)
    if not suite.transfer_scenarios:
        raise ValueError(f"session {session_dir} is on suite {cfg.suite!r}, which has no transfer "
                         f"scenarios (only ml5 has)")
    configure_torch(cfg.torch_threads)       # as the trainer (1 thread by default: sessions run side by side)
    torch.manual_seed(seed)
    for opt, v, ok in (("--init", init, INITS), ("--reward", reward, REWARDS)):
        if v not in ok:
            raise ValueError(f"{opt} must be one of {', '.join(ok)}, got {v!r}")
    session_dir = Path(session_dir)
    name = name or default_name(init, learner, reward, opts)
    from ..core.config import check_session_name
    check_session_name(name, "--name")
    out_dir = session_dir / "transfer" / name
    claim = _claim(session_dir, name, overwrite, "transfer run")
    try:
        t0 = time.time()
        out = _transfer(learned, cfg, suite, out_dir, steps, init, seed, eval_every, eval_episodes, progress,
                        final_episodes, learner, reward, st, eval_seed, opts)
        out.update(**opts.record(steps), session=str(session_dir), name=name, steps=steps, seed=seed, learner=learner,
                   reward=reward,
                   algo=cfg.algo, session_seed=cfg.seed, wall_time_s=time.time() - t0,
                   checkpoint=str(checkpoint) if checkpoint else "latest")
        write_json(out_dir / "run.json", out)
        return out
    except BaseException:
        if not (out_dir / "evals.parquet").exists():
            claim.abandon()     # nothing written yet worth keeping: the folder this run made goes
        raise
    finally:
        claim.release()


def start_policy(models, cfg, init: str, squash: bool) -> GaussianPolicy:
    """The transfer run's π: a copy of the phase-1 policy (``init="phase1"``; an unsquashed one made
    squashed for SAC with the same mean net and log-std), or a fresh one (``scratch``)."""
    K, S, A = models.latent_dim, models.obs_dim, models.act_dim
    if init == "scratch":
        return GaussianPolicy(S + 1, K, A, tuple(cfg.hidden), cfg.init_log_std, squash=squash)
    policy = copy.deepcopy(models.policy)
    policy.squash = squash
    return policy.requires_grad_(True).train()


TRANSFER_BUFFER_KEYS = {"s": torch.float32, "a": torch.float32, "c": torch.long, "s_next": torch.float32,
                        "c_next": torch.long, "terminal": torch.float32, "env_reward": torch.float32,
                        "r": torch.float32}
"""SAC's replayed transition in the transfer phase: the frozen reward ``r`` the critics learn from is
stored with it (nothing in it moves), the environment's reward beside it (the oracle's source)."""


class TransferRollout:
    """``n`` environments of ``scenarios`` (default: the suite's transfer scenarios; ``suite.make_vec``, env ``i`` seeded ``seed`` × 10,000 + i,
    reset with ``seed``) stepped in one batch with the frozen posterior and reward of ``reward``:
    c_t = argmax Q(s_t, a_{t-1}, c_{t-1}) (zero history at an episode's start), a_t from the transfer
    policy, then the frozen :meth:`Reward.policy_reward` of the whole rollout in one call. Step by
    step this is what ``n`` :class:`~seairl.training.learned_reward.LearnedReward`-wrapped environments
    with the same seeds serve (tests/test_reward_transfer.py pins it): r̂ and c' from the clipped
    action the environment took, c' = c at a terminal step with an absorbing state."""

    def __init__(self, reward: Reward, suite, n: int, seed: int, absorbing: bool, scenarios=None):
        self.reward, self.models, self.n, self.absorbing = reward, reward.models, n, absorbing
        self.envs = suite.make_vec(n, scenarios or suite.transfer_scenarios, seed=seed * 10_000)
        obs, _ = self.envs.reset(seed=seed)
        self.stepper = RolloutStepper(self.models, n, sample_c=False, sample_a=False)
        self.s = self.stepper.features(obs)
        st = self.stepper.latent(self.s)
        self.c, self.log_q = st.c, st.log_q

    @torch.no_grad()
    def collect(self, policy, value, T: int, gen: torch.Generator) -> dict:
        """``T`` steps of every environment with ``policy`` (and ``value``: PPO's V, else None):
        ``[T, n, ·]`` tensors ``s``, ``c`` (one-hot), ``a`` (as sampled), ``logp``, ``v``, ``sn``/``cn``
        (the real s' of every row and its c', what V and SAC read; ``ci``/``cni`` their indices), ``r``
        (the frozen reward),
        ``r_env`` (the environment's), ``term``, ``end``."""
        m, stepper, n = self.models, self.stepper, self.n
        low, high = self.envs.single_action_space.low, self.envs.single_action_space.high
        keys = ("s", "c", "a", "logp", "sn", "cn", "r_env", "term", "end", "a_env", "sn_abs",
                "cn_abs", "log_q", "ci", "cni")
        buf = {k: [] for k in keys}
        for _ in range(T):
            s, c1h = self.s, m.one_hot(self.c)
            if policy.squash:           # SAC's (or a SAC session's) squashed π (a = tanh(u))
                a, logp, _ = policy.sample(s, c1h, generator=gen)
            else:
                dist = policy.dist(s, c1h)
                a = dist.sample()
                logp = dist.log_prob(a).sum(-1)
            e = step_envs(self.envs, a.numpy())         # real s' (final_obs) where an episode ended
            a_env = torch.as_tensor(np.clip(a.numpy(), low, high))
            term = torch.as_tensor(e.terminated, dtype=torch.float32)
            sn = stepper.features(e.real_next)
            stepper.advance(a_env.clone(), c1h.clone())    # (reset below zeroes its rows in place)
            nxt = stepper.latent(sn)                    # c' = argmax Q(s', a_t, c_t)
            cn = m.one_hot(nxt.c)
            absorbing = term.bool() if self.absorbing else torch.zeros(n, dtype=torch.bool)
            sn_abs = sn                                 # s_a's features where the episode terminated
            if absorbing.any():
                sn_abs = sn.clone()
                rows = absorbing.nonzero(as_tuple=True)[0]
                sn_abs[rows] = m.norm.features(torch.as_tensor(np.asarray(e.real_next)[rows.numpy()], dtype=torch.float32),
                                               torch.ones(len(rows)))
            cn_abs = torch.where(absorbing[:, None], c1h, cn)     # s_a keeps the sub-task
            for k, x in (("s", s), ("c", c1h), ("a", a), ("logp", logp), ("sn", sn), ("cn", cn),
                         ("r_env", torch.as_tensor(e.reward, dtype=torch.float32)), ("term", term),
                         ("end", torch.as_tensor(e.done, dtype=torch.float32)), ("a_env", a_env),
                         ("sn_abs", sn_abs), ("cn_abs", cn_abs), ("log_q", self.log_q), ("ci", self.c), ("cni", nxt.c)):
                buf[k].append(x)
            # the next step: where an episode goes on, s' and c' carry over; where one ended, the next
            # episode's first state with a zero history
            self.s, self.c, self.log_q = sn, nxt.c, nxt.log_q
            done = np.flatnonzero(e.done)
            if len(done):
                stepper.reset(rows=done)
                self.s = sn.clone()
                self.s[done] = stepper.features(e.obs[done])
                first = stepper.latent(self.s[done], rows=done)
                self.c, self.log_q = self.c.clone(), self.log_q.clone()
                self.c[done], self.log_q[done] = first.c, first.log_q
        B = {k: torch.stack(x) for k, x in buf.items()}
        flat = lambda x: x.reshape(T * n, *x.shape[2:])
        tr = Transitions(flat(B["s"]), flat(B["a_env"]), flat(B["c"]), flat(B["sn_abs"]), flat(B["cn_abs"]),
                         terminal=flat(B["term"]), log_q=flat(B["log_q"]))
        B["r"] = self.reward.policy_reward(tr).reshape(T, n)
        # V does not move during a rollout: V(s_t, c_t) and V(s', c') of every row in two calls
        zeros = torch.zeros(T, n)
        B["v"] = value(flat(B["s"]), flat(B["c"])).reshape(T, n) if value is not None else zeros
        B["v_next"] = value(flat(B["sn"]), flat(B["cn"])).reshape(T, n) if value is not None else zeros
        return B

    def close(self) -> None:
        self.envs.close()


def _transfer(reward, cfg, suite, out_dir, steps, init, seed, eval_every, eval_episodes, progress,
              final_episodes, learner_name, reward_source, st, eval_seed=TRANSFER_EVAL_SEED,
              opts: TransferOptions = TransferOptions()) -> dict:
    models, scale = reward.models, reward.sigma
    K, S = models.latent_dim, models.obs_dim
    gen = torch.Generator().manual_seed(seed)
    cfg = transfer_config(cfg, learner_name, init)
    if opts.sac_set:
        from ..core.config import check_ranges
        cfg = dataclasses.replace(cfg, **opts.sac_overrides())
        check_ranges(cfg)
    policy = start_policy(models, cfg, init, squash=learner_class(learner_name).squash)
    # PPO's V (the phase-1 one, or fresh), made only for a learner that has one
    value = ((lambda: copy.deepcopy(models.value).requires_grad_(True).train()) if init == "phase1"
             else (lambda: StateLatentNet(S + 1, K, tuple(cfg.hidden))))
    learner = make_learner(learner_name, cfg, models, gen, policy=policy, value=value,
                           action_box=lambda: action_box(cfg.suite), buffer_keys=TRANSFER_BUFFER_KEYS)
    if init == "phase1":        # SAC on a SAC session: its critics fitted the same reward
        learner.load_start(st, restart_alpha="sac_init_alpha" in opts.sac_overrides())
    eval_models = copy.copy(models)
    eval_models._modules = dict(models._modules)   # its own module table: the session's models keep their π
    eval_models.policy = policy                    # Q still drives c at evaluation
    N, T = cfg.num_envs, learner.rollout_steps
    scen = suite.transfer_scenarios if opts.scenarios == "transfer" else suite.resolve_scenarios(cfg.scenarios or None)
    rollout = TransferRollout(reward, suite, N, seed, cfg.absorbing, scen)
    episodes = eval_episodes or cfg.eval_episodes
    metrics, evals = [], []

    def run_eval(it, env_steps, n=episodes):
        res, _ = evaluate_policy(eval_models, suite, scen, n, seed=eval_seed)
        evals.extend(_scenario_rows(res, scen, iteration=it, env_step=env_steps))
        write_table(out_dir / "evals.parquet", evals)
        return float(np.mean([r["success"] for r in res]))

    try:
        succ0 = run_eval(0, 0)
        metrics.append({"iteration": 0, "env_step": 0, "eval/success_rate": succ0})
        iters = math.ceil(steps / (N * T))
        tag = (f"{'oracle ' if reward_source == 'env' else ''}{learner_name}, {init}"
               + (", TRAIN scenarios" if opts.scenarios == "train" else ""))
        bar = tqdm(range(1, iters + 1), desc=f"transfer ({tag})", disable=not progress)
        env_steps, t0 = 0, time.time()
        oracle_scale = None                 # the env reward's std over the first rollout (oracle only)
        for it in bar:
            B = rollout.collect(policy, learner.state_value, T, gen)
            env_steps += N * T
            if reward_source == "env":
                if oracle_scale is None:
                    oracle_scale = max(float(B["r_env"].std()), 1e-8)
                r_learn = B["r_env"] / oracle_scale
            else:       # Reward.policy_reward (÷σ, absorbing tail at terminal steps): the bootstrap is cut there
                r_learn = B["r"]
            flat = lambda x: x.reshape(N * T, *x.shape[2:])
            # the rollout's flat rows, as the trainer's learner sees them (r: the frozen reward it learns from)
            rows = {"s": flat(B["s"]), "c1h": flat(B["c"]), "a": flat(B["a"]), "logp": flat(B["logp"]),
                    "c": flat(B["ci"]), "s_next": flat(B["sn"]), "c_next": flat(B["cni"]), "terminal": flat(B["term"]),
                    "end": flat(B["end"]), "value": flat(B["v"]), "v_next": flat(B["v_next"]),
                    "env_reward": flat(B["r_env"]), "r": flat(r_learn)}
            learner.observe(rows)
            out = learner.stats()
            if learner.ready:
                P = learner.policy_rows(rows)
                out = learner.update(P, P["r"])
            row = {"iteration": it, "env_step": env_steps, "wall_time": time.time() - t0,
                   "reward/r_hat_mean": float(B["r"].mean()) * scale, "reward/scale": scale,
                   "reward/env_mean": float(B["r_env"].mean()),
                   **({"reward/oracle_scale": oracle_scale} if oracle_scale else {}),
                   **{k: float(v.detach()) if torch.is_tensor(v) else float(v) for k, v in out.items()}}
            if (eval_every and it % eval_every == 0) or it == iters:
                row["eval/success_rate"] = run_eval(it, env_steps, final_episodes or episodes if it == iters else episodes)
                bar.set_postfix(success=f"{row['eval/success_rate']:.2f}")
            metrics.append(row)
            write_table(out_dir / "metrics.parquet", metrics)
    finally:
        rollout.close()
    with atomic_path(out_dir / "policy.pt") as tmp:
        torch.save({"policy": policy.state_dict(), "squash": policy.squash}, tmp)
    return {"init": init, "initial_success": succ0, "final_success": metrics[-1]["eval/success_rate"],
            "out": str(out_dir), "env_steps": env_steps, "eval_episodes": episodes, "eval_seed": eval_seed,
            "eval_every": eval_every,
            "final_episodes": final_episodes or episodes}


def find_bc_session(session_dir: Path) -> Path | None:
    """A BC session beside ``session_dir`` (same sessions folder, suite and seed), or None."""
    from ..io.sessions import SessionError, read_config
    session_dir = Path(session_dir)
    cfg = read_config(session_dir)
    grid_name = session_dir.parent / f"bc-{cfg.suite}-s{cfg.seed}"     # the grid's name for it, tried first
    for p in [grid_name] + sorted(session_dir.parent.iterdir()):
        if p == session_dir or not (p / "config.json").is_file():
            continue
        try:
            c = read_config(p)
        except (SessionError, ValueError):
            continue
        if c.algo == "bc" and c.suite == cfg.suite and c.seed == cfg.seed:
            return p
    return None


def zero_shot(session_dir: Path, bc_session: Path | None = None, episodes: int = 10, checkpoint=None,
              name: str = "zero-shot", overwrite: bool = False) -> dict:
    """The zero-shot control: the session's phase-1 policy and (if given) a BC session's policy run
    unchanged on the transfer scenarios (c from the session's posterior for the former, none for BC),
    ``episodes`` per scenario on the transfer evaluation seeds. Writes
    ``<session>/transfer/<name>/evals.parquet`` (a ``policy`` column: ``phase1`` / ``bc``) and
    ``run.json``; claimed like a transfer run."""
    session_dir = Path(session_dir)
    models, cfg, _ = load_models(session_dir, checkpoint)
    suite = session_suite(cfg)
    if not suite.transfer_scenarios:
        raise ValueError(f"session {session_dir} is on suite {cfg.suite!r}, which has no transfer scenarios")
    policies = {"phase1": models}
    if bc_session is not None:
        bc_models, bc_cfg, _ = load_models(bc_session)
        if bc_cfg.suite != cfg.suite:
            raise ValueError(f"--bc {bc_session} was trained on {bc_cfg.suite!r}, not {cfg.suite!r}")
        policies["bc"] = bc_models
    out_dir = session_dir / "transfer" / name
    claim = _claim(session_dir, name, overwrite, "zero-shot evaluation")
    try:
        rows = []
        for pol, m in policies.items():
            res, _ = evaluate_policy(m, suite, suite.transfer_scenarios, episodes, seed=TRANSFER_EVAL_SEED)
            rows.extend(_scenario_rows(res, suite.transfer_scenarios, policy=pol, iteration=0, env_step=0))
        write_table(out_dir / "evals.parquet", rows)
        out = {"session": str(session_dir), "name": name, "algo": cfg.algo, "session_seed": cfg.seed,
               "bc_session": str(bc_session) if bc_session else None, "episodes": episodes,
               **{f"{pol}_success": float(np.mean([r["success_rate"] for r in rows if r["policy"] == pol]))
                  for pol in policies}}
        write_json(out_dir / "run.json", out)
        return out
    except BaseException:
        if not (out_dir / "evals.parquet").exists():
            claim.abandon()
        raise
    finally:
        claim.release()
