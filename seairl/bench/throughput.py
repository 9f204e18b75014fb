"""Training throughput: env steps/s of full training iterations (rollout + every network
update) for each algorithm, beside the raw environment step rate of the same suite with
the same environments and worker processes (random actions). Writes a results file.
"""
from __future__ import annotations

import json
import os
import platform
import statistics
import time
from pathlib import Path



from .env_throughput import prebuild


def raw_rate(suite, num_envs: int, mode: str, steps: int) -> float:
    envs = suite.make_vec(num_envs, seed=0, mode=mode)
    envs.reset(seed=0)
    prebuild(suite, envs)
    envs.action_space.seed(0)
    for _ in range(max(steps // num_envs // 4, 50)):       # warm-up: lazy scenario construction
        envs.step(envs.action_space.sample())
    t0 = time.perf_counter()
    for _ in range(steps // num_envs):
        envs.step(envs.action_space.sample())
    rate = (steps // num_envs) * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


def training_rate(algo: str, suite_name: str, demos: str, iters: int, num_envs: int, mode: str) -> dict:
    from seairl.config import preset
    from seairl.trainer import Trainer

    cfg = preset(algo, suite=suite_name, demos=demos, vae_iters=5, num_envs=num_envs, env_mode=mode,
                 sessions_dir="/tmp/seairl-bench", session=f"{algo}-{suite_name}")
    tr = Trainer(cfg, progress=False)
    tr.pretrain(); tr._expert_tensors()
    prebuild(tr.suite, tr._make_envs())
    for _ in range(2):                                      # warm-up iterations
        tr.update(tr.collect())
    rates, t_roll, t_upd = [], [], []
    for _ in range(iters):
        t0 = time.perf_counter(); b = tr.collect(); t1 = time.perf_counter(); tr.update(b); t2 = time.perf_counter()
        rates.append(b.T * b.N / (t2 - t0)); t_roll.append(t1 - t0); t_upd.append(t2 - t1)
    tr.envs.close()
    return {"median_steps_per_s": statistics.median(rates), "all_steps_per_s": rates,
            "median_rollout_s": statistics.median(t_roll), "median_update_s": statistics.median(t_upd),
            "batch": cfg.num_envs * cfg.rollout_steps}


def main(out: Path, suites=("hopper", "mt10"), algos=("gail", "digail", "eairl", "seairl"),
         iters: int = 5, num_envs: int = 8, mode: str = "sync") -> dict:
    from seairl.envs import get_suite
    from seairl.data.demos import collect_demos, save_demos

    rows = []
    for sname in suites:
        demos = Path(f"/tmp/seairl-bench/{sname}_demos.npz")
        if not demos.exists():
            save_demos(collect_demos(sname, 2, progress=False), demos)
        suite = get_suite(sname)
        raw = statistics.median(raw_rate(suite, num_envs, mode, 8192) for _ in range(3))
        for algo in algos:
            r = training_rate(algo, sname, str(demos), iters, num_envs, mode)
            r.update(suite=sname, algo=algo, raw_env_steps_per_s=raw,
                     ratio=r["median_steps_per_s"] / raw)
            rows.append(r)
            print(f"{sname:6s} {algo:7s} train {r['median_steps_per_s']:7.0f} steps/s  raw {raw:7.0f}  "
                  f"ratio {r['ratio']:.2f}  (rollout {r['median_rollout_s']:.2f}s, update {r['median_update_s']:.2f}s)",
                  flush=True)
    res = {"what": "training iteration throughput vs raw env steps/s (same envs, same workers)",
           "num_envs": num_envs, "mode": mode, "iters": iters,
           "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
           "date": time.strftime("%Y-%m-%d %H:%M"), "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    md = ["| suite | algo | training steps/s | raw env steps/s | ratio |", "|---|---|---:|---:|---:|"]
    md += [f"| {r['suite']} | {r['algo']} | {r['median_steps_per_s']:.0f} | {r['raw_env_steps_per_s']:.0f} | "
           f"{r['ratio']:.2f} |" for r in rows]
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    return res
