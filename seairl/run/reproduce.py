"""The reproduction grid (``seairl reproduce``): algorithms x suites x seeds, one session each, on Ray.

Each session is one Ray task (``num_cpus=1``) that trains with the budget's settings, runs the
final evaluation and, on ML5, the transfer phase, then writes ``reproduce.json`` into its
session folder. A session with a ``reproduce.json`` of the same budget is skipped, so an
interrupted grid resumes where it stopped; a session interrupted mid-training resumes from its
last checkpoint. A failed task is retried once by Ray (``max_retries=1, retry_exceptions=True``);
a second failure is reported in ``grid.json`` and on the console, never dropped.

Layout::

    <sessions_dir>/reproduce-<budget>/
        grid.json                          budget, machine, wall time, per-session outcome, failures
        <algo>-<suite>-s<seed>/            an ordinary session (the workbench reads it)
    <sessions_dir>/reproduce-<budget>-sac/ the same with ``--learner sac`` (BC is the same; ML5's
                                           transfer phase runs PPO with PPO's rollout settings)
            reproduce.json                 the session's final numbers (what ``seairl report`` reads)
            eval/final.json                final evaluation (train scenarios)
            transfer/phase1/               ML5: the transfer run (evals.parquet, metrics.parquet)
"""
from __future__ import annotations

import dataclasses
import json
import os
import platform
import time
from pathlib import Path

from ..core.config import ALL_ALGOS, BUDGETS, SUITE_ORDER, Budget, ConfigError, preset

# rough training env steps/s on one core (measured here, README): only for the ETA and for
# starting the longest sessions first
_TRAIN_RATE = {"hopper": 2500, "walker": 2300, "fetch": 450, "mt10": 1400, "ml5": 1700}
_FIXED_S = 15.0     # start-up, pretraining and evaluation per session (rough)
# per learner where it, not the suite, sets the rate: --learner sac's one gradient step per env step
# dominates (Hopper, 2 sessions on 2 cores, 2026-12-15: 85-100 env steps/s per session; every suite)
_LEARNER_RATE = {"sac": 90}


