"""What an unsupervised posterior can reach on the report's NMI(c, phase) (issue 52): two bounds on the same rows.

1. **Names, not segments.** The report's NMI(c, phase) pools every scenario and scores c against the phase *index*
   (phase k = the k-th branch of that scenario's scripted policy, in source order). An unsupervised c may find each
   scenario's segments exactly and still name them differently from one scenario to the next: nothing in the data
   says that branch 0 of button-press is "the same sub-task" as branch 0 of door-open. The first bound scores the
   true phases themselves after a random renaming per scenario (each scenario's phase ids mapped one-to-one onto
   0..P-1, P the most phases of any scenario; 200 draws): the pooled NMI of perfect segments with arbitrary names.
2. **Time-aware clustering of the same data.** A Gaussian hidden Markov model (diagonal covariances, transitions and
   start probabilities learned by Baum-Welch, Viterbi labels; best log-likelihood of 3 starts from k-means) on the
   actions and on standardised (s, a), K = 3 and K = the number of phases: the k-means floors plus a notion of
   "stays in a state", i.e. what a sticky posterior of the simplest form finds. Fitted on all of a suite's
   demonstrations (one model, as the posterior is one model) and on each scenario alone ("within").

Nothing is chosen here.
    python experiments/posterior_bounds.py OUT DEMOS.npz [DEMOS.npz ...]"""
import sys
import time
from pathlib import Path

import numpy as np
from scipy.special import logsumexp
from sklearn.cluster import KMeans
from sklearn.metrics import normalized_mutual_info_score as nmi

from _common import write_results
from seairl.analysis.posterior_check import nmi_per_scenario, runs_per_episode
from seairl.data.demos import load_any


def renamed_truth_nmi(ph, scenario, rng, draws=200):
    """Pooled NMI of the true phases renamed at random per scenario (bound 1): (mean, min, max) over ``draws``."""
    P = int(ph.max()) + 1
    out = []
    for _ in range(draws):
        lab = np.empty_like(ph)
        for s in np.unique(scenario):
            m = scenario == s
            ids = np.unique(ph[m])
            names = rng.permutation(P)[:len(ids)]
            lab[m] = names[np.searchsorted(ids, ph[m])]
        out.append(nmi(ph, lab))
    return float(np.mean(out)), float(np.min(out)), float(np.max(out))


def _padded(X, episode):
    """[E, T, d] episodes (in order of first appearance) padded with zeros, the [E, T] mask, and each row's (e, t)."""
    eps, first = np.unique(episode, return_index=True)
    eps = eps[np.argsort(first)]
    idx = {e: i for i, e in enumerate(eps)}
    e_of = np.array([idx[e] for e in episode])
    t_of = np.zeros(len(X), int)
    for i in range(len(eps)):
        m = e_of == i
        t_of[m] = np.arange(m.sum())
    T = t_of.max() + 1
    Y, mask = np.zeros((len(eps), T, X.shape[1])), np.zeros((len(eps), T), bool)
    Y[e_of, t_of], mask[e_of, t_of] = X, True
    return Y, mask, e_of, t_of


