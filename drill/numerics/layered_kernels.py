"""The compiled time loop of the layered exact-transport plant (:mod:`drill.numerics.layered`): the
scheme of :class:`~drill.numerics.layered.LayeredString` for a whole run in one numba call, as
:mod:`drill.numerics.fastloop` is for the PDE plant.  The scheme lives in the module docstring of
:mod:`drill.numerics.layered`; this is its loop, nothing more:

per step k = 1..n: the shift of every invariant by one node, the scattering at the joints, the
node resolvents v ← (I + λF_d)⁻¹ v at the damped nodes (w± ← w± − d, the joint's lower node with
the upper one's d), the top (the rotor's implicit Euler step with the arriving w⁺(0), or
z = w⁺(0) − u/Z_1 without it) under u = κ z + v, the bit's implicit Euler step by the law's
resolvent, and the energies (E_k, −h u z, the friction work) by plain loops (no BLAS call, so no
threads in the hot loop).  The top input v_k is a sample (open loop) or the PI family's
v_k = −κ r_k − k_i I_{k−1} with I_k = I_{k−1} + h (r_k − z_k) (:class:`drill.control.controllers.LinearLaw`).

Laws compiled here (``kind``): 0 none (the identity resolvent), 1 Coulomb + viscous
(J_λ x = (x − clip(x, −λ level, λ level))/(1 + λ viscous), the formula of
:class:`monotone.laws.Coulomb`), 2 Stribeck (sticking iff |x| <= λ μ_s, else the root of the
increasing w + λ(μ_s + (μ_k − μ_s)(1 − e^{−w/v_s}) + viscous·w) = |x| by the safeguarded Newton
rule of :func:`monotone.roots.scalar_root`, the iteration of :meth:`drill.model.friction.Stribeck.scalar_resolver`);
parameters per node in ``q`` (columns level, viscous | μ_s, μ_k, v_s, viscous).  Any other law runs on
the plant's numpy path.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["run", "resolvent", "NONE", "COULOMB", "STRIBECK", "STATUS_OK", "STATUS_NONFINITE",
           "STATUS_NO_ROOT"]

NONE, COULOMB, STRIBECK = 0, 1, 2
STATUS_OK, STATUS_NONFINITE, STATUS_NO_ROOT = 0, 1, 2
_OPTS = dict(cache=True, nogil=True, boundscheck=False)


@nb.njit(**_OPTS)
def _stribeck(x, lam, mu_s, mu_k, vs, visc):
    """(J_λ x, ok) of Stribeck: the rule of monotone.roots.scalar_root with the law's tolerances."""
    a = abs(x)
    if not a > lam * mu_s:
        return 0.0, a == a
    sc = 1.0 + a
    tol, width = 1e-14 * sc, 4e-16 * sc
    lo, hi = 0.0, a
    w = 0.5 * (lo + hi)
    g_prev = math.inf
    for _ in range(200):
        e = math.exp(-w / vs)
        g = w + lam * (mu_s + (mu_k - mu_s) * (1.0 - e) + visc * w) - a
        if abs(g) <= tol:
            return math.copysign(w, x), True
        dg = 1.0 + lam * ((mu_k - mu_s) / vs * e + visc)
        if g > 0:
            hi = w
        else:
            lo = w
        wn = w - g / dg if dg != 0 else lo - 1.0
        slow = abs(g) > 0.5 * g_prev
        g_prev = abs(g)
        if slow or not lo < wn < hi:
            wn = 0.5 * (lo + hi)
        if hi - lo <= width:
            return math.copysign(wn, x), True
        w = wn
    return math.copysign(w, x), False


@nb.njit(**_OPTS)
def resolvent(kind, q, x, lam):
    """(J_λ x, ok) of the law ``kind`` with the parameters ``q`` (module docstring)."""
    if kind == COULOMB:
        t = lam * q[0]
        p = x - min(max(x, -t), t)
        if q[1] != 0.0:
            p = p / (1.0 + lam * q[1])
        return p, True
    if kind == STRIBECK:
        return _stribeck(x, lam, q[0], q[1], q[2], q[3])
    return x, True


