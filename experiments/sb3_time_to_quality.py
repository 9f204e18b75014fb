"""The reference row of the time-to-quality table (issue 56, item 4): Stable-Baselines3's SAC at its defaults
(2×256 actor and critics, batch 256, one gradient step per environment step, learning from step 100) on Hopper-v5's
own reward, from scratch, one thread. Every EVAL_EVERY environment steps it plays the deterministic policy for 10
episodes at the positions our in-training evaluation uses (``seairl.training.evaluation.evaluate_policy``'s seeds
1,000,000 + j, our suite's Hopper environment), and records the wall seconds and the training seconds (without the
evaluations). The crossing's wall time is the clock before the evaluation that crosses the target, as our sessions'
(``wall_time`` of that iteration). There is no evaluation after the last multiple of EVAL_EVERY: "final" is that one
(148,480 of 150,000 steps at the defaults). The seeds run one after another; BESIDE="..." says what ran on the other
core. One seed is the unit of resumption: a finished seed's row is kept in WORKDIR; a seed killed half-way starts
again.
    python experiments/sb3_time_to_quality.py WORKDIR OUT [--seeds=0,1,2] [--steps=150000] [--eval-every=5120] [--save]
--save also keeps each seed's final model as WORKDIR/seed{N}.zip (an expert for ``seairl demos --from-sb3``).
The target is 0.9 × the demonstrated return of WORKDIR/../ttq/demos.npz (the PPO rows' demonstrations; the SAC rows'
were made by the same command, with the same target) unless --demos=PATH names another file."""
import os
import sys
import time
from pathlib import Path

for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(v, "1")

import numpy as np

from _common import cached_row, pm, write_results
from time_to_quality_summary import expert_return

EVAL_SEED, EVAL_EPISODES = 1_000_000, 10


def evaluate(model, envs) -> float:
    """Mean return of ``model``'s deterministic policy over ``envs``, episode j from seed EVAL_SEED + j."""
    rets = []
    for j, env in enumerate(envs):
        obs, _ = env.reset(seed=EVAL_SEED + j)
        total, done = 0.0, False
        while not done:
            a, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(a)
            total, done = total + r, term or trunc
        rets.append(total)
    return float(np.mean(rets))


def run_seed(seed: int, steps: int, eval_every: int, save: Path | None = None) -> dict:
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from seairl.envs import get_suite
    torch.set_num_threads(1)
    suite = get_suite("hopper")
    envs = [suite.make_env(suite.all_scenarios[0], seed=j) for j in range(EVAL_EPISODES)]
    evals, clock = [], {"t0": time.perf_counter(), "eval_s": 0.0}

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every == 0:
                t = time.perf_counter()
                ret = evaluate(self.model, envs)
                clock["eval_s"] += time.perf_counter() - t
                wall = time.perf_counter() - clock["t0"]
                evals.append({"env_step": self.num_timesteps, "mean_return": ret, "wall_s": wall,
                              "train_s": wall - clock["eval_s"]})
                print(f"seed {seed} step {self.num_timesteps:,}: {ret:,.0f} ({wall:.0f} s)", flush=True)
            return True

    env = gym.make("Hopper-v5")
    model = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=steps, callback=Every())
    if save is not None:
        model.save(str(save))
    env.close()
    return {"seed": seed, "evals": evals, "final": evals[-1]["mean_return"], "best": max(e["mean_return"] for e in evals),
            "wall_total": time.perf_counter() - clock["t0"], "steps_total": steps}


def crossing(row: dict, target: float) -> dict:
    """The first evaluation of ``row`` at ≥ ``target``: its env steps, the wall clock before it (its own evaluation
    time taken off: the evaluations' cumulative time is wall − training at each one) and the training seconds."""
    prev_eval_s = 0.0
    for e in row["evals"]:
        eval_s = e["wall_s"] - e["train_s"]
        if e["mean_return"] >= target:
            return {"env_step": e["env_step"], "wall_s": e["wall_s"] - (eval_s - prev_eval_s), "train_s": e["train_s"]}
        prev_eval_s = eval_s
    return {"env_step": None, "wall_s": None, "train_s": None}


def write_md(res: dict, path: Path) -> None:
    rows = res["rows"]
    hit = [r for r in rows if r["env_step"] is not None]
    f = lambda k, xs=hit: pm([r[k] for r in xs], ",.0f", ",.0f")  # noqa: E731
    lines = [f"# Time to quality: Hopper, Stable-Baselines3's SAC on the environment's reward ({res['date']})", "",
             res["what"] + f". Machine: {res['machine']}. Made with `{res['made_with']}`.", "",
             "| learner | reached | env steps | wall (s) | training (s) | final return | budget (steps) | "
             "wall of the whole run (s) |", "|---|---:|---:|---:|---:|---:|---:|---:|",
             f"| SB3 SAC, Hopper's reward | {len(hit)} / {len(rows)} | {f('env_step')} | {f('wall_s')} | {f('train_s')} | "
             f"{f('final', rows)} | {rows[0]['steps_total']:,} | {f('wall_total', rows)} |", "",
             "Per seed (env steps, wall s at the target; — = not reached):", ""]
    for r in rows:
        at = f"{r['env_step']:,} steps, {r['wall_s']:.0f} s" if r["env_step"] is not None else "—"
        lines.append(f"- seed {r['seed']}: {at}; final {r['final']:,.0f}, best {r['best']:,.0f}")
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str]) -> None:
    from seairl.run.reproduce import _machine
    work, out = Path(argv[0]), Path(argv[1])
    save = "--save" in argv[2:]
    opts = dict(a.split("=", 1) for a in argv[2:] if a != "--save")
    seeds = [int(s) for s in opts.get("--seeds", "0,1,2").split(",")]
    steps, every = int(opts.get("--steps", 150_000)), int(opts.get("--eval-every", 5120))
    demos = Path(opts.get("--demos", work.parent / "ttq" / "demos.npz"))
    target = 0.9 * expert_return(demos)
    if every > steps:
        raise SystemExit(f"--eval-every={every} is more than --steps={steps}: no evaluation would run")
    work.mkdir(parents=True, exist_ok=True)
    rows = [cached_row(work / f"seed{s}.json", lambda s=s: run_seed(s, steps, every, work / f"seed{s}.zip" if save else None)) for s in seeds]
    rows = [{**r, **crossing(r, target)} for r in rows]
    mc = _machine()
    import stable_baselines3
    res = {"what": f"wall seconds to the first evaluation (10 deterministic episodes at the in-training evaluation's "
                   f"positions) ≥ 0.9 × the demonstrated return of {demos} ({target:,.0f}); Stable-Baselines3 "
                   f"{stable_baselines3.__version__}'s SAC at its defaults on Hopper-v5's own reward, from scratch, "
                   f"evaluation every {every:,} steps; wall: the clock before the crossing evaluation (the earlier evaluations included), training: without any evaluation",
           "target": target, "rows": rows, "date": time.strftime("%Y-%m-%d %H:%M"),
           "machine": f"{mc['cpu']}, {mc['cores']} cores, one thread, the seeds one after another"
                      + (f", beside {os.environ['BESIDE']}" if os.environ.get("BESIDE") else "") + "; torch "
                      f"{mc['torch']}, code {mc['code_commit'][:7]}",
           "made_with": os.environ.get("MADE_WITH") or "python experiments/sb3_time_to_quality.py " + " ".join(argv)}
    write_results(res, out, write_md)


if __name__ == "__main__":
    main(sys.argv[1:])
