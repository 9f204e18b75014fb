"""The reward check (``seairl reward-check``): known answers on a real ladder, the command, what it writes."""

import numpy as np
import pytest
import torch

from conftest import tiny_config


@pytest.fixture(scope="module")
def session(demo_dir, tmp_path_factory):
    from seairl.training.trainer import Trainer
    root = tmp_path_factory.mktemp("rc_sessions")
    cfg = tiny_config("seairl", "ml5", demo_dir, root, session="rc-seairl", steps=2 * 64)
    Trainer(cfg, progress=False).train()
    return root / "rc-seairl"


@pytest.fixture(scope="module")
def ladder(session):
    """One episode per rung on two of the session's train scenarios (50-step episodes)."""
    from seairl.analysis.reward_check import collect_ladder
    from seairl.envs import session_suite
    from seairl.io.sessions import load_models
    models, cfg, _ = load_models(session)
    suite = session_suite(cfg)
    return models, cfg, collect_ladder(models, suite, suite.scenarios[:2], episodes=1)


def test_the_environments_own_reward_ranks_the_ladder_perfectly_and_shaping_does_not_count(ladder):
    from seairl.analysis.reward_check import NOISE_LEVELS, check, env_reward, epic_distance
    models, cfg, eps = ladder
    assert [e.rung for e in eps[:7]] == ["random"] + [f"expert+noise {s:g}" for s in NOISE_LEVELS] + ["policy", "expert"]
    torch.manual_seed(0)
    F = models.norm.features(torch.zeros(1, models.obs_dim)).shape[1] + models.latent_dim
    phi_net = torch.nn.Sequential(torch.nn.Linear(F, 32), torch.nn.Tanh(), torch.nn.Linear(32, 1))

    def phi(s, c1h):
        return 500.0 * phi_net(torch.cat([s, c1h], 1))[:, 0]

    g = cfg.gamma
    env = env_reward()
    rewards = {"env": env,
               "affine": lambda b, e: 3.0 * e + 5.0,          # a positive scale and an offset
               "shaped": lambda b, e: e + g * phi(b.s_next, b.cn1h) - phi(b.s, b.c1h),
               "constant": lambda b, e: torch.full_like(e, 2.0),
               "negated": lambda b, e: -e}
    res = check(eps, rewards, g, epic=tuple(rewards))
    for scn, per in res["scenarios"].items():
        for name in ("env", "affine"):
            assert per[name]["spearman_return"] == pytest.approx(1.0), (scn, name)
            assert per[name]["epic"] == pytest.approx(0.0, abs=1e-6), (scn, name)
        assert per["shaped"]["epic"] == pytest.approx(0.0, abs=1e-4), scn      # canonicalisation removes Φ exactly
        assert per["negated"]["spearman_return"] == pytest.approx(-1.0) and per["negated"]["epic"] == pytest.approx(1.0)
        assert per["constant"]["spearman_return"] is None and per["constant"]["epic"] is None   # no ranking
        assert per["constant"]["random_fraction"] == pytest.approx(1.0)
        # the shaping was large enough to matter: without canonicalisation it is far from the environment's reward
        e = torch.cat([ep.env_reward for ep in eps if ep.scenario == scn])
        with torch.no_grad():
            raw = torch.cat([rewards["shaped"](ep.b, ep.env_reward) for ep in eps if ep.scenario == scn])
        assert np.sqrt((1 - np.corrcoef(raw.numpy(), e.numpy())[0, 1]) / 2) > 0.2
    assert res["summary"]["env"]["spearman_return"] == pytest.approx(1.0)
    assert res["summary"]["env"]["spearman_return_paired"] == pytest.approx(1.0)
    assert res["summary"]["constant"]["spearman_return_paired"] is None
    from seairl.analysis.reward_check import check_summary      # a check stored before the measure: the same numbers
    old = {"episodes": res["episodes"],
           "summary": {k: {m: x for m, x in v.items() if m != "spearman_return_paired"} for k, v in res["summary"].items()}}
    for k, v in check_summary(old).items():
        want = res["summary"][k]["spearman_return_paired"]
        assert v["spearman_return_paired"] == (None if want is None else pytest.approx(want)), k
    assert check_summary(res) == res["summary"]                                  # a stored value is kept
    assert epic_distance(lambda b, e: torch.zeros_like(e), eps, g) is None


