"""Why a re-optimisation run ended where it did (issue 50): does the frozen reward rate the new policy's behaviour
above the expert's (a reward that prefers the wrong behaviour), or below it (a policy that did not find the better
behaviour the reward pays for)? For each SESSION/transfer/RUN (a `seairl transfer --scenarios train` run) it plays
the run's policy (policy.pt, deterministic, c the frozen posterior's argmax) and the suite's built-in expert, EPISODES
each from the same tuning positions (5,000,000 + j), through the reward check's own episode reader, and reports per
behaviour the environment's return, the episode length, the mean forward velocity (Hopper / Walker2d: qvel[0], the
observation's entry 5 / 8) and Σ of what the learner was given (``Reward.policy_reward``: r̂ / σ with the absorbing
tail), per episode and per step, beside Σ of the reward check's r (the reward term g), f (with the shaping) and r̂.
    python experiments/reopt_diagnose.py OUT RUN SESSION [SESSION ...] [--episodes=3] [--checkpoint=ckpt-000100.pt]
--checkpoint: the checkpoint whose reward the run was trained on (default: the latest, as the run's own default)."""
import copy
import sys
import time
from pathlib import Path

import numpy as np

from _common import write_results

SEED = 5_000_000
VX = {"hopper": 5, "walker": 8}


def diagnose(session: Path, run: str, episodes: int, checkpoint: str | None) -> list[dict]:
    from seairl.analysis.reward_check import _NoisyExpert, _play, _Policy, _posterior_transitions, learned_rewards
    from seairl.analysis.transfer_study import load_transfer_policy
    from seairl.core.reward import Reward
    from seairl.envs import session_suite
    from seairl.experts import get_expert
    from seairl.io.sessions import load_models

    models, cfg, st = load_models(session, checkpoint)
    rewards = learned_rewards(Reward.from_checkpoint(models, cfg, st))
    suite = session_suite(cfg)
    scn = (cfg.scenarios or suite.scenarios)[0]
    new = copy.deepcopy(models)
    new.policy = load_transfer_policy(session / "transfer" / run, models)
    env = suite.make_env(scn, seed=0)
    low, high = env.action_space.low, env.action_space.high
    actors = {"re-optimised policy": _Policy(new, low, high),
              "expert": _NoisyExpert(get_expert(suite.name, scn), 0.0, low, high, SEED)}
    rows = []
    for name, actor in actors.items():
        for j in range(episodes):
            ep = _play(env, actor, SEED + j)
            b = _posterior_transitions(models, ep)
            per_step = {k: fn(b, None).numpy() for k, fn in rewards.items()}
            sums = {f"sum_{k}": float(v.sum()) for k, v in per_step.items()}
            r = per_step["learner"]
            vx = ep["obs"][1:, VX[cfg.suite]] if cfg.suite in VX else np.full(len(r), np.nan)
            rows.append({"session": str(session), "run": run, "behaviour": name, "episode": j,
                         "env_return": float(ep["env_reward"].sum()), "length": int(len(r)),
                         "mean_forward_velocity": float(np.mean(vx)), **sums, "per_step_learner": float(r.mean())})
            print(f"{session.name} {name} {j}: return {rows[-1]['env_return']:,.0f}, {len(r)} steps, "
                  f"v_x {rows[-1]['mean_forward_velocity']:.2f}, Σ learner {r.sum():,.0f} ({r.mean():.2f} a step)",
                  flush=True)
    env.close()
    return rows


def label(session: str) -> str:
    """``runs/keep_start/sessions/seairl-s0`` → ``keep_start/seairl-s0`` (the study folder and the session)."""
    p = Path(session)
    return f"{(p.parent.parent if p.parent.name == 'sessions' else p.parent).name}/{p.name}"


def write_md(res: dict, path: Path) -> None:
    lines = [f"# Why a re-optimisation ended where it did: `{res['run']}` ({res['date']})", "", res["what"], "",
             "| session | behaviour | env return | steps | forward velocity | Σ learner reward | per step | "
             "Σ learner, the policy / the expert | Σ r | Σ f | Σ r̂ |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for s in dict.fromkeys(r["session"] for r in res["rows"]):
        rs = [r for r in res["rows"] if r["session"] == s]
        mean = lambda b, k: float(np.mean([r[k] for r in rs if r["behaviour"] == b]))  # noqa: E731
        for b in ("re-optimised policy", "expert"):
            ratio = (f"{mean('re-optimised policy', 'sum_learner') / mean('expert', 'sum_learner'):.2f}"
                     if b == "expert" and mean("expert", "sum_learner") > 0 else "")
            lines.append(f"| {label(s)} | {b} | {mean(b, 'env_return'):,.0f} | {mean(b, 'length'):,.0f} | "
                         f"{mean(b, 'mean_forward_velocity'):.2f} | {mean(b, 'sum_learner'):,.0f} | "
                         f"{mean(b, 'per_step_learner'):.2f} | {ratio} | {mean(b, 'sum_r'):,.0f} | {mean(b, 'sum_f'):,.0f} | "
                         f"{mean(b, 'sum_r_hat'):,.0f} |")
    lines += ["", "Per episode (environment return, steps, forward velocity, Σ learner reward):", ""]
    for r in res["rows"]:
        lines.append(f"- {label(r['session'])}, {r['behaviour']} {r['episode']}: {r['env_return']:,.0f}, {r['length']:,}, "
                     f"{r['mean_forward_velocity']:.2f}, {r['sum_learner']:,.0f}")
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str]) -> None:
    pos = [a for a in argv if not a.startswith("--")]
    opts = dict(a.split("=", 1) for a in argv if a.startswith("--"))
    unknown = set(opts) - {"--episodes", "--checkpoint"}
    if unknown or len(pos) < 3:
        raise SystemExit(__doc__ + (f"\nunknown option(s): {', '.join(sorted(unknown))}" if unknown else ""))
    out, run, sessions = Path(pos[0]), pos[1], [Path(p) for p in pos[2:]]
    for s in sessions:
        if not (s / "transfer" / run / "policy.pt").is_file():
            raise SystemExit(f"{s}/transfer/{run}/policy.pt: no such run (a finished `seairl transfer` run)")
    episodes, ckpt = int(opts.get("--episodes", 3)), opts.get("--checkpoint") or None
    res = {"date": time.strftime("%Y-%m-%d %H:%M"), "run": run,
           "what": f"{episodes} episodes each of the run's policy and the built-in expert from the tuning positions "
                   f"{SEED:,} + j; Σ learner = Σ of Reward.policy_reward over the episode (what the new policy was "
                   f"trained on: r̂ / σ, the absorbing tail on a fall), the frozen reward of "
                   f"{ckpt or 'the latest checkpoint'}. Made with `python experiments/reopt_diagnose.py "
                   f"{' '.join(argv)}`.",
           "rows": [r for s in sessions for r in diagnose(s, run, episodes, ckpt)]}
    write_results(res, out, write_md)


if __name__ == "__main__":
    main(sys.argv[1:])
