"""What a transfer run's learned reward measures (issue 15 items 4-5), read from sessions.

* :func:`reward_correlation` — does the learned reward rank behaviour like the task does? On
  transfer-scenario rollouts of the scripted expert, the phase-1 policy run zero-shot and a transfer
  run's trained policy (``transfer/<name>/policy.pt``), the Pearson and Spearman correlation between
  the session's r̂ (:class:`seairl.training.learned_reward.LearnedReward`'s ``info["r_hat"]``, the
  reward before ÷σ) and the environment's reward per step, and between the episode sums of r̂ and
  the episode's environment return and success.
* :func:`latent_swap` — the paper's Fig. 7: the posterior's c along an expert rollout of each train
  scenario beside its transfer scenario (the "swapping pattern": the transfer scenario recombines
  the train scenario's sub-tasks, so its c sequence should be the train one's reordered), with the
  expert's true phases beside c.

Both are deterministic given their seeds (the transfer evaluation seeds' range is not used:
3,000,000 + …), and neither chooses anything: they describe a finished session.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from ..core.networks import GaussianPolicy

STUDY_SEED = 3_000_000
ADVERSARIAL = ("gail", "digail", "eairl", "seairl")
TRAIN_CORRELATION = "reward-correlation-train.json"
"""A session's train-scenario control of :func:`reward_correlation` (``transfer/``; study-independent)."""


def _episode(env, act, seed: int) -> dict:
    """One episode of ``env`` (a LearnedReward) with ``act(obs, env) -> action``."""
    obs, info = env.reset(seed=seed)
    r_hat, env_r, c, success = [], [], [info.get("latent", 0)], 0.0
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(act(obs, env))
        r_hat.append(info["r_hat"]); env_r.append(float(info["env_reward"])); c.append(info.get("latent", 0))
        success = max(success, float(info.get("success", 0.0)))
        done = term or trunc
    return {"r_hat": np.array(r_hat), "env_reward": np.array(env_r), "c": np.array(c[:-1]), "success": success}


def _policy_actor(models, policy: GaussianPolicy):
    S, K = models.obs_dim, models.latent_dim

    @torch.no_grad()
    def act(obs, env):
        o = torch.as_tensor(np.asarray(obs, np.float32))[None]
        s = models.norm.features(o[:, :S])
        c1h = o[:, S:S + K] if K else torch.zeros(1, 0)
        return policy.mean_action(s, c1h)[0].numpy()
    return act


def _expert_actor(scenario: str):
    from ..experts.metaworld_expert import MetaWorldExpert
    ex = MetaWorldExpert(scenario)

    def act(obs, env):
        return ex.act(np.asarray(obs)[:39])[0]
    return act


def load_transfer_policy(run_dir: Path, models) -> GaussianPolicy:
    """The policy a transfer run trained (``policy.pt``), on the session's feature/latent sizes."""
    st = torch.load(Path(run_dir) / "policy.pt", weights_only=True)
    if "proposal_critic" in st:
        raise ValueError(f"{run_dir} is a --proposal run: the policy it evaluated is π and the phase-1 policy "
                         f"chosen between by its critics, not π alone; this study reads plain transfer runs only")
    hidden = tuple(w.shape[0] for k, w in st["policy"].items() if k.startswith("mean_net") and k.endswith("weight"))[:-1]
    pol = GaussianPolicy(models.obs_dim + 1, models.latent_dim, models.act_dim, hidden, 0.0, squash=st["squash"])
    pol.load_state_dict(st["policy"])
    return pol.eval()


def _corr(x, y) -> dict:
    from scipy.stats import pearsonr, spearmanr
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return {"pearson": None, "spearman": None, "n": int(len(x))}
    return {"pearson": float(pearsonr(x, y)[0]), "spearman": float(spearmanr(x, y)[0]), "n": int(len(x))}


