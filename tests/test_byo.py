"""Bring your own (issue 16): Minari datasets both ways, any Gymnasium task as a suite, SB3 experts.

Everything runs in-process through ``seairl.cli.main`` (the real command line, without a
subprocess's start-up) on real data: Meta-World's scripted experts, a SAC checkpoint the test
trains itself (300 steps: the point is the wiring, not the expert), local Minari datasets in a
temporary MINARI_DATASETS_PATH. Nothing is downloaded.
"""
import json
import os

import numpy as np
import pandas as pd
import pytest

from seairl.run.cli import main
from seairl.data.demos import ARRAY_KEYS, NO_GROUND_TRUTH, load_any, load_demos

TINY = ["--steps", "128", "--num-envs", "2", "--rollout-steps", "32", "--minibatch-size", "32", "--ppo-epochs", "2",
        "--disc-updates", "2", "--inverse-model-updates", "2", "--pretrain-max-steps", "3", "--bc-iters", "3", "--eval-episodes", "1",
        "--eval-every", "1", "--checkpoint-every", "1"]
MT10_SCN = ["--scenario", "reach-v3", "push-v3"]
# columns that measure time, not learning
CLOCK = ("wall_time", "charts/sps", "charts/env_sps", "time/")


@pytest.fixture(scope="module")
def minari_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    mp = pytest.MonkeyPatch()
    mp.setenv("MINARI_DATASETS_PATH", str(root))
    yield root
    mp.undo()


