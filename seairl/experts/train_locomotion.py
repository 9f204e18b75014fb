"""Train the Hopper / Walker2d RL experts with stable-baselines3 SAC (resumable).

This is the exact command that produced the shipped weights (see README, "Experts"):

    python -m seairl.experts.train_locomotion --suite hopper --steps 300000
    python -m seairl.experts.train_locomotion --suite walker --steps 1000000

It checkpoints model + replay buffer to ``experts_work/<suite>/`` every
``--checkpoint-every`` env steps (git-ignored), so a killed run resumes with the
same command, and exports the deterministic actor (tanh of the Gaussian mean) to
``seairl/experts/weights/<suite>_sac_actor.npz`` every time it evaluates, keeping
the best evaluated actor. The exported file is small (~300 KB) and is all the
runtime needs: stable-baselines3 is not imported when the expert acts.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

ENV_IDS = {"hopper": "Hopper-v5", "walker": "Walker2d-v5"}
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


def export_actor(model, path: Path, meta: dict) -> None:
    """Write the SAC actor (latent MLP + mean head) as plain numpy arrays, atomically."""
    actor = model.policy.actor
    arrays = {}
    linears = [m for m in actor.latent_pi if m.__class__.__name__ == "Linear"] + [actor.mu]
    for i, lin in enumerate(linears):
        arrays[f"W{i}"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"b{i}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    space = model.action_space
    arrays["action_low"] = np.asarray(space.low, np.float32)
    arrays["action_high"] = np.asarray(space.high, np.float32)
    arrays["meta"] = np.array(json.dumps(meta))
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def shipped_return(path: Path) -> float:
    """The evaluated mean return recorded in a shipped actor file (-inf if there is none)."""
    if not path.exists():
        return -np.inf
    with np.load(path) as z:
        return float(json.loads(str(z["meta"]))["eval_mean_return"])


def evaluate(model, env_id: str, episodes: int, seed: int) -> tuple[float, float]:
    import gymnasium as gym

    env = gym.make(env_id)
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done, total = False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            done = term or trunc
        returns.append(total)
    return float(np.mean(returns)), float(np.std(returns))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", choices=sorted(ENV_IDS), required=True)
    p.add_argument("--steps", type=int, default=300_000, help="total env steps (resumes towards this)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint-every", type=int, default=25_000)
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--workdir", type=Path, default=Path("experts_work"))
    args = p.parse_args()

    import torch
    torch.set_num_threads(1)
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger

    env_id = ENV_IDS[args.suite]
    work = args.workdir / args.suite
    work.mkdir(parents=True, exist_ok=True)
    ckpt, buf, log_path = work / "model.zip", work / "replay.pkl", work / "log.jsonl"
    env = gym.make(env_id)
    seed_file = work / "seed.json"           # the run in workdir is resumed only by the seed it started with
    if ckpt.exists():
        model = SAC.load(ckpt, env=env, device="cpu")
        # a workdir of before seed.json existed: the seed SB3 stored in the model
        had = json.loads(seed_file.read_text())["seed"] if seed_file.exists() else getattr(model, "seed", None)
        if had != args.seed:
            raise SystemExit(f"{work}: holds a run started with --seed {had}, not {args.seed}; resume it with "
                             f"--seed {had}, or give another --workdir")
        seed_file.write_text(json.dumps({"seed": args.seed}))
        if buf.exists():
            model.load_replay_buffer(buf)
        print(f"resumed {ckpt} at {model.num_timesteps} steps", flush=True)
    else:
        model = SAC("MlpPolicy", env, seed=args.seed, device="cpu", learning_starts=10_000, verbose=0)
        seed_file.write_text(json.dumps({"seed": args.seed}))
    # the shipped actor is only replaced by a better one: a fresh run on a new machine starts
    # from the shipped actor's evaluated return, not from -inf
    best = shipped_return(WEIGHTS_DIR / f"{args.suite}_sac_actor.npz")
    best_file = work / "best.json"
    if best_file.exists():
        best = max(best, json.loads(best_file.read_text())["mean_return"])
    print(f"the exported actor is replaced only above a mean return of {best:.0f}", flush=True)
    model.set_logger(Logger(folder=None, output_formats=[]))   # else SB3 makes an empty $TMPDIR/SB3-<date> folder
    t0 = time.time()
    while model.num_timesteps < args.steps:
        chunk = min(args.checkpoint_every, args.steps - model.num_timesteps)
        model.learn(total_timesteps=chunk, reset_num_timesteps=False, progress_bar=False)
        model.save(work / "model.tmp.zip")
        os.replace(work / "model.tmp.zip", ckpt)
        model.save_replay_buffer(work / "replay.tmp.pkl")
        os.replace(work / "replay.tmp.pkl", buf)
        mean, std = evaluate(model, env_id, args.eval_episodes, seed=10_000)
        rec = {"steps": model.num_timesteps, "mean_return": mean, "std_return": std,
               "wall_s": time.time() - t0}
        with open(log_path, "a") as f:
            f.write(json.dumps(rec) + "\n")
        print(json.dumps(rec), flush=True)
        if mean > best:
            best = mean
            meta = {"env_id": env_id, "algo": "SB3 SAC (MlpPolicy defaults, learning_starts=10000)",
                    "seed": args.seed, "steps": model.num_timesteps, "eval_mean_return": mean,
                    "eval_episodes": args.eval_episodes,
                    "command": f"python -m seairl.experts.train_locomotion --suite {args.suite} --steps {args.steps} "
                               f"--seed {args.seed}"}
            export_actor(model, WEIGHTS_DIR / f"{args.suite}_sac_actor.npz", meta)
            best_file.write_text(json.dumps(rec))


if __name__ == "__main__":
    main()
