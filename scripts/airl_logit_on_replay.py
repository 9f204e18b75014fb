"""The AIRL logit z = f − log π (Eq. 10) on a finished SAC session's replayed policy rows, the way its
discriminator saw them (log π of the *current*, i.e. final, π), over the buffer's newest rows, all of
it and its oldest rows, and on the expert's rows; for GAIL sessions z = r_ξ (no log π). Then what a
termination earns: r̂ per step at the absorbing state s_a and its value V(s_a) = r̂(s_a)/(1 − γ), beside
r̂ on the newest rows that did not terminate (``grad_penalty_absorbing``'s docstring). Reads a copy of
the session's last checkpoint and replay buffer in a temporary folder: the session itself is never
opened for writing.

``--refit-gp W [W ...]``: then, for each gradient-penalty weight W, r_ξ alone is trained on from the
checkpoint's weights for ``--refit-iters`` of the session's discriminator updates (its ``disc_updates``
minibatches of replayed rows vs the expert, as in training; π, Φ and the buffer frozen, the same seed
for every W), and the same readings are printed: whether the discriminator *can* tell the expert from
the policy under that penalty.

    .venv/bin/python scripts/airl_logit_on_replay.py sessions/bench-sac-walker-4x20/eairl-sac-s0 [...]
        [--window 5000] [--refit-gp 10 1 0.1 0 --refit-iters 60]

The numbers behind ``sac_disc_window``'s and ``grad_penalty``'s docstrings (seairl/core/config.py) came
from this script.
"""
import argparse
import copy
import dataclasses
import shutil
import sys
import tempfile
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from seairl.core.adversarial import Discriminator, transitions  # noqa: E402
from seairl.io.sessions import list_checkpoints  # noqa: E402
from seairl.training.trainer import Trainer  # noqa: E402

QUANTILES = (0.01, 0.1, 0.5, 0.9, 0.99)


def copy_last_checkpoint(session: Path, into: Path) -> Path:
    ckpts = list_checkpoints(session)
    if not ckpts:
        raise SystemExit(f"error: {session} has no checkpoint")
    dst = into / session.name
    (dst / "checkpoints").mkdir(parents=True)
    shutil.copy2(ckpts[-1], dst / "checkpoints" / ckpts[-1].name)
    if not (session / "replay").is_dir():
        raise SystemExit(f"error: {session} has no replay/ folder (not a --learner sac session?)")
    shutil.copytree(session / "replay", dst / "replay")
    for name in ("config.json", "status.json", "metrics.parquet", "evals.parquet", "subtask_stats.parquet"):
        if (session / name).exists():
            shutil.copy2(session / name, dst / name)
    return dst


def logit_stats(tr: Trainer, idx: torch.Tensor) -> dict:
    rows = tr.learner.as_rows({k: v[idx] for k, v in tr.learner.buffer.data.items()})
    with torch.no_grad():
        b = transitions(rows, log_pi=True)
        z = tr.reward.logit(b)
    q = torch.tensor(QUANTILES)
    return {"log_pi": torch.quantile(rows["logp"], q).tolist(), "z": torch.quantile(z, q).tolist(),
            "bce_policy": float(torch.nn.functional.softplus(z).mean()), "D_mean": float(torch.sigmoid(z).mean())}


def expert_stats(tr: Trainer, idx: torch.Tensor) -> dict:
    """z on the expert's rows (label 1: BCE = softplus(−z)), and the share of pairs of an expert row and a
    policy row ``idx`` whose r_ξ ranks the expert's higher."""
    m, E = tr.models, tr.expert
    rows = tr.learner.as_rows({k: v[idx] for k, v in tr.learner.buffer.data.items()}, log_pi=False)
    with torch.no_grad():
        b = E.as_transitions(m)
        z, r_xi = tr.reward.logit(b), tr.reward.base(b.s, b.a, b.c1h)
        r_pi = tr.reward.base(rows["s"], rows["a"], rows["c1h"])
    return {"z": torch.quantile(z, torch.tensor(QUANTILES)).tolist(), "D_mean": float(torch.sigmoid(z).mean()),
            "bce": float(torch.nn.functional.softplus(-z).mean()), "r_xi": float(r_xi.mean()),
            "ranked": float((r_xi[:, None] > r_pi[None]).float().mean())}


