"""Issue 52: does c find the phases *within* each scenario? NMI(c, phase) per scenario beside k-means per scenario.

The report's NMI(c, phase) pools every scenario's rows against the phase index, which the scripted experts share
across scenarios (phase 0 of door-unlock and phase 0 of button-press-topdown are one label) although their actions
differ. Here, per scenario, the same default pretraining's c against that scenario's phases, beside k-means on that
scenario's actions (K = the session's latent_dim, and K = its number of phases when that is 2 or more), then the
mean over scenarios (scenarios with one phase left out: NMI is undefined there). Pretraining only, the preset's
defaults, c as the trainer labels the expert's rows. Resumable (one JSON row per run in WORKDIR).
    python experiments/posterior_per_scenario.py WORKDIR OUT "suite=demos.npz" [...] [--seeds 0,1,2]"""
import sys
import time
from pathlib import Path

import numpy as np

from _common import cached_row, pm, study_args, write_results


def per_scenario(c, d, K: int) -> dict:
    """Mean over the scenarios with ≥ 2 phases of NMI(c, phase) and of the best k-means(a) floor, and how many."""
    from sklearn.cluster import KMeans
    from sklearn.metrics import normalized_mutual_info_score as nmi

    from seairl.analysis.posterior_check import nmi_per_scenario
    per = nmi_per_scenario(c, d.true_phase, d.scenario)
    ours, floor = list(per.values()), []
    for s in per:
        m = (d.scenario == int(s)) & (d.true_phase >= 0)
        ph = d.true_phase[m]
        n_ph = len(np.unique(ph))
        floor.append(max(nmi(ph, KMeans(k, n_init=4, random_state=0).fit_predict(d.action[m].astype(np.float64)))
                         for k in sorted({K, n_ph})))
    return {"scenarios": len(ours), "nmi_within": float(np.mean(ours)), "floor_within": float(np.mean(floor))}


def run(work: Path, suite: str, demos: str, seed: int) -> dict:
    from seairl.analysis.posterior_check import check_trainer, pretrained
    from seairl.core.config import preset

    def compute():
        cfg = preset("seairl", suite=suite, seed=seed, demos=demos, disc_random_negatives=0,
                     sessions_dir=str(work / "sessions"), session=f"{suite}-s{seed}")
        t0 = time.time()
        tr = pretrained(cfg)
        out = check_trainer(tr)
        return {"suite": suite, "demos": demos, "seed": seed, "nmi_pooled": out["posterior"]["nmi"],
                "floor_pooled": out["best_floor_nmi"], "nmi_scenario_phase": out["posterior"]["nmi_scenario_phase"],
                **per_scenario(tr.expert.c.numpy(), tr.demos, tr.models.latent_dim), "seconds": time.time() - t0}
    return cached_row(work / f"{suite}-s{seed}.json", compute)


def main(argv) -> None:
    work, out, opts, suites = study_args(argv)
    seeds = [int(s) for s in opts.get("--seeds", "0,1,2").split(",")]
    work.mkdir(parents=True, exist_ok=True)
    rows = [run(work, s, d, seed) for seed in seeds for s, d in suites]
    res = {"what": __doc__.split("\n\n")[0], "date": time.strftime("%Y-%m-%d %H:%M"),
           "protocol": "SEAIRL pretraining only, the preset's defaults (state dropout 0.9 on ML5 / MT10 / Fetch; K = 3), "
                       "demonstrations " + ", ".join(f"{s}: {d}" for s, d in suites) + "; two runs at a time on the "
                       "2-core x86_64 machine", "rows": rows}

    def md(res, path):
        lines = [f"# The posterior's c within each scenario ({res['date']})", "", res["what"], "",
                 res["protocol"] + ". Made with `experiments/posterior_per_scenario.py`. Mean ± std over seeds.", "",
                 "| suite | n | scenarios with ≥ 2 phases | NMI(c, phase) pooled | best floor pooled | NMI(c, (scenario, phase)) | "
                 "NMI(c, phase) within a scenario | k-means(a) within a scenario | seconds |",
                 "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for suite in sorted({r["suite"] for r in res["rows"]}):
            rs = [r for r in res["rows"] if r["suite"] == suite]
            f = lambda k, fmt=".2f": pm([r[k] for r in rs], fmt)  # noqa: E731
            lines.append(f"| {suite} | {len(rs)} | {rs[0]['scenarios']} | {f('nmi_pooled')} | {f('floor_pooled')} | "
                         f"{f('nmi_scenario_phase')} | {f('nmi_within')} | {f('floor_within')} | {f('seconds', '.0f')} |")
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(sys.argv[1:])