@nb.njit(**_OPTS)
def run(n, h, P, M, je, js, jr, jtu, jtd, nodes, twin, kind, q, lam, wd, wM, wP, bkind, bq, J, aB, Gam, Jt, Ztop,
        kap, mode, vin, rr, ki, state, Y, Z, U, ST, SU, DI, E, I, V):
    """Steps k = 1..n of the layered scheme (module docstring) in place on the invariants P = w⁺,
    M = w⁻; ``state`` = [y, z] at entry and exit.  mode 0: v_k = vin[k]; mode 1: the PI family
    (κ = ``kap``, k_i = ``ki``, target rr, writing E = r − z, I and V).  Writes Y, Z, U (y, z, the
    applied traction), ST (E_k), SU (−h u z), DI (friction work) at index k.  Returns (status, k):
    STATUS_OK and n, or the failing step (STATUS_NONFINITE: a non-finite energy, velocity or torque;
    STATUS_NO_ROOT: a Stribeck resolvent that did not converge)."""
    K = P.size
    y, z = state[0], state[1]
    Jh = J / h
    Jt_h = Jt / h
    ab = Jh + aB
    lam_b = 1.0 / ab
    for k in range(1, n + 1):
        # transport: w⁺ one node up, w⁻ one node down
        for i in range(K - 1):
            P[i] = P[i + 1]
        for i in range(K - 1, 0, -1):
            M[i] = M[i - 1]
        # scattering at the joints
        for m in range(je.size):
            e, s = je[m], js[m]
            a, b = M[e], P[s]
            P[e] = jr[m] * a + jtu[m] * b
            M[s] = jtd[m] * a - jr[m] * b
        # the node resolvents
        work_fd = 0.0
        for m in range(nodes.size):
            j = nodes[m]
            v = (P[j] + M[j]) * 0.5
            vn, ok = resolvent(kind[m], q[m], v, lam[m])
            if not ok:
                state[0], state[1] = y, z
                return STATUS_NO_ROOT, k
            d = v - vn
            P[j] -= d
            M[j] -= d
            t = twin[m]
            if t >= 0:
                P[t] -= d
                M[t] -= d
            work_fd += wd[m] * (d * (v - d))
        # the top input and the top (u = κ z + v)
        w = P[0]
        if mode == 1:
            vk = -kap * rr[k] - ki * I[k - 1]
            V[k] = vk
        else:
            vk = vin[k]
        if Jt != 0.0:
            den = Jt_h + Ztop + kap
            zk = (Jt_h * z + Ztop * w) / den + (-1.0 / den) * vk
            uk = kap * zk + vk
            M[0] = 2.0 * zk - P[0]
        else:
            den = 1.0 + kap / Ztop
            zk = w / den + (-1.0 / (Ztop * den)) * vk
            uk = kap * zk + vk
            M[0] = zk - uk / Ztop
        z = zk
        # the bit: implicit Euler by the law's resolvent
        w_in = M[K - 1]
        x = (Jh * y + aB * w_in) / ab
        yn, ok = resolvent(bkind, bq, x, lam_b)
        if not ok:
            state[0], state[1] = y, z
            return STATUS_NO_ROOT, k
        y = yn
        P[K - 1] = 2.0 * y - w_in
        work = h * y * (x - y) * ab / Gam + work_fd
        # energies: plain loops
        en = 0.0
        for i in range(K):
            en += wM[i] * (M[i] * M[i]) + wP[i] * (P[i] * P[i])
        en += J * y * y / (2.0 * Gam) + 0.5 * Jt * z * z
        Y[k], Z[k], U[k], ST[k], SU[k], DI[k] = y, z, uk, en, -h * uk * z, work
        if mode == 1:
            E[k] = rr[k] - z
            I[k] = I[k - 1] + h * E[k]
        if not (math.isfinite(en) and math.isfinite(uk) and math.isfinite(work)):
            state[0], state[1] = y, z
            return STATUS_NONFINITE, k
    state[0], state[1] = y, z
    return STATUS_OK, n
