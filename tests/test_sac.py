"""The off-policy learner (``--learner sac``, seairl/core/sac.py): its losses by hand, the buffer,
the options of the other learner refused, a SAC session trained, checkpointed and resumed with
(and, on request, without) its replay buffer."""
import math

import pytest
import torch

from seairl.core import losses as L
from seairl.core.config import ConfigError, preset
from seairl.core.sac import SAC, ReplayBuffer, TwinCritic
from seairl.io.sessions import ReplayBufferError

from conftest import tiny_config


def test_soft_bellman_target_by_hand():
    """y = r + γ(1 − terminal)(min_j Q'_j − α log π'): the twin minimum, the entropy term, and a
    terminal row (its absorbing tail already in r) that does not bootstrap."""
    r = torch.tensor([1.0, 2.0, 0.5])
    terminal = torch.tensor([0.0, 1.0, 0.0])
    q_next = torch.tensor([[3.0, 5.0, 1.0], [4.0, 2.0, 2.0]])     # min = 3, 2, 1
    logp = torch.tensor([-1.0, 0.5, 2.0])
    y = L.soft_bellman_target(r, terminal, q_next, logp, alpha=0.2, gamma=0.9)
    assert torch.allclose(y, torch.tensor([1 + 0.9 * (3 + 0.2), 2.0, 0.5 + 0.9 * (1 - 0.4)]))


def test_cql_penalty_by_hand_and_on_a_minibatch():
    """CQL(H): Σ_j mean_s[logsumexp_k(Q_j(s,a_k) − log μ(a_k)) − Q_j(s,a_data)]; SAC.cql_term draws N
    uniform actions (log μ = −A log 2) and N of π at s and at s', all valued at s."""
    q_data = torch.tensor([[1.0, 2.0], [0.0, 1.0]])
    q_s = torch.tensor([[[1.0, 3.0], [0.0, 0.0]], [[2.0, 2.0], [1.0, -1.0]]])      # [2, n=2, N=2]
    logd = torch.tensor([[0.0, 1.0], [-1.0, 0.0]])
    want = sum(float(torch.logsumexp(q_s[j, i] - logd[i], 0) - q_data[j, i]) for j in range(2) for i in range(2)) / 2
    assert float(L.cql_penalty(q_data, q_s, logd)) == pytest.approx(want)
    from seairl.core.models import Models
    cfg = preset("gail", suite="hopper", learner="sac", sac_cql_weight=1.0, sac_cql_samples=3)
    m = Models(11, 3, cfg)
    sac = SAC(m.policy, m, cfg, torch.Generator().manual_seed(0))
    g = torch.Generator().manual_seed(5)
    s, sn, a = torch.randn(4, 12, generator=g), torch.randn(4, 12, generator=g), torch.rand(4, 3, generator=g) * 2 - 1
    c = torch.zeros(4, 0)
    twin = torch.Generator(); twin.set_state(sac.generator.get_state())
    got = sac.cql_term(s, c, sn, c, sac.critic(s, c, a))
    rep = lambda x: x.repeat_interleave(3, 0)
    a_u = torch.rand(12, 3, generator=twin) * 2 - 1
    a_s, lp_s, _ = m.policy.sample(rep(s), rep(c), generator=twin)
    a_n, lp_n, _ = m.policy.sample(rep(sn), rep(c), generator=twin)
    q = torch.stack([sac.critic(rep(s), rep(c), x).reshape(2, 4, 3) for x in (a_u, a_s, a_n)], 2).reshape(2, 4, 9)
    logd = torch.cat([torch.full((4, 3), -3 * math.log(2)), lp_s.reshape(4, 3), lp_n.reshape(4, 3)], -1)
    torch.testing.assert_close(got, L.cql_penalty(sac.critic(s, c, a), q, logd))


def test_actor_critic_and_temperature_losses_by_hand():
    q = torch.tensor([[1.0, 2.0], [0.0, 3.0]])
    y = torch.tensor([1.0, 1.0])
    assert float(L.sac_critic_loss(q, y)) == pytest.approx((0 + 1) / 2 + (1 + 4) / 2)
    logp = torch.tensor([-1.0, 1.0])
    # min_j Q = [0, 2]; E[α logp − min Q] = (0.5·−1 − 0 + 0.5·1 − 2) / 2
    assert float(L.sac_actor_loss(q, logp, 0.5)) == pytest.approx(-1.0)
    log_alpha = torch.tensor(0.0, requires_grad=True)
    # entropy −E[log π] = 0 below the target 1: the temperature must rise (gradient < 0)
    L.sac_temperature_loss(log_alpha, torch.tensor([0.0, 0.0]), target_entropy=1.0).backward()
    assert float(log_alpha.grad) == pytest.approx(-1.0)


