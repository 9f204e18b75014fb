"""``seairl`` command line: every subcommand has ``--help``."""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import tyro


def suites() -> None:
    """List the benchmark suites, their scenarios, metric and episode length."""
    from seairl.envs import SUITES

    for s in SUITES.values():
        print(f"{s.name:7s} metric={s.metric:7s} episode_length={s.episode_length}")
        print(f"        scenarios: {', '.join(s.scenarios)}")
        if s.transfer_scenarios:
            print(f"        transfer : {', '.join(s.transfer_scenarios)}")
    print("gym:<EnvId> metric=return  episode_length=the id's TimeLimit; any Gymnasium continuous-control task,")
    print("        e.g. gym:HalfCheetah-v5 (no built-in expert: seairl demos --from-sb3 MODEL.zip, or a Minari dataset);")
    print('        list the ids with python -c "import gymnasium; gymnasium.pprint_registry()"')


def demos(out: str, suite: str = "", episodes_per_scenario: int = 20, episodes: int = 0, seed: int = 0,
          scenario: tuple[str, ...] = (), keep_failed: bool = False, from_sb3: Path | None = None,
          algo: Literal["auto", "sac", "td3", "ppo"] = "auto", deterministic: bool = True,
          import_: Annotated[str, tyro.conf.arg(name="import")] = "", subsample: int = 1,
          overwrite: bool = False, drop_falls: bool = False, episode_length: int = 0) -> None:
    """Write expert demonstrations of SUITE to OUT: a .npz (see seairl.data.demos) or a local Minari
    dataset (OUT = minari:<dataset-id>, see seairl.data.minari_io).

    Three sources: the suite's built-in expert (default); a Stable-Baselines3 checkpoint
    (--from-sb3 model.zip, e.g. for --suite gym:<EnvId>); or an existing dataset (--import
    minari:<dataset-id> or a .npz), converted after checking its spaces against the suite.

    Args:
        out: output: a .npz file (written atomically) or minari:<dataset-id> (e.g. minari:seairl/mt10-v0;
            under $MINARI_DATASETS_PATH or ~/.minari/datasets; an existing id is never overwritten).
        suite: hopper, walker, fetch, mt10, ml5 (its train scenarios) or gym:<EnvId> (with --from-sb3);
            with --import, default: the suite recorded in the dataset.
        episodes_per_scenario: expert episodes per scenario.
        episodes: the same as --episodes-per-scenario (for one-scenario suites: the number of episodes).
        seed: base environment seed (episode j of scenario k uses seed + 1000 k + j).
        scenario: restrict to these scenarios (default: all of the suite's train scenarios).
        keep_failed: keep manipulation episodes in which the expert never succeeded
            (default: discard them and try the next seed; the count is kept in the file).
        from_sb3: roll out this Stable-Baselines3 checkpoint (.zip) instead of the built-in expert;
            its spaces must match the suite's. No ground-truth phases (true_phase = -1).
        algo: (--from-sb3) the checkpoint's algorithm; auto = read from the checkpoint.
        deterministic: (--from-sb3) act with the policy's mean/mode (--no-deterministic samples).
        import_: convert this dataset (minari:<dataset-id> or a .npz) to OUT instead of collecting
            (with --episodes N: only its first N episodes per scenario).
        subsample: keep every n-th transition of each episode from a random offset (drawn with --seed), and
            always its terminal transition: DAC's few-demonstration protocol, e.g. --episodes 4 --subsample 20
            (seairl.data.demos.subsample; 1 = keep all).
        drop_falls: (locomotion suites) leave out the episodes in which the expert falls (they end early,
            terminated before the time limit): collecting (the built-in expert or --from-sb3) tries the next
            seed instead; with --import they are dropped before --episodes picks the first N. Recorded in the file (seairl.data.demos.drop_falls).
        episode_length: (built-in expert) truncate every episode at this many steps; 0 = the suite's own horizon
            (`seairl suites`). For sessions trained with the same `seairl train --episode-length`.
        overwrite: replace an existing OUT .npz; a copy of the old file is kept in .trash/ beside it
            (default: an existing file is refused — sessions name their demonstrations by path).
    """
    from seairl.core.config import ConfigError, check_range
    from seairl.data.demos import DatasetError, collect_demos, is_minari, load_any, save_any

    check_range("episodes_per_scenario", episodes_per_scenario, 1)
    check_range("episodes", episodes, 0)
    check_range("seed", seed, 0)
    check_range("subsample", subsample, 1)
    check_range("episode_length", episode_length, 0)
    if episode_length and (import_ or from_sb3 is not None):
        raise ConfigError(f"--episode-length truncates the built-in expert's episodes; it cannot be used with "
                          f"{'--import' if import_ else '--from-sb3'} (their episodes are as recorded / as the "
                          f"suite's TimeLimit ends them)")
    n = episodes or episodes_per_scenario
    if not is_minari(out) and Path(out).exists() and not overwrite:     # refuse before minutes of rollouts
        raise DatasetError(f"{out} already exists (sessions that trained on it name it by path): choose another "
                           f"--out, or pass --overwrite to move the old file to {Path(out).parent / '.trash'}/ first")
    if is_minari(out):                          # refuse before minutes of rollouts
        from seairl.data.minari_io import dataset_path
        if dataset_path(out[len("minari:"):]).exists():
            raise DatasetError(f"Minari dataset {out[len('minari:'):]!r} already exists at "
                               f"{dataset_path(out[len('minari:'):])}; choose another id (e.g. a new -v<N>)")
    if import_:
        if from_sb3 is not None:
            raise ConfigError("--import and --from-sb3 are two different sources: give one")
        d = load_any(import_, suite=suite or None)
        if drop_falls:
            d = _drop_falls(d)
        if episodes:
            from seairl.data.demos import first_episodes
            d = first_episodes(d, episodes)
    else:
        if not suite:
            raise ConfigError("--suite is required (hopper, walker, fetch, mt10, ml5 or gym:<EnvId>)")
        if drop_falls:            # only a locomotion suite's expert falls
            _check_locomotion(suite)
        if from_sb3 is not None:
            from seairl.data.sb3 import collect_sb3_demos
            d = collect_sb3_demos(suite, from_sb3, n, algo=algo, seed=seed, scenarios=scenario or None,
                                  deterministic=deterministic, drop_falls=drop_falls)
        else:
            d = collect_demos(suite, n, seed=seed, scenarios=scenario or None, keep_failed=keep_failed,
                              drop_falls=drop_falls, episode_length=episode_length)
    if subsample > 1:
        from seairl.data.demos import subsample as subsample_demos
        d = subsample_demos(d, subsample, seed=seed)
    if not is_minari(out) and Path(out).exists():         # --overwrite: a copy of the old file goes to the trash
        from seairl.io.sessions import copy_to_trash
        dst = copy_to_trash(Path(out), Path(out).parent / ".trash")   # then the atomic write replaces OUT
        print(f"kept the old {out} as {dst}")
    where = save_any(d, out)
    print(f"wrote {where}: {len(d)} transitions" + (f" (every {subsample}th of {d.meta['subsample']['transitions_before']})"
                                                    if subsample > 1 else "") + f", {d.num_episodes} episodes, "
          f"mean return {np.mean(d.meta['episode_return']):.1f}, "
          f"success {np.mean(d.meta['episode_success']):.2f}"
          + ("" if d.has_true_phases else " (no ground-truth phases)"))


