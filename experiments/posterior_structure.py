"""Issue 52: two structures for the posterior's c, pretraining only: what the decoder sees where its state is hidden, and
an order on c's values.

With the decoder's state zeroed on 90 % of its rows (the default on ML5, MT10 and Fetch) c must explain those
actions alone, so c becomes a clustering of the actions pooled over the scenarios
(docs/results/posterior_per_scenario.md: per scenario k-means on the actions finds the phases at NMI 0.75-0.80, the
pooled c reaches 0.45 / 0.11 on ML5 / MT10). Showing the decoder the episode's *first* state s_0 on those rows instead
tells it which scenario and which start position it is in (the objects, the goal) but not how far the episode has
got: progress, the phase, is left for c to carry, with one decoder shared by every scenario. This script measures that
from outside the library by replacing :func:`seairl.core.pretraining.decoder_state` (the seam), at dropout 0.5 / 0.9 /
0.99, beside a same-run default.

The second: the phases of the scripted experts come in an order that every scenario shares (phase 0 first), but
nothing tells c which of its values comes first, so a per-scenario clustering of the actions can label scenario A's
phase 0 as 1 and scenario B's as 0, and the pooled NMI(c, phase) cannot rise above a pooled clustering's. Two
orders, imposed by masking Q's logits (wherever Q runs: the VAE's windows, the closed pass, the labelling):
"start0": c_0 = 0 at every episode's first step, transitions free; "l2r": left to right, c_0 = 0 and c_t ∈
{c_{t−1}, c_{t−1} + 1} (the last value absorbing), the topology of a left-to-right HMM and of CompILE's sequential
segments.

Per (suite, seed, arm): the preset's SEAIRL config, Trainer.pretrain() on the demonstrations, then
:func:`seairl.analysis.posterior_check.check` of c as the trainer labels the expert's rows, per-scenario NMI
(experiments/posterior_per_scenario.py) and the pretrained policy's held-out −log π (its start). Resumable (one
JSON row per run in WORKDIR). Nothing here chooses a default.
    python experiments/posterior_structure.py WORKDIR OUT "suite=demos.npz" [...] [--arms=a,b] [--seeds=0,1,2] [--title=T]
        [--cached-only=1]   (the table of the runs WORKDIR already holds, nothing run)
The 2026-12-25 run of the temperature and a_{t−1} arms (docs/results/posterior_settings):
    python experiments/posterior_structure.py runs/posterior_structure docs/results/posterior_settings \\
        ml5=runs/posterior/ml5_demos.npz --arms=zeros90,temp1,temp01,prevexp \\
        "--title=The posterior's c: the Gumbel-softmax temperature and the a_{t−1} Q reads while pretraining\""""
import sys
import time
from pathlib import Path

import torch

from _common import by_suite_and_arm, cached_row, pm, posterior_row, study_args, write_results
from posterior_per_scenario import per_scenario

ARMS = {"zeros90": ("zeros", 0.9, "free", 0, {}), "first50": ("first", 0.5, "free", 0, {}),
        "first90": ("first", 0.9, "free", 0, {}), "first99": ("first", 0.99, "free", 0, {}),
        "start0": ("zeros", 0.9, "start0", 0, {}), "l2r": ("zeros", 0.9, "l2r", 0, {}),
        "k6": ("zeros", 0.9, "free", 6, {}), "k13": ("zeros", 0.9, "free", 13, {}),
        "temp1": ("zeros", 0.9, "free", 0, {"vae_temp_start": 1.0, "vae_temp_end": 1.0}),
        "temp01": ("zeros", 0.9, "free", 0, {"vae_temp_end": 0.1}),
        "prevexp": ("zeros", 0.9, "free", 0, {"vae_prev_action": "expert"}),
        "k4": ("zeros", 0.9, "free", 4, {}), "l2rk4": ("zeros", 0.9, "l2r", 4, {}),
        "l2rb2": ("zeros", 0.9, "l2r+2", 0, {}), "l2rb4": ("zeros", 0.9, "l2r+4", 0, {}),
        "l2rb2k4": ("zeros", 0.9, "l2r+2", 4, {}), "l2rb4k4": ("zeros", 0.9, "l2r+4", 4, {}),
        "l2rk5": ("zeros", 0.9, "l2r", 5, {}), "l2ranyk4": ("zeros", 0.9, "l2rany", 4, {}),
        "use01": ("zeros", 0.9, "free", 0, {"usage": 0.1}), "use1": ("zeros", 0.9, "free", 0, {"usage": 1.0}),
        "l2rk4use01": ("zeros", 0.9, "l2r", 4, {"usage": 0.1}), "l2rk4use1": ("zeros", 0.9, "l2r", 4, {"usage": 1.0})}
