import dataclasses
import json
import re

import numpy as np
import pytest
import torch

from conftest import tiny_config
from seairl.core.config import ALGOS, ConfigError, preset
from seairl.envs import SUITES
from seairl.io.sessions import list_checkpoints, load_checkpoint, read_table
from seairl.core.adversarial import transitions
from seairl.core.reward import Transitions
from seairl.training.trainer import Trainer


@pytest.mark.parametrize("suite", list(SUITES))
@pytest.mark.parametrize("algo", ALGOS)
def test_every_algo_every_suite_runs_two_iterations(algo, suite, demo_dir, tmp_path):
    cfg = tiny_config(algo, suite, demo_dir, tmp_path)
    tr = Trainer(cfg, progress=False)
    last = tr.train()
    root = tmp_path / cfg.session
    assert tr.iteration == 2 and tr.env_steps == 128
    assert json.loads((root / "config.json").read_text())["algo"] == algo
    assert json.loads((root / "status.json").read_text())["state"] == "finished"
    m = read_table(root, "metrics")
    assert list(m["iteration"]) == [0, 1, 2]
    d = m["losses/discriminator"].iloc[1:]          # BCE of two classes: positive, near 2 log 2 untrained
    assert ((d > 0) & (d < 5)).all(), d.tolist()
    assert ("losses/l_I" in m) == (algo in ("eairl", "seairl"))
    assert ("posterior/c0_fraction" in m) == (algo in ("digail", "seairl"))
    ev = read_table(root, "evals")
    assert set(ev["iteration"]) == {0, 1, 2}
    st = load_checkpoint(list_checkpoints(root)[-1])
    assert st["iteration"] == 2
    assert "eval/success_rate" in last


@pytest.mark.parametrize("algo", ALGOS)
def test_discriminator_loss_falls_on_fixed_data(algo, demo_dir, tmp_path):
    cfg = tiny_config(algo, "ml5", demo_dir, tmp_path, disc_batch=256, rollout_steps=128, num_envs=2)
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    batch = tr.collect()
    f = batch.rows(tr.models)
    first = tr.discriminator.update(f, tr.expert, tr.iteration, updates=1)["losses/discriminator"]
    later = tr.discriminator.update(f, tr.expert, tr.iteration, updates=60)["losses/discriminator"]
    assert later < 0.8 * first, (first, later)


def test_absorbing_state_on_hopper(demo_dir, tmp_path):
    """Early termination goes to an absorbing state that the discriminator scores."""
    cfg = tiny_config("gail", "hopper", demo_dir, tmp_path, rollout_steps=256)
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    b = tr.collect()
    term = b.terminal.bool()
    assert term.any(), "an untrained hopper falls within 256 steps"
    # the terminal s' is the absorbing state: zero features, flag 1
    s_abs = b.s_next[term]
    assert torch.all(s_abs[:, -1] == 1) and torch.all(s_abs[:, :-1] == 0)
    assert torch.all(b.s[:, :, -1] == 0)
    # learning that absorbing = policy makes ending an episode worth less than its value so far
    f = b.rows(tr.models)
    m, R = tr.models, tr.reward

    def r_absorbing():
        s_a = m.absorbing_features(1)
        c0 = m.one_hot(torch.zeros(1, dtype=torch.long))
        return float(R.r_hat(Transitions(s_a, torch.zeros(1, m.act_dim), c0, s_a, c0)))

    before = r_absorbing()
    tr.discriminator.update(f, tr.expert, tr.iteration, updates=100)
    c = m.one_hot(torch.zeros(4, dtype=torch.long))
    v_abs = R.absorbing_value(c)
    assert torch.allclose(v_abs, v_abs[0].expand(4))
    # the value used for a terminal step is r̂(s_a)/(1-γ): check against the definition
    s_a = m.absorbing_features(1)
    r_a = R.r_hat(Transitions(s_a, torch.zeros(1, m.act_dim), c[:1], s_a, c[:1]))
    assert torch.allclose(v_abs[:1], r_a / (1 - cfg.gamma))
    # and the learner's reward at a terminal step carries the tail γ V(s_a), elsewhere none
    R.scale = 2.0
    tb = Transitions(f["s"][:2], f["a"][:2], c[:2], torch.cat([s_a, s_a]), c[:2], terminal=torch.tensor([0.0, 1.0]))
    r_hat = R.r_hat(tb)
    np.testing.assert_allclose(R.policy_reward(tb).numpy(),
                               (r_hat / 2.0 + torch.tensor([0.0, cfg.gamma]) * v_abs[:2] / 2.0).numpy(), rtol=1e-6)
    # only the policy ever reaches s_a: the discriminator learns that, so ending an episode
    # early is worth less (GAIL reward −log(1 − D) → 0 at s_a)
    assert float(r_a) < 0.5 * before, (before, float(r_a))


