"""Issue 50, lever (b) from the demonstrations alone: the discriminator's extra negatives also hold rollouts of the
*pretrained* policy π₀ with Gaussian action noise, beside the uniform-random policy's.

The reward check's ladder shows where the default reward fails on ML5: it orders the expert against the random policy,
but not the noisy experts between them (docs/findings.md, 2026-12-24: more random negatives do not help). D's
negatives are the current policy's rollouts — near the expert while the BC term holds π there — and the random
policy's, far from it; nothing in between. π₀ (the VAE's decoder or the BC fit) imitates the expert, so π₀ plus
action noise of σ is behaviour between the two that needs no expert policy, only the demonstrations. The noise is
absolute, in action units (the ladder's σ = 1.0, 0.6, 0.3, 0.1 are too: NOISY_SIGMAS defaults to 0.5, on none of
them), clipped to the action box; the rows are collected once after pretraining (as the random ones), NOISY_ROWS in
all (default 2,048), the environments split evenly over the σ values. They are kept in the checkpoints with the random
rows (a resumed session has them). D's policy side is the rollout and every extra negative together, so beside 2,048
random and 2,048 noisy rows the current policy's rollout is ~⅓ of it instead of ~½: the lever changes that share too.

A wrapper of ``seairl train`` (the option is not in the library): it patches :meth:`Trainer.pretrain` and runs the CLI.
    NOISY_SIGMAS=0.5 NOISY_ROWS=2048 python experiments/noisy_negatives.py train --algo seairl ...
As the trainer of experiments/reward_check_study.sh:
    TRAIN="python experiments/noisy_negatives.py train" bash experiments/reward_check_study.sh WORKDIR OUT"""
import os
import sys

import numpy as np
import torch

SIGMAS = [float(x) for x in os.environ.get("NOISY_SIGMAS", "0.5").split(",")]
ROWS = int(os.environ.get("NOISY_ROWS", "2048"))


def noisy_start_rows(tr) -> dict:
    """ROWS transitions of π₀ (c ~ the frozen Q, a ~ π₀) plus N(0, σ²) action noise, environment i at
    SIGMAS[i % len(SIGMAS)], clipped to the action box."""
    from seairl.core.adversarial import Discriminator
    from seairl.core.rollout import Collector
    rng = np.random.default_rng(tr.cfg.seed + 32_452_843)
    col = Collector(tr.models, tr.suite, tr.scenarios, tr.cfg, rng)
    try:
        envs = col.start(0)
        space, N = envs.single_action_space, tr.cfg.num_envs
        sig = np.array([SIGMAS[i % len(SIGMAS)] for i in range(N)], dtype=np.float32)[:, None]
        act = col.stepper.act

        def noisy(obs, rows=None):
            st = act(obs, rows)
            st.a = np.clip(st.a + sig * rng.standard_normal(st.a.shape).astype(np.float32), space.low, space.high)
            return st
        col.stepper.act = noisy
        rows = col.collect(-(-ROWS // N), 0, 0).rows(tr.models)
    finally:
        col.close()
    return {k: rows[k] for k in Discriminator.REPLAY_KEYS}


def patch() -> None:
    from seairl.training.trainer import Trainer
    orig = Trainer.pretrain

    def pretrain(self, *a, **k):
        out = orig(self, *a, **k)
        rows = noisy_start_rows(self)
        neg = self.discriminator.negatives
        self.discriminator.negatives = rows if neg is None else {k: torch.cat([neg[k], rows[k]]) for k in neg}
        print(f"noisy_negatives: {len(rows['s'])} rows of π₀ + N(0, σ²), σ ∈ {SIGMAS}, beside "
              f"{0 if neg is None else len(neg['s'])} random ones", flush=True)
        return out
    Trainer.pretrain = pretrain


if __name__ == "__main__":
    patch()
    from seairl.cli import main
    sys.argv = ["seairl"] + sys.argv[1:]
    main()
