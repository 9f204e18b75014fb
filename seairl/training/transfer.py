"""Transfer phase (ML5, issue 15): a new policy trained on a session's frozen learned reward in the
scenarios it never saw demonstrations of, with the controls that say what the number means.

The policy sees r̂ / σ from the frozen reward, potential and posterior
(:meth:`seairl.core.reward.Reward.policy_reward`) and the frozen posterior's argmax c beside the state:
what :class:`seairl.training.learned_reward.LearnedReward` (the public wrapper) serves one environment
for the same actions (a test pins it step by step). The run is :class:`FrozenRewardRun` in the one
training loop (:func:`seairl.training.loop.train_loop`) with the one collector
(:class:`seairl.core.rollout.Collector`) — phase 1's, with the reward frozen. **One multi-scenario
policy** is trained for the five transfer scenarios together (each reset draws one, as in phase 1),
not one per scenario.

* ``learner``: any of :data:`seairl.core.learners.LEARNERS`, through the learner interface the trainer uses:
  ``ppo`` (:class:`seairl.core.ppo.PPO`) or ``sac`` (:class:`seairl.core.sac.SAC`, the frozen reward of
  each replayed minibatch computed as phase 1's learner computes it).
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
from ..core.adversarial import transitions
from ..core.learners import learner_class, make_learner
from ..core.reward import Reward
from ..core.rollout import Collector
from ..io.sessions import (IMITATION, atomic_path, claim_folder, load_models, resolve_checkpoint, session_trash,
                           write_json, write_table)
from .loop import learner_metrics, train_loop
from .trainer import action_box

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
    asked, checkpoint = checkpoint, resolve_checkpoint(Path(session_dir), checkpoint)     # "imitation": its file
    models, cfg, st = load_models(session_dir, checkpoint)
    if cfg.algo == "bc":
        raise ConfigError(f"session {session_dir} is behaviour cloning (--algo bc): it learned no reward to transfer. "
                         f"Its policy's zero-shot success is a control: `seairl transfer OTHER_SESSION --controls "
                         f"--bc {session_dir}`")
    # PPO sees Reward.policy_reward, r̂ / σ as in phase 1 (σ: the session's running reward scale at the
    # checkpoint), so the phase-1 value net it may start from is on the scale of the returns it now fits
    learned = Reward.from_checkpoint(models, cfg, st)
    suite = session_suite(cfg)
    if opts.scenarios == "transfer" and not suite.transfer_scenarios:
        raise ConfigError(f"session {session_dir} is on suite {cfg.suite!r}, which has no transfer scenarios (only "
                          f"ml5 has); --scenarios train re-optimises its reward where it was learned")
    configure_torch(cfg.torch_threads)       # as the trainer (1 thread by default: sessions run side by side)
    torch.manual_seed(seed)
    for opt, v, ok in (("--init", init, INITS), ("--reward", reward, REWARDS)):
        if v not in ok:
            raise ValueError(f"{opt} must be one of {', '.join(ok)}, got {v!r}")
    session_dir = Path(session_dir)
    name = name or default_name(init, learner, reward, opts) + (f"-{Path(checkpoint).stem}" if checkpoint else "")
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
                   checkpoint=checkpoint.name if checkpoint else "latest",
                   **({"checkpoint_rule": IMITATION} if str(asked) == IMITATION else {}))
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


class FrozenRewardRun:
    """A new policy trained on a frozen reward: the transfer phase, its oracle and the train-scenario
    harness, through the one loop (:func:`seairl.training.loop.train_loop`), the one collector
    (:class:`seairl.core.rollout.Collector`: ``cfg.num_envs`` environments of ``scenarios``, seeded from
    ``seed``, c_t = argmax of the frozen posterior, a_t ~ π as sampled) and the learner interface.

    Per iteration nothing but π (and V or the critics) learns: the learner observes the rollout and updates on
    its policy rows with the frozen reward of those rows — :meth:`seairl.core.reward.Reward.policy_reward`
    (``source="learned"``: r̂ / σ with the session's σ, + the absorbing tail), exactly what phase 1's learner
    was given for the same rows, or (``source="env"``, the oracle) the environment's reward ÷ its standard
    deviation over the first rollout. Evaluations on ``scenarios`` at ``eval_seed``'s positions are appended
    to ``out_dir/evals.parquet``, one metrics row per iteration to ``metrics.parquet``; π is written to
    ``policy.pt`` at the end."""

    def __init__(self, reward: Reward, cfg, suite, scenarios, out_dir: Path, *, learner: str, init: str, st: dict,
                 source: str = "learned", seed: int = 0, eval_seed: int = TRANSFER_EVAL_SEED, eval_episodes: int = 10,
                 final_episodes: int | None = None, progress: bool = True, restart_alpha: bool = False,
                 tag: str = ""):
        models = reward.models
        self.reward, self.suite, self.scenarios, self.out_dir, self.source = reward, suite, scenarios, out_dir, source
        # the collector's c is the frozen posterior's argmax (as LearnedReward serves it), seeded by this run
        self.cfg = cfg = dataclasses.replace(cfg, seed=seed, posterior_sample=False)
        self.gen = torch.Generator().manual_seed(seed)
        self.policy = policy = start_policy(models, cfg, init, squash=learner_class(learner).squash)
        S, K = models.obs_dim, models.latent_dim
        # PPO's V (the phase-1 one, or fresh), made only for a learner that has one
        value = ((lambda: copy.deepcopy(models.value).requires_grad_(True).train()) if init == "phase1"
                 else (lambda: StateLatentNet(S + 1, K, tuple(cfg.hidden))))
        self.learner = make_learner(learner, cfg, models, self.gen, policy=policy, value=value,
                                    action_box=lambda: action_box(cfg.suite))
        if init == "phase1":        # SAC on a SAC session: its critics fitted the same reward
            self.learner.load_start(st, restart_alpha=restart_alpha)
        # the run's own module table: the session's models (the frozen reward's) keep their π and V;
        # Q and the normaliser are shared, frozen
        self.models = copy.copy(models)
        self.models._modules = dict(models._modules)
        self.models.policy = policy
        if self.learner.state_value is not None:      # the collector evaluates V(s, c) (PPO)
            self.models.value = self.learner.state_value
        self.collector = Collector(self.models, suite, scenarios, cfg, np.random.default_rng(seed))
        self.eval_seed, self.eval_episodes = eval_seed, eval_episodes
        self.final_episodes = final_episodes or eval_episodes
        self.iteration, self.env_steps, self.wall_time = 0, 0, 0.0
        self.oracle_scale: float | None = None      # the environment reward's std over the first rollout (oracle)
        self.metrics: list[dict] = []
        self.evals: list[dict] = []
        iters = math.ceil(cfg.steps / (cfg.num_envs * self.learner.rollout_steps))
        self.bar = tqdm(total=iters, desc=f"transfer ({tag})", disable=not progress)

    # ------------------------------------------------------------------ the loop's steps
    def start(self) -> float:
        """The iteration-0 evaluation (the start policy); its success rate."""
        succ = self._evaluate(0, self.eval_episodes)
        self.metrics.append({"iteration": 0, "env_step": 0, "eval/success_rate": succ})
        write_table(self.out_dir / "metrics.parquet", self.metrics)
        return succ

    def collect(self):
        b = self.collector.collect(self.learner.rollout_steps, self.iteration, self.env_steps)
        self.env_steps += b.T * b.N
        return b

    def frozen_reward(self, rows: dict, r_hat: torch.Tensor | None = None) -> torch.Tensor:
        """What the learner is given for ``rows``: the frozen :meth:`Reward.policy_reward` (``r_hat``: their r̂,
        if already computed), or the oracle's environment reward ÷ its std over the first rollout."""
        if self.source == "env":
            return rows["env_reward"] / self.oracle_scale
        return self.reward.policy_reward(transitions(rows), r_hat=r_hat)

    def update(self, b) -> dict:
        f = b.rows(self.models)
        learner = self.learner
        learner.observe(f)
        stats = learner.stats()
        with torch.no_grad():
            if self.source == "env" and self.oracle_scale is None:      # fixed by the first rollout
                self.oracle_scale = max(float(f["env_reward"].std()), 1e-8)
            r_hat = self.reward.r_hat(transitions(f))
            stats.update({"reward/r_hat_mean": float(r_hat.mean()),
                          "reward/scale": self.reward.sigma, "reward/env_mean": float(f["env_reward"].mean()),
                          **({"reward/oracle_scale": self.oracle_scale} if self.oracle_scale else {})})
            if learner.ready:
                P = learner.policy_rows(f)          # the rollout (PPO: its r̂ reused) or replayed rows (SAC)
                r = self.frozen_reward(P, r_hat if P is f else None)
        if learner.ready:
            stats.update(learner_metrics(learner.update(P, r), self.iteration, self.policy))
        return stats

    def after_update(self) -> None:
        """Nothing: the reward's nets are frozen."""

    def evaluate(self, batch, last: bool) -> dict:
        succ = self._evaluate(self.iteration, self.final_episodes if last else self.eval_episodes)
        if self.suite.metric == "return":       # locomotion: no success criterion, the return is the measure
            ret = np.mean([r["mean_return"] for r in self.evals if r["iteration"] == self.iteration])
            self.bar.set_postfix(mean_return=f"{ret:.0f}")
        else:
            self.bar.set_postfix(success=f"{succ:.2f}")
        return {"eval/success_rate": succ}

    def _evaluate(self, iteration: int, episodes: int) -> float:
        res, _ = evaluate_policy(self.models, self.suite, self.scenarios, episodes, seed=self.eval_seed)
        self.evals.extend(_scenario_rows(res, self.scenarios, iteration=iteration, env_step=self.env_steps))
        write_table(self.out_dir / "evals.parquet", self.evals)
        return float(np.mean([r["success"] for r in res]))

    def log(self, row: dict) -> None:
        self.metrics.append(row)
        write_table(self.out_dir / "metrics.parquet", self.metrics)
        self.bar.update(1)

    def save(self) -> None:
        """π (and whether it is squashed) to ``policy.pt``."""
        with atomic_path(self.out_dir / "policy.pt") as tmp:
            torch.save({"policy": self.policy.state_dict(), "squash": self.policy.squash}, tmp)

    def close(self) -> None:
        self.collector.close()
        self.bar.close()


def _transfer(reward, cfg, suite, out_dir, steps, init, seed, eval_every, eval_episodes, progress,
              final_episodes, learner_name, reward_source, st, eval_seed=TRANSFER_EVAL_SEED,
              opts: TransferOptions = TransferOptions()) -> dict:
    cfg = dataclasses.replace(transfer_config(cfg, learner_name, init), steps=steps)
    if opts.sac_set:
        from ..core.config import check_ranges
        cfg = dataclasses.replace(cfg, **opts.sac_overrides())
        check_ranges(cfg)
    scen = suite.transfer_scenarios if opts.scenarios == "transfer" else suite.resolve_scenarios(cfg.scenarios or None)
    episodes = eval_episodes or cfg.eval_episodes
    tag = (f"{'oracle ' if reward_source == 'env' else ''}{learner_name}, {init}"
           + (", TRAIN scenarios" if opts.scenarios == "train" else ""))
    run = FrozenRewardRun(reward, cfg, suite, scen, out_dir, learner=learner_name, init=init, st=st,
                          source=reward_source, seed=seed, eval_seed=eval_seed, eval_episodes=episodes,
                          final_episodes=final_episodes, progress=progress,
                          restart_alpha="sac_init_alpha" in opts.sac_overrides(), tag=tag)
    try:
        succ0 = run.start()
        last = train_loop(run, steps, eval_every, checkpoint_every=0)
    finally:
        run.close()
    final = [r for r in run.evals if r["iteration"] == run.iteration]
    return {"init": init, "initial_success": succ0, "final_success": last["eval/success_rate"],
            "final_return": float(np.mean([r["mean_return"] for r in final])) if final else None,
            "out": str(out_dir), "env_steps": run.env_steps, "eval_episodes": episodes, "eval_seed": eval_seed,
            "eval_every": eval_every, "final_episodes": final_episodes or episodes}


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
