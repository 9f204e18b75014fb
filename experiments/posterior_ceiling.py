"""A ceiling for the sub-task posterior (issue 52): how much of the experts' true phase can any posterior read from
its inputs? A supervised classifier (scikit-learn's histogram gradient boosting) is fitted to predict the true
phase index from each feature set on half of the demonstrations' episodes (the even-numbered ones) and scored on the
other half with the report's measure, NMI(prediction, phase) pooled over the file's scenarios (and per scenario,
averaged: "within"). Feature sets: Q's inputs without c_{t−1} (s_t, a_{t−1}: what our Q reads besides its own
previous c), s_t alone, a_t alone (what the k-means floor clusters), and s_t, a_{t−1} with the true phase_{t−1}
(a posterior whose c_{t−1} were already the phase: a loose upper limit). Where the first one is far above the
posterior's NMI the inputs are not what holds c back; the unsupervised objective is.
    python experiments/posterior_ceiling.py OUT DEMOS.npz [DEMOS.npz ...]"""
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.metrics import normalized_mutual_info_score as nmi

from _common import write_results
from seairl.data.demos import load_any

FEATURES = ("s_t, a_{t−1}", "s_t", "a_t", "s_t, a_{t−1}, phase_{t−1}")


def shifted(x: np.ndarray, ep: np.ndarray) -> np.ndarray:
    """x_{t−1} within each episode, zeros at its first step (as Q's a_{t−1} at t = 0)."""
    prev = np.zeros_like(x)
    prev[1:] = x[:-1]
    prev[np.r_[True, ep[1:] != ep[:-1]]] = 0
    return prev


def rows_for(path: Path) -> list[dict]:
    d = load_any(path)
    s, a, ep, phase, scn = (np.asarray(getattr(d, k)) for k in ("obs", "action", "episode", "true_phase", "scenario"))
    keep = phase >= 0
    prev_a, prev_phase = shifted(a, ep), shifted(phase[:, None].astype(float) + 1, ep)   # +1: 0 = "no previous step"
    feats = {FEATURES[0]: np.hstack([s, prev_a]), FEATURES[1]: s, FEATURES[2]: a,
             FEATURES[3]: np.hstack([s, prev_a, prev_phase])}
    train, test = keep & (ep % 2 == 0), keep & (ep % 2 == 1)
    out = []
    for name, X in feats.items():
        t0 = time.perf_counter()
        clf = HistGradientBoostingClassifier(max_iter=200, random_state=0).fit(X[train], phase[train])
        pred = clf.predict(X[test])
        within = [nmi(phase[test][scn[test] == k], pred[scn[test] == k]) for k in np.unique(scn[test])]
        out.append({"suite": d.suite, "demos": str(path), "features": name, "train_rows": int(train.sum()),
                    "test_rows": int(test.sum()), "nmi": float(nmi(phase[test], pred)),
                    "within": float(np.mean(within)), "accuracy": float(np.mean(pred == phase[test])),
                    "seconds": time.perf_counter() - t0})
        print(f"{d.suite} {name}: NMI {out[-1]['nmi']:.2f}, within {out[-1]['within']:.2f}, "
              f"accuracy {out[-1]['accuracy']:.2f} ({out[-1]['seconds']:.0f} s)", flush=True)
    return out


def write_md(res: dict, path: Path) -> None:
    lines = [f"# A supervised ceiling for the posterior's NMI(c, phase) ({res['date']})", "", res["what"], "",
             "| suite | features | NMI(prediction, phase) | within a scenario | accuracy | train / test rows | seconds |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for r in res["rows"]:
        lines.append(f"| {r['suite']} | {r['features']} | {r['nmi']:.2f} | {r['within']:.2f} | {r['accuracy']:.2f} | "
                     f"{r['train_rows']:,} / {r['test_rows']:,} | {r['seconds']:.0f} |")
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str]) -> None:
    out, files = Path(argv[0]), [Path(p) for p in argv[1:]]
    for f in files:
        if not f.is_file():
            raise SystemExit(f"{f}: no such demonstrations file")
    res = {"date": time.strftime("%Y-%m-%d %H:%M"),
           "what": "A classifier (histogram gradient boosting, 200 iterations) fitted to the true phase index on the "
                   "even-numbered episodes and scored on the odd ones: NMI pooled over scenarios as the report's "
                   "NMI(c, phase), within = per scenario, averaged. The first row's inputs are Q's without its own "
                   "c_{t−1}; the last one adds the true previous phase (a loose upper limit). Made with "
                   f"`python experiments/posterior_ceiling.py {' '.join(argv)}`. Machine: {platform.machine()}, one "
                   "thread" + (f", beside {os.environ['BESIDE']}" if os.environ.get("BESIDE") else "") + ".",
           "rows": [r for f in files for r in rows_for(f)]}
    write_results(res, out, write_md)


if __name__ == "__main__":
    main(sys.argv[1:])
