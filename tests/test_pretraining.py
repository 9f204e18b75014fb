"""The pretraining step shared by every preset (seairl/core/pretraining.py, issue 12)."""
import copy
import json

import numpy as np
import pytest
import torch

from seairl.core.config import TrainConfig
from seairl.core.models import Models
from seairl.core.networks import GaussianPolicy, Posterior
from seairl.core.pretraining import closed_pass, pretrain_policy, profile_nll, split_episodes
from seairl.core.posterior import pad_episodes
from seairl.training.trainer import Trainer

from conftest import load_experiment, tiny_config


def _episodes(n_eps=6, T=12, d=5, signal=True, seed=0):
    g = torch.Generator().manual_seed(seed)
    feats = torch.randn(n_eps * T, d, generator=g)
    noise = torch.randn(n_eps * T, 2, generator=g)
    acts = (feats[:, :2] * 0.8 + 0.1 * noise) if signal else noise
    slices = [slice(i * T, (i + 1) * T) for i in range(n_eps)]
    return feats, acts, slices, np.zeros(n_eps, dtype=int)


def test_split_episodes_holds_out_per_scenario():
    scen = np.array([0] * 10 + [1] * 3 + [2])
    tr, va = split_episodes(scen, 0.1, seed=0)
    assert set(tr) | set(va) == set(range(14)) and not set(tr) & set(va)
    assert sorted(scen[va].tolist()) == [0, 1]          # 1 of 10, 1 of 3, none of a single episode
    assert list(split_episodes(scen, 0.1, seed=0)[1]) == list(va)


def test_early_stopping_stops_on_heldout_likelihood_and_keeps_the_best_state():
    """Pure-noise actions: a wide net can only overfit, so the held-out −log π rises and
    patience must end the fit long before max_steps, restoring the best measured state."""
    torch.manual_seed(0)
    feats, acts, slices, scen = _episodes(n_eps=10, T=8, signal=False)
    pol = GaussianPolicy(5, 0, 2, (128, 128), 0.0)
    out = pretrain_policy(pol, None, feats, acts, slices, scen, lr=1e-2, window=4, batch_windows=16,
                          max_steps=20_000, eval_every=10, patience=3, heldout=0.2, progress=False)
    h = [r["pretrain/heldout_neg_log_pi"] for r in out["history"]]
    assert out["stopped"] == "patience" and out["steps"] < 2_000, out["steps"]
    assert out["best_step"] == out["history"][int(np.argmin(h))]["pretrain/step"]
    assert min(h) < h[-1]                                 # it did get worse after the best
    # the kept state is the best one: its held-out −log π (std profiled out) is the minimum
    S, A, M = pad_episodes(feats, acts, slices)
    va = split_episodes(scen, 0.2, 0)[1]
    _, mu, _, _, _ = closed_pass(None, pol, S[va], A[va], M[va], "policy")
    assert profile_nll(A[va], mu, M[va]) == pytest.approx(min(h), abs=1e-4)
    assert out["heldout_neg_log_pi"] == pytest.approx(min(h), abs=1e-4)


def test_min_steps_delays_stopping_and_the_best_state():
    """The same overfitting case with min_steps: no stop and no kept state before min_steps,
    although held-out −log π was lowest earlier (the fit above stops after a few hundred steps)."""
    torch.manual_seed(0)
    feats, acts, slices, scen = _episodes(n_eps=10, T=8, signal=False)
    pol = GaussianPolicy(5, 0, 2, (128, 128), 0.0)
    out = pretrain_policy(pol, None, feats, acts, slices, scen, lr=1e-2, window=4, batch_windows=16,
                          max_steps=20_000, min_steps=1_000, eval_every=10, patience=3, heldout=0.2,
                          progress=False)
    h = {r["pretrain/step"]: r["pretrain/heldout_neg_log_pi"] for r in out["history"]}
    assert min(h, key=h.get) < 1_000                      # the raw best came early ...
    assert out["best_step"] >= 1_000 and out["steps"] >= 1_000 + 3 * 10   # ... and was not used
    assert out["best_step"] == min((k for k in h if k >= 1_000), key=h.get)


