"""A floor with the scripted experts' own structure (issue 52): switching linear regression on a demonstrations file.

The Meta-World scripted experts act as proportional controllers towards a per-phase target, so within a phase
a ≈ W s + b is nearly linear in the (standardised) state. K linear maps fitted by hard EM (assign each row to the
map that predicts its action best, refit each map by ridge regression; 4 random starts and one from k-means on the
actions, the lowest squared error kept) give a clustering that knows the experts' form but not time. If it found
the phases well, a decoder of that form (one linear map per c) would be a lever for the VAE. NMI with the true
phase index (the report's NMI(c, phase)), beside k-means on the actions, K = 3 and K = the number of phases.
    python experiments/posterior_slr_floor.py OUT DEMOS.npz [DEMOS.npz ...]"""
import sys
import time
from pathlib import Path

import numpy as np
from sklearn.cluster import KMeans
from sklearn.metrics import normalized_mutual_info_score as nmi

from _common import write_results
from seairl.data.demos import load_any


def switching_linear(X, A, K, labels, rng, iters=50, lam=1e-2):
    """Hard-EM switching linear regression from ``labels``; returns (labels, squared error)."""
    for _ in range(iters):
        W = []
        for k in range(K):
            m = labels == k
            if m.sum() < X.shape[1]:                 # an emptied map restarts on a random tenth of the rows
                m = rng.random(len(X)) < 0.1
            W.append(np.linalg.solve(X[m].T @ X[m] + lam * np.eye(X.shape[1]), X[m].T @ A[m]))
        R = np.stack([((A - X @ w) ** 2).sum(1) for w in W], 1)
        new = R.argmin(1)
        if (new == labels).all():
            break
        labels = new
    return labels, float(R[np.arange(len(X)), labels].sum())


def floor_rows(path: Path) -> list[dict]:
    """One row per K (3 and the number of phases) of the demonstrations at ``path``: k-means on the actions and the
    switching linear regression (best of 4 random starts and one from that k-means), NMI with the phase index."""
    d = load_any(str(path))
    S, A, ph = d.obs.astype(np.float64), d.action.astype(np.float64), np.asarray(d.true_phase)
    X = np.concatenate([(S - S.mean(0)) / np.maximum(S.std(0), 1e-6), np.ones((len(S), 1))], 1)
    rows = []
    for K in sorted({3, len(np.unique(ph[ph >= 0]))}):
        t0 = time.time()
        km = KMeans(K, n_init=4, random_state=0).fit_predict(A)
        starts = [(np.random.default_rng(seed), None) for seed in range(4)] + [(np.random.default_rng(4), km)]
        fits = [switching_linear(X, A, K, (rng.integers(K, size=len(X)) if init is None else init.copy()), rng)
                for rng, init in starts]
        best = min(fits, key=lambda f: f[1])
        known = ph >= 0
        rows.append({"demos": path.name, "rows": int(len(X)), "K": K, "kmeans_actions_nmi": float(nmi(ph[known], km[known])),
                     "switching_linear_nmi": float(nmi(ph[known], best[0][known])), "seconds": time.time() - t0})
    return rows


def main(out: Path, paths: list[Path]) -> None:
    res = {"what": __doc__.split("\n\n")[0], "date": time.strftime("%Y-%m-%d %H:%M"),
           "rows": [r for p in paths for r in floor_rows(p)]}

    def md(res, path):
        lines = [f"# The posterior's floors: switching linear regression ({res['date']})", "",
                 "K linear maps a ≈ W_k [s; 1] by hard EM on the expert's rows (experiments/posterior_slr_floor.py), "
                 "beside k-means on the actions; NMI with the true phase index. Nothing is chosen here.", "",
                 "| demonstrations | rows | K | k-means(a) NMI | switching linear NMI | seconds |", "|---|---:|---:|---:|---:|---:|"]
        lines += [f"| {r['demos']} | {r['rows']:,} | {r['K']} | {r['kmeans_actions_nmi']:.2f} | {r['switching_linear_nmi']:.2f} | "
                  f"{r['seconds']:.0f} |" for r in res["rows"]]
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]])