def cli_error(argv, capsys) -> str:
    """Run the CLI expecting a clean error (exit status 2, no traceback); return its message."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    return capsys.readouterr().err


def _learning_columns(df: pd.DataFrame) -> pd.DataFrame:
    return df[[c for c in df.columns if not any(c == k or c.startswith(k) for k in CLOCK)]]


# ---------------------------------------------------------------------------------------------- Minari round trip
def test_minari_round_trip_trains_the_same_session(minari_root, tmp_path):
    npz = tmp_path / "mt10.npz"
    main(["demos", "--suite", "mt10", "--episodes-per-scenario", "2", *MT10_SCN, "--out", str(npz)])
    main(["demos", "--suite", "mt10", "--episodes-per-scenario", "2", *MT10_SCN, "--out", "minari:seairl/mt10-v0"])
    ds = minari_root / "seairl" / "mt10-v0"
    assert (ds / "data" / "main_data.hdf5").exists()
    assert not [p for p in minari_root.iterdir() if p.name.startswith(".")]        # no staging folder left

    # what Minari itself reads: T + 1 observations, phases and scenario in the infos
    import minari
    mds = minari.load_dataset("seairl/mt10-v0")
    ep = next(mds.iterate_episodes())
    assert len(ep.observations) == len(ep.actions) + 1 and mds.total_episodes == 4
    assert set(ep.infos) >= {"true_phase", "scenario", "success"}

    # the dataset converts back to exactly the .npz
    back = tmp_path / "back.npz"
    main(["demos", "--import", "minari:seairl/mt10-v0", "--out", str(back)])
    a, b = load_demos(npz, suite="mt10"), load_demos(back, suite="mt10")
    for k in ARRAY_KEYS:
        assert getattr(a, k).dtype == getattr(b, k).dtype and np.array_equal(getattr(a, k), getattr(b, k)), k
    assert b.meta["phase_names"] == a.meta["phase_names"] and b.has_true_phases

    # and trains the same session: same seed, same metrics
    sessions = tmp_path / "sessions"
    for name, demos in (("from-npz", str(npz)), ("from-minari", "minari:seairl/mt10-v0")):
        main(["train", "--algo", "seairl", "--suite", "mt10", "--scenarios", "reach-v3", "push-v3", *TINY,
              "--demos", demos, "--sessions-dir", str(sessions), "--session", name])
    for table in ("metrics", "evals"):
        x = _learning_columns(pd.read_parquet(sessions / "from-npz" / f"{table}.parquet"))
        y = _learning_columns(pd.read_parquet(sessions / "from-minari" / f"{table}.parquet"))
        assert len(x) == 3 if table == "metrics" else len(x) == 6
        assert table == "evals" or {"losses/discriminator", "losses/policy", "reward/r_hat_mean"} <= set(x.columns)
        pd.testing.assert_frame_equal(x, y, check_exact=False, rtol=1e-6, atol=1e-9)
    assert json.loads((sessions / "from-minari" / "config.json").read_text())["demos"] == "minari:seairl/mt10-v0"


# ---------------------------------------------------------------------------------------------- gym: + SB3
@pytest.fixture(scope="module")
def sb3_models(tmp_path_factory):
    """A SAC checkpoint on HalfCheetah-v5 (300 steps) and a PPO one on InvertedPendulum-v5 (64 steps)."""
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC

    d = tmp_path_factory.mktemp("sb3")
    sac = SAC("MlpPolicy", gym.make("HalfCheetah-v5"), learning_starts=100, batch_size=64, buffer_size=10_000,
              policy_kwargs=dict(net_arch=[32, 32]), seed=0, device="cpu")
    sac.learn(300)
    sac.save(d / "cheetah_sac.zip")
    ppo = PPO("MlpPolicy", gym.make("InvertedPendulum-v5"), n_steps=64, batch_size=32, n_epochs=1, seed=0,
              device="cpu", policy_kwargs=dict(net_arch=[16]))
    ppo.learn(64)
    ppo.save(d / "pendulum_ppo.zip")
    return {"sac": d / "cheetah_sac.zip", "ppo": d / "pendulum_ppo.zip"}


@pytest.fixture(scope="module")
def cheetah_session(minari_root, sb3_models, tmp_path_factory):
    """A short SEAIRL session on gym:HalfCheetah-v5 from SB3 demonstrations kept as a Minari dataset."""
    root = tmp_path_factory.mktemp("byo_sessions")
    main(["demos", "--suite", "gym:HalfCheetah-v5", "--from-sb3", str(sb3_models["sac"]), "--episodes", "2",
          "--out", "minari:seairl/halfcheetah-sb3-v0"])
    old = os.environ.get("SEAIRL_RERUN")
    os.environ["SEAIRL_RERUN"] = "on"           # the recording draws the cheetah through its MuJoCo model
    try:
        main(["train", "--algo", "seairl", "--suite", "gym:HalfCheetah-v5", *TINY, "--demos",
              "minari:seairl/halfcheetah-sb3-v0", "--sessions-dir", str(root)])
    finally:
        os.environ["SEAIRL_RERUN"] = old or "off"
    return root / "seairl-gym-HalfCheetah-v5-s0"          # the default name, made file-safe


def test_sb3_demos_and_gym_suite(cheetah_session, sb3_models, tmp_path):
    from seairl.envs import get_suite
    from seairl.io.sessions import read_config, read_table

    s = get_suite("gym:HalfCheetah-v5")
    assert s.metric == "return" and s.episode_length == 1000 and s.scenarios == ("HalfCheetah-v5",)
    d = load_any("minari:seairl/halfcheetah-sb3-v0")
    assert d.suite == "gym:HalfCheetah-v5" and d.num_episodes == 2 and len(d) == 2000
    assert not d.has_true_phases and (d.true_phase == -1).all()
    assert d.obs.shape[1] == 17 and d.action.shape[1] == 6 and np.abs(d.action).max() <= 1
    assert "stable-baselines3 SAC" in d.meta["expert"]
    # deterministic by default: the same checkpoint gives the same demonstrations
    out = tmp_path / "again.npz"
    main(["demos", "--suite", "gym:HalfCheetah-v5", "--from-sb3", str(sb3_models["sac"]), "--episodes", "2",
          "--out", str(out)])
    again = load_demos(out, suite="gym:HalfCheetah-v5")
    assert np.array_equal(again.action, d.action) and np.array_equal(again.obs, d.obs)

    cfg = read_config(cheetah_session)
    assert cfg.suite == "gym:HalfCheetah-v5"
    m = read_table(cheetah_session, "metrics")
    assert list(m["iteration"]) == [0, 1, 2] and np.isfinite(m["eval/mean_return"]).all()
    assert (cheetah_session / "recording.rrd").stat().st_size > 0
    from seairl.training.evaluation import policy_movement          # re-reads the session's minari:<id> demonstrations
    assert np.isfinite(policy_movement(cheetah_session))
    import shutil                                          # and so does --resume
    copy = tmp_path / "sessions" / "resumed"
    shutil.copytree(cheetah_session, copy)
    main(["train", "--resume", str(copy), "--steps", "192"])
    assert list(read_table(copy, "metrics")["iteration"]) == [0, 1, 2, 3]


def test_gym_early_termination_uses_the_absorbing_state(sb3_models, tmp_path):
    """InvertedPendulum falls (terminated): demonstrations keep it, training models it as Hopper's."""
    from seairl.training.trainer import Trainer
    from conftest import tiny_config

    out = tmp_path / "pend.npz"
    main(["demos", "--suite", "gym:InvertedPendulum-v5", "--from-sb3", str(sb3_models["ppo"]), "--algo", "ppo",
          "--episodes", "6", "--out", str(out)])
    d = load_demos(out)
    assert d.terminated.sum() == 6          # a 64-step PPO falls in every episode
    tr = Trainer(tiny_config("gail", "gym:InvertedPendulum-v5", tmp_path, tmp_path / "s", demos=str(out), session="pend"),
                 progress=False)
    assert tr.cfg.absorbing and tr.suite.early_termination
    tr.pretrain()
    assert float(tr.expert.s_next[:, -1].sum()) == 6.0          # the absorbing flag on each terminal s'