def test_vae_fit_learns_and_sets_log_std_from_heldout_residuals():
    torch.manual_seed(0)
    feats, acts, slices, scen = _episodes(n_eps=8, T=10)
    pol, q = GaussianPolicy(5, 3, 2, (32, 32), -0.5), Posterior(5, 2, 3, (32, 32))
    S, A, M = pad_episodes(feats, acts, slices)
    va = split_episodes(scen, 0.25, 0)[1]
    _, mu0, _, _, _ = closed_pass(q, pol, S[va], A[va], M[va], "policy")
    before = profile_nll(A[va], mu0, M[va])
    pretrain_policy(pol, q, feats, acts, slices, scen, max_steps=300, eval_every=50, heldout=0.25,
                          temp_steps=100, progress=False)
    _, mu, _, _, _ = closed_pass(q, pol, S[va], A[va], M[va], "policy")
    assert profile_nll(A[va], mu, M[va]) < before - 1.0
    ml = 0.5 * (((A[va] - mu) ** 2).mean((0, 1))).log()
    assert torch.allclose(pol.log_std.detach(), ml, atol=1e-4)
    with pytest.raises(ValueError, match="prev_action"):
        pretrain_policy(pol, q, feats, acts, slices, scen, max_steps=1, prev_action="nope", progress=False)


@pytest.mark.parametrize("p", [0.0, 0.5, 1.0])
def test_vae_state_dropout_zeroes_the_decoders_state_only(p):
    """``vae_state_dropout`` p: in the VAE's windows the decoder π(a|s,c) sees the state zeroed on a share p of its
    rows (all with p = 1, none with p = 0), its c always; Q reads the state unchanged."""
    feats, acts, slices, scen = _episodes(n_eps=8, T=10)
    pol, q = GaussianPolicy(5, 3, 2, (16,), -0.5), Posterior(5, 2, 3, (16,))
    dec_in, q_in = [], []
    real_dec, real_q = pol.mean_net.forward, q.forward
    pol.mean_net.forward = lambda x: (dec_in.append(x.detach().clone()), real_dec(x))[1]
    q.forward = lambda s, *a: (q_in.append(s.detach().clone()), real_q(s, *a))[1]
    pretrain_policy(pol, q, feats, acts, slices, scen, max_steps=20, eval_every=1000, batch_windows=64,
                    heldout=0.25, state_dropout=p, progress=False)
    train_dec = [x for x in dec_in if x.dim() == 2 and len(x) == 64]      # the windows' rows (not the closed pass)
    zeroed = torch.cat([(x[:, :5] == 0).all(-1) for x in train_dec]).float().mean()
    assert abs(float(zeroed) - p) < 0.06, float(zeroed)
    assert all(x[:, 5:].sum(-1).eq(1).all() for x in train_dec)           # c (one-hot) always there
    assert not any((x == 0).all(-1).any() for x in q_in if len(x) == 64)  # Q's states untouched


def _fresh_policy_state(cfg, tr):
    torch.manual_seed(cfg.seed)
    return Models(tr.obs_dim, tr.act_dim, cfg).policy.state_dict()


@pytest.mark.parametrize("algo", ["gail", "seairl"])
def test_init_pretrained_starts_from_the_fit_and_scratch_keeps_the_random_init(algo, demo_dir, tmp_path):
    fits = {}
    for init in ("pretrained", "scratch"):
        cfg = tiny_config(algo, "ml5", demo_dir, tmp_path, init=init, pretrain_max_steps=60, bc_iters=60,
                          pretrain_eval_every=20, vae_temp_steps=20, session=f"{algo}-{init}")
        tr = Trainer(cfg, progress=False)
        fresh = _fresh_policy_state(cfg, tr)
        q0 = {k: v.clone() for k, v in tr.models.posterior.state_dict().items()} if tr.models.posterior else None
        tr.pretrain()
        pol = tr.models.policy.state_dict()
        same = all(torch.equal(v, pol[k]) for k, v in fresh.items())
        if init == "scratch":
            assert same, "init=scratch must leave π at its random initialisation"
            assert torch.allclose(pol["log_std"], torch.full_like(pol["log_std"], cfg.init_log_std))
        else:
            assert not same
            # the log-std comes from the fit (held-out residuals), not the config's init_log_std
            assert not torch.allclose(pol["log_std"], torch.full_like(pol["log_std"], cfg.init_log_std))
            assert tr.pretrain_summary["steps"] == 60 and tr.pretrain_summary["heldout_episodes"] >= 1
        if q0 is not None:      # Q is pretrained (and frozen) either way
            q = tr.models.posterior.state_dict()
            assert not all(torch.equal(v, q[k]) for k, v in q0.items())
            assert not any(p.requires_grad for p in tr.models.posterior.parameters())
        # a pretrained π explains the demonstrations far better than the random one
        m, d = tr.models, tr.demos
        f = m.norm.features(torch.as_tensor(d.obs)); a = torch.as_tensor(d.action)
        with torch.no_grad():
            fits[init] = float(m.policy.log_prob(a, f, m.one_hot(tr.expert.c)).mean())
    assert fits["pretrained"] > fits["scratch"] + 1.0, fits