def test_no_early_termination_option(demo_dir):
    from seairl.envs import get_suite
    env = get_suite("hopper", early_termination=False).make_env(seed=0)
    env.reset(seed=0)
    for _ in range(300):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        assert not term


def test_every_literal_field_of_a_config_json_is_checked():
    """A config.json is not checked by argparse: each ``Literal`` field with a value outside its type is an error
    naming the option and its values (read from the type hints, so a new field is covered without a new check)."""
    from seairl.core.config import TrainConfig, literal_choices

    choices = literal_choices()
    assert {"algo", "learner", "latent", "reward_form", "absorbing_weight", "bc_start", "init"} <= set(choices)
    assert choices["learner"] == ("ppo", "sac")
    for k, valid in choices.items():
        d = dataclasses.asdict(preset("seairl"))
        d[k] = "no-such-value"
        with pytest.raises(ConfigError, match=rf"--{k.replace('_', '-')} 'no-such-value' is unknown; valid: "
                                              rf"{re.escape(', '.join(valid))}$"):
            TrainConfig.from_dict(d).resolved()


def test_config_rejects_conflicts():
    with pytest.raises(ConfigError, match=r"--latent-dim 3 needs a preset with a posterior \(--algo digail or seairl\): --algo gail has no Q"):
        preset("gail", latent_dim=3)
    with pytest.raises(ConfigError, match=r"--algo digail \(latent policy\) needs --latent-dim >= 2"):
        preset("digail", latent_dim=1)
    with pytest.raises(ConfigError, match="--algo eairl sets --reward-form airl"):
        preset("eairl", reward_form="gail")
    with pytest.raises(ConfigError, match="--algo digail sets --latent policy"):
        preset("digail", latent="reward")
    with pytest.raises(ConfigError, match="unknown algo"):
        preset("bc2")
    from seairl.core.config import TrainConfig
    with pytest.raises(ConfigError, match="--algo 'bc2' is unknown; valid: gail, digail, eairl, seairl, bc"):
        TrainConfig.from_dict({"algo": "bc2"}).resolved()                # a hand-edited config.json
    with pytest.raises(ConfigError, match="--latent 'sometimes' is unknown; valid: none, policy, reward"):
        TrainConfig.from_dict({"algo": "seairl", "latent": "sometimes"}).resolved()
    with pytest.raises(ConfigError, match="cheetah"):
        preset("gail", suite="cheetah")


def test_resume_continues_the_same_run(demo_dir, tmp_path):
    cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path, steps=2 * 2 * 32)
    tr = Trainer(cfg, progress=False)
    tr.train()
    root = tmp_path / cfg.session
    before = load_checkpoint(list_checkpoints(root)[-1])
    tr2 = Trainer.resume(root, progress=False, steps=4 * 2 * 32)
    assert tr2.iteration == 2 and tr2.env_steps == 128
    # optimizer state came back (Adam's step counters, moments)
    s1 = before["opt_policy"]["state"][0]
    s2 = tr2.learner.state_dict()["opt_policy"]["state"][0]
    assert torch.equal(s1["step"], s2["step"]) and torch.equal(s1["exp_avg"], s2["exp_avg"])
    for k, v in before["models"].items():
        assert torch.equal(v, tr2.models.state_dict()[k]), k
    tr2.train()
    m = read_table(root, "metrics")
    assert list(m["iteration"]) == [0, 1, 2, 3, 4]
    after = load_checkpoint(list_checkpoints(root)[-1])
    assert after["iteration"] == 4
    assert after["opt_policy"]["state"][0]["step"] > s1["step"]