def test_sb3_demos_with_drop_falls_try_the_next_seed(sb3_models, tmp_path, capsys):
    """--from-sb3 --drop-falls collects until N episodes did not fall, as the built-in expert does (it used to drop
    them after collecting N, leaving fewer than asked); an expert that always falls is an error naming the
    checkpoint and the count, and no file is written."""
    from seairl.data.sb3 import collect_sb3_demos

    out = tmp_path / "pend.npz"
    err = cli_error(["demos", "--suite", "gym:InvertedPendulum-v5", "--from-sb3", str(sb3_models["ppo"]), "--algo", "ppo",
                     "--episodes", "2", "--drop-falls", "--out", str(out)], capsys)
    assert "pendulum_ppo.zip fell in 999 of 999 episodes of InvertedPendulum-v5 (--drop-falls)" in err
    assert not out.exists()
    d = collect_sb3_demos("gym:InvertedPendulum-v5", sb3_models["ppo"], 2, algo="ppo", progress=False)
    assert d.num_episodes == 2 and d.meta["drop_falls"] is False and d.meta["discarded_episodes"] == {"InvertedPendulum-v5": 0}


def test_viewer_draws_a_gym_task(cheetah_session, tmp_path):
    from seairl.analysis.viewer import Viewer

    v = Viewer(cheetah_session, port=0)
    try:
        assert v.view.scene is not None and v.rollout.model.nbody == 8      # HalfCheetah's own MuJoCo model
        assert len(v.rollout.c) == 1000 and np.ptp(v.rollout.ee[:, 0]) > 0  # the torso moves
        v.set_frame(500)
    finally:
        v.stop()


# ---------------------------------------------------------------------------------------------- workbench
PAGES = ["sessions", "success", "reward", "clusters", "timeline", "compare"]


