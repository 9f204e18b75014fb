"""One flat training config; the four algorithms are presets of it (docs/method.md).

An algorithm is two switches (:class:`Algorithm`): the reward form, and where the sub-task latent
c enters.

| algo   | reward_form | latent | posterior Q (VAE, λ_q log Q) | empowerment (Ω, Φ, l_I) | reward |
|--------|-------------|--------|------------------------------|-------------------------|-----------|
| gail   | gail        | none   | off                          | off                     | D(s,a)    |
| digail | gail        | policy | on (c in π, V)               | off                     | D(s,a)    |
| eairl  | airl        | none   | off                          | on                      | r(s,a)    |
| seairl | airl        | reward | on (c in π, V, Φ, Ω)         | on                      | r(s,a,c)  |

``airl`` implies empowerment: Φ is the potential of the shaped reward f and is trained by l_I
(Eq. 9), so there is no airl without it and nothing for Ω/Φ to do under gail. ``latent`` none
means K = 0 (``latent_dim`` 0): "no c" is the same code path as "c" with a latent of width 0.
"""
from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Literal

import tyro

SCHEMA_VERSION = 3
"""3 (2026-12-15): ``latent`` (none / policy / reward) replaces ``use_posterior`` and ``reward_latent``;
``use_empowerment`` is gone (it always equalled ``reward_form == "airl"``). Older files are mapped
when read (:meth:`TrainConfig.from_dict`) and keep their ``schema_version``, which says under which
rules they were trained. 2: ``reward_latent`` (DIGAIL's discriminator no longer sees c); a version-1
config is read with c in the reward wherever there is a latent: c entered every preset's reward then."""
ALGOS = ("gail", "digail", "eairl", "seairl")          # the adversarial presets
ALL_ALGOS = ALGOS + ("bc",)                             # + behaviour cloning, the floor


@dataclass(frozen=True)
class Algorithm:
    """The switches that make an algorithm (the table above); :attr:`TrainConfig.spec` of a config.
    Every part of the core asks these, and nothing else, which algorithm it is running."""

    reward_form: str
    """gail: D = sigmoid(r_ξ); airl: D = sigmoid(f − log π), f = r_ξ + γΦ'(s',c') − Φ(s,c) (Eq. 10)."""
    latent: str
    """Where c enters: none; policy (Q, π(a|s,c), V(s,c), λ_q log Q in r̂); reward (also r_ξ, Φ, Ω)."""

    @property
    def empowerment(self) -> bool:
        """Ω by l_q (Eq. 8), Φ by l_I (Eq. 9), −λ_I l_I in the policy loss: the airl form's potential."""
        return self.reward_form == "airl"

    @property
    def posterior(self) -> bool:
        """Q is pretrained (Alg. 1 line 2), frozen, drives c in rollouts and gives the λ_q log Q bonus."""
        return self.latent != "none"

    @property
    def reward_sees_c(self) -> bool:
        """r_ξ(s,a,c) (SEAIRL) rather than r_ξ(s,a) (DIGAIL's D(s,a), GAIL, EAIRL)."""
        return self.latent == "reward"


ALGORITHMS: dict[str, Algorithm] = {
    "gail": Algorithm("gail", "none"), "digail": Algorithm("gail", "policy"),
    "eairl": Algorithm("airl", "none"), "seairl": Algorithm("airl", "reward"),
    "bc": Algorithm("gail", "none"),        # no adversarial phase; the fields only keep the config whole
}


class ConfigError(ValueError):
    """A combination of switches that makes no sense; the message names them."""


