"""One trainer for GAIL, DIGAIL, EAIRL and SEAIRL (Alg. 1); the algorithm is a config preset.

Per iteration (Alg. 1):

1. collect ``num_envs × rollout_steps`` transitions with c_t ~ Q(·|s_t,a_{t-1},c_{t-1}),
   a_t ~ π(·|s_t,c_t);
2. (empowerment) update Ω with l_q (Eq. 8), then Φ with l_I (Eq. 9);
3. update the reward r_ξ with the discriminator BCE (expert = 1, policy = 0);
4. compute the learner's reward with the *updated* reward net
   (:meth:`seairl.reward.Reward.policy_reward`: r̂ of Eq. 13, ÷ the running scale σ, plus the
   absorbing tail) and run the learner (:class:`seairl.ppo.PPO`) on it with entropy bonus
   λ_h H(π) and the −λ_I l_I term;
5. every ``target_sync_every`` iterations copy Φ into Φ'.

Rollouts go through :class:`seairl.rollout.RolloutStepper` (c ~ Q, then a ~ π; the numpy fast path).

**Early termination** (Hopper, Walker2d) is modelled with an absorbing state
(Kostrikov et al., DAC): a terminal transition goes to s_a (all-zero features, flag 1),
whose value is exactly V(s_a) = r̂(s_a)/(1 − γ), added to the terminal step's reward as γ V(s_a)
(the learner then cuts its bootstrap there); the discriminator sees policy absorbing samples,
so it decides what ending an episode is worth instead of the episode length deciding.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from . import losses as L
from .config import TrainConfig
from .data.demos import is_minari, load_any
from .envs import get_suite
from .models import Models
from .posterior import infer_latents
from .ppo import PPO, LearnerBatch
from .reward import Reward, Transitions
from .rollout import RolloutStepper, step_envs
from .sessions import (Claim, SessionWriter, check_free, claim_folder, list_checkpoints, load_checkpoint,
                       session_trash)


class TrainingDiverged(RuntimeError):
    """A loss became NaN/inf; the last good checkpoint is kept."""


@dataclass
class Batch:
    s: torch.Tensor; a: torch.Tensor; c: torch.Tensor; logp: torch.Tensor; value: torch.Tensor
    log_q: torch.Tensor; s_next: torch.Tensor; c_next: torch.Tensor
    terminal: torch.Tensor; end: torch.Tensor          # [T, N] floats
    T: int; N: int
    steps_left: torch.Tensor | None = None             # [T, N] horizon − steps taken so far
    scenario: torch.Tensor | None = None               # [T, N] index into suite.all_scenarios

    def flat(self, x):
        return x.reshape(self.T * self.N, *x.shape[2:])


def _check(name: str, value: torch.Tensor, iteration: int) -> float:
    v = float(value.detach()) if isinstance(value, torch.Tensor) else float(value)
    if not math.isfinite(v):
        raise TrainingDiverged(f"loss {name} is {v} at iteration {iteration}; "
                               f"training stopped, the last good checkpoint is kept")
    return v


class Trainer:
    """Alg. 1 for every preset. Construction validates the config, demonstrations and scenarios
    and writes nothing; :meth:`train` claims ``sessions_dir/session`` (refusing a folder that holds
    a session unless ``overwrite``, which moves it to ``sessions_dir/.trash/``) and holds its lock
    while it runs."""

    def __init__(self, cfg: TrainConfig, progress: bool = True, demos_path: Path | None = None,
                 overwrite: bool = False, _resuming: bool = False):
        self.cfg = cfg = cfg.resolved()
        self.root = Path(cfg.sessions_dir) / cfg.session
        self.overwrite = overwrite
        self._claim: Claim | None = None
        self._resumed = False
        if not _resuming:       # refuse before any work (making demonstrations can take minutes)
            check_free(self.root, overwrite=overwrite, ways_on=self._ways_on())
        self.progress = progress
        torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.suite = get_suite(cfg.suite)
        self.scenarios = self.suite.resolve_scenarios(cfg.scenarios or None)
        self.writer: SessionWriter | None = None        # made by train(), once the folder is claimed
        self._load_demos(str(demos_path or cfg.demos))
        self.models = Models(self.obs_dim, self.act_dim, cfg)
        self.models.norm.fit(torch.as_tensor(self.demos.obs))
        m = self.models
        self.reward = Reward(m, cfg)          # r_ξ (shaped by Φ/Φ' for airl), D's logit, r̂ and what PPO sees
        self.learner = PPO(m.policy, m.value, cfg, self.gen)    # π, V and their optimiser (seairl.ppo)
        # D trains r_ξ only: Φ is trained by l_I (Eq. 9; airl always comes with empowerment, config.validate)
        self.opt_disc = torch.optim.Adam(m.reward.parameters(), lr=cfg.disc_lr, fused=True)
        self.opt_inverse = torch.optim.Adam(m.inverse.parameters(), lr=cfg.aux_lr, fused=True)
        self.opt_potential = torch.optim.Adam(m.potential.parameters(), lr=cfg.aux_lr, fused=True)
        self.iteration = 0
        self.env_steps = 0
        self.wall_time = 0.0
        self.metrics: list[dict] = []
        self.evals: list[dict] = []
        self.vae_history: list[dict] = []
        self.envs = None
        self._stepper: RolloutStepper | None = None    # made with the rollout's envs
        self._eval_envs = None
        self.episode_log: list[dict] = []
        self._disc_replay: list[dict] = []   # the discriminator's earlier rollouts (disc_replay > 1)

    # ------------------------------------------------------------------ data
    def _load_demos(self, spec: str) -> None:
        """``spec``: a ``.npz`` file or ``minari:<dataset-id>`` (:func:`seairl.data.demos.load_any`)."""
        from .envs import suite_slug
        path = spec if is_minari(spec) else Path(spec)
        if not is_minari(spec) and not path.exists() and path == Path(f"data/{suite_slug(self.cfg.suite)}_demos.npz"):
            from .data.demos import DatasetError, collect_demos, save_demos
            from .envs import gym_id
            if gym_id(self.cfg.suite) is not None:
                raise DatasetError(f"{path} does not exist and suite {self.cfg.suite} has no built-in expert to "
                                   f"make it: pass --demos (a .npz from `seairl demos --suite {self.cfg.suite} "
                                   f"--from-sb3 MODEL.zip --episodes N --out FILE.npz`, or minari:<dataset-id>)")
            print(f"making default demonstrations {path} "
                  f"({self.cfg.demo_episodes_per_scenario} episodes per scenario)")
            save_demos(collect_demos(self.cfg.suite, self.cfg.demo_episodes_per_scenario,
                                     progress=self.progress), path)
        d = load_any(path, suite=self.cfg.suite)
        keep = np.isin(np.array(d.meta["all_scenarios"])[d.scenario], self.scenarios)
        missing = set(self.scenarios) - set(np.array(d.meta["all_scenarios"])[d.scenario])
        if missing:
            from .data.demos import DatasetError
            raise DatasetError(f"demonstrations {path} have no episodes of {sorted(missing)}")
        for k in ("obs", "action", "next_obs", "terminated", "truncated", "scenario", "episode", "true_phase"):
            setattr(d, k, getattr(d, k)[keep])
        self.demos = d
        self.obs_dim, self.act_dim = d.obs.shape[1], d.action.shape[1]

    def _expert_tensors(self) -> None:
        """Features, pseudo-labels c (from the frozen Q) and log Q of the expert transitions."""
        m, d, cfg = self.models, self.demos, self.cfg
        term = torch.as_tensor(d.terminated, dtype=torch.float32)
        self.E_s = m.norm.features(torch.as_tensor(d.obs))
        self.E_a = torch.as_tensor(d.action)
        self.E_s_next = m.norm.features(torch.as_tensor(d.next_obs), term if cfg.absorbing else None)
        self.E_term = term
        self.E_c, self.E_logq, self.E_c_next = infer_latents(m.posterior, self.E_s, self.E_a, d.episode_slices(),
                                                             self.E_s_next) if m.posterior is not None else (
            torch.zeros(len(d), dtype=torch.long), torch.zeros(len(d)), torch.zeros(len(d), dtype=torch.long))
        if cfg.absorbing:     # as on the policy side: the absorbing state keeps the sub-task, c' = c
            tmask = term.bool()
            self.E_c_next[tmask] = self.E_c[tmask]

    # ------------------------------------------------------------------ init
    def pretrain(self) -> None:
        """Alg. 1 line 2, the same step for every preset (seairl.pretraining): the VAE (Q encoder,
        π decoder) with a posterior, behaviour cloning without; then π starts from the fit
        (init = pretrained) or is put back to its random init (init = scratch). --algo bc keeps its
        fixed-length fit (bc_iters), the reference row."""
        m, cfg, d = self.models, self.cfg, self.demos
        feats = m.norm.features(torch.as_tensor(d.obs))
        acts = torch.as_tensor(d.action)
        if cfg.algo == "bc":       # behaviour cloning: maximum likelihood on the expert's (s, a)
            opt = torch.optim.Adam(m.policy.parameters(), lr=1e-3, fused=True)
            c = m.one_hot(torch.zeros(len(acts), dtype=torch.long))
            for _ in tqdm(range(cfg.bc_iters), desc="behaviour cloning", unit="it", disable=not self.progress):
                idx = torch.randint(len(acts), (256,), generator=self.gen)
                loss = -m.policy.log_prob(acts[idx], feats[idx], c[idx]).mean()
                opt.zero_grad(); loss.backward(); opt.step()
            self.bc_loss = float(loss.detach())
        elif m.posterior is not None or cfg.init == "pretrained":
            from .pretraining import pretrain_policy
            init_state = {k: v.clone() for k, v in m.policy.state_dict().items()}
            slices = d.episode_slices()
            self.pretrain_summary = pretrain_policy(
                m.policy, m.posterior, feats, acts, slices, np.array([d.scenario[sl.start] for sl in slices]),
                lr=cfg.pretrain_lr, window=cfg.pretrain_window, batch_windows=cfg.pretrain_batch_windows,
                max_steps=cfg.pretrain_max_steps, min_steps=cfg.pretrain_min_steps, eval_every=cfg.pretrain_eval_every,
                patience=cfg.pretrain_patience, heldout=cfg.pretrain_heldout, beta=cfg.vae_beta,
                temp_start=cfg.vae_temp_start, temp_end=cfg.vae_temp_end, temp_steps=cfg.vae_temp_steps,
                prev_action=cfg.vae_prev_action, seed=cfg.seed, progress=self.progress)
            self.vae_history = self.pretrain_summary["history"]
            self.bc_loss = self.pretrain_summary["heldout_neg_log_pi"]
            if cfg.init == "scratch":          # Alg. 1: Q pretrained, π initialised afresh
                m.policy.load_state_dict(init_state)
        if m.posterior is not None:
            m.posterior.requires_grad_(False)       # frozen from here on (Alg. 1)
        m.sync_target()

    # ------------------------------------------------------------------ rollouts
    def _make_envs(self):
        if self.envs is None:
            self.envs = self.suite.make_vec(self.cfg.num_envs, self.scenarios,
                                            seed=self.cfg.seed * 10_000 + 7919 * self.iteration,
                                            mode=self.cfg.env_mode)
            obs, info = self.envs.reset(seed=self.cfg.seed * 10_000 + self.iteration)
            self._obs = obs
            self._scn = np.asarray(info["scenario"]).copy()
            # (a_{t-1}, c_{t-1}) per env, reset where an episode ends; the numpy fast path
            self._stepper = RolloutStepper(self.models, self.cfg.num_envs, sample_c=self.cfg.posterior_sample,
                                           sample_a=True, fast=True, rng=self.rng)
            self._ep_ret = np.zeros(self.cfg.num_envs)
            self._ep_len = np.zeros(self.cfg.num_envs, dtype=int)
            self._ep_succ = np.zeros(self.cfg.num_envs)
        return self.envs

    @torch.no_grad()
    def collect(self) -> Batch:
        cfg, m = self.cfg, self.models
        envs = self._make_envs()
        T, N, K = self.learner.rollout_steps, cfg.num_envs, m.latent_dim
        S, A, C, LP, V, LQ, SN, TERM, END, LEFT, SCN = ([] for _ in range(11))
        stepper = self._stepper
        stepper.refresh()               # numpy snapshot of normaliser, Q, π, V with the current weights
        for t in range(T):
            st = stepper.act(self._obs)                       # c_t ~ Q, a_t ~ π (seairl.rollout)
            SCN.append(self._scn)
            e = step_envs(envs, st.a)
            done = e.done
            self._scn = np.asarray(e.info["scenario"]).copy()
            S.append(st.s); A.append(st.a); C.append(st.c); LP.append(st.logp); V.append(st.value); LQ.append(st.log_q)
            SN.append(np.asarray(e.real_next, dtype=np.float32)); TERM.append(e.terminated); END.append(done)
            self._ep_ret += e.reward; self._ep_len += 1
            LEFT.append(self.suite.episode_length - self._ep_len)
            self._ep_succ = np.maximum(self._ep_succ, e.success)
            for i in np.flatnonzero(done):
                self.episode_log.append({"return": float(self._ep_ret[i]), "length": int(self._ep_len[i]),
                                         "success": float(self._ep_succ[i]),
                                         "env_step": self.env_steps + (t + 1) * N})
                self._ep_ret[i] = 0; self._ep_len[i] = 0; self._ep_succ[i] = 0
            stepper.advance(st.a, st.c1h, done)
            self._obs = e.obs
        S, A, C, LP, V, LQ = (torch.from_numpy(np.stack(x)) for x in (S, A, C, LP, V, LQ))
        # s' features for the whole rollout in one call (the absorbing flag where terminal)
        term_all = torch.as_tensor(np.stack(TERM), dtype=torch.float32)
        SN = m.norm.features(torch.as_tensor(np.stack(SN)), term_all if cfg.absorbing else None)
        self.env_steps += T * N
        b = Batch(S, A, C, LP, V, LQ, SN, torch.zeros(T, N, dtype=torch.long),
                  term_all, torch.as_tensor(np.stack(END), dtype=torch.float32), T, N,
                  torch.as_tensor(np.stack(LEFT), dtype=torch.float32), torch.as_tensor(np.stack(SCN)))
        # c' : c_{t+1} inside an episode; at episode ends (and the rollout's last step)
        # the posterior's argmax at s' given (a_t, c_t); at terminal steps c' = c.
        b.c_next[:-1] = b.c[1:]
        boundary = b.end.bool().clone()
        boundary[-1] = True
        if K > 0 and boundary.any():
            idx = boundary.nonzero(as_tuple=True)
            cn, _ = m.posterior_step(b.s_next[idx], b.a[idx], m.one_hot(b.c[idx]), sample=False)
            b.c_next[idx] = cn
        b.c_next[b.terminal.bool()] = b.c[b.terminal.bool()]
        return b

    # ------------------------------------------------------------------ updates
    def _flat(self, b: Batch) -> dict:
        m, cfg = self.models, self.cfg
        f = {k: b.flat(getattr(b, k)) for k in ("s", "a", "c", "s_next", "c_next", "terminal", "log_q", "logp",
                                                "steps_left")}
        f["c1h"], f["cn1h"] = m.one_hot(f["c"]), m.one_hot(f["c_next"])
        f["n"] = b.T * b.N
        return f

    @staticmethod
    def _transitions(f: dict, log_pi: bool = False) -> Transitions:
        """The reward's view of flat rollout rows ``f`` (:meth:`_flat`, or a replayed rollout)."""
        return Transitions(f["s"], f["a"], f["c1h"], f["s_next"], f["cn1h"], terminal=f["terminal"],
                           log_q=f.get("log_q"), log_pi=f["logp"] if log_pi else None)

    def update_empowerment(self, f: dict) -> dict:
        """Ω by l_q (Eq. 8), then Φ by l_I (Eq. 9), on the policy's transitions (Alg. 1)."""
        cfg, m, it, n = self.cfg, self.models, self.iteration, f["n"]
        s, a, c1h, s_next = f["s"], f["a"], f["c1h"], f["s_next"]
        for _ in range(cfg.inverse_model_updates):
            idx = torch.randint(n, (min(cfg.disc_batch, n),), generator=self.gen)
            pred = m.inverse.mean(s[idx], c1h[idx], s_next[idx])
            l_q = L.inverse_model_loss(pred, a[idx])
            self.opt_inverse.zero_grad(); l_q.backward(); self.opt_inverse.step()
            m.inverse.set_std_from_errors(((pred.detach() - a[idx]) ** 2).mean(0))
        with torch.no_grad():
            f["log_omega"] = m.inverse.log_prob(a, s, c1h, s_next)
        log_pi_all = f["logp"]        # π has not changed since the rollout: its own log π(a|s,c)
        for _ in range(cfg.inverse_model_updates):
            idx = torch.randint(n, (min(cfg.disc_batch, n),), generator=self.gen)
            l_I = L.empowerment_loss(f["log_omega"][idx], log_pi_all[idx], m.potential(s[idx], c1h[idx]))
            self.opt_potential.zero_grad(); l_I.backward(); self.opt_potential.step()
        return {"losses/l_q": _check("l_q", l_q, it), "losses/l_I": _check("l_I", l_I, it)}

    REPLAY_KEYS = ("s", "a", "c1h", "s_next", "cn1h", "terminal", "steps_left")

    def update_discriminator(self, f: dict, updates: int | None = None) -> dict:
        """The reward r_ξ by the discriminator BCE, expert = 1 and policy = 0 (Eqs. 10-11), with the
        optional WGAN-GP gradient penalty (``grad_penalty``), logit L2 (``logit_l2``) and policy
        samples from the last ``disc_replay`` rollouts."""
        cfg, m, it, n = self.cfg, self.models, self.iteration, f["n"]
        reward = self.reward
        airl = reward.shaped
        old = self._disc_replay[: cfg.disc_replay - 1]
        # the policy rows D sees: this rollout's, then the replayed ones (newest first)
        P = f if not old else {k: torch.cat([f[k]] + [o[k] for o in old]) for k in self.REPLAY_KEYS}
        s, a, c1h, s_next, cn1h, terminal = (P[k] for k in ("s", "a", "c1h", "s_next", "cn1h", "terminal"))
        nP = len(s)
        ti = terminal.nonzero()[:, 0] if cfg.absorbing else terminal.new_zeros(0, dtype=torch.long)
        E_n = len(self.E_a)
        B = min(cfg.disc_batch, n)
        # an absorbing sample stands for the rest of the horizon spent in s_a (DAC's padding),
        # scaled like the minibatch subsamples the rollout(s)
        w_abs = P["steps_left"][ti].clamp_min(1.0) * (B / nP)
        losses = []
        U, EB = updates or cfg.disc_updates, min(cfg.disc_batch, E_n)
        all_pi = torch.randint(nP, (U, B), generator=self.gen)
        all_ei = torch.randint(E_n, (U, EB), generator=self.gen)
        # Φ is trained by l_I, not by D, and π is fixed: the airl logit's Φ and log π terms are
        # constants here, computed once (Φ's also reused for r̂ in update())
        nA = len(ti)
        with torch.no_grad():
            # the rows of all U minibatches, gathered once: [U, policy B | absorbing nA | expert EB, ·];
            # the absorbing rows are the self-loop s_a → s_a, once per policy episode that terminated
            s_abs, a_abs = m.absorbing_features(nA), torch.zeros(nA, self.act_dim)

            def rows(policy_x, absorbing_x, expert_rows):
                return torch.cat([policy_x[all_pi], absorbing_x.expand(U, *absorbing_x.shape), expert_rows], 1)

            E_s, E_a, E_c1h = self.E_s[all_ei], self.E_a[all_ei], m.one_hot(self.E_c[all_ei])
            R = {"s": rows(s, s_abs, E_s), "a": rows(a, a_abs, E_a), "c": rows(c1h, c1h[ti], E_c1h)}
            if airl:
                # the offset of each source once: the policy's over the rollout (with the rollout's
                # own log π; Φ terms kept for r̂), replayed rollouts' (log π and Φ of the current
                # networks), the absorbing self-loop's, the expert minibatches'
                rollout = self._transitions(f, log_pi=True)
                f["phi"] = reward.potential_terms(rollout)
                off_pi = [reward.logit_offset(rollout, f["phi"])]
                off_pi += [reward.logit_offset(self._transitions(o)) for o in old]
                offset = rows(torch.cat(off_pi),
                              reward.logit_offset(Transitions(s_abs, a_abs, c1h[ti], s_abs, c1h[ti])),
                              reward.logit_offset(Transitions(E_s, E_a, E_c1h, self.E_s_next[all_ei],
                                                          m.one_hot(self.E_c_next[all_ei]),
                                                          terminal=self.E_term[all_ei])))
        weight = torch.cat([torch.ones(B), w_abs]) if nA else None
        G = min(B, EB)          # gradient-penalty pairs per update: policy rows 0..G, expert rows 0..G
        fs, A = s.shape[-1], self.act_dim
        reward_of_rows = lambda x: reward.base(x[:, :fs], x[:, fs:fs + A], x[:, fs + A:])  # noqa: E731
        stats = {}
        for u in range(U):
            z = reward.base(R["s"][u], R["a"][u], R["c"][u])        # gail: z = r_ξ
            if airl:                                            # airl: z = f − log π (Eq. 10)
                z = z + offset[u]
            z_pi, z_E = z[:B + nA], z[B + nA:]
            loss_d = L.discriminator_loss(z_E, z_pi, weight)
            losses.append(_check("discriminator", loss_d, it))
            if cfg.logit_l2 > 0:
                loss_d = loss_d + cfg.logit_l2 * (z_E.pow(2).mean() + z_pi.pow(2).mean())
            if cfg.grad_penalty > 0:    # on r_ξ's input (the airl offset is a constant here)
                x = {k: R[k][u] for k in ("s", "a", "c")}
                x_pi = torch.cat([x["s"][:G], x["a"][:G], x["c"][:G]], -1)
                x_E = torch.cat([x["s"][B + nA:B + nA + G], x["a"][B + nA:B + nA + G], x["c"][B + nA:B + nA + G]], -1)
                gp = L.gradient_penalty(reward_of_rows, x_E, x_pi, torch.rand(G, 1, generator=self.gen))
                loss_d = loss_d + cfg.grad_penalty * gp
                stats["losses/grad_penalty"] = _check("grad_penalty", gp, it)
            self.opt_disc.zero_grad(); loss_d.backward(); self.opt_disc.step()
        if cfg.disc_replay > 1:
            self._disc_replay = ([{k: f[k] for k in self.REPLAY_KEYS}] + self._disc_replay)[: cfg.disc_replay - 1]
        with torch.no_grad():
            return {"losses/discriminator": losses[-1], "losses/discriminator_first": losses[0], **stats,
                    "reward/D_expert": float(torch.sigmoid(z_E).mean()),
                    "reward/D_policy": float(torch.sigmoid(z_pi).mean())}

    def update(self, b: Batch) -> dict:
        cfg, m, it = self.cfg, self.models, self.iteration
        f = self._flat(b)
        n = f["n"]
        stats: dict = {}
        if cfg.spec.empowerment:
            stats.update(self.update_empowerment(f))
        stats.update(self.update_discriminator(f))
        s, a, c, c1h, s_next, cn1h, terminal = (f[k] for k in ("s", "a", "c", "c1h", "s_next", "cn1h", "terminal"))
        log_omega = f.get("log_omega")

        # 4. the learner's reward (r̂ / σ + the absorbing tail) with the updated r_ξ, GAE, PPO
        with torch.no_grad():
            rollout = self._transitions(f)
            r_hat = self.reward.r_hat(rollout, f.get("phi"))
            stats["reward/r_hat_mean"] = float(r_hat.mean())
            r_learn = self.reward.policy_reward(rollout, r_hat=r_hat, update_scale=True)
            if cfg.normalize_rewards:
                stats["reward/scale"] = self.reward.scale
            # the absorbing tail is in r_learn, so a terminal step's bootstrap is cut like a real end's
            shape = (b.T, b.N)
            learner_batch = LearnerBatch(s, c1h, a, f["logp"], r_learn.view(shape), b.value, terminal.view(shape),
                                         b.end, s_next=s_next, cn1h=cn1h)
            if cfg.spec.empowerment:
                phi_detached = f["phi"][0]
            stats["reward/log_q_mean"] = float(b.log_q.mean())
        terms = []
        if cfg.spec.empowerment and cfg.lambda_I > 0:
            def l_I_term(idx, logp):     # −λ_I l_I in the objective (Eq. 13): Ω and Φ detached
                return cfg.lambda_I * L.empowerment_loss(log_omega[idx], logp, phi_detached[idx])
            terms.append(l_I_term)
        w_bc = self.bc_weight_now()
        if w_bc > 0:
            stats["losses/bc_weight"] = w_bc
            E_c1h_all, E_n = m.one_hot(self.E_c), len(self.E_a)

            def bc_term(idx, logp):      # deviation from the paper (config.bc_weight): −log π on expert rows
                ei = torch.randint(E_n, (len(idx),), generator=self.gen)
                return -w_bc * m.policy.log_prob(self.E_a[ei], self.E_s[ei], E_c1h_all[ei]).mean()
            terms.append(bc_term)
        extra = None if not terms else (lambda idx, logp: sum(t(idx, logp) for t in terms))
        # let the reward catch up first (disc_warmup_iters): π frozen, V fitted
        ppo = self.learner.update(learner_batch, extra, policy_frozen=self.iteration < cfg.disc_warmup_iters)
        l_clip, l_v, ent = ppo["losses/policy"], ppo["losses/value"], ppo["losses/entropy"]
        stats["losses/policy"] = _check("policy", l_clip, it)
        stats["losses/value"] = _check("value", l_v, it)
        stats["losses/entropy"] = float(ent.detach())
        stats["policy/log_std_mean"] = float(m.policy.log_std.detach().mean())
        if m.latent_dim:
            frac = torch.bincount(c, minlength=m.latent_dim).float() / n
            for k in range(m.latent_dim):
                stats[f"posterior/c{k}_fraction"] = float(frac[k])
        return stats

    # ------------------------------------------------------------------ evaluation
    def evaluate_and_record(self, batch: "Batch | None" = None) -> dict:
        """Evaluate; write evals, rollout traces, reward statistics per c, embeddings; log to Rerun."""
        from .evaluation import evaluate_policy
        results, traces, envs = evaluate_policy(self.models, self.suite, self.scenarios, self.cfg.eval_episodes,
                                                record=True, keep_envs=True)
        out = self._log_eval(results)
        first = {}
        for r, tr, env in zip(results, traces, envs):
            if r["scenario"] not in first:
                first[r["scenario"]] = (tr, env)
        self._write_rollouts(first)
        if self.recorder is not None and self._record_rollouts_now():
            from .mujoco_scene import has_mujoco, mujoco_of
            for scn, (tr, env) in first.items():
                self.recorder.log_rollout(self.iteration, scn, tr, mujoco_of(env)[0] if has_mujoco(env) else None)
        self._write_analysis(batch)      # (the envs are the evaluation pool's: not closed here)
        return out

    def _record_rollouts_now(self) -> bool:
        k = self.cfg.rerun_rollout_every
        n_eval = len({r["iteration"] for r in self.evals}) - 1
        return self.iteration == 0 or self.env_steps >= self.cfg.steps or (k > 0 and n_eval % k == 0)

    def _write_rollouts(self, first: dict) -> None:
        arrays = {}
        for scn, (tr, _) in first.items():
            for k in ("c", "log_q", "r", "f", "env_reward", "success", "ee", "action"):
                arrays[f"{scn}/{k}"] = np.asarray(tr[k])
        self.writer.write_npz(f"rollouts/it{self.iteration:06d}.npz", arrays)

    @torch.no_grad()
    def _write_analysis(self, batch: "Batch | None") -> None:
        """Per-sub-task statistics of r and f on expert and policy transitions (Fig. 5), and
        state-action samples with scenario / inferred c / true phase for t-SNE (Fig. 6)."""
        m, g = self.models, torch.Generator().manual_seed(self.iteration)
        nE = len(self.E_a)
        ei = torch.randperm(nE, generator=g)[:2500]
        srcs = [("expert", self.E_s[ei], self.E_a[ei], self.E_c[ei], self.E_s_next[ei], self.E_c_next[ei],
                 torch.as_tensor(self.demos.scenario[ei.numpy()]).long(),
                 torch.as_tensor(self.demos.true_phase[ei.numpy()]).long())]
        if batch is not None:
            f = self._flat(batch)
            pi = torch.randperm(f["n"], generator=g)[:2500]
            srcs.append(("policy", f["s"][pi], f["a"][pi], f["c"][pi], f["s_next"][pi], f["c_next"][pi],
                         batch.flat(batch.scenario)[pi].long(), torch.full((len(pi),), -1)))
        rows, arrays = [], {}
        for name, s, a, c, sn, cn, scn, phase in srcs:
            c1h, cn1h = m.one_hot(c), m.one_hot(cn)
            r = self.reward.base(s, a, c1h)
            fval = self.reward.f(Transitions(s, a, c1h, sn, cn1h))
            for k in sorted(set(c.tolist())):
                sel = c == k
                rows.append({"iteration": self.iteration, "env_step": self.env_steps, "source": name, "c": int(k),
                             "n": int(sel.sum()), "r_mean": float(r[sel].mean()), "r_std": float(r[sel].std()),
                             "f_mean": float(fval[sel].mean()), "f_std": float(fval[sel].std())})
            arrays.update({f"{name}/features": torch.cat([s[:, :-1], a], -1).numpy().astype(np.float32),
                           f"{name}/r": r.numpy(), f"{name}/f": fval.numpy(), f"{name}/c": c.numpy(),
                           f"{name}/scenario": scn.numpy(), f"{name}/true_phase": phase.numpy()})
        self.subtask_rows = [r for r in getattr(self, "subtask_rows", []) if r["iteration"] != self.iteration] + rows
        self.writer.write_subtask_stats(self.subtask_rows)
        self.writer.write_npz(f"analysis/it{self.iteration:06d}.npz", arrays)

    def _log_eval(self, results: list[dict]) -> dict:
        out = {}
        for scn in dict.fromkeys(r["scenario"] for r in results):
            rs = [r for r in results if r["scenario"] == scn]
            row = {"iteration": self.iteration, "env_step": self.env_steps, "scenario": scn,
                   "episodes": len(rs), "mean_return": float(np.mean([r["return"] for r in rs])),
                   "std_return": float(np.std([r["return"] for r in rs])),
                   "success_rate": float(np.mean([r["success"] for r in rs]))}
            self.evals.append(row)
        out["eval/mean_return"] = float(np.mean([r["return"] for r in results]))
        out["eval/success_rate"] = float(np.mean([r["success"] for r in results]))
        self.writer.write_evals(self.evals)
        return out

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict:
        return {"models": self.models.state_dict(),
                **self.learner.state_dict(), "opt_disc": self.opt_disc.state_dict(),
                "opt_inverse": self.opt_inverse.state_dict(), "opt_potential": self.opt_potential.state_dict(),
                "iteration": self.iteration, "env_steps": self.env_steps, "wall_time": self.wall_time,
                "torch_rng": torch.get_rng_state(), "gen_rng": self.gen.get_state(),
                "np_rng": self.rng.bit_generator.state,
                "gumbel_temperature": float(self.cfg.vae_temp_end), "reward_scale": self.reward.scale,
                "disc_replay": self._disc_replay,
                "schema_version": 1}

    def save(self) -> Path:
        return self.writer.save_checkpoint(self.iteration, self.state_dict())

    def load_state(self, st: dict) -> None:
        self.models.load_state_dict(st["models"])
        if self.models.posterior is not None:
            self.models.posterior.requires_grad_(False)
        self.learner.load_state_dict(st)
        for k in ("opt_disc", "opt_inverse", "opt_potential"):
            getattr(self, k).load_state_dict(st[k])
        self.iteration, self.env_steps, self.wall_time = int(st["iteration"]), int(st["env_steps"]), float(st["wall_time"])
        torch.set_rng_state(st["torch_rng"])
        self.gen.set_state(st["gen_rng"])
        self.rng.bit_generator.state = st["np_rng"]
        self.reward.scale = float(st.get("reward_scale", 0.0))
        self._disc_replay = list(st.get("disc_replay", []))

    @classmethod
    def resume(cls, session_dir: Path, progress: bool = True, steps: int | None = None) -> "Trainer":
        """Continue ``session_dir`` from its last checkpoint, holding its lock from here on
        (:class:`~seairl.sessions.SessionBusy` if another process writes it). A session killed
        before its first checkpoint starts again from its saved config. ``steps`` replaces the
        total environment steps."""
        from .config import check_range
        from .sessions import read_config, read_table
        cfg = read_config(session_dir)
        if steps is not None:
            check_range("steps", steps, 0)
            cfg.steps = steps
        cfg.sessions_dir, cfg.session = str(Path(session_dir).parent), Path(session_dir).name
        tr = cls(cfg, progress=progress, _resuming=True)
        tr._claim = claim_folder(session_dir, resume=True)
        try:
            ckpts = list_checkpoints(session_dir)
            if not ckpts:
                print(f"{session_dir} has no checkpoint yet (stopped before its first one): "
                      f"starting it again from its config")
                return tr
            tr.load_state(load_checkpoint(ckpts[-1]))
            tr._expert_tensors()
            # keep exactly the rows up to the checkpoint: none lost before it, none duplicated after
            m = read_table(session_dir, "metrics")
            tr.metrics = m[m["iteration"] <= tr.iteration].to_dict("records") if m is not None else []
            e = read_table(session_dir, "evals")
            tr.evals = e[e["iteration"] <= tr.iteration].to_dict("records") if e is not None else []
            st = read_table(session_dir, "subtask_stats")
            tr.subtask_rows = st[st["iteration"] <= tr.iteration].to_dict("records") if st is not None else []
        except BaseException:
            tr._claim.release()
            raise
        tr._resumed = True
        return tr

    # ------------------------------------------------------------------ main loop
    def train(self) -> dict:
        """Run (or continue) the session to ``cfg.steps`` environment steps; returns the last
        metrics row. Raises :class:`~seairl.sessions.SessionExists` / ``SessionBusy`` before
        writing anything if the folder is not this run's to write."""
        cfg = self.cfg
        fresh = not self._resumed
        if self._claim is None:
            self._claim = claim_folder(self.root, overwrite=self.overwrite, ways_on=self._ways_on())
        self.recorder = None
        try:
            self.writer = SessionWriter(self.root)
            self.writer.write_config(dataclasses.asdict(cfg))
            self.writer.set_status("running", iteration=self.iteration)
            from . import recording
            if recording.enabled():
                # a resumed run writes a new part with the same recording id; Rerun merges them
                name = "recording.rrd" if fresh else f"recording-from-{self.iteration:06d}.rrd"
                self.recorder = recording.Recorder(self.root / name, cfg.session, self.models.latent_dim)
            t_start = time.time() - self.wall_time
            if fresh:
                self.pretrain()
                self._expert_tensors()
                ev = self.evaluate_and_record()              # iteration 0: the initialised policy
                row0 = {"iteration": 0, "env_step": 0, "wall_time": time.time() - t_start, **ev}
                if hasattr(self, "bc_loss"):
                    row0["losses/bc_neg_log_pi"] = self.bc_loss
                self.metrics.append(row0)
                self.writer.write_metrics(self.metrics)
                if self.recorder is not None:
                    self.recorder.log_scalars(0, 0, self.metrics[-1])
                self.save()
        except BaseException as e:
            # nothing worth keeping yet (no checkpoint): a folder this run made is removed
            self._close_envs()
            if self.recorder is not None:
                self.recorder.close()
            if self._claim.created:
                self._claim.abandon()
            else:
                self.writer.set_status("crashed", iteration=self.iteration, error=f"{type(e).__name__}: {e}")
                self._claim.release()
            self._claim = None
            raise
        iters_total = math.ceil(cfg.steps / (cfg.num_envs * cfg.rollout_steps))
        bar = tqdm(total=iters_total, initial=self.iteration, desc=f"{cfg.algo} {cfg.suite}",
                   unit="it", disable=not self.progress)
        try:
            while self.env_steps < cfg.steps:
                t0 = time.time()
                batch = self.collect()
                t1 = time.time()
                stats = self.update(batch)
                self.iteration += 1
                if self.iteration % cfg.target_sync_every == 0:
                    self.models.sync_target()
                self.wall_time = time.time() - t_start
                recent = self.episode_log[-20:]
                row = {"iteration": self.iteration, "env_step": self.env_steps, "wall_time": self.wall_time,
                       "time/rollout_s": t1 - t0, "time/update_s": time.time() - t1,
                       "charts/episode_return": float(np.mean([e["return"] for e in recent])) if recent else np.nan,
                       "charts/episode_success": float(np.mean([e["success"] for e in recent])) if recent else np.nan,
                       **stats}
                last = self.env_steps >= cfg.steps
                if (cfg.eval_every and self.iteration % cfg.eval_every == 0) or last:
                    row.update(self.evaluate_and_record(batch))
                self.metrics.append(row)
                self.writer.write_metrics(self.metrics)
                if self.recorder is not None:
                    self.recorder.log_scalars(self.iteration, self.env_steps, row)
                if self.iteration % cfg.checkpoint_every == 0 or last:
                    self.save()
                self.writer.set_status("running", iteration=self.iteration, env_steps=self.env_steps)
                bar.update(1)
                bar.set_postfix({k.split("/")[-1]: f"{v:.2f}" for k, v in row.items()
                                 if k in ("charts/episode_return", "eval/success_rate", "losses/discriminator")
                                 and isinstance(v, float) and not math.isnan(v)})
            self.writer.set_status("finished", iteration=self.iteration, env_steps=self.env_steps)
        except BaseException as e:
            self.writer.set_status("crashed", iteration=self.iteration, error=f"{type(e).__name__}: {e}")
            raise
        finally:
            bar.close()
            self._close_envs()
            if self.recorder is not None:
                self.recorder.close()
            self._claim.release()
            self._claim = None
        return self.metrics[-1]

    def bc_weight_now(self) -> float:
        """The behaviour-cloning weight at this iteration: bc_weight, falling linearly to 0 over
        bc_anneal_iters (0 = constant)."""
        cfg = self.cfg
        if cfg.bc_weight <= 0:
            return 0.0
        if cfg.bc_anneal_iters == 0:
            return cfg.bc_weight
        T = cfg.bc_anneal_iters if cfg.bc_anneal_iters > 0 else math.ceil(cfg.steps / (cfg.num_envs * cfg.rollout_steps))
        return cfg.bc_weight * max(0.0, 1.0 - self.iteration / T)

    def _ways_on(self) -> str:
        return (f"Continue it with `seairl train --resume {self.root}`, train beside it with another "
                f"--session NAME, or pass --overwrite to move it to {session_trash(self.root)}/ (nothing is deleted).")

    def _close_envs(self) -> None:
        if self.envs is not None:
            self.envs.close()
            self.envs = None