def test_nan_stops_with_message_and_keeps_last_checkpoint(demo_dir, tmp_path):
    from seairl.training.trainer import TrainingDiverged
    cfg = tiny_config("eairl", "ml5", demo_dir, tmp_path, steps=6 * 64)
    tr = Trainer(cfg, progress=False)
    orig = tr.discriminator.update

    def poisoned(f, expert, iteration, updates=None):
        if tr.iteration == 2:
            with torch.no_grad():
                for p in tr.models.reward.parameters():
                    p.fill_(float("nan"))
        return orig(f, expert, iteration, updates)

    tr.discriminator.update = poisoned
    with pytest.raises(TrainingDiverged, match="loss discriminator is nan at iteration 2"):
        tr.train()
    root = tmp_path / cfg.session
    assert json.loads((root / "status.json").read_text())["state"] == "crashed"
    st = load_checkpoint(list_checkpoints(root)[-1])
    assert st["iteration"] == 2 and all(torch.isfinite(v).all() for v in st["models"].values()
                                        if v.dtype.is_floating_point)


def test_missing_or_wrong_suite_demos(demo_dir, tmp_path):
    from seairl.data.demos import DatasetError
    with pytest.raises(DatasetError, match="does not exist"):
        Trainer(tiny_config("gail", "ml5", demo_dir, tmp_path, demos=str(tmp_path / "none.npz")), progress=False)
    with pytest.raises(DatasetError, match="holds suite 'fetch'"):
        Trainer(tiny_config("gail", "ml5", demo_dir, tmp_path, demos=str(demo_dir / "fetch_demos.npz")),
                progress=False)


def test_update_before_pretrain_names_the_step(demo_dir, tmp_path):
    """The loop's steps are public in one order: pretrain() labels the expert rows update() needs."""
    tr = Trainer(tiny_config("gail", "ml5", demo_dir, tmp_path), progress=False)
    b = tr.collect()
    with pytest.raises(ValueError, match=r"Trainer.pretrain\(\)"):
        tr.update(b)
    tr.pretrain()
    assert len(tr.expert) == len(tr.demos) and "losses/discriminator" in tr.update(b)




def test_behaviour_cloning_preset(demo_dir, tmp_path):
    cfg = tiny_config("bc", "ml5", demo_dir, tmp_path, steps=0, bc_iters=50)
    assert cfg.hidden == (256, 256) and cfg.latent_dim == 0
    tr = Trainer(cfg, progress=False)
    tr.train()
    m = read_table(tmp_path / cfg.session, "metrics")
    assert list(m["iteration"]) == [0] and np.isfinite(m["losses/bc_neg_log_pi"].iloc[0])
    assert len(read_table(tmp_path / cfg.session, "evals")) == 5
    with pytest.raises(ConfigError, match="--algo bc has no adversarial phase"):
        preset("bc", steps=1000)


def test_evaluation_reuses_its_environments_and_repeats_exactly(demo_dir, tmp_path):
    """Evaluation builds each scenario's environments once per process (Meta-World's cost memory
    that close() does not return) and, since every episode starts from reset(seed=…), a second
    evaluation of the same policy gives the same episodes."""
    from seairl.training import evaluation as E
    cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path)
    tr = Trainer(cfg, progress=False)
    E.close_eval_envs()
    scen = tr.suite.resolve_scenarios(None)[:2]
    r1, _ = E.evaluate_policy(tr.models, tr.suite, scen, 2)
    pooled = [id(e) for v in E._EVAL_ENVS.values() for e in v]
    r2, _ = E.evaluate_policy(tr.models, tr.suite, scen, 2)
    assert [id(e) for v in E._EVAL_ENVS.values() for e in v] == pooled and len(pooled) == 4
    assert [(r["scenario"], r["return"], r["success"]) for r in r1] == \
           [(r["scenario"], r["return"], r["success"]) for r in r2]
    assert len({r["return"] for r in r1}) > 1       # different seeds -> different positions
    E.evaluate_policy(tr.models, tr.suite, scen[:1], 3)
    assert len(E._EVAL_ENVS[(repr(tr.suite), scen[0])]) == 3
    E.close_eval_envs()
    assert not E._EVAL_ENVS