def _drop_falls(d):
    """``d`` without the episodes in which the expert fell, saying how many went."""
    from seairl.data.demos import drop_falls
    _check_locomotion(d.suite)
    d = drop_falls(d)
    print(f"left out {len(d.meta['dropped_falls']['episodes'])} of {d.meta['dropped_falls']['of']} episodes "
          f"in which the expert fell (returns {d.meta['dropped_falls']['returns']})")
    return d


def _check_locomotion(suite: str) -> None:
    from seairl.core.config import ConfigError
    from seairl.envs import get_suite
    if get_suite(suite).metric != "return":
        raise ConfigError(f"--drop-falls is for locomotion suites (metric: return); {suite} is a manipulation suite, "
                          f"whose failed expert episodes are discarded by default (--keep-failed keeps them)")


def experts(suite: str, episodes: int = 10, seed: int = 10_000,
            out: Path | None = None) -> None:
    """Measure the experts of SUITE: success rate per scenario, or mean return.

    Args:
        suite: hopper, walker, fetch, mt10 or ml5 (ml5 measures train and transfer scenarios).
        episodes: episodes per scenario.
        seed: base environment seed (kept apart from the demonstration seeds).
        out: also write the result as JSON here.
    """
    from seairl.core.config import check_range
    from seairl.experts.evaluate import evaluate_experts

    check_range("episodes", episodes, 1)
    check_range("seed", seed, 0)

    res = evaluate_experts(suite, episodes, seed)
    res["seed"] = seed
    print(json.dumps(res, indent=2))
    if out:
        from seairl.io.sessions import write_json
        write_json(out, res)


