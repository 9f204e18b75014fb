"""Fixed-seed equivalence: a short run of every preset gives the numbers recorded in
``tests/data/equivalence.json`` (issue 13: the core was restructured under this test).

Each case trains two iterations (2 envs × 128 steps) on tiny demonstrations made by
:func:`seairl.data.demos.collect_demos`, with one torch thread; the metrics rows (losses, reward
statistics, evaluation numbers; not wall times) and the evaluation table must match the reference
to float tolerance. The seairl ML5 case is followed by a short transfer run and one step of the
public :class:`seairl.training.learned_reward.LearnedReward`, so those paths are pinned too.

The reference stores the full resolved config each case ran with, and the test rebuilds the config
from it, so a change of a default elsewhere does not change what is compared. Re-record (only when
a change is *meant* to alter numbers, and say so in the commit) with::

    python -m tests.test_equivalence --record

**Per platform.** MuJoCo's and torch's float results differ in the last bits between CPUs (seen: the
reference recorded on one machine, the same commit on an AMD EPYC machine gave Hopper evaluation
returns 2e-4 apart, and everything downstream drifts further). The reference therefore belongs to a
*float platform*, named by :func:`platform_canary` (a short Hopper rollout and a torch matmul chain,
hashed): ``equivalence-<canary>.json`` where one was recorded for this platform, else
``equivalence.json`` (the original machine's). A new platform's reference is recorded from a commit
whose numbers are trusted (one that passed on another platform), with the configs of the original::

    PYTHONPATH=<checkout of that commit> python tests/test_equivalence.py --record-platform

The transfer runs of the ML5 cases were re-recorded on 2026-12-24 (issue 51: the transfer phase moved
onto the one training loop and collector, whose actions come from the collector's numpy generator) after
checking every phase-1 number unchanged; the original machine's reference has no transfer runs since.

A case added later is recorded into this platform's reference, the others kept, with
``python -m tests.test_equivalence --record-new-cases`` (before the change it is to pin).

Cases a change was meant to alter are re-recorded into this platform's reference with their recorded configs,
the others kept, with ``python -m tests.test_equivalence --record-cases KEY ...``. So were, on 2026-12-24, the
two AIRL-form Hopper PPO cases (:data:`ABSORBING_FIX`: the discriminator's logit at the absorbing self-loop lost
the policy network's log-density of the dummy action; every other case unchanged); the original machine's
reference predates that, and those cases are skipped against it.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).parent / "data" / "equivalence.json"
RTOL, ATOL = 1e-5, 1e-6
CASES = [("gail", "hopper"), ("digail", "hopper"), ("eairl", "hopper"), ("seairl", "hopper"),
         ("seairl", "ml5"), ("seairl", "hopper", "sac"), ("seairl", "ml5", "sac")]
"""(algo, suite[, learner]); a case's key is ``algo-suite[-learner]``. The SAC cases (added 2026-12-23 for issue 51,
before the learner interface was unified) run four iterations of 2 envs × 32 steps, updating from the second."""
SKIP_KEYS = ("wall_time", "time/", "reward/env_mean", "reward/absorbing_r_hat",   # diagnostics added after the reference
             "sac/target_entropy")      # a transfer run's constant, logged while --target-entropy existed (removed 2026-12-23)
ML5_SCENARIOS = ("door-unlock-v3",)
ABSORBING_FIX = ("eairl-hopper", "seairl-hopper")
"""Cases re-recorded after the absorbing self-loop's logit lost its log π (2026-12-24), not in the original's."""


def platform_canary() -> str:
    """A fingerprint of this machine's float behaviour: 100 Hopper steps with fixed actions and a
    chain of torch matmuls, hashed (12 hex digits)."""
    import hashlib
    import torch
    from seairl.envs import get_suite
    env = get_suite("hopper").make_env(seed=0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if term or trunc:
            break
    env.close()
    g = torch.Generator().manual_seed(0)
    x, w = torch.randn(64, 64, generator=g), torch.randn(64, 64, generator=g)
    with torch.no_grad():
        for _ in range(8):
            x = torch.tanh(x @ w / 8)
    return hashlib.sha1(np.asarray(obs, np.float64).tobytes() + x.numpy().tobytes()).hexdigest()[:12]


def reference_path() -> Path:
    """This platform's reference if one was recorded, else the original's."""
    own = REFERENCE.with_name(f"equivalence-{platform_canary()}.json")
    return own if own.exists() else REFERENCE


def _config(algo, suite, demos, sessions, learner="ppo"):
    from seairl.core.config import preset
    if learner == "sac":
        return preset(algo, suite=suite, seed=0, learner="sac", steps=4 * 2 * 32, num_envs=2, rollout_steps=32,
                      sac_warmup_steps=64, sac_batch=32, sac_utd=0.5, disc_batch=32, disc_updates=2,
                      inverse_model_updates=2, pretrain_max_steps=4, pretrain_eval_every=2, eval_episodes=1,
                      eval_every=2, checkpoint_every=2, torch_threads=1, demos=str(demos), sessions_dir=str(sessions),
                      session=f"{algo}-{suite}-sac", scenarios=ML5_SCENARIOS if suite == "ml5" else ())
    return preset(algo, suite=suite, seed=0, steps=2 * 2 * 128, num_envs=2, rollout_steps=128,
                  minibatch_size=64, ppo_epochs=2, disc_updates=2, inverse_model_updates=2,
                  pretrain_max_steps=4, pretrain_eval_every=2, eval_episodes=1, eval_every=1,
                  checkpoint_every=1, torch_threads=1, demos=str(demos), sessions_dir=str(sessions),
                  session=f"{algo}-{suite}", scenarios=ML5_SCENARIOS if suite == "ml5" else ())


def _clean(rows):
    out = []
    for r in rows:
        out.append({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()
                    if not any(k.startswith(p) for p in SKIP_KEYS)})
    return out


def _demos(suite, tmp):
    from seairl.data.demos import collect_demos, save_demos
    path = Path(tmp) / f"{suite}_demos.npz"
    if not path.exists():
        save_demos(collect_demos(suite, 1, progress=False,
                                 scenarios=ML5_SCENARIOS if suite == "ml5" else None), path)
    return path


def run_case(algo, suite, tmp, cfg_dict=None, learner="ppo") -> dict:
    """One case's numbers: metrics rows, evaluation rows, the final reward scale and (ML5 SEAIRL)
    a transfer run's metrics and one LearnedReward step."""
    import torch

    from seairl.core.config import TrainConfig
    from seairl.io.sessions import list_checkpoints, load_checkpoint, read_table
    from seairl.training.trainer import Trainer

    torch.set_num_threads(1)
    demos, sessions = _demos(suite, tmp), Path(tmp) / "sessions"
    if cfg_dict is None:
        cfg = _config(algo, suite, demos, sessions, learner)
    else:
        cfg = TrainConfig.from_dict({**cfg_dict, "demos": str(demos), "sessions_dir": str(sessions)})
    tr = Trainer(cfg, progress=False)
    tr.train()
    root = sessions / cfg.session
    st = load_checkpoint(list_checkpoints(root)[-1])
    out = {"config": {k: v for k, v in dataclasses.asdict(tr.cfg).items() if k not in ("demos", "sessions_dir")},
           "metrics": _clean(tr.metrics), "evals": _clean(read_table(root, "evals").to_dict("records")),
           "reward_scale": float(st["reward_scale"])}
    if suite == "ml5" and algo == "seairl":
        from seairl.envs import get_suite
        from seairl.training.learned_reward import LearnedReward
        from seairl.training.transfer import transfer
        if tr.cfg.learner == "sac":     # SAC in the transfer phase, from the SAC session's critics
            transfer(root, steps=256, init="phase1", seed=0, eval_every=0, eval_episodes=1, progress=False,
                     learner="sac", sac_set=("sac_warmup_steps=64", "sac_batch=32", "sac_utd=0.5"), name="sac-phase1")
            out["transfer"] = _clean(read_table(root / "transfer" / "sac-phase1", "metrics").to_dict("records"))
        else:
            transfer(root, steps=256, init="phase1", seed=0, eval_every=0, eval_episodes=1, progress=False)
            out["transfer"] = _clean(read_table(root / "transfer" / "phase1", "metrics").to_dict("records"))
        env = LearnedReward.from_session(root, env=get_suite("ml5").make_env(transfer=True, seed=0))
        env.reset(seed=0)
        rs = []
        for a in (np.array([0.1, -0.2, 0.3, 0.5], np.float32), np.array([-0.4, 0.2, 0.0, -0.5], np.float32)):
            _, r, _, _, info = env.step(a)
            # the reference (462dd03) recorded the wrapper's reward, then the unscaled r̂; since the
            # reward was composed once the wrapper gives r̂ / σ (what PPO optimised) and r̂ in info
            assert math.isclose(r, info["r_hat"] / out["reward_scale"], rel_tol=1e-5)
            rs.append([float(info["r_hat"]), int(info["latent"])])
        out["learned_reward_steps"] = rs
        env.close()
    return out