def test_rho_at_a_start_position_ignores_what_depends_on_the_start_alone():
    """Two start positions (seeds 7, 8) of four rungs each: a reward that is the return plus a large offset of
    each position ranks every rung right at its position (ρ at a start position 1) while the pooled ρ is far from
    1; one that reverses the rungs at one position scores 0 there (+1 and -1, the mean); a constant none. A stored
    check written before the measure gets it from its episodes (:func:`check_summary`)."""
    from seairl.analysis.reward_check import _spearman, check_summary, paired_spearman
    ret = {7: [10.0, 20.0, 30.0, 40.0], 8: [15.0, 25.0, 35.0, 45.0]}
    rows = [{"scenario": "s", "seed": sd, "rung": f"r{i}", "env_return": r, "sum_offset": r + (1000.0 if sd == 7 else 0.0),
             "sum_flip": (r if sd == 7 else -r), "sum_const": 1.0} for sd, rs in ret.items() for i, r in enumerate(rs)]
    assert paired_spearman(rows, "sum_offset") == pytest.approx(1.0)
    assert _spearman([r["sum_offset"] for r in rows], [r["env_return"] for r in rows]) < 0.5
    assert paired_spearman(rows, "sum_flip") == pytest.approx(0.0)
    assert paired_spearman(rows, "sum_const") is None
    old = {"episodes": rows, "summary": {"offset": {"spearman_return": 0.4}, "const": {"spearman_return": None}}}
    assert check_summary(old) == {"offset": {"spearman_return": 0.4, "spearman_return_paired": 1.0},
                                  "const": {"spearman_return": None, "spearman_return_paired": None}}
    # two scenarios: per scenario (its positions' mean), then the mean over scenarios — not one mean over positions
    t = [dict(r, scenario="t", seed=r["seed"] + 1000, sum_flip=-r["env_return"]) for r in rows if r["seed"] == 7]  # one, -1
    two = {"episodes": rows + t, "summary": {"flip": {}}}
    assert check_summary(two)["flip"]["spearman_return_paired"] == pytest.approx((0.0 + -1.0) / 2)   # not -1/3


def test_reward_check_command_writes_once_refuses_a_second_and_overwrites_into_the_trash(session, ladder, capsys):
    from seairl.io.sessions import list_reward_checks, load_reward_check
    from seairl.run.cli import main
    main(["reward-check", str(session), "--episodes", "1"])
    (name,) = list_reward_checks(session)
    out = load_reward_check(session, name)
    assert out["rungs"][0] == "random" and out["rungs"][-1] == "expert" and "bc" not in out["rungs"]
    assert set(out["summary"]) == {"r", "f", "r_hat", "learner", "env"}
    assert out["summary"]["env"]["spearman_return"] == pytest.approx(1.0)
    assert out["summary"]["r"]["epic"] is not None and 0.0 <= out["summary"]["r"]["epic"] <= 1.0
    n_eps = len(out["episodes"])
    assert n_eps == 7 * len(out["scenarios"])
    text = capsys.readouterr().out
    assert "ρ(Σ, return)" in text and "learner" in text
    path = session / "reward_check" / f"{name}.json"
    before = path.read_bytes()
    with pytest.raises(SystemExit) as e:
        main(["reward-check", str(session), "--episodes", "1"])
    assert e.value.code == 2 and "--overwrite" in capsys.readouterr().err and path.read_bytes() == before
    main(["reward-check", str(session), "--episodes", "1", "--overwrite"])
    trashed = list((session.parent / ".trash").rglob("*.json"))
    assert any(p.read_bytes() == before for p in trashed)