def bench(what: tyro.conf.Positional[Literal["env", "throughput", "workbench", "sac"]], out: Path | None = None,
          seconds: float = 5.0, repeats: int = 3, iters: int = 3,
          folders: tuple[Path, ...] = (Path("docs/results/data/small-recipe0"),), long_steps: int = 1_000_000,
          steps: int = 2048) -> None:
    """Benchmarks that write results files (not tests).

    Args:
        what: ``env``: raw environment steps/s of every suite with 1 and 2 worker processes;
            ``throughput``: env steps/s of full training iterations for each algorithm on hopper
            and mt10, beside the raw step rate with the same environments; ``workbench``: how long
            each workbench page takes to draw in headless Chromium (first load and median of
            ``repeats``; with an empty browser cache, in a new tab of a browser that has it cached,
            and by a sidebar click) on each of ``folders``, beside the framework's floor (a
            Streamlit app with the same element kinds and no data); ``sac``: our GAIL + SAC on Hopper (its
            discriminator updates included) beside Stable-Baselines3's SAC on Hopper's reward, the same shapes, one
            thread, in one run.
        out: results file (JSON; a Markdown table is written beside it). Default:
            docs/results/<what>.json (env_throughput, training_throughput, workbench_load, sac_vs_sb3).
        seconds: (env) measuring time per configuration and repeat.
        repeats: repeats per configuration; the median is reported (throughput: pairs of a raw env
            measurement and ``iters`` training iterations taken back to back, so both see the same load).
        iters: (throughput) timed training iterations per pair.
        folders: (workbench) sessions folders to open (default: the committed 75-session grid).
        long_steps: (workbench) also time a folder holding one session of this many environment
            steps (a tiny real run extended by the real writer, in sessions/bench-workbench/); 0 = skip.
        steps: (sac) timed environment steps per learner and pair, after a warm-up.
    """
    from seairl.core.config import check_range
    check_range("seconds", seconds, 0, low_inclusive=False)
    check_range("repeats", repeats, 1)
    check_range("iters", iters, 1)
    out = out or Path("docs/results/" + {"env": "env_throughput", "throughput": "training_throughput",
                                          "workbench": "workbench_load", "sac": "sac_vs_sb3"}[what] + ".json")
    if what == "workbench":
        from seairl.bench import workbench
        check_range("long_steps", long_steps, 0)
        workbench.main(out, folders, repeats, long_steps=long_steps)
    elif what == "sac":
        from seairl.bench import sac_vs_sb3
        check_range("steps", steps, 1)
        sac_vs_sb3.main(out, steps=steps, repeats=repeats)
    elif what == "env":
        from seairl.bench import env_throughput
        env_throughput.main(out, seconds, repeats)
    else:
        from seairl.bench import throughput
        throughput.main(out, iters=iters, repeats=repeats)


TRAIN_HELP = ("Train GAIL / DIGAIL / EAIRL / SEAIRL / BC (one trainer, four presets + BC) into "
              "SESSIONS_DIR/SESSION/. A folder that already holds a session is never written into: "
              "continue it with `seairl train --resume SESSIONS_DIR/SESSION [--steps N] [--from-checkpoint N]`, choose another "
              "--session, or add --overwrite to move the old session to SESSIONS_DIR/.trash/<name>-<date>/ "
              "(nothing is deleted). A running session holds a lock; a second writer is refused.")


def _option(argv: list[str], flag: str, default: str) -> str:
    """The value of ``flag`` in ``argv`` (``--flag V`` or ``--flag=V``; the last one wins), else ``default``."""
    value = default
    for j, a in enumerate(argv):
        if a == flag and j + 1 < len(argv):
            value = argv[j + 1]
        elif a.startswith(flag + "="):
            value = a.split("=", 1)[1]
    return value


PRESET_FIELDS = ("reward_form", "latent", "schema_version")
"""TrainConfig fields that are not command-line options (``--algo`` sets the first two; the last is the file's)."""
COMMON_TRAIN_OPTIONS = ("algo", "suite", "scenarios", "steps", "seed", "session", "sessions_dir", "demos", "learner",
                        "init", "start_from", "bc_weight", "disc_random_negatives", "latent_dim", "lambda_q", "episode_length",
                        "eval_every", "eval_episodes")
"""The options ``seairl train --help`` shows (``--help-all``: every one)."""


def field_docs(cls) -> dict[str, str]:
    """Each dataclass field's docstring (the string literal under it), read from the source."""
    import ast
    import inspect
    import textwrap
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    out = {}
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant):
            out[a.target.id] = " ".join(str(b.value.value).split())
    return out


def short_train_help(base) -> str:
    """``seairl train --help``: the common options (:data:`COMMON_TRAIN_OPTIONS`) with their defaults."""
    import dataclasses
    import textwrap
    import typing

    from seairl.core.config import TrainConfig
    docs, hints = field_docs(TrainConfig), typing.get_type_hints(TrainConfig)
    n_all = len(dataclasses.fields(TrainConfig))
    lines = ["usage: seairl train [--overwrite] [OPTIONS]    |    seairl train --resume SESSION [--steps N] "
             "[--fresh-buffer] [--from-checkpoint N]", "", textwrap.fill(TRAIN_HELP, 100), "",
             f"The {len(COMMON_TRAIN_OPTIONS)} options set most often ({n_all} in all: `seairl train --help-all`):", ""]
    for name in COMMON_TRAIN_OPTIONS:
        flag = "--" + name.replace("_", "-")
        if typing.get_origin(hints[name]) is typing.Literal:
            flag += " {" + ",".join(map(str, typing.get_args(hints[name]))) + "}"
        default = getattr(base, name)
        doc = docs.get(name, "")
        doc = doc if len(doc) <= 300 else doc[:297].rsplit(" ", 1)[0] + " …"
        lines.append(f"  {flag}")
        lines += textwrap.wrap(f"{doc} (default: {default!r})", 96, initial_indent="      ", subsequent_indent="      ")
    lines += ["", "  --overwrite", "      move an existing session of that name to SESSIONS_DIR/.trash/ first"]
    return "\n".join(lines) + "\n"


