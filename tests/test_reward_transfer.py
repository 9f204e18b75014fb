import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import load_experiment, tiny_config
from seairl.envs import get_suite
from seairl.io.sessions import load_models
from seairl.training.learned_reward import LearnedReward
from seairl.io.sessions import read_table
from seairl.training.trainer import Trainer


@pytest.fixture(scope="module")
def ml5_sessions(demo_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("sessions")
    out = {}
    for algo in ("seairl", "gail", "bc"):
        extra = dict(steps=0, bc_iters=20) if algo == "bc" else {}
        cfg = tiny_config(algo, "ml5", demo_dir, root, session=f"{algo}-ml5", **extra)
        Trainer(cfg, progress=False).train()
        out[algo] = root / cfg.session
    return out


def test_learned_reward_is_the_trainers_reward(ml5_sessions):
    session = ml5_sessions["seairl"]
    env = LearnedReward.from_session(session, env=get_suite("ml5").make_env(transfer=True, seed=0))
    models, cfg, _ = load_models(session)
    obs, info = env.reset(seed=0)
    K = models.latent_dim
    assert obs.shape == (39 + K,) and obs[39:].sum() == 1.0 and info["latent"] == int(obs[39:].argmax())
    # recompute r̂ for the first transition by hand from the session's networks
    s = models.norm.features(torch.as_tensor(obs[None, :39]))
    c, lq = models.posterior_step(s, torch.zeros(1, 4), torch.zeros(1, K), sample=False)
    a = np.array([0.1, -0.2, 0.3, 0.5], np.float32)
    obs2, r, term, trunc, info2 = env.step(a)
    s2 = models.norm.features(torch.as_tensor(obs2[None, :39]))
    c1h = models.one_hot(c)
    c2, _ = models.posterior_step(s2, torch.as_tensor(a[None]), c1h, sample=False)
    from seairl.core.reward import Reward, Transitions
    _, cfg, st = load_models(session)
    tb = Transitions(s, torch.as_tensor(a[None]), c1h, s2, models.one_hot(c2), log_q=lq)
    r_hat = float(Reward(models, cfg).r_hat(tb))
    # the wrapper gives what the trainer's PPO optimised, r̂ / σ (no termination here), and r̂ in info
    sigma = float(st["reward_scale"])
    assert sigma > 0 and abs(sigma - 1) > 1e-3
    assert info2["r_hat"] == pytest.approx(r_hat, rel=1e-5)
    assert r == pytest.approx(r_hat / sigma, rel=1e-5)
    assert "env_reward" in info2 and info2["latent"] == int(c2)


def test_learned_reward_trains_with_stable_baselines3(ml5_sessions):
    """SB3's PPO trains on the learned reward: the rewards in its rollout buffer are the wrapper's
    r̂ (not the environment's reward), and its policy changes."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    class Record(gym.Wrapper):
        def step(self, a):
            out = super().step(a)
            log.append((out[1], out[4]["env_reward"]))
            return out
    log = []
    env = Record(LearnedReward.from_session(ml5_sessions["gail"], env=get_suite("ml5").make_env(transfer=True, seed=1)))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, verbose=0, device="cpu", seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(128)
    buf = model.rollout_buffer.rewards[:, 0]                  # the last rollout: steps 64..127
    learned = np.array([r for r, _ in log[64:128]], np.float32)
    env_r = np.array([e for _, e in log[64:128]], np.float32)
    np.testing.assert_allclose(buf, learned, rtol=1e-6)
    assert not np.allclose(learned, env_r)
    assert any(not torch.equal(b, p) for b, p in zip(before, model.policy.parameters()))


@pytest.mark.parametrize("algo,init,learner", [("seairl", "phase1", "ppo"), ("gail", "scratch", "ppo"),
                                               ("seairl", "phase1", "sac")])      # sac + scratch: the controls test
def test_transfer_command(ml5_sessions, algo, init, learner):
    """Each learner and each start writes transfer/<name>/ with its curve (evals at every iteration),
    run.json and the trained policy."""
    import json
    session = ml5_sessions[algo]
    extra = ["--learner", learner] if learner == "sac" else []
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "transfer", str(session), "--init", init,
                        "--steps", "128", "--eval-every", "1", *extra], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    name = init if learner == "ppo" else f"sac-{init}"
    ev = read_table(session / "transfer" / name, "evals")
    assert set(ev["scenario"]) == set(get_suite("ml5").transfer_scenarios)
    # 128 steps = 2 iterations of 2 envs x 32 (PPO, the tiny session's rollouts), 4 of 2 x 32... for SAC: 32 per env
    assert sorted(set(ev["iteration"])) == [0, 1, 2]
    run = json.loads((session / "transfer" / name / "run.json").read_text())
    assert run["learner"] == learner and run["init"] == init and run["reward"] == "learned" and run["env_steps"] == 128
    saved = torch.load(session / "transfer" / name / "policy.pt", weights_only=True)
    assert saved["squash"] == (learner == "sac")


def test_sac_transfer_learns_from_the_frozen_reward(ml5_sessions, monkeypatch):
    """SAC's critic targets in the transfer phase are built from the frozen reward of the replayed rows —
    Reward.policy_reward with the session's σ, what phase 1's learner was given — not from the
    environment's reward stored beside it; a PPO session's phase-1 policy becomes SAC's squashed policy with
    the same mean net (so the start's mean action is tanh(μ))."""
    import seairl.core.losses as L
    import seairl.training.transfer as T
    from seairl.core.adversarial import transitions
    from seairl.core.config import transfer_config
    from seairl.core.reward import Reward
    from seairl.core.sac import SAC
    session = ml5_sessions["seairl"]
    models, cfg, st = load_models(session)
    pol = T.start_policy(models, transfer_config(cfg, "sac", "phase1"), "phase1", squash=True)
    s = torch.randn(5, models.obs_dim + 1); c = models.one_hot(torch.tensor([0, 1, 0, 1, 0]))
    torch.testing.assert_close(pol.mean_action(s, c), torch.tanh(models.policy.mean_action(s, c)))
    seen, given = [], []
    real = L.soft_bellman_target

    def spy(r, *a, **kw):
        seen.append(r.clone())
        return real(r, *a, **kw)
    monkeypatch.setattr(L, "soft_bellman_target", spy)
    monkeypatch.setattr(SAC, "ready", property(lambda self: len(self.buffer) >= 64))
    real_update = SAC.update

    def spy_update(self, rows, reward, *a, **kw):
        given.append(({k: v.clone() for k, v in rows.items() if torch.is_tensor(v)}, reward.clone()))
        return real_update(self, rows, reward, *a, **kw)
    monkeypatch.setattr(SAC, "update", spy_update)
    T.transfer(session, steps=64, init="phase1", seed=0, eval_every=0, progress=False, name="sac-spy", learner="sac")
    assert seen and given, "SAC never updated"
    rows, reward = given[0]
    frozen = Reward.from_checkpoint(models, cfg, st)
    with torch.no_grad():
        want = frozen.policy_reward(transitions(rows))
    torch.testing.assert_close(reward, want)                              # the frozen reward of the replayed rows
    assert not torch.allclose(reward, rows["env_reward"])
    assert torch.isin(seen[0], reward).all()                              # every target's r is one of them
    m = read_table(session / "transfer" / "sac-spy", "metrics")
    assert float(m["reward/scale"].iloc[-1]) == pytest.approx(float(st["reward_scale"]))


def test_oracle_learns_from_the_environment_reward(ml5_sessions, monkeypatch):
    """--reward env: PPO's GAE sees the environment's reward (as each wrapped env returned it, also at
    the step that ends an episode, when the vector env's info belongs to the next one) ÷ its std over
    the first rollout. 448 steps of 2 envs cross ML5's 200-step episode end twice."""
    import seairl.core.losses as L
    import seairl.core.rollout as R
    import seairl.training.transfer as T
    seen, served = [], []
    real_gae = L.gae

    def spy(r, *a, **kw):
        seen.append(r.clone())
        return real_gae(r, *a, **kw)
    monkeypatch.setattr(L, "gae", spy)
    real_step = R.step_envs

    def step(envs, a):
        e = real_step(envs, a)
        served.append(e.reward.copy())      # each env's own reward, also where its episode ended
        return e
    monkeypatch.setattr(R, "step_envs", step)       # the collector's (the one the trainer uses)
    session = ml5_sessions["gail"]
    T.transfer(session, steps=448, init="phase1", seed=0, eval_every=0, progress=False, reward="env")
    m = read_table(session / "transfer" / "oracle-ppo-phase1", "metrics")
    scale = float(m["reward/oracle_scale"].iloc[-1])
    assert len(served) == 224                       # steps of the 2 training envs (evaluations step their own)
    train = np.concatenate(served).astype(np.float32)
    assert len(seen) == 7 and scale > 0
    got = torch.cat([r.reshape(-1) for r in seen]).numpy()     # [T, N] per iteration, time-major
    np.testing.assert_allclose(got, train / scale, rtol=1e-5)
    first = train[:64]
    assert scale == pytest.approx(float(torch.tensor(first).std()), rel=1e-5)


@pytest.mark.parametrize("algo", ["seairl", "gail"])
def test_frozen_reward_run_serves_the_public_wrapper(ml5_sessions, algo):
    """A frozen-reward run's rollouts (the trainer's collector) give, step by step, what LearnedReward-wrapped
    environments with the same seeds serve for the same actions: c in the observation, the frozen reward
    r̂ / σ (+ the absorbing tail) the learner is given, the environment's reward; 210 steps cross ML5's
    200-step episode end, where the next episode's c starts from a zero history."""
    import gymnasium as gym

    from seairl.core.config import transfer_config
    from seairl.core.reward import Reward
    from seairl.training.transfer import FrozenRewardRun

    def env_reward(done, info):         # through the wrapper: final_info where an episode ended
        r = np.asarray(info["env_reward"], np.float64).copy() if "env_reward" in info else np.zeros(len(done))
        if done.any():
            r[done] = np.asarray(info["final_info"]["env_reward"], np.float64)[done]
        return r
    session = ml5_sessions[algo]
    models, cfg, st = load_models(session)
    reward = Reward.from_checkpoint(models, cfg, st)
    suite = get_suite("ml5")
    N, T, seed = 2, 210, 3
    cfg = dataclasses.replace(transfer_config(cfg, cfg.learner, "phase1"), num_envs=N, rollout_steps=T, steps=N * T)
    run = FrozenRewardRun(reward, cfg, suite, suite.transfer_scenarios, Path("unused"), learner=cfg.learner,
                          init="phase1", st=st, seed=seed, progress=False)
    try:
        b = run.collect()
        f = b.rows(run.models)
        with torch.no_grad():
            r_learn = run.frozen_reward(f).reshape(T, N)
    finally:
        run.close()
    wrapped = gym.vector.SyncVectorEnv(
        [lambda i=i: LearnedReward(suite.make_env(transfer=True, seed=seed * 10_000 + i), reward) for i in range(N)],
        autoreset_mode="SameStep")
    obs, _ = wrapped.reset(seed=seed * 10_000)
    K, S = models.latent_dim, models.obs_dim
    ended = 0
    for t in range(T):
        np.testing.assert_allclose(models.norm.features(torch.as_tensor(obs[:, :S])).numpy(), b.s[t].numpy(),
                                   rtol=1e-5, atol=1e-5)
        if K:
            np.testing.assert_array_equal(obs[:, S:].argmax(1), b.c[t].numpy())
        obs, r, term, trunc, info = wrapped.step(b.a[t].numpy())      # the action as sampled (the env clips it)
        done = term | trunc
        ended += int(done.sum())
        np.testing.assert_allclose(r, r_learn[t].numpy(), rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(env_reward(done, info), b.env_reward[t].numpy(), rtol=1e-6)
        np.testing.assert_array_equal(done, b.end[t].numpy().astype(bool))
    wrapped.close()
    assert ended == N and float(r_learn.std()) > 0


def test_transfer_controls(ml5_sessions, tmp_path):
    """--controls: the learned-reward run, the oracle and the zero-shot policies (phase-1 and a BC
    session found beside it) in one command."""
    import json
    session = ml5_sessions["seairl"]
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "transfer", str(session), "--controls", "--name", "x"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "--controls names its runs itself" in r.stderr + r.stdout
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "transfer", str(session), "--controls", "--steps", "64",
                        "--eval-every", "0", "--init", "scratch", "--eval-episodes", "1", "--learner", "sac"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout[r.stdout.index("{"):])
    assert set(out) == {"learned", "oracle", "zero_shot"}
    bc = ml5_sessions["bc"]
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "transfer", str(bc), "--steps", "64"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "learned no reward to transfer" in r.stderr and not (bc / "transfer").exists()
    t = session / "transfer"
    for name in ("sac-scratch", "oracle-sac-scratch", "zero-shot"):
        assert (t / name / "evals.parquet").is_file() and (t / name / "run.json").is_file()
    zs = read_table(t / "zero-shot", "evals")
    assert set(zs["policy"]) == {"phase1", "bc"} and len(zs) == 2 * len(get_suite("ml5").transfer_scenarios)
    assert json.loads((t / "zero-shot" / "run.json").read_text())["bc_session"].endswith("bc-ml5")


def test_eval_command_writes_into_session(ml5_sessions):
    session = ml5_sessions["seairl"]
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "eval", str(session),
                        "--episodes", "1"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    import json
    files = list((session / "eval").glob("*.json"))
    assert files
    out = json.loads(files[0].read_text())
    assert set(out["scenarios"]) == set(get_suite("ml5").scenarios)


def test_transfer_rejects_non_ml5(demo_dir, tmp_path):
    cfg = tiny_config("gail", "fetch", demo_dir, tmp_path)
    Trainer(cfg, progress=False).train()
    r = subprocess.run([sys.executable, "-m", "seairl.cli", "transfer", str(tmp_path / cfg.session),
                        "--suite", "ml5"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "trained on 'fetch'" in (r.stderr + r.stdout)


def test_transfer_fits_returns_on_the_phase1_reward_scale(ml5_sessions, monkeypatch):
    """PPO in the transfer phase sees r̂ / σ (σ = the session's reward scale at the checkpoint), as
    phase 1's PPO did, so the phase-1 value net it starts from fits returns on its own scale
    (before: it was fitted on r̂ / σ and then asked for returns of the raw r̂)."""
    import seairl.core.losses as L
    import seairl.training.transfer as T
    session = ml5_sessions["seairl"]
    _, _, st = load_models(session)
    sigma = float(st["reward_scale"])
    assert sigma > 0 and abs(sigma - 1.0) > 1e-3          # else the test could not tell
    seen = []
    real_gae = L.gae

    def spy(r, *a, **kw):
        seen.append(r.clone())
        return real_gae(r, *a, **kw)
    monkeypatch.setattr(L, "gae", spy)           # the PPO learner's GAE
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        T.transfer(session, steps=64, init="phase1", seed=0, eval_every=0, progress=False, name="scale-check")
        # the session's torch_threads (1), as the trainer: two sessions side by side do not oversubscribe the cores
        assert torch.get_num_threads() == load_models(session)[1].torch_threads == 1
    finally:
        torch.set_num_threads(threads)
    m = read_table(session / "transfer" / "scale-check", "metrics")
    raw_mean = float(m.loc[m.iteration == 1, "reward/r_hat_mean"].iloc[0])
    assert float(seen[0].mean()) == pytest.approx(raw_mean / sigma, rel=1e-5)
    assert float(m.loc[m.iteration == 1, "reward/scale"].iloc[0]) == pytest.approx(sigma)


def test_sb3_sac_example_trains_on_the_learned_reward(ml5_sessions):
    """examples/sb3_sac_transfer.py: SB3's SAC on a transfer scenario through seairl.LearnedReward;
    the script asserts on SAC's replay buffer that every reward it learned from is the session's
    r̂ / σ of that transition (and exits non-zero otherwise)."""
    ex = Path(__file__).resolve().parents[1] / "examples" / "sb3_sac_transfer.py"
    r = subprocess.run([sys.executable, str(ex), str(ml5_sessions["seairl"]), "--steps", "300",
                        "--learning-starts", "100", "--eval-episodes", "1"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "'transitions_checked': 300" in r.stdout
    r = subprocess.run([sys.executable, str(ex), str(ml5_sessions["seairl"]), "--scenario", "door-unlock-v3"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "not a transfer scenario" in r.stderr


@pytest.fixture(scope="module")
def tiny_study(demo_dir, tmp_path_factory):
    """A tiny ML5 grid folder (GAIL, SEAIRL, BC at seed 0) and the transfer study run on it."""
    bench = load_experiment("transfer_grid")
    tmp = tmp_path_factory.mktemp("study")
    grid = tmp / "grid"
    for algo in ("gail", "seairl", "bc"):
        extra = dict(steps=0, bc_iters=20) if algo == "bc" else {}
        # ML5's own 200-step episodes: the scripted experts' control must have the time to succeed
        Trainer(tiny_config(algo, "ml5", demo_dir, grid, session=f"{algo}-ml5-s0", episode_length=0, **extra),
                progress=False).train()
    out = tmp / "res" / "transfer"
    argv = [str(grid), "--algos", "gail", "seairl", "--steps", "64", "--seeds", "0", "--eval-every", "1",
            "--eval-episodes", "1", "--corr-episodes", "1", "--out", str(out)]
    bench.main(argv)
    return grid, out, argv


@pytest.mark.xdist_group("tiny_study")       # one worker builds the study for both tests
def test_transfer_study_on_a_tiny_grid(tiny_study):
    """python experiments/transfer_grid.py on a grid folder: learned runs for each reward, the oracle,
    zero-shot (phase-1 and BC), the reward correlations and the swapping pattern, in its .json/.md;
    rerunning it skips what is finished."""
    import json
    bench = load_experiment("transfer_grid")
    grid, out, argv = tiny_study
    res = json.loads(out.with_suffix(".json").read_text())
    labels = [r["reward"] for r in res["rows"]]
    assert labels == ["gail", "seairl", "oracle (seairl's c and start)"]
    # seairl report's section on the study states the command line the study's own file does (it reads
    # the options from a run.json and its correlation file; it once printed "? episodes" and no options)
    from seairl.analysis.transfer_study import study_info, study_markdown, summarise_study
    run = grid / "seairl-ml5-s0" / "transfer" / res["name"] / "run.json"
    rep = summarise_study(grid, res["name"], ["gail", "seairl"], [0], "seairl", **study_info(run), machine="m")
    own, in_report = out.with_suffix(".md").read_text().splitlines()[2], study_markdown(rep)[2]
    cmd = lambda line: line.split("`")[1].split(" ", 4)[-1]          # the options after the grid's path
    assert cmd(in_report) == cmd(own) and "--eval-episodes 1" in in_report and "? episodes" not in in_report
    assert all(r["seeds"] == 1 for r in res["rows"]) and len(res["zero_shot_bc"]) == 1
    assert all(len(c) == 2 for c in res["curves"].values())         # iterations 0 and 1 (64 steps)
    corr = res["correlation"]["seairl"][0]
    assert set(corr) == {"expert", "zero_shot", "trained", "all"}
    assert corr["expert"]["success"] >= 0.6                  # the scripted experts solve the transfer scenarios
    for k in ("pearson", "spearman"):
        assert -1 <= corr["all"]["step"][k] <= 1
    # the control on the train scenarios: expert, phase-1 and random rollouts, its own table
    ctrl = res["correlation_train"]["seairl"][0]
    assert set(ctrl) == {"expert", "zero_shot", "random", "all"}
    assert ctrl["expert"]["success"] >= 0.6 and ctrl["random"]["success"] <= ctrl["expert"]["success"]
    assert ctrl["all"]["episode_success"]["n"] == 3 * 5
    swap = res["latent_swap"]["0"]
    assert len(swap) == 5 and all(len(p["train"]["c"]) == len(p["train"]["phase"]) > 0 for p in swap)
    md = out.with_suffix(".md").read_text()
    assert "oracle" in md and "swapping pattern" in md and "BC policy, zero-shot" in md
    assert "the same on the **train** scenarios" in md
    # every method's phase-1 policy zero-shot; its own table row where the runs start from scratch
    assert {a: len(z) for a, z in res["zero_shot_phase1"].items()} == {"gail": 1, "seairl": 1}
    from seairl.analysis.transfer_study import study_markdown
    assert "phase-1 policy, zero-shot" not in md
    assert "| gail's phase-1 policy, zero-shot (no transfer) | 1 |" in "\n".join(study_markdown({**res, "init": "scratch"}))
    from seairl.analysis.transfer_study import studies_in
    assert studies_in(grid) == {"study-ppo-phase1-64": {"algos": ["gail", "seairl"], "seeds": [0], "oracle_from": "seairl"}}
    t0 = (grid / "seairl-ml5-s0" / "transfer" / "study-ppo-phase1-64" / "run.json").stat().st_mtime
    bench.main(argv)                                            # resumable: nothing rerun
    import contextlib
    import io
    buf = io.StringIO()                                         # --dry-run: lists what is left, writes nothing
    with contextlib.redirect_stdout(buf):
        bench.main(argv + ["--dry-run"])
    assert buf.getvalue().startswith("nothing to do")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        bench.main([a if a != "64" else "128" for a in argv] + ["--dry-run"])
    assert "seairl-ml5-s0: train transfer/oracle-study-ppo-phase1-128/" in buf.getvalue()
    assert "gail-ml5-s0: train transfer/study-ppo-phase1-128/" in buf.getvalue()
    assert not (grid / "gail-ml5-s0" / "transfer" / "study-ppo-phase1-128").exists()
    assert (grid / "seairl-ml5-s0" / "transfer" / "study-ppo-phase1-64" / "run.json").stat().st_mtime == t0
    # finished runs are reused, and summarised, only under the options they were made with
    for change, says in ((("--eval-episodes", "1", "2"), "eval_episodes 1 (this command: 2)"),
                         (("--eval-every", "1", "3"), "eval_every 1 (this command: 3)"),
                         (("--corr-episodes", "1", "2"), "--corr-episodes 1 (this command: 2)")):
        flag, old, new = change
        i = argv.index(flag)
        for extra in ([], ["--summarise-only"]):
            with pytest.raises(SystemExit, match=re.escape(says)):
                bench.main(argv[:i + 1] + [new] + argv[i + 2:] + extra)
    assert "10 for the zero-shot policies" not in md and "1 for the zero-shot policies" in md
    other = grid.with_name("grid-copy")                 # the same study of another grid never overwrites this one's results
    other.mkdir()
    with pytest.raises(SystemExit, match="holds this study on another grid"):
        bench.main([str(other)] + argv[1:] + ["--summarise-only"])
    # --learned-run: the learned rewards' existing runs (e.g. a grid's transfer phase) are reused and the
    # oracle copies their settings
    from seairl.training.transfer import transfer
    for algo in ("gail", "seairl"):
        transfer(grid / f"{algo}-ml5-s0", steps=128, eval_every=1, eval_episodes=1, progress=False, name="mine")
    out2 = out.with_name("reuse")
    bench.main([str(grid), "--algos", "gail", "seairl", "--seeds", "0", "--learned-run", "mine", "--corr-episodes", "1",
                "--out", str(out2)])
    oracle = json.loads((grid / "seairl-ml5-s0" / "transfer" / "oracle-mine" / "run.json").read_text())
    assert (oracle["steps"], oracle["eval_every"], oracle["eval_episodes"], oracle["reward"]) == (128, 1, 1, "env")
    assert "mine" in studies_in(grid) and "--learned-run mine" in out2.with_suffix(".md").read_text()


@pytest.mark.xdist_group("tiny_study")
def test_transfer_study_passes_sac_set_to_every_run(tiny_study, tmp_path, monkeypatch):
    """--sac-set FIELD=VALUE reaches the learned and the oracle run (their run.json and their SAC config),
    names the study (never the default study's folders) and is in the report's command line; without --out
    the results go to docs/results/transfer_ml5_<study>.{json,md} (one pair per study); bad pairs,
    PPO and --learned-run with it are clear errors."""
    import json
    import shutil
    bench = load_experiment("transfer_grid")
    grid0, _, _ = tiny_study
    grid = tmp_path / "grid"
    for s in ("seairl-ml5-s0", "bc-ml5-s0"):                 # a copy: the other tests count the grid's studies
        shutil.copytree(grid0 / s, grid / s)
    out = tmp_path / "res" / "cql"
    argv = [str(grid), "--learner", "sac", "--algos", "seairl", "--steps", "64", "--seeds", "0", "--eval-every", "1",
            "--eval-episodes", "1", "--corr-episodes", "1", "--sac-set", "sac_cql_weight=2", "--sac-set", "sac_warmup_steps=16",
            "--sac-set", "sac_batch=16", "--out", str(out)]   # updates within 64 steps
    bench.main(argv)
    name = "study-sac-phase1-64-cqlweight2-warmupsteps16-batch16"
    for run in (name, "oracle-" + name):
        info = json.loads((grid / "seairl-ml5-s0" / "transfer" / run / "run.json").read_text())
        assert info["sac_set"] == {"sac_cql_weight": 2.0, "sac_warmup_steps": 16, "sac_batch": 16}, run
        assert info["learner"] == "sac", run
        m = read_table(grid / "seairl-ml5-s0" / "transfer" / run, "metrics")
        assert (m["sac/cql_penalty"].notna()).any(), run              # the conservative term was trained
    assert not (grid / "seairl-ml5-s0" / "transfer" / "study-sac-phase1-64").exists()
    md = out.with_suffix(".md").read_text()
    assert "--sac-set sac_cql_weight=2 --sac-set sac_warmup_steps=16" in md and name in md
    monkeypatch.chdir(tmp_path)
    bench.main([a for a in argv if a not in ("--out", str(out))] + ["--summarise-only"])
    res = json.loads((tmp_path / "docs" / "results" / f"transfer_ml5_{name}.json").read_text())
    assert res["name"] == name and (tmp_path / "docs" / "results" / f"transfer_ml5_{name}.md").is_file()
    for bad, says in ((["--sac-set", "sac_cql_weight=x"], "sac_cql_weight=x"),
                      (["--sac-set", "no_such=1"], "no_such=1"),
                      (["--sac-set", "sac_disc_window=100"], "sac_disc_window=100"),
                      (["--learner", "ppo", "--sac-set", "sac_cql_weight=1"], "--learner ppo"),
                      (["--sac-set", "sac_cql_weight=1", "--learned-run", "x"], "--learned-run")):
        with pytest.raises(SystemExit, match=re.escape(says)):
            bench.main([str(grid), "--learner", "sac", *bad] if "--learner" not in bad else [str(grid), *bad])


@pytest.mark.xdist_group("tiny_study")
def test_transfer_page_shows_the_study(tiny_study, tmp_path):
    """The workbench's Reward transfer page on a study's results: one curve per reward plus the
    oracle, BC zero-shot as a reference line, the correlation table and the swapping pattern — the
    numbers those of the study's own files; on sessions without transfer runs it says how to make them."""
    import json
    import os
    import shutil
    from streamlit.testing.v1 import AppTest
    grid, out, _ = tiny_study
    app = str(Path(__file__).resolve().parent.parent / "workbench" / "app.py")
    bare = tmp_path / "bare"
    shutil.copytree(grid / "gail-ml5-s0", bare / "gail-ml5-s0", ignore=shutil.ignore_patterns("transfer"))
    os.environ["SEAIRL_SESSIONS_DIR"] = str(bare)
    at0 = AppTest.from_file(app, default_timeout=120)
    at0.run(); at0.switch_page("views/transfer.py"); at0.run()
    assert not at0.exception and any("has a transfer run yet" in i.value for i in at0.info)
    res = json.loads(out.with_suffix(".json").read_text())
    os.environ["SEAIRL_SESSIONS_DIR"] = str(grid)
    at = AppTest.from_file(app, default_timeout=120)
    at.run(); at.switch_page("views/transfer.py"); at.run()
    assert not at.exception, [e.value for e in at.exception]
    figs = [json.loads(el.proto.spec) for el in at.get("plotly_chart")]
    curves = {t["name"] for t in figs[0]["data"] if t.get("mode") != "none" and t.get("name")}
    assert {"gail (n=1)", "seairl (n=1)", "oracle (env reward) (n=1)"} <= curves
    assert any("BC zero-shot" in a.get("text", "") for a in figs[0]["layout"].get("annotations", []))
    tab = at.dataframe[0].value
    want = {r["reward"]: r["final"][0] for r in res["rows"]}
    assert tab.set_index("reward").loc["seairl", "final"] == pytest.approx(want["seairl"], abs=1e-3)
    corr = at.dataframe[1].value
    assert set(corr["rollouts"]) == {"expert", "zero_shot", "trained", "all"}
    ctrl = at.dataframe[2].value                                      # the train-scenario control
    assert set(ctrl["rollouts"]) == {"expert", "zero_shot", "random", "all"}
    want = res["correlation_train"]["seairl"][0]["random"]["success"]
    assert ctrl.set_index(["algo", "rollouts"]).loc[("seairl", "random"), "success"] == pytest.approx(want, abs=1e-3)
    assert len(figs) == 2 and len(figs[1]["data"]) > 0              # the swapping pattern


def test_the_train_scenario_harness(ml5_sessions, monkeypatch):
    """--scenarios train: the same run's rollouts and evaluations are on the session's train scenarios,
    not the transfer ones, and its folder says so; SAC's critics learn and π moves from its start."""
    import json

    import seairl.training.transfer as T
    from seairl.core.config import transfer_config
    from seairl.core.sac import SAC
    session = ml5_sessions["seairl"]
    models, cfg, _ = load_models(session)
    start = T.start_policy(models, transfer_config(cfg, "sac", "phase1"), "phase1", squash=True).state_dict()
    monkeypatch.setattr(SAC, "ready", property(lambda self: len(self.buffer) >= 64))
    from seairl.envs.base import Suite
    made = []
    real_vec = Suite.make_vec

    def spy_vec(self, n, scenarios=None, seed=0, transfer=False, **kw):
        made.append(set(self.resolve_scenarios(scenarios, transfer)))
        return real_vec(self, n, scenarios, seed=seed, transfer=transfer, **kw)
    monkeypatch.setattr(Suite, "make_vec", spy_vec)
    train = set(get_suite("ml5").resolve_scenarios(cfg.scenarios or None))
    out = T.transfer(session, steps=128, init="phase1", seed=0, eval_every=1, progress=False, learner="sac",
                     reward="env", scenarios="train")
    name = "oracle-sac-phase1-train"
    assert Path(out["out"]).name == name
    run = json.loads((session / "transfer" / name / "run.json").read_text())
    assert run["scenarios"] == "train"
    ev = read_table(session / "transfer" / name, "evals")
    assert set(ev["scenario"]) == train and not train & set(get_suite("ml5").transfer_scenarios)
    assert made[-1] == train                                           # the training rollouts' scenarios
    m = read_table(session / "transfer" / name, "metrics")
    assert (m.loc[m.iteration >= 2, "losses/value"] > 0).all()          # the critics learned once the buffer was ready
    pol = torch.load(session / "transfer" / name / "policy.pt", weights_only=True)["policy"]
    assert not all(torch.equal(pol[k], start[k]) for k in start)       # π moved


def test_sac_set_reaches_the_transfer_run(ml5_sessions, monkeypatch):
    """--sac-set FIELD=VALUE sets SAC's config fields for the run (in the folder name and run.json); the
    frozen reward's π stays the session's (the run's π has its own module table); bad pairs are refused
    naming --sac-set before any folder is made."""
    import json

    import seairl.training.transfer as T
    from seairl.core.config import ConfigError
    from seairl.core.sac import SAC
    session = ml5_sessions["seairl"]
    monkeypatch.setattr(SAC, "ready", property(lambda self: len(self.buffer) >= 64))
    seen = []
    real_update = SAC.update

    def spy_update(self, *a, **kw):
        seen.append(self.cfg.sac_tau)
        return real_update(self, *a, **kw)
    monkeypatch.setattr(SAC, "update", spy_update)
    captured = []
    real_from = T.Reward.from_checkpoint

    def spy_from(*a, **kw):
        captured.append(real_from(*a, **kw))
        return captured[-1]
    monkeypatch.setattr(T.Reward, "from_checkpoint", staticmethod(spy_from))
    out = T.transfer(session, steps=128, init="scratch", seed=0, eval_every=1, progress=False, learner="sac",
                     reward="env", sac_set=("sac_tau=0.05",))
    name = "oracle-sac-scratch-tau0.05"
    assert Path(out["out"]).name == name
    models, _, _ = load_models(session)
    assert seen and all(tau == 0.05 for tau in seen)
    for k, v in models.policy.state_dict().items():                       # the frozen reward's π: the session's
        torch.testing.assert_close(captured[0].models.policy.state_dict()[k], v)
    run = json.loads((session / "transfer" / name / "run.json").read_text())
    assert run["sac_set"] == {"sac_tau": 0.05}
    for kw, opt in ((dict(learner="ppo", sac_set=("sac_tau=0.1",)), "--sac-set"),
                    (dict(learner="sac", sac_set=("tau=0.1",)), "--sac-set"),
                    (dict(learner="sac", sac_set=("sac_tau=fast",)), "--sac-set"),
                    (dict(learner="sac", sac_set=("sac_tau=2",)), "--sac-set 'sac_tau=2'"),
                    (dict(learner="sac", sac_set=("disc_lr=0.1",)), "--sac-set")):
        with pytest.raises(ConfigError, match=opt):
            T.transfer(session, steps=64, progress=False, name="never", **kw)
    assert not (session / "transfer" / "never").exists()