def test_the_learners_sum_is_what_learned_reward_serves(session, ladder):
    """Σ ``learner`` of the expert's rung is the return a library sees through :class:`seairl.LearnedReward`."""
    from seairl.analysis.reward_check import check, learned_rewards
    from seairl.core.reward import Reward
    from seairl.envs import session_suite
    from seairl.experts import get_expert
    from seairl.io.sessions import load_models
    from seairl.training.learned_reward import LearnedReward
    models, cfg, st = load_models(session)
    _, _, eps = ladder
    ep = next(e for e in eps if e.rung == "expert")
    res = check([ep], learned_rewards(Reward.from_checkpoint(models, cfg, st)), cfg.gamma, epic=())
    env = LearnedReward.from_session(session, env=session_suite(cfg).make_env(ep.scenario))   # positions: reset(seed)
    expert = get_expert(cfg.suite, ep.scenario)
    obs, _ = env.reset(seed=ep.seed)
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(expert.act(obs[:models.obs_dim], env)[0])
        total += r
        done = term or trunc
    assert total == pytest.approx(res["episodes"][0]["sum_learner"], rel=1e-4, abs=1e-3)


def test_a_bc_session_beside_is_a_rung_and_is_refused_as_the_checked_one(demo_dir, tmp_path, session):
    import shutil
    from seairl.analysis.reward_check import reward_check
    from seairl.io.sessions import SessionError
    from seairl.training.trainer import Trainer
    cfg = tiny_config("bc", "ml5", demo_dir, tmp_path, session="rc-bc", steps=0)
    Trainer(cfg, progress=False).train()
    with pytest.raises(SessionError, match="BC session"):
        reward_check(tmp_path / "rc-bc")
    assert not (tmp_path / "rc-bc" / "reward_check").exists()
    shutil.copytree(session, tmp_path / "rc-seairl", ignore=shutil.ignore_patterns("reward_check"))
    out = reward_check(tmp_path / "rc-seairl", episodes=1)
    assert out["bc_session"] == str(tmp_path / "rc-bc")
    assert out["rungs"][-3:] == ["bc", "policy", "expert"]
    with pytest.raises((SessionError, FileNotFoundError), match="ckpt-999999"):
        reward_check(session, checkpoint="ckpt-999999.pt")
    with pytest.raises(Exception, match="--episodes"):
        reward_check(session, episodes=0)


def test_the_removed_state_only_option_is_refused_by_name_in_an_old_config(demo_dir, tmp_path):
    """``reward_inputs`` (a state-only r(s[,c])) was measured on the reward check and lost (docs/findings.md): a
    config.json with its default still reads, one that set it is refused naming it."""
    import dataclasses
    from seairl.core.config import ConfigError, TrainConfig
    d = dataclasses.asdict(tiny_config("seairl", "ml5", demo_dir, tmp_path))
    assert TrainConfig.from_dict({**d, "reward_inputs": "state-action"}).algo == "seairl"
    with pytest.raises(ConfigError, match="removed options .*reward_inputs"):
        TrainConfig.from_dict({**d, "reward_inputs": "state"})


def test_random_negatives_are_a_uniform_policys_rows_every_discriminator_update_sees(demo_dir, tmp_path):
    """``disc_random_negatives``: a uniform-random policy's rows (c from the frozen posterior), collected once after
    pretraining, kept in the checkpoint, and part of the policy rows of every discriminator update."""
    from seairl.core.adversarial import Discriminator
    from seairl.training.trainer import Trainer
    cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path, session="neg", steps=64, disc_random_negatives=100,
                      scenarios=("door-unlock-v3",))
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    neg = tr.discriminator.negatives
    assert set(neg) == set(Discriminator.REPLAY_KEYS) and len(neg["a"]) >= 100
    a = neg["a"].numpy()
    assert a.min() < -0.9 and a.max() > 0.9 and abs(a.mean()) < 0.1                  # uniform over [-1, 1]^A
    assert neg["c1h"].sum(-1).eq(1).all()                                           # c from the posterior
    seen = []
    orig = torch.cat
    def spy(ts, *args, **kw):
        seen.append(sum(len(t) for t in ts) if isinstance(ts, (list, tuple)) else 0)
        return orig(ts, *args, **kw)
    b = tr.collect()
    torch.cat = spy
    try:
        tr.discriminator.update(b.rows(tr.models), tr.expert, 1, updates=1)
    finally:
        torch.cat = orig
    assert b.T * b.N + len(neg["a"]) in seen                                        # this rollout's rows + the negatives
    st = tr.discriminator.state_dict()
    d2 = Discriminator(tr.reward, tr.cfg, torch.Generator())
    d2.load_state_dict(st)
    torch.testing.assert_close(d2.negatives["a"], neg["a"])