def _pop_int(rest: list[str], flag: str, what: str) -> tuple[int | None, list[str]]:
    """``flag N`` taken out of ``rest`` (None where absent), ``N`` range-checked >= 0; a missing or non-integer
    value is a :class:`ConfigError` saying it needs ``what``."""
    from seairl.core.config import ConfigError, check_range
    if flag not in rest:
        return None, rest
    j = rest.index(flag)
    try:
        value = int(rest[j + 1])
    except (IndexError, ValueError):
        raise ConfigError(f"{flag} needs {what} (got {rest[j + 1] if j + 1 < len(rest) else 'nothing'!r})")
    check_range(flag[2:].replace("-", "_"), value, 0)
    return value, rest[:j] + rest[j + 2:]


def train_cli(argv: list[str]) -> None:
    """``seairl train --algo {gail,digail,eairl,seairl,bc} --suite S --seed N --steps N --session NAME
    [--overwrite]`` or ``seairl train --resume SESSION [--steps N]``."""
    from seairl.core.config import (PRESETS, ConfigError, TrainConfig, check_learner, check_learner_options,
                                    preset_defaults)
    from seairl.core.learners import DEFAULT_LEARNER

    if "--resume" in argv:
        i = argv.index("--resume")
        if i + 1 >= len(argv) or argv[i + 1].startswith("--"):
            raise ConfigError("--resume needs a session folder, e.g. --resume sessions/my-run")
        session = Path(argv[i + 1])
        rest = argv[:i] + argv[i + 2:]
        fresh_buffer = "--fresh-buffer" in rest
        rest = [a for a in rest if a != "--fresh-buffer"]
        from_checkpoint, rest = _pop_int(rest, "--from-checkpoint", "an iteration number, e.g. 40 for ckpt-000040.pt")
        steps, rest = _pop_int(rest, "--steps", "a whole number")
        if rest:
            raise ConfigError(f"with --resume only --steps, --fresh-buffer and --from-checkpoint may be given (got {' '.join(rest)}); the rest "
                              f"comes from {session / 'config.json'}")
        from seairl.data.demos import ensure_demos
        from seairl.io.sessions import read_config
        from seairl.training.trainer import Trainer
        ensure_demos(read_config(session))      # a deleted default file is made again, as for a new session
        tr = Trainer.resume(session, steps=steps, fresh_buffer=fresh_buffer, from_checkpoint=from_checkpoint)
        print(json.dumps(tr.train(), indent=1, default=float))
        return
    overwrite = "--overwrite" in argv
    argv = [a for a in argv if a != "--overwrite"]
    # the options the defaults depend on, read before tyro builds the config
    algo, init = _option(argv, "--algo", "seairl"), _option(argv, "--init", "pretrained")
    learner = _option(argv, "--learner", DEFAULT_LEARNER)
    suite = _option(argv, "--suite", TrainConfig.suite)
    if algo not in PRESETS:
        raise ConfigError(f"--algo {algo!r} is unknown; valid: {', '.join(PRESETS)}")
    check_learner(learner)
    for k in PRESET_FIELDS:                     # what --algo decides is not an option
        flag = "--" + k.replace("_", "-")
        if any(a == flag or a.startswith(flag + "=") for a in argv):
            by = ", ".join(f"{a}: {p[k]}" for a, p in PRESETS.items() if k in p)
            raise ConfigError(f"{flag} is not an option: --algo sets it ({by}); choose the algorithm with --algo"
                              if by else f"{flag} is not an option: it is written into config.json, not chosen")
    # PPO's rates follow --init; SAC has its own defaults; a suite may have its own (SUITE_DEFAULTS)
    base = TrainConfig(algo=algo, **{**PRESETS[algo], **preset_defaults(algo, init, learner, suite)})
    if "--help-all" in argv:                     # tyro's own help: every option
        argv = [a if a != "--help-all" else "--help" for a in argv]
    elif "--help" in argv or "-h" in argv:
        print(short_train_help(base), end="")
        return
    cfg = tyro.cli(TrainConfig, default=base, args=argv, prog="seairl train [--overwrite]",
                   description=TRAIN_HELP)
    # an option of the other learner is refused even at its default value
    check_learner_options(cfg, given=tuple(a[2:].split("=", 1)[0].replace("-", "_") for a in argv if a.startswith("--")))
    cfg = cfg.resolved()                        # bad numbers and switches fail here, in a fraction of a second
    from seairl.data.demos import ensure_demos
    from seairl.training.recorder import SessionRecorder
    from seairl.training.trainer import Trainer
    # refuse a taken folder before making demonstrations (minutes), then make the default file if missing
    SessionRecorder(Path(cfg.sessions_dir) / cfg.session, cfg, cfg.latent_dim, overwrite=overwrite).check_free()
    ensure_demos(cfg)
    tr = Trainer(cfg, overwrite=overwrite)      # validates demonstrations and scenarios; writes nothing
    print(f"session {Path(cfg.sessions_dir) / cfg.session}")
    print(json.dumps(tr.train(), indent=1, default=float))


