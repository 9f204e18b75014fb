"""Where the test that fails on today's reward takes its thresholds (issue 50): SEAIRL sessions with the default
recipe (everything but the budget and the evaluations as ``seairl train`` has it) on ML5's door-unlock and
button-press-topdown, 10 demonstrations each, STEPS environment steps, ``--disc-random-negatives NEG``; the random
policy's Σ of the learner's reward / the expert's on the reward check's positions (1 episode per rung). Prints a
JSON line per session (its wall time beside).
    PRETRAIN=N (default: the recipe's) caps the pretraining steps.
    python experiments/small_negatives_probe.py WORKDIR STEPS NEG [SEEDS...]"""
import json
import os
import sys
import time
from pathlib import Path

from seairl.analysis.reward_check import reward_check
from seairl.core.config import preset
from seairl.data.demos import collect_demos, save_demos
from seairl.training.trainer import Trainer

SCN = ("door-unlock-v3", "button-press-topdown-v3")
w = Path(sys.argv[1]); steps = int(sys.argv[2]); neg = int(sys.argv[3]); seeds = [int(s) for s in sys.argv[4:]] or range(3)
w.mkdir(parents=True, exist_ok=True)
if not (w / "demos.npz").exists():
    save_demos(collect_demos("ml5", 10, scenarios=SCN, progress=False), w / "demos.npz")
pre = {"pretrain_max_steps": int(os.environ["PRETRAIN"])} if os.environ.get("PRETRAIN") else {}
for seed in seeds:
    name = f"s{seed}-{steps}-neg{neg}" + (f"-pre{pre['pretrain_max_steps']}" if pre else "")
    cfg = preset("seairl", suite="ml5", scenarios=SCN, steps=steps, seed=seed, demos=str(w / "demos.npz"),
                 eval_every=1000, eval_episodes=1, sessions_dir=str(w / "sessions"), session=name,
                 disc_random_negatives=neg, **pre)
    t0 = time.time()
    if not (w / "sessions" / name / "checkpoints").exists():
        Trainer(cfg, progress=False).train()
    t1 = time.time()
    chk = reward_check(w / "sessions" / name, episodes=1, overwrite=True)
    sums = {}
    for e in chk["episodes"]:
        sums.setdefault(e["rung"], []).append(e["sum_learner"])
    mean = {k: sum(v) / len(v) for k, v in sums.items()}
    print(json.dumps({"seed": seed, "steps": steps, "neg": neg, "random": mean["random"], "expert": mean["expert"],
                      "ratio": mean["random"] / mean["expert"] if mean["expert"] else None,
                      "spearman": chk["summary"]["learner"]["spearman_return"],
                      "train_s": round(t1 - t0, 1), "check_s": round(time.time() - t1, 1)}), flush=True)