def test_every_workbench_page_renders_the_gym_session(cheetah_session):
    from test_workbench import figures, run_page

    root = cheetah_session.parent
    at = {p: run_page(p, root, timeout=180) for p in PAGES}
    for p, a in at.items():
        assert not a.exception and not a.error, p
    assert any(t["name"] == "seairl (n=1)" for f in figures(at["sessions"]) for t in f["data"])
    bars = [t for f in figures(at["success"]) for t in f["data"] if t["type"] == "bar"]
    assert bars and set(bars[0]["x"]) == {"HalfCheetah-v5"}
    assert "return" in figures(at["success"])[0]["layout"]["title"]["text"]
    assert len(figures(at["reward"])) == 2
    clusters = at["clusters"]
    figs = figures(clusters)
    assert len(figs) == 3 and NO_GROUND_TRUTH in figs[2]["layout"]["title"]["text"]
    assert any(NO_GROUND_TRUTH in i.value for i in clusters.info)
    assert "NMI(c, phase)" not in [m.label for m in clusters.metric]       # no number where there is no truth
    tl = figures(at["timeline"])[0]
    assert sum(len(t["x"]) if isinstance(t["x"], list) else 1 for t in tl["data"] if t["name"].startswith("c=")) > 0
    assert len(figures(at["compare"])) == 4
    assert any("Return per scenario" in h.value for h in at["compare"].subheader)


def test_phase_agreement_and_report_without_ground_truth(cheetah_session):
    from seairl.analysis.figures import phase_agreement
    from seairl.analysis.report import agreement_table

    md, ag = agreement_table(pd.DataFrame([{"algo": "seairl", "suite": "gym:HalfCheetah-v5", "seed": 0,
                                            "path": str(cheetah_session)}]))
    row = next(line for line in md.splitlines() if "gym:HalfCheetah-v5" in line)
    assert row.count(NO_GROUND_TRUTH) == 3 and not ag["has_ground_truth"].any()

    c = np.array([0, 1, 1, 2, 0, 1])
    none = phase_agreement(c, np.full(6, -1), np.zeros(6, int))
    assert not none["has_ground_truth"] and np.isnan(none["nmi_phase"])
    part = phase_agreement(c, np.array([0, 1, 1, 2, -1, -1]), np.zeros(6, int))    # scored on the known rows
    assert part["has_ground_truth"] and part["nmi_phase"] == pytest.approx(1.0)


def test_npz_without_true_phase_reads_as_unknown(tmp_path):
    from seairl.data.demos import collect_demos

    d = collect_demos("mt10", 1, scenarios=("reach-v3",), progress=False)
    arrays = {k: v for k, v in d.arrays().items() if k != "true_phase"}
    meta = dict(d.meta, format="seairl-demos", version=1)
    p = tmp_path / "nophase.npz"
    np.savez(p, meta=np.array(json.dumps(meta)), **arrays)
    back = load_demos(p, suite="mt10")
    assert (back.true_phase == -1).all() and back.true_phase.dtype == np.int16 and not back.has_true_phases


# ---------------------------------------------------------------------------------------------- bad input
def _write_minari(dataset_id, obs_space, act_space, episodes):
    import minari
    from minari.data_collector import EpisodeBuffer
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        minari.create_dataset_from_buffers(dataset_id, [EpisodeBuffer(id=i, **ep) for i, ep in enumerate(episodes)],
                                           observation_space=obs_space, action_space=act_space,
                                           data_format="hdf5", jpeg_encoding=False)


def _episode(T, obs_shape, act, obs_dtype=np.float32, final=True):
    rng = np.random.default_rng(0)
    n = T + 1 if final else T
    obs = rng.integers(0, 255, (n, *obs_shape)).astype(obs_dtype) if obs_dtype == np.uint8 else \
        rng.normal(size=(n, *obs_shape)).astype(obs_dtype)
    return dict(observations=obs, actions=act, rewards=np.zeros(T), terminations=np.zeros(T, bool),
                truncations=np.r_[np.zeros(T - 1, bool), True])


@pytest.mark.parametrize("case, field", [("discrete", "action_space"), ("image", "observation_space"),
                                         ("nofinal", "observations"), ("mismatch", "observation_space"),
                                         ("bounds", "action_space")])