def eval_(session: tyro.conf.Positional[Path], checkpoint: str = "", episodes: int = 10, seed: int = 3_000_000,
          transfer: bool = False, name: str = "", overwrite: bool = False) -> None:
    """Evaluate a session's checkpoint: success per scenario (manipulation) or mean return.

    Deterministic actions, c from the posterior's argmax. The result is written to
    ``<session>/eval/<name>.json``; an existing result is never replaced unless ``--overwrite``
    (which moves it to the sessions folder's .trash/). Needs no lock: works on a running session.

    Args:
        session: the session folder.
        checkpoint: checkpoint file name, or imitation (the first at 0.9 × the demonstrations' level) (default: the latest).
        episodes: episodes per scenario (>= 1).
        seed: base seed of the evaluation positions.
        transfer: evaluate on the suite's transfer scenarios (ml5).
        name: result name (default: the checkpoint's, e.g. ckpt-000020[-transfer]).
        overwrite: replace an existing result of that name (the old one goes to .trash/).
    """
    from seairl.core.config import check_range
    from seairl.training.evaluation import evaluate_session

    check_range("episodes", episodes, 1)
    check_range("seed", seed, 0)
    out = evaluate_session(session, checkpoint or None, episodes, seed, transfer, name=name or None,
                           overwrite=overwrite)
    print(json.dumps(out, indent=2))


def transfer_(session: tyro.conf.Positional[Path], suite: str = "", steps: int = 100_000,
              init: Literal["phase1", "scratch"] = "phase1", learner: Literal["ppo", "sac"] = "ppo",
              reward: Literal["learned", "env"] = "learned", controls: bool = False, bc: str = "",
              seed: int = 0, eval_every: int = 10, eval_episodes: int = 0, eval_seed: int = 2_000_000,
              name: str = "", overwrite: bool = False,
              scenarios: Literal["transfer", "train"] = "transfer", sac_set: tuple[str, ...] = (),
              checkpoint: str = "") -> None:
    """Train a new policy on SESSION's frozen learned reward + posterior in the transfer scenarios (ml5), or
    from scratch where the reward was learned (``--scenarios train``, any suite: the re-optimisation check).

    One multi-scenario policy for the suite's transfer scenarios, through :class:`seairl.LearnedReward`
    (the public wrapper); works for every algorithm (GAIL/DIGAIL transfer their discriminator reward).
    Results: ``<session>/transfer/<name>/`` (evals.parquet = the success curve, metrics.parquet,
    run.json, policy.pt). An existing transfer folder is never written into: choose another ``--name``
    or ``--overwrite`` (the old one moves to the sessions folder's .trash/).

    With ``--controls`` the same command also runs the controls that say what the number means:
    the *oracle* (the same learner, start and budget on the environment's own reward,
    ``transfer/oracle-<learner>-<init>/``) and the *zero-shot* policies (the phase-1 policy and the BC
    session's, unchanged, ``transfer/zero-shot/``). The no-latent rewards (GAIL's, EAIRL's) are their
    own sessions' transfer runs: ``python experiments/transfer_grid.py`` runs all of them over a grid.

    Args:
        session: a session (ml5 for the transfer scenarios; any suite with --scenarios train).
        suite: the session's suite, checked if given (default: the session's).
        steps: environment steps of the new policy (>= 1).
        init: start from the phase-1 policy or from scratch.
        learner: ppo or sac (SAC's defaults: ``seairl train --help``; a PPO session's phase-1 policy is made
            tanh-squashed for SAC, with its mean net and log-std).
        reward: learned (the session's r̂) or env (the oracle: the environment's own reward).
        controls: also run the oracle and the zero-shot policies (see above).
        bc: the BC session for the zero-shot control (default: a bc session of the same suite and seed
            beside SESSION, if there is one).
        seed: seed of the transfer run.
        eval_every: evaluate every n iterations (0 = only at the start and the end).
        eval_episodes: evaluation episodes per transfer scenario (0 = the session's eval_episodes).
        eval_seed: base seed of the evaluation positions (reported runs: 2,000,000; search a budget on others,
            e.g. 5,000,000, so that no reported evaluation is looked at).
        name: the results folder under transfer/ (default: <init> for PPO on the learned reward, else
            [oracle-]<learner>-<init>; then -<field><value> per --sac-set pair, -train for --scenarios train).
        overwrite: move an existing results folder of that name to .trash/ first.
        scenarios: transfer (the suite's transfer scenarios), or train: the same run on the session's
            train scenarios, a tuning harness for transfer settings that looks at no transfer scenario
            (folder name ends in -train).
        sac_set: SAC: FIELD=VALUE pairs for this run's SAC config fields (e.g. sac_tau=0.05 sac_utd=2; the
            fields of `seairl train --help` that start with --sac-).
        checkpoint: the session's checkpoint whose reward, posterior (and phase-1 policy, for --init phase1)
            are frozen, a file under SESSION/checkpoints/ (e.g. ckpt-000100.pt; default: the latest), or
            imitation: the first checkpoint at or after the first evaluation at 0.9 × the demonstrations'
            return or success (sessions trained from scratch; the trainer keeps it). A default --name gets
            the checkpoint's name appended (e.g. scratch-ckpt-000100).
    """
    from seairl.core.config import ConfigError, check_range
    from seairl.io.sessions import read_config
    from seairl.training.transfer import find_bc_session, transfer, zero_shot

    check_range("steps", steps, 1)
    check_range("eval_every", eval_every, 0)
    check_range("eval_episodes", eval_episodes, 0)
    check_range("seed", seed, 0)
    if controls and scenarios == "train":
        raise ConfigError("--controls measures the transfer scenarios; drop --scenarios train "
                         "(run the oracle on the train scenarios with --reward env --scenarios train)")
    cfg = read_config(session)
    if suite and cfg.suite != suite:
        raise ConfigError(f"session {session} was trained on {cfg.suite!r}, not --suite {suite!r}")
    if controls and (name or reward != "learned"):
        raise ConfigError("--controls names its runs itself (the learned reward, the oracle, zero-shot): "
                         "drop --name / --reward")
    bc_session = Path(bc) if bc else (find_bc_session(session) if controls else None)
    if bc and not (bc_session / "config.json").is_file():
        raise ConfigError(f"--bc {bc} is not a session folder (no config.json)")
    check_range("eval_seed", eval_seed, 0)
    kw = dict(steps=steps, init=init, seed=seed, eval_every=eval_every, eval_episodes=eval_episodes or None,
              learner=learner, overwrite=overwrite, eval_seed=eval_seed, scenarios=scenarios, sac_set=sac_set,
              checkpoint=checkpoint or None)
    out = {"learned" if controls else reward: transfer(session, reward=reward, name=name or None, **kw)}
    if scenarios == "train" and reward == "learned":         # a re-optimisation: is its reward exploited?
        from seairl.analysis.reward_check import paid
        run = out["learned"]
        got = paid(Path(run["session"]) / "transfer" / run["name"])      # (<run>/paid.json)
        if got is not None:
            out["learned"]["paid"] = {k: got[k] for k in ("policy", "expert", "ratio")}
    if controls:
        out["oracle"] = transfer(session, reward="env", **kw)
        out["zero_shot"] = zero_shot(session, bc_session, episodes=eval_episodes or cfg.eval_episodes,
                                     overwrite=overwrite)
        if bc_session is None:
            print(f"note: no BC session of suite {cfg.suite} and seed {cfg.seed} beside {session}: the zero-shot "
                  f"control has the phase-1 policy only (pass --bc SESSION)", file=sys.stderr)
    print(json.dumps(out if controls else out[reward], indent=2))