@dataclass
class TrainConfig:
    """Every knob of a training session (written resolved to ``config.json``)."""

    # --- what ---
    algo: Literal["gail", "digail", "eairl", "seairl", "bc"] = "seairl"
    """Algorithm preset; sets reward_form / latent / latent_dim (:data:`ALGORITHMS`).
    bc = behaviour cloning on the same demonstrations (no adversarial phase: --steps 0)."""
    suite: str = "mt10"
    """Benchmark suite: hopper, walker, fetch, mt10, ml5, or gym:<EnvId> (any Gymnasium continuous-control
    task, e.g. gym:HalfCheetah-v5; bring its demonstrations with --demos)."""
    scenarios: tuple[str, ...] = ()
    """Restrict training to these scenarios (default: all train scenarios of the suite)."""
    episode_length: int = 0
    """Episode horizon in environment steps; 0 = the suite's own (hopper / walker 1,000, fetch 50, mt10 / ml5 200,
    gym:<EnvId> its TimeLimit; `seairl suites`). Every environment of the session uses it: training, the
    evaluations, ML5's transfer phase, the viewers (:func:`seairl.envs.session_suite`). The paper does not state
    Meta-World's; its own default is 500. Demonstrations are used as they were collected (`seairl demos
    --episode-length N` collects the built-in expert's at N)."""
    demos: str = ""
    """Demonstrations: a .npz from `seairl demos`, or minari:<dataset-id> (a local Minari dataset whose spaces
    match the suite); default: data/<suite>_demos.npz, made with the built-in expert if missing."""
    demo_episodes_per_scenario: int = 20
    """Episodes per scenario when the default demonstrations file has to be made."""
    seed: int = 0
    """Seed of networks, rollouts and pretraining (environments: seed × 10,000 + …)."""
    steps: int = 200_000
    """Total environment steps of the adversarial phase."""
    session: str = ""
    """Session name under sessions_dir (default: <algo>-<suite>-s<seed>)."""
    sessions_dir: str = "sessions"
    """Folder the session folder goes in."""

    # --- algorithm switches (set by --algo, not command-line options) ---
    reward_form: Annotated[Literal["gail", "airl"], tyro.conf.Suppress] = "airl"
    """gail: D(s,a) = sigmoid(r(s,a)); airl: D = sigmoid(f - log pi) with f = r + γΦ'(s',c') - Φ(s,c) (Eq. 10).
    airl also trains the inverse model Ω and the potential Φ (Eqs. 8-9) and adds -λ_I l_I to the policy loss."""
    latent: Annotated[Literal["none", "policy", "reward"], tyro.conf.Suppress] = "reward"
    """Where the sub-task latent c enters. none: nowhere (GAIL, EAIRL). policy: the posterior Q is pretrained
    as a VAE encoder (Alg. 1 line 2) and drives c, c enters π and V, and λ_q log Q is added to the reward
    (DIGAIL; its discriminator is D(s,a)). reward: also r(s,a,c), Φ and Ω (SEAIRL, Eq. 10). Set by the preset."""
    latent_dim: int = 3
    """K, the number of sub-task values c can take (>= 2 with a latent); 0 with --latent none."""
    gail_reward: Literal["neg_log_one_minus_d", "log_d", "logit"] = "neg_log_one_minus_d"
    """GAIL policy reward: -log(1 - D), log D, or logit = log D - log(1 - D) (DAC's; expert is labelled 1);
    --reward-form gail only."""

    # --- networks ---
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layers of the policy π and its value net V (the rollout actor fuses the two, so they
    share a shape); also of the posterior Q unless ``posterior_hidden`` is set. 2x256 = the BC row;
    (64, 64) is the DIGAIL/EAIRL papers' size."""
    posterior_hidden: tuple[int, ...] = ()
    """Hidden layers of the posterior Q_ψ(c|s,a_prev,c_prev); empty = the same as ``hidden``."""
    reward_hidden: tuple[int, ...] = (64, 64)
    """Hidden layers of the reward r_ξ, the potential Φ (and Φ') and the inverse model Ω."""
    init_log_std: float = -0.5
    """Initial log-std of π when it is not pretrained (init = scratch); a pretrained π takes
    its log-std from the fit (maximum likelihood on the held-out demonstrations)."""

    # --- rollouts / PPO ---
    num_envs: int = 8
    """Environments stepped per iteration (in-process unless --env-mode async)."""
    rollout_steps: int = 256
    """Steps per environment per iteration (batch = num_envs * rollout_steps)."""
    env_mode: Literal["sync", "async"] = "sync"
    """sync: all environments in this process (faster here: the simulators step in < 1 ms); async:
    one worker process each."""
    gamma: float = 0.99
    """Discount γ (PPO returns, the shaping term γΦ'(s',c') of f, the absorbing value r̂(s_a)/(1 − γ))."""
    gae_lambda: float = 0.95
    """λ of generalised advantage estimation."""
    lr: float = 3e-4
    """Adam learning rate of the policy π and the value V (PPO). Ω and Φ use aux_lr. The presets
    (``seairl train``, ``preset()``) use 1e-4 from a pretrained start, 3e-4 with --init scratch."""
    aux_lr: float = 3e-4
    """Adam learning rate of the inverse model Ω and the potential Φ (Eqs. 8-9; airl only), the same for every preset."""
    ppo_epochs: int = 10
    """PPO epochs over each rollout. The presets use 4 from a pretrained start, 10 with --init scratch."""
    minibatch_size: int = 256
    """PPO minibatch size (transitions)."""
    clip: float = 0.2
    """PPO clip range ε of the probability ratio."""
    value_coef: float = 0.5
    """Weight of the value loss in the PPO loss."""
    max_grad_norm: float = 0.5
    """Gradient-norm clip of the PPO update."""
    lambda_h: float = 0.0
    """Entropy bonus λ_h H(π) (Eq. 13)."""
    lambda_I: float = 1e-3
    """Weight of the empowerment regulariser l_I in the policy loss (Eq. 13); --reward-form airl only."""
    lambda_q: float = 0.1
    """Weight of the posterior bonus λ_q log Q(c_t|s_t,a_{t-1},c_{t-1}) in r̂ (Eq. 13); none with --latent none."""
    normalize_advantages: bool = True
    """Standardise advantages per PPO minibatch."""
    normalize_rewards: bool = True
    """Divide r̂ by a running estimate of its standard deviation before PPO (scale only)."""
    absorbing: bool = True
    """Model early termination with an absorbing state (DAC-style) instead of ending the return."""

    # --- the learner ---
    learner: Literal["ppo", "sac"] = "ppo"
    """ppo: the paper's on-policy PPO on each rollout (seairl/core/ppo.py). sac: soft actor-critic on a
    replay buffer, DAC-style (seairl/core/sac.py): the discriminator, Ω and Φ learn on replayed policy
    transitions, the rewards of each minibatch are recomputed with the current reward; far fewer
    environment steps, more compute per step. The options of the other learner are refused."""
    sac_lr: float = 3e-4
    """--learner sac: Adam learning rate of the actor π, the twin critics and the temperature."""
    sac_batch: int = 256
    """--learner sac: replayed transitions per gradient step."""
    sac_buffer: int = 1_000_000
    """--learner sac: replay-buffer capacity in transitions (the oldest are overwritten)."""
    sac_utd: float = 1.0
    """--learner sac: gradient steps per environment step (the update-to-data ratio)."""
    sac_warmup_steps: int = 2_000
    """--learner sac: transitions collected (with the starting π) before the first update."""
    sac_tau: float = 0.005
    """--learner sac: Polyak rate of the target critics, Q' ← (1 − τ) Q' + τ Q."""
    sac_alpha: float = -1.0
    """--learner sac: the entropy temperature α; < 0 learns it (from sac_init_alpha) towards the target entropy
    sac_target_entropy × |A|. α = 1 with ``normalize_rewards`` off is Eq. 12's own weight (min E[−f + log π], f in its
    own units). docs/method.md gives what each setting measured."""
    sac_init_alpha: float = 0.1
    """--learner sac: the learned temperature's starting value."""
    sac_target_entropy: float = -1.0
    """--learner sac: the learned temperature's target entropy per action dimension (−1: H̄ = −|A|,
    SAC's default)."""
    sac_cql_weight: float = 0.0
    """--learner sac: weight of CQL(H)'s conservative critic term (Kumar et al. 2020; 0 = off, plain SAC):
    Q pushed down on uniform and π-sampled actions, up on the replayed ones."""
    sac_cql_samples: int = 4
    """--learner sac: actions per state of each kind (uniform, π at s, π at s') in the CQL term."""

    # --- discriminator / reward ---
    disc_lr: float = 1e-3
    """Adam learning rate of the reward / discriminator r_ξ."""
    disc_updates: int = 20
    """Discriminator gradient steps per iteration."""
    disc_batch: int = 512
    """Policy and expert samples per discriminator update (each)."""
    grad_penalty: float = 0.0
    """Weight of the WGAN-GP gradient penalty on the discriminator (E[(‖∇ r_ξ‖ − 1)²] at random
    interpolates of expert and policy (s, a, c) rows; DAC uses 10). 0 = off. For the AIRL presets the
    penalty holds r_ξ, not the logit z = f − log π, to slope ~1, and the log π differences it would have
    to match are several nats: refitting r_ξ of six EAIRL + SAC Hopper sessions (4 × 20 demonstrations)
    under weight 10 left D ≈ 0.1 on the expert's rows with ``grad_penalty_absorbing`` (0.64–0.80
    without); 0.1 gave 0.59–0.66 (0.77–0.87); 0 separated perfectly with unbounded logits
    (``scripts/airl_logit_on_replay.py --refit-gp``; README)."""
    grad_penalty_absorbing: bool = False
    """With ``grad_penalty`` and an absorbing state: the penalty's policy side also takes the absorbing self-loops
    s_a → s_a that the BCE sees, weighted as there (DAC's padding), so the logit at s_a is held Lipschitz to the
    expert's too. Off: the penalty on ordinary policy rows only, and nothing bounds the logit at s_a (which D only
    ever sees as policy), so the AIRL presets' r̂(s_a) and V(s_a) = r̂(s_a)/(1 − γ) can fall without bound."""
    absorbing_weight: Literal["horizon", "once"] = "horizon"
    """With an absorbing state: what one absorbing self-loop s_a → s_a (one per terminated policy episode) weighs
    in the discriminator's BCE and, with ``grad_penalty_absorbing``, in its gradient penalty. ``horizon``: the
    steps left to the horizon (the episode padded with absorbing states to its end, as DAC's paper describes it),
    so a policy that falls early makes the absorbing rows most of D's policy side. ``once``: 1, as DAC's code does
    it (one absorbing transition per terminated episode). The critic's bootstrap V(s_a) = r̂(s_a)/(1 − γ) is the
    same for both."""
    logit_l2: float = 0.0
    """Weight of an L2 penalty on the discriminator's logits (mean z² over expert and policy rows). 0 = off."""
    disc_random_negatives: int = 0
    """Transitions of a uniform-random policy, collected once before the adversarial phase (c from the frozen
    posterior), added to the policy rows of every discriminator update: D also learns that behaviour far from the
    expert is not the expert's. 0 = off (Alg. 1). --learner ppo only; SEAIRL's and EAIRL's default with PPO is
    2048 (:data:`PRESET_LEARNER_DEFAULTS`)."""
    bc_weight: float = 1.0
    """Weight of a behaviour-cloning term −log π(a_E|s_E,c_E) on expert minibatches (c_E: the posterior's
    pseudo-labels) added to the policy loss, annealed linearly to 0 over bc_anneal_iters. **A documented deviation
    from the paper** (docs/method.md says why it is on by default); 0 = off (the paper's objective)."""
    bc_anneal_iters: int = -1
    """Iterations over which bc_weight falls linearly to 0 (0 = constant weight; -1 = over the whole
    run, i.e. steps / (num_envs × rollout_steps) iterations)."""
    target_sync_every: int = 5
    """Copy Φ into the target Φ' every n iterations (EAIRL: 5); Φ' enters f only with --reward-form airl."""
    inverse_model_updates: int = 5
    """Gradient steps per iteration of Ω (l_q, Eq. 8) and of Φ (l_I, Eq. 9); --reward-form airl only."""

    # --- pretraining (Alg. 1 line 2; seairl/core/pretraining.py) ---
    init: Literal["pretrained", "scratch"] = "pretrained"
    """Where π starts. pretrained: from the pretraining fit, for every preset (the VAE decoder
    π(a|s,c) with a posterior, behaviour cloning π(a|s) without). scratch: a random π with
    init_log_std (Alg. 1 re-initialises π after pretraining; Q is still pretrained and frozen)."""
    start_from: str = ""
    """A finished session (folder, or one of its checkpoint files) to start from instead of pretraining:
    adaptation to new scenarios from their few demonstrations (``--demos``). π, V, r_ξ, Φ, Ω, the posterior Q
    (kept frozen) and the observation normaliser are that checkpoint's (default: its latest); the running
    reward scale σ too; optimisers start fresh. Same suite, preset, network sizes and learner as that session.
    The session it names is only read; the config records the checkpoint file used."""
    pretrain_lr: float = 2e-3
    """Adam learning rate of the pretraining fit."""
    pretrain_window: int = 4
    """Steps per truncated window along an episode (Q runs along it with c_{t-1} fed back; the
    window's first c_{t-1}, a_{t-1} come from a no-grad pass of Q along the whole episode)."""
    pretrain_batch_windows: int = 128
    """Windows per gradient step (pretrain_window x this = transitions per step)."""
    pretrain_max_steps: int = 10_000
    """Upper bound on pretraining gradient steps (normally early stopping ends it first)."""
    pretrain_min_steps: int = 2500
    """Gradient steps before early stopping may end the fit or pick its best state: 2,500 × 512
    transitions = the BC row's 5,000 × 256 (held-out likelihood peaked far earlier than return
    on Walker2d; docs/results/pretraining.md)."""
    pretrain_eval_every: int = 100
    """Measure the held-out −log π (and refresh the windows' c_{t-1} context) every n steps."""
    pretrain_patience: int = 8
    """Stop after this many held-out measurements without improvement; the best state is kept."""
    pretrain_heldout: float = 0.1
    """Fraction of each scenario's demonstration episodes held out for early stopping (>= 1
    episode where a scenario has 2 or more). They are never fitted; the discriminator uses all."""
    vae_prev_action: Literal["policy", "expert"] = "policy"
    """The a_{t-1} fed to Q while pretraining: the decoder's own mean action (as Q is fed at
    evaluation) or the demonstrated one (the paper's VAE; with it c stops switching in closed
    loop, docs/results/pretraining.md). Pseudo-labels and rollouts always feed the real a_{t-1}."""
    vae_beta: float = 0.0
    """β of KL(Q || uniform categorical) in the VAE loss (the ELBO has β = 1; 0 by default, a documented
    deviation: pushing Q towards uniform makes its argmax c flicker; docs/findings.md)."""
    vae_temp_start: float = 2.0
    """Gumbel-softmax temperature at the start of pretraining (annealed to vae_temp_end)."""
    vae_temp_end: float = 0.5
    """Gumbel-softmax temperature, annealed geometrically from start to end over vae_temp_steps."""
    vae_temp_steps: int = 1000
    """Pretraining steps of the temperature anneal; early stopping counts only after it."""
    vae_state_dropout: float = 0.0
    """Probability, per row of a pretraining window, that the VAE's decoder π(a|s,c) sees the state zeroed (the
    demonstrations' mean) while Q still reads it: c must then carry what the state would have said about the action
    (a deviation from the paper's VAE, whose decoder always sees s; docs/findings.md). 0 = off (the paper's). 0.9 on
    ML5, MT10 and Fetch (:data:`SUITE_DEFAULTS`). Sessions written before the field read as 0."""
    posterior_order: Literal["free", "left-to-right"] = "free"
    """Which c_t the posterior Q may choose after c_{t−1} (wherever Q runs: pretraining, labelling the expert's rows,
    rollouts, the reward's log Q). free: any (the paper's). left-to-right: c_0 = 0 and c_t ∈ {c_{t−1}, c_{t−1} + 1},
    the last value absorbing (a left-to-right HMM's topology; for experts whose sub-tasks come in one order)."""
    posterior_sample: bool = True
    """Sample c_t ~ Q during training rollouts (argmax at evaluation)."""
    bc_start: Literal["bc_row", "early_stopped"] = "bc_row"
    """How π's pretrained start is fitted where there is no posterior (GAIL, EAIRL; ``init`` pretrained). bc_row:
    the BC row's own recipe (``bc_iters`` fixed steps of 256 rows, lr 1e-3) on every demonstration, the log-std
    from the held-out residuals of a second such fit on the training episodes; early_stopped: the windowed fit
    the VAE uses, stopped on held-out likelihood. With a posterior the VAE always stops on held-out likelihood."""
    bc_iters: int = 5000
    """Fixed number of behaviour-cloning steps (batch 256, lr 1e-3): --algo bc's fit, and the start of
    GAIL / EAIRL with ``bc_start`` bc_row."""

    # --- evaluation / bookkeeping ---
    eval_every: int = 10
    """Evaluate every n iterations (0 = only at the end)."""
    eval_episodes: int = 4
    """Episodes per scenario at each evaluation."""
    checkpoint_every: int = 5
    """Write a checkpoint every n iterations (and at the end); the newest 3, every 50th and the imitation checkpoint
    (the first at or after the first evaluation at 0.9 × the demonstrations' level) are kept."""
    rerun_rollout_every: int = 5
    """Log evaluated rollouts (body poses, path, c) to the Rerun recording every n evaluations
    (and always at the first and last); 0 = first and last only. Scalars are logged every iteration."""
    torch_threads: int = 1
    """torch intra-op threads (1: the networks are small; the cores go to environments and other sessions)."""
    schema_version: Annotated[int, tyro.conf.Suppress] = SCHEMA_VERSION
    """Version of this config's layout (written to config.json; newer versions are refused when read)."""

    def resolved(self) -> "TrainConfig":
        cfg = dataclasses.replace(self)
        from seairl.envs import suite_slug
        if not cfg.session:
            cfg.session = f"{cfg.algo}-{suite_slug(cfg.suite)}-s{cfg.seed}"
        if not cfg.demos:
            cfg.demos = f"data/{suite_slug(cfg.suite)}_demos.npz"
        validate(cfg)
        return cfg

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2)

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        """A config from a ``config.json`` dict, older layouts mapped (:data:`SCHEMA_VERSION`,
        :data:`LEGACY_FIELDS`); the file's ``schema_version`` is kept."""
        names = {f.name for f in dataclasses.fields(cls)}
        d = dict(d)
        K = int(d.get("latent_dim", 3))
        if "latent" not in d:           # schema 1-2: use_posterior (= K > 0) and reward_latent
            # schema 1 had no reward_latent: c entered the reward of every preset with a latent
            d["latent"] = "none" if K == 0 else ("reward" if d.get("reward_latent", True) else "policy")
        if "use_empowerment" in d and bool(d["use_empowerment"]) != (d.get("reward_form", "airl") == "airl"):
            raise ConfigError(f"config has use_empowerment {d['use_empowerment']} with reward_form "
                              f"{d.get('reward_form', 'airl')!r}: empowerment is the airl form's potential")
        if "init" not in d and "bc_init" in d:
            # before issue 12: π started from the VAE decoder where there was a posterior and bc_init,
            # from a BC fit where there was none and bc_iters > 0, else at random (bc_init was ignored)
            fitted = bool(d["bc_init"]) if K > 0 else int(d.get("bc_iters", 0)) > 0
            d["init"] = "pretrained" if fitted or d.get("algo") == "bc" else "scratch"
        if "bc_start" not in d:       # written before the field: the windowed fit, stopped on held-out likelihood
            d["bc_start"] = "early_stopped"
        if "vae_state_dropout" not in d:      # written before the field: the decoder always saw s
            d["vae_state_dropout"] = 0.0
        removed = {k: d[k] for k, default in REMOVED_FIELDS.items() if k in d and d[k] != default}
        if removed:
            raise ConfigError(f"config sets removed options {removed}: they were measured, lost and removed "
                              f"(docs/findings.md, 'Removed options'); this seairl cannot rebuild that session")
        d = {k: v for k, v in d.items() if k not in LEGACY_FIELDS and k not in REMOVED_FIELDS}
        unknown = set(d) - names
        if unknown:
            raise ConfigError(f"unknown config fields {sorted(unknown)}")
        for k in ("scenarios", "hidden", "reward_hidden", "posterior_hidden"):
            if k in d and isinstance(d[k], list):
                d[k] = tuple(d[k])
        return cls(**d)

    @property
    def spec(self) -> Algorithm:
        """The algorithm these switches make (:class:`Algorithm`)."""
        return Algorithm(self.reward_form, self.latent)