"""arm -> (what a hidden row shows, dropout probability, order on c, K — 0 = the preset's 3 —, other TrainConfig
fields); zeros90 is the library's default. k13: as many values as ML5's train scenarios have (scenario, phase) pairs
(2 + 2 + 3 + 3 + 3). temp1: the straight-through Gumbel-softmax at a fixed temperature 1 (no anneal; the default
anneals 2 → 0.5 over 1,000 steps); temp01: annealed 2 → 0.1; prevexp: Q fed the demonstrated a_{t−1} while
pretraining (the paper's VAE), as the labelling feeds it, instead of the decoder's own mean action. k4 / l2rk4: K = 4,
Fetch's number of phases (its scripted expert's four only advance, but for a dropped block), free and left to right.
l2rb2 / l2rb4 (and with K = 4): left to right with the stay logit raised by 2 / 4 (a prior that c stays, e^2 ≈ 7 and
e^4 ≈ 55 to 1 against advancing, in Q's logits wherever Q runs): plain l2r advances to its last value within the
first ~1 % of ML5's steps and never leaves it (c shares 0.01 / 0.12 / 0.87). l2rk5 / l2ranyk4: on Fetch the
left-to-right c spends c = 0 on the first step alone (a start token): one value more (K = 5), or any c_0 (then left to
right, K = 4). use01 / use1 (and l2rk4use…, Fetch's default with it): a usage term against dead values, λ (log K −
H(q̄)) added to the VAE's loss with λ = 0.1 / 1, q̄ = Q's softmax averaged over the batch's valid steps: the KL of
c's marginal from uniform (each step may stay confident; the β term pushes every step's Q towards uniform)."""
def ordered_forward(order: str):
    """Posterior.forward with the logits of the values ``order`` forbids masked, from the library's left-to-right mask
    (:func:`seairl.core.networks.allowed_next`; c_{t−1} all-zero = the first step): start0 keeps only its first step,
    l2rany all but its first step; ``l2r+b``: left to right with ``b`` added to the logit of staying (c_{t−1})."""
    from seairl.core.networks import MASKED_LOGIT, Posterior, allowed_next
    order, _, bias = order.partition("+")
    bias = float(bias or 0)
    orig = Posterior.forward

    def forward(self, s, a_prev, c_prev):
        logits = orig(self, s, a_prev, c_prev)
        first = (c_prev.sum(-1) < 0.5)[..., None]
        l2r = allowed_next(c_prev, "left-to-right")
        allowed = {"start0": l2r | ~first, "l2rany": l2r | first, "l2r": l2r}[order]
        if bias:
            stay = torch.nn.functional.one_hot(c_prev.argmax(-1), logits.shape[-1]).bool() & ~first
            logits = logits + bias * stay.to(logits.dtype)
        return torch.where(allowed, logits, torch.full_like(logits, MASKED_LOGIT))
    return orig, forward


def usage_loss(orig, weight: float):
    """:func:`seairl.core.losses.vae_loss` plus ``weight`` · KL(q̄ ‖ uniform), q̄ the batch's mean Q (arms use…)."""
    import math

    def loss(decoder_log_prob, posterior_logits, beta, mask=None):
        q = torch.softmax(posterior_logits, -1)
        m = torch.ones_like(q[..., 0]) if mask is None else mask        # ([B, W] in the VAE's windows)
        qbar = (q * m[..., None]).sum((0, 1)) / m.sum().clamp_min(1.0)
        kl = math.log(q.shape[-1]) + (qbar * torch.log(qbar.clamp_min(1e-12))).sum()
        return orig(decoder_log_prob, posterior_logits, beta, mask) + weight * kl
    return loss


def first_state(s, s_first, p, g):
    """The decoder's input: each row and step of ``s`` [B, W, d] replaced by its episode's first state with
    probability ``p`` (the same draws as the default's zeroing)."""
    hide = (torch.rand(s.shape[:-1], generator=g) < p).float()[..., None]
    return s * (1 - hide) + s_first[:, None, :] * hide