@pytest.mark.parametrize("algo", ["eairl", "seairl"])
def test_with_empowerment_the_discriminator_does_not_train_the_potential(algo, demo_dir, tmp_path):
    """Φ is trained by l_I only (Eq. 9): D's updates leave Φ untouched, and the Φ terms D and r̂
    use (computed once per iteration) are those of the current Φ, Φ'."""
    cfg = tiny_config(algo, "ml5", demo_dir, tmp_path, rollout_steps=128, num_envs=2)
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    m = tr.models
    f = tr.collect().rows(tr.models)
    phi_before = {k: v.clone() for k, v in m.potential.state_dict().items()}
    r_before = {k: v.clone() for k, v in m.reward.state_dict().items()}
    tr.discriminator.update(f, tr.expert, tr.iteration, updates=5)
    assert all(torch.equal(v, m.potential.state_dict()[k]) for k, v in phi_before.items())
    assert not all(torch.equal(v, m.reward.state_dict()[k]) for k, v in r_before.items())
    R, tb = tr.reward, transitions(f)
    with torch.no_grad():
        fresh = R.potential_terms(tb)
        assert all(torch.equal(a, b) for a, b in zip(fresh, f["phi"]))
        cached = R.f(tb, phi=f["phi"])
        assert torch.allclose(cached, R.f(tb))
        # D's logit as the trainer builds it, r_ξ + offset, is f − log π (Eq. 10)
        z = R.logit(tb)
        assert torch.allclose(z, cached - m.policy.log_prob(f["a"], f["s"], f["c1h"]), atol=1e-5)
        # by hand: r + γ Φ'(s') − Φ(s) − log π (no termination on ML5)
        want = (m.reward(f["s"], f["a"], f["c1h"]) + cfg.gamma * m.potential_target(f["s_next"], f["cn1h"])
                - m.potential(f["s"], f["c1h"]) - m.policy.log_prob(f["a"], f["s"], f["c1h"]))
        assert torch.allclose(z, want, atol=1e-5)


def test_only_seairl_reward_sees_c_digail_discriminator_is_d_of_s_a(demo_dir, tmp_path):
    """docs/method.md / the DIGAIL paper: DIGAIL's D is D(s,a); only SEAIRL's r(s,a,c) takes c.
    (Before schema 2 every preset with a latent fed c to the reward; such configs still load so.)"""
    import dataclasses

    from seairl.core.config import TrainConfig
    from seairl.core.models import Models
    for algo, sees_c in (("digail", False), ("seairl", True)):
        tr = Trainer(tiny_config(algo, "ml5", demo_dir, tmp_path), progress=False)
        m = tr.models
        s = m.norm.features(torch.as_tensor(tr.demos.obs[:64]))
        a = torch.as_tensor(tr.demos.action[:64])
        c0, c1 = m.one_hot(torch.zeros(64, dtype=torch.long)), m.one_hot(torch.full((64,), 2))
        with torch.no_grad():
            differs = not torch.allclose(m.reward(s, a, c0), m.reward(s, a, c1))
        assert differs == sees_c, algo
        assert m.reward.net[0].in_features == s.shape[1] + a.shape[1] + (3 if sees_c else 0)
    old = dataclasses.asdict(tiny_config("digail", "ml5", demo_dir, tmp_path))
    old.pop("latent"); old["schema_version"] = 1
    old.update(use_posterior=True, use_empowerment=False)
    cfg = TrainConfig.from_dict(old).resolved()
    assert cfg.latent == "reward" and cfg.spec.reward_sees_c and cfg.schema_version == 1
    assert Models(39, 4, cfg).reward.net[0].in_features == 40 + 4 + 3


@pytest.mark.parametrize("algo", ALGOS)
def test_schema_2_configs_load_as_the_same_algorithm(algo, demo_dir, tmp_path):
    """A schema-2 config.json (use_posterior / use_empowerment / reward_latent) reads as the preset
    it was, and writing it back keeps its layout readable (the mapping keys on the fields present)."""
    import dataclasses

    from seairl.core.config import ALGORITHMS, LEGACY_FIELDS, TrainConfig
    new = dataclasses.asdict(tiny_config(algo, "ml5", demo_dir, tmp_path))
    a = ALGORITHMS[algo]
    old = {k: v for k, v in new.items() if k != "latent"}
    old.update(schema_version=2, use_posterior=a.posterior, use_empowerment=a.empowerment,
               reward_latent=a.reward_sees_c)
    cfg = TrainConfig.from_dict(json.loads(json.dumps(old))).resolved()
    assert cfg.spec == a and cfg.latent_dim == new["latent_dim"] and cfg.schema_version == 2
    again = TrainConfig.from_dict(json.loads(json.dumps(dataclasses.asdict(cfg)))).resolved()
    assert again == cfg and not set(LEGACY_FIELDS) & set(dataclasses.asdict(cfg))
    with pytest.raises(ConfigError, match="use_empowerment"):
        TrainConfig.from_dict({**old, "use_empowerment": not a.empowerment})


