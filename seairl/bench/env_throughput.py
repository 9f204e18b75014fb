"""Raw environment steps per second, random actions: the physical limit for training.

For every suite: one worker (``SyncVectorEnv`` with 1 environment, in-process)
and two workers (``AsyncVectorEnv`` with 2 environments, one subprocess each).
Each configuration is timed ``repeats`` times for ``seconds``; the median is reported.
"""
from __future__ import annotations

import json
import os
import platform
import statistics
import time
from pathlib import Path



def prebuild(suite, envs) -> None:
    """Build every scenario's simulator up front so construction is not timed (Meta-World)."""
    from seairl.envs import MetaWorldEnv
    if suite.builder is MetaWorldEnv:
        envs.call("prebuild")


def steps_per_second(suite, workers: int, seconds: float) -> float:
    mode = "sync" if workers == 1 else "async"
    envs = suite.make_vec(workers, seed=0, mode=mode)
    envs.reset(seed=0)
    prebuild(suite, envs)
    envs.action_space.seed(0)
    for _ in range(20):                       # warm-up (lazy scenario construction, spawn)
        envs.step(envs.action_space.sample())
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        envs.step(envs.action_space.sample())
        n += workers
    rate = n / (time.perf_counter() - t0)
    envs.close()
    return rate


def main(out: Path, seconds: float = 5.0, repeats: int = 3) -> dict:
    from seairl.envs import SUITES

    rows = []
    for name, suite in SUITES.items():
        for workers in (1, 2):
            rates = [steps_per_second(suite, workers, seconds) for _ in range(repeats)]
            rows.append({"suite": name, "workers": workers, "median_steps_per_s": statistics.median(rates),
                         "all_steps_per_s": rates})
            print(f"{name:7s} workers={workers} {statistics.median(rates):9.0f} steps/s", flush=True)
    res = {"what": "raw env steps/s, random actions", "seconds": seconds, "repeats": repeats,
           "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
                       "python": platform.python_version()},
           "date": time.strftime("%Y-%m-%d %H:%M"), "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    md = ["| suite | 1 worker (steps/s) | 2 workers (steps/s) |", "|---|---:|---:|"]
    for name in SUITES:
        r = {row["workers"]: row["median_steps_per_s"] for row in rows if row["suite"] == name}
        md.append(f"| {name} | {r[1]:.0f} | {r[2]:.0f} |")
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    return res
