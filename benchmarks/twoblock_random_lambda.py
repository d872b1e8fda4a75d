"""Issue 25's random two-block resolvent (drill.bench.banded_figures.random_twoblock, generalised:
the law on the second block, the range of weights and couplings, n) on cases it was not designed
on: the steps λ = 0.05 ... 50, other seeds, Saturation / Relay / DeadZone laws, weights in [0.1, 10],
n = 1e4 and 1e6.  Per case: banded LAPACK solves (scipy.linalg.solveh_banded of the eliminated H,
factorisation included) per ``BandedResolvent`` solve, CPU medians of 5 solves alternating with
the LAPACK solve, under one BLAS thread, and the relative inclusion residual; every case repeated
REPS times in one run (median and spread).

    PYTHONPATH=$PWD python benchmarks/twoblock_random_lambda.py [REPS=3] [out.json]
"""
import sys, time, json, numpy as np
from threadpoolctl import threadpool_limits
import scipy.sparse as sp
from scipy.linalg import solveh_banded
import monotone as mt
from monotone.solvers.banded import BandedResolvent

def problem(n, seed, law, wlo=0.5, whi=2.0):
    rng = np.random.default_rng(seed)
    n2 = (n - 1) // 2; n1 = n - n2
    w1, w2 = rng.uniform(wlo, whi, n1), rng.uniform(wlo, whi, n2)
    a, b = rng.uniform(wlo, whi, n2), rng.uniform(wlo, whi, n2)
    M12 = sp.diags([-a, b], [0, -1], shape=(n1, n2)).tocsr()
    M21 = -(sp.diags(1.0 / w2) @ M12.T @ sp.diags(w1)).tocsr()
    X1, X2 = mt.Space(w1), mt.Space(w2)
    X = mt.ProductSpace(X1, X2)
    D = mt.Linear(X, sp.bmat([[None, M12], [M21, None]]).tocsr())
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, law))
    return X, D, B, rng

def case(n, seed, lam, law, wlo=0.5, whi=2.0, repeats=5):
    X, D, B, rng = problem(n, seed, law, wlo, whi)
    xs = [2.0 * rng.standard_normal(X.dim) for _ in range(repeats + 1)]
    br = BandedResolvent(D, B, lam)
    br.solve(xs[0])
    inc = br.inc
    ab = np.zeros((2, inc.n)); ab[0, 1:] = inc._bands_y[1]; ab[1] = inc._bands_y[0]
    ts, tl, res = [], [], []
    for x in xs[1:]:
        bb = rng.standard_normal(inc.n)
        c0 = time.process_time(); solveh_banded(ab, bb); tl.append(time.process_time() - c0)
        c0 = time.process_time(); r = br.solve(x); ts.append(time.process_time() - c0)
        v = (x - r.value) / lam - D.matrix @ r.value
        e = x - r.value - lam * (D.matrix @ r.value) - lam * B.image(r.value).project(v)
        res.append(float(np.sqrt(X.inner(e, e) / X.inner(x, x))))
    return float(np.median(ts) / np.median(tl)), 1e3 * float(np.median(ts)), max(res)

C05 = mt.Coulomb(0.5, 0.1)
CASES = []
for lam in [0.05, 0.5, 5.0, 50.0]:
    for seed in [100, 101, 102]:
        CASES.append((f"lam={lam:g} seed={seed}", dict(n=100_000, seed=seed, lam=lam, law=C05)))
for seed in [103, 104, 105]:
    CASES.append((f"lam=0.5 seed={seed}", dict(n=100_000, seed=seed, lam=0.5, law=C05)))
for name, law in [("Saturation(0.7,2)", mt.Saturation(0.7, 2.0)), ("Relay(-0.5,0.8)", mt.Relay(-0.5, 0.8)),
                  ("DeadZone(0.4,1.5)", mt.DeadZone(0.4, 1.5))]:
    CASES.append((f"lam=0.5 {name}", dict(n=100_000, seed=100, lam=0.5, law=law)))
CASES.append(("lam=0.5 weights [0.1,10]", dict(n=100_000, seed=100, lam=0.5, law=C05, wlo=0.1, whi=10.0)))
CASES.append(("lam=0.5 n=1e4", dict(n=10_000, seed=100, lam=0.5, law=C05)))
CASES.append(("lam=0.5 n=1e6", dict(n=1_000_000, seed=100, lam=0.5, law=C05)))
for lam in [1.0, 2.0, 20.0]:
    CASES.append((f"lam={lam:g} seed=100", dict(n=100_000, seed=100, lam=lam, law=C05)))

if __name__ != "__main__":
    CASES = []
reps = int(sys.argv[1]) if len(sys.argv) > 1 else 3
out = {name: [] for name, _ in CASES}
with threadpool_limits(limits=1, user_api="blas"):
    for r in range(reps):
        for name, kw in CASES:
            ratio, ms, res = case(**kw)
            out[name].append((ratio, ms, res))
            print(r, name, f"{ratio:.1f}", f"{ms:.2f} ms", f"{res:.1e}", flush=True)
if len(sys.argv) > 2:
    json.dump(out, open(sys.argv[2], "w"))
print("| case | ratio median | spread (min-max) | ms median | residual max |")
for name, _ in CASES:
    v = out[name]; rr = [x[0] for x in v]
    print(f"| {name} | {np.median(rr):.1f} | {min(rr):.1f}-{max(rr):.1f} | {np.median([x[1] for x in v]):.2f} | {max(x[2] for x in v):.1e} |")