def test_every_config_field_is_documented_in_train_help():
    """Each TrainConfig field has a docstring, and `seairl train --help` shows it (not a section comment)."""
    import ast
    import dataclasses
    import inspect
    import subprocess
    import sys

    from seairl.core import config
    body = next(n for n in ast.parse(inspect.getsource(config)).body
                if isinstance(n, ast.ClassDef) and n.name == "TrainConfig").body
    docs = {}
    for i, n in enumerate(body):
        if isinstance(n, ast.AnnAssign):
            nxt = body[i + 1] if i + 1 < len(body) else None
            if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str):
                docs[n.target.id] = nxt.value.value
    missing = [f.name for f in dataclasses.fields(config.TrainConfig) if f.name not in docs]
    assert not missing, f"TrainConfig fields without a docstring: {missing}"
    out = subprocess.run([sys.executable, "-m", "seairl.cli", "train", "--help-all"], capture_output=True, text=True,
                         env={**__import__("os").environ, "COLUMNS": "200"}).stdout
    flat = " ".join(out.replace("│", " ").split())
    for name in ("aux_lr", "pretrain_patience", "grad_penalty", "vae_temp_start"):
        first_words = " ".join(docs[name].split()[:5])
        assert first_words in flat, (name, first_words)


def test_reward_scale_absorbing_bootstrap_and_gae_by_hand(demo_dir, tmp_path, monkeypatch):
    """The chain the learner sees, on a 3-step rollout that ends in the absorbing state, against
    numbers computed by hand: r̂ = (1, 2, 4) → ÷σ (σ = their std, the first running scale) → the
    terminal step bootstraps from V(s_a) = r̂(s_a)/(1 − γ) (here 4.0, also ÷σ), not from 0 →
    GAE with γ = 0.99, λ = 0.95, V ≡ 0.5."""
    import seairl.core.ppo as P
    cfg = tiny_config("gail", "hopper", demo_dir, tmp_path, num_envs=1, rollout_steps=3, minibatch_size=3)
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    b = tr.collect()
    b.terminal = torch.tensor([[0.0], [0.0], [1.0]]); b.end = b.terminal.clone()
    b.value = torch.full((3, 1), 0.5)
    m = tr.models
    monkeypatch.setattr(tr.reward, "r_hat", lambda *a, **k: torch.tensor([1.0, 2.0, 4.0]))
    monkeypatch.setattr(m.value, "forward", lambda s, c: torch.full((s.shape[0],), 0.5))
    monkeypatch.setattr(tr.reward, "absorbing_value", lambda c: torch.full((c.shape[0],), 4.0))
    seen = {}

    def spy(policy, value, opt, s, c1h, a, logp, adv, ret, *rest):
        seen["adv"], seen["ret"] = adv.clone(), ret.clone()
        return {"losses/policy": torch.tensor(0.0), "losses/value": torch.tensor(0.0),
                "losses/entropy": torch.tensor(0.0)}
    monkeypatch.setattr(P, "ppo_update", spy)       # what the PPO learner runs after its GAE
    tr.update(b)
    g, lam = 0.99, 0.95
    sigma = float(np.std([1.0, 2.0, 4.0], ddof=1))
    r = np.array([1.0, 2.0, 4.0]) / sigma
    v_next = np.array([0.5, 0.5, 4.0 / sigma])           # absorbing: bootstrapped, not cut
    delta = r + g * v_next - 0.5
    a2 = delta[2]; a1 = delta[1] + g * lam * a2; a0 = delta[0] + g * lam * a1
    assert tr.reward.scale == pytest.approx(sigma, rel=1e-6)
    np.testing.assert_allclose(seen["adv"].numpy(), [a0, a1, a2], rtol=1e-5)
    np.testing.assert_allclose(seen["ret"].numpy(), np.array([a0, a1, a2]) + 0.5, rtol=1e-5)