def test_twin_critic_is_two_independent_mlps():
    c = TwinCritic(5, (8, 8))
    s, a = torch.randn(4, 3), torch.randn(4, 2)
    out = c(s, torch.zeros(4, 0), a)
    assert out.shape == (2, 4)
    x = torch.cat([s, a], -1)
    for j in range(2):
        h = torch.relu(x @ c.weights[0][j] + c.biases[0][j])
        h = torch.relu(h @ c.weights[1][j] + c.biases[1][j])
        assert torch.allclose(out[j], (h @ c.weights[2][j] + c.biases[2][j]).squeeze(-1), atol=1e-6)
    assert not torch.allclose(out[0], out[1])






def test_replay_buffer_ring_and_state_round_trip():
    buf = ReplayBuffer(5)

    def rows(lo, hi):
        n = hi - lo
        v = torch.arange(lo, hi, dtype=torch.float32)
        return {"s": v[:, None].repeat(1, 2), "a": v[:, None], "c": torch.zeros(n, dtype=torch.long),
                "s_next": v[:, None].repeat(1, 2), "c_next": torch.zeros(n, dtype=torch.long),
                "terminal": torch.zeros(n), "log_q": torch.zeros(n), "steps_left": v, "env_reward": v, "logp": -v}
    buf.add(rows(0, 3))
    buf.add(rows(3, 7))              # 7 rows into 5: 0 and 1 overwritten
    assert len(buf) == 5
    st = buf.state_dict()
    assert st["rows"]["a"][:, 0].tolist() == [2, 3, 4, 5, 6]       # oldest first
    other = ReplayBuffer(1)
    other.load_state_dict(st)
    assert sorted(other.data["a"][:, 0].tolist()) == [2, 3, 4, 5, 6]
    other.add(rows(7, 8))            # writes over the oldest (2)
    assert sorted(other.data["a"][:, 0].tolist()) == [3, 4, 5, 6, 7]








def test_the_other_learners_options_are_refused_naming_both():
    with pytest.raises(ConfigError, match=r"--ppo-epochs is an option of --learner ppo.*--learner sac"):
        preset("gail", suite="hopper", learner="sac", ppo_epochs=3)
    with pytest.raises(ConfigError, match=r"--sac-batch is an option of --learner sac.*--learner ppo"):
        preset("gail", suite="hopper", sac_batch=64)
    from seairl.run.cli import train_cli
    with pytest.raises(ConfigError, match="--clip is an option of --learner ppo"):     # even at its default value
        train_cli(["--algo", "gail", "--suite", "hopper", "--learner", "sac", "--clip", "0.2"])
    cfg = preset("seairl", suite="hopper", learner="sac")
    assert cfg.grad_penalty == 10 and cfg.rollout_steps == 32          # the learner's own defaults


