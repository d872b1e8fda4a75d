"""A short, human-checkable demonstration of the ``monotone`` layer (``python -m monotone.demo``).

It builds a Coulomb-friction Nemytskii relation B (eq. (3.1), Prop. 3.3) on a weighted space,
evaluates a resolvent in closed form and verifies it (the inclusion (x - J x)/lam ∈ B(J x)
against the image, firm nonexpansiveness), then runs the acceptance-interface lines of issue 2
for A = D + B with D skew-adjoint in the weighted inner product.
"""
from __future__ import annotations

import numpy as np

import monotone as mt
from monotone.checks import check_firmly_nonexpansive, check_monotone, check_resolvent_inclusion, dot_test


def main() -> None:
    np.set_printoptions(precision=4, suppress=True)
    print("monotone demo: maximal monotone operators and resolvents (Berger et al., §2-3)\n")

    # 1. a scalar law: Coulomb friction sticks exactly
    C = mt.Coulomb(level=1.0)
    print("Coulomb(level=1): J_0.5(3.0) =", C.resolvent(3.0, 0.5), " (soft thresholding: 3 - 0.5 = 2.5)")
    print("                  J_0.5(0.4) =", C.resolvent(0.4, 0.5), " (|x| <= lam*level: sticks at 0)\n")

    # 2. a Coulomb-friction Nemytskii relation on a weighted space
    weights = np.array([0.5, 1.0, 2.0, 1.0, 0.25])
    levels = np.array([1.0, 0.5, 0.0, 2.0, 1.0])
    viscous = np.array([0.0, 1.0, 0.5, 0.0, 2.0])
    X = mt.Space(weights)
    B = mt.Nemytskii(X, [mt.Coulomb(level=a, viscous=b) for a, b in zip(levels, viscous)])
    x = np.array([3.0, -0.2, 1.0, 1.5, -4.0])
    lam = 0.5
    r = B.resolve(x, lam)
    y = r.value
    g = (x - y) / lam
    print("weights   ", weights, "\nlevels    ", levels, "\nviscous   ", viscous)
    print("x         ", x, f"  lam = {lam}")
    print("J_lam x   ", y, f"  ({r.method}, exact={r.exact})")
    print("by hand   ", np.sign(x) * np.maximum(np.abs(x) - lam * levels, 0) / (1 + lam * viscous))
    img = B.image(y)
    print("(x-Jx)/lam", g)
    print("B(J x) lo ", img.lo, "\n       hi ", img.hi)
    inc = check_resolvent_inclusion(B, x, lam, tol=1e-12)
    print("inclusion (x - Jx)/lam ∈ B(Jx):", inc)
    print("firm nonexpansiveness:        ", check_firmly_nonexpansive(B, lam, rng=0, n=30))
    print("sampled monotonicity:         ", check_monotone(B, rng=1, n=30))
    print("minimal section B°(Jx):       ", B.minimal_section(y), "\n")

    # 3. the acceptance interface of issue 2
    rng = np.random.default_rng(0)
    K = rng.standard_normal((5, 5))
    M = (K - K.T) / weights[:, None]  # W M antisymmetric: M skew-adjoint in X
    D = mt.Linear(X, M)
    print("D skew-adjoint in X:", D.is_skew(), "|", dot_test(D, rng=0))
    A = D + B
    y = A.resolvent(x, lam)
    v = (x - y) / lam
    rr = A.resolve(x, lam)
    print("A = D + B, y = A.resolvent(x, lam) =", y, f"({rr.method}, exact={rr.exact}, tol={rr.tol:.1e})")
    print("A.image(y).contains((x - y)/lam, tol=1e-6):", A.image(y).contains(v, tol=1e-6))
    print("mt.Coulomb(level=1.0).resolvent(3.0, 0.5) =", mt.Coulomb(level=1.0).resolvent(3.0, 0.5))
    try:
        mt.MonotoneFunction(lambda v: -v)
    except ValueError as exc:
        print("mt.MonotoneFunction(lambda v: -v) -> ValueError:", exc)
    F = mt.MonotoneFunction(np.arctan)
    ya = F.resolvent(2.0, 1.0)
    print(f"mt.MonotoneFunction(np.arctan).resolvent(2, 1) = {ya:.12f}; residual y + arctan y - 2 = "
          f"{ya + np.arctan(ya) - 2.0:.1e}")
    fb = mt.FunnelBarrier(k=1.0)
    print("FunnelBarrier(k=1).resolvent(1e6, 0.1) =", repr(fb.resolvent(1e6, 0.1)), "(stays inside (-1, 1))")


if __name__ == "__main__":
    main()
