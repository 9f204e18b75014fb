"""Issue 52: the sticky prior on switching *with* the decoder's state dropout, pretraining only.

The sticky prior p(c_t | c_{t−1}) (c stays with probability ρ) in the VAE's KL term was measured on 2026-12-23
without state dropout and lost (c collapsed to one value: with the state in view the decoder needs no c, so the
KL wins) and was removed from the options. With the decoder's state hidden on 90 % of its rows (the default on
ML5, MT10 and Fetch since 2026-12-24) the decoder needs c, and on ML5 c forms more segments than the true phases
(over-segmentation 1.76 on ML5's train scenarios, docs/results/posterior_levers.md): a prior against switching
might turn action clusters into phase segments. This script measures that combination without putting the option back in
the library: it wraps the posterior Q during pretraining to see each window step's c_{t−1}, and replaces the
VAE loss's KL to the uniform prior by the KL to the sticky prior (weighted by β; the library's default β is 0).

Per (suite, seed, arm): the preset's SEAIRL config (its suite defaults: state dropout 0.9), Trainer.pretrain()
on the demonstrations, then :func:`seairl.analysis.posterior_check.check` of c as the trainer labels the expert's
rows. Resumable (one JSON row per run in WORKDIR). Nothing here chooses a default.
    python experiments/posterior_sticky_dropout.py WORKDIR OUT "suite=demos.npz" [...] [--arms a,b] [--seeds 0,1,2]"""
import math
import sys
import time
from pathlib import Path

import torch

from _common import by_suite_and_arm, cached_row, pm, posterior_row, study_args, write_results

ARMS = {"sdrop90": (0.0, 0.0), "sticky90-b0.01": (0.01, 0.9), "sticky95-b0.1": (0.1, 0.95),
        "sticky95-b1": (1.0, 0.95), "sticky99-b1": (1.0, 0.99)}
"""arm -> (β, ρ): the default (state dropout 0.9, β 0); the two sticky settings measured without dropout; the
ELBO's own weight β = 1, where a switch costs ~log(ρ (K − 1) / (1 − ρ)) nats (3.6 at ρ 0.95, 5.3 at 0.99) against
the decoder's log-likelihood."""


def sticky_log_prior(c_prev: torch.Tensor, rho: float) -> torch.Tensor:
    """log p(c_t | c_{t−1}): stay with probability ρ, move to each other value with (1 − ρ)/(K − 1); uniform where
    c_{t−1} is unknown (an all-zero row: an episode's first step). ``c_prev`` one-hot [..., K]."""
    K = c_prev.shape[-1]
    known = c_prev.sum(-1, keepdim=True)
    return known * (c_prev * math.log(rho) + (1 - c_prev) * math.log((1 - rho) / (K - 1))) + (1 - known) * -math.log(K)


class _SeesCPrev(torch.nn.Module):
    """Q as the pretraining loop calls it, keeping the c_{t−1} of each call made with gradients (the windows')."""

    def __init__(self, q):
        super().__init__()
        self.q, self.latent_dim, self.seen = q, q.latent_dim, []

    def forward(self, s, a_prev, c_prev):
        if torch.is_grad_enabled():
            self.seen.append(c_prev.detach())
        return self.q(s, a_prev, c_prev)


def pretrain_sticky(cfg, beta: float, rho: float):
    """Trainer.pretrain() with the sticky prior (ρ > 0) in place of the uniform one; returns the trainer. The prior
    conditions on c_{t−1} detached (as the removed option did): the KL moves Q(c_t | ·), not the c fed to it."""
    import seairl.core.pretraining as PT
    from seairl.analysis.posterior_check import pretrained
    from seairl.core.losses import vae_loss
    orig_fit, wrapped = PT.pretrain_policy, {}

    def fit(policy, posterior, *a, **k):
        wrapped["q"] = _SeesCPrev(posterior)
        return orig_fit(policy, wrapped["q"], *a, **k)

    def loss(logp, logits, b, m):
        q = wrapped["q"]
        W = logits.shape[1]
        c_prev, q.seen = torch.stack(q.seen[-W:], 1), []
        logq = torch.log_softmax(logits, -1)
        kl = (logq.exp() * (logq - sticky_log_prior(c_prev, rho))).sum(-1)
        return ((-logp + b * kl) * m).sum() / m.sum().clamp_min(1.0)

    if rho > 0:
        PT.pretrain_policy, PT.vae_loss = fit, loss
    try:
        return pretrained(cfg)
    finally:
        PT.pretrain_policy, PT.vae_loss = orig_fit, vae_loss


def run(work: Path, suite: str, demos: str, seed: int, arm: str) -> dict:
    from seairl.analysis.posterior_check import check_trainer
    from seairl.core.config import preset
    beta, rho = ARMS[arm]

    def compute():
        cfg = preset("seairl", suite=suite, seed=seed, demos=demos, vae_beta=beta, disc_random_negatives=0,
                     sessions_dir=str(work / "sessions"), session=f"{arm}-{suite}-s{seed}")
        t0 = time.time()
        tr = pretrain_sticky(cfg, beta, rho)
        out = check_trainer(tr)
        return {"suite": suite, "demos": demos, "episodes": int(tr.demos.num_episodes), "seed": seed, "arm": arm,
                "beta": beta, "rho": rho, **posterior_row(out), "pretrain_steps": tr.pretrain_summary["steps"], "seconds": time.time() - t0}
    return cached_row(work / f"{arm}-{suite}-s{seed}.json", compute)


def main(argv) -> None:
    work, out, opts, suites = study_args(argv)
    arms = opts.get("--arms", ",".join(ARMS)).split(",")
    seeds = [int(s) for s in opts.get("--seeds", "0,1,2").split(",")]
    work.mkdir(parents=True, exist_ok=True)
    rows = [run(work, s, d, seed, arm) for seed in seeds for s, d in suites for arm in arms]
    demos = ", ".join(f"{s}: {d}" for s, d in suites)
    res = {"what": __doc__.split("\n\n")[0], "date": time.strftime("%Y-%m-%d %H:%M"),
           "protocol": f"SEAIRL pretraining only (preset defaults: state dropout 0.9 on ML5 / MT10 / Fetch; K = 3), "
                       f"demonstrations {demos}, c as the trainer labels the expert's rows; seconds: pretraining and "
                       "labelling, two runs at a time on the 2-core x86_64 machine",
           "rows": rows}

    def md(res, path):
        lines = [f"# The sticky prior with the decoder's state dropout, pretraining only ({res['date']})", "",
                 res["protocol"] + ". Made with `experiments/posterior_sticky_dropout.py`. Mean ± std over seeds; "
                 "over-segmentation = c's runs per episode over the true phases'; dead = c values under 2 % of the steps.",
                 "", "| suite | arm | β | ρ | n | NMI(c, phase) | best floor | c − floor | over-segmentation | "
                 "switches / 100 steps | dead values | pretraining steps | seconds |",
                 "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for suite, arm, rs in by_suite_and_arm(res["rows"], ARMS):
            f = lambda k, fmt=".2f": pm([r[k] for r in rs], fmt)  # noqa: E731
            lines.append(f"| {suite} | {arm} | {rs[0]['beta']} | {rs[0]['rho']} | {len(rs)} | {f('nmi')} | "
                         f"{f('best_floor_nmi')} | {f('above_floor', '+.2f')} | {f('over_segmentation')} | "
                         f"{f('switches_per_100', '.1f')} | {f('dead_values', '.1f')} | {f('pretrain_steps', '.0f')} | "
                         f"{f('seconds', '.0f')} |")
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(sys.argv[1:])