def test_squashed_policy_log_prob_is_the_tanh_transformed_gaussians():
    """SAC's π: a = tanh(u), log π(a) = log N(u; μ, σ) − Σ log(1 − tanh²u) — checked against torch's
    TransformedDistribution, for sampled actions (``sample``), given actions (``log_prob``, also far in
    the tails) and the numpy rollout actor."""
    import numpy as np
    from torch.distributions import Normal, TanhTransform, TransformedDistribution
    from seairl.core.actor import NumpyActor
    from seairl.core.models import Models
    cfg = preset("seairl", suite="hopper", learner="sac")
    m = Models(11, 3, cfg)
    assert m.policy.squash and not Models(11, 3, preset("seairl", suite="hopper")).policy.squash
    s, c1h = torch.randn(64, 12), m.one_hot(torch.randint(3, (64,)))
    a, logp, mean = m.policy.sample(s, c1h, generator=torch.Generator().manual_seed(0))
    assert a.abs().max() < 1
    d = TransformedDistribution(Normal(mean, m.policy.clamped_log_std().exp()), TanhTransform(cache_size=1))
    ok = a.abs() < 0.99            # torch's own atanh loses precision near ±1
    lp_t = d.log_prob(a).sum(-1)
    assert torch.allclose(logp[ok.all(-1)], lp_t[ok.all(-1)], atol=1e-3)
    assert torch.allclose(m.policy.log_prob(a, s, c1h)[ok.all(-1)], logp[ok.all(-1)], atol=1e-3)
    assert torch.allclose(m.policy.mean_action(s, c1h), torch.tanh(mean))
    # a demonstration's action at exactly ±1 is read at ±(1 − ACTION_EPS): finite
    assert torch.isfinite(m.policy.log_prob(torch.ones(2, 3), s[:2], c1h[:2])).all()
    # the numpy rollout actor samples the same distribution (its log π = the torch policy's of its a)
    actor = NumpyActor(m)
    obs = np.random.default_rng(0).standard_normal((8, 11)).astype(np.float32)
    st, c, lq, c1, a_np, lp_np, v = actor.act(obs, np.zeros((8, 3), np.float32), np.zeros((8, 3), np.float32),
                                            True, np.random.default_rng(1))
    assert np.abs(a_np).max() < 1
    lp_torch = m.policy.log_prob(torch.as_tensor(a_np), torch.as_tensor(st), torch.as_tensor(c1)).detach().numpy()
    keep = np.abs(a_np).max(1) < 0.99
    assert np.allclose(lp_np[keep], lp_torch[keep], atol=1e-3)


def test_sac_refuses_an_action_box_other_than_unit():
    with pytest.raises(ConfigError, match=r"--learner sac acts in the action box \[-1, 1\].*\[-2, 2\]"):
        SAC.check_action_box([-2.0] * 3, [2.0] * 3)
    SAC.check_action_box([-1.0] * 3, [1.0] * 3)


@pytest.mark.slow
def test_sac_session_trains_checkpoints_and_resumes_with_its_buffer(demo_dir, tmp_path):
    """Every preset path runs with SAC (airl: Ω, Φ and the logit on replayed rows with the current
    log π); a checkpoint has its replay buffer beside it; resume reloads it; a missing buffer is
    refused unless --fresh-buffer."""
    from seairl.io.sessions import list_checkpoints
    from seairl.training.trainer import Trainer

    kw = dict(learner="sac", steps=4 * 2 * 32, sac_warmup_steps=64, sac_batch=32, disc_batch=32, sac_utd=0.25)
    for algo in ("gail", "seairl"):
        base = tiny_config(algo, "ml5", demo_dir, tmp_path, **kw)
        tr = Trainer(base, progress=False)
        last = tr.train()
        assert math.isfinite(last["losses/value"]) and last["sac/buffer"] == 4 * 2 * 32
        root = tmp_path / base.session
        buffers = sorted((root / "replay").glob("buffer-*.pt"))
        assert [b.name for b in buffers] == ["buffer-000004.pt"] and list_checkpoints(root)[-1].name == "ckpt-000004.pt"
        tr2 = Trainer.resume(root, progress=False, steps=6 * 2 * 32)
        assert len(tr2.learner.buffer) == 4 * 2 * 32
        assert torch.equal(tr2.learner.critic.weights[0], tr.learner.critic.weights[0])
        tr2.train()
        assert len(tr2.learner.buffer) == 6 * 2 * 32
        assert [b.name for b in (root / "replay").glob("buffer-*.pt")] == ["buffer-000006.pt"]
    (root / "replay" / "buffer-000006.pt").unlink()
    with pytest.raises(ReplayBufferError, match="missing.*--fresh-buffer"):
        Trainer.resume(root, progress=False, steps=8 * 2 * 32)
    (root / "replay").mkdir(exist_ok=True)
    (root / "replay" / "buffer-000006.pt").write_bytes(b"not a buffer")
    with pytest.raises(ReplayBufferError, match="cannot be read"):
        Trainer.resume(root, progress=False, steps=8 * 2 * 32)
    tr3 = Trainer.resume(root, progress=False, steps=8 * 2 * 32, fresh_buffer=True)
    assert len(tr3.learner.buffer) == 0
    tr3.train()
    assert len(tr3.learner.buffer) == 2 * 2 * 32
    # every resume stays on record: the steps it rewrote in config.json and a buffer that restarted empty
    from seairl.io.sessions import read_resumes
    rs = read_resumes(root)
    assert [(r["from_iteration"], r["steps_before"], r["steps"], r["fresh_buffer"]) for r in rs] == [
        (4, 4 * 2 * 32, 6 * 2 * 32, False), (6, 6 * 2 * 32, 8 * 2 * 32, True)]


