"""Issue 56, item 3: what a PPO training iteration costs in floating-point work, beside this CPU's matmul peak.

For GAIL and SEAIRL on Hopper with the preset's defaults (8 environments × 256 steps; PPO at the fine-tuning rates),
the work of one full update (PPO epochs, discriminator, Ω and Φ) by torch's FLOP counter, its wall time (median of
``repeats`` updates on the same rollout), the rollout's time, the raw simulator's rate with the same environments,
and a single-thread float32 [rows, 256] × [256, 256] matmul's rate; then the update time a 0.5 ratio would need.
One thread, run with nothing else on the machine.
    OMP_NUM_THREADS=1 python experiments/ppo_update_flops.py OUT"""
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

from _common import write_results


def matmul_gflops(rows: int, reps: int = 2000) -> float:
    a, b = torch.randn(rows, 256), torch.randn(256, 256)
    for _ in range(20):
        a @ b
    t = time.perf_counter()
    for _ in range(reps):
        a @ b
    return 2 * rows * 256 * 256 * reps / (time.perf_counter() - t) / 1e9


def measure(algo: str, repeats: int = 5) -> dict:
    import copy

    import seairl.core.ppo as P
    from seairl.bench.throughput import make_trainer, raw_rate
    from seairl.data.demos import collect_demos, save_demos
    demos = Path("/tmp/seairl-bench/hopper_demos.npz")
    if not demos.exists():
        save_demos(collect_demos("hopper", 2, progress=False), demos)
    tr = make_trainer(algo, "hopper", str(demos), 8, "sync", "ppo")
    raw = statistics.median(raw_rate(tr.suite, 8, "sync", 4096) for _ in range(3))
    rollouts, updates = [], []
    for _ in range(repeats):
        t0 = time.perf_counter(); b = tr.collect(); t1 = time.perf_counter()
        tr.update(b); t2 = time.perf_counter()
        rollouts.append(t1 - t0); updates.append(t2 - t1)
    state = copy.deepcopy(tr.learner.state_dict())          # (the counted update changes nothing that is timed after it)
    ppo_flops, orig = {}, P.ppo_update

    def counted(*a, **k):
        with FlopCounterMode(display=False) as fc:
            out = orig(*a, **k)
        ppo_flops["n"] = fc.get_total_flops()
        return out
    P.ppo_update = counted
    try:
        with FlopCounterMode(display=False) as fc:
            tr.update(tr.collect())
    finally:
        P.ppo_update = orig
        tr.learner.load_state_dict(state)
        tr.collector.close()
    n = tr.cfg.num_envs * tr.cfg.rollout_steps
    upd, roll = statistics.median(updates), statistics.median(rollouts)
    return {"algo": algo, "batch": n, "ppo_epochs": tr.cfg.ppo_epochs, "minibatch": tr.cfg.minibatch_size,
            "update_gflop": fc.get_total_flops() / 1e9, "ppo_epochs_gflop": ppo_flops["n"] / 1e9,
            "update_s": upd, "rollout_s": roll, "raw_steps_per_s": raw, "ratio": n / raw / (upd + roll),
            "update_gflops_effective": fc.get_total_flops() / 1e9 / upd,
            "update_s_for_ratio_0.5": 2 * n / raw - roll}


def main(out: Path) -> None:
    torch.set_num_threads(1)
    peak = {r: matmul_gflops(r) for r in (256, 512)}
    rows = [measure(a) for a in ("gail", "seairl")]
    res = {"what": __doc__.split("\n\n")[0], "date": time.strftime("%Y-%m-%d %H:%M"),
           "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, one thread, nothing else running",
           "matmul_gflops": peak, "rows": rows}

    def md(res, path):
        pk = max(res["matmul_gflops"].values())
        lines = [f"# What a PPO iteration costs, beside the matmul peak ({res['date']})", "", res["what"] + ".",
                 f"Machine: {res['machine']}. Single-thread float32 matmul [256 / 512, 256] × [256, 256]: "
                 + " / ".join(f"{v:.0f}" for v in res["matmul_gflops"].values()) + " GFLOP/s. Made with "
                 "`OMP_NUM_THREADS=1 python experiments/ppo_update_flops.py`.", "",
                 "| algo | batch | PPO epochs × minibatch | update GFLOP (of it PPO) | update s | effective GFLOP/s | "
                 "rollout s | raw steps/s | ratio | update s a 0.5 ratio needs | GFLOP/s that needs (of the peak) |",
                 "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in res["rows"]:
            need = r["update_s_for_ratio_0.5"]
            g = r["update_gflop"] / need if need > 0 else float("inf")
            lines.append(f"| {r['algo']} | {r['batch']} | {r['ppo_epochs']} × {r['minibatch']} | {r['update_gflop']:.1f} "
                         f"({r['ppo_epochs_gflop']:.1f}) | {r['update_s']:.3f} | {r['update_gflops_effective']:.0f} | "
                         f"{r['rollout_s']:.3f} | {r['raw_steps_per_s']:,.0f} | {r['ratio']:.2f} | {need:.3f} | "
                         f"{g:.0f} ({g / pk:.0%}) |")
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