def _compare(got, want, where=""):
    if isinstance(want, dict):
        want = {k: v for k, v in want.items() if not any(k.startswith(p) for p in SKIP_KEYS)}
        assert set(got) == set(want), (where, sorted(set(got) ^ set(want)))
        for k in want:
            _compare(got[k], want[k], f"{where}/{k}")
    elif isinstance(want, list):
        assert len(got) == len(want), (where, len(got), len(want))
        for i, (g, w) in enumerate(zip(got, want)):
            _compare(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert got is not None and math.isclose(got, want, rel_tol=RTOL, abs_tol=ATOL), (where, got, want)
    else:
        assert got == want, (where, got, want)


def _key(case) -> str:
    return "-".join(case)


def _cases():
    return [_key(c) for c in CASES]


def test_every_preset_matches_the_recorded_reference(tmp_path):
    os.environ.setdefault("SEAIRL_RERUN", "off")
    import torch
    torch.set_num_threads(1)
    path = reference_path()
    print(f"equivalence reference: {path.name} (platform canary {platform_canary()})")
    ref = json.loads(path.read_text())
    assert set(ref) <= set(_cases()), sorted(set(ref) - set(_cases()))
    missing = sorted(set(_cases()) - set(ref))
    # the original machine's reference predates the SAC cases; every platform reference recorded since has all
    assert not missing or path == REFERENCE, f"{path.name} lacks cases {missing}"
    for case in CASES:
        if _key(case) in missing:
            print(f"{_key(case)}: not in {path.name} (recorded before the case existed)")
            continue
        if path == REFERENCE and _key(case) in ABSORBING_FIX:
            print(f"{_key(case)}: {path.name} was recorded before the absorbing self-loop's logit lost its log π")
            continue
        want = ref[_key(case)]
        got = run_case(*case[:2], tmp_path, cfg_dict=want["config"])
        got = json.loads(json.dumps(got))           # the same float/None round trip as the reference
        if "transfer" in got and "transfer" not in want and path == REFERENCE:
            print(f"{_key(case)}: {path.name} has no transfer run (recorded before it moved onto the one loop)")
            got.pop("transfer")
        _compare({k: v for k, v in got.items() if k != "config"},
                 {k: v for k, v in want.items() if k != "config"}, _key(case))


def record() -> None:
    """Run every case with the current code and write the reference."""
    import tempfile
    os.environ["SEAIRL_RERUN"] = "off"
    ref = {}
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            ref[_key(case)] = run_case(*case[:2], tmp, learner=case[2] if len(case) > 2 else "ppo")
    REFERENCE.parent.mkdir(parents=True, exist_ok=True)
    REFERENCE.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE}")