def report(tr: Trainer, name: str, parts: dict, fmt) -> None:
    for part, idx in parts.items():
        st = logit_stats(tr, idx)
        print(f"{name:22s} {part:13s} log pi {fmt(st['log_pi'])} | z {fmt(st['z'])} | "
              f"BCE {st['bce_policy']:6.2f}  mean D {st['D_mean']:.2f}")
    ex = expert_stats(tr, next(iter(parts.values()))[:4000])
    print(f"{name:22s} {'expert':13s} {'':47s}| z {fmt(ex['z'])} | BCE {ex['bce']:6.2f}  mean D {ex['D_mean']:.2f}"
          f"  (r_xi: expert {ex['r_xi']:.2f}; ranked above a newest row {ex['ranked']:.2f})")


def refit(tr: Trainer, weight: float, iters: int) -> float:
    """Train r_ξ alone on for ``iters`` discriminator updates with gradient-penalty ``weight`` (in place);
    returns the last update's BCE."""
    cfg = dataclasses.replace(tr.cfg, grad_penalty=weight,
                              grad_penalty_absorbing=tr.cfg.grad_penalty_absorbing and weight > 0)
    disc, sac = Discriminator(tr.reward, cfg, torch.Generator().manual_seed(1)), tr.learner
    for i in range(iters):
        rows = sac.sample(cfg.disc_updates * cfg.disc_batch, log_pi=True, newest=cfg.sac_disc_window)
        st = disc.update(sac.discriminator_view(rows), tr.expert, i)
    return st["losses/discriminator"]


def absorbing_stats(tr: Trainer, idx: torch.Tensor) -> dict:
    """r̂ (unscaled) on the rows ``idx`` that did not terminate, and at s_a (mean over the sub-tasks)."""
    b = transitions(tr.learner.as_rows({k: v[idx] for k, v in tr.learner.buffer.data.items()}, log_pi=False))
    r, term = tr.reward.r_hat(b), b.terminal.bool()
    absorbing = tr.reward.absorbing_r_hat()
    return {"living": float(r[~term].mean()), "terminal": int(term.sum()), "absorbing": absorbing,
            "value": absorbing / (1.0 - tr.reward.gamma)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sessions", nargs="+", type=Path)
    ap.add_argument("--window", type=int, default=5000, help="the newest rows (and the oldest) compared")
    ap.add_argument("--refit-gp", type=float, nargs="+", default=[], metavar="W",
                    help="refit r_ξ alone under each gradient-penalty weight W and read it again")
    ap.add_argument("--refit-iters", type=int, default=60, help="discriminator updates per --refit-gp weight")
    args = ap.parse_args(argv)
    if any(w < 0 for w in args.refit_gp) or args.refit_iters < 1:
        ap.error(f"--refit-gp weights must be >= 0 (got {args.refit_gp}) and --refit-iters >= 1 "
                 f"(got {args.refit_iters})")
    torch.manual_seed(0)
    fmt = lambda xs: " ".join(f"{x:7.1f}" for x in xs)  # noqa: E731
    print(f"quantiles {QUANTILES}; BCE = the discriminator's loss on policy rows (label 0)")
    for session in args.sessions:
        with tempfile.TemporaryDirectory() as tmp:
            tr = Trainer.resume(copy_last_checkpoint(session, Path(tmp)), progress=False)
            try:
                buf = tr.learner.buffer
                n, w = len(buf), min(args.window, len(buf))
                order = buf.newest(n)                      # newest first
                parts = {f"newest {w}": order[:w], "whole buffer": order[torch.randint(n, (20_000,))],
                         f"oldest {w}": order[n - w:]}
                report(tr, session.name, parts, fmt)
                ab = absorbing_stats(tr, order[:w])
                print(f"{session.name:22s} r_hat per step: living {ab['living']:.2f} (newest {w}, "
                      f"{ab['terminal']} terminal), absorbing s_a {ab['absorbing']:.2f}; V(s_a) {ab['value']:.0f}; "
                      f"sigma {tr.reward.sigma:.2f}")
                trained = copy.deepcopy(tr.models.reward.state_dict())
                for weight in args.refit_gp:
                    tr.models.reward.load_state_dict(trained)
                    torch.manual_seed(0)
                    loss = refit(tr, weight, args.refit_iters)
                    print(f"-- r_xi refitted {args.refit_iters} updates with gradient penalty {weight:g} "
                          f"(trained with {tr.cfg.grad_penalty:g}): last BCE {loss:.2f}")
                    report(tr, session.name, parts, fmt)
            finally:
                tr.recorder.close()


if __name__ == "__main__":
    main()