def test_presets_that_share_networks_share_their_start(demo_dir, tmp_path):
    """GAIL/EAIRL and DIGAIL/SEAIRL get the same start from the same seed (experiments/pretrain.py
    measures one of each pair)."""
    starts = {}
    for algo in ("gail", "eairl", "digail", "seairl"):
        cfg = tiny_config(algo, "ml5", demo_dir, tmp_path, pretrain_max_steps=20, pretrain_eval_every=10,
                          session=f"share-{algo}")
        tr = Trainer(cfg, progress=False)
        tr.pretrain()
        starts[algo] = tr.models.policy.state_dict()
    for a, b in (("gail", "eairl"), ("digail", "seairl")):
        assert all(torch.equal(v, starts[b][k]) for k, v in starts[a].items()), (a, b)


def test_old_config_fields_are_mapped():
    """Pre-issue-12 configs: bc_init / vae_iters / vae_lr are dropped; where π started is read from
    what that code did (the VAE decoder with a posterior and bc_init, a BC fit only with bc_iters > 0)."""
    d = {"algo": "seairl", "bc_init": True, "vae_iters": 400, "vae_lr": 1e-3, "hidden": [64, 64]}
    cfg = TrainConfig.from_dict(d)
    assert cfg.hidden == (64, 64) and cfg.init == "pretrained"
    assert TrainConfig.from_dict({**d, "bc_init": False}).init == "scratch"
    gail = {"algo": "gail", "reward_form": "gail", "latent_dim": 0, "use_posterior": False,
            "use_empowerment": False, "bc_init": True}
    assert TrainConfig.from_dict(gail).init == "scratch"            # bc_init was ignored without Q
    assert TrainConfig.from_dict({**gail, "bc_iters": 500}).init == "pretrained"
    assert TrainConfig.from_dict(gail).latent == "none"


def test_one_closed_pass_over_heldout_and_training_episodes_equals_two():
    """The fit measures held-out −log π and refreshes the training windows' context in one closed pass
    over both sets of episodes (episodes of different lengths, padded): each episode's c, μ and the fed-back
    c_{t-1}, a_{t-1} must be those of a pass over its own set alone (rows do not interact)."""
    torch.manual_seed(0)
    lens = [7, 12, 9, 12, 5, 10]
    feats = torch.randn(sum(lens), 5)
    acts = torch.tanh(torch.randn(sum(lens), 2))
    ends = np.cumsum([0] + lens)
    slices = [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])]
    S, A, M = pad_episodes(feats, acts, slices)
    pol, post = GaussianPolicy(5, 3, 2, (32, 32), 0.0), Posterior(5, 2, 3, (32, 32))
    va, tr = np.array([1, 4]), np.array([0, 2, 3, 5])
    joint = closed_pass(post, pol, torch.cat([S[va], S[tr]]), torch.cat([A[va], A[tr]]),
                        torch.cat([M[va], M[tr]]), "policy")
    for rows, part in ((slice(0, 2), va), (slice(2, 6), tr)):
        alone = closed_pass(post, pol, S[part], A[part], M[part], "policy")
        for j, (x, y) in enumerate(zip(joint, alone)):
            m = M[part].bool()
            assert torch.allclose(x[rows][m], y[m], atol=1e-5), j


