"""The updates of the reward and of the auxiliary networks (Alg. 1), outside the training loop.

* :class:`ExpertTransitions` — the demonstrations as the discriminator sees them: features,
  pseudo-labels c from the frozen posterior Q, log Q, c' (Alg. 1: expert c comes from Q run over
  the expert trajectory).
* :class:`Empowerment` — the inverse model Ω by l_q (Eq. 8), then the potential Φ by l_I (Eq. 9),
  on the policy's transitions; and the −λ_I l_I term of the policy objective (Eq. 13). Only the
  airl form has it (:attr:`seairl.core.config.Algorithm.empowerment`).
* :class:`Discriminator` — the reward r_ξ by the discriminator BCE, expert = 1, policy = 0
  (Eqs. 10-11), with the optional gradient penalty, logit L2 and a random policy's rows as extra negatives.

Both update on the flat rows of one rollout (:meth:`seairl.core.rollout.Batch.rows`), and leave in them
what the learner's reward reuses: ``log_omega`` (Ω) and ``phi`` (Φ(s,c), Φ'(s',c')).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from . import losses as L
from .posterior import infer_latents
from .reward import Reward, Transitions


class TrainingDiverged(RuntimeError):
    """A loss became NaN/inf; the last good checkpoint is kept."""


def finite(name: str, value, iteration: int) -> float:
    """``value`` as a float, or :class:`TrainingDiverged` naming the loss and the iteration."""
    v = float(value.detach()) if isinstance(value, torch.Tensor) else float(value)
    if not math.isfinite(v):
        raise TrainingDiverged(f"loss {name} is {v} at iteration {iteration}; "
                               f"training stopped, the last good checkpoint is kept")
    return v


def transitions(rows: dict, log_pi: bool = False) -> Transitions:
    """The reward's view of flat rollout rows (:meth:`seairl.core.rollout.Batch.rows`, or a replayed rollout)."""
    return Transitions(rows["s"], rows["a"], rows["c1h"], rows["s_next"], rows["cn1h"], terminal=rows["terminal"],
                       log_q=rows.get("log_q"), log_pi=rows["logp"] if log_pi else None)


@dataclass
class ExpertTransitions:
    """The demonstrations' transitions with the posterior's pseudo-labels (all zero without Q)."""
    s: torch.Tensor
    a: torch.Tensor
    s_next: torch.Tensor          # absorbing features where the episode terminated (with an absorbing state)
    terminal: torch.Tensor
    c: torch.Tensor               # c_t = argmax Q(·|s_t, a_{t-1}, c_{t-1}) along each episode
    log_q: torch.Tensor
    c_next: torch.Tensor          # c' (= c at terminal steps with an absorbing state: s_a keeps the sub-task)
    scenario: np.ndarray          # index into the demonstrations' all_scenarios (analysis only)
    true_phase: np.ndarray        # the scripted expert's phase, -1 unknown (analysis only)

    @classmethod
    def label(cls, models, demos, absorbing: bool) -> "ExpertTransitions":
        """Features of ``demos`` and c from the (frozen) posterior of ``models``."""
        m, d = models, demos
        term = torch.as_tensor(d.terminated, dtype=torch.float32)
        s = m.norm.features(torch.as_tensor(d.obs))
        a = torch.as_tensor(d.action)
        s_next = m.norm.features(torch.as_tensor(d.next_obs), term if absorbing else None)
        if m.posterior is not None:
            c, log_q, c_next = infer_latents(m.posterior, s, a, d.episode_slices(), s_next)
        else:
            c, log_q, c_next = (torch.zeros(len(d), dtype=torch.long), torch.zeros(len(d)),
                                torch.zeros(len(d), dtype=torch.long))
        if absorbing:     # as on the policy side: the absorbing state keeps the sub-task, c' = c
            tmask = term.bool()
            c_next[tmask] = c[tmask]
        return cls(s, a, s_next, term, c, log_q, c_next, d.scenario, d.true_phase)

    def __len__(self) -> int:
        return len(self.a)

    def as_transitions(self, models) -> Transitions:
        """These rows as the reward reads them (one-hot c and c', the terminal flags)."""
        return Transitions(self.s, self.a, models.one_hot(self.c), self.s_next, models.one_hot(self.c_next),
                           terminal=self.terminal)

    def bc_term(self, models, weight: float, generator: torch.Generator):
        """w · −log π(a_E|s_E,c_E) on expert rows drawn per policy minibatch, for the policy loss
        (``bc_weight``: a documented deviation from the paper); None when w = 0."""
        if weight <= 0:
            return None
        c1h = models.one_hot(self.c)

        def term(idx, logp):
            ei = torch.randint(len(self), (len(idx),), generator=generator)
            return -weight * models.policy.log_prob(self.a[ei], self.s[ei], c1h[ei]).mean()
        return term


