"""The off-policy learner: soft actor-critic (Haarnoja et al. 2018) on a replay buffer, DAC-style
(Kostrikov et al. 2019), for every preset (``--learner sac``).

The learner interface of :class:`seairl.core.ppo.PPO` (:class:`seairl.core.learners.Learner`): rollouts join
the replay buffer (:meth:`SAC.observe`); the reward's own updates learn on replayed policy transitions vs the
expert's, as in DAC (:meth:`SAC.reward_rows`), and the policy on other replayed minibatches
(:meth:`SAC.policy_rows`). Per gradient step on a minibatch of the
buffer (rewards recomputed by the caller with the *current* r_ξ, Φ, Φ':
:meth:`seairl.core.reward.Reward.policy_reward`, absorbing tail included):

* critics: Σ_j (Q_j(s,c,a) − y)², y = r_learn + γ(1 − terminal)[min_j Q'_j(s',c',a') − α log π(a'|s',c')]
  (:func:`seairl.core.losses.soft_bellman_target`), a' ~ π(·|s',c') with the c' the transition was
  collected with (the frozen posterior's);
* actor: E[α log π(ã|s,c) − min_j Q_j(s,c,ã)] (+ the caller's terms: −λ_I l_I's λ_I l_I, the BC term);
* temperature: α = exp(log α) learned towards the entropy target H̄ = −|A| (``sac_alpha`` < 0), or fixed;
* target critics: Polyak averaging with ``sac_tau``.

The absorbing state (DAC) enters through r_learn: a terminal transition's target is r̂/σ + γ V(s_a)/σ
with V(s_a) = r̂(s_a)/(1 − γ) and no bootstrap. V(s_a) carries no entropy term (its action is fixed),
while living states earn α·(−log π) per step; with the target entropy −|A| < 0 that is a small cost
of living (≈ 0.3 per step on Hopper at α ≈ 0.1, against r_learn ≈ 1-4), not measured separately.

**The actor is the session's π**, :class:`seairl.core.networks.GaussianPolicy` with ``squash``: a =
tanh(u), u ~ N(μ(s,c), σ) with PPO's MLP mean and state-independent log-std, so actions stay in the
box [−1, 1] and log π carries the tanh Jacobian. Every reader of π (the numpy rollout actor,
evaluation, pretraining, the BC term, the AIRL logit) goes through the policy's methods, which know
both kinds. Squashing is not optional: with PPO's unsquashed π the critic extrapolated beyond the box
and Q diverged (10⁵ within 4k Hopper steps); feeding the critics clip(a) kept 26-36% of the means
outside the box, where clip's gradient is zero (Hopper GAIL ~800 at 60k steps); a straight-through
clip let them run away.
"""
from __future__ import annotations

import copy
import math

import torch
from torch import nn

from . import losses as L
from .config import ConfigError

BUFFER_KEYS = {"s": torch.float32, "a": torch.float32, "c": torch.long, "s_next": torch.float32,
               "c_next": torch.long, "terminal": torch.float32, "log_q": torch.float32,
               "steps_left": torch.float32, "env_reward": torch.float32}
"""What one replayed transition holds: features s and s' (the absorbing state's where it terminated),
the action as drawn, c and c' (indices), the terminal flag, log Q(c|·) at collection (λ_q log Q of
r̂; Q is frozen), the steps left in the episode (the discriminator's absorbing weight) and the
environment's own reward (for the oracle control only; no learned reward reads it). Buffers written
before 2026-12-23 also hold the collecting π's log π; it is ignored."""