def test_bad_minari_datasets_are_refused_naming_the_field(case, field, minari_root, tmp_path, capsys):
    import gymnasium as gym

    T = 5
    box17 = gym.spaces.Box(-np.inf, np.inf, (17,), np.float32)
    act6 = gym.spaces.Box(-1, 1, (6,), np.float32)
    a6 = np.zeros((T, 6), np.float32)
    spec = {"discrete": (box17, gym.spaces.Discrete(3), [_episode(T, (17,), np.zeros(T, np.int64))]),
            "image": (gym.spaces.Box(0, 255, (8, 8, 3), np.uint8), act6, [_episode(T, (8, 8, 3), a6, np.uint8)]),
            "nofinal": (box17, act6, [_episode(T, (17,), a6, final=False)]),
            "mismatch": (gym.spaces.Box(-np.inf, np.inf, (5,), np.float32), act6, [_episode(T, (5,), a6)]),
            "bounds": (box17, gym.spaces.Box(-2, 2, (6,), np.float32), [_episode(T, (17,), a6)])}[case]
    ds = f"bad/{case}-v0"
    _write_minari(ds, *spec)
    out = tmp_path / "out.npz"
    err = cli_error(["demos", "--import", f"minari:{ds}", "--suite", "gym:HalfCheetah-v5", "--out", str(out)], capsys)
    assert f"Minari dataset '{ds}'" in err and field in err, err
    assert {"discrete": "discrete", "image": "image", "nofinal": "final observation is missing",
            "mismatch": "shape (5,)", "bounds": "bounds"}[case] in err, err
    assert not out.exists()
    sessions = tmp_path / "sessions"
    err = cli_error(["train", "--algo", "gail", "--suite", "gym:HalfCheetah-v5", *TINY, "--demos", f"minari:{ds}",
                     "--sessions-dir", str(sessions), "--session", "never"], capsys)
    assert f"Minari dataset '{ds}'" in err and field in err
    assert not (sessions / "never").exists()


def test_a_foreign_minari_dataset_with_matching_spaces(minari_root, tmp_path, capsys):
    """A dataset another tool wrote (no seairl metadata, no infos): read with --suite, no ground truth."""
    import gymnasium as gym

    eps = [_episode(T, (17,), np.full((T, 6), 0.5, np.float32)) for T in (4, 7)]
    eps[0]["terminations"][-1], eps[0]["truncations"][-1] = True, False
    _write_minari("other/cheetah-v0", gym.spaces.Box(-np.inf, np.inf, (17,), np.float64),
                  gym.spaces.Box(-1, 1, (6,), np.float32), eps)
    err = cli_error(["demos", "--import", "minari:other/cheetah-v0", "--out", str(tmp_path / "x.npz")], capsys)
    assert "names no suite: pass --suite" in err
    out = tmp_path / "cheetah.npz"
    main(["demos", "--import", "minari:other/cheetah-v0", "--suite", "gym:HalfCheetah-v5", "--out", str(out)])
    d = load_demos(out, suite="gym:HalfCheetah-v5")
    assert len(d) == 11 and d.num_episodes == 2 and not d.has_true_phases and (d.scenario == 0).all()
    assert d.terminated.tolist() == [False] * 3 + [True] + [False] * 7 and d.truncated[-1]
    np.testing.assert_array_equal(d.next_obs[:3], d.obs[1:4])
    assert d.meta["source"] == "minari:other/cheetah-v0"