def bc_weight(cfg, iteration: int) -> float:
    """The behaviour-cloning weight at ``iteration``: ``bc_weight``, falling linearly to 0 over
    ``bc_anneal_iters`` (0 = constant; -1 = the whole run, steps / (num_envs × rollout_steps))."""
    if cfg.bc_weight <= 0:
        return 0.0
    if cfg.bc_anneal_iters == 0:
        return cfg.bc_weight
    T = cfg.bc_anneal_iters if cfg.bc_anneal_iters > 0 else math.ceil(cfg.steps / (cfg.num_envs * cfg.rollout_steps))
    return cfg.bc_weight * max(0.0, 1.0 - iteration / T)


class Empowerment:
    """Ω_ϕ(a|s,c,s') and Φ_φ(s,c) with their optimisers (``aux_lr``); ``generator`` draws minibatches.
    Checkpoint state: ``{"opt_inverse", "opt_potential"}``."""

    def __init__(self, models, cfg, generator: torch.Generator):
        self.models, self.cfg, self.generator = models, cfg, generator
        self.opt_inverse = torch.optim.Adam(models.inverse.parameters(), lr=cfg.aux_lr, fused=True)
        self.opt_potential = torch.optim.Adam(models.potential.parameters(), lr=cfg.aux_lr, fused=True)

    def update(self, f: dict, iteration: int) -> dict:
        """Ω by l_q = |mean Ω(s,c,s') − a|² (Eq. 8), then Φ by l_I = (log Ω − (log π + Φ))² (Eq. 9),
        ``inverse_model_updates`` steps each; leaves ``f["log_omega"]`` (the updated Ω's log-likelihood)."""
        cfg, m, n = self.cfg, self.models, f["n"]
        s, a, c1h, s_next = f["s"], f["a"], f["c1h"], f["s_next"]
        for _ in range(cfg.inverse_model_updates):
            idx = torch.randint(n, (min(cfg.disc_batch, n),), generator=self.generator)
            pred = m.inverse.mean(s[idx], c1h[idx], s_next[idx])
            l_q = L.inverse_model_loss(pred, a[idx])
            self.opt_inverse.zero_grad(); l_q.backward(); self.opt_inverse.step()
            m.inverse.set_std_from_errors(((pred.detach() - a[idx]) ** 2).mean(0))
        with torch.no_grad():
            f["log_omega"] = m.inverse.log_prob(a, s, c1h, s_next)
        log_pi_all = f["logp"]        # π has not changed since the rollout: its own log π(a|s,c)
        for _ in range(cfg.inverse_model_updates):
            idx = torch.randint(n, (min(cfg.disc_batch, n),), generator=self.generator)
            l_I = L.empowerment_loss(f["log_omega"][idx], log_pi_all[idx], m.potential(s[idx], c1h[idx]))
            self.opt_potential.zero_grad(); l_I.backward(); self.opt_potential.step()
        return {"losses/l_q": finite("l_q", l_q, iteration), "losses/l_I": finite("l_I", l_I, iteration)}

    def policy_term(self, f: dict):
        """λ_I l_I as a function of (rows, log π of the current π) for the policy loss (Eq. 13: the
        objective has −λ_I l_I), Ω and Φ detached; None when λ_I = 0. Needs :meth:`update` and the
        discriminator's ``f["phi"]`` on these rows first."""
        lam = self.cfg.lambda_I
        if lam <= 0:
            return None
        log_omega, phi = f["log_omega"], f["phi"][0]
        return lambda idx, logp: lam * L.empowerment_loss(log_omega[idx], logp, phi[idx])

    def state_dict(self) -> dict:
        return {"opt_inverse": self.opt_inverse.state_dict(), "opt_potential": self.opt_potential.state_dict()}

    def load_state_dict(self, st: dict) -> None:
        self.opt_inverse.load_state_dict(st["opt_inverse"])
        self.opt_potential.load_state_dict(st["opt_potential"])