REMOVED_FIELDS = {"reward_inputs": "state-action", "vae_stickiness": 0.0, "disc_warmup_iters": 0,
                  "sac_actor_lr": 0.0, "sac_disc_window": 0, "sac_disc_log_pi": "current",
                  "sac_critic_layernorm": False, "absorbing_floor": False,
                  "disc_replay": 1}
"""Options that were measured, lost and removed (docs/findings.md, "Removed options"), with the value that means
"off": a config.json that has it is read as before; one that set it to anything else is refused by name."""
LEGACY_FIELDS = ("bc_init", "vae_iters", "vae_lr", "use_posterior", "use_empowerment", "reward_latent")
"""Fields of older config.json files that no longer exist; mapped, then dropped, when read.
bc_init, vae_iters, vae_lr: before issue 12 (the whole-episode VAE, 2x64 nets; bc_init → init).
use_posterior, use_empowerment, reward_latent: schema 1-2 (→ latent; empowerment = airl)."""


PRESETS: dict[str, dict] = {
    name: dict(reward_form=a.reward_form, latent=a.latent, latent_dim=3 if a.posterior else 0)
    for name, a in ALGORITHMS.items()}
"""The fields each preset sets (:data:`ALGORITHMS`, K = 3 as in the paper's figures)."""


# Defaults that differ per algorithm but are free to override (unlike the switches above).
PRESET_DEFAULTS: dict[str, dict] = {
    "gail": {}, "digail": {}, "eairl": {}, "seairl": {},
    # what a user tries first: a plain 2x256 MLP fit by maximum likelihood, no task id
    "bc": dict(steps=0, bc_iters=5000, hidden=(256, 256)),
}
# PPO's rates depend on where π starts, the same rule for every preset. From a pretrained start
# (the default): lr 1e-4, 4 epochs. Fine-tuning the VAE decoder at the from-scratch rates undid the
# pretraining (two ML5 scenarios: success 0.70 -> 0.50 after 40k steps at 3e-4 x 10 epochs,
# 0.70 -> 1.00 at 1e-4 x 4; README); since issue 12 GAIL and EAIRL start pretrained too and take the
# same rates (not measured separately for them). From scratch (--init scratch): the DIGAIL/EAIRL
# papers' PPO, 3e-4 x 10 epochs (the TrainConfig field defaults).
FINETUNE_RATES = dict(lr=1e-4, ppo_epochs=4)
SCRATCH_RATES = dict(lr=3e-4, ppo_epochs=10)


