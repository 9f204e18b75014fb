"""Issue 52, in one table per suite: every posterior lever measured so far and what it reached, beside the bar and
the bounds (read from the committed results files only; nothing is run).

Per suite (ML5's train scenarios, MT10, Fetch): each arm of each posterior study (SEAIRL pretraining only, Q frozen
after it as in Alg. 1; 3 seeds unless n says otherwise) with NMI(c, phase) pooled over the scenarios, within a
scenario (where the study recorded it), the best k-means floor on the same rows, over-segmentation and dead values;
then the bar (the best floor + 0.1; ≥ 0.6 on one Meta-World suite) and what bounds it: the true phases renamed at
random per scenario (perfect segments, arbitrary names: what the pooled score gives a posterior that finds every
segment but cannot know that branch k of one scripted policy is "the same" as branch k of another), the other
clusterings (switching linear regression, a Gaussian HMM), and a supervised classifier's held-out NMI from Q's inputs.
    python experiments/posterior_tried.py OUT"""
import json
import sys
import time
from pathlib import Path

import numpy as np

from _common import pm, write_results

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"
STRUCTURE_ARMS = {
    "zeros90": "the default: decoder's state zeroed on 90 % of rows (`--vae-state-dropout 0.9`), K = 3",
    "first50": "decoder shown the episode's first state instead of zeros, on 50 % of rows",
    "first90": "… on 90 % of rows", "first99": "… on 99 % of rows",
    "start0": "c₀ = 0 at every episode's start (Q's logits masked)",
    "l2r": "left-to-right order on c (c₀ = 0, c_t ∈ {c_{t−1}, c_{t−1} + 1})",
    "k6": "K = 6", "k13": "K = 13 (ML5's (scenario, phase) pairs)", "k4": "K = 4 (Fetch's phases)",
    "l2rk4": "left-to-right order on c, K = 4 (`--posterior-order left-to-right --latent-dim 4`)",
    "l2rb2": "left-to-right, the stay logit + 2", "l2rb4": "left-to-right, the stay logit + 4",
    "l2rb2k4": "left-to-right, the stay logit + 2, K = 4", "l2rb4k4": "left-to-right, the stay logit + 4, K = 4",
    "temp1": "Gumbel-softmax at a fixed τ = 1 (default anneals 2 → 0.5)", "temp01": "τ annealed 2 → 0.1",
    "prevexp": "Q fed the demonstrated a_{t−1} while pretraining (the paper's VAE)",
    "use01": "a usage term against dead values, 0.1 · KL(batch-mean Q ‖ uniform)", "use1": "… the same at weight 1",
    "l2rk4use01": "left-to-right, K = 4, with the usage term at 0.1", "l2rk4use1": "… at weight 1"}
STUDIES = ("posterior_levers", "posterior_sticky_dropout", "posterior_structure", "posterior_settings",
           "posterior_settings_mt10", "posterior_structure_fetch", "posterior_structure_mt10",
           "posterior_structure_ml5_l2r_bias", "posterior_usage")
SUITES = ("ml5", "mt10", "fetch")
DEMOS = {"ml5": "ml5_demos.npz", "mt10": "mt10_demos.npz", "fetch": "fetch_demos.npz"}


def describe(study: str, arm: str, row: dict) -> str:
    if study == "posterior_levers":
        opts = row["options"].strip()
        return f"`{opts}`" if opts and opts != "(defaults)" else "no decoder state dropout (the paper's VAE; the default then)"
    if study == "posterior_sticky_dropout":
        return ("the default (dropout 0.9)" if arm == "sdrop90" else
                f"sticky prior p(c_t = c_{{t−1}}) = {row['rho']}, KL weight β = {row['beta']}, with dropout 0.9")
    return STRUCTURE_ARMS.get(arm, arm)


def lever_rows() -> list[dict]:
    out = []
    for study in STUDIES:
        path = RESULTS / f"{study}.json"
        if not path.exists():
            continue
        rows = json.loads(path.read_text())["rows"]
        for suite in SUITES:
            for arm in dict.fromkeys(r["arm"] for r in rows if r["suite"] == suite):
                rs = [r for r in rows if r["suite"] == suite and r["arm"] == arm]
                out.append({"suite": suite, "study": study, "arm": arm, "what": describe(study, arm, rs[0]), "n": len(rs),
                            "nmi": [r["nmi"] for r in rs], "within": [r.get("nmi_within") for r in rs],
                            "floor": [r["best_floor_nmi"] for r in rs], "over_segmentation": [r["over_segmentation"] for r in rs],
                            "dead": [r["dead_values"] for r in rs],
                            "seconds": [r.get("seconds", r.get("pretrain_seconds")) for r in rs]})
    return out