def reward_check_(session: tyro.conf.Positional[Path], checkpoint: str = "", episodes: int = 2,
                  seed: int = 5_000_000, bc_session: str = "", overwrite: bool = False, ensemble: int = 1) -> None:
    """Does the learned reward rank behaviour like the task, on the session's own train scenarios?

    Runs a ladder of behaviours of known order — uniform random, the built-in expert with Gaussian action
    noise σ = 1.0 / 0.6 / 0.3 / 0.1, a BC session beside this one (if any), the session's policy, the
    expert — on the same start positions, and sets each episode's Σ r, Σ f, Σ r̂ and Σ of what the learner
    sees beside its true return and success. Prints per reward: Spearman ρ(Σ reward, return) over the
    ladder (1 = ranks exactly like the task), the random policy's Σ as a fraction of the expert's, and an
    EPIC-style distance to the environment's reward (0 = the same up to potential shaping and scale,
    0.71 = uncorrelated). Writes ``<session>/reward_check/<checkpoint>.json`` (the Reward page plots it);
    an existing result is never replaced unless ``--overwrite`` (the old one moves to .trash/).
    Needs no lock: works on a running session.

    Args:
        session: the session folder.
        checkpoint: checkpoint file name, or imitation (the first at 0.9 × the demonstrations' level) (default: the latest).
        episodes: episodes per rung and scenario (>= 1).
        seed: base seed of the start positions (rungs share them; default: the tuning positions).
        bc_session: the BC rung's session (default: a BC session beside this one with its suite and seed).
        overwrite: replace an existing result for this checkpoint (the old one goes to .trash/).
        ensemble: N > 1 checks the mean reward of the N newest checkpoints up to CHECKPOINT (written to
            <checkpoint>-ensemble<N>.json; the session must have kept N checkpoints).
    """
    from seairl.analysis.reward_check import reward_check

    out = reward_check(session, checkpoint or None, episodes, seed, bc_session or None, overwrite, progress=True,
                       ensemble=ensemble)
    stem = out["checkpoint"] + (f"-ensemble{ensemble}" if out.get("ensemble") else "")
    print(f"wrote {Path(session) / 'reward_check' / (stem + '.json')}")
    print(f"{'reward':<8} {'ρ(Σ, return)':>13} {'at a start':>11} {'ρ(Σ, success)':>14} {'random/expert':>14} {'EPIC':>6}")
    fmt = lambda v, f: "—" if v is None else format(v, f)
    for name, v in out["summary"].items():
        print(f"{name:<8} {fmt(v['spearman_return'], '+.2f'):>13} {fmt(v['spearman_return_paired'], '+.2f'):>11} "
              f"{fmt(v['spearman_success'], '+.2f'):>14} {fmt(v['random_fraction'], '.2f'):>14} {fmt(v['epic'], '.2f'):>6}")