def gaussian_hmm(X, episode, K, seed, iters=60):
    """Diagonal Gaussian HMM by Baum-Welch from a k-means start; (Viterbi labels per row, log-likelihood)."""
    Y, mask, e_of, t_of = _padded(X, episode)
    E, T, d = Y.shape
    lab = KMeans(K, n_init=2, random_state=seed).fit_predict(X)
    mu = np.stack([X[lab == k].mean(0) for k in range(K)])
    var = np.stack([X[lab == k].var(0) + 1e-3 for k in range(K)])
    logA = np.log(np.full((K, K), 0.1 / max(K - 1, 1)) + np.eye(K) * (0.9 - 0.1 / max(K - 1, 1)))
    logpi = np.log(np.full(K, 1 / K))
    prev = -np.inf
    for _ in range(iters):
        logB = -0.5 * (((Y[:, :, None, :] - mu) ** 2 / var).sum(-1) + np.log(2 * np.pi * var).sum(-1))   # [E,T,K]
        logB = np.where(mask[:, :, None], logB, 0.0)          # padding: no evidence, and no transition (below)
        la = np.zeros((E, T, K))
        la[:, 0] = logpi + logB[:, 0]
        for t in range(1, T):
            step = logsumexp(la[:, t - 1, :, None] + logA, axis=1) + logB[:, t]
            la[:, t] = np.where(mask[:, t, None], step, la[:, t - 1])
        lb = np.zeros((E, T, K))
        for t in range(T - 2, -1, -1):
            step = logsumexp(logA + (logB[:, t + 1] + lb[:, t + 1])[:, None, :], axis=2)
            lb[:, t] = np.where(mask[:, t + 1, None], step, lb[:, t + 1])
        ll_e = logsumexp(la[:, -1], axis=1)          # each episode's log-likelihood (the padded tail carries it)
        ll = ll_e.sum()
        g = np.exp(la + lb - logsumexp(la + lb, axis=2, keepdims=True)) * mask[:, :, None]      # [E,T,K]
        xi = (la[:, :-1, :, None] + logA + (logB[:, 1:] + lb[:, 1:])[:, :, None, :]
              - ll_e[:, None, None, None])
        xi = np.exp(xi) * (mask[:, 1:, None, None])
        w = g.sum((0, 1)) + 1e-9
        mu = np.einsum("etk,etd->kd", g, Y) / w[:, None]
        var = np.einsum("etk,etkd->kd", g, (Y[:, :, None, :] - mu) ** 2) / w[:, None] + 1e-3
        A = xi.sum((0, 1)) + 1e-6
        logA = np.log(A / A.sum(1, keepdims=True))
        logpi = np.log(g[:, 0].sum(0) / E + 1e-9)
        if ll - prev < 1e-4 * abs(ll):
            break
        prev = ll
    # Viterbi
    logB = -0.5 * (((Y[:, :, None, :] - mu) ** 2 / var).sum(-1) + np.log(2 * np.pi * var).sum(-1))
    delta = logpi + logB[:, 0]
    back = np.zeros((E, T, K), int)
    for t in range(1, T):
        cand = delta[:, :, None] + logA                      # [E, from, to]
        back[:, t] = cand.argmax(1)
        step = cand.max(1) + logB[:, t]
        delta = np.where(mask[:, t, None], step, delta)
        back[:, t] = np.where(mask[:, t, None], back[:, t], np.arange(K))
    path = np.zeros((E, T), int)
    path[:, -1] = delta.argmax(1)
    for t in range(T - 1, 0, -1):
        path[:, t - 1] = back[np.arange(E), t, path[:, t]]
    return path[e_of, t_of], float(ll)


def best_hmm(X, episode, K, starts=3):
    fits = [gaussian_hmm(X, episode, K, seed) for seed in range(starts)]
    return max(fits, key=lambda f: f[1])[0]


def over_segmentation(lab, ph, episode):
    return float(np.mean(runs_per_episode(lab, episode) / runs_per_episode(ph, episode)))


def within_of(lab, ph, scn):
    """NMI of one labelling with the phase in each scenario that has more than one phase, averaged: the posterior
    check's "within a scenario" (blind to how each scenario's segments are named)."""
    return float(np.mean(list(nmi_per_scenario(lab, ph, scn).values())))