def test_target_entropy_is_per_action_dimension():
    from seairl.core.models import Models
    cfg = preset("gail", suite="hopper", learner="sac")
    m = Models(11, 3, cfg)
    assert SAC(m.policy, m, cfg, torch.Generator()).target_entropy == -3.0      # SAC's −|A|


def test_sac_bench_reuses_a_session_only_under_the_options_it_was_made_with(tmp_path):
    """experiments/sac_vs_ppo.py names sessions algo-learner-seed only: a session is reused (skipped when finished,
    resumed otherwise) and reported only when its recorded options equal this command's."""
    import argparse
    import json

    from conftest import load_experiment
    check_settings, settings = (getattr(load_experiment("sac_vs_ppo"), k) for k in ("check_settings", "settings"))

    args = argparse.Namespace(suite="hopper", demos=str(tmp_path / "d.npz"), steps=150_000, init="scratch", evals=15,
                              eval_episodes=5, extra="--bc-weight 0", sac_extra="")
    root = tmp_path / "gail-sac-s0"
    check_settings(args, root, "sac")                   # nothing there yet: fine
    root.mkdir()
    with pytest.raises(SystemExit, match="no gail-sac-s0.bench.json"):
        check_settings(args, root, "sac")
    # --adopt: a session made before the record existed, checked against its config.json first
    import dataclasses

    from seairl.core.config import preset
    from seairl.io.sessions import write_json
    cfg = preset("gail", suite="hopper", learner="sac", steps=150_000, init="scratch", eval_episodes=5, seed=0)
    write_json(root / "config.json", dataclasses.asdict(cfg.resolved()))
    args.adopt, args.steps = True, 600_000
    with pytest.raises(SystemExit, match=r"--adopt .*steps 150000 \(this command: 600000\)"):
        check_settings(args, root, "sac")
    assert not (tmp_path / "gail-sac-s0.bench.json").exists()
    args.steps = 150_000
    check_settings(args, root, "sac")
    assert json.loads((tmp_path / "gail-sac-s0.bench.json").read_text())["adopted"] is True
    args.adopt = False
    (tmp_path / "gail-sac-s0.bench.json").write_text(json.dumps(settings(args, "sac")))
    check_settings(args, root, "sac")
    args.extra = "--bc-weight 1"
    with pytest.raises(SystemExit, match=r"made with other options: extra '--bc-weight 0' \(now '--bc-weight 1'\)"):
        check_settings(args, root, "sac")
    args.extra, args.steps = "--bc-weight 0", 600_000
    with pytest.raises(SystemExit, match="steps 150000"):
        check_settings(args, root, "sac")
    # a PPO session does not depend on the SAC-only options
    args.steps = 150_000
    (tmp_path / "gail-ppo-s0").mkdir()
    (tmp_path / "gail-ppo-s0.bench.json").write_text(json.dumps(settings(args, "ppo")))
    args.sac_extra = "--sac-utd 2"
    check_settings(args, tmp_path / "gail-ppo-s0", "ppo")


