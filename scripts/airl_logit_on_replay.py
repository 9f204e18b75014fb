"""The AIRL logit z = f − log π (Eq. 10) on a finished SAC session's replayed policy rows, the way its
discriminator saw them (log π of the *current*, i.e. final, π), over the buffer's newest rows, all of
it and its oldest rows; for GAIL sessions z = r_ξ (no log π). Then what a termination earns: r̂ per
step at the absorbing state s_a and its value V(s_a) = r̂(s_a)/(1 − γ), beside r̂ on the newest rows that
did not terminate (``grad_penalty_absorbing``'s docstring). Reads a copy of the session's last
checkpoint and replay buffer in a temporary folder: the session itself is never opened for writing.

    .venv/bin/python scripts/airl_logit_on_replay.py sessions/bench-sac-walker-4x20/eairl-sac-s0 [...]
        [--window 5000]

The numbers behind ``sac_disc_window``'s docstring (seairl/core/config.py) came from this script.
"""
import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from seairl.core.adversarial import transitions  # noqa: E402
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
    args = ap.parse_args(argv)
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
                for name, idx in parts.items():
                    st = logit_stats(tr, idx)
                    print(f"{session.name:22s} {name:13s} log pi {fmt(st['log_pi'])} | z {fmt(st['z'])} | "
                          f"BCE {st['bce_policy']:6.2f}  mean D {st['D_mean']:.2f}")
                ab = absorbing_stats(tr, order[:w])
                print(f"{session.name:22s} r_hat per step: living {ab['living']:.2f} (newest {w}, "
                      f"{ab['terminal']} terminal), absorbing s_a {ab['absorbing']:.2f}; V(s_a) {ab['value']:.0f}; "
                      f"sigma {tr.reward.sigma:.2f}")
            finally:
                tr.recorder.close()


if __name__ == "__main__":
    main()