def posterior_check_(session: tyro.conf.Positional[Path], checkpoint: str = "", seed: int = 0,
                     overwrite: bool = False) -> None:
    """Does the sub-task posterior find the experts' sub-tasks, better than a plain clustering?

    Runs the session's frozen posterior Q along its own demonstrations and sets c beside the experts' true
    phases: NMI / ARI, the same scores of k-means floors (on the actions and on standardised (s, a), with K =
    latent_dim and K = the number of phases), the NMI and floors on each scenario's rows alone (blind to how
    each scenario names its phases), and segments per episode (c's runs vs the phases', switches per
    100 steps, each c value's share of the steps; < 2 % is dead). Writes
    ``<session>/posterior_check/<checkpoint>.json`` (the Sub-task clusters and Latent timeline pages show it);
    an existing result is never replaced unless ``--overwrite`` (the old one moves to .trash/).

    Args:
        session: the session folder (a preset with a posterior: digail or seairl).
        checkpoint: checkpoint file name, or imitation (default: the latest; the posterior is frozen after pretraining).
        seed: the k-means floors' seed.
        overwrite: replace an existing result for this checkpoint (the old one goes to .trash/).
        ensemble: N > 1 checks the mean reward of the N newest checkpoints up to CHECKPOINT (written to
            <checkpoint>-ensemble<N>.json; the session must have kept N checkpoints).
    """
    from seairl.analysis.posterior_check import posterior_check

    out = posterior_check(session, checkpoint or None, overwrite, seed)
    print(f"wrote {Path(session) / 'posterior_check' / (out['checkpoint'] + '.json')}")
    seg = out["segments"]
    if out["has_ground_truth"]:
        print(f"NMI(c, phase) {out['posterior']['nmi']:.3f}   best floor {out['best_floor_nmi']:.3f}   "
              f"(c − floor {out['nmi_above_best_floor']:+.3f})")
        for k, v in out["floors"].items():
            print(f"  floor {k:<16} NMI {v['nmi']:.3f}  ARI {v['ari']:.3f}")
        if (w := out.get("within_scenario")) is not None:
            print(f"within a scenario (mean of {w['scenarios']}; blind to how each names its phases): "
                  f"NMI(c, phase) {w['nmi']:.3f}   best floor {w['best_floor_nmi']:.3f}   "
                  f"(c − floor {w['nmi_above_best_floor']:+.3f})")
        print(f"segments per episode: c {seg['c_segments_per_episode']:.1f}, true phases "
              f"{seg['phase_segments_per_episode']:.1f} (over-segmentation {seg['over_segmentation']:.2f})")
    else:
        print("no ground truth in this dataset: agreement and floors are not computed")
    print(f"switches per 100 steps {seg['switches_per_100_steps']:.1f}; share of each c "
          + " / ".join(f"{x:.3f}" for x in seg["c_share"]) + f" ({seg['dead_values']} below 2 %)")


def view(session: tyro.conf.Positional[Path], checkpoint: str = "", scenario: str = "", compare: str = "",
         seed: int = 1_000_000, port: int = 0, export: Path | None = None) -> None:
    """Play a checkpoint's rollout in the suite's real MuJoCo scene (viser, headless server on 127.0.0.1).

    Open the printed URL in a browser. The end effector and its trail are coloured by the sub-task c.

    Args:
        session: the session folder.
        checkpoint: checkpoint file name, or imitation (the first at 0.9 × the demonstrations' level) (default: the latest).
        scenario: scenario to show first (default: the session's first); a picker switches it.
        compare: SESSION2[:CKPT] — a second checkpoint's rollout of the same scenario and seed, on a second
            server stepped by the first one's slider.
        seed: seed of the rollout's positions.
        port: port of the first server (0 = a free one).
        export: write the rollout as a .viser scene recording (plays in a browser without Python) and exit.
    """
    from seairl.core.config import check_range
    from seairl.analysis.viewer import Viewer

    check_range("seed", seed, 0)
    check_range("port", port, 0, 65535)

    v = Viewer(session, checkpoint or None, scenario or None, compare or None, seed=seed, port=port)
    try:
        if export is not None:
            print(f"wrote {v.export(export)}")
            return
        for u in v.urls():
            print(f"viser viewer: {u}", flush=True)
        v.view.server.sleep_forever()
    finally:
        v.stop()


def sessions(sessions_dir: Path = Path("sessions")) -> None:
    """List sessions: algorithm, suite, seed, steps, status, best success."""
    from seairl.io.sessions import list_sessions

    rows = list_sessions(sessions_dir)
    if not rows:
        print(f"no sessions in {sessions_dir}/")
        return
    print(f"{'name':32s} {'algo':7s} {'suite':7s} {'seed':>4s} {'steps':>9s} {'state':9s} {'best':>5s}")
    for r in rows:
        best = r.get("best_success")
        print(f"{r['name'][:32]:32s} {r.get('algo', '?'):7s} {r.get('suite', '?'):7s} {r.get('seed', -1):4d} "
              f"{r.get('steps', 0):9d} {r['state']:9s} {'' if best is None else f'{best:.2f}':>5s}"
              + (f"  ({r['error']})" if r['state'] == 'corrupt' else ""))