def bound_rows(path: Path, rng) -> list[dict]:
    d = load_any(str(path))
    known = np.asarray(d.true_phase) >= 0
    S, A = d.obs[known].astype(np.float64), d.action[known].astype(np.float64)
    ph, scn, ep = np.asarray(d.true_phase)[known], np.asarray(d.scenario)[known], np.asarray(d.episode)[known]
    ep = scn.astype(np.int64) * 100_000 + ep            # episode ids unique across scenarios
    SA = np.concatenate([S, A], 1)
    SA = (SA - SA.mean(0)) / np.maximum(SA.std(0), 1e-8)
    P = len(np.unique(ph))
    per_scn = max(len(np.unique(ph[scn == s])) for s in np.unique(scn))
    t0 = time.time()
    mean, lo, hi = renamed_truth_nmi(ph, scn, rng)
    rows = [{"demos": path.name, "method": "true phases, renamed per scenario", "K": P, "nmi": mean, "nmi_min": lo,
             "nmi_max": hi, "within_pooled": 1.0, "within": 1.0, "over_segmentation": 1.0, "seconds": time.time() - t0}]
    for feats, X in (("a", A), ("(s, a)", SA)):
        for K in sorted({3, per_scn, P}):
            t0 = time.time()
            km = KMeans(K, n_init=4, random_state=0).fit_predict(X)
            hmm = best_hmm(X, ep, K)
            within_km, within_hmm = [], []
            for s in np.unique(scn):
                m = scn == s
                Ks = len(np.unique(ph[m]))
                if Ks < 2:
                    continue
                within_km.append(nmi(ph[m], KMeans(Ks, n_init=4, random_state=0).fit_predict(X[m])))
                within_hmm.append(nmi(ph[m], best_hmm(X[m], ep[m], Ks)))
            dt = time.time() - t0
            rows.append({"demos": path.name, "method": f"k-means({feats})", "K": K, "nmi": float(nmi(ph, km)),
                         "within_pooled": within_of(km, ph, scn), "within": float(np.mean(within_km)),
                         "over_segmentation": over_segmentation(km, ph, ep), "seconds": dt})
            rows.append({"demos": path.name, "method": f"Gaussian HMM({feats})", "K": K, "nmi": float(nmi(ph, hmm)),
                         "within_pooled": within_of(hmm, ph, scn), "within": float(np.mean(within_hmm)),
                         "over_segmentation": over_segmentation(hmm, ph, ep), "seconds": dt})
            print(rows[-2], rows[-1], flush=True)
    return rows


def main(out: Path, paths: list[Path]) -> None:
    rng = np.random.default_rng(0)
    res = {"what": __doc__.split("\n\n")[0], "date": time.strftime("%Y-%m-%d %H:%M"),
           "rows": [r for p in paths for r in bound_rows(p, rng)]}

    def md(res, path):
        lines = [f"# What an unsupervised posterior can reach on NMI(c, phase) ({res['date']})", "",
                 __doc__.split("\n\n", 1)[1].rsplit("\n    python", 1)[0].strip(), "",
                 "Within = NMI per scenario (of the scenarios with more than one phase), averaged: of the labels "
                 "fitted on the whole suite (as the posterior check's \"within a scenario\"), and of each scenario "
                 "clustered alone with K = its own number of phases. Over-segmentation = runs of the labels per episode over the true phases'. Seconds: the "
                 "k-means and HMM fits of a row pair together (one thread, x86_64).", "",
                 "| demonstrations | method | K | NMI(labels, phase), pooled | within, one fit | within, a fit per scenario "
                 "| over-segmentation | seconds |", "|---|---|---:|---:|---:|---:|---:|---:|"]
        for r in res["rows"]:
            rng_txt = f" ({r['nmi_min']:.2f}-{r['nmi_max']:.2f})" if "nmi_min" in r else ""
            lines.append(f"| {r['demos']} | {r['method']} | {r['K']} | {r['nmi']:.2f}{rng_txt} | {r['within_pooled']:.2f} | {r['within']:.2f} | "
                         f"{r['over_segmentation']:.2f} | {r['seconds']:.0f} |")
        path.write_text("\n".join(lines) + "\n")
    write_results(res, out, md)


if __name__ == "__main__":
    main(Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]])