def test_f_uses_the_target_potential_on_s_next_and_the_online_one_on_s(demo_dir, tmp_path):
    """f = r(s,a,c) + γ Φ'(s',c') − Φ(s,c) with the *target* Φ' on s' (EAIRL's code uses the online Φ
    on both sides — docs/method.md): with Φ' ≠ Φ, f must match the target on s' and the online on s."""
    tr = Trainer(tiny_config("seairl", "ml5", demo_dir, tmp_path), progress=False)
    m = tr.models
    with torch.no_grad():
        for p in m.potential_target.parameters():
            p.add_(0.3 * torch.randn_like(p))          # Φ' ≠ Φ, as between two target syncs
    s = m.norm.features(torch.as_tensor(tr.demos.obs[:32]))
    sn = m.norm.features(torch.as_tensor(tr.demos.next_obs[:32]))
    a = torch.as_tensor(tr.demos.action[:32])
    c = m.one_hot(torch.randint(3, (32,)))
    cn = m.one_hot(torch.randint(3, (32,)))
    with torch.no_grad():
        f = tr.reward.f(Transitions(s, a, c, sn, cn, terminal=torch.zeros(32)))
        want = m.reward(s, a, c) + tr.cfg.gamma * m.potential_target(sn, cn) - m.potential(s, c)
        wrong = m.reward(s, a, c) + tr.cfg.gamma * m.potential(sn, cn) - m.potential(s, c)
    assert torch.allclose(f, want, atol=1e-6) and not torch.allclose(f, wrong, atol=1e-3)


def test_ppo_rates_follow_init_for_every_preset():
    """A pretrained start is fine-tuned at 1e-4 x 4 epochs, a random one trained at 3e-4 x 10
    (config.FINETUNE_RATES / SCRATCH_RATES), the same for all four presets; explicit values win;
    `seairl train --help` shows the default the chosen --init gets."""
    import subprocess
    import sys

    from seairl.core.config import preset
    for algo in ("gail", "digail", "eairl", "seairl"):
        assert (preset(algo).lr, preset(algo).ppo_epochs) == (1e-4, 4), algo
        assert (preset(algo, init="scratch").lr, preset(algo, init="scratch").ppo_epochs) == (3e-4, 10), algo
    assert preset("gail", lr=5e-4).lr == 5e-4 and preset("seairl", init="scratch", ppo_epochs=3).ppo_epochs == 3
    env = {**__import__("os").environ, "COLUMNS": "200"}
    for init, want in (("pretrained", "(default: 4)"), ("scratch", "(default: 10)")):
        out = subprocess.run([sys.executable, "-m", "seairl.cli", "train", "--algo", "eairl", "--init", init, "--help-all"],
                             capture_output=True, text=True, env=env).stdout
        line = next(ln for ln in out.splitlines() if "--ppo-epochs" in ln)
        assert want in line, (init, line)


@pytest.mark.parametrize("weighting", ["horizon", "once"])
def test_absorbing_weight_in_the_bce_and_the_gradient_penalty_by_hand(weighting, demo_dir, tmp_path, monkeypatch):
    """``absorbing_weight``: each absorbing self-loop s_a → s_a (one per terminated policy episode) enters
    every discriminator minibatch of B policy rows (drawn from the rollout's n) with weight w · B / n, w =
    the steps left to the horizon (``horizon``, DAC's padding) or 1 (``once``, DAC's code), in the BCE and,
    with ``grad_penalty_absorbing``, in the penalty's policy side; the living rows weigh 1."""
    from seairl.core import adversarial, losses as L

    cfg = tiny_config("eairl", "hopper", demo_dir, tmp_path, rollout_steps=256, disc_batch=64, grad_penalty=10.0,
                      grad_penalty_absorbing=True, absorbing_weight=weighting, session=f"w-{weighting}",
                      disc_random_negatives=0)
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    f = tr.collect().rows(tr.models)
    term = f["terminal"].bool()
    assert term.sum() >= 2, "an untrained hopper falls more than once in 2 × 256 steps"
    n, B = f["n"], 64
    steps_left = f["steps_left"][term]
    assert steps_left.min() >= 1 and steps_left.max() > 1          # so the two weightings differ
    per_row = steps_left if weighting == "horizon" else torch.ones(int(term.sum()))
    want = torch.cat([torch.ones(B), per_row * B / n])
    seen = {"bce": [], "gp": []}
    plain_bce, plain_gp = L.discriminator_loss, L.gradient_penalty
    monkeypatch.setattr(adversarial.L, "discriminator_loss",
                        lambda e, p, w=None: seen["bce"].append(w) or plain_bce(e, p, w))
    monkeypatch.setattr(adversarial.L, "gradient_penalty",
                        lambda fn, xe, xp, a, weight=None: seen["gp"].append(weight) or plain_gp(fn, xe, xp, a, weight=weight))
    tr.discriminator.update(f, tr.expert, tr.iteration, updates=2)
    assert len(seen["bce"]) == len(seen["gp"]) == 2
    for w in seen["bce"] + seen["gp"]:
        torch.testing.assert_close(w, want)
    with pytest.raises(ConfigError, match="--absorbing-weight once.*needs --absorbing"):
        preset("eairl", suite="hopper", absorbing_weight="once", absorbing=False)
    with pytest.raises(ConfigError, match="--absorbing-weight 'padded' is unknown"):
        preset("eairl", suite="hopper", absorbing_weight="padded")


