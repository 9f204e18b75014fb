"""``seairl`` command line: every subcommand has ``--help``."""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Literal

import tyro


def suites() -> None:
    """List the benchmark suites, their scenarios, metric and episode length."""
    from seairl.envs import SUITES

    for s in SUITES.values():
        print(f"{s.name:7s} metric={s.metric:7s} episode_length={s.episode_length}")
        print(f"        scenarios: {', '.join(s.scenarios)}")
        if s.transfer_scenarios:
            print(f"        transfer : {', '.join(s.transfer_scenarios)}")


def demos(suite: str, out: Path, episodes_per_scenario: int = 20, seed: int = 0,
          scenario: tuple[str, ...] = (), keep_failed: bool = False) -> None:
    """Write unlabeled expert demonstrations of SUITE to OUT (.npz, see seairl.data.demos).

    Args:
        suite: hopper, walker, fetch, mt10 or ml5 (ml5: its train scenarios only).
        out: output file; written atomically.
        episodes_per_scenario: expert episodes per scenario.
        seed: base environment seed (episode j of scenario k uses seed + 1000 k + j).
        scenario: restrict to these scenarios (default: all of the suite's train scenarios).
        keep_failed: keep manipulation episodes in which the expert never succeeded
            (default: discard them and try the next seed; the count is kept in the file).
    """
    from seairl.data.demos import collect_demos, save_demos

    d = collect_demos(suite, episodes_per_scenario, seed=seed, scenarios=scenario or None,
                      keep_failed=keep_failed)
    save_demos(d, out)
    import numpy as np
    print(f"wrote {out}: {len(d)} transitions, {d.num_episodes} episodes, "
          f"mean return {np.mean(d.meta['episode_return']):.1f}, "
          f"success {np.mean(d.meta['episode_success']):.2f}")


def experts(suite: str, episodes: int = 10, seed: int = 10_000,
            out: Path | None = None) -> None:
    """Measure the experts of SUITE: success rate per scenario, or mean return.

    Args:
        suite: hopper, walker, fetch, mt10 or ml5 (ml5 measures train and transfer scenarios).
        episodes: episodes per scenario.
        seed: base environment seed (kept apart from the demonstration seeds).
        out: also write the result as JSON here.
    """
    from seairl.experts.evaluate import evaluate_experts

    res = evaluate_experts(suite, episodes, seed)
    print(json.dumps(res, indent=2))
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=2))


def bench(what: Literal["env"], out: Path = Path("docs/results/env_throughput.json"),
          seconds: float = 5.0, repeats: int = 3) -> None:
    """Benchmarks that write results files (not tests).

    Args:
        what: ``env``: raw environment steps/s of every suite with 1 and 2 worker processes.
        out: results file (JSON; a Markdown table is written beside it).
        seconds: measuring time per configuration and repeat.
        repeats: repeats per configuration; the median is reported.
    """
    from seairl.bench import env_throughput

    env_throughput.main(out, seconds, repeats)


COMMANDS = {"suites": suites, "demos": demos, "experts": experts, "bench": bench}


def main(argv: list[str] | None = None) -> None:
    from seairl.envs import UnknownNameError
    from seairl.data.demos import DatasetError

    try:
        tyro.extras.subcommand_cli_from_dict(COMMANDS, args=argv,
                                             description="SEAIRL workbench command line")
    except (UnknownNameError, DatasetError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2)


if __name__ == "__main__":
    main()
