"""Test oracle of tests/test_peers.py: a self-contained exact-characteristics reference for the
open-loop benchmark case (:class:`drill.bench.cases.OpenLoopCase`; numpy only), independent of
:mod:`drill.numerics.characteristics`.

For constant ρ, G and F_d = 0 the Riemann invariants w∓ = v ∓ c s (s = φ_ξ) travel exactly
along characteristics (DESIGN.md, "Exact reference"; paper Thm 3.5 / (3.12)).  With zero initial
data the invariant arriving at the bit is

    w_in(t) = w⁻(0, t−ω),   w⁻(0, t) = z(t) − (c/G) u(t) = w⁺(ℓ, t−ω) − 2 (c/G) u(t),
    w⁺(ℓ, t) = 2 y(t) − w_in(t),

(at the top z = w⁺(0,t) − (c/G)u since G φ_ξ(0,t) = u; at the bit φ_ξ(ℓ) = (y − w_in)/c),

so w_in(t) = 2 y(t−2ω) − w_in(t−2ω) − 2 (c/G) u(t−ω) (zero for t < ω), and the bit obeys the
scalar delay inclusion

    J y'(t) ∈ −(ΓG/c) (y(t) − w_in(t)) − F_e(y(t)),   F_e = μ Sgn + viscous·I.

It is solved by implicit Euler on a grid with ω/h an integer (w_in needs no interpolation); each
step is the closed-form resolvent of the Coulomb law (soft threshold).  The error is O(h); with
h = ω/20000 it is ~1e−5 on the benchmark case.
"""
from __future__ import annotations

import numpy as np

from drill.bench.cases import OpenLoopCase

__all__ = ["delay_reference"]


def delay_reference(case: OpenLoopCase | None = None, steps_per_omega: int = 20000):
    """Return (t, y, z) of the exact open-loop solution reduced to the bit (see module doc),
    by implicit Euler with h = ω/steps_per_omega.  z(t) = φ_t(0, t) = w⁺(0,t) − (c/G)u(t)."""
    case = case or OpenLoopCase()
    M = int(steps_per_omega)
    if M != steps_per_omega or M < 1:
        raise ValueError(f"steps_per_omega must be a positive integer, got {steps_per_omega!r}")
    om, c, G = case.omega, case.c, case.shear_modulus
    J, a = case.bit_inertia, case.Gamma * G / c
    mu, visc = case.mu, case.viscous
    h = om / M
    n = int(np.ceil(case.T / h - 1e-9))
    t = h * np.arange(n + 1)
    u = case.torque(t)
    y = np.zeros(n + 1)
    w_in = np.zeros(n + 1)
    denom = J / h + a + visc
    thr = mu
    for k in range(1, n + 1):
        if k >= M:
            j = k - M          # index of t − ω
            w = -2.0 * (c / G) * u[j]
            if j >= M:
                w += 2.0 * y[j - M] - w_in[j - M]
            w_in[k] = w
        r = J / h * y[k - 1] + a * w_in[k]
        y[k] = np.sign(r) * max(abs(r) - thr, 0.0) / denom
    # z(t) = v(0,t) = w⁺(0,t) − c u/G with w⁺(0,t) = w⁺(ℓ, t−ω) = 2y(t−ω) − w_in(t−ω)
    z = -(c / G) * u
    z[M:] += 2.0 * y[:-M] - w_in[:-M]
    return t, y, z