def _random_actor(act_dim: int, seed: int):
    """Uniform actions in [−1, 1]^A (the behaviour of no quality the train-scenario control pools in)."""
    rng = np.random.default_rng(seed)
    return lambda obs, env: rng.uniform(-1.0, 1.0, act_dim).astype(np.float32)


def reward_correlation(session_dir: Path, run: str | None = None, episodes: int = 2, seed: int = STUDY_SEED,
                       scenarios: str = "transfer") -> dict:
    """Correlations of the session's r̂ with the task on transfer-scenario rollouts (module doc):
    ``episodes`` per scenario for each of ``expert``, ``zero_shot`` (the phase-1 policy) and, with
    ``run`` (a folder name under ``transfer/``), ``trained``. Returns per policy the mean r̂, env
    return and success, and ``step`` (r̂ vs env reward, all steps pooled) / ``episode`` (Σ r̂ vs env
    return and vs success, all episodes pooled) correlations, plus the same pooled over all policies
    (``all``) — the ranking across behaviours of different quality is the question.

    ``scenarios="train"`` is the control: the same on the scenarios the reward was learned on, for the
    expert, the phase-1 policy and a ``random`` policy (uniform actions; no ``run``) — whether r̂ ranks
    behaviour like the task where it had demonstrations, so that a failure on the transfer scenarios
    can be told from a reward that is no task reward at all."""
    from ..core.reward import Reward
    from ..envs import session_suite
    from ..io.sessions import load_models
    from ..training.learned_reward import LearnedReward

    models, cfg, st = load_models(session_dir)
    suite = session_suite(cfg)
    reward = Reward.from_checkpoint(models, cfg, st)
    if scenarios not in ("transfer", "train"):
        raise ValueError(f"scenarios: 'transfer' or 'train', not {scenarios!r}")
    train = scenarios == "train"
    if train and run:
        raise ValueError("run: a transfer run's policy was trained on the transfer scenarios; the train-scenario "
                         "control pools the expert, the phase-1 policy and a random one")
    actors = {"expert": None, "zero_shot": _policy_actor(models, models.policy)}
    if run:
        actors["trained"] = _policy_actor(models, load_transfer_policy(Path(session_dir) / "transfer" / run, models))
    if train:
        actors["random"] = _random_actor(models.act_dim, seed)
    eps: dict[str, list] = {k: [] for k in actors}
    names = cfg.scenarios or suite.scenarios if train else suite.transfer_scenarios
    for k, scn in enumerate(names):
        env = LearnedReward(suite.make_env(scn, seed=seed + 1000 * k, transfer=not train), reward)
        for name, act in actors.items():
            act = act or _expert_actor(scn)
            for j in range(episodes):
                eps[name].append({**_episode(env, act, seed + 1000 * k + j), "scenario": scn})
        env.close()

    def summary(es):
        step_r = np.concatenate([e["r_hat"] for e in es]); step_env = np.concatenate([e["env_reward"] for e in es])
        ep_r = [e["r_hat"].sum() for e in es]
        return {"episodes": len(es), "mean_r_hat_return": float(np.mean(ep_r)),
                "mean_env_return": float(np.mean([e["env_reward"].sum() for e in es])),
                "success": float(np.mean([e["success"] for e in es])),
                "step": _corr(step_r, step_env),
                "episode_env_return": _corr(ep_r, [e["env_reward"].sum() for e in es]),
                "episode_success": _corr(ep_r, [e["success"] for e in es])}
    out = {name: summary(es) for name, es in eps.items()}
    out["all"] = summary([e for es in eps.values() for e in es])
    return {"session": str(session_dir), "algo": cfg.algo, "run": run, "episodes_per_scenario": episodes,
            "scenarios": scenarios, "policies": out}


def runs(c) -> list[list[int]]:
    """Run-length encoding of a sequence: [[value, length], ...]."""
    c = list(np.asarray(c).tolist())
    out: list[list[int]] = []
    for x in c:
        if out and out[-1][0] == x:
            out[-1][1] += 1
        else:
            out.append([int(x), 1])
    return out