def test_the_fit_takes_context_from_training_rows_and_the_measure_from_heldout_rows(monkeypatch):
    """The joint pass is [held-out episodes, training episodes]: poison the rows each use must not read
    (the held-out rows' c_{t-1}, a_{t-1} for the training windows' context; the training rows' μ and
    log π for the held-out measure) and the fit must be exactly the unpoisoned one — a slice off by the
    held-out count would feed NaN into the windows or the measure."""
    import seairl.core.pretraining as P
    feats, acts, slices, scen = _episodes(n_eps=8, T=10)
    nv = len(split_episodes(scen, 0.25, 0)[1])
    n = len(slices)
    real, joint = P.closed_pass, []

    def poisoned(posterior, policy, S, A, M, prev):
        lp, mu, cp, ap, c = real(posterior, policy, S, A, M, prev)
        if S.shape[0] == n:
            joint.append(1)
            lp, mu, cp, ap = lp.clone(), mu.clone(), cp.clone(), ap.clone()
            cp[:nv] = float("nan"); ap[:nv] = float("nan")
            mu[nv:] = float("nan"); lp[nv:] = float("nan")
        return lp, mu, cp, ap, c

    outs = []
    for patch in (False, True):
        if patch:
            monkeypatch.setattr(P, "closed_pass", poisoned)
        torch.manual_seed(0)
        pol, q = GaussianPolicy(5, 3, 2, (32, 32), -0.5), Posterior(5, 2, 3, (32, 32))
        out = pretrain_policy(pol, q, feats, acts, slices, scen, max_steps=120, eval_every=20, heldout=0.25,
                              temp_steps=40, progress=False)
        outs.append((out, {k: v.clone() for k, v in pol.state_dict().items()}))
    assert joint, "the held-out measure and the context refresh were not one pass"
    (a, pa), (b, pb) = outs
    assert [r["pretrain/heldout_neg_log_pi"] for r in a["history"]] == [r["pretrain/heldout_neg_log_pi"] for r in b["history"]]
    assert np.isfinite([r["pretrain/heldout_neg_log_pi"] for r in b["history"]]).all()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_start_table_shows_a_suite_whose_run_left_out_an_algorithm():
    """`bench.pretrain --algos gail` (the Fetch variants) wrote a table header without rows; a missing
    algorithm now reads "—" and the ratio is start / BC only where both ran."""
    table = load_experiment("pretrain").table

    row = lambda algo, score, fit: dict(suite="fetch", algo=algo, score=score, fit_s=fit, eval_s=2.0, metric="success")
    only_gail = table([row("gail", 0.4, 10), row("gail", 0.6, 12)])
    assert only_gail.splitlines()[2] == "| fetch | success | — | 0.50 ± 0.10 | — | — | — | — / 11 / — | 2 |"
    full = table([row("bc", 0.8, 5), row("gail", 0.4, 10), row("seairl", 0.6, 20)])
    assert full.splitlines()[2] == "| fetch | success | 0.80 ± 0.00 | 0.40 ± 0.00 | 0.50 | 0.60 ± 0.00 | 0.75 | 5 / 10 / 20 | 2 |"


def test_start_bench_never_mixes_settings_in_one_results_file(tmp_path):
    """A results file's rows are resumed only by the same settings; rows of other settings are a clear
    error naming the file, and a write keeps what the file held besides (hand-added keys, commands)."""
    import argparse
    import json

    import pytest

    _m = load_experiment("pretrain")
    _resumable_rows, write = (_m._resumable_rows, _m.write)

    a = argparse.Namespace(suites=["fetch"], seeds=1, episodes=10, algos=["bc", "gail"], eval_seed=5_000_000,
                           set=["pretrain_lr=0.001"])
    row = lambda algo, over: dict(algo=algo, suite="fetch", seed=0, score=0.5, fit_s=1.0, eval_s=1.0,
                                  metric="success", overrides=over, eval_seed=5_000_000, episodes_asked=10)
    path = tmp_path / "starts.json"
    assert _resumable_rows(path, a, {"pretrain_lr": 0.001}) == []
    path.write_text(json.dumps({"meta": {"commands": ["an earlier command"]}, "rows": [row("bc", {}), row("gail", {})],
                                "rows_by_hand": [1]}))
    with pytest.raises(SystemExit, match=r"starts\.json: row gail/fetch/seed 0 was measured with overrides \{\}"):
        _resumable_rows(path, a, {"pretrain_lr": 0.001})
    rows = _resumable_rows(path, a, {})                         # BC rows never carry overrides
    assert len(rows) == 2
    a.set = []
    write(tmp_path / "starts", rows, a)
    after = json.loads(path.read_text())
    assert after["rows_by_hand"] == [1]
    assert after["meta"]["commands"] == ["an earlier command", after["meta"]["command"]]
    assert "an earlier command" in (tmp_path / "starts.md").read_text()
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(SystemExit, match=r"bad\.json: not a pretrain study results file"):
        _resumable_rows(tmp_path / "bad.json", a, {})