def test_a_gym_task_without_mujoco(tmp_path, capsys):
    """gym:Pendulum-v1 trains and evaluates (no poses to record); the viewer says there is no scene."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from seairl.io.sessions import load_rollouts, list_rollouts
    from seairl.analysis.viewer import ViewerError, Viewer

    PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu",
        policy_kwargs=dict(net_arch=[16])).save(tmp_path / "pend.zip")
    main(["demos", "--suite", "gym:Pendulum-v1", "--from-sb3", str(tmp_path / "pend.zip"), "--episodes", "2",
          "--out", str(tmp_path / "pend.npz")])
    main(["train", "--algo", "gail", "--suite", "gym:Pendulum-v1", *TINY, "--demos", str(tmp_path / "pend.npz"),
          "--sessions-dir", str(tmp_path / "s"), "--session", "pend"])
    sess = tmp_path / "s" / "pend"
    roll = load_rollouts(sess, list_rollouts(sess)[-1])["Pendulum-v1"]
    assert len(roll["c"]) == 200
    with pytest.raises(ViewerError, match="no MuJoCo model"):
        Viewer(sess, port=0)


def test_missing_and_existing_minari_ids(minari_root, tmp_path, capsys):
    err = cli_error(["demos", "--import", "minari:nobody/nothing-v0", "--suite", "hopper", "--out",
                     str(tmp_path / "x.npz")], capsys)
    assert "'nobody/nothing-v0' is not on this machine" in err and "never downloads" in err
    _write_minari("bad/exists-v0", __import__("gymnasium").spaces.Box(-1, 1, (11,), np.float32),
                  __import__("gymnasium").spaces.Box(-1, 1, (3,), np.float32),
                  [_episode(3, (11,), np.zeros((3, 3), np.float32))])
    err = cli_error(["demos", "--suite", "hopper", "--episodes", "1", "--out", "minari:bad/exists-v0"], capsys)
    assert "already exists" in err


def test_sb3_checkpoint_of_another_task_is_refused(sb3_models, tmp_path, capsys):
    out = tmp_path / "x.npz"
    err = cli_error(["demos", "--suite", "gym:HalfCheetah-v5", "--from-sb3", str(sb3_models["ppo"]), "--episodes",
                     "1", "--out", str(out)], capsys)
    assert "pendulum_ppo.zip" in err and "observation space" in err and "does not match" in err
    assert not out.exists()
    err = cli_error(["demos", "--suite", "gym:HalfCheetah-v5", "--from-sb3", str(tmp_path / "none.zip"),
                     "--out", str(out)], capsys)
    assert "does not exist" in err


def test_goal_dict_tasks_are_flattened():
    """gymnasium-robotics' goal dicts: observation | achieved_goal | desired_goal, as the fetch suite."""
    from seairl.envs import get_suite

    s = get_suite("gym:FetchReach-v4")
    env = s.make_env()
    obs, info = env.reset(seed=0)
    assert s.episode_length == 50 and obs.shape == (10 + 3 + 3,) and obs.dtype == np.float32
    raw = env.unwrapped._get_obs()
    np.testing.assert_allclose(obs[-3:], raw["desired_goal"], rtol=1e-6)
    assert "success" in env.step(env.action_space.sample())[4]


def test_unknown_or_discrete_gym_ids(tmp_path, capsys):
    hint = "gymnasium.pprint_registry()"
    err = cli_error(["train", "--algo", "gail", "--suite", "gym:NoSuchTask-v0", "--sessions-dir", str(tmp_path)],
                    capsys)
    assert "'NoSuchTask-v0' is not a registered Gymnasium id" in err and hint in err
    err = cli_error(["demos", "--suite", "gym:HalfCheetah-v99", "--out", str(tmp_path / "x.npz")], capsys)
    assert hint in err
    err = cli_error(["train", "--algo", "gail", "--suite", "gym:CartPole-v1", "--sessions-dir", str(tmp_path)], capsys)
    assert "Discrete(2)" in err and "continuous-control" in err
    err = cli_error(["train", "--algo", "gail", "--suite", "atari", "--sessions-dir", str(tmp_path)], capsys)
    assert "--suite 'atari' is unknown" in err and "gym:<EnvId>" in err
    # a gym suite has no built-in expert: the error says how to bring demonstrations
    err = cli_error(["train", "--algo", "gail", "--suite", "gym:Swimmer-v5", "--sessions-dir", str(tmp_path)], capsys)
    assert "--from-sb3" in err and not list(tmp_path.iterdir())
    err = cli_error(["experts", "--suite", "gym:Swimmer-v5", "--episodes", "1"], capsys)
    assert "no built-in expert" in err