# The off-policy learner's defaults (DAC-style): short rollouts between rounds of updates (one
# gradient step per environment step), a discriminator with DAC's gradient penalty of 10 trained on
# replayed transitions, evaluations and checkpoints spaced for its smaller iterations.
SAC_DEFAULTS = dict(rollout_steps=32, grad_penalty=10.0, disc_updates=32, disc_batch=256, eval_every=80,
                    checkpoint_every=40)

PPO_ONLY = ("lr", "ppo_epochs", "minibatch_size", "clip", "value_coef", "max_grad_norm", "gae_lambda",
            "normalize_advantages", "disc_random_negatives")
"""Options only --learner ppo reads (SAC's discriminator draws from its replay buffer)."""
SAC_ONLY = ("sac_lr", "sac_batch", "sac_buffer", "sac_utd", "sac_warmup_steps", "sac_tau", "sac_alpha",
            "sac_init_alpha", "sac_target_entropy", "sac_cql_weight", "sac_cql_samples")
"""Options only --learner sac reads."""
LEARNER_FIELDS: dict[str, tuple[str, ...]] = {"ppo": PPO_ONLY, "sac": SAC_ONLY}
"""``--learner`` name → the options only it reads (the classes: :data:`seairl.core.learners.LEARNERS`)."""
LEARNER_DEFAULTS: dict[str, dict[str, dict]] = {
    "ppo": {"pretrained": FINETUNE_RATES, "scratch": SCRATCH_RATES},
    "sac": {"pretrained": SAC_DEFAULTS, "scratch": SAC_DEFAULTS}}
