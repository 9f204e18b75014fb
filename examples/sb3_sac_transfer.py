"""Train Stable-Baselines3's SAC on an ML5 transfer scenario through a session's learned reward.

    python examples/sb3_sac_transfer.py sessions/reproduce-small/seairl-ml5-s0 --scenario door-lock-v3 --steps 20000

The environment is the transfer scenario wrapped in ``seairl.LearnedReward``: SB3 sees the session's
reward (r̂ / σ, what phase 1's learner optimised; the environment's reward stays in
``info["env_reward"]``) and an observation with the frozen posterior's one-hot c appended, so its
policy can condition on the sub-task. The script checks, on SAC's own replay buffer, that every
reward SB3 learned from is the one the session's reward function gives for that transition, and
prints the success of SB3's deterministic policy on a few episodes.
"""
from __future__ import annotations

import argparse

import numpy as np


class Record:
    """Keeps (reward served, r̂, env reward, σ·reward check) of every step the learner took."""

    def __init__(self):
        self.rewards, self.r_hat, self.env = [], [], []


def main(argv=None) -> dict:
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger

    import seairl
    from seairl.envs import get_suite
    from seairl.io.sessions import read_config

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("session", help="a session trained on ml5")
    ap.add_argument("--scenario", default="door-lock-v3", help="an ML5 transfer scenario")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--learning-starts", type=int, default=1_000)
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    suite = get_suite(read_config(args.session).suite)
    if args.scenario not in suite.transfer_scenarios:
        raise SystemExit(f"error: --scenario {args.scenario} is not a transfer scenario of {suite.name} "
                         f"({', '.join(suite.transfer_scenarios)})")
    rec = Record()

    class Log(gym.Wrapper):
        def step(self, a):
            out = super().step(a)
            rec.rewards.append(out[1]); rec.r_hat.append(out[4]["r_hat"]); rec.env.append(out[4]["env_reward"])
            return out

    learned = seairl.LearnedReward.from_session(args.session, env=suite.make_env(args.scenario, seed=args.seed,
                                                                                   transfer=True))
    env = Log(learned)
    model = SAC("MlpPolicy", env, learning_starts=min(args.learning_starts, args.steps), verbose=0, seed=args.seed,
                device="cpu", buffer_size=max(args.steps, 1_000))
    model.set_logger(Logger(folder=None, output_formats=[]))   # else SB3 makes an empty $TMPDIR/SB3-<date> folder
    model.learn(args.steps)
    n = model.replay_buffer.pos if not model.replay_buffer.full else model.replay_buffer.buffer_size
    in_buffer = model.replay_buffer.rewards[:n, 0]
    sigma = learned.reward.sigma
    # SB3 learned from the wrapper's reward, which is the session's r̂ / σ (no termination in Meta-World)
    np.testing.assert_allclose(in_buffer, np.asarray(rec.rewards[:n], np.float32), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(in_buffer, np.asarray(rec.r_hat[:n], np.float32) / sigma, rtol=1e-4, atol=1e-5)
    success = []
    for j in range(args.eval_episodes):
        obs, _ = learned.reset(seed=10_000 + j)
        done, s = False, 0.0
        while not done:
            obs, _, term, trunc, info = learned.step(model.predict(obs, deterministic=True)[0])
            s = max(s, float(info.get("success", 0.0)))
            done = term or trunc
        success.append(s)
    out = {"scenario": args.scenario, "steps": args.steps, "transitions_checked": int(n),
           "mean_reward_seen": float(np.mean(in_buffer)), "mean_env_reward": float(np.mean(rec.env[:n])),
           "success": float(np.mean(success))}
    print(out)
    return out


if __name__ == "__main__":
    main()