def bound_rows() -> list[dict]:
    out = []
    bounds = json.loads((RESULTS / "posterior_bounds.json").read_text())["rows"]
    ceiling = json.loads((RESULTS / "posterior_ceiling.json").read_text())["rows"]
    slr = json.loads((RESULTS / "posterior_slr_floor.json").read_text())["rows"]
    for suite in SUITES:
        b = [r for r in bounds if r["demos"] == DEMOS[suite]]
        ren = next(r for r in b if r["method"].startswith("true phases"))
        out.append({"suite": suite, "what": "the true phases, renamed at random per scenario (200 draws: mean, range)",
                    "nmi": f"{ren['nmi']:.2f} ({ren['nmi_min']:.2f}-{ren['nmi_max']:.2f})", "within": "1.00",
                    "source": "posterior_bounds"})
        for method in ("k-means(a)", "Gaussian HMM(a)"):
            best = max((r for r in b if r["method"] == method), key=lambda r: r["nmi"])
            out.append({"suite": suite, "what": f"{method}, best K ({best['K']})", "nmi": f"{best['nmi']:.2f}",
                        "within": f"{best['within_pooled']:.2f}", "source": "posterior_bounds"})
        for r in slr:
            if r["demos"] == DEMOS[suite]:
                out.append({"suite": suite, "what": f"switching linear regression a ≈ W_k [s; 1], K = {r['K']}",
                            "nmi": f"{r['switching_linear_nmi']:.2f}", "within": "—", "source": "posterior_slr_floor"})
        c = next(r for r in ceiling if r["suite"] == suite and r["features"] == "s_t, a_{t−1}")
        out.append({"suite": suite, "what": "supervised classifier from Q's inputs (s_t, a_{t−1}), held-out episodes",
                    "nmi": f"{c['nmi']:.2f}", "within": f"{c['within']:.2f}", "source": "posterior_ceiling"})
    return out


def main(out: Path) -> None:
    res = {"what": __doc__.split("\n\n")[0], "date": time.strftime("%Y-%m-%d %H:%M"), "levers": lever_rows(),
           "bounds": bound_rows()}

    def md(res, path):
        lines = [f"# The sub-task posterior: everything tried, and what bounds it ({res['date']})", "",
                 __doc__.split("\n\n", 1)[1].rsplit("\n    python", 1)[0].strip(), "",
                 "Made with `python experiments/posterior_tried.py docs/results/posterior_tried`. Mean ± std over "
                 "seeds; — where a study did not record it. Seconds: pretraining (and labelling, where the study timed "
                 "both) of one run, on this 2-core machine beside the study's other runs (each study's file says "
                 "what ran beside it).", ""]
        for suite in SUITES:
            ls = [r for r in res["levers"] if r["suite"] == suite]
            floor = max(float(np.mean(r["floor"])) for r in ls)      # the best floor at any K an arm used
            floor3 = float(np.mean(ls[0]["floor"]))                   # the paper's VAE at K = 3 (posterior_levers' base)
            best = max((r for r in ls if r["n"] >= 3), key=lambda r: np.mean(r["nmi"]))
            bar = floor + 0.1
            lines += [f"## {suite}", "",
                      f"Bar: NMI(c, phase) ≥ the best floor + 0.1: **{floor3 + 0.1:.2f}** at K = 3 (floor {floor3:.2f}), "
                      f"**{bar:.2f}** at the best K any arm used (floor {floor:.2f})"
                      + (" (and ≥ 0.6 on ML5 or MT10)" if suite != "fetch" else "")
                      + f". Best arm of ≥ 3 seeds: {np.mean(best['nmi']):.2f} ({best['what']}; {best['study']}), "
                      f"{np.mean(best['nmi']) - floor3 - 0.1:+.2f} from the K = 3 bar. The floor column is each arm's own (K = its "
                      "latent dim and the number of phases), as the posterior check reports it.", "",
                      "| what was tried | n | NMI(c, phase) | within a scenario | best floor | over-segmentation | "
                      "dead values | seconds a run | study |", "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
            for r in ls:
                lines.append(f"| {r['what']} | {r['n']} | {pm(r['nmi'])} | {pm(r['within'])} | {pm(r['floor'])} | "
                             f"{pm(r['over_segmentation'])} | {pm(r['dead'], '.1f', '.1f')} | {pm(r['seconds'], '.0f', '.0f')} | "
                             f"[{r['study']}]({r['study']}.md) |")
            lines += ["", "| bound / other clustering | NMI, pooled | within a scenario | source |", "|---|---:|---:|---|"]
            lines += [f"| {b['what']} | {b['nmi']} | {b['within']} | [{b['source']}]({b['source']}.md) |"
                      for b in res["bounds"] if b["suite"] == suite]
            lines.append("")
        path.write_text("\n".join(lines))
    write_results(res, out, md)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