def test_start_bench_resumes_a_row_only_on_its_preset_and_demonstrations(tmp_path, capsys):
    """A row records its preset's config fingerprint and its demonstrations' digest; resuming it under a
    changed default or other demonstrations (same path) is a clear error naming the row, and rows
    measured before the record existed are kept and reported as unchecked. The digest covers the
    arrays only: the same arrays with another creation time in the metadata share it."""
    import argparse
    import json

    import pytest

    _m = load_experiment("pretrain")
    _resumable_rows, recipe, row_stamp = (_m._resumable_rows, _m.recipe, _m.row_stamp)
    from seairl.data.demos import demos_digest

    demos = tmp_path / "fetch_demos.npz"
    np.savez(demos, meta=json.dumps({"created_unix": 1}), obs=np.zeros((4, 3), np.float32))
    np.savez(tmp_path / "again.npz", meta=json.dumps({"created_unix": 2}), obs=np.zeros((4, 3), np.float32))
    assert demos_digest(demos) == demos_digest(tmp_path / "again.npz")
    a = argparse.Namespace(episodes=10, eval_seed=5_000_000, demos_dir=str(tmp_path))
    base = dict(algo="gail", suite="fetch", seed=0, score=0.5, overrides={}, eval_seed=5_000_000, episodes_asked=10)
    stamp = row_stamp("gail", "fetch", 0, str(demos), {})
    assert stamp == {"recipe": recipe("gail", "fetch", 0, {}), "demos_digest": demos_digest(demos)}
    assert recipe("gail", "fetch", 0, {"pretrain_lr": 1e-4}) != stamp["recipe"]
    path = tmp_path / "starts.json"
    path.write_text(json.dumps({"rows": [{**base, **stamp}, {**base, "seed": 1}]}))
    assert len(_resumable_rows(path, a, {})) == 2
    assert "1 of 2 rows were measured before" in capsys.readouterr().out
    path.write_text(json.dumps({"rows": [{**base, **stamp, "recipe": "0123456789ab"}]}))
    with pytest.raises(SystemExit, match=r"row gail/fetch/seed 0 was measured on another preset"):
        _resumable_rows(path, a, {})
    np.savez(demos, meta=json.dumps({}), obs=np.ones((4, 3), np.float32))     # other demonstrations, same path
    path.write_text(json.dumps({"rows": [{**base, **stamp}]}))
    with pytest.raises(SystemExit, match=r"measured on other demonstrations \(.*fetch_demos\.npz"):
        _resumable_rows(path, a, {})


def test_bc_row_start_is_the_bc_rows_fit_on_every_episode_with_a_heldout_fits_std():
    """``bc_start`` bc_row (GAIL / EAIRL's start): the mean is exactly :func:`behaviour_cloning` — the BC row's
    loop — on every episode, from its own generator seeded with the session's seed; the log-std is the
    maximum-likelihood value of the held-out episodes' residuals of a second fit, from the same initial weights,
    on :func:`split_episodes`' training episodes only (the held-out rows never fitted there)."""
    from seairl.core.networks import GaussianPolicy
    from seairl.core.pretraining import bc_row_start, behaviour_cloning, split_episodes
    torch.manual_seed(0)
    lens = [6, 9, 7, 8, 5, 9, 6, 7]
    feats = torch.randn(sum(lens), 5)
    acts = torch.tanh(torch.randn(sum(lens), 2))
    ends = np.cumsum([0] + lens)
    slices = [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])]
    scen = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    start = GaussianPolicy(5, 0, 2, (16, 16), -0.5)
    pol, full, part = copy.deepcopy(start), copy.deepcopy(start), copy.deepcopy(start)
    s = bc_row_start(pol, feats, acts, slices, scen, iters=40, heldout=0.25, seed=3, progress=False)
    tr, va = split_episodes(scen, 0.25, 3)
    assert len(va) == 2 and s["heldout_episodes"] == 2 and s["train_episodes"] == 6
    assert s["steps"] == 40 and s["stopped"] == "fixed"
    behaviour_cloning(full, feats, acts, 40, torch.Generator().manual_seed(3), progress=False)
    for k, v in full.mean_net.state_dict().items():
        assert torch.equal(v, pol.mean_net.state_dict()[k]), k
    rows = torch.as_tensor(np.concatenate([np.arange(slices[e].start, slices[e].stop) for e in tr]))
    behaviour_cloning(part, feats[rows], acts[rows], 40, torch.Generator().manual_seed(3), progress=False)
    va_rows = torch.as_tensor(np.concatenate([np.arange(slices[e].start, slices[e].stop) for e in va]))
    with torch.no_grad():
        resid = acts[va_rows] - part.mean_net(torch.cat([feats[va_rows], torch.zeros(len(va_rows), 0)], -1))
    assert torch.allclose(pol.log_std.detach(), 0.5 * resid.pow(2).mean(0).log(), atol=1e-5)
    assert s["log_std"] == pol.log_std.detach().tolist()
    assert not torch.allclose(pol.log_std.detach(), full.log_std.detach())   # not the std BC fits on its own rows