class Discriminator:
    """Trains r_ξ (only: Φ is trained by l_I) through the composed reward's logit (:class:`Reward`).
    Checkpoint state: ``{"opt_disc", "disc_negatives"}`` (the random policy's rows it adds)."""

    REPLAY_KEYS = ("s", "a", "c1h", "s_next", "cn1h", "terminal", "steps_left")

    def __init__(self, reward: Reward, cfg, generator: torch.Generator):
        self.reward, self.models, self.cfg, self.generator = reward, reward.models, cfg, generator
        self.opt = torch.optim.Adam(self.models.reward.parameters(), lr=cfg.disc_lr, fused=True)
        self.negatives: dict | None = None  # a uniform-random policy's rows (disc_random_negatives), every update

    def update(self, f: dict, expert: ExpertTransitions, iteration: int, updates: int | None = None) -> dict:
        """``updates`` (default ``disc_updates``) steps of the BCE with expert = 1 and policy = 0 (Eqs. 10-11),
        policy rows from this rollout (and the random policy's, ``disc_random_negatives``), plus the absorbing self-loop s_a → s_a once
        per terminated episode (weighted for the rest of the horizon, DAC's padding, or once: ``absorbing_weight``). Leaves ``f["phi"]``
        (airl: Φ(s,c), Φ'(s',c') on this rollout, reused by r̂)."""
        if expert is None:
            raise ValueError("the discriminator needs the expert transitions: Trainer.pretrain() (or resume) labels them")
        cfg, m, gen = self.cfg, self.models, self.generator
        reward = self.reward
        airl = reward.shaped
        n = f["n"]
        old = [self.negatives] if self.negatives is not None else []
        # the policy rows D sees: this rollout's, then the random policy's
        P = f if not old else {k: torch.cat([f[k]] + [o[k] for o in old]) for k in self.REPLAY_KEYS}
        s, a, c1h, terminal = (P[k] for k in ("s", "a", "c1h", "terminal"))
        nP = len(s)
        ti = terminal.nonzero()[:, 0] if cfg.absorbing else terminal.new_zeros(0, dtype=torch.long)
        E_n = len(expert)
        B = min(cfg.disc_batch, n)
        # an absorbing sample stands for the rest of the horizon spent in s_a (absorbing_weight horizon:
        # DAC's padding) or for one row (once: DAC's code), scaled like the minibatch subsamples the rollout(s)
        per_row = P["steps_left"][ti].clamp_min(1.0) if cfg.absorbing_weight == "horizon" else torch.ones(len(ti))
        w_abs = per_row * (B / nP)
        losses = []
        U, EB = updates or cfg.disc_updates, min(cfg.disc_batch, E_n)
        all_pi = torch.randint(nP, (U, B), generator=gen)
        all_ei = torch.randint(E_n, (U, EB), generator=gen)
        # Φ is trained by l_I, not by D, and π is fixed: the airl logit's Φ and log π terms are
        # constants here, computed once (Φ's also reused for r̂)
        nA = len(ti)
        act_dim = a.shape[-1]
        with torch.no_grad():
            # the rows of all U minibatches, gathered once: [U, policy B | absorbing nA | expert EB, ·];
            # the absorbing rows are the self-loop s_a → s_a, once per policy episode that terminated
            s_abs, a_abs = m.absorbing_features(nA), torch.zeros(nA, act_dim)

            def rows(policy_x, absorbing_x, expert_rows):
                return torch.cat([policy_x[all_pi], absorbing_x.expand(U, *absorbing_x.shape), expert_rows], 1)

            E_s, E_a, E_c1h = expert.s[all_ei], expert.a[all_ei], m.one_hot(expert.c[all_ei])
            R = {"s": rows(s, s_abs, E_s), "a": rows(a, a_abs, E_a), "c": rows(c1h, c1h[ti], E_c1h)}
            if airl:
                # the offset of each source once: the policy's over the rollout (with the rollout's
                # own log π; Φ terms kept for r̂), the random policy's (log π and Φ of the current
                # networks), the absorbing self-loop's, the expert minibatches'
                rollout = transitions(f, log_pi=True)
                f["phi"] = reward.potential_terms(rollout)
                off_pi = [reward.logit_offset(rollout, f["phi"])]
                off_pi += [reward.logit_offset(transitions(o)) for o in old]
                # at s_a π has no choice (one dummy action, probability 1): log π = 0 there, so D(s_a) = σ(f(s_a)),
                # not f minus the policy network's density of the dummy action at s_a's features
                offset = rows(torch.cat(off_pi),
                              reward.logit_offset(Transitions(s_abs, a_abs, c1h[ti], s_abs, c1h[ti],
                                                              log_pi=torch.zeros(nA))),
                              reward.logit_offset(Transitions(E_s, E_a, E_c1h, expert.s_next[all_ei],
                                                              m.one_hot(expert.c_next[all_ei]),
                                                              terminal=expert.terminal[all_ei])))
        weight = torch.cat([torch.ones(B), w_abs]) if nA else None
        G = min(B, EB)          # gradient-penalty pairs per update: policy rows 0..G, expert rows 0..G
        gp_abs = bool(nA) and cfg.grad_penalty_absorbing    # (+ the absorbing rows B..B+nA)
        fs = s.shape[-1]
        reward_of_rows = lambda x: reward.base(x[:, :fs], x[:, fs:fs + act_dim], x[:, fs + act_dim:])  # noqa: E731
        stats = {}
        for u in range(U):
            z = reward.base(R["s"][u], R["a"][u], R["c"][u])        # gail: z = r_ξ
            if airl:                                            # airl: z = f − log π (Eq. 10)
                z = z + offset[u]
            z_pi, z_E = z[:B + nA], z[B + nA:]
            loss_d = L.discriminator_loss(z_E, z_pi, weight)
            losses.append(finite("discriminator", loss_d, iteration))
            if cfg.logit_l2 > 0:
                loss_d = loss_d + cfg.logit_l2 * (z_E.pow(2).mean() + z_pi.pow(2).mean())
            if cfg.grad_penalty > 0:    # on r_ξ's input (the airl offset is a constant here)
                x = torch.cat([R[k][u] for k in ("s", "a", "c")], -1)
                x_pi, x_E, gp_w = x[:G], x[B + nA:B + nA + G], None
                if gp_abs:        # + the absorbing self-loops, each paired with an expert row, weighted as in the BCE
                    x_pi = torch.cat([x_pi, x[B:B + nA]])
                    x_E = torch.cat([x_E, x[B + nA + torch.arange(nA) % EB]])
                    gp_w = torch.cat([torch.ones(G), w_abs])
                gp = L.gradient_penalty(reward_of_rows, x_E, x_pi, torch.rand(len(x_pi), 1, generator=gen),
                                        weight=gp_w)
                loss_d = loss_d + cfg.grad_penalty * gp
                stats["losses/grad_penalty"] = finite("grad_penalty", gp, iteration)
            self.opt.zero_grad(); loss_d.backward(); self.opt.step()
        with torch.no_grad():
            if cfg.absorbing:     # r̂ per step at s_a: the tail a termination earns
                stats["reward/absorbing_r_hat"] = reward.absorbing_r_hat()
            return {"losses/discriminator": losses[-1], "losses/discriminator_first": losses[0], **stats,
                    "reward/D_expert": float(torch.sigmoid(z_E).mean()),
                    "reward/D_policy": float(torch.sigmoid(z_pi).mean())}

    def state_dict(self) -> dict:
        return {"opt_disc": self.opt.state_dict(), "disc_negatives": self.negatives}

    def load_state_dict(self, st: dict) -> None:
        self.opt.load_state_dict(st["opt_disc"])
        # (checkpoints written before --disc-replay was removed hold "disc_replay": [] at its "off" value 1)
        self.negatives = st.get("disc_negatives")