def test_an_ensemble_check_averages_the_newest_checkpoints_rewards(session, tmp_path):
    """``--ensemble N``: every reward of every rung but the policy's own (that checkpoint's π acts there) sums to the
    mean of the N checkpoints' single checks on the same positions (the rewards are averaged per transition); too
    few kept checkpoints are refused before any episode, naming them."""
    import shutil

    from seairl.analysis.reward_check import reward_check
    from seairl.io.checkpoints import list_checkpoints
    from seairl.io.sessions import SessionError
    s = tmp_path / session.name
    shutil.copytree(session, s)
    ckpts = list_checkpoints(s)
    assert len(ckpts) >= 2
    a, b = ckpts[-2], ckpts[-1]
    single = [reward_check(s, p.name, episodes=1, overwrite=True) for p in (a, b)]      # the copy may hold checks
    ens = reward_check(s, b.name, episodes=1, ensemble=2, overwrite=True)
    assert ens["ensemble"] == [a.stem, b.stem] and (s / "reward_check" / f"{b.stem}-ensemble2.json").is_file()
    key = lambda e: (e["rung"], e["scenario"], e.get("episode", 0))
    by = [{key(e): e for e in chk["episodes"]} for chk in single]
    moved = False
    for e in ens["episodes"]:
        if e["rung"] == "policy":
            continue
        for r in ("sum_r", "sum_f", "sum_r_hat", "sum_learner"):
            want = (by[0][key(e)][r] + by[1][key(e)][r]) / 2
            assert e[r] == pytest.approx(want, rel=1e-4, abs=1e-4)
        moved |= abs(by[0][key(e)]["sum_r"] - by[1][key(e)]["sum_r"]) > 1e-6
    assert moved                                          # the two checkpoints' rewards differ: the mean is a test
    with pytest.raises(SessionError, match=f"holds {len(ckpts)} checkpoint"):
        reward_check(s, episodes=1, ensemble=len(ckpts) + 1, overwrite=True)


@pytest.mark.slow
def test_the_default_reward_pays_a_random_policy_less_than_nothing(tmp_path):
    """The test that fails on the reward SEAIRL learned before 2026-12-24 (issue 50). SEAIRL with the default recipe
    on ML5's door-unlock and button-press-topdown, 10 demonstrations each, 8,192 steps (pretraining capped at 1,500
    steps: the test's budget), checked on the reward check's positions, one episode per rung: the random policy's Σ
    of the reward the learner sees, over the expert's. Measured, seeds 0 / 1 / 2 (experiments/small_negatives_probe.py,
    PRETRAIN=1500): **−2.09 / −1.94 / −1.38** with the default's 2,048 random-policy negatives, **+0.67 / +0.53 / +0.49**
    with ``--disc-random-negatives 0`` (the default until then; with the full pretraining +0.83 / +0.65 / +0.68). The
    threshold, 0, is 1.4 from the first and 0.5 from the second."""
    from seairl.analysis.reward_check import reward_check
    from seairl.core.config import preset
    from seairl.data.demos import collect_demos, save_demos
    from seairl.training.trainer import Trainer
    scn = ("door-unlock-v3", "button-press-topdown-v3")
    save_demos(collect_demos("ml5", 10, scenarios=scn, progress=False), tmp_path / "demos.npz")
    cfg = preset("seairl", suite="ml5", scenarios=scn, steps=8192, seed=0, demos=str(tmp_path / "demos.npz"),
                 pretrain_max_steps=1500, eval_every=1000, eval_episodes=1, sessions_dir=str(tmp_path), session="s")
    assert cfg.disc_random_negatives == 2048                                    # the default, not set here
    Trainer(cfg, progress=False).train()
    chk = reward_check(tmp_path / "s", episodes=1)
    mean = lambda rung: np.mean([e["sum_learner"] for e in chk["episodes"] if e["rung"] == rung])
    assert mean("expert") > 0
    assert mean("random") / mean("expert") < 0, (mean("random"), mean("expert"))