def test_bc_start_default_for_new_sessions_and_early_stopped_for_older_configs(demo_dir, tmp_path):
    """New GAIL / EAIRL sessions start from the BC row's recipe; a config.json written before the field
    existed is read as the early-stopped fit it ran; bc_row with no BC steps is refused with the options named."""
    from seairl.core.config import ConfigError, preset, validate
    cfg = tiny_config("gail", "ml5", demo_dir, tmp_path)
    assert cfg.bc_start == "bc_row" and TrainConfig().bc_start == "bc_row" and TrainConfig().bc_iters == 5000
    old = json.loads(cfg.to_json())
    del old["bc_start"]
    assert TrainConfig.from_dict(old).bc_start == "early_stopped"
    with pytest.raises(ConfigError, match="--bc-iters >= 1"):
        validate(preset("eairl", suite="ml5", bc_iters=0))
    validate(preset("eairl", suite="ml5", bc_iters=0, init="scratch"))
    validate(preset("seairl", suite="ml5", bc_iters=0))          # the VAE does not use it


def test_gail_start_with_bc_row_fits_bc_iters_steps(demo_dir, tmp_path):
    cfg = tiny_config("gail", "ml5", demo_dir, tmp_path, bc_iters=30, session="gail-bcrow")
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    s = tr.pretrain_summary
    assert s["stopped"] == "fixed" and s["steps"] == 30 and s["heldout_episodes"] >= 1
    assert np.isfinite(tr.bc_loss)


@pytest.mark.parametrize("algo", ["gail", "eairl"])
def test_gail_and_eairl_start_from_the_bc_rows_own_policy(algo, demo_dir, tmp_path):
    """With ``bc_start`` bc_row the start's mean action is the BC row's policy of the same seed, to the bit
    (same initial weights, same rows drawn, same loop): "start / BC" is 1 by construction, whatever the suite.
    Only the log-std differs (BC's is fitted on its own rows; the start's comes from a held-out fit)."""
    pols = {}
    for a in ("bc", algo):
        cfg = tiny_config(a, "ml5", demo_dir, tmp_path, bc_iters=30, session=f"same-{a}",
                          **(dict(steps=0) if a == "bc" else {}))
        tr = Trainer(cfg, progress=False)
        tr.pretrain()
        pols[a] = tr.models.policy
    for k, v in pols["bc"].mean_net.state_dict().items():
        assert torch.equal(v, pols[algo].mean_net.state_dict()[k]), k
    assert not torch.allclose(pols["bc"].log_std, pols[algo].log_std)


def test_a_left_to_right_posterior_labels_every_expert_episode_in_order(demo_dir, tmp_path):
    """Fetch's default (``posterior_order`` left-to-right, K = 4) through the whole pretraining: the expert's rows
    the trainer labels (the VAE's closed pass and the labelling, not only the network test's single steps) start
    each episode at c = 0 and never go back or skip a value."""
    from seairl.analysis.posterior_check import pretrained
    cfg = tiny_config("seairl", "fetch", demo_dir, tmp_path, pretrain_max_steps=20)
    assert (cfg.posterior_order, cfg.latent_dim) == ("left-to-right", 4)
    tr = pretrained(cfg)
    c = tr.expert.c.numpy()
    for sl in tr.demos.episode_slices():
        steps = np.diff(c[sl])
        assert c[sl][0] == 0 and set(steps) <= {0, 1}, c[sl]