def reproduce(budget: Literal["smoke", "small", "full"] = "small",
              suites: tuple[str, ...] = ("hopper", "walker", "fetch", "mt10", "ml5"),
              algos: tuple[str, ...] = ("gail", "digail", "eairl", "seairl", "bc"),
              seeds: int = 0, workers: int = 2, ray_address: str = "",
              sessions_dir: Path = Path("sessions"), learner: Literal["ppo", "sac"] = "ppo") -> None:
    """Run the experiment grid (algorithms x suites x seeds) on Ray; one session each.

    Sessions go to SESSIONS_DIR/reproduce-<budget>/<algo>-<suite>-s<seed>/. Finished sessions are
    skipped, so an interrupted grid resumes where it stopped (a half-trained session resumes from
    its checkpoint). Each session is one Ray task, retried once on failure; failures are reported
    and listed in grid.json. ML5 = training on the 5 train scenarios, then transfer to the 5
    transfer scenarios. Then `seairl report SESSIONS_DIR/reproduce-<budget>`.

    Budgets (env steps per suite, seeds, episodes: seairl.core.config.BUDGETS; README):
    smoke = one tiny iteration of everything (minutes), small = about 2 h on 2 cores,
    full = the paper's scale (a cluster).

    Args:
        budget: smoke, small or full.
        suites: suites to run (the grid may be run in chunks).
        algos: algorithms to run (bc = behaviour cloning on the same demonstrations).
        seeds: seeds per (algorithm, suite); 0 = the budget's default.
        workers: CPUs of the local Ray instance (one session per CPU); 0 = no Ray: every session
            in this process, one after another (for a debugger; a failed session is retried once).
        ray_address: submit to an existing Ray cluster instead (e.g. ray://host:10001 or auto);
            SESSIONS_DIR must then be on a file system all nodes share.
        sessions_dir: where the grid folder goes.
        learner: the adversarial methods' learner: ppo (the paper's; SESSIONS_DIR/reproduce-<budget>/) or
            sac (SESSIONS_DIR/reproduce-<budget>-sac/; BC is the same, ML5's transfer phase runs PPO).
    """
    from seairl.core.config import check_range
    from seairl.run.reproduce import run_grid

    check_range("seeds", seeds, 0)
    check_range("workers", workers, 0)

    grid = run_grid(budget, suites, algos, seeds or None, workers, ray_address, sessions_dir, learner=learner)
    if grid["failures"]:
        raise SystemExit(f"error: {len(grid['failures'])} sessions failed: "
                         + "; ".join(f"{f['session']}: {f['error']}" for f in grid["failures"]))


def report(grid: tyro.conf.Positional[Path], out: Path | None = None, data_dir: Path | None = None,
           adaptation: Path | None = None, reopt: tuple[Path, ...] = ()) -> None:
    """Write the results report of a reproduction grid: Markdown with Tables I-II beside the
    paper's numbers, Figs. 3-6 as PNGs, and the posterior's agreement with the true phases.

    Args:
        grid: a grid folder (sessions/reproduce-<budget>).
        out: the Markdown file (default: docs/results/<budget>/report.md); figures go beside it.
        data_dir: where the grid's results files are copied (metrics, evaluations, final analysis; no
            checkpoints), so the report can be rebuilt from them (default: docs/results/data/<budget>/).
        adaptation: a folder of few-demonstration adaptation sessions (experiments/adapt_study.sh's, or its
            committed copy docs/results/data/ml5-adapt/): adds its table and curves as a section.
        reopt: folders of sessions with re-optimisation runs (`seairl transfer SESSION --scenarios train`, e.g.
            experiments/reopt_study.sh's): adds the learned-reward vs oracle table (the grid's own sessions'
            runs are always read).
    """
    from seairl.analysis.report import write_report

    if adaptation is not None and not Path(adaptation).is_dir():
        raise SystemExit(f"error: --adaptation {adaptation}: no such folder")      # before any work
    for f in reopt:
        if not Path(f).is_dir():
            raise SystemExit(f"error: --reopt {f}: no such folder")
    path = write_report(grid, out, data_dir, adaptation=adaptation, reopt=reopt)
    print(f"wrote {path}")


COMMANDS = {"suites": suites, "demos": demos, "experts": experts, "eval": eval_,
            "transfer": transfer_, "reward-check": reward_check_, "posterior-check": posterior_check_, "sessions": sessions, "view": view, "bench": bench,
            "reproduce": reproduce, "report": report}


def main(argv: list[str] | None = None) -> None:
    from seairl.envs import UnknownNameError
    from seairl.data.demos import DatasetError

    from seairl.core.config import ConfigError
    from seairl.io.sessions import SessionError
    from seairl.analysis.viewer import ViewerError
    from seairl.analysis.report import ReportError
    from seairl.data.sb3 import ExpertError

    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv and argv[0] == "train":
            return train_cli(argv[1:])
        if not argv or argv[0] in ("-h", "--help"):
            print("subcommands: train, " + ", ".join(COMMANDS) + "  (each has --help)")
        tyro.extras.subcommand_cli_from_dict(COMMANDS, args=argv,
                                             description="SEAIRL workbench command line")
    except (UnknownNameError, DatasetError, FileNotFoundError, ConfigError, SessionError, ViewerError, ReportError,
            ExpertError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2)


if __name__ == "__main__":
    main()