"""The learner's defaults under the user's overrides, per ``--init``: PPO's rates depend on where π starts."""
PRESET_LEARNER_DEFAULTS: dict[str, dict[str, dict]] = {
    "ppo": {algo: dict(disc_random_negatives=2048) for algo in ("seairl", "eairl")}}
"""Defaults of one preset with one learner, over both: with PPO, the AIRL presets' discriminator also sees 2,048
transitions of a uniform-random policy as negatives in every update (why: docs/findings.md)."""
TRANSFER_SWITCH: dict[str, dict[str, dict]] = {
    "ppo": {"phase1": dict(rollout_steps=TrainConfig.rollout_steps, **FINETUNE_RATES),
            "scratch": dict(rollout_steps=TrainConfig.rollout_steps, **SCRATCH_RATES)},
    "sac": {"phase1": dict(rollout_steps=SAC_DEFAULTS["rollout_steps"]),
            "scratch": dict(rollout_steps=SAC_DEFAULTS["rollout_steps"])}}
"""What a transfer run with another learner than its session's takes of that learner's own defaults, per start."""


SUITE_DEFAULTS: dict[str, dict] = {suite: dict(vae_state_dropout=0.9) for suite in ("ml5", "mt10", "fetch")}
"""Defaults of one suite over every preset's: the VAE decoder's state dropout on the Meta-World suites and Fetch
(0, the paper's, elsewhere; why: docs/findings.md)."""
SUITE_POSTERIOR_DEFAULTS: dict[str, dict] = {"fetch": dict(posterior_order="left-to-right", latent_dim=4)}
"""Defaults of one suite for the presets with a posterior (DIGAIL, SEAIRL): on Fetch, whose expert's four sub-tasks
come in one order, c over K = 4 values in a left-to-right order (why: docs/findings.md)."""


def preset_defaults(algo: str, init: str = "pretrained", learner: str = "ppo", suite: str | None = None) -> dict:
    """The defaults ``preset``/``seairl train`` apply under the user's overrides: the algorithm's
    own (:data:`PRESET_DEFAULTS`) and the learner's for ``init`` (:data:`LEARNER_DEFAULTS`: PPO's
    :data:`FINETUNE_RATES` for a pretrained start, :data:`SCRATCH_RATES` for a random one; :data:`SAC_DEFAULTS`),
    the preset's with that learner (:data:`PRESET_LEARNER_DEFAULTS`) and the suite's (:data:`SUITE_DEFAULTS`; with a
    posterior, :data:`SUITE_POSTERIOR_DEFAULTS`)."""
    posterior = SUITE_POSTERIOR_DEFAULTS.get(suite or "", {}) if ALGORITHMS[algo].posterior else {}
    return {**LEARNER_DEFAULTS[check_learner(learner)][init], **PRESET_DEFAULTS[algo],
            **PRESET_LEARNER_DEFAULTS.get(learner, {}).get(algo, {}), **SUITE_DEFAULTS.get(suite or "", {}),
            **posterior}