def run(work: Path, suite: str, demos: str, seed: int, arm: str) -> dict:
    import seairl.core.pretraining as PT
    from seairl.analysis.posterior_check import check_trainer, pretrained
    from seairl.core.config import preset
    from seairl.core.networks import Posterior
    shows, p, order, K, extra = ARMS[arm]
    extra = dict(extra)
    usage = extra.pop("usage", 0.0)

    def compute():
        cfg = preset("seairl", suite=suite, seed=seed, demos=demos, vae_state_dropout=p, disc_random_negatives=0,
                     **({"latent_dim": K} if K else {}), **extra,
                     sessions_dir=str(work / "sessions"), session=f"{arm}-{suite}-s{seed}")
        t0 = time.time()
        orig, orig_fwd, orig_loss = PT.decoder_state, Posterior.forward, PT.vae_loss
        try:
            if shows == "first":
                PT.decoder_state = first_state
            if order != "free":
                Posterior.forward = ordered_forward(order)[1]
            if usage:
                PT.vae_loss = usage_loss(orig_loss, usage)
            tr = pretrained(cfg)
            out = check_trainer(tr)                               # labels c with the same (masked) Q
        finally:
            PT.decoder_state, Posterior.forward, PT.vae_loss = orig, orig_fwd, orig_loss
        return {"suite": suite, "demos": demos, "episodes": int(tr.demos.num_episodes), "seed": seed, "arm": arm,
                "shows": shows, "dropout": p, "order": order, "latent_dim": int(tr.models.latent_dim), **posterior_row(out),
                **per_scenario(tr.expert.c.numpy(), tr.demos, tr.models.latent_dim),
                "heldout_neg_log_pi": tr.pretrain_summary["heldout_neg_log_pi"],
                "pretrain_steps": tr.pretrain_summary["steps"], "seconds": time.time() - t0}
    return cached_row(work / f"{arm}-{suite}-s{seed}.json", compute)


def main(argv) -> None:
    work, out, opts, suites = study_args(argv)
    arms = opts.get("--arms", ",".join(ARMS)).split(",")
    seeds = [int(s) for s in opts.get("--seeds", "0,1,2").split(",")]
    work.mkdir(parents=True, exist_ok=True)
    cached = opts.get("--cached-only") == "1"      # summarise the runs already made (no new ones)
    rows = [run(work, s, d, seed, arm) for seed in seeds for s, d in suites for arm in arms
            if not cached or (work / f"{arm}-{s}-s{seed}.json").exists()]
    demos = ", ".join(f"{s}: {d}" for s, d in suites)
    title = opts.get("--title", "Two structures for the posterior's c: what the decoder sees where its state is hidden, "
                                "an order on c")
    res = {"what": __doc__.split("\n\n")[0], "title": title, "date": time.strftime("%Y-%m-%d %H:%M"),
           "protocol": f"SEAIRL pretraining only (preset defaults but the arm's dropout, order, K and fields; K = 3 unless the arm sets it), demonstrations "
                       f"{demos}, c as the trainer labels the expert's rows; seconds: pretraining and labelling, two "
                       "runs at a time on the 2-core x86_64 machine", "rows": rows}

    def md(res, path):
        lines = [f"# {res['title']} ({res['date']})",
                 "", res["protocol"] + ". Made with `experiments/posterior_structure.py`. Mean ± std over seeds; "
                 "within = NMI per scenario, averaged (its floor: k-means on that scenario's actions); "
                 "over-segmentation = c's runs per episode over the true phases'; dead = c values under 2 % of the "
                 "steps; −log π: the pretrained policy's held-out fit (lower is better).", "",
                 "| suite | arm | n | NMI(c, phase) | best floor | c − floor | within | within floor | "
                 "over-segmentation | switches / 100 steps | dead values | held-out −log π | seconds |",
                 "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for suite, arm, rs in by_suite_and_arm(res["rows"], ARMS):
            f = lambda k, fmt=".2f": pm([r[k] for r in rs], fmt)  # noqa: E731
            lines.append(f"| {suite} | {arm} | {len(rs)} | {f('nmi')} | {f('best_floor_nmi')} | "
                         f"{f('above_floor', '+.2f')} | {f('nmi_within')} | {f('floor_within')} | "
                         f"{f('over_segmentation')} | {f('switches_per_100', '.1f')} | {f('dead_values', '.1f')} | "
                         f"{f('heldout_neg_log_pi')} | {f('seconds', '.0f')} |")
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(sys.argv[1:])
