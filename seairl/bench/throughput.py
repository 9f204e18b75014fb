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


def make_trainer(algo: str, suite_name: str, demos: str, num_envs: int, mode: str, learner: str = "ppo"):
    from seairl.core.config import LEARNER_FIELDS, preset
    from seairl.training.trainer import Trainer

    # a learner that warms up before its first update (SAC) updates in every timed iteration
    extra = {"sac_warmup_steps": 1} if "sac_warmup_steps" in LEARNER_FIELDS[learner] else {}
    cfg = preset(algo, suite=suite_name, demos=demos, pretrain_max_steps=5, bc_iters=5, num_envs=num_envs, env_mode=mode,
                 sessions_dir="/tmp/seairl-bench", session=f"{algo}-{suite_name}", learner=learner, **extra)
    tr = Trainer(cfg, progress=False)
    tr.pretrain()
    prebuild(tr.suite, tr.collector.start(tr.iteration))
    for _ in range(2):                                      # warm-up iterations
        tr.update(tr.collect())
    return tr


def time_iterations(tr, iters: int) -> tuple[list[float], list[float], list[float]]:
    """Env steps/s of ``iters`` full iterations (rollout + every update), and their two parts' seconds."""
    rates, t_roll, t_upd = [], [], []
    for _ in range(iters):
        t0 = time.perf_counter(); b = tr.collect(); t1 = time.perf_counter(); tr.update(b); t2 = time.perf_counter()
        rates.append(b.T * b.N / (t2 - t0)); t_roll.append(t1 - t0); t_upd.append(t2 - t1)
    return rates, t_roll, t_upd


def main(out: Path, suites=("hopper", "mt10"), algos=("gail", "digail", "eairl", "seairl"),
         iters: int = 3, repeats: int = 3, num_envs: int = 8, mode: str = "sync",
         learners=("ppo", "sac")) -> dict:
    """Per (suite, algo): ``repeats`` pairs of (raw env rate, ``iters`` training iterations) measured
    back to back, so each pair's ratio sees the same machine load; the median ratio is reported."""
    from seairl.envs import get_suite
    from seairl.data.demos import collect_demos, save_demos

    rows = []
    for sname in suites:
        demos = Path(f"/tmp/seairl-bench/{sname}_demos.npz")
        if not demos.exists():
            save_demos(collect_demos(sname, 2, progress=False), demos)
        suite = get_suite(sname)
        raw_steps = 4096
        for learner, algo in [(lr, a) for lr in learners for a in algos]:
            tr = make_trainer(algo, sname, str(demos), num_envs, mode, learner)
            raws, rates, t_roll, t_upd, ratios = [], [], [], [], []
            for _ in range(repeats):
                raw = raw_rate(suite, num_envs, mode, raw_steps)
                r, tro, tu = time_iterations(tr, iters)
                raws.append(raw); rates += r; t_roll += tro; t_upd += tu
                ratios.append(statistics.median(r) / raw)
            tr.collector.close()
            batch = tr.cfg.num_envs * tr.cfg.rollout_steps
            row = {"suite": sname, "algo": algo, "learner": learner, "median_steps_per_s": statistics.median(rates),
                   "raw_env_steps_per_s": statistics.median(raws), "ratio": statistics.median(ratios),
                   "all_ratios": ratios, "all_steps_per_s": rates, "all_raw_steps_per_s": raws,
                   "median_rollout_s": statistics.median(t_roll), "median_update_s": statistics.median(t_upd),
                   "batch": batch, "update_ms_per_env_step": 1e3 * statistics.median(t_upd) / batch}
            rows.append(row)
            print(f"{sname:6s} {algo:7s} {learner} train {row['median_steps_per_s']:7.0f} steps/s  raw {row['raw_env_steps_per_s']:7.0f}  "
                  f"ratio {row['ratio']:.2f} (pairs {', '.join(f'{x:.2f}' for x in ratios)}; rollout "
                  f"{row['median_rollout_s']:.2f}s, update {row['median_update_s']:.2f}s)", flush=True)
    res = {"what": "training iteration throughput vs raw env steps/s (same envs, same workers; "
                   "each ratio from a raw measurement and training iterations taken back to back)",
           "num_envs": num_envs, "mode": mode, "iters": iters, "repeats": repeats,
           "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
           "date": time.strftime("%Y-%m-%d %H:%M"), "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    md = ["| suite | algo | learner | training steps/s | raw env steps/s | ratio (median of pairs) | "
          "update s / iteration | update ms / env step |",
          "|---|---|---|---:|---:|---:|---:|---:|"]
    md += [f"| {r['suite']} | {r['algo']} | {r['learner']} | {r['median_steps_per_s']:.0f} | "
           f"{r['raw_env_steps_per_s']:.0f} | {r['ratio']:.2f} | {r['median_update_s']:.2f} | "
           f"{r['update_ms_per_env_step']:.2f} |" for r in rows]
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    return res
