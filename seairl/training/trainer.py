"""One trainer for GAIL, DIGAIL, EAIRL and SEAIRL (Alg. 1); the algorithm is a config preset.

Per iteration of :meth:`Trainer.train` (Alg. 1), each step a part that fits on a screen:

1. collect ``num_envs × rollout_steps`` transitions with c_t ~ Q(·|s_t,a_{t-1},c_{t-1}),
   a_t ~ π(·|s_t,c_t) (:class:`seairl.core.rollout.Collector`);
2. (airl) update Ω with l_q (Eq. 8), then Φ with l_I (Eq. 9) (:class:`seairl.core.adversarial.Empowerment`);
3. update the reward r_ξ with the discriminator BCE, expert = 1, policy = 0
   (:class:`seairl.core.adversarial.Discriminator`);
4. compute the learner's reward with the *updated* reward net
   (:meth:`seairl.core.reward.Reward.policy_reward`: r̂ of Eq. 13, ÷ the running scale σ, plus the
   absorbing tail) and run the learner on it with entropy bonus λ_h H(π), the −λ_I l_I term and the
   optional behaviour-cloning term;
5. every ``target_sync_every`` iterations copy Φ into Φ';

Steps 2-4 are :meth:`Trainer.update`, one path for every learner (:class:`seairl.core.learners.Learner`):
the learner says which rows the reward nets and π learn from. PPO (the paper's): the rollout itself.
``--learner sac`` (DAC-style): the rollout (8 envs × 32 steps) joins SAC's replay buffer, Ω, Φ and r_ξ
learn on replayed transitions, and SAC takes one gradient step per new transition on replayed
minibatches whose reward :meth:`~seairl.core.reward.Reward.policy_reward` recomputes with the updated
networks (:class:`seairl.core.sac.SAC`; its buffer is checkpointed beside the checkpoint).

Then log the row, evaluate every ``eval_every`` iterations and checkpoint
(:class:`seairl.training.recorder.SessionRecorder`). Before the first iteration: Alg. 1 line 2
(:func:`seairl.core.pretraining.initialise`) and the expert's pseudo-labels c.

**Early termination** (Hopper, Walker2d) is modelled with an absorbing state
(Kostrikov et al., DAC): a terminal transition goes to s_a (all-zero features, flag 1),
whose value is exactly V(s_a) = r̂(s_a)/(1 − γ), added to the terminal step's reward as γ V(s_a)
(the learner then cuts its bootstrap there); the discriminator sees policy absorbing samples,
so it decides what ending an episode is worth instead of the episode length deciding.

Demonstrations are read, never made, here: ``seairl train`` makes the default file first
(:func:`seairl.data.demos.ensure_demos`, which Python callers call too).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from ..core.adversarial import Discriminator, Empowerment, ExpertTransitions, TrainingDiverged, bc_weight, transitions
from ..core import configure_torch
from ..core.config import ConfigError, TrainConfig, check_range
from ..data.demos import demos_summary, level_of, load_training_demos, suite_spaces
from ..envs import session_suite
from ..core.models import Models
from ..core.learners import make_learner
from ..core.pretraining import initialise
from .loop import learner_metrics, train_loop
from .recorder import SessionRecorder
from ..core.reward import Reward
from ..core.rollout import Batch, Collector
from ..io.sessions import (ReplayBufferError, append_resume, imitation_target, list_checkpoints, load_checkpoint,
                           read_config, read_replay)

__all__ = ["Trainer", "TrainingDiverged"]


class Trainer:
    """Alg. 1 for every preset. Construction validates the config, demonstrations and scenarios
    and writes nothing; :meth:`train` claims ``sessions_dir/session`` (refusing a folder that holds
    a session unless ``overwrite``, which moves it to ``sessions_dir/.trash/``) and holds its lock
    while it runs. :meth:`pretrain`, :meth:`collect` and :meth:`update` are the loop's steps, public
    for tests and benchmarks."""

    def __init__(self, cfg: TrainConfig, progress: bool = True, overwrite: bool = False, _resuming: bool = False):
        self.cfg = cfg = cfg.resolved()
        self._start = None          # (checkpoint path, state) of --start-from, read before any folder is made
        if cfg.start_from and not _resuming:
            self._start = start_checkpoint(cfg)
            self.cfg = cfg = dataclasses.replace(cfg, start_from=str(self._start[0]))     # recorded: the file used
        self.root = Path(cfg.sessions_dir) / cfg.session
        self.progress, self._resumed = progress, False
        self.recorder = SessionRecorder(self.root, cfg, cfg.latent_dim, overwrite=overwrite)
        if not _resuming:       # refuse before any work
            self.recorder.check_free()
        configure_torch(cfg.torch_threads)
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.suite = session_suite(cfg)
        self.scenarios = self.suite.resolve_scenarios(cfg.scenarios or None)
        self.demos = load_training_demos(cfg.demos, cfg.suite, self.scenarios)
        self.obs_dim, self.act_dim = self.demos.obs.shape[1], self.demos.action.shape[1]
        self.recorder.imitation_target = imitation_target(cfg.suite, level_of(self.demos.meta))
        self.models = m = Models(self.obs_dim, self.act_dim, cfg)
        m.norm.fit(torch.as_tensor(self.demos.obs))
        if self._start is not None:     # the earlier session's networks and normaliser (Q stays frozen)
            try:
                m.load_state_dict(self._start[1]["models"])
            except RuntimeError as e:
                raise ConfigError(f"--start-from {self._start[0]}: its networks do not fit this run's "
                                  f"({str(e).splitlines()[0]})") from None
        self.reward = Reward(m, cfg)          # r_ξ (shaped by Φ/Φ' for airl), D's logit, r̂ and what PPO sees
        # π's learner (--learner: PPO with V, or SAC with its critics and replay buffer; seairl.core.learners)
        self.learner = make_learner(cfg.learner, cfg, m, self.gen, action_box=lambda: action_box(cfg.suite))
        self.discriminator = Discriminator(self.reward, cfg, self.gen)
        self.empowerment = Empowerment(m, cfg, self.gen) if cfg.spec.empowerment else None
        self.collector = Collector(m, self.suite, self.scenarios, cfg, self.rng)
        self.expert: ExpertTransitions | None = None            # labelled by pretrain() (or resume)
        self.bc_loss, self.pretrain_summary = None, None
        self.iteration, self.env_steps, self.wall_time = 0, 0, 0.0

    @property
    def metrics(self) -> list[dict]:
        """The metrics rows so far (one per iteration, iteration 0 = the initialised policy)."""
        return self.recorder.metrics

    # ------------------------------------------------------------------ the loop's steps
    def pretrain(self) -> None:
        """Alg. 1 line 2 (:func:`seairl.core.pretraining.initialise`: Q and π fitted, Q frozen) — or, with
        ``start_from``, nothing fitted: the networks are that session's (loaded at construction), Q frozen, σ
        its —, Φ' ← Φ, and the expert transitions labelled with the frozen Q (:attr:`expert`)."""
        if self._start is not None:
            path, st = self._start
            if self.models.posterior is not None:
                self.models.posterior.requires_grad_(False)
            self.reward.load_state(st)
            self.bc_loss, self.pretrain_summary = None, {"start_from": str(path), "iteration": int(st["iteration"]),
                                                         "env_steps": int(st["env_steps"])}
        else:
            self.bc_loss, self.pretrain_summary = initialise(self.models, self.demos, self.cfg, self.gen, self.progress)
        self.models.sync_target()
        self.expert = ExpertTransitions.label(self.models, self.demos, self.cfg.absorbing)
        if self.cfg.disc_random_negatives > 0:      # D's extra negatives: a uniform-random policy's rows, once
            rand = Collector(self.models, self.suite, self.scenarios, self.cfg,
                             np.random.default_rng(self.cfg.seed + 15_485_863), uniform_actions=True)
            try:
                T = -(-self.cfg.disc_random_negatives // self.cfg.num_envs)
                rows = rand.collect(T, 0, 0).rows(self.models)
            finally:
                rand.close()
            self.discriminator.negatives = {k: rows[k] for k in Discriminator.REPLAY_KEYS}

    def collect(self) -> Batch:
        """One rollout (step 1) with the current networks."""
        b = self.collector.collect(self.learner.rollout_steps, self.iteration, self.env_steps)
        self.env_steps += b.T * b.N
        return b

    def update(self, b: Batch) -> dict:
        """Steps 2-4 on rollout ``b``, for every learner (:class:`seairl.core.learners.Learner`): ``b`` is
        observed; once the learner is ready, Ω and Φ, then r_ξ, learn on its reward rows (PPO: the
        rollout; SAC: ``disc_updates`` minibatches of replayed transitions, log π of the current π in the
        AIRL logit, Eq. 10), the running σ moves with r̂ of the new rollout, and the learner updates on its
        policy rows (PPO: the rollout; SAC: ``sac_utd`` replayed minibatches per new transition) with
        r_learn from the updated networks (:meth:`seairl.core.reward.Reward.policy_reward`, the one
        reward function), the −λ_I l_I term and the optional BC term."""
        cfg, m, it, learner = self.cfg, self.models, self.iteration, self.learner
        f = b.rows(m)
        learner.observe(f)
        stats: dict = learner.stats()
        if not learner.ready:
            return stats
        D = learner.reward_rows(f, log_pi=self.empowerment is not None)
        if self.empowerment is not None:
            stats.update(self.empowerment.update(D, it))
        stats.update(self.discriminator.update(D, self.expert, it))
        with torch.no_grad():
            fresh = transitions(f)
            r_hat = self.reward.r_hat(fresh, f.get("phi"))       # of the new rollout, updated r_ξ
            stats["reward/r_hat_mean"] = float(r_hat.mean())
            self.reward.update_scale(r_hat)             # σ moves with the new rollout
            stats.update(self.reward_stats())
            P = learner.policy_rows(f)
            # the learner's reward (r̂ / σ + the absorbing tail, so a terminal step's bootstrap is cut
            # like a real end's) with the updated nets; the rollout's own r̂ where P is the rollout
            own = P is f
            tp = fresh if own else transitions(P)
            r_learn = self.reward.policy_reward(tp, P.get("phi"), r_hat=r_hat if own else None)
            stats["reward/log_q_mean"] = float(b.log_q.mean())
            l_I = self.empowerment is not None and cfg.lambda_I > 0
            if l_I and "log_omega" not in P:        # replayed rows: Ω's and Φ's terms once, nets fixed from here
                P["log_omega"] = m.inverse.log_prob(P["a"], P["s"], P["c1h"], P["s_next"])
                P["phi"] = self.reward.potential_terms(tp)
        extra = self.policy_terms(P, l_I, stats)
        stats.update(learner_metrics(learner.update(P, r_learn, extra), it, m.policy))
        stats.update(self.latent_fractions(f))
        return stats

    def policy_terms(self, rows: dict, l_I: bool, stats: dict):
        """The extra policy-loss terms ``extra(idx, log_prob)`` over ``rows`` (None if there are none):
        λ_I l_I (Eq. 13: −λ_I l_I in the objective; ``l_I`` and λ_I > 0) and the annealed BC term (its
        weight logged into ``stats``)."""
        w_bc = self.bc_weight_now()
        if w_bc > 0:
            stats["losses/bc_weight"] = w_bc
        terms = [self.empowerment.policy_term(rows) if l_I else None, self.expert.bc_term(self.models, w_bc, self.gen)]
        terms = [t for t in terms if t is not None]
        return None if not terms else (lambda idx, logp: sum(t(idx, logp) for t in terms))

    def latent_fractions(self, f: dict) -> dict:
        """The share of each c in rollout rows ``f`` (none without a latent)."""
        K = self.models.latent_dim
        if not K:
            return {}
        frac = torch.bincount(f["c"], minlength=K).float() / f["n"]
        return {f"posterior/c{k}_fraction": float(frac[k]) for k in range(K)}

    def reward_stats(self) -> dict:
        """The running σ (``normalize_rewards``) for the metrics."""
        return {"reward/scale": self.reward.scale} if self.cfg.normalize_rewards else {}

    def bc_weight_now(self) -> float:
        """The behaviour-cloning weight at this iteration (:func:`seairl.core.adversarial.bc_weight`)."""
        return bc_weight(self.cfg, self.iteration)

    def after_update(self) -> None:
        """Step 5: Φ' ← Φ every ``target_sync_every`` iterations."""
        if self.iteration % self.cfg.target_sync_every == 0:
            self.models.sync_target()

    def log(self, row: dict) -> None:
        """The iteration's metrics row, and the session's status."""
        self.recorder.log(row)
        self.recorder.set_status("running", iteration=self.iteration, env_steps=self.env_steps)

    def evaluate(self, batch: Batch | None = None, last: bool = False) -> dict:
        """Evaluate and write the analysis export (:meth:`seairl.training.recorder.SessionRecorder.evaluate`)."""
        return self.recorder.evaluate(self.models, self.reward, self.suite, self.scenarios, self.expert,
                                      self.iteration, self.env_steps, batch.rows(self.models) if batch else None)

    # ------------------------------------------------------------------ the loop
    def train(self) -> dict:
        """Run (or continue) the session to ``cfg.steps`` environment steps; returns the last
        metrics row. Raises :class:`~seairl.io.sessions.SessionExists` / ``SessionBusy`` before
        writing anything if the folder is not this run's to write."""
        cfg, rec = self.cfg, self.recorder
        rec.claim()
        try:
            rec.open(fresh=not self._resumed, iteration=self.iteration)
            t_start = time.time() - self.wall_time
            if not self._resumed:
                rec.writer.write_demos(demos_summary(self.demos, cfg.demos))     # what it learns from
                self.pretrain()                                 # Alg. 1 line 2
                ev = self.evaluate()                            # iteration 0: the initialised policy
                row0 = {"iteration": 0, "env_step": 0, "wall_time": time.time() - t_start, **ev}
                rec.log(row0 if self.bc_loss is None else {**row0, "losses/bc_neg_log_pi": self.bc_loss})
                self.save()
        except BaseException as e:
            self.collector.close()
            rec.abort(e, self.iteration)
            raise
        rec.start_progress(self.iteration, self.progress)
        try:
            train_loop(self, cfg.steps, cfg.eval_every, cfg.checkpoint_every, t_start)     # 1-5 per iteration
            rec.set_status("finished", iteration=self.iteration, env_steps=self.env_steps)
        except BaseException as e:
            rec.set_status("crashed", iteration=self.iteration, error=f"{type(e).__name__}: {e}")
            raise
        finally:
            self.collector.close()
            rec.close()
        return self.metrics[-1]

    # ------------------------------------------------------------------ checkpoints
    def _parts(self) -> list:
        """The learner, the discriminator and (airl) the empowerment nets: their optimisers' checkpoint state."""
        return [p for p in (self.learner, self.discriminator, self.empowerment) if p is not None]

    def state_dict(self) -> dict:
        return {"models": self.models.state_dict(), **{k: v for p in self._parts() for k, v in p.state_dict().items()},
                "iteration": self.iteration, "env_steps": self.env_steps, "wall_time": self.wall_time,
                "torch_rng": torch.get_rng_state(), "gen_rng": self.gen.get_state(),
                "np_rng": self.rng.bit_generator.state, "gumbel_temperature": float(self.cfg.vae_temp_end),
                "reward_scale": self.reward.scale, "schema_version": 1}

    def save(self) -> Path:
        """The checkpoint (and first, for a learner that keeps one, the replay buffer of the same iteration beside it)."""
        if self.learner.keeps_replay:
            self.recorder.writer.save_replay(self.iteration, self.learner.replay_state(self.iteration))
        path = self.recorder.save_checkpoint(self.iteration, self.state_dict())
        if self.learner.keeps_replay:
            self.recorder.writer.prune_replay(self.iteration)
        return path

    def load_state(self, st: dict) -> None:
        self.models.load_state_dict(st["models"])
        if self.models.posterior is not None:
            self.models.posterior.requires_grad_(False)
        for part in self._parts():
            part.load_state_dict(st)
        self.iteration, self.env_steps, self.wall_time = int(st["iteration"]), int(st["env_steps"]), float(st["wall_time"])
        torch.set_rng_state(st["torch_rng"])
        self.gen.set_state(st["gen_rng"])
        self.rng.bit_generator.state = st["np_rng"]
        self.reward.load_state(st)

    @classmethod
    def resume(cls, session_dir: Path, progress: bool = True, steps: int | None = None,
               fresh_buffer: bool = False, from_checkpoint: int | None = None) -> "Trainer":
        """Continue ``session_dir`` from its last checkpoint, holding its lock from here on (``SessionBusy``
        if another process writes it); one killed before its first checkpoint starts again from its
        config. ``steps`` replaces the total environment steps. A SAC session reloads the replay
        buffer written with that checkpoint; if it is missing or unreadable it says so
        (:class:`~seairl.io.sessions.ReplayBufferError`), unless ``fresh_buffer`` (then it goes on
        with an empty buffer, warming up again).

        A newest checkpoint that does not load is an error naming it and the newest one that does;
        ``from_checkpoint`` (an iteration) resumes from that one instead: every checkpoint after it
        (the unreadable one included) is moved to the sessions folder's ``.trash/``, never deleted,
        and the rows continue from its iteration. Nothing is moved before the chosen one has loaded."""
        cfg = read_config(session_dir)
        steps_before = cfg.steps
        if steps is not None:
            check_range("steps", steps, 0)
            cfg.steps = steps
        cfg.sessions_dir, cfg.session = str(Path(session_dir).parent), Path(session_dir).name
        tr = cls(cfg, progress=progress, _resuming=True)
        tr.recorder.claim(resume=True)
        try:
            ckpts = list_checkpoints(session_dir)
            if not ckpts:
                print(f"{session_dir} has no checkpoint yet (stopped before its first one): "
                      f"starting it again from its config")
                append_resume(session_dir, {"from_iteration": 0, "steps_before": int(steps_before),
                                            "steps": int(cfg.steps), "fresh_buffer": False, "no_checkpoint": True})
                return tr
            tr.load_state(_resume_state(Path(session_dir), ckpts, from_checkpoint))
            fresh_buffer_used = False
            if tr.learner.keeps_replay:
                try:
                    tr.learner.load_replay_state(read_replay(session_dir, tr.iteration))
                except ReplayBufferError as e:
                    if not fresh_buffer:
                        raise ReplayBufferError(f"{e}; resume with an empty buffer (it refills, the first "
                                          f"sac_warmup_steps without updates) with "
                                          f"`seairl train --resume {session_dir} --fresh-buffer`") from None
                    print(f"{e}: going on with an empty replay buffer (--fresh-buffer)")
                    tr.learner.clear_replay()
                    fresh_buffer_used = True
            tr.expert = ExpertTransitions.label(tr.models, tr.demos, cfg.absorbing)
            tr.recorder.resume_rows(tr.iteration)
            # what a resume changed stays readable beside the config it rewrites (seairl.io.sessions.read_resumes)
            append_resume(session_dir, {"from_iteration": int(tr.iteration), "steps_before": int(steps_before),
                                        "steps": int(cfg.steps), "fresh_buffer": bool(fresh_buffer_used)})
        except BaseException:
            tr.recorder.close()
            raise
        tr._resumed = True
        return tr


def action_box(suite_name: str) -> tuple:
    """The suite's action box (low, high) (:func:`seairl.data.demos.suite_spaces`, one environment per process)."""
    space = suite_spaces(suite_name)[1]
    return space.low, space.high


START_MATCH = ("suite", "algo", "latent", "latent_dim", "reward_form", "learner", "hidden", "reward_hidden",
               "posterior_hidden", "absorbing")
"""What a ``start_from`` session must share with the run that starts from it (its networks must fit)."""


def start_checkpoint(cfg: TrainConfig) -> tuple[Path, dict]:
    """(checkpoint file, state) that ``cfg.start_from`` names — a session folder (its latest checkpoint) or
    one of its checkpoint files — checked against ``cfg`` (:data:`START_MATCH`); a :class:`ConfigError`
    naming --start-from and what differs otherwise. Reads only."""
    from ..io.sessions import SessionError, load_checkpoint, load_latest_checkpoint, read_config
    given = Path(cfg.start_from).expanduser()
    root, ckpt = (given.parent.parent, given) if given.suffix == ".pt" else (given, None)
    if not (root / "config.json").is_file():
        raise ConfigError(f"--start-from {given}: not a session (no {root / 'config.json'})")
    try:
        src = read_config(root)
    except (SessionError, ValueError) as e:
        raise ConfigError(f"--start-from {given}: its config.json does not load ({e})") from None
    for k in START_MATCH:
        a, b = getattr(src, k), getattr(cfg, k)
        if (tuple(a) if isinstance(a, (list, tuple)) else a) != (tuple(b) if isinstance(b, (list, tuple)) else b):
            raise ConfigError(f"--start-from {root}: that session has {k} {a!r}, this run {b!r}; an adaptation run "
                              f"keeps the session's {k} (its networks must fit)")
    try:
        if ckpt is None:
            found = load_latest_checkpoint(root)
            if found is None:
                raise ConfigError(f"--start-from {root}: the session has no checkpoint yet")
            return Path(found[0]).absolute(), found[1]
        if not ckpt.is_file():
            raise ConfigError(f"--start-from {ckpt}: no such checkpoint file")
        return ckpt.absolute(), load_checkpoint(ckpt)
    except SessionError as e:
        raise ConfigError(f"--start-from {given}: {e}") from None


def _resume_state(root: Path, ckpts: list[Path], from_checkpoint: int | None) -> dict:
    """The state a resume starts from (:meth:`Trainer.resume`): the newest checkpoint, or with
    ``from_checkpoint`` the one of that iteration, the checkpoints after it moved to ``.trash/``."""
    from ..io.sessions import CKPT_RE, SessionError, checkpoint_name, move_to_trash, session_trash

    def iteration(p):
        return int(CKPT_RE.search(p.name).group(1))

    if from_checkpoint is None:
        try:
            return load_checkpoint(ckpts[-1])
        except SessionError as e:
            good = None
            for p in reversed(ckpts[:-1]):
                try:
                    load_checkpoint(p)
                    good = p
                    break
                except SessionError:
                    continue
            how = (f"the newest one that loads is {good.name}: resume from it with `seairl train --resume {root} "
                   f"--from-checkpoint {iteration(good)}` (the checkpoints after it move to "
                   f"{session_trash(root)}/, nothing is deleted)") if good else "no older checkpoint loads either"
            raise SessionError(f"{e}; {how}") from None
    chosen = [p for p in ckpts if iteration(p) == from_checkpoint]
    if not chosen:
        raise SessionError(f"--from-checkpoint {from_checkpoint}: {root / 'checkpoints' / checkpoint_name(from_checkpoint)} "
                           f"does not exist (checkpoints: {', '.join(str(iteration(p)) for p in ckpts)})")
    st = load_checkpoint(chosen[0])            # refused here, before anything moves, if it does not load either
    for p in ckpts:
        if iteration(p) > from_checkpoint:
            dst = move_to_trash(p, session_trash(root), f"{root.name}-{p.stem}")
            print(f"--from-checkpoint {from_checkpoint}: moved {p.name} to {dst}")
    return st
