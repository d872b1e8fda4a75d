"""A second boundary control system: a lossless transmission line driven by a boundary voltage
and terminated by a capacitor with an ideal clamping diode (tutorial: docs/tutorial_boundary_control.md).

    L I_t = -V_ξ,  C V_t = -I_ξ  on (0, ℓ);   V(0, t) = u(t);
    C_L V_L' ∈ I(ℓ, t) - N_{(-∞, V_c]}(V_L),  V_L = V(ℓ, t)      (the diode clamps V_L <= V_c).

Built from the public API of ``monotone`` only.  Run ``python experiments/transmission_line.py
[--quick] [--out DIR]``; ``main`` returns the measured numbers as a dict.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import monotone as mt


# ----------------------------------------------------------------------------------------------
# 1. the discretisation as a BoundaryControlSystem
# ----------------------------------------------------------------------------------------------
def transmission_line(N: int, *, ell=1.0, L=1.0, C=1.0, C_load=0.2, V_clamp=1.2, handwritten=False):
    """Staggered grid: voltages V_c on the N cells, currents I_0..I_N at the nodes, load voltage V_L.

    Energy inner product <x, x> = Σ C Δξ V_c² + Σ L Δ_j I_j² + C_L V_L² (Δ_0 = Δ_N = Δξ/2); in it
    W x' = K x + e_{I_0} u - e_{V_L} i_d with K antisymmetric, so D = -W^{-1} K is skew-adjoint.
    Boundary trace s = V(0) = u enters through E = -e_{I_0}/(L Δ_0).  Lift: a constant voltage
    profile, P = (1, ..., 1, 0, ..., 0): it does not touch V_L, so B(x + P u) = B(x).
    The resolvents are the library's (``mt.Linear(X, D) + B``: D couples voltages and currents
    only, B acts on a voltage, so ``monotone`` eliminates the currents and takes its O(N) banded
    path); ``handwritten=True`` uses :class:`LoadResolvent` instead (a cross-check).
    """
    dx = ell / N
    n = 2 * N + 2
    iV, iI, iL = np.arange(N), N + np.arange(N + 1), 2 * N + 1
    w = np.empty(n)
    w[iV], w[iI], w[iL] = C * dx, L * dx, C_load
    w[iI[0]] = w[iI[-1]] = L * dx / 2
    X = mt.Space(w)
    r, c, v = [], [], []
    for k in range(N):  # cell k lies between current nodes k and k+1
        r += [iV[k], iV[k], iI[k], iI[k + 1]]
        c += [iI[k], iI[k + 1], iV[k], iV[k]]
        v += [1.0, -1.0, -1.0, 1.0]
    r += [iI[-1], iL]
    c += [iL, iI[-1]]
    v += [-1.0, 1.0]
    K = sp.csr_matrix((v, (r, c)), shape=(n, n))
    D = (-sp.diags(1.0 / w) @ K).tocsr()
    E = np.zeros(n)
    E[iI[0]] = -1.0 / w[iI[0]]
    P = np.zeros(n)
    P[iV] = 1.0
    diode = mt.NormalCone(-np.inf, V_clamp)          # N_{(-∞, V_c]}; N/C_L = N (a cone)
    B = mt.Nemytskii(X, [mt.Zero()] * (n - 1) + [diode])
    gen = LoadResolvent(X, D, diode) if handwritten else None
    return mt.BoundaryControlSystem(X, mt.Linear(X, D), E, B, lifts=P, generator=gen)


class LoadResolvent(mt.MaximalMonotone):
    """(I + λ(D + B))^{-1} when B acts on the last coordinate only (a user-supplied fast path).

    With M = I + λD and g = M^{-1} e_n: y = M^{-1}x - λ b g, b ∈ F(y_n), hence
    y_n = J_{λ g_n F}((M^{-1}x)_n) -- one sparse LU solve and one scalar resolvent per step.
    g_n > 0 because the symmetric part of W M is W.
    """

    def __init__(self, X, D, law):
        self.space, self.D, self.law, self._lu = X, sp.csc_matrix(D), law, {}

    def resolve(self, x, lam):
        lam = mt.check_lambda(lam)
        if lam not in self._lu:
            lu = spla.splu((sp.identity(self.dim, format="csc") + lam * self.D).tocsc())
            self._lu[lam] = (lu, lu.solve(np.eye(self.dim)[-1]))
        lu, g = self._lu[lam]
        y = lu.solve(np.asarray(x, dtype=float))
        yn = self.law.resolvent(y[-1], lam * g[-1])
        y = y - (y[-1] - yn) / g[-1] * g
        y[-1] = yn
        return mt.ResolventResult(y, exact=True, tol=0.0, method="Schur complement on the load")


# the source and the exact reference by characteristics (c = 1/sqrt(LC), Z = sqrt(L/C)): one home,
# the declarative example of monotone.phs (docs/phs_transmission_line.md), which rebuilds this line
# from a dozen lines of description and gives the same numbers (tests/phs/test_transmission_line.py)
from monotone.phs.examples.transmission_line import characteristics, u_input  # noqa: E402


# ----------------------------------------------------------------------------------------------
# 3. energy budget of the scheme
# ----------------------------------------------------------------------------------------------
def energy_budget(sys_, tr, C_load):
    """Discrete energy identity of implicit Euler (exact for every step):
    H_k - H_{k-1} + ½||x_k - x_{k-1}||² = h_k (u_k I_{0,k} - V_{L,k} i_{d,k}),
    i_d = I_N - C_L (V_L,k - V_L,k-1)/h_k the diode current (>= 0, zero while V_L < V_c)."""
    X, x, h = sys_.space, tr.values, tr.steps
    N = (sys_.n - 2) // 2
    H = 0.5 * tr.norm(x) ** 2
    I0, IN, VL = x[:, N], x[:, 2 * N], x[:, -1]
    i_d = IN[1:] - C_load * np.diff(VL) / h
    work = h * tr.inputs[1:, 0] * I0[1:]
    diode = h * VL[1:] * i_d
    numerical = 0.5 * tr.norm(np.diff(x, axis=0)) ** 2
    residual = np.abs(np.diff(H) + numerical - work + diode).max()
    return dict(H=H, i_d=i_d, work=np.cumsum(work), diode=np.cumsum(diode), numerical=np.cumsum(numerical),
                residual=float(residual))


# ----------------------------------------------------------------------------------------------
# 4. the tutorial
# ----------------------------------------------------------------------------------------------
def resolvent_timing(N: int, repeats: int = 5) -> dict:
    """One resolvent of the line's D + B at N cells, λ = Δξ: the library's automatic choice (the
    banded path) against the general path (``method="clarabel"`` and ``"splitting"``), wall time."""
    from monotone.solvers import resolve_sum

    s = transmission_line(N)
    G = s.generator
    x = np.random.default_rng(0).standard_normal(s.n) * 2.0
    lam = 1.0 / N
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = resolve_sum(G, x, lam)
        ts.append(time.perf_counter() - t0)
    out = {"timing_N": N, "timing_method": r.method, "resolvent_banded_ms": 1e3 * float(np.median(ts[1:]))}
    for meth in ("clarabel", "splitting"):
        t0 = time.perf_counter()
        g = resolve_sum(G, x, lam, method=meth)
        out[f"resolvent_{meth}_ms"] = 1e3 * (time.perf_counter() - t0)
        out[f"resolvent_{meth}_diff"] = float(np.max(np.abs(g.value - r.value)))
    print(f"one resolvent at N = {N} ({s.n} unknowns): {r.method}: {out['resolvent_banded_ms']:.2f} ms; general path: "
          f"clarabel {out['resolvent_clarabel_ms']:.1f} ms (max diff {out['resolvent_clarabel_diff']:.1e}), "
          f"splitting {out['resolvent_splitting_ms']:.1f} ms (max diff {out['resolvent_splitting_diff']:.1e})")
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced sizes (< 15 s)")
    ap.add_argument("--out", default="out/transmission_line", help="directory for the PNG")
    args = ap.parse_args(argv)
    T, Vc, CL = 6.0, 1.2, 0.2
    levels = (10, 20, 40, 80) if args.quick else (10, 20, 40, 80, 160, 320)
    M_ref = 2000 if args.quick else 8000
    t_start = time.perf_counter()
    out: dict = {}

    # (a) the system and the hypotheses of Prop. 2.9
    sys_ = transmission_line(20, V_clamp=Vc, C_load=CL)
    rep = sys_.validate()
    print(rep)
    out["prop29_ok"] = rep.ok
    print("D_f p (state part), nonzero rows:", {int(i): float(v) for i, v in enumerate(sys_.D_f_lifts[:, 0]) if v})

    # (b) the scheme, direct and lifted (Lemma 2.8), and the library resolvent as a cross-check
    t = mt.Partition.uniform(T, 120)
    x0 = np.zeros(sys_.n)
    direct = sys_.simulate(u_input, x0, t)
    lifted = sys_.simulate(u_input, x0, t, lifted=True)
    hand = transmission_line(20, V_clamp=Vc, C_load=CL, handwritten=True).simulate(u_input, x0, t)
    out["lifting_gap"] = direct.sup_distance(lifted)
    from monotone.phs import PHSStepper, StaggeredPHS
    from monotone.phs.examples.transmission_line import load_voltage, transmission_line as tl_phs

    d = StaggeredPHS(tl_phs(C_load=CL, V_clamp=Vc), 20)
    phs = PHSStepper(d).simulate(u_input, np.zeros(d.dim), t)
    out["phs_gap"] = float(np.abs(load_voltage(d, phs.values) - direct.values[:, -1]).max())
    print(f"the same line through monotone.phs (declarative): max |V_L difference| {out['phs_gap']:.2e}")
    out["library_gap"] = direct.sup_distance(hand)
    print(f"direct vs lifted (difference quotients): sup-distance {out['lifting_gap']:.2e}")
    print(f"hand-written load resolvent vs library resolvent: sup-distance {out['library_gap']:.2e}")
    out.update(resolvent_timing(500 if args.quick else 5000))

    # (c) convergence: space and time refined together (h = Δξ/c) against the characteristics
    ref = characteristics(T, M_ref, V_clamp=Vc, C_load=CL)
    runs, errors, hs = [], [], []
    for N in levels:
        s = transmission_line(N, V_clamp=Vc, C_load=CL)
        tr = s.simulate(u_input, np.zeros(s.n), mt.Partition.uniform(T, int(round(T * N))))
        VL = mt.Trajectory(tr.times, tr.values[:, -1:])
        runs.append((s, tr))
        errors.append(VL.sup_distance(ref))
        hs.append(T / round(T * N))
    errors, hs = np.array(errors), np.array(hs)
    orders = np.log(errors[:-1] / errors[1:]) / np.log(hs[:-1] / hs[1:])
    print("\n   N   h = Δξ    sup_t |V_L - V_L,exact|   order")
    for j, N in enumerate(levels):
        print(f"{N:4d}  {hs[j]:.5f}  {errors[j]:.4e}            " + ("" if j == 0 else f"{orders[j - 1]:.2f}"))
    out.update(levels=list(levels), errors=errors, orders=orders)
    if not args.quick:  # θ = 1/2 (Crank-Nicolson on D, diode implicit): library resolvents, slower
        th = []
        for N in levels[:4]:
            s = transmission_line(N, V_clamp=Vc, C_load=CL)
            tr = s.simulate(u_input, np.zeros(s.n), mt.Partition.uniform(T, int(round(T * N))), theta=0.5)
            th.append(mt.Trajectory(tr.times, tr.values[:, -1:]).sup_distance(ref))
        out["errors_theta_half"] = np.array(th)
        print("theta = 1/2, N =", levels[:4], "errors", np.array2string(np.array(th), precision=4),
              "orders", np.array2string(np.log2(np.array(th[:-1]) / np.array(th[1:])), precision=2))

    # (d) finest run: diode constraint and energy budget; the same line without the diode
    s, tr = runs[-1]
    eb = energy_budget(s, tr, CL)
    VL = tr.values[:, -1]
    free = transmission_line(levels[-1], C_load=CL, V_clamp=np.inf)
    tr_free = free.simulate(u_input, np.zeros(free.n), tr.times)
    out.update(max_VL=float(VL.max()), V_clamp=Vc, max_VL_without_diode=float(tr_free.values[:, -1].max()),
               energy_residual=eb["residual"], diode_current_min=float(eb["i_d"].min()),
               diode_current_off=float(np.abs(eb["i_d"][VL[1:] < Vc]).max()),
               input_work=float(eb["work"][-1]), diode_loss=float(eb["diode"][-1]),
               numerical_loss=float(eb["numerical"][-1]), final_energy=float(eb["H"][-1]))
    print(f"\nmax V_L = {out['max_VL']:.15g} (clamp {Vc}); without the diode max V_L = {out['max_VL_without_diode']:.4f}")
    print(f"diode current: min {out['diode_current_min']:.2e}, max while V_L < V_c: {out['diode_current_off']:.2e}")
    print(f"energy: input work {out['input_work']:.4f} = final energy {out['final_energy']:.4f} + diode "
          f"{out['diode_loss']:.4f} + numerical dissipation {out['numerical_loss']:.4f}   "
          f"(identity residual {out['energy_residual']:.1e})")

    # (e) the plot
    os.makedirs(args.out, exist_ok=True)
    out["png"] = plot(os.path.join(args.out, "transmission_line.png"), tr, ref, eb, Vc, levels, hs, errors)
    out["runtime_s"] = time.perf_counter() - t_start
    print(f"wrote {out['png']}  ({out['runtime_s']:.1f} s)")
    return out


def plot(path, tr, ref, eb, Vc, levels, hs, errors) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    ax[0].plot(ref.times, ref.values[:, 0], "k-", lw=1, label="characteristics (exact)")
    ax[0].step(tr.times, tr.values[:, -1], where="pre", lw=1, label=f"scheme, N = {levels[-1]}")
    ax[0].plot(tr.times, [u_input(s) for s in tr.times], ":", label="source u(t)")
    ax[0].axhline(Vc, color="r", ls="--", lw=0.8, label="clamp V_c")
    ax[0].set(xlabel="t", ylabel="load voltage V_L", title="load voltage")
    ax[0].legend(fontsize=8)
    t1 = tr.times[1:]
    ax[1].plot(tr.times, eb["H"], label="stored energy H")
    ax[1].plot(t1, eb["work"], label="input work ∫u I(0)")
    ax[1].plot(t1, eb["diode"], label="absorbed by the diode")
    ax[1].plot(t1, eb["numerical"], label="numerical dissipation")
    ax[1].set(xlabel="t", ylabel="energy", title="energy budget (exact discrete identity)")
    ax[1].legend(fontsize=8)
    ax[2].loglog(hs, errors, "o-", label="sup_t |V_L - V_L,exact|")
    ax[2].loglog(hs, errors[-1] * hs / hs[-1], "k:", label="O(h)")
    ax[2].set(xlabel="h = Δξ", ylabel="sup_t |V_L - V_L,exact|", title="space-time convergence")
    ax[2].legend(fontsize=8)
    from matplotlib.ticker import NullFormatter

    ax[2].xaxis.set_minor_formatter(NullFormatter())    # the minor labels overlapped
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    main()
