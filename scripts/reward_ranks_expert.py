"""Does a finished AIRL-form session's learned reward rank the expert above the policy it trained?

For each session's last checkpoint (read only, nothing is written): the mean of f = r_ξ + γΦ' − Φ
(what the learner optimises per step, Eq. 13 without λ_q log Q; unscaled) over

* the final policy's own deterministic episodes (``--episodes``, seeds 1000, 1001, …),
* the expert's demonstration rows the session was trained on,

beside r̂ per step at the absorbing state s_a (what every step after a fall earns). Two orderings
follow from the three numbers: **falling pays** when r̂(s_a) is above f on the policy's own steps (a
fall ends the episode into a better tail), and **the expert ranks above the policy** when f on the
expert's rows is above f on its own steps (imitating is worth more per step than what it does).
With neither of these the policy's best choice is to stay alive doing what it does — e.g. the
Hopper standing still for 1,000 steps (its x travelled is printed).

    .venv/bin/python scripts/reward_ranks_expert.py sessions/bench-sac-eairl-scratch-*/eairl-sac-s? [--episodes 3]
"""
import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from seairl.core.adversarial import ExpertTransitions  # noqa: E402
from seairl.core.reward import Reward  # noqa: E402
from seairl.data.demos import load_training_demos  # noqa: E402
from seairl.envs import get_suite  # noqa: E402
from seairl.io.sessions import SessionError, load_models  # noqa: E402
from seairl.training.evaluation import run_episodes  # noqa: E402


def readings(session: Path, episodes: int) -> dict:
    m, cfg, st = load_models(session, None)
    if cfg.reward_form != "airl":
        raise SystemExit(f"error: {session}: reward_form is {cfg.reward_form!r}; this reads AIRL-form sessions")
    reward = Reward.from_checkpoint(m, cfg, st)
    suite = get_suite(cfg.suite)
    scenarios = suite.resolve_scenarios(cfg.scenarios or None)        # as the trainer reads them
    ex = ExpertTransitions.label(m, load_training_demos(cfg.demos, cfg.suite, scenarios), cfg.absorbing)
    with torch.no_grad():
        f_exp = reward.f(ex.as_transitions(m))
    own, ret, length, x = [], [], [], []
    for k in range(episodes):
        env = suite.make_env(scenarios[0], seed=1000 + k)
        out, tr = run_episodes(m, [env], [1_000_000], record=True)
        own.append(np.asarray(tr[0]["f"], dtype=np.float64))
        ret.append(out[0]["return"]); length.append(out[0]["length"])
        data = getattr(env.unwrapped, "data", None)
        x.append(float(data.qpos[0]) if data is not None else float("nan"))
        env.close()
    own = np.concatenate(own)
    return {"iteration": st["iteration"], "return": float(np.mean(ret)), "length": float(np.mean(length)),
            "x": float(np.mean(x)), "f_own": float(own.mean()), "f_expert": float(f_exp.mean()),
            "absorbing_r_hat": reward.absorbing_r_hat()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sessions", nargs="+", type=Path)
    ap.add_argument("--episodes", type=int, default=3)
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    print("| session | iteration | return | length | x travelled | f, own steps | f, expert rows | r̂(s_a) "
          "| falling pays | expert ranks above |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|---|")
    for s in args.sessions:
        if not (s / "config.json").exists():
            raise SystemExit(f"error: {s} is not a session folder (no config.json)")
        try:
            r = readings(s, args.episodes)
        except SessionError as e:
            raise SystemExit(f"error: {s}: {e}")
        yes = lambda b: "yes" if b else "no"      # noqa: E731
        print(f"| {s.parent.name}/{s.name} | {r['iteration']} | {r['return']:,.0f} | {r['length']:.0f} | {r['x']:.2f} "
              f"| {r['f_own']:.2f} | {r['f_expert']:.2f} | {r['absorbing_r_hat']:.2f} "
              f"| {yes(r['absorbing_r_hat'] > r['f_own'])} | {yes(r['f_expert'] > r['f_own'])} |", flush=True)


if __name__ == "__main__":
    main()
