"""Our SAC beside Stable-Baselines3's, in one run (issue 56): environment steps/s of GAIL with ``--learner sac`` on
Hopper from scratch (its discriminator updates included) and of SB3's SAC on Hopper's own reward, the same shapes
(2×256 actor and critics, batch 256, one gradient step per environment step; ours with its default environments
and rollout length, i.e. its updates in blocks of that many steps), one thread each, alternated
``repeats`` times so both see the same machine. Each rate is taken over ``steps`` environment steps after the
warm-up (the buffer filled past both learners' first update and one timed-out block run), so set-up is not counted.
Writes a results file (JSON + Markdown table).
"""
from __future__ import annotations

import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

WARMUP = 512
"""Environment steps both learners take before the timed window (SB3's ``learning_starts``; ours its warm-up)."""


def ours_rate(steps: int, demos: Path, seed: int = 0, warmup: int = WARMUP) -> float:
    """Env steps/s of our GAIL + SAC on Hopper over ``steps`` steps after :data:`WARMUP` (rollout + every update)."""
    import torch

    from seairl.core.config import preset
    from seairl.training.trainer import Trainer
    torch.set_num_threads(1)
    cfg = preset("gail", suite="hopper", learner="sac", init="scratch", bc_weight=0.0, demos=str(demos), seed=seed,
                 sac_warmup_steps=warmup, steps=warmup + steps + 4096, sessions_dir="/tmp/seairl-bench",
                 session="sac-vs-sb3", pretrain_max_steps=5, bc_iters=5)
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    batch = cfg.num_envs * tr.learner.rollout_steps            # environment steps per iteration
    for _ in range(math.ceil((warmup + 64) / batch)):            # past the first updates
        tr.update(tr.collect())
    n0, t0 = tr.env_steps, time.perf_counter()
    for _ in range(math.ceil(steps / batch)):
        tr.update(tr.collect())
    rate = (tr.env_steps - n0) / (time.perf_counter() - t0)
    tr.collector.close()
    return rate


def sb3_rate(steps: int, seed: int = 0, warmup: int = WARMUP) -> float:
    """Env steps/s of Stable-Baselines3's SAC on Hopper-v5's reward, the same shapes, over ``steps`` steps after
    :data:`WARMUP` + 64."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC
    torch.set_num_threads(1)
    env = gym.make("Hopper-v5")
    model = SAC("MlpPolicy", env, policy_kwargs=dict(net_arch=[256, 256]), batch_size=256, train_freq=1,
                gradient_steps=1, learning_starts=warmup, buffer_size=100_000, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=warmup + 64)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main(out: Path, steps: int = 2048, repeats: int = 3, warmup: int = WARMUP) -> dict:
    """``repeats`` pairs (ours, SB3's), back to back; the median of the per-pair ratios is the result."""
    from seairl.data.demos import collect_demos, save_demos
    demos = Path("/tmp/seairl-bench/hopper_demos.npz")
    if not demos.exists():
        demos.parent.mkdir(parents=True, exist_ok=True)
        save_demos(collect_demos("hopper", 2, progress=False), demos)
    pairs = []
    for i in range(repeats):
        ours, sb3 = ours_rate(steps, demos, seed=i, warmup=warmup), sb3_rate(steps, seed=i, warmup=warmup)
        pairs.append({"ours_steps_per_s": ours, "sb3_steps_per_s": sb3, "ratio": ours / sb3})
        print(f"pair {i}: ours {ours:.1f} steps/s ({1e3 / ours:.1f} ms/step), SB3 {sb3:.1f} ({1e3 / sb3:.1f} ms/step), "
              f"ratio {ours / sb3:.2f}", flush=True)
    med = lambda k: statistics.median(p[k] for p in pairs)
    res = {"what": "our GAIL + SAC on Hopper from scratch (discriminator updates included) vs Stable-Baselines3's SAC "
                   "on Hopper-v5's reward; 2x256 nets, batch 256, one gradient step per environment step, one thread, "
                   f"{steps} timed steps after {warmup} + 64 warm-up steps",
           "steps": steps, "repeats": repeats, "pairs": pairs, "median_ratio": med("ratio"),
           "median_ours_steps_per_s": med("ours_steps_per_s"), "median_sb3_steps_per_s": med("sb3_steps_per_s"),
           "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
           "date": time.strftime("%Y-%m-%d %H:%M")}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    md = [f"# Our SAC beside Stable-Baselines3's ({res['date']})", "", res["what"] + f"; {repeats} pairs run back to "
          f"back; machine: {res['machine']['cpus']} cores, {res['machine']['processor']}.", "",
          "| pair | ours steps/s | ours ms/step | SB3 steps/s | SB3 ms/step | ours / SB3 |", "|---:|---:|---:|---:|---:|---:|"]
    md += [f"| {i} | {p['ours_steps_per_s']:.1f} | {1e3 / p['ours_steps_per_s']:.1f} | {p['sb3_steps_per_s']:.1f} | "
           f"{1e3 / p['sb3_steps_per_s']:.1f} | {p['ratio']:.2f} |" for i, p in enumerate(pairs)]
    md += ["", f"Median ratio: **{res['median_ratio']:.2f}** (the issue's target: ≥ 2.0)."]
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    return res