def latent_swap(session_dir: Path, seed: int = STUDY_SEED) -> list[dict]:
    """Fig. 7: per (train, transfer) pair of the suite, one expert episode of each with the
    posterior's c (argmax) and the expert's true phase at every step (run-length encoded in
    ``c_runs`` / ``phase_runs``; the full sequences in ``c`` / ``phase``)."""
    from ..envs import session_suite
    from ..envs.metaworld_suites import ML5_PAIRS
    from ..experts.metaworld_expert import MetaWorldExpert
    from ..core.reward import Reward
    from ..io.sessions import load_models, read_config
    from ..training.learned_reward import LearnedReward

    cfg = read_config(session_dir)
    if cfg.suite != "ml5":
        raise ValueError(f"the swapping pattern is ML5's (train/transfer pairs); session {session_dir} is {cfg.suite}")
    models, cfg, st = load_models(session_dir)
    if not models.latent_dim:
        raise ValueError(f"session {session_dir} ({cfg.algo}) has no posterior: no c to show")
    suite = session_suite(cfg)
    reward = Reward.from_checkpoint(models, cfg, st)
    out = []
    for k, pair in enumerate(ML5_PAIRS):
        row = {"pair": list(pair)}
        for role, scn in zip(("train", "transfer"), pair):
            env = LearnedReward(suite.make_env(scn, seed=seed + 1000 * k, transfer=role == "transfer"), reward)
            ex = MetaWorldExpert(scn)
            obs, info = env.reset(seed=seed + 1000 * k)
            c, phase, success, done = [], [], 0.0, False
            while not done:
                a, ph = ex.act(np.asarray(obs)[:39])
                c.append(info["latent"]); phase.append(int(ph))
                obs, _, term, trunc, info = env.step(a)
                success = max(success, float(info.get("success", 0.0)))
                done = term or trunc
            env.close()
            row[role] = {"scenario": scn, "c": c, "phase": phase, "c_runs": runs(c), "phase_runs": runs(phase),
                         "success": success, "phase_names": list(ex.phase_names)}
        out.append(row)
    return out


def run_finished(run_dir: Path) -> bool:
    """Whether a transfer run (or zero-shot evaluation) finished: it wrote ``run.json`` last."""
    return (Path(run_dir) / "run.json").is_file()


def study_info(run_json: Path) -> dict:
    """What a study's summary states about how it ran, from one of its runs' ``run.json`` and the
    session's correlation file beside the run (the report has no command line): learner, start,
    budget, evaluation options, ``--corr-episodes`` and SAC settings as ``experiments/transfer_grid.py`` passes them
    (``sac_set`` as FIELD=VALUE strings)."""
    run_json = Path(run_json)
    run = json.loads(run_json.read_text())
    info = {k: run[k] for k in ("learner", "init", "steps", "eval_every", "eval_episodes", "final_episodes")
            if k in run}
    info["sac_set"] = [f"{k}={json.dumps(v)}" for k, v in (run.get("sac_set") or {}).items()]
    corr = run_json.parent.parent / f"{run_json.parent.name}-reward-correlation.json"
    if corr.is_file():
        info["corr_episodes"] = json.loads(corr.read_text()).get("episodes_per_scenario")
    return info