def check_learner(learner: str) -> str:
    """``learner`` if it names one (:data:`LEARNER_FIELDS`), else a ConfigError naming --learner."""
    if learner not in LEARNER_FIELDS:
        raise ConfigError(f"--learner must be one of {', '.join(LEARNER_FIELDS)}, got {learner!r}")
    return learner


def field_defaults() -> dict:
    """Every :class:`TrainConfig` field's own default (before any preset)."""
    return {f.name: f.default for f in dataclasses.fields(TrainConfig)}


def transfer_config(cfg: TrainConfig, learner: str, init: str) -> TrainConfig:
    """The config a transfer run with ``learner`` reads (``seairl transfer --learner``): the session's
    own where the learners agree; otherwise the session's with ``learner``'s rollout length and rates for
    the start ``init`` (:data:`TRANSFER_SWITCH`: PPO's :data:`FINETUNE_RATES` from the phase-1 policy,
    :data:`SCRATCH_RATES` from scratch) and the session learner's own fields back at their defaults. With the
    session's learner from scratch, a session that started pretrained has its rates replaced by the learner's
    from-scratch ones (:data:`LEARNER_DEFAULTS`; PPO: :data:`SCRATCH_RATES`), the rule ``seairl train --init``
    follows: its own were chosen for a pretrained start."""
    if check_learner(learner) == cfg.learner:
        if init == "scratch" and cfg.init != "scratch":
            own = LEARNER_FIELDS[learner]
            return dataclasses.replace(cfg, **{k: v for k, v in LEARNER_DEFAULTS[learner]["scratch"].items() if k in own})
        return cfg
    default, own = field_defaults(), set(LEARNER_FIELDS[learner])
    return dataclasses.replace(cfg, learner=learner, **TRANSFER_SWITCH[learner][init],
                               **{k: default[k] for k in LEARNER_FIELDS[cfg.learner] if k not in own})


def preset(algo: str, **overrides) -> TrainConfig:
    """The config of ``algo`` with ``overrides`` applied, validated."""
    if algo not in PRESETS:
        raise ConfigError(f"unknown algo {algo!r}; valid: {', '.join(ALL_ALGOS)}")
    fields = dict(PRESETS[algo])
    fields.update(preset_defaults(algo, overrides.get("init", "pretrained"), overrides.get("learner", "ppo"),
                                  overrides.get("suite", TrainConfig.suite)))
    fields.update(overrides)
    return TrainConfig(algo=algo, **fields).resolved()


# Range of every numeric field: (low, high, low inclusive, high inclusive); None = unbounded.
INT_MIN0, INT_MIN1, POS, NONNEG = (0, None, True, True), (1, None, True, True), (0, None, False, True), \
    (0, None, True, True)
RANGES: dict[str, tuple] = {
    "demo_episodes_per_scenario": INT_MIN1, "episode_length": INT_MIN0, "seed": INT_MIN0, "steps": INT_MIN0, "latent_dim": INT_MIN0,
    "num_envs": INT_MIN1, "rollout_steps": INT_MIN1, "gamma": (0, 1, False, False), "gae_lambda": (0, 1, True, True),
    "lr": POS, "aux_lr": POS, "ppo_epochs": INT_MIN1, "minibatch_size": INT_MIN1, "clip": POS, "value_coef": NONNEG,
    "max_grad_norm": POS, "lambda_h": NONNEG, "lambda_I": NONNEG, "lambda_q": NONNEG,
    "disc_lr": POS, "disc_updates": INT_MIN1, "disc_batch": INT_MIN1,
    "grad_penalty": NONNEG, "logit_l2": NONNEG, "disc_random_negatives": INT_MIN0, "bc_weight": NONNEG,
    "bc_anneal_iters": (-1, None, True, True), "target_sync_every": INT_MIN1, "inverse_model_updates": INT_MIN1,
    "pretrain_lr": POS, "pretrain_window": INT_MIN1, "pretrain_batch_windows": INT_MIN1,
    "pretrain_max_steps": INT_MIN1, "pretrain_min_steps": INT_MIN0, "pretrain_eval_every": INT_MIN1, "pretrain_patience": INT_MIN1,
    "pretrain_heldout": (0, 1, True, False), "vae_temp_steps": INT_MIN0,
    "vae_beta": NONNEG, "vae_state_dropout": (0, 1, True, False), "vae_temp_start": POS, "vae_temp_end": POS,
    "bc_iters": INT_MIN0, "eval_every": INT_MIN0, "eval_episodes": INT_MIN1, "checkpoint_every": INT_MIN1,
    "rerun_rollout_every": INT_MIN0, "torch_threads": INT_MIN1, "init_log_std": (-20, 2, True, True),
    "sac_lr": POS, "sac_batch": INT_MIN1, "sac_buffer": INT_MIN1, "sac_utd": POS, "sac_warmup_steps": INT_MIN0,
    "sac_tau": (0, 1, False, True), "sac_alpha": (None, None, True, True), "sac_init_alpha": POS,
    "sac_target_entropy": (None, None, True, True), "sac_cql_weight": NONNEG,
    "sac_cql_samples": INT_MIN1,
}


def check_range(option: str, value, low=None, high=None, low_inclusive: bool = True,
                high_inclusive: bool = True) -> None:
    """Raise :class:`ConfigError` naming ``--option`` unless ``value`` is a finite number in range."""
    import math

    name = "--" + option.replace("_", "-")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number (got {value!r})")
    bad_low = low is not None and (value < low if low_inclusive else value <= low)
    bad_high = high is not None and (value > high if high_inclusive else value >= high)
    if bad_low or bad_high:
        if high is None:
            want = f"{'>=' if low_inclusive else '>'} {low}"
        elif low is None:
            want = f"{'<=' if high_inclusive else '<'} {high}"
        else:
            want = f"in {'[' if low_inclusive else '('}{low}, {high}{']' if high_inclusive else ')'}"
        raise ConfigError(f"{name} must be {want} (got {value!r})")


