"""The fine-tuning ablation's bookkeeping (experiments/finetune.py): a session started from the
shared pretrained start is the session that pretrained itself, and results files keep only rows
that ran at today's defaults."""
import numpy as np
import pandas as pd
import torch

from conftest import load_experiment, tiny_config


def _states_equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_cached_start_is_the_fitted_start(demo_dir, tmp_path):
    use_start_cache = load_experiment("finetune").use_start_cache
    from seairl.training.trainer import Trainer

    cache = tmp_path / "starts"
    runs = {}
    for name in ("fits", "reads"):
        cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path, session=name, pretrain_max_steps=30,
                          pretrain_min_steps=0, steps=2 * 2 * 32 * 2)
        tr = Trainer(cfg, progress=False)
        use_start_cache(tr, cache)
        tr.train()
        runs[name] = tr
        if name == "fits":
            assert len(list(cache.glob("*.pt"))) == 1, "the first session writes the start"
    assert len(list(cache.glob("*.pt"))) == 1, "the second one reads it"
    a, b = runs["fits"], runs["reads"]
    assert _states_equal(a.models.state_dict(), b.models.state_dict()), "same networks after fine-tuning"
    assert torch.equal(a.gen.get_state(), b.gen.get_state())
    assert a.pretrain_summary == b.pretrain_summary
    ea = pd.read_parquet(a.root / "evals.parquet")
    eb = pd.read_parquet(b.root / "evals.parquet")
    np.testing.assert_array_equal(ea["mean_return"].to_numpy(), eb["mean_return"].to_numpy())
    # the cache is keyed by everything that acts before fine-tuning: another seed misses it
    cfg = tiny_config("seairl", "ml5", demo_dir, tmp_path, session="seed1", seed=1, pretrain_max_steps=30,
                      pretrain_min_steps=0)
    tr = Trainer(cfg, progress=False)
    use_start_cache(tr, cache)
    tr.pretrain()
    assert len(list(cache.glob("*.pt"))) == 2
    assert not _states_equal(a.models.policy.state_dict(), tr.models.policy.state_dict())


def test_results_keep_only_rows_at_todays_defaults(tmp_path):
    import json

    _m = load_experiment("finetune")
    VARIANT_FIELDS, committed_keys, fingerprint, job_config, merge_rows = (_m.VARIANT_FIELDS, _m.committed_keys, _m.fingerprint, _m.job_config, _m.merge_rows)

    cfg, _ = job_config("grad-penalty", "seairl", "ml5", 2, "elsewhere", "other.npz")
    today = fingerprint(cfg.resolved(), leave_out=("seed",) + tuple(VARIANT_FIELDS))
    cfg_old, _ = job_config("base", "seairl", "ml5", 0, "s", "d.npz")
    cfg_old.pretrain_window = cfg_old.pretrain_window + 1        # another start: another recipe
    old = fingerprint(cfg_old.resolved(), leave_out=("seed",) + tuple(VARIANT_FIELDS))
    assert old != today
    current_overrides = load_experiment("finetune").current_overrides
    row = lambda v, seed, fp, end: dict(variant=v, algo="seairl", suite="ml5", seed=seed, fingerprint=fp, end=end,
                                        overrides=current_overrides(v, "seairl", "ml5"))
    kept = [row("base", 0, today, 0.5), row("base", 1, old, 0.1), row("grad-penalty", 0, None, 0.2)]
    finished = [row("base", 0, today, 0.9), row("entropy", 2, today, 0.7)]
    current, superseded = merge_rows(kept, finished)
    assert sorted((r["variant"], r["seed"], r["end"]) for r in current) == [("base", 0, 0.9), ("entropy", 2, 0.7)]
    assert sorted((r["variant"], r["seed"]) for r in superseded) == [("base", 1), ("grad-penalty", 0)]
    # a superseded row is kept when the same (variant, algo, suite, seed) runs again at today's defaults
    rerun = [row("base", 1, today, 0.8), row("grad-penalty", 0, today, 0.6)]
    current2, superseded2 = merge_rows(current + superseded, rerun)
    assert sorted((r["variant"], r["seed"], r["end"]) for r in current2) == [
        ("base", 0, 0.9), ("base", 1, 0.8), ("entropy", 2, 0.7), ("grad-penalty", 0, 0.6)]
    assert sorted((r["variant"], r["seed"], r["end"]) for r in superseded2) == [("base", 1, 0.1), ("grad-penalty", 0, 0.2)]
    # a row of a variant no longer defined (replay: --disc-replay was removed) is kept, as superseded
    gone = dict(variant="replay", algo="seairl", suite="ml5", seed=0, fingerprint=today, end=0.2,
                overrides={"bc_weight": 0.0, "disc_replay": 3})
    assert merge_rows([gone], []) == ([], [gone])
    # a row of an earlier definition of its variant (same fingerprint: the variants' fields are left out of it)
    changed = dict(row("entropy", 2, today, 0.3), overrides={"bc_weight": 0.0, "lambda_h": 0.5})
    cur3, sup3 = merge_rows([changed], current)            # same (variant, seed, fingerprint) as a current row
    assert changed in sup3 and changed not in cur3 and row("entropy", 2, today, 0.7) in cur3
    # a results file's current rows are not run again (the bench skips them), its superseded ones are
    out = tmp_path / "ablation.json"
    out.write_text(json.dumps({"rows": current + superseded, "superseded": []}))
    assert committed_keys(out) == {("base", "seairl", "ml5", 0), ("entropy", "seairl", "ml5", 2)}
    assert committed_keys(tmp_path / "missing.json") == set()


def test_a_field_added_at_its_neutral_value_keeps_the_fingerprint():
    """posterior_hidden (added after rows were committed) changes a row's fingerprint only where it
    changes the networks: empty or equal to ``hidden`` (or no posterior) is the recipe of before; so do
    the later SAC fields (sac_cql_weight, sac_cql_samples) at their defaults."""
    import dataclasses

    _m = load_experiment("finetune")
    ADDED_LATER, fingerprint, job_config = (_m.ADDED_LATER, _m.fingerprint, _m.job_config)

    cfg, _ = job_config("base", "seairl", "ml5", 0, "s", "d.npz")
    d = dataclasses.asdict(cfg)
    del d["posterior_hidden"]
    for k in ADDED_LATER:
        del d[k]
    # the fingerprint of a config without the field, computed as the bench did before it existed
    import hashlib
    import json
    d = {k: v for k, v in d.items() if k not in {"session", "sessions_dir", "demos"}}
    before = hashlib.sha1(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]
    assert fingerprint(cfg) == before
    assert fingerprint(dataclasses.replace(cfg, posterior_hidden=tuple(cfg.hidden))) == before
    assert fingerprint(dataclasses.replace(cfg, posterior_hidden=(64, 64))) != before
    assert fingerprint(dataclasses.replace(cfg, sac_cql_weight=1.0)) != before
    gail, _ = job_config("base", "gail", "ml5", 0, "s", "d.npz")
    assert fingerprint(dataclasses.replace(gail, posterior_hidden=(64, 64))) == fingerprint(gail)