def summarise_study(grid: Path, name: str, algos=ADVERSARIAL, seeds=(0, 1, 2), oracle_from: str = "seairl",
                    **info) -> dict:
    """The transfer study ``name`` (``transfer/<name>/`` of every ``<algo>-ml5-s<seed>`` session of ``grid``):
    per reward the start and final success (mean ± std over seeds), the curves, wall times; BC's
    zero-shot success; the reward correlations; the swapping pattern. ``info`` is copied in."""
    import pandas as pd

    grid = Path(grid)
    rows, curves = [], {}
    series = [(a, name, a) for a in algos] + [(f"oracle ({oracle_from}'s c and start)", f"oracle-{name}",
                                                    oracle_from)]
    for label, run, algo in series:
        finals, starts, walls, cur, per_seed = [], [], [], [], {}
        for seed in seeds:
            d = grid / f"{algo}-ml5-s{seed}" / "transfer" / run
            if not run_finished(d):
                continue
            run_info = json.loads((d / "run.json").read_text())
            ev = pd.read_parquet(d / "evals.parquet")
            per = ev.groupby("env_step")["success_rate"].mean()
            cur.append(per)
            finals.append(float(per.iloc[-1])); starts.append(float(per.iloc[0])); walls.append(run_info["wall_time_s"])
            per_seed[int(seed)] = finals[-1]
        if not finals:
            continue
        steps = sorted(set().union(*[set(c.index) for c in cur]))
        curves[label] = {int(x): [float(np.mean([c[x] for c in cur if x in c.index])),
                                  float(np.std([c[x] for c in cur if x in c.index]))] for x in steps}
        rows.append({"reward": label, "seeds": len(finals), "start": [float(np.mean(starts)), float(np.std(starts))],
                     "final": [float(np.mean(finals)), float(np.std(finals))], "final_per_seed": per_seed,
                     "wall_min": float(np.mean(walls)) / 60})
    zs, zs_episodes = {"phase1": {}, "bc": []}, set()
    for seed in seeds:
        for algo in dict.fromkeys([*algos, oracle_from]):   # each method's phase-1 policy; BC's beside the oracle's
            d = grid / f"{algo}-ml5-s{seed}" / "transfer" / "zero-shot"
            if not run_finished(d):
                continue
            t = pd.read_parquet(d / "evals.parquet")
            zs_episodes.add(json.loads((d / "run.json").read_text()).get("episodes"))
            if algo in algos:
                zs["phase1"].setdefault(algo, []).append(float(t[t["policy"] == "phase1"]["success_rate"].mean()))
            if algo == oracle_from and (t["policy"] == "bc").any():
                zs["bc"].append(float(t[t["policy"] == "bc"]["success_rate"].mean()))
    corr, corr_train = {}, {}
    for algo in algos:
        for out, fname in ((corr, f"{name}-reward-correlation.json"), (corr_train, TRAIN_CORRELATION)):
            per = []
            for seed in seeds:
                p = grid / f"{algo}-ml5-s{seed}" / "transfer" / fname
                if p.is_file():
                    per.append(json.loads(p.read_text())["policies"])
            if per:
                out[algo] = per
    swaps = {}
    for seed in seeds:
        p = grid / f"{oracle_from}-ml5-s{seed}" / "transfer" / "latent-swap.json"
        if p.is_file():
            swaps[seed] = json.loads(p.read_text())
    return {"grid": str(grid), "name": name, "seeds": list(seeds), "oracle_from": oracle_from, **info,
            "rows": rows, "curves": curves, "zero_shot_bc": zs["bc"], "zero_shot_phase1": zs["phase1"],
            "zero_shot_episodes": sorted(e for e in zs_episodes if e is not None),
            "correlation": corr, "correlation_train": corr_train, "latent_swap": swaps}


def _pm(x) -> str:
    return f"{x[0]:.2f} ± {x[1]:.2f}"