def check_ranges(cfg: "TrainConfig") -> None:
    """Every numeric field of ``cfg`` in its range (:data:`RANGES`), ``hidden`` positive widths."""
    for k, r in RANGES.items():
        check_range(k, getattr(cfg, k), *r)
    for k, may_be_empty in (("hidden", False), ("reward_hidden", False), ("posterior_hidden", True)):
        v = getattr(cfg, k)
        if (not v and not may_be_empty) or any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in v):
            alt = ", or none for --hidden's" if may_be_empty else ""
            raise ConfigError(f"--{k.replace('_', '-')} must be one or more layer widths >= 1{alt} (got {v!r})")
    if cfg.algo != "bc" and cfg.steps < 1:
        raise ConfigError(f"--steps must be >= 1 for --algo {cfg.algo} (got {cfg.steps}): the adversarial "
                          f"phase needs environment steps (only --algo bc trains with --steps 0)")


@functools.cache
def literal_choices() -> Mapping[str, tuple]:
    """Every :class:`TrainConfig` field typed ``Literal[...]`` and its allowed values, read from the type hints (so a
    new ``Literal`` field is checked by :func:`check_choices` without another hand-written test). Read once per
    process (``get_type_hints`` evaluates every annotation string), so the mapping is read-only."""
    import types
    import typing

    hints = typing.get_type_hints(TrainConfig)
    return types.MappingProxyType({f.name: typing.get_args(hints[f.name]) for f in dataclasses.fields(TrainConfig)
            if typing.get_origin(hints[f.name]) is Literal})


def check_choices(cfg: "TrainConfig") -> None:
    """Every ``Literal`` field of ``cfg`` one of its values: argparse checks the command line's choices, but a
    ``config.json`` (a resumed or hand-edited session) is not checked against the types."""
    for k, valid in literal_choices().items():
        v = getattr(cfg, k)
        if v not in valid:
            raise ConfigError(f"--{k.replace('_', '-')} {v!r} is unknown; valid: {', '.join(map(str, valid))}")


def check_session_name(name: str, option: str = "--session") -> None:
    """A session (or result) name is one file name: no path separators, not hidden (``.trash``,
    ``.lock`` are ours)."""
    import re

    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.+=-]*", name or ""):
        raise ConfigError(f"{option} {name!r} must be a folder name of letters, digits and _ . + = - "
                          f"(no '/', not starting with '.')")


def check_learner_options(cfg: TrainConfig, given: tuple[str, ...] | None = None) -> None:
    """Refuse an option of another learner: one that differs from its default (or, with ``given``,
    one the user gave), naming the option and both learners."""
    defaults, own = field_defaults(), set(LEARNER_FIELDS[check_learner(cfg.learner)])
    for owner, fields in LEARNER_FIELDS.items():
        for k in fields:
            if k not in own and ((k in given) if given is not None else getattr(cfg, k) != defaults[k]):
                raise ConfigError(f"--{k.replace('_', '-')} is an option of --learner {owner}, but this session's "
                                  f"learner is --learner {cfg.learner}: drop it, or use --learner {owner}")


def validate(cfg: TrainConfig) -> None:
    """Reject combinations that make no sense, naming the switches that conflict."""
    from seairl.envs import UnknownNameError, get_suite

    try:
        suite = get_suite(cfg.suite)        # the five built-in names or gym:<EnvId> (checked: registered, Box actions)
    except UnknownNameError as e:
        msg = str(e)
        if msg.startswith(f"unknown suite {cfg.suite!r}"):
            msg = f"--suite {cfg.suite!r} is unknown" + msg[len(f"unknown suite {cfg.suite!r}"):]
        raise ConfigError(msg) from e
    if cfg.schema_version > SCHEMA_VERSION:
        raise ConfigError(f"config schema_version {cfg.schema_version} is newer than this "
                          f"seairl ({SCHEMA_VERSION}); upgrade seairl")
    check_choices(cfg)                  # every Literal field (algo, learner, latent, ...) one of its values
    check_ranges(cfg)
    check_session_name(cfg.session)
    if cfg.latent != "none" and cfg.latent_dim < 2:
        raise ConfigError(f"--algo {cfg.algo} (latent {cfg.latent}) needs --latent-dim >= 2 (got {cfg.latent_dim}): "
                          f"a posterior over fewer than two sub-tasks infers nothing")
    if cfg.latent == "none" and cfg.posterior_order != "free":
        raise ConfigError(f"--posterior-order {cfg.posterior_order} orders the posterior's c: --algo {cfg.algo} has no "
                          f"posterior (use --algo digail or seairl)")
    if cfg.latent == "none" and cfg.latent_dim > 0:
        raise ConfigError(f"--latent-dim {cfg.latent_dim} needs a preset with a posterior (--algo digail or "
                          f"seairl): --algo {cfg.algo} has no Q to choose c")
    if cfg.algo == "bc" and (cfg.steps != 0 or cfg.bc_iters < 1):
        raise ConfigError(f"--algo bc has no adversarial phase: it needs --steps 0 (got {cfg.steps}) "
                          f"and --bc-iters >= 1 (got {cfg.bc_iters})")
    if cfg.algo != "bc" and cfg.latent == "none" and cfg.init == "pretrained" and cfg.bc_start == "bc_row" \
            and cfg.bc_iters < 1:
        raise ConfigError(f"--bc-start bc_row fits --algo {cfg.algo}'s start with --bc-iters behaviour-cloning steps: "
                          f"it needs --bc-iters >= 1 (got {cfg.bc_iters}), or --bc-start early_stopped, or --init scratch")
    if cfg.start_from and (cfg.algo == "bc" or cfg.init != "pretrained"):
        raise ConfigError(f"--start-from starts from another session's networks instead of pretraining: it needs an "
                          f"adversarial preset and --init pretrained (got --algo {cfg.algo}, --init {cfg.init})")
    check_learner_options(cfg)
    if "minibatch_size" in LEARNER_FIELDS[cfg.learner] and cfg.minibatch_size > cfg.num_envs * cfg.rollout_steps:
        raise ConfigError(f"--minibatch-size {cfg.minibatch_size} exceeds the rollout batch "
                          f"--num-envs x --rollout-steps = {cfg.num_envs * cfg.rollout_steps}")
    if cfg.absorbing_weight != "horizon" and not cfg.absorbing:
        raise ConfigError(f"--absorbing-weight {cfg.absorbing_weight} weighs the absorbing state's rows: it needs "
                          "--absorbing (got --no-absorbing)")
    if cfg.grad_penalty_absorbing and not (cfg.grad_penalty > 0 and cfg.absorbing):
        raise ConfigError(f"--grad-penalty-absorbing extends the gradient penalty to the absorbing state's rows: it "
                          f"needs --grad-penalty > 0 (got {cfg.grad_penalty:g}) and --absorbing (got "
                          f"{'--absorbing' if cfg.absorbing else '--no-absorbing'})")
    for k, v in PRESETS[cfg.algo].items():
        if k == "latent_dim" and cfg.latent != "none" and getattr(cfg, k) >= 2:
            continue
        if k == "latent" and cfg.schema_version < 2 and cfg.latent == "reward":   # schema 1: as trained
            continue
        if getattr(cfg, k) != v:
            raise ConfigError(f"--algo {cfg.algo} sets --{k.replace('_', '-')} {v}, "
                              f"but it is {getattr(cfg, k)}")
    if cfg.scenarios:
        suite.resolve_scenarios(cfg.scenarios)