def test_sac_bench_trains_reports_and_has_the_bc_floor(demo_dir, tmp_path):
    """experiments/sac_vs_ppo.py on a tiny real case: a SAC session and the BC floor (--bc) on the same
    demonstrations, their start / final rows in the results files; a rerun skips them, and a rerun with
    other options is refused before anything trains."""
    import json

    from conftest import load_experiment
    bench = load_experiment("sac_vs_ppo")

    argv = ["--suite", "ml5", "--demos", str(demo_dir / "ml5_demos.npz"), "--algos", "gail", "--learners", "sac",
            "--bc", "--seeds", "0", "--steps", "512", "--evals", "1", "--eval-episodes", "1",
            "--extra", "--bc-weight 0 --sac-warmup-steps 64 --pretrain-max-steps 10 --bc-iters 10",
            "--sessions-dir", str(tmp_path / "s"), "--out", str(tmp_path / "res")]
    bench.main(argv)
    res = json.loads((tmp_path / "res.json").read_text())
    rows = {(r["algo"], r["learner"]): r for r in res["rows"]}
    assert set(rows) == {("gail", "sac"), ("bc", "bc")}
    assert rows[("gail", "sac")]["curve"][-1]["env_step"] >= 512 and len(rows[("gail", "sac")]["start"]) == 1
    assert rows[("bc", "bc")]["final"] == rows[("bc", "bc")]["start"]          # BC: its one evaluation
    # ML5 is a success suite: the score is the evaluation success rate, read from the session's metrics
    import pandas as pd
    m = pd.read_parquet(tmp_path / "s" / "gail-sac-s0" / "metrics.parquet").dropna(subset=["eval/success_rate"])
    assert res["metric"] == "success" and rows[("gail", "sac")]["final"] == [m["eval/success_rate"].iloc[-1]]
    assert res["target"] == 0.9                                    # a success rate, not 0.9 × the expert's return
    from seairl.data.demos import demos_digest
    assert res["demos_digest"] == demos_digest(demo_dir / "ml5_demos.npz")      # which demonstrations, checkably
    assert res["demos_digest"] in (tmp_path / "res.md").read_text()
    # at equal wall time: the fastest row's median session time, so its own score there is its final one
    assert res["equal_wall_s"] == rows[("gail", "sac")]["wall_s"][0]
    assert rows[("gail", "sac")]["at_equal_wall"] == rows[("gail", "sac")]["final"]
    assert "at_equal_wall" not in rows[("bc", "bc")]
    sac_alpha = pd.read_parquet(tmp_path / "s" / "gail-sac-s0" / "metrics.parquet")["sac/alpha"].dropna()
    assert rows[("gail", "sac")]["last_logged"][0]["sac/alpha"] == sac_alpha.iloc[-1]   # how the run ended
    md = (tmp_path / "res.md").read_text()
    assert "| bc | bc | 1 | — |" in md and "start (iteration 0)" in md and "final success rate" in md
    assert f"- gail / sac: sac/alpha {sac_alpha.iloc[-1]:.3g}" in md
    assert "Made by `python experiments/sac_vs_ppo.py --suite ml5 --demos " in md and "--bc-weight 0 --sac-warmup-steps 64" in md
    t0 = (tmp_path / "s" / "bc-s0" / "metrics.parquet").stat().st_mtime
    bench.main(argv)                                                       # finished: nothing trains again
    assert (tmp_path / "s" / "bc-s0" / "metrics.parquet").stat().st_mtime == t0
    i = argv.index("--extra")
    with pytest.raises(SystemExit, match="made with other options: extra"):
        bench.main(argv[:i + 1] + ["--bc-weight 1 --sac-warmup-steps 64 --pretrain-max-steps 10 --bc-iters 10"] + argv[i + 2:])


def test_sac_bench_score_at_equal_wall_time_by_hand():
    """The equal-wall-time column: per seed, the last evaluation made within the budget (inclusive);
    None where the session's first evaluation came later (a long pretraining)."""
    from conftest import load_experiment
    score_at_wall = load_experiment("sac_vs_ppo").score_at_wall

    evals = [[[10.0, 0.1], [50.0, 0.4], [90.0, 0.8]],      # seed 0: evaluations at 10 s, 50 s, 90 s
             [[70.0, 0.3], [120.0, 0.9]]]                  # seed 1: its first evaluation after 60 s
    assert score_at_wall(evals, 50.0) == [0.4, None]
    assert score_at_wall(evals, 89.0) == [0.4, 0.3]
    assert score_at_wall(evals, 1e9) == [0.8, 0.9]


def test_the_sac_bench_times_ours_beside_stable_baselines3(tmp_path):
    """`seairl bench sac` (issue 56): both learners run in one process, each pair's rates and ratio are written
    (JSON + Markdown). A tiny run: 64 timed steps after a 64-step warm-up."""
    import json

    from seairl.bench.sac_vs_sb3 import main
    res = main(tmp_path / "sac.json", steps=64, repeats=1, warmup=64)
    (pair,) = res["pairs"]
    assert pair["ours_steps_per_s"] > 0 and pair["sb3_steps_per_s"] > 0
    assert pair["ratio"] == pytest.approx(pair["ours_steps_per_s"] / pair["sb3_steps_per_s"])
    assert json.loads((tmp_path / "sac.json").read_text())["median_ratio"] == pytest.approx(pair["ratio"])
    assert "Median ratio" in (tmp_path / "sac.md").read_text()