def study_markdown(res: dict, level: int = 1) -> list[str]:
    """The study as Markdown lines (``level``: its title's heading level)."""
    h = "#" * level
    L = [f"{h} Reward transfer on ML5 against its controls ({res['learner'].upper()}, start: {res['init']}, "
         f"{res['steps']:,} environment steps)", "",
         f"Made by `python experiments/transfer_grid.py {res['grid']} "
         + (f"--learned-run {res['learned_run']}` (the learned rewards' runs are the grid's own transfer phase; the "
            f"oracle ran with their settings)" if res.get("learned_run") else
            f"--learner {res['learner']} --init {res['init']} --steps {res['steps']}"
            + (f" --eval-every {res['eval_every']}" if res.get("eval_every", 10) != 10 else "")
            + (f" --eval-episodes {res['eval_episodes']}" if res.get("eval_episodes", 10) != 10 else "")
            + (f" --final-episodes {res['final_episodes']}" if res.get("final_episodes", res.get("eval_episodes"))
               != res.get("eval_episodes") else "")
            + (f" --corr-episodes {res['corr_episodes']}" if res.get("corr_episodes", 2) != 2 else "")
            + "".join(f" --sac-set {kv}" for kv in res.get("sac_set") or []) + f"` (transfer runs `{res['name']}`)")
         + f" on {res.get('machine', '?')}. One multi-scenario "
         f"policy per run on the five transfer scenarios; success = mean over the five (the transfer evaluation seeds; "
         f"{res.get('eval_episodes', '?')} episodes each at the start and during, {res.get('final_episodes', res.get('eval_episodes', '?'))} "
         f"at the end, {'/'.join(map(str, res.get('zero_shot_episodes') or [])) or res.get('final_episodes', '?')} "
         f"for the zero-shot policies); final = the last evaluation (no best-checkpoint picking); "
         f"mean ± std over seeds {res['seeds']}.", "",
         "| reward the new policy learns from | seeds | start (zero-shot) | final | final per seed | wall time per run |",
         "|---|---|---|---|---|---|"]
    for r in res["rows"]:
        ps = " / ".join(f"s{k}: {v:.2f}" for k, v in (r.get("final_per_seed") or {}).items()) or "—"
        L.append(f"| {r['reward']} | {r['seeds']} | {_pm(r['start'])} | {_pm(r['final'])} | {ps} | {r['wall_min']:.1f} min |")
    if res.get("init") == "scratch":         # the start column is a random policy: each phase-1 policy's own row
        for algo, z in (res.get("zero_shot_phase1") or {}).items():
            L.append(f"| {algo}'s phase-1 policy, zero-shot (no transfer) | {len(z)} | {np.mean(z):.2f} ± {np.std(z):.2f} "
                     f"| — | {' / '.join(f'{x:.2f}' for x in z)} | — |")
    if res["zero_shot_bc"]:
        b = res["zero_shot_bc"]
        L.append(f"| BC policy, zero-shot (no transfer) | {len(b)} | {np.mean(b):.2f} ± {np.std(b):.2f} | — | "
                 f"{' / '.join(f'{x:.2f}' for x in b)} | — |")
    L += ["", "Success vs environment steps (mean ± std over seeds):", ""]
    for label, cur in res["curves"].items():
        L.append(f"- {label}: " + "; ".join(f"{int(k) // 1000}k: {v[0]:.2f} ± {v[1]:.2f}" for k, v in cur.items()))
    if res["correlation"]:
        L += ["", f"{h}# Does the learned reward rank behaviour like the task does?", "",
              "Correlation of the session's r̂ with the environment on transfer-scenario rollouts (expert, "
              "phase-1 zero-shot and trained policies pooled; mean over seeds): per step r̂ vs env reward, "
              "per episode Σ r̂ vs env return and vs success (Spearman).", "",
              "| reward | step Pearson | step Spearman | episode Σr̂ vs return | episode Σr̂ vs success | "
              "Σr̂: expert / zero-shot / trained |", "|---|---|---|---|---|---|"]

        def m(per, *keys):
            vals = []
            for p in per:
                v = p
                for k in keys:
                    v = v[k]
                if v is not None:
                    vals.append(v)
            return f"{np.mean(vals):.2f}" if vals else "—"
        for algo, per in res["correlation"].items():
            L.append(f"| {algo} | {m(per, 'all', 'step', 'pearson')} | {m(per, 'all', 'step', 'spearman')} | "
                     f"{m(per, 'all', 'episode_env_return', 'spearman')} | {m(per, 'all', 'episode_success', 'spearman')} | "
                     f"{m(per, 'expert', 'mean_r_hat_return')} / {m(per, 'zero_shot', 'mean_r_hat_return')} / "
                     f"{m(per, 'trained', 'mean_r_hat_return')} |")
    if res.get("correlation_train"):
        L += ["", "The control: the same on the **train** scenarios, where each reward was learned (the expert, the "
              "phase-1 policy and a random policy pooled; mean over seeds) — a reward that ranks behaviour there but "
              "not on the transfer scenarios does not transfer; one that fails here is no task reward at all.", "",
              "| reward | step Pearson | step Spearman | episode Σr̂ vs return | episode Σr̂ vs success | "
              "Σr̂: expert / phase-1 / random | success: expert / phase-1 / random |", "|---|---|---|---|---|---|---|"]
        for algo, per in res["correlation_train"].items():
            L.append(f"| {algo} | {m(per, 'all', 'step', 'pearson')} | {m(per, 'all', 'step', 'spearman')} | "
                     f"{m(per, 'all', 'episode_env_return', 'spearman')} | {m(per, 'all', 'episode_success', 'spearman')} | "
                     f"{m(per, 'expert', 'mean_r_hat_return')} / {m(per, 'zero_shot', 'mean_r_hat_return')} / "
                     f"{m(per, 'random', 'mean_r_hat_return')} | {m(per, 'expert', 'success')} / "
                     f"{m(per, 'zero_shot', 'success')} / {m(per, 'random', 'success')} |")
    if res["latent_swap"]:
        seed, pairs = next(iter(res["latent_swap"].items()))
        L += ["", f"{h}# The swapping pattern (Fig. 7), {res['oracle_from']} seed {seed}", "",
              "c (the frozen posterior's argmax) along one expert episode of each train scenario and of its "
              "transfer scenario, run-length encoded as c×steps; the expert's true phases beside it.", "",
              "| scenario | c | true phase |", "|---|---|---|"]
        for p in pairs:
            for role in ("train", "transfer"):
                r = p[role]
                enc = lambda rs: ", ".join(f"{v}×{n}" for v, n in rs[:8]) + (" …" if len(rs) > 8 else "")
                L.append(f"| {r['scenario']} ({role}) | {enc(r['c_runs'])} | {enc(r['phase_runs'])} |")
    return L