# ---------------------------------------------------------------------------- reproduction budgets
@dataclass(frozen=True)
class Budget:
    """One row of the reproduction grid's budget table (``seairl reproduce --budget``)."""

    name: str
    steps: dict
    """Adversarial-phase environment steps per suite (BC has none)."""
    transfer_steps: int
    """ML5 only: PPO steps on the frozen learned reward in the transfer scenarios."""
    seeds: int
    """Default number of seeds per (algorithm, suite)."""
    demo_episodes: int
    """Expert demonstrations per scenario (the same file for every algorithm, BC included)."""
    eval_episodes: int
    """Episodes per scenario at each in-training evaluation (learning curves)."""
    final_episodes: int
    """Episodes per scenario of the final evaluation (the tables). The paper uses 100."""
    evals: int
    """In-training evaluations per session (learning-curve points besides iteration 0 and the end)."""
    min_curve_episodes: int = 10
    """At least this many in-training evaluation episodes per suite (spread over its scenarios)."""
    min_final_episodes: int = 0
    """At least this many episodes per suite (spread over its train scenarios) in the final evaluation and in the
    start's evaluation beside it (the first checkpoint on the same positions, so end − start is paired per
    episode). 0 = ``final_episodes`` per scenario. Fetch and the locomotion suites have one scenario: 10 episodes
    of a Walker2d that falls now and then swing its mean return by ±700 between consecutive evaluations."""
    overrides: dict = dataclasses.field(default_factory=dict)
    """TrainConfig overrides of this budget: ``"all"`` every session; ``"ppo"`` / ``"sac"`` the sessions of that
    learner (``"ppo"`` also BC's, whose config keeps PPO's fields); ``"bc"`` only BC."""
    max_random_negatives: int | None = None
    """At most this many rows of the discriminator's uniform-random negatives (``disc_random_negatives``) in the
    sessions whose preset has them; None = the presets' own number."""
    purpose: str = ""


# the paper's suites in the order the grid runs them and the report lists them
SUITE_ORDER = ("hopper", "walker", "fetch", "mt10", "ml5")

BUDGETS: dict[str, Budget] = {
    # One tiny iteration of everything: checks that the grid, Ray, resume and the report work. 50-step episodes
    # (every suite): evaluating Meta-World's 200-step ones was most of its time (MT10: 10 scenarios x 4 evaluations).
    "smoke": Budget(
        "smoke", steps={"hopper": 256, "walker": 256, "fetch": 256, "mt10": 256, "ml5": 256},
        transfer_steps=256, seeds=1, demo_episodes=2, eval_episodes=1, final_episodes=1, evals=0, min_curve_episodes=1,
        overrides={"all": dict(num_envs=2, pretrain_max_steps=10, bc_iters=20, disc_updates=2, episode_length=50),
                   "ppo": dict(rollout_steps=128, minibatch_size=128, ppo_epochs=1),
                   "sac": dict(rollout_steps=32, sac_warmup_steps=64, sac_batch=64, disc_batch=64, sac_utd=0.25)},
        max_random_negatives=128,       # the presets' 2,048 random steps were 8x a smoke session's own 256
        purpose="wiring check (a test runs it); numbers mean nothing"),
    # Sized for under 2 hours of 2 cores for the whole grid (5 algorithms x 5 suites x 2 seeds):
    # measured 2026-12-13, 46 of its 50 sessions in 91.5 min; a 3rd seed (--seeds 3) added its 23
    # sessions in 29 min on 2026-12-15 (a faster day of the same host type: ~45 min at the 12-13 speed).
    # Fetch 160k (was 40k, 20 PPO iterations, until 2026-12-22): at 40k every adversarial preset ended within a
    # few hundredths of its start; at 160k, measured on the *tuning* positions (docs/results/fetch_seairl_160k.md,
    # fetch_gail_160k.md), SEAIRL went 0.48 -> 0.66 and GAIL 0.54 -> 0.74 (3 seeds). The 12 adversarial Fetch sessions
    # at 160k: 36.9 min on 2 Ray workers (2026-12-22), the whole 3-seed grid's sessions 313 CPU-min (~2.6 h on 2 cores; 2 seeds ~1.8 h).
    "small": Budget(
        "small", steps={"hopper": 120_000, "walker": 120_000, "fetch": 160_000, "mt10": 150_000, "ml5": 60_000},
        transfer_steps=40_000, seeds=2, demo_episodes=20, eval_episodes=3, final_episodes=10, evals=5,
        min_final_episodes=50,
        purpose="what 2 CPU cores can run in about 2 hours (2 seeds; --seeds 3: ~2.6 h); far below the paper's scale"),
    # The paper does not state its budgets; these are ours, at the scale at which adversarial
    # imitation reaches expert level on these suites in the literature (DIGAIL/EAIRL papers: 1-5 M).
    "full": Budget(
        "full", steps={"hopper": 3_000_000, "walker": 5_000_000, "fetch": 2_000_000, "mt10": 10_000_000,
                       "ml5": 5_000_000},
        transfer_steps=2_000_000, seeds=5, demo_episodes=50, eval_episodes=10, final_episodes=100, evals=50,
        overrides={"all": dict(num_envs=16), "ppo": dict(rollout_steps=512, minibatch_size=512)},
        purpose="the paper's scale (5 seeds, 100 final episodes); a cluster job (--ray-address)"),
}