@pytest.mark.parametrize("algo", ["eairl", "seairl"])
def test_the_absorbing_self_loops_logit_is_f_without_log_pi(algo, demo_dir, tmp_path, monkeypatch):
    """At s_a π has no choice (one dummy action, probability 1), so D's logit on the self-loop s_a → s_a is f(s_a)
    (Eq. 10 with log π = 0): not f − log π of the policy network's density of the dummy action at s_a's features,
    which is far from 0 (it was −80 … −280 on the reward check's Hopper sessions: a constant logit D could not
    cancel)."""
    from seairl.core import adversarial, losses as L

    cfg = tiny_config(algo, "hopper", demo_dir, tmp_path, rollout_steps=256, disc_random_negatives=0, session="abs")
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    f = tr.collect().rows(tr.models)
    ti = f["terminal"].nonzero()[:, 0]
    assert len(ti) >= 1, "an untrained hopper falls in 2 × 256 steps"
    m, c = tr.models, f["c1h"][ti]
    s_a, a_0 = m.absorbing_features(len(ti)), torch.zeros(len(ti), f["a"].shape[-1])
    with torch.no_grad():
        want = tr.reward.f(Transitions(s_a, a_0, c, s_a, c))
        assert m.policy.log_prob(a_0, s_a, c).abs().min() > 0.05       # what the logit would have carried
    seen, plain = [], L.discriminator_loss
    monkeypatch.setattr(adversarial.L, "discriminator_loss", lambda e, p, w=None: seen.append(p.detach()) or plain(e, p, w))
    tr.discriminator.update(f, tr.expert, tr.iteration, updates=1)
    torch.testing.assert_close(seen[0][-len(ti):], want)


def test_episode_length_is_every_environment_of_the_session(demo_dir, tmp_path):
    """--episode-length: the training envs, the evaluations' episodes, the recorded rollouts, the viewer's and
    the learned reward's environments all truncate at the session's horizon (ML5: 200 by default)."""
    from seairl.envs import get_suite, session_suite
    from seairl.io.sessions import list_rollouts, load_rollouts
    from seairl.training.evaluation import evaluate_policy
    from seairl.training.learned_reward import LearnedReward

    assert session_suite(preset("gail", suite="ml5")).episode_length == get_suite("ml5").episode_length == 200
    cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path, episode_length=30)
    tr = Trainer(cfg, progress=False)
    tr.train()
    assert tr.suite.episode_length == 30
    envs = tr.collector.envs or tr.collector.start(0)
    envs.reset(seed=0)
    steps = 0
    while True:           # Meta-World never terminates: the first truncation is the horizon
        *_, term, trunc, _ = envs.step(np.stack([envs.single_action_space.sample()] * envs.num_envs))
        steps += 1
        if (term | trunc).any():
            break
    assert steps == 30
    res, _ = evaluate_policy(tr.models, tr.suite, tr.scenarios[:2], 1)
    assert [r["length"] for r in res] == [30, 30]
    root = tmp_path / cfg.session
    assert {k: len(v["c"]) for k, v in load_rollouts(root, list_rollouts(root)[-1]).items()} == \
        {s: 30 for s in tr.scenarios}
    env = LearnedReward.from_session(root).env
    env.reset(seed=0)
    n = 0
    while not any(env.step(env.action_space.sample())[2:4]):
        n += 1
    assert n + 1 == 30
    with pytest.raises(ConfigError, match="--episode-length must be"):
        tiny_config("gail", "ml5", demo_dir, tmp_path, episode_length=-1)