def studies_in(grid: Path) -> dict[str, dict]:
    """The transfer studies found in ``grid``'s ML5 sessions: ``{name: {algos, seeds, oracle_from}}`` —
    the ``study-*`` runs and any learned-reward run with an ``oracle-<name>`` beside it in some session
    (``--learned-run``; the oracle's session is the one holding it)."""
    sessions = []
    for s in sorted(Path(grid).glob("*-ml5-s*")):
        algo, _, seed = s.name.partition("-ml5-s")
        if seed.isdigit() and (s / "transfer").is_dir():
            sessions.append((s, algo, int(seed)))
    with_oracle = {d.name[len("oracle-"):] for s, _, _ in sessions for d in (s / "transfer").iterdir()
                   if d.name.startswith("oracle-") and run_finished(d)}
    out: dict[str, dict] = {}
    for s, algo, seed in sessions:
        for d in (s / "transfer").iterdir():
            if (d.name.startswith("study-") or d.name in with_oracle) and run_finished(d):
                st = out.setdefault(d.name, {"algos": set(), "seeds": set(), "oracle_from": "seairl"})
                st["algos"].add(algo); st["seeds"].add(seed)
                if run_finished(s / "transfer" / f"oracle-{d.name}"):
                    st["oracle_from"] = algo
    return {k: {"algos": [a for a in ADVERSARIAL if a in v["algos"]], "seeds": sorted(v["seeds"]),
                "oracle_from": v["oracle_from"]} for k, v in out.items()}