def record_platform() -> None:
    """Record this platform's reference (``equivalence-<canary>.json``) with the original's configs."""
    import tempfile
    import torch
    os.environ["SEAIRL_RERUN"] = "off"
    torch.set_num_threads(1)
    original = json.loads(REFERENCE.read_text())
    ref = {}
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            ref[_key(case)] = run_case(*case[:2], tmp, cfg_dict=original.get(_key(case), {}).get("config"),
                                       learner=case[2] if len(case) > 2 else "ppo")
    out = REFERENCE.with_name(f"equivalence-{platform_canary()}.json")
    out.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out}")


def _record_into_platform(keys=None) -> None:
    """Record into this platform's reference, keeping the other cases: ``keys`` None — the cases it lacks, with the
    current code's configs; else re-record the cases ``keys`` with their recorded configs."""
    import tempfile
    import torch
    os.environ["SEAIRL_RERUN"] = "off"
    torch.set_num_threads(1)
    path = reference_path()
    ref = json.loads(path.read_text())
    unknown = sorted(set(keys or ()) - set(ref))
    if unknown:
        raise SystemExit(f"{path.name} has no cases {unknown}; its cases: {sorted(ref)}")
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            key = _key(case)
            if (key in ref) if keys is None else (key not in keys):
                continue
            ref[key] = run_case(*case[:2], tmp, cfg_dict=ref[key]["config"] if keys else None,
                                learner=case[2] if len(case) > 2 else "ppo")
            print(f"recorded {key}")
    path.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    if "--record-cases" in sys.argv:
        _record_into_platform(sys.argv[sys.argv.index("--record-cases") + 1:])
    elif "--record-new-cases" in sys.argv:
        _record_into_platform()
    elif "--record-platform" in sys.argv:
        record_platform()
    elif "--record" in sys.argv:
        record()
    else:
        print(__doc__)