def test_config_json_files_written_before_options_were_removed_still_load():
    """tests/data/configs-2026-12-23.json: a PPO and a SAC config.json as the code of that morning wrote them
    (every field, the since-removed ones at their defaults). They load, build the same config the presets give
    today — but for the defaults changed since, which read as those sessions were trained (``vae_state_dropout`` 0,
    its default 0.9 since 2026-12-24; ``disc_random_negatives`` 0, SEAIRL's and EAIRL's PPO default 2048 since
    2026-12-24) — and a config that had set a removed option is refused by name (docs/findings.md, "Removed options")."""
    import json
    from pathlib import Path

    from seairl.core.config import REMOVED_FIELDS, ConfigError, TrainConfig

    saved = json.loads((Path(__file__).parent / "data" / "configs-2026-12-23.json").read_text())["configs"]
    for name, d in saved.items():
        assert set(REMOVED_FIELDS) - {"reward_inputs", "vae_stickiness"} <= set(d), name   # the file holds them
        assert "vae_state_dropout" not in d, name
        cfg = TrainConfig.from_dict(d)
        assert cfg.vae_state_dropout == 0.0 and preset("seairl").vae_state_dropout == 0.9
        algo, learner = name.split("-")
        then = dict(vae_state_dropout=0.0, **({"disc_random_negatives": 0} if learner == "ppo" else {}))
        assert cfg.disc_random_negatives == 0
        want = preset(algo, suite=d["suite"], learner=learner, session=d["session"], sessions_dir=d["sessions_dir"],
                      demos=d["demos"], **then)
        assert dataclasses.asdict(cfg) == dataclasses.asdict(want), name
    d = dict(saved["eairl-sac"], sac_disc_window=5000)
    with pytest.raises(ConfigError, match="sac_disc_window"):
        TrainConfig.from_dict(d)
    with pytest.raises(ConfigError, match="disc_replay"):           # removed 2026-12-24
        TrainConfig.from_dict(dict(saved["seairl-ppo"], disc_replay=3))


def test_defaults_of_a_preset_with_a_learner_and_of_a_suite(monkeypatch):
    """``PRESET_LEARNER_DEFAULTS``: SEAIRL and EAIRL with PPO see 2,048 random-policy negatives, GAIL / DIGAIL and SAC
    none; ``SUITE_DEFAULTS``: the VAE decoder's state dropout is 0.9 on ML5, MT10 and Fetch, 0 (the paper's)
    elsewhere; ``SUITE_POSTERIOR_DEFAULTS``: on Fetch DIGAIL's and SEAIRL's c is left to right over K = 4 — in
    ``preset`` and in the config ``seairl train`` builds before the user's options."""
    from seairl.run import cli

    for algo in ("seairl", "eairl", "gail", "digail"):
        assert preset(algo, suite="ml5").disc_random_negatives == (2048 if algo in ("seairl", "eairl") else 0)
        assert preset(algo, suite="ml5", learner="sac").disc_random_negatives == 0
        for suite in ("hopper", "walker", "fetch", "mt10", "ml5", "gym:Hopper-v5"):
            cfg = preset(algo, suite=suite)
            assert cfg.vae_state_dropout == (0.9 if suite in ("fetch", "mt10", "ml5") else 0.0)
            # SUITE_POSTERIOR_DEFAULTS: Fetch's c is left to right over its four phases, where there is a posterior
            fetch_c = suite == "fetch" and algo in ("seairl", "digail")
            assert (cfg.posterior_order, cfg.latent_dim) == (("left-to-right", 4) if fetch_c else
                                                             ("free", 3 if algo in ("seairl", "digail") else 0))
    assert preset("seairl", suite="fetch", latent_dim=3, posterior_order="free").latent_dim == 3      # the user's wins
    seen = {}

    class Built(Exception):
        pass

    def fake_cli(cls, default, args, **kw):
        seen["base"] = default
        raise Built
    monkeypatch.setattr(cli.tyro, "cli", fake_cli)
    for argv, dropout, negatives in ((["--suite", "hopper"], 0.0, 2048), (["--suite=fetch", "--algo", "gail"], 0.9, 0),
                                     (["--algo", "eairl", "--learner", "sac", "--suite", "ml5"], 0.9, 0)):
        with pytest.raises(Built):
            cli.train_cli(argv)
        assert (seen["base"].vae_state_dropout, seen["base"].disc_random_negatives) == (dropout, negatives), argv
    with pytest.raises(Built):
        cli.train_cli(["--suite", "fetch"])
    assert (seen["base"].posterior_order, seen["base"].latent_dim) == ("left-to-right", 4)