@dataclasses.dataclass(frozen=True)
class Job:
    algo: str
    suite: str
    seed: int
    budget: str
    grid_dir: str
    demos: str
    learner: str = "ppo"

    @property
    def name(self) -> str:
        return f"{self.algo}-{self.suite}-s{self.seed}"

    @property
    def root(self) -> Path:
        return Path(self.grid_dir) / self.name

    def config(self):
        b = BUDGETS[self.budget]
        over = dict(b.overrides.get("all", {}))
        if self.algo != "bc":
            over.update(b.overrides.get(self.learner, {}), learner=self.learner)
        else:                   # BC keeps PPO's fields whatever the grid's learner
            over.update(b.overrides.get("ppo", {}))
        if self.algo == "bc":
            over.update(b.overrides.get("bc", {}))
            over["steps"] = 0
        else:
            over["steps"] = b.steps[self.suite]
        over.update(suite=self.suite, seed=self.seed, session=self.name, sessions_dir=self.grid_dir,
                    demos=self.demos, eval_episodes=curve_episodes(b, self.suite))
        cfg = preset(self.algo, **over)
        if b.max_random_negatives is not None and cfg.disc_random_negatives > b.max_random_negatives:
            cfg.disc_random_negatives = b.max_random_negatives
        batch = cfg.num_envs * cfg.rollout_steps
        iters = max(1, -(-cfg.steps // batch))
        cfg.eval_every = max(1, iters // (b.evals + 1)) if b.evals else 0
        cfg.checkpoint_every = max(1, min(cfg.checkpoint_every, iters // 4 or 1))
        return cfg

    def cost_s(self) -> float:
        b = BUDGETS[self.budget]
        steps = 0 if self.algo == "bc" else b.steps[self.suite]
        transfer = b.transfer_steps if self.suite == "ml5" else 0
        rate = _TRAIN_RATE[self.suite] if self.algo == "bc" else _LEARNER_RATE.get(self.learner, _TRAIN_RATE[self.suite])
        return _FIXED_S + steps / rate + transfer / _TRAIN_RATE[self.suite]


def final_episodes(budget: Budget, suite: str) -> int:
    """Episodes per train scenario of the final evaluation and of the start's beside it: the budget's
    ``final_episodes``, but at least ``budget.min_final_episodes`` per suite (spread over its scenarios)."""
    return _per_scenario(suite, budget.final_episodes, budget.min_final_episodes)


def paired_start(root: Path, final: dict, episodes: int, seed: int) -> dict:
    """The first checkpoint (the adversarial phase's start: the pretrained policy) evaluated on the final
    evaluation's positions (``eval/start.json``), and end − start paired per episode: the mean and its standard
    error over the suite's episodes (evaluation noise of this one seed). Metric: return on the locomotion
    suites, success elsewhere (the report's)."""
    import numpy as np

    from ..io.sessions import checkpoint_name, list_checkpoints
    from ..training.evaluation import evaluate_session

    first = list_checkpoints(root)[0].name
    if first != checkpoint_name(0):
        raise RuntimeError(f"{root}: its first checkpoint is {first}, not the start {checkpoint_name(0)}")
    start = evaluate_session(root, checkpoint=first, episodes=episodes, seed=seed, name="start", overwrite=True)
    key = "return" if final["metric"] == "return" else "success"
    a = [(e["scenario"], e[key]) for e in start["per_episode"]]
    b = [(e["scenario"], e[key]) for e in final["per_episode"]]
    if [x for x, _ in a] != [x for x, _ in b]:
        raise RuntimeError(f"{root}: the start's and the final evaluation's episodes do not pair")
    d = np.array([y for _, y in b]) - np.array([x for _, x in a])
    score = (lambda ev: ev["mean_return"]) if key == "return" else (lambda ev: ev["mean_success_rate"])
    return {"start_checkpoint": first, "start_score": float(score(start)), "end_score": float(score(final)),
            "end_minus_start": float(d.mean()),
            "end_minus_start_se": float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan"),
            "paired_episodes": int(len(d))}


def curve_episodes(budget: Budget, suite: str) -> int:
    """Episodes per scenario of the in-training evaluations: the budget's, but at least
    ``budget.min_curve_episodes`` per suite (Fetch and the locomotion suites have one scenario:
    3 episodes of it make the start/peak/end of the report ±0.3 of success)."""
    return _per_scenario(suite, budget.eval_episodes, budget.min_curve_episodes)


def _per_scenario(suite: str, per_scenario: int, per_suite: int) -> int:
    """Episodes per scenario: ``per_scenario``, but at least ``per_suite`` spread over the suite's scenarios."""
    from ..envs import get_suite
    return max(per_scenario, -(-per_suite // len(get_suite(suite).scenarios)))


def demos_path(grid_dir: Path, budget: Budget, suite: str) -> Path:
    """The budget's demonstrations of ``suite``: data/<suite>_demos.npz at the default 20
    episodes per scenario (the file `seairl train` makes), else a file of its own."""
    if budget.demo_episodes == 20:
        return Path("data").absolute() / f"{suite}_demos.npz"
    return Path("data").absolute() / f"{suite}_demos_{budget.demo_episodes}ep.npz"


def grid_folder(sessions_dir: Path, budget: str, learner: str = "ppo") -> Path:
    """``<sessions_dir>/reproduce-<budget>`` (PPO, the paper's learner) or ``…-<budget>-sac``."""
    from ..core.learners import learner_suffix
    return (Path(sessions_dir) / (f"reproduce-{budget}" + learner_suffix(learner))).absolute()


def make_jobs(budget: str, suites, algos, seeds: int, grid_dir: Path, learner: str = "ppo") -> list[Job]:
    if budget not in BUDGETS:
        raise ConfigError(f"--budget {budget!r} is unknown; valid: {', '.join(BUDGETS)}")
    b = BUDGETS[budget]
    for s in suites:
        if s not in SUITE_ORDER:
            raise ConfigError(f"--suites: {s!r} is unknown; valid: {', '.join(SUITE_ORDER)}")
    for a in algos:
        if a not in ALL_ALGOS:
            raise ConfigError(f"--algos: {a!r} is unknown; valid: {', '.join(ALL_ALGOS)}")
    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1 (got {seeds})")
    from ..core.config import check_learner
    check_learner(learner)
    jobs = [Job(a, s, seed, budget, str(grid_dir.absolute()), str(demos_path(grid_dir, b, s)), learner)
            for s in suites for a in algos for seed in range(seeds)]
    for j in jobs:
        j.config()          # every config validates before anything starts
    return jobs


def read_done(job: Job) -> dict | None:
    """The session's ``reproduce.json`` if it finished under this budget, else None."""
    p = job.root / "reproduce.json"
    if not p.exists():
        return None
    try:
        d = json.loads(p.read_text())
    except json.JSONDecodeError:
        return None
    from ..core.learners import DEFAULT_LEARNER     # (records written before --learner existed: PPO's)
    return d if d.get("budget") == job.budget and d.get("learner", DEFAULT_LEARNER) == job.learner else None


# ---------------------------------------------------------------------------- one session (a Ray task)
def _injected_fault(name: str, attempt: int) -> None:
    """Fault injection for the tests of retry and failure reporting: ``SEAIRL_GRID_FAULT`` is a
    comma-separated list of session names that fail on their first attempt (``name``) or on
    every attempt (``name!``)."""
    for item in filter(None, os.environ.get("SEAIRL_GRID_FAULT", "").split(",")):
        if item == f"{name}!" or (item == name and attempt == 1):
            raise RuntimeError(f"injected fault in {name} (attempt {attempt}; SEAIRL_GRID_FAULT)")


def run_job(job: Job) -> dict:
    """Train (or resume) one session, evaluate it, transfer on ML5, write ``reproduce.json``."""
    from ..training.evaluation import evaluate_session
    from ..io.sessions import read_config, write_json
    from ..training.trainer import Trainer

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    t0 = time.time()
    done = read_done(job)
    if done is not None:
        return done
    b = BUDGETS[job.budget]
    cfg = job.config()
    root = job.root
    # beside the session, not in it: a session folder is only ever written by its trainer
    attempts_file = root.parent / ".attempts" / f"{job.name}.json"
    attempts = 1 + (json.loads(attempts_file.read_text())["attempts"] if attempts_file.exists() else 0)
    write_json(attempts_file, {"attempts": attempts})
    _injected_fault(job.name, attempts)
    if (root / "config.json").exists():
        # half-trained (or killed before its first checkpoint): Trainer.resume continues / restarts it
        old = read_config(root)
        if (old.algo, old.suite, old.seed, old.steps) != (cfg.algo, cfg.suite, cfg.seed, cfg.steps):
            raise ConfigError(f"session {root} exists with another configuration "
                              f"({old.algo}/{old.suite}/seed {old.seed}/{old.steps} steps); move it away")
        tr = Trainer.resume(root, progress=False)
    else:
        tr = Trainer(cfg, progress=False)
    tr.train()
    # a retried session may hold the results of its failed attempt: replaced (moved to .trash/)
    n_final = final_episodes(b, job.suite)
    final = evaluate_session(root, episodes=n_final, seed=3_000_000, name="final", overwrite=True)
    out = {"algo": job.algo, "suite": job.suite, "seed": job.seed, "budget": job.budget, "session": job.name,
           "learner": job.learner,
           "steps": cfg.steps, "final_episodes": n_final, "metric": final["metric"],
           "mean_return": final["mean_return"], "std_return": final["std_return"],
           "success_rate": final["mean_success_rate"],
           "per_scenario": {k: v["success_rate"] for k, v in final["scenarios"].items()},
           "per_scenario_return": {k: v["mean_return"] for k, v in final["scenarios"].items()},
           "attempts": attempts}
    if job.suite == "ml5" and job.algo == "bc":
        # BC learns no reward, so there is nothing to transfer: its ML5 number is the cloned
        # policy run zero-shot on the transfer scenarios
        zs = evaluate_session(root, episodes=b.final_episodes, seed=2_000_000, transfer=True, name="final-transfer",
                              overwrite=True)
        out.update(transfer_steps=0, transfer_initial_success=zs["mean_success_rate"],
                   transfer_success=zs["mean_success_rate"],
                   transfer_per_scenario={k: v["success_rate"] for k, v in zs["scenarios"].items()})
    elif job.suite == "ml5" and b.transfer_steps:
        from ..training.transfer import transfer
        from ..core.config import transfer_config
        tc = transfer_config(cfg, "ppo", "phase1")
        n_iter = max(1, -(-b.transfer_steps // (tc.num_envs * tc.rollout_steps)))
        res = transfer(root, steps=b.transfer_steps, init="phase1", seed=job.seed, progress=False,
                       eval_every=max(1, n_iter // (b.evals + 1)), eval_episodes=b.eval_episodes,
                       final_episodes=b.final_episodes, overwrite=True)
        import pandas as pd
        ev = pd.read_parquet(root / "transfer" / "phase1" / "evals.parquet")
        last = ev[ev["iteration"] == ev["iteration"].max()]
        out.update(transfer_steps=b.transfer_steps, transfer_initial_success=res["initial_success"],
                   transfer_success=res["final_success"],
                   transfer_per_scenario=dict(zip(last["scenario"], last["success_rate"].astype(float))))
    if job.algo != "bc":        # how far the adversarial phase moved the policy from its start (issue 12)
        from ..training.evaluation import policy_movement
        out["moved_from_start"] = policy_movement(root)
        out.update(paired_start(root, final, n_final, seed=3_000_000))
    out["wall_s"] = time.time() - t0
    out["code_commit"] = _machine().get("code_commit")      # per session: a grid's invocations may span commits
    write_json(root / "reproduce.json", out)
    return out


# ---------------------------------------------------------------------------- the grid (driver)
def _machine() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import subprocess

    import torch
    here = Path(__file__).resolve().parent.parent
    commit = os.environ.get("SEAIRL_GIT_COMMIT", "")
    if not commit:
        try:
            commit = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                                    text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            commit = ""
    return {"code_commit": commit or "unknown", "cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "torch": torch.__version__}


def _progress_of(job: Job) -> float:
    """Fraction of the job done, from its session's status (0 if not started)."""
    if read_done(job) is not None:
        return 1.0
    p = job.root / "status.json"
    if not p.exists():
        return 0.0
    try:
        st = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return 0.0
    b = BUDGETS[job.budget]
    steps = 0 if job.algo == "bc" else b.steps[job.suite]
    total = steps + (b.transfer_steps if job.suite == "ml5" else 0)
    if not total:
        return 0.5
    return min(0.95, st.get("env_steps", 0) / total)


def _missing_demos(jobs: list[Job]) -> dict[str, str]:
    """{suite: path} of the demonstration files still to make; an existing file is validated (a
    broken one, or one that does not hold the budget's demonstrations — another episode count,
    subsampled, fewer scenarios — is an error naming it, before any session starts)."""
    from ..data.demos import check_made_demos

    need = {}
    for j in jobs:
        if Path(j.demos).exists():
            check_made_demos(j.demos, j.suite, BUDGETS[j.budget].demo_episodes)
        else:
            need[j.suite] = j.demos
    return need


def _ensure_demos(ray, jobs: list[Job], budget: Budget, bar_write) -> None:
    """Make the missing demonstration files (one Ray task per suite) before any session starts."""
    from ..data.demos import collect_demos, save_demos

    def make(suite: str, path: str, n: int) -> str:
        save_demos(collect_demos(suite, n, progress=False), Path(path))
        return path

    need = _missing_demos(jobs)
    if not need:
        return
    bar_write(f"making demonstrations for {', '.join(need)} ({budget.demo_episodes} episodes per scenario)")
    task = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=True)(make)
    ray.get([task.remote(s, p, budget.demo_episodes) for s, p in need.items()])


def _account_wall_time(grid: dict, run_start: float) -> None:
    """The current run's wall time so far, and the total over every run of this grid."""
    grid["runs"][-1]["wall_s"] = time.time() - run_start
    grid["wall_s_total"] = sum(r.get("wall_s", 0.0) for r in grid["runs"])


def _run_in_process(todo: list[Job], budget: Budget, record, say) -> None:
    """``workers=0``: every session in this process, one after another, without Ray (for a
    debugger, and for machines where Ray cannot start). A failed session is retried once, as
    Ray's ``max_retries=1`` does; sessions share the process (each seeds its own RNGs)."""
    from ..data.demos import collect_demos, save_demos

    for suite, path in _missing_demos(todo).items():
        say(f"making demonstrations for {suite} ({budget.demo_episodes} episodes per scenario)")
        save_demos(collect_demos(suite, budget.demo_episodes, progress=False), Path(path))
    for j in todo:
        for attempt in (1, 2):
            try:
                res = run_job(j)
            except Exception as e:              # noqa: BLE001 — retried once, then reported
                if attempt == 2:
                    record(j, None, e)
                continue
            record(j, res, None)
            break


def run_grid(budget: str = "small", suites=SUITE_ORDER, algos=ALL_ALGOS, seeds: int | None = None,
             workers: int = 2, ray_address: str = "", sessions_dir: Path = Path("sessions"),
             progress: bool = True, learner: str = "ppo") -> dict:
    """Run (or resume) the grid; returns the content of ``grid.json``."""
    from tqdm.auto import tqdm

    from ..io.sessions import write_json

    b = BUDGETS.get(budget)
    if b is None:
        raise ConfigError(f"--budget {budget!r} is unknown; valid: {', '.join(BUDGETS)}")
    seeds = seeds or b.seeds
    grid_dir = grid_folder(sessions_dir, budget, learner)
    jobs = make_jobs(budget, suites, algos, seeds, grid_dir, learner)
    grid_dir.mkdir(parents=True, exist_ok=True)
    grid_file = grid_dir / "grid.json"
    grid = json.loads(grid_file.read_text()) if grid_file.exists() else {}
    table = json.loads(json.dumps(dataclasses.asdict(b)))
    descriptive = {"name", "purpose", "seeds"}       # words and the default seed count: no session changes with them
    had = grid.get("budget_table")
    diff = sorted(k for k in (set(table) | set(had or {})) - descriptive if had is not None and had.get(k) != table.get(k))
    if diff:
        raise ConfigError(f"{grid_file}: this grid's sessions were made with another table for budget {budget!r} "
                          f"(differs in {', '.join(diff)}); its finished sessions would be reported under today's. "
                          f"Move the grid folder away or give another --sessions-dir.")
    machine = _machine()
    grid.update(budget=budget, learner=learner, budget_table=table, machine=machine, workers=workers,
                ray_address=ray_address or "local")
    grid.setdefault("sessions", {})
    grid.setdefault("runs", [])
    run_start = time.time()
    grid["runs"].append({"started": time.strftime("%Y-%m-%d %H:%M:%S"), "suites": list(suites),
                         "algos": list(algos), "seeds": seeds, "code_commit": machine.get("code_commit")})
    todo = [j for j in jobs if read_done(j) is None]
    skipped = len(jobs) - len(todo)
    for j in jobs:
        if read_done(j) is not None:
            grid["sessions"].setdefault(j.name, {"state": "done"})
    write_json(grid_file, grid)
    say = tqdm.write if progress else (lambda s: None)
    say(f"grid {grid_dir}: {len(jobs)} sessions ({skipped} already finished, {len(todo)} to run) "
        f"on {'Ray at ' + ray_address if ray_address else f'a local Ray instance with {workers} CPUs' if workers else 'this process (no Ray)'}")
    failures = []

    def record(j: Job, res: dict | None, err: BaseException | None) -> None:
        """One finished session (or its failure after the retry) into grid.json and the log."""
        if err is None:
            metric = (f"return {res['mean_return']:.1f}" if res["metric"] == "return"
                      else f"success {res['success_rate']:.2f}")
            if "transfer_success" in res:
                metric += f", transfer {res['transfer_success']:.2f}"
            grid["sessions"][j.name] = {"state": "done", "wall_s": res["wall_s"], "attempts": res["attempts"]}
            say(f"done   {j.name:24s} {metric}  ({res['wall_s']:.0f} s"
                + (f", attempt {res['attempts']})" if res["attempts"] > 1 else ")"))
        else:
            msg = f"{type(err).__name__}: {str(err).strip().splitlines()[-1] if str(err).strip() else ''}"
            failures.append({"session": j.name, "error": msg})
            grid["sessions"][j.name] = {"state": "failed", "error": msg}
            say(f"FAILED {j.name:24s} after a retry: {msg}")
        _account_wall_time(grid, run_start)   # so an interrupted grid still counts it
        write_json(grid_file, grid)

    todo.sort(key=lambda j: -j.cost_s())                 # longest first: better packing
    if todo and workers == 0 and not ray_address:
        _run_in_process(todo, b, record, say)
    elif todo:
        import ray

        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        os.environ.setdefault("RAY_DEDUP_LOGS", "0")
        if ray_address:
            ray.init(address=ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                     object_store_memory=200 * 1024 ** 2,
                     runtime_env={"env_vars": {"OMP_NUM_THREADS": "1",
                                               "SEAIRL_RERUN": os.environ.get("SEAIRL_RERUN", "on")}})
        try:
            _ensure_demos(ray, todo, b, say)
            # max_calls=1: every session runs in a fresh worker process (no memory, MuJoCo or torch state
            # carried from one session into the next)
            task = ray.remote(num_cpus=1, max_calls=1, max_retries=1, retry_exceptions=True)(run_job)
            refs = {task.remote(j): j for j in todo}
            total = sum(j.cost_s() for j in todo)
            bar = tqdm(total=round(total), unit="est-s", desc=f"grid {budget}", disable=not progress,
                       bar_format="{l_bar}{bar}| [{elapsed}<{remaining}]{postfix}")
            finished_cost, shown = 0.0, 0.0
            pending = list(refs)
            while pending:
                ready, pending = ray.wait(pending, num_returns=1, timeout=5.0)
                for ref in ready:
                    j = refs[ref]
                    finished_cost += j.cost_s()
                    try:
                        record(j, ray.get(ref), None)
                    except Exception as e:      # noqa: BLE001 — reported, never dropped
                        record(j, None, e)
                running = [refs[r] for r in pending]
                partial = sum(_progress_of(j) * j.cost_s() for j in running)
                now = finished_cost + partial
                bar.update(max(0.0, round(now - shown)))
                shown += max(0.0, round(now - shown))
                active = [f"{j.name} {100 * _progress_of(j):.0f}%" for j in running if _progress_of(j) > 0]
                bar.set_postfix_str(f"{len(jobs) - len(pending) - len(failures)}/{len(jobs)} done"
                                    + (f"; {len(failures)} failed" if failures else "")
                                    + (f"; running {', '.join(active[:3])}" if active else ""))
            bar.close()
        finally:
            ray.shutdown()
    run = grid["runs"][-1]
    run.update(ran=len(todo), skipped=skipped, failed=failures)
    _account_wall_time(grid, run_start)
    latest = {f["session"]: f for r in grid["runs"] for f in r.get("failed", [])}   # a session failed twice: once
    grid["failures"] = [f for name, f in latest.items() if grid["sessions"].get(name, {}).get("state") == "failed"]
    write_json(grid_file, grid)
    say(f"grid {budget}: {len(todo) - len(failures)} ran, {skipped} skipped, {len(failures)} failed "
        f"in {run['wall_s'] / 60:.1f} min -> {grid_file}")
    return grid