class TwinCritic(nn.Module):
    """Q_1, Q_2(s, c, a) as one ensemble MLP (ReLU): each layer a batched matmul over the two
    critics (half the ops of two nets). ``forward`` returns [2, n]."""

    def __init__(self, inp: int, hidden: tuple[int, ...], n: int = 2):
        super().__init__()
        dims = (inp, *hidden, 1)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for d_in, d_out in zip(dims[:-1], dims[1:]):
            bound = 1.0 / math.sqrt(d_in)       # nn.Linear's default initialisation, per critic
            self.weights.append(nn.Parameter(torch.empty(n, d_in, d_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(n, 1, d_out).uniform_(-bound, bound)))
        self.n = n

    def forward(self, s: torch.Tensor, c: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        x = torch.cat([s, c, a], -1).expand(self.n, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = torch.relu(x)
        return x.squeeze(-1)


class ReplayBuffer:
    """A ring buffer of transitions (``keys``: name → dtype, default :data:`BUFFER_KEYS`), allocated
    at the first :meth:`add`."""

    def __init__(self, capacity: int, keys: dict | None = None):
        self.capacity, self.size, self.pos = int(capacity), 0, 0
        self.keys = dict(keys or BUFFER_KEYS)
        self.data: dict[str, torch.Tensor] = {}

    def __len__(self) -> int:
        return self.size

    def add(self, rows: dict) -> None:
        n = len(rows["s"])
        if not self.data:
            self.data = {k: torch.zeros((self.capacity, *rows[k].shape[1:]), dtype=dt)
                         for k, dt in self.keys.items()}
        idx = (self.pos + torch.arange(n)) % self.capacity
        for k, dt in self.keys.items():
            self.data[k][idx] = rows[k].to(dt)
        self.pos = int((self.pos + n) % self.capacity)
        self.size = min(self.capacity, self.size + n)

    def sample(self, n: int, generator: torch.Generator) -> dict:
        """``n`` rows drawn uniformly (with replacement) from the whole buffer."""
        idx = torch.randint(self.size, (n,), generator=generator)
        return {k: v[idx] for k, v in self.data.items()}

    def state_dict(self) -> dict:
        """The filled rows in insertion order (oldest first), so a resumed run writes on after them."""
        if self.size < self.capacity:
            order = torch.arange(self.size)
        else:
            order = (self.pos + torch.arange(self.capacity)) % self.capacity
        return {"capacity": self.capacity, "rows": {k: v[order].clone() for k, v in self.data.items()}}

    def load_state_dict(self, st: dict) -> None:
        """Rows of :meth:`state_dict`; a float key the file lacks (written by an earlier version) is filled
        with NaN; a key the buffer does not hold is ignored."""
        self.capacity = int(st["capacity"])
        self.clear()
        rows = st["rows"]
        if rows and len(rows["s"]):
            n = len(rows["s"])
            missing = [k for k in self.keys if k not in rows]
            if any(not self.keys[k].is_floating_point for k in missing):
                raise KeyError(f"the replay buffer lacks {missing}")
            self.add({**rows, **{k: torch.full((n,), math.nan) for k in missing}})

    def clear(self) -> None:
        """Empty (capacity and keys kept)."""
        self.__init__(self.capacity, self.keys)


class SAC:
    """SAC on π_θ(a|s,c) (the session's policy) with twin critics of ``cfg.hidden``; Adam at ``cfg.sac_lr``
    for actor, critics and temperature; ``generator`` draws minibatches and noise.
    Checkpoint state: ``{"sac": {critic, critic_target, log_alpha, optimisers}}``; the buffer is
    written beside the checkpoint (:meth:`replay_state`)."""
    title = "SAC (off-policy, `--learner sac`; ML5's transfer phase runs PPO)"
    squash = True           # π is tanh-squashed (a ∈ [−1, 1])
    keeps_replay = True     # the buffer is written beside every checkpoint

    def __init__(self, policy, models, cfg, generator: torch.Generator, buffer_keys: dict | None = None):
        """``buffer_keys``: what a replayed transition holds (name → dtype; default :data:`BUFFER_KEYS`,
        what the trainer's discriminator, Ω/Φ and reward read; the transfer phase stores its frozen
        reward ``r`` instead)."""
        self.policy, self.cfg, self.generator = policy, cfg, generator
        self.models = models
        inp = policy.mean_net[0].in_features + models.act_dim
        self.critic = TwinCritic(inp, tuple(cfg.hidden))
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.learn_alpha = cfg.sac_alpha < 0
        self.log_alpha = torch.tensor(math.log(cfg.sac_init_alpha if self.learn_alpha else max(cfg.sac_alpha, 1e-30)),
                                      requires_grad=self.learn_alpha)
        self.target_entropy = float(cfg.sac_target_entropy) * models.act_dim      # H̄ = −|A| by default
        self.opt_actor = torch.optim.Adam(policy.parameters(), lr=cfg.sac_lr, fused=True)
        self.opt_critic = torch.optim.Adam(self.critic.parameters(), lr=cfg.sac_lr, fused=True)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=cfg.sac_lr) if self.learn_alpha else None
        self.buffer = ReplayBuffer(cfg.sac_buffer, buffer_keys)
        if not policy.squash:
            raise ValueError("SAC needs the squashed policy (Models of a --learner sac config)")

    @classmethod
    def build(cls, cfg, models, policy, generator: torch.Generator, *, action_box=None, buffer_keys=None,
              **_) -> "SAC":
        """The factory's constructor (:func:`seairl.core.learners.make_learner`); ``action_box()`` gives the
        environment's (low, high), refused unless [−1, 1]."""
        if action_box is not None:
            cls.check_action_box(*action_box())
        return cls(policy, models, cfg, generator, buffer_keys=buffer_keys)

    @property
    def state_value(self):
        """None: SAC bootstraps from its critics, nothing is evaluated at collection."""
        return None

    def load_start(self, st: dict, restart_alpha: bool = False) -> None:
        """Start from a session checkpoint ``st``: a SAC session's critics, their targets and the temperature
        (their optimisers at this run's ``sac_lr``; the actor's optimiser starts fresh; ``restart_alpha``: the
        temperature back at ``sac_init_alpha``). A checkpoint without SAC state (a PPO session) leaves
        the fresh critics."""
        if "sac" not in st:
            return
        self.load_state_dict({"sac": {**st["sac"], "opt_actor": self.opt_actor.state_dict()}})
        for opt in (self.opt_critic, self.opt_alpha):
            for g in (opt.param_groups if opt is not None else []):
                g["lr"] = self.cfg.sac_lr           # this run's rates, not the saved optimiser's
        if restart_alpha and self.learn_alpha:
            with torch.no_grad():
                self.log_alpha.fill_(math.log(self.cfg.sac_init_alpha))

    @staticmethod
    def check_action_box(low, high) -> None:
        """The squashed π acts in [−1, 1]: refuse environments whose action box is another."""
        import numpy as np
        if not (np.allclose(low, -1.0) and np.allclose(high, 1.0)):
            raise ConfigError(f"--learner sac acts in the action box [-1, 1] (tanh-squashed); this environment's "
                             f"box is [{np.min(low):g}, {np.max(high):g}]: use --learner ppo, or rescale the "
                             f"actions (e.g. gymnasium.wrappers.RescaleAction) in the suite")

    @property
    def rollout_steps(self) -> int:
        """Environment steps per env collected between two rounds of updates."""
        return self.cfg.rollout_steps

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp()) if self.cfg.sac_alpha < 0 else float(self.cfg.sac_alpha)

    # ------------------------------------------------------------------ the buffer
    def observe(self, f: dict) -> None:
        """Add a rollout's flat rows (:meth:`seairl.core.rollout.Batch.rows`) to the buffer."""
        self.buffer.add(f)

    @property
    def ready(self) -> bool:
        """Enough transitions for updates (``sac_warmup_steps``; the policy collects meanwhile)."""
        return len(self.buffer) >= max(self.cfg.sac_warmup_steps, 1)

    def sample(self, n: int, log_pi: bool = True) -> dict:
        """``n`` replayed transitions as flat rows (with one-hot ``c1h``/``cn1h``, ``n`` and, with
        ``log_pi``, the *current* π's ``logp`` of their actions: what the AIRL logit and l_I need,
        Eqs. 9-10)."""
        return self.as_rows(self.buffer.sample(n, self.generator), log_pi)

    def as_rows(self, rows: dict, log_pi: bool = True) -> dict:
        """Buffer rows as :meth:`sample` returns them (one-hot c, ``n``, the current π's ``logp``)."""
        m = self.models
        rows["c1h"], rows["cn1h"] = m.one_hot(rows["c"]), m.one_hot(rows["c_next"])
        rows["n"] = len(rows["s"])
        if log_pi:
            with torch.no_grad():
                rows["logp"] = self.policy.log_prob(rows["a"], rows["s"], rows["c1h"])
        return rows

    def stats(self) -> dict:
        return {"sac/buffer": len(self.buffer)}

    def reward_rows(self, rows: dict, log_pi: bool = True) -> dict:
        """The rows the reward nets learn from: ``disc_updates × disc_batch`` replayed transitions, with the
        current π's ``logp`` if ``log_pi``; ``rows`` (the new rollout) are in the buffer already."""
        return self.sample(self.cfg.disc_updates * self.cfg.disc_batch, log_pi=log_pi)

    def policy_rows(self, rows: dict) -> dict:
        """The rows the policy learns from: ``sac_utd × len(rows)`` minibatches of ``sac_batch`` replayed transitions."""
        return self.sample(self.updates_per_iteration(len(rows["s"])) * self.cfg.sac_batch, log_pi=False)

    def replay_state(self, iteration: int) -> dict:
        """The replay buffer as of ``iteration`` (written beside that checkpoint:
        :meth:`seairl.io.sessions.SessionWriter.save_replay`)."""
        return {"iteration": int(iteration), **self.buffer.state_dict()}

    def load_replay_state(self, st: dict) -> None:
        self.buffer.load_state_dict(st)

    def clear_replay(self) -> None:
        self.buffer.clear()

    # ------------------------------------------------------------------ updates
    def updates_per_iteration(self, new_steps: int) -> int:
        """Gradient steps after a rollout of ``new_steps`` transitions: ``sac_utd`` × new_steps."""
        return max(1, round(self.cfg.sac_utd * new_steps))

    def update(self, rows: dict, reward: torch.Tensor, extra_loss=None) -> dict:
        """One gradient step per minibatch of ``rows`` (``U × sac_batch`` replayed rows from
        :meth:`sample`, ``reward`` [U·B] their r_learn): critics, then actor and
        temperature, then the targets. ``extra_loss(idx, log_prob)`` is added to the actor
        loss, ``idx`` the minibatch's rows of ``rows`` and ``log_prob`` the current π's log-likelihood
        of their stored actions (as PPO passes it). Returns the last step's losses
        (and, with ``sac_cql_weight`` > 0, its unweighted CQL(H) penalty, ``sac/cql_penalty``)."""
        cfg, pol, gen = self.cfg, self.policy, self.generator
        B = cfg.sac_batch
        U = len(reward) // B
        gamma, tau = cfg.gamma, cfg.sac_tau
        s, c1h, a, sn, cn1h, term = rows["s"], rows["c1h"], rows["a"], rows["s_next"], rows["cn1h"], rows["terminal"]
        critic_params = list(self.critic.parameters())
        target_params = list(self.critic_target.parameters())
        l_cql = None
        for u in range(U):
            sl = slice(u * B, (u + 1) * B)
            alpha = self.alpha
            with torch.no_grad():
                a2, logp2, _ = pol.sample(sn[sl], cn1h[sl], generator=gen)
                y = L.soft_bellman_target(reward[sl], term[sl], self.critic_target(sn[sl], cn1h[sl], a2),
                                          logp2, alpha, gamma)
            q_data = self.critic(s[sl], c1h[sl], a[sl])
            l_q = L.sac_critic_loss(q_data, y)
            if cfg.sac_cql_weight > 0:
                l_cql = self.cql_term(s[sl], c1h[sl], sn[sl], cn1h[sl], q_data)
                l_q = l_q + cfg.sac_cql_weight * l_cql
            self.opt_critic.zero_grad(); l_q.backward(); self.opt_critic.step()
            a_pi, log_pi, mean = pol.sample(s[sl], c1h[sl], generator=gen)     # reparameterised
            self.critic.requires_grad_(False)
            l_pi = L.sac_actor_loss(self.critic(s[sl], c1h[sl], a_pi), log_pi, alpha)
            self.critic.requires_grad_(True)
            if extra_loss is not None:
                l_pi = l_pi + extra_loss(torch.arange(sl.start, sl.stop), pol.log_prob_of_mean(a[sl], mean))
            self.opt_actor.zero_grad(); l_pi.backward(); self.opt_actor.step()
            if self.learn_alpha:
                l_a = L.sac_temperature_loss(self.log_alpha, log_pi, self.target_entropy)
                self.opt_alpha.zero_grad(); l_a.backward(); self.opt_alpha.step()
            with torch.no_grad():
                torch._foreach_lerp_(target_params, critic_params, tau)
        return {"losses/policy": l_pi.detach(), "losses/value": l_q.detach(),
                "losses/entropy": -log_pi.detach().mean(), "sac/alpha": self.alpha,
                "sac/q_mean": float(y.mean()), "sac/buffer": len(self.buffer),
                **({"sac/cql_penalty": float(l_cql.detach())} if l_cql is not None else {})}

    def cql_term(self, s, c1h, sn, cn1h, q_data) -> torch.Tensor:
        """:func:`seairl.core.losses.cql_penalty` on a minibatch: N = ``sac_cql_samples`` actions per state
        from each of uniform on [−1, 1]^A (log μ = −A log 2), π(·|s,c) and π(·|s',c') (log μ = their
        log π, no gradient into π), all valued at (s, c)."""
        n, N, A = len(s), self.cfg.sac_cql_samples, self.models.act_dim
        rep = lambda x: x.repeat_interleave(N, 0)
        s_r, c_r = rep(s), rep(c1h)
        with torch.no_grad():
            a_u = torch.rand(n * N, A, generator=self.generator) * 2 - 1
            a_s, lp_s, _ = self.policy.sample(s_r, c_r, generator=self.generator)
            a_n, lp_n, _ = self.policy.sample(rep(sn), rep(cn1h), generator=self.generator)
        acts = torch.cat([a_u, a_s, a_n])
        q = self.critic(torch.cat([s_r] * 3), torch.cat([c_r] * 3), acts).reshape(2, 3, n, N)
        q = q.permute(0, 2, 1, 3).reshape(2, n, 3 * N)
        logd = torch.cat([torch.full((n, N), -A * math.log(2.0)), lp_s.reshape(n, N), lp_n.reshape(n, N)], -1)
        return L.cql_penalty(q_data, q, logd)

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict:
        return {"sac": {"critic": self.critic.state_dict(), "critic_target": self.critic_target.state_dict(),
                        "log_alpha": self.log_alpha.detach().clone(), "opt_actor": self.opt_actor.state_dict(),
                        "opt_critic": self.opt_critic.state_dict(),
                        "opt_alpha": self.opt_alpha.state_dict() if self.opt_alpha else None}}

    def load_state_dict(self, st: dict) -> None:
        st = st["sac"]
        self.critic.load_state_dict(st["critic"])
        self.critic_target.load_state_dict(st["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(st["log_alpha"])
        self.opt_actor.load_state_dict(st["opt_actor"])
        self.opt_critic.load_state_dict(st["opt_critic"])
        if self.opt_alpha is not None and st.get("opt_alpha") is not None:
            self.opt_alpha.load_state_dict(st["opt_alpha"])
