"""Exact transport on layered (piecewise-constant) drill strings: the Goupillaud layering.

The string (1.1) with sections of constant ρ_i, G_i (drill pipe + collars, :class:`drill.Section`),

    ρ_i φ_tt ∈ G_i φ_ξξ − F_d(ξ, φ_t)  on each section,   G φ_ξ(0,t) = u,
    J y' ∈ −Γ G φ_ξ(ℓ) − F_e(y),   y = φ_t(ℓ), z = φ_t(0),

with φ_t and the torque σ = G φ_ξ continuous at the joints.  On section i, c_i = √(G_i/ρ_i),
the characteristic impedance Z_i = √(G_i ρ_i) = G_i/c_i, and the Riemann invariants of
:mod:`drill.numerics.characteristics`, w± = v ± c_i s = v ± σ/Z_i (s = φ_ξ), are transported exactly:
w⁺ towards the top, w⁻ towards the bit; v = (w⁺ + w⁻)/2, σ = Z_i (w⁺ − w⁻)/2.

Layering
--------
With the step h every section gets N_i = round(L_i/(c_i h)) >= 1 cells of equal travel time h
(cell length c_i h), so each invariant moves exactly one node per step.  A section whose length
is not a whole number of cells is changed by ΔL_i = N_i c_i h − L_i (|ΔL_i| <= c_i h/2, half a
cell), its travel time by Δτ_i = N_i h − L_i/c_i; ρ_i, G_i (hence c_i, Z_i) are kept, the data
and F_d(ξ, ·) are read at the affinely mapped positions of the original section.  Reported in
``params["layered_length_change"]`` / ``["layered_travel_time_change"]``; → 0 with h.

Scattering (exact, lossless): at the joint of sections i (above) and i + 1 (below), with the
arriving invariants a = w⁻_i (from above) and b = w⁺_{i+1} (from below), continuity of v and σ
gives the outgoing w⁺_i = r a + t⁺ b, w⁻_{i+1} = t⁻ a − r b, with the textbook coefficients

    r = (Z_i − Z_{i+1})/(Z_i + Z_{i+1}),  t⁻ = 2 Z_i/(Z_i + Z_{i+1}),  t⁺ = 2 Z_{i+1}/(Z_i + Z_{i+1})

(velocity waves; the torque wave transmits 2Z_{i+1}/(Z_i + Z_{i+1})), and Z_i(w⁺_i² − a²) =
Z_{i+1}(b² − w⁻_{i+1}²): the packet energy is conserved.  Top (σ(0) = u):
z = w⁺(0) − u/Z_1, w⁻(0) = w⁺(0) − 2u/Z_1.  With a top-drive rotor (``model.top_inertia`` J_t > 0,
J_t z' = G φ_ξ(0⁺) − u, u the applied top traction, the model of the PDE plant, whose node 0
carries J_t): σ(0⁺) = Z_1(w⁺(0) − z), and the arriving w⁺(0) and the rotor's implicit Euler step
are solved together (one scalar linear equation, with u = κ z + v):

    z_k = (J_t/h z_{k−1} + Z_1 w⁺(0, t_k) − v_k)/(J_t/h + Z_1 + κ),   w⁻(0) = 2 z_k − w⁺(0),

z_0 = v0(0) (the rotor's initial speed is the data).  Bit (σ(ℓ) = Z_m(y − w_in), w_in = w⁻(ℓ)): implicit
Euler for J y' ∈ −ΓZ_m (y − w_in) − F_e(y) by one resolvent of the law,

    y_k = (I + λF_e)⁻¹(λ(J/h y_{k−1} + ΓZ_m w_in(t_k))),  λ = 1/(J/h + ΓZ_m),

and w⁺(ℓ) = 2y_k − w_in: the scheme of the characteristic-grid plant (:class:`CharacteristicGridPlant`,
the one-section form of this solver, used by :mod:`drill.control.closed_loop`) (exact sticking; for a
non-monotone law with defect γ the step condition J/h + ΓZ_m > γ).

Distributed friction (first order, splitting): two passes per step, each with half the step's
impulse.  The cell pass: after the shift, the packets P[j] and M[j + 1] crossed in cell (j, j + 1)
at the half step; there v ← (I + (h/(2ρ_i)) F_d(ξ_{j+½}, ·))⁻¹ v, v = (P[j] + M[j + 1])/2, and both
lose v_old − v_new.  Then the joints scatter, and the node pass: at every interior node of a section
v ← (I + (h/(2ρ_i)) F_d(ξ_j, ·))⁻¹ v, w± ← w± − (v_old − v_new); at a joint the same with half the
lumped parameter h(c_i + c_{i+1})/(Z_i + Z_{i+1}) (the mass and the length of the two half cells).
The node pass alone would leave the characteristic grid's two (j + k) sublattices uncoupled (w⁺ at
(j, k) comes from (j + 1, k − 1), w⁻ from (j − 1, k − 1): each sublattice is a complete solution, the
two meet only at the rotor and the bit) and in stick-slip they drift apart, a speed profile zigzagging
node to node (on Well B by up to the top drive's speed); the cell pass meets every w⁺ packet with the
w⁻ packets of the other sublattice.  The friction's quadrature is the mean of the midpoint rule (cells)
and the trapezoidal rule (nodes): the bit's half cell acts on the bit (after the bit law's step,
y ← (I + λ_b Γ (c_m h/4) F_d(ℓ, ·))⁻¹ y, λ_b = 1/(J/h + ΓZ_m); exact for a free bit), the top's half
cell is folded into cell 0 (λ = 3h/(4ρ_1); the rotor's step stays affine in the top input), so the
friction impulse of a step is h ∫ F_d over the layered string for a uniform law, exactly.  The laws
are evaluated in groups (nodes or cells sharing a law object; laws of one class merged into one law
with array parameters).  A non-monotone law (``monotone = False``, F + γI monotone, e.g.
:class:`drill.model.friction.Stribeck`) needs λγ < 1 at every node, cell and the bit's half cell
(:func:`check_node_steps`, the step's strong monotonicity); the numerical part below stays >= 0 and
f·v >= 0 for a friction law, so the energy inequality holds.

Discrete energy (norm (3.3) of the packet state): a packet w on section i carries Z_i h w²/4,

    E_k = Σ_i (Z_i h/4)(Σ_{j<N_i} (w⁻_{i,j})² + Σ_{j>0} (w⁺_{i,j})²) + J y_k²/(2Γ);

(+ J_t z_k²/2 with a rotor); transport and scattering conserve it exactly, the top adds −h u_k z_k
(the rotor's implicit Euler removes J_t (z_k − z_{k−1})²/2), the bit removes
h y_k f_k/Γ (friction) and J(y_k − y_{k−1})²/(2Γ) (implicit Euler), each damped node and cell its
friction work and a numerical part Z h d²/2 (interior; h(Z_i + Z_{i+1}) d²/4 at a joint) >= 0.

Contents: :class:`LayeredString` (the step-by-step solver), :class:`LayeredPlant` (the same as a
:class:`drill.numerics.plant.Plant`, registry name "layered": the open loop of ``drill.simulate``
and the funnel loop), :class:`CharacteristicGridPlant` (its one-section form on a uniform string,
the closed loop's ``solver="characteristics"`` with F_d), :func:`simulate` (open loop with
initial data or sampled torques → :class:`SimulationResult`).
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from drill.errors import NonFiniteError
from drill.model.drill_string import DrillString, finite_number
from drill.numerics.plant import Plant
from drill.numerics.timegrid import TimeGrid
from drill.result import SimulationResult
from monotone.laws import batch_laws

__all__ = ["LayeredString", "LayeredPlant", "CharacteristicGridPlant", "simulate", "layering"]

#: total number of nodes of the layering (memory guard)
MAX_NODES = 20_000_000


def _sections(model) -> list[tuple[float, float, float]]:
    """(length, ρ, G) per section, top to bottom; a uniform string is one section."""
    if not isinstance(model, DrillString):
        raise ValueError(f"model must be a drill.DrillString, got {type(model).__name__}")
    if model.sections is not None:
        return [(float(s.length), float(s.density), float(s.shear_modulus)) for s in model.sections]
    if not model.is_uniform:
        raise ValueError("model must be piecewise constant for the layered solver: build it with "
                         "DrillString.from_sections (constant ρ, G per section); variable density or "
                         "shear_modulus profiles need drill.simulate (the PDE plant)")
    return [(float(model.length), float(model.density(np.array([0.0]))[0]),
             float(model.shear_modulus(np.array([0.0]))[0]))]


def layering(model: DrillString, dt: float) -> dict:
    """The Goupillaud layering of ``model`` for the step ``dt``: per section the number of cells
    N_i = round(τ_i/dt) (τ_i = L_i/c_i its travel time), the length change ΔL_i = N_i c_i dt − L_i
    and travel-time change Δτ_i = N_i dt − τ_i.  ValueError naming dt unless 0 < dt <= min τ_i."""
    h = finite_number("dt", dt)
    if h <= 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    secs = _sections(model)
    L = np.array([s[0] for s in secs])
    rho = np.array([s[1] for s in secs])
    G = np.array([s[2] for s in secs])
    c = np.sqrt(G / rho)
    tau = L / c
    if h > float(np.min(tau)) * (1.0 + 1e-9):
        i = int(np.argmin(tau))
        raise ValueError(f"dt must be <= the travel time of every section (each needs at least one cell of "
                         f"travel time dt): section {i} has L/c = {tau[i]:.6g}, got dt = {h:g}")
    N = np.maximum(1, np.rint(tau / h)).astype(np.int64)
    if not int(np.sum(N + 1)) <= MAX_NODES:
        raise ValueError(f"dt = {h:g} gives {int(np.sum(N + 1))} nodes (limit {MAX_NODES}): dt must be >= "
                         f"{float(np.sum(tau)) / MAX_NODES:.3g}")
    return {"cells": N, "length": L, "density": rho, "shear_modulus": G, "wave_speed": c,
            "impedance": np.sqrt(G * rho), "travel_time": tau,
            "length_change": N * c * h - L, "travel_time_change": N * h - tau}


def _initial(model: DrillString, initial):
    """(τ0, v0, y0) from the model, overridden by ``initial`` {strain, velocity, bit_velocity}."""
    tau0, v0, y0 = model.initial_strain, model.initial_velocity, float(model.initial_bit_velocity)
    if initial is None:
        return tau0, v0, y0
    if not isinstance(initial, Mapping) or set(initial) - {"strain", "velocity", "bit_velocity"}:
        raise ValueError("initial must be None or a mapping with keys among 'strain', 'velocity', "
                         f"'bit_velocity', got {initial!r}")

    def fn(name):
        p = initial[name]
        if callable(p):
            return lambda x: np.broadcast_to(np.asarray(p(np.asarray(x, float)), float), np.shape(x))
        val = finite_number(f"initial['{name}']", p, "a number or a callable of ξ")
        return lambda x: np.full(np.shape(x), val)

    if "strain" in initial:
        tau0 = fn("strain")
    if "velocity" in initial:
        v0 = fn("velocity")
        y0 = float(v0(np.array([model.length]))[0])
    if "bit_velocity" in initial:
        y0 = finite_number("initial['bit_velocity']", initial["bit_velocity"])
    if not model.bit_friction.in_domain(y0):
        raise ValueError(f"initial bit_velocity must lie in dom F_e (Thm 3.4), got {y0}")
    return tau0, v0, y0


def node_laws(model: DrillString, xi: np.ndarray, idx: np.ndarray) -> list[tuple[int, object]]:
    """(node, law) of F_d(ξ_j, ·) at the damped nodes ``idx`` (positions ``xi``), None-laws left out."""
    fd = model.distributed_friction
    if fd is None or not idx.size:
        return []
    if hasattr(fd, "resolvent"):
        return [(int(j), fd) for j in idx]
    laws = model.distributed_friction_laws(xi[idx])        # one vectorised call where the callable has one
    return [(int(j), law) for j, law in zip(idx.tolist(), laws) if law is not None]


def group_node_laws(laws: list[tuple[int, object]]) -> list[tuple[object, np.ndarray]]:
    """The node laws as groups (law, node indices) for vectorised resolvents: nodes sharing a law
    object, and the laws of one class with declared parameters (``_params``: Coulomb, ...) merged
    into one law with array parameters (:func:`monotone.laws.batch_laws`)."""
    nodes = np.array([j for j, _ in laws], np.int64)
    return [(law, nodes[ix]) for law, ix in batch_laws([l for _, l in laws])]


def check_node_steps(laws: list[tuple[int, object]], lam: np.ndarray, h: float, xi: np.ndarray,
                     what: str = "node") -> None:
    """The step condition of non-monotone distributed friction (F + γI monotone, ``gamma``).

    The node step v ↦ (I + λF)⁻¹ v (λ = h/ρ_i inside a section, the lumped h(c_i + c_{i+1})/(Z_i +
    Z_{i+1}) at a joint) solves v + λ f = x, f ∈ F(v).  For F + γI monotone, v ↦ v + λF(v) =
    (1 − λγ) v + λ(F + γI)(v) is strongly monotone with modulus 1 − λγ when λγ < 1, so the equation
    has exactly one solution for every x (and the resolvent is 1/(1 − λγ)-Lipschitz); for λγ >= 1 a
    velocity-weakening law has several (λγ > 1) or none unique.  λ is proportional to h, so the
    condition is h < h/(λ_j γ_j) at every node: ValueError naming dt, the first violating ``what``
    ("node", "cell" or "bit's half cell"; index and ξ) and the largest admissible dt otherwise."""
    from drill.model.friction import law_gamma

    worst, bad = math.inf, None
    for j, law in laws:
        g = law_gamma(law)
        if g > 0:
            lim = h / (lam[j] * g)                 # λγ < 1  ⇔  dt < lim
            worst = min(worst, lim)
            if bad is None and not lam[j] * g < 1.0:
                bad = (j, g)
    if bad is not None:
        j, g = bad
        raise ValueError(f"dt = {h:g} violates the step condition λγ < 1 of the non-monotone distributed friction "
                         f"at {what} {j} (ξ = {float(xi[j]):.6g}): λ = {lam[j]:.6g}, γ = {g:.6g}, λγ = {lam[j] * g:.6g}; "
                         f"the node step v + λF(v) ∋ x is uniquely solvable only for dt < {worst:.6g} "
                         f"(the largest admissible dt)")


def _kernel_law(law, size: int):
    """(kind, parameters (size, 4)) of a law the compiled loop carries, else None."""
    from drill.model.friction import LinearDrop, Stribeck
    from drill.numerics import layered_kernels as lk
    from monotone.laws import Coulomb, Zero

    t = type(law)
    if t is Zero:
        return np.full(size, lk.NONE, np.int64), np.zeros((size, 4))
    if t is Coulomb:
        names, kind = ("level", "viscous"), lk.COULOMB
    elif t is Stribeck:
        names, kind = ("mu_s", "mu_k", "v_s", "viscous"), lk.STRIBECK
    elif t is LinearDrop:
        names, kind = ("mu_s", "mu_k", "v_s", "viscous"), lk.LINEAR_DROP
    else:
        return None
    q = np.zeros((size, 4))
    for i, p in enumerate(names):
        val = getattr(law, p)
        q[:, i] = val if isinstance(val, float) else np.broadcast_to(np.asarray(val, float), (size,))
    return np.full(size, kind, np.int64), q


def _law_table(fd: list, lam_all: np.ndarray, wd_all: np.ndarray, packet: np.ndarray) -> dict | None:
    """The compiled pass's table of the groups ``fd`` [(law, indices, λ)] (indices into ``lam_all``,
    ``wd_all``), or None when a law is not one the kernel carries: ``idx`` (the entries, the Coulomb block
    first (``nc``), then Stribeck up to ``nsb``, LinearDrop up to ``nld``, the rising ramps after it), ``q``
    (parameters and the constants of :func:`~drill.numerics.layered_kernels.stribeck_constants` /
    :func:`~drill.numerics.layered_kernels.linear_drop_constants`; ``qT`` column-major), ``lam``, ``wd``,
    ``warm`` (the nodes' last Newton point and the sweeps' scratch, :func:`~drill.numerics.layered_kernels._stribeck_block`), ``dbuf``, ``runs`` (:func:`~drill.numerics.layered_kernels.pass_runs` over the packet index
    ``packet[idx]`` of each entry).  Identity laws (no level, no viscous part) are left out (exactly: d = 0)."""
    from drill.numerics import layered_kernels as lk

    rows = [(ix, _kernel_law(law, ix.size)) for law, ix, _ in fd]
    if not all(kq is not None for _, kq in rows):
        return None
    idx = np.concatenate([ix for ix, _ in rows]) if rows else np.zeros(0, np.int64)
    kind = np.concatenate([kq[0] for _, kq in rows]) if rows else np.zeros(0, np.int64)
    q = np.concatenate([kq[1] for _, kq in rows]) if rows else np.zeros((0, 4))
    # a Stribeck node with μ_k = μ_s is Coulomb (level μ_s, its viscous part): the closed form
    flat = (kind == lk.STRIBECK) & (q[:, 0] == q[:, 1])
    kind[flat] = lk.COULOMB
    q[flat] = np.stack([q[flat, 0], q[flat, 3], np.zeros(int(flat.sum())), np.zeros(int(flat.sum()))], axis=1)
    # a law with no level and no viscous part (Coulomb(0), Stribeck/LinearDrop(0, 0, ·)) is the identity
    zero = np.where(kind == lk.COULOMB, (q[:, 0] == 0) & (q[:, 1] == 0),
                    (q[:, 0] == 0) & (q[:, 1] == 0) & (q[:, 3] == 0))
    kind[zero] = lk.NONE
    keep = kind != lk.NONE                       # identity resolvents change nothing
    idx, kind, q = idx[keep], kind[keep], q[keep]
    q = np.concatenate([q, np.zeros((q.shape[0], 4))], axis=1)
    kind[(kind == lk.LINEAR_DROP) & (q[:, 1] > q[:, 0])] = lk.LINEAR_RISE   # a rising ramp: the max of the roots
    order = np.lexsort((idx, kind))              # the Coulomb, Stribeck, LinearDrop and rising blocks
    idx, kind, q = idx[order], kind[order], np.ascontiguousarray(q[order])
    lam = np.ascontiguousarray(lam_all[idx], float)
    st = kind == lk.STRIBECK
    if np.any(st):
        qs = q[st]
        lk.stribeck_constants(qs, lam[st])
        q[st] = qs
    ld = kind >= lk.LINEAR_DROP
    if np.any(ld):
        ql = q[ld]
        lk.linear_drop_constants(ql, lam[ld])
        q[ld] = ql
    return {"idx": idx.astype(np.int64), "nc": int(np.sum(kind == lk.COULOMB)),
            "nsb": int(np.sum(kind <= lk.STRIBECK)), "nld": int(np.sum(kind <= lk.LINEAR_DROP)), "q": q, "lam": lam,
            "wd": np.ascontiguousarray(wd_all[idx], float), "warm": np.zeros((6, idx.size)),
            "qT": np.ascontiguousarray(q.T), "dbuf": np.zeros(idx.size),
            "runs": lk.pass_runs(np.asarray(packet, np.int64)[idx], kind)}


def _kernel_failure(model: DrillString, status: int, t: float) -> Exception:
    """The error of a compiled loop's or pass's status (:mod:`drill.numerics.layered_kernels`) at time t."""
    from drill.errors import StepSolveError
    from drill.numerics import layered_kernels as lk

    if status == lk.STATUS_NO_ROOT:
        return StepSolveError(f"the Stribeck resolvent did not converge in 200 iterations at t = {t:.6g}",
                              t=t, solver="layered", status="MaxIterations")
    if status in (lk.STATUS_BIT_INPUT, lk.STATUS_NODE_INPUT):
        where = (f"the bit law {model.bit_friction!r}" if status == lk.STATUS_BIT_INPUT
                 else "a node's distributed friction law")
        return NonFiniteError(f"the input of the resolvent of {where} is not finite (NaN or inf) at t = {t:.6g}: "
                              f"the velocity reaching it from the layered plant's state; reduce dt or check the "
                              f"friction laws and the input", t=t,
                              component="bit resolvent input" if status == lk.STATUS_BIT_INPUT
                              else "node resolvent input", index=None)
    return NonFiniteError(f"non-finite value at t = {t:.6g} in the layered plant's state (energy, velocity or "
                          f"torque); reduce dt or check the friction laws and the input", t=t,
                          component="energy", index=None)


class LayeredString:
    """The layered exact-transport solver, one sample t_k = k·dt at a time (module docstring).

    Before sample k the invariants arriving at the two ends are known from the past:
    :meth:`arriving_at_top` = w⁺(0, t_k) and :meth:`arriving_at_bit` = w_in(t_k) (the first call
    for k >= 1 shifts, scatters and damps; the result is kept until :meth:`step`).
    :meth:`step` ``(v, kappa=0.0)`` takes the top input with the torque u = κ z + v (open loop:
    κ = 0, v = u), solved exactly with z = w⁺(0) − u/Z_1, i.e. z = (w⁺(0) − v/Z_1)/(1 + κ/Z_1);
    it returns (y_k, z_k, u_k).  The first call (k = 0) only sets the top, y_0 = y0.
    :meth:`top_response` ``(kappa)`` = (z0, s) with z_k = z0 + s v_k (for algebraic loops);
    :meth:`stored_energy` the discrete energy E_k, ``work`` the friction work of the last step.

    Parameters: model (a sectioned or uniform :class:`DrillString`), dt (0 < dt <= the travel
    time of the shortest section), initial (None or {strain, velocity, bit_velocity}).
    """

    #: the two friction passes by the compiled kernels where the laws allow it (:meth:`_compiled_passes`);
    #: False: the laws' vectorised resolvents (:meth:`_numpy_passes`, the reference)
    compiled_passes = True

    def __init__(self, model: DrillString, dt: float, *, initial: Mapping | None = None):
        lay = layering(model, dt)
        h = float(dt)
        self.model, self.dt, self.layering = model, h, lay
        N, c, Z, rho = lay["cells"], lay["wave_speed"], lay["impedance"], lay["density"]
        self.cells = [int(n) for n in N]
        m = len(N)
        off = np.concatenate([[0], np.cumsum(N + 1)])[:-1]            # first node of each section
        K = int(np.sum(N + 1))
        self.J, self.Gamma = float(model.bit_inertia), float(model.Gamma)
        self.Z_top, self.Z_bit = float(Z[0]), float(Z[-1])
        self._a_bit = self.Gamma * self.Z_bit                           # ΓZ_m
        gamma = float(model.bit_gamma)
        if gamma > 0 and not (self.J / h + self._a_bit > gamma):
            raise ValueError(f"dt = {h:g} violates the step condition J/dt + ΓZ = {self.J / h + self._a_bit:g} > γ "
                             f"= {gamma:g} of the non-monotone bit friction; use dt < "
                             f"{self.J / max(gamma - self._a_bit, 1e-300):g}")
        self._bit_res = model.bit_friction.scalar_resolver()           # the law's float resolvent
        # original positions of the nodes (affine map of each rounded section onto the original)
        bp = np.concatenate([[0.0], np.cumsum(lay["length"])])
        xi = np.concatenate([bp[i] + lay["length"][i] * np.arange(N[i] + 1) / N[i] for i in range(m)])
        sec = np.repeat(np.arange(m), N + 1)
        # interfaces: upper node e (last of section i), lower node s = e + 1
        self._e = (off[1:] - 1).astype(np.int64)
        self._s = off[1:].astype(np.int64)
        Zu, Zl = Z[:-1], Z[1:]
        self._r = (Zu - Zl) / (Zu + Zl)
        self._tdown = 2.0 * Zu / (Zu + Zl)
        self._tup = 2.0 * Zl / (Zu + Zl)
        # initial invariants (data read just inside each section at its end nodes; a one-section
        # string at its nodes, as the characteristic-grid plant)
        tau0, v0, y0 = _initial(model, initial)
        xr = xi
        if m > 1:
            span = lay["length"][sec]
            ends = np.zeros(K)
            ends[off], ends[off + N] = 1.0, -1.0
            xr = np.clip(xi + 1e-12 * span * ends, 0.0, float(bp[-1]))
        vv, tt = np.asarray(v0(xr), float), np.asarray(tau0(xr), float)
        if not (np.all(np.isfinite(vv)) and np.all(np.isfinite(tt))):
            raise ValueError("initial strain and velocity must be finite on [0, ℓ]")
        self.P = vv + c[sec] * tt
        self.M = vv - c[sec] * tt
        self.y = self.y0 = float(y0)
        # the top-drive rotor J_t z' = G φ_ξ(0⁺) − u (implicit Euler); its speed z starts at the data v0(0)
        self.Jt = float(getattr(model, "top_inertia", 0.0))
        self._Jt_h = self.Jt / h
        self.z = float(vv[0])
        # the two friction passes of a step (module docstring, "Distributed friction"), each with half the
        # step's impulse: the node pass at the interior nodes (λ = h/(2ρ_i)) and at the upper node of each
        # joint (λ lumped, the lower node gets the same correction), the mid-cell pass on the packets that
        # crossed in each cell (λ = h/(2ρ_i); the top's half cell folded into cell 0: 3h/(4ρ_1)); the bit's
        # half cell on the bit (λ_b ΓΔξ_m/4)
        damped = np.ones(K, bool)
        damped[off] = False
        damped[off + N] = False
        lam = 0.5 * h / rho[sec]
        lam[self._e] = 0.5 * h * (c[:-1] + c[1:]) / (Zu + Zl)
        damped[self._e] = True
        # friction work h·length·f·v_new = wd·d·v_new of a damped point; packet energy weights
        wd = np.where(damped, h * Z[sec], 0.0)
        wd[self._e] = 0.5 * h * (Zu + Zl)
        self._wd = wd
        wM = np.ones(K)
        wP = np.ones(K)
        wM[off + N] = 0.0
        wP[off] = 0.0
        self._wM, self._wP = wM * Z[sec] * h / 4.0, wP * Z[sec] * h / 4.0
        self.xi = xi                     # the original position of every node
        self._lam = lam
        # the cells: packets P[j] and M[j + 1] crossed in cell (j, j + 1) during the step (after the shift)
        cell = np.concatenate([off[i] + np.arange(N[i]) for i in range(m)]).astype(np.int64)
        csec = np.repeat(np.arange(m), N)
        self._cell_p, self._cell_m = cell, cell + 1
        self.xi_cells = 0.5 * (xi[cell] + xi[cell + 1])
        lam_c = 0.5 * h / rho[csec]
        lam_c[0] *= 1.5                  # the top's half cell (the rotor's step stays affine in the input)
        self._lam_cells, self._wd_cells = lam_c, h * Z[csec]
        self._fd, self._fd_cells = [], []    # (law, indices, λ: a float when equal on them, else an array)
        self.node_laws = node_laws(model, xi, np.flatnonzero(damped))
        self.cell_laws = node_laws(model, self.xi_cells, np.arange(cell.size))
        for laws, lm_all, target, pos, what in ((self.node_laws, lam, self._fd, xi, "node"),
                                                (self.cell_laws, lam_c, self._fd_cells, self.xi_cells, "cell")):
            if laws:
                check_node_steps(laws, lm_all, h, pos, what)
                for law, ix in group_node_laws(laws):
                    lm = lm_all[ix]
                    target.append((law, ix, float(lm[0]) if np.all(lm == lm[0]) else lm))
        # the bit's half cell: J y' ∈ ... − Γ(Δξ_m/4) F_d(ℓ, y), one more resolvent after the bit law's
        self._lam_b = 1.0 / (self.J / h + self._a_bit)
        end = node_laws(model, xi, np.array([K - 1]))
        self.bit_cell_law = end[0][1] if end else None
        self._lam_bit_cell = self._lam_b * self.Gamma * c[-1] * h / 4.0
        if self.bit_cell_law is not None:
            check_node_steps(end, np.full(K, self._lam_bit_cell), h, xi, "the bit's half cell, node")
            self._bit_cell_res = self.bit_cell_law.scalar_resolver()
        self._v_work, self._d_work = np.empty(self.P.size), np.empty(self.P.size)   # work vectors of _prepare
        self.k = 0
        self.work = 0.0                  # friction work of the last step (bit + distributed)
        self._work_fd = 0.0
        self._prepared = False

    # -- one step ----------------------------------------------------------------------------------
    def _prepare(self) -> None:
        """Shift every invariant one node, damp in the cells, scatter at the joints, damp at the nodes
        (step k >= 1)."""
        if self._prepared or self.k == 0:
            return
        tab = self._pass_tables() if (self.compiled_passes and (self._fd or self._fd_cells)) else None
        if tab is not None:                     # compiled (drill.numerics.layered_kernels.prepare)
            work = self._compiled_passes(tab)
        else:
            work = self._numpy_passes()
        if not math.isfinite(work):
            raise NonFiniteError(f"non-finite value in the distributed friction's work at t = "
                                 f"{self.k * self.dt:.6g} (the velocity or the friction law)",
                                 t=self.k * self.dt, component="velocity v", index=None)
        self._work_fd = work
        self._prepared = True

    def _numpy_passes(self) -> float:
        """The cell pass, the scattering and the node pass of :meth:`_prepare` by the laws' vectorised
        resolvents (every law; the reference of the compiled passes), after the transport; returns the
        friction work."""
        P, M = self.P, self.M
        P[:-1] = P[1:]
        M[1:] = M[:-1]
        work = 0.0
        if self._fd_cells:                      # the packets that crossed in a cell: P[j], M[j + 1]
            cp, cm = self._cell_p, self._cell_m
            for law, ix, lam in self._fd_cells:
                ip, im = cp[ix], cm[ix]
                vi = 0.5 * (P[ip] + M[im])
                d = vi - law.resolvent_batch(vi, lam)
                P[ip] -= d
                M[im] -= d
                work += float(np.sum(self._wd_cells[ix] * (d * (vi - d))))
        e, s = self._e, self._s
        if e.size:
            a, b = M[e], P[s]
            P[e] = self._r * a + self._tup * b
            M[s] = self._tdown * a - self._r * b
        if self._fd:
            v, d = self._v_work, self._d_work
            np.add(P, M, out=v)
            v *= 0.5
            d.fill(0.0)
            for law, ix, lam in self._fd:       # λ validated once, at construction
                vi = v[ix]
                d[ix] = vi - law.resolvent_batch(vi, lam)
            if e.size:
                d[s] = d[e]
            P -= d
            M -= d
            np.subtract(v, d, out=v)
            work += float(np.sum(self._wd * (d * v)))
        return work

    def _compiled_passes(self, tab: dict) -> float:
        """The transport, the same passes and the scattering by the compiled kernel
        :func:`drill.numerics.layered_kernels.prepare` (the compiled loop's own: one home for the node step) on
        the tables of :meth:`_pass_tables`; returns the friction work.  A node step that fails (a Stribeck
        root not found, a non-finite argument) is an error naming the time, as on the compiled loop."""
        st, work = tab["kernel"](self.P, self.M, *tab["prepare"])
        if st:
            raise _kernel_failure(self.model, st, self.k * self.dt)
        return work

    def _pass_tables(self) -> dict | None:
        """The tables of the two compiled friction passes (``nodes``, ``cells``: :func:`_law_table`; ``tw_m``,
        ``tw_s``: the joints' damped upper nodes (table index) and the lower nodes that take the same
        correction), or None when a distributed law is not one the kernel carries; built once."""
        tab = getattr(self, "_pass_tab", False)
        if tab is not False:
            return tab
        tab = None
        nodes = _law_table(self._fd, self._lam, self._wd, np.arange(self.P.size))
        cells = _law_table(self._fd_cells, self._lam_cells, self._wd_cells, self._cell_p)
        if nodes is not None and cells is not None:
            pos = {int(j): i for i, j in enumerate(nodes["idx"])}
            tw = [(pos[int(e)], int(s_)) for e, s_ in zip(self._e, self._s) if int(e) in pos]
            tab = {"nodes": nodes, "cells": cells, "tw_m": np.array([a for a, _ in tw], np.int64),
                   "tw_s": np.array([b for _, b in tw], np.int64)}
            from drill.numerics import layered_kernels as lk

            nd, cl = nodes, cells           # the kernel and its arguments after the state P, M
            tab["kernel"] = lk.prepare
            tab["prepare"] = (self._e, self._s, self._r, self._tup, self._tdown, nd["runs"], nd["qT"],
                              nd["lam"], nd["wd"], nd["warm"], tab["tw_m"], tab["tw_s"], nd["dbuf"], cl["runs"],
                              cl["qT"], cl["lam"], cl["wd"], cl["warm"], cl["dbuf"], True)
        self._pass_tab = tab
        return tab

    def arriving_at_top(self) -> float:
        """w⁺(0, t_k) for the next sample k, known before its top input is chosen."""
        self._prepare()
        return float(self.P[0])

    def arriving_at_bit(self) -> float:
        """w_in(t_k) = w⁻(ℓ, t_k) for the next sample k."""
        self._prepare()
        return float(self.M[-1])

    def top_response(self, kappa: float = 0.0) -> tuple[float, float]:
        """(z0, s) with z_k = z0 + s·v_k under u_k = κ z_k + v_k (exact).  Without a rotor
        z = w⁺(0) − u/Z_1; with the rotor (J_t > 0) the rotor's implicit Euler step
        J_t (z_k − z_{k−1})/h = Z_1 (w⁺(0) − z_k) − u_k (σ(0⁺) = Z_1(w⁺ − z)) gives
        z_k = (J_t/h z_{k−1} + Z_1 w⁺(0) − v_k)/(J_t/h + Z_1 + κ); at k = 0 the rotor speed is the
        data, z_0 = v0(0) (s = 0)."""
        if self.Jt:
            if self.k == 0:
                return self.z, 0.0
            den = self._Jt_h + self.Z_top + kappa
            return (self._Jt_h * self.z + self.Z_top * self.arriving_at_top()) / den, -1.0 / den
        den = 1.0 + kappa / self.Z_top
        return self.arriving_at_top() / den, -1.0 / (self.Z_top * den)

    def step(self, v: float, kappa: float = 0.0) -> tuple[float, float, float]:
        """Sample k with the top torque u = κ z + v; returns (y_k, z_k, u_k)."""
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"torque u(t) must be finite, got {v} at t={self.k * self.dt:g}")
        z0, sl = self.top_response(kappa)
        z = z0 + sl * v
        u = kappa * z + v
        if self.Jt:
            if self.k > 0:                  # w⁻(0) = z − σ(0⁺)/Z_1 = 2z − w⁺(0); at k = 0 the data's
                self.M[0] = 2.0 * z - self.P[0]
        else:
            self.M[0] = z - u / self.Z_top
        self.z = z
        self.work = 0.0
        if self.k > 0:
            w_in = float(self.M[-1])
            a = self.J / self.dt + self._a_bit
            x = (self.J / self.dt * self.y + self._a_bit * w_in) / a
            y = y1 = self._bit_res(x, 1.0 / a)
            if self.bit_cell_law is not None:     # the bit's half cell (Lie splitting; exact for a free bit)
                y = self._bit_cell_res(y1, self._lam_bit_cell)
            self.P[-1] = 2.0 * y - w_in
            self.work = self.dt * (y1 * (x - y1) + y * (y1 - y)) * a / self.Gamma + self._work_fd
            self.y = y
        self._prepared = False
        self.k += 1
        return self.y, z, u

    # -- the compiled loop (drill.numerics.layered_kernels) -----------------------------------------
    def kernel_tables(self) -> dict | None:
        """The arrays of the compiled loop (:mod:`drill.numerics.layered_kernels`), or None when a law
        (bit or distributed) is not one the kernel carries (Zero, Coulomb + viscous, Stribeck, LinearDrop):
        the node pass's table (``nodes``: P and M at the node, the joints' lower twins ``tw_m``, ``tw_s``),
        the cell pass's (``cells``: P[j] and M[j + 1], the packets that crossed in cell j), the bit law's and the bit's
        half cell's kind and parameters."""
        tab = getattr(self, "_kernel_tables", False)
        if tab is not False:
            return tab
        tab = None
        bit = _kernel_law(self.model.bit_friction, 1)
        bcell = (np.zeros(1, np.int64), np.zeros((1, 4))) if self.bit_cell_law is None else \
            _kernel_law(self.bit_cell_law, 1)
        passes = self._pass_tables()
        if bit is not None and bcell is not None and passes is not None:
            tab = {**passes,
                   "bkind": int(bit[0][0]), "bq": np.ascontiguousarray(bit[1][0]), "ckind": int(bcell[0][0]),
                   "cq": np.ascontiguousarray(bcell[1][0])}
        self._kernel_tables = tab
        return tab

    def run_compiled(self, n: int, kappa: float, v: np.ndarray, out: tuple, law=None,
                     with_energy: bool = True) -> tuple[int, int]:
        """The next n samples of :meth:`step` (k = self.k .. self.k + n − 1) in one call of the compiled
        loop (the tables of :meth:`kernel_tables` must exist): the top input v[k] (open loop) or, with
        ``law`` (a :class:`drill.control.controllers.LinearLaw`), the PI family's v_k from its state.
        ``out`` = (y, z, u, stored, supplied, dissipated) arrays indexed by the sample k (``stored``
        only ``with_energy``).  Returns (status, last step)
        of :func:`drill.numerics.layered_kernels.run`; the state (invariants, y, z, k) is the run's."""
        from drill.numerics import layered_kernels as lk

        tab = self.kernel_tables()
        if self._prepared or self.k == 0:
            raise ValueError("run_compiled: the loop must be started and not prepared (call it between steps)")
        state = np.array([self.y, self.z])
        Y, Z, U, ST, SU, DI = out
        empty = np.zeros(1)
        if law is None:
            mode, vin, rr, ki, E, I, V = 0, v, empty, 0.0, empty, empty, empty
        else:
            mode, vin, rr, ki, E, I, V = 1, empty, law.r, law.ki, law.e, law.I, law.v
        e, s_ = self._e, self._s
        k0 = self.k - 1                      # the last sample computed
        nd, cl = tab["nodes"], tab["cells"]
        status, k = lk.run(k0, int(n), self.dt, self.P, self.M, e, s_, self._r, self._tup, self._tdown, nd["runs"],
                           nd["qT"], nd["lam"], nd["wd"], nd["warm"], tab["tw_m"], tab["tw_s"], nd["dbuf"], cl["runs"],
                           cl["qT"], cl["lam"], cl["wd"], cl["warm"], cl["dbuf"], self._wM, self._wP, tab["bkind"],
                           tab["bq"], tab["ckind"], tab["cq"], self._lam_bit_cell, self.J, self._a_bit, self.Gamma, self.Jt,
                           self.Z_top, float(kappa), mode, vin, rr, float(ki), bool(with_energy), state, Y, Z, U, ST, SU,
                           DI, E, I, V)
        self.y, self.z = float(state[0]), float(state[1])
        self.k = int(k) + 1
        self.work = float(DI[k]) if k > k0 else self.work
        self._prepared = False
        return int(status), int(k)

    def stored_energy(self) -> float:
        """E_k = Σ_i (Z_i h/4)(Σ (w⁻)² + Σ (w⁺)²) + J y_k²/(2Γ) + J_t z_k²/2 of the current state
        (norm (3.3) with the rotor's energy, as on the PDE plant)."""
        return (float(np.dot(self._wM, self.M * self.M) + np.dot(self._wP, self.P * self.P))
                + self.J * self.y * self.y / (2.0 * self.Gamma) + 0.5 * self.Jt * self.z * self.z)


class LayeredPlant(Plant):
    """:class:`LayeredString` as a :class:`drill.numerics.plant.Plant` (registry name "layered"):
    the top condition u_k = κ z_k + v_k solved exactly (:meth:`top_response`, so the measured
    funnel loop can use it), the discrete energy of the module docstring per step.  The layering
    follows from the step (N_i = round(τ_i/h) cells per section): ``cells`` must be None, and
    ``scheme`` "euler" (implicit Euler at the bit).  ``params()``: ``layered_cells`` (N_i),
    ``layered_length_change`` (ΔL_i, model units), ``layered_travel_time_change`` (Δτ_i),
    ``travel_time`` (Σ τ_i) and ``layered_travel_time`` (h Σ N_i)."""

    name = "layered"
    options = ("initial", "cells", "scheme")

    @staticmethod
    def _check_options(cells, scheme) -> None:
        if cells is not None:
            raise ValueError(f"cells must be None for the layered solver: its layering follows from dt "
                             f"(N_i = round(τ_i/dt) cells of travel time dt per section), got cells={cells!r}")
        if scheme != "euler":
            raise ValueError(f"scheme must be 'euler' for the layered solver (implicit Euler at the bit, exact "
                             f"transport), got scheme={scheme!r}")

    @classmethod
    def size(cls, model, h: float, options: dict, *, closed_loop: bool = False) -> int:
        """The option checks of the constructor before anything is allocated (a sweep refuses a
        case with ``cells`` up front), then the default size (cells of travel time h)."""
        cls._check_options(options.get("cells"), options.get("scheme", "euler"))
        return super().size(model, h, options, closed_loop=closed_loop)

    def __init__(self, model, grid: TimeGrid, *, impedance: float = 0.0, initial: Mapping | None = None,
                 cells: int | None = None, scheme: str = "euler"):
        self._check_options(cells, scheme)
        super().__init__(model, grid, impedance=impedance)
        self.loop = LayeredString(model, grid.h, initial=initial)
        self.cells = int(sum(self.loop.cells))
        self.y0 = self.loop.y0
        self._zu = (0.0, 0.0)

    def top_response(self, k: int | None = None) -> tuple[float, float]:
        """(z0, s) with z_k = z0 + s v_k (exact)."""
        return self.loop.top_response(self.kappa)

    def start(self, v0: float) -> tuple[float, float, float]:
        out = self.loop.step(v0, self.kappa)
        self.k = 0
        return out

    def _step_impl(self, k: int, v: float) -> tuple[float, float, float]:
        y, z, u = self.loop.step(v, self.kappa)
        self._zu = (z, u)
        return y, z, u

    def step_energy(self) -> tuple[float, float, float, int]:
        z, u = self._zu if self.k > 0 else (0.0, 0.0)
        return self.loop.stored_energy(), -self.h * u * z, self.loop.work, 0

    # -- the compiled loop ---------------------------------------------------------------------------
    #: run whole loops compiled (:mod:`drill.numerics.layered_kernels`) where the laws allow it
    use_compiled = True

    def _compiled(self) -> bool:
        return bool(self.use_compiled) and self.loop.kernel_tables() is not None

    def _kernel_failure(self, status: int, k: int, t: float):
        return _kernel_failure(self.model, status, t)

    def _compile_first(self, bar, vin, out, law=None) -> None:
        """A call of the compiled loop for 0 steps (no effect on the state): on a cold numba cache the
        kernel is compiled here (~10-20 s), not in the first chunk, and the bar's clock starts after it
        (its rate and time left are the loop's)."""
        self.loop.run_compiled(0, self.kappa, vin, out, law=law, with_energy=law is None)
        if bar is not None:
            bar.unpause()

    def run(self, u_fn, rec) -> int:
        """The open loop: the compiled loop for the laws it carries, else the step-by-step default.
        The compiled loop runs chunk by chunk (:meth:`drill.numerics.plant.Record.chunks`; its state
        carried from one call to the next): the torque of a chunk sampled at its times (each sample
        checked finite), then its steps."""
        if rec.mask is not None or self.k != 0 or not self._compiled():
            return super().run(u_fn, rec)
        t = rec.t
        n = len(t) - 1
        vin = np.zeros(n + 1)
        out = (rec.y, rec.z, rec.u, rec.stored, rec.supplied, rec.dissipated)
        self._compile_first(rec.bar, vin, out)
        for a, b in rec.chunks():
            for k in range(a, b):
                uk = float(u_fn(t[k]))
                if not math.isfinite(uk):
                    raise ValueError(f"torque({t[k]:g}) = {uk} is not finite")
                vin[k] = uk
            status, k = self.loop.run_compiled(b - a, self.kappa, vin, out)
            self.k = k
            if status:
                raise self._kernel_failure(status, k, float(t[k]))
        self._zu = (float(rec.z[n]), float(rec.u[n])) if n else self._zu
        return 0

    def run_law(self, law, y_hist, every: int | None = None, on_sample=None, bar=None):
        """The closed loop of :func:`drill.numerics.pipeline.run_closed_loop` for a PI-family law
        (one with ``compiled_pi``: :class:`drill.control.controllers.LinearLaw`) in the compiled loop: the same start, steps
        and result; None (the caller's step-by-step loop) for another controller or law.  The compiled
        loop runs in the chunks of :func:`drill.numerics.progress.steps` (the progress ``bar`` moves after
        each), or, with ``every`` and ``on_sample``, in chunks of ``every`` samples with
        ``on_sample(k)`` at k = 0 and after each (the plant's state is the sample's, e.g. for profiles)."""
        from drill.errors import SolverFailure

        if not getattr(law, "compiled_pi", False) or law.kappa != self.kappa or self.k >= 0 or not self._compiled():
            return None
        grid = self.grid
        n, t = grid.n, grid.t
        y, z, u = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
        v0 = law.start(self, y_hist)
        y[0], z[0], u[0] = self.start(v0)
        law.observe(0, None, z[0], u[0])
        law.monitor(0, t[0], y[0])
        from drill.numerics.progress import steps

        work = (np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1))
        chunk = max(1, int(every)) if every else None
        if on_sample is not None:
            on_sample(0)
        status, k = 0, 0
        self._compile_first(bar, None, (y, z, u) + work, law=law)
        if chunk is None:
            chunks = steps(1, n + 1, bar)
        else:
            chunks = ((a, min(a + chunk, n + 1)) for a in range(1, n + 1, chunk))
        for a, b in chunks:
            status, k = self.loop.run_compiled(b - a, self.kappa, None, (y, z, u) + work, law=law, with_energy=False)
            if status:
                break
            if chunk is not None:
                if bar is not None:
                    bar.update(b - a)
                if on_sample is not None and k % chunk == 0:
                    on_sample(k)
        self.k = k
        if status:
            exc = self._kernel_failure(status, k, float(t[k]))
            if not isinstance(exc, SolverFailure):
                exc = law.diverged(float(t[k]))
            exc.result = law.partial(k + 1, t, y, z, u)
            exc.time = float(t[min(k + 1, n)])
            raise exc
        self._zu = (float(z[n]), float(u[n])) if n else self._zu
        return law.result(t, y, z, u)

    def params(self) -> dict:
        lay = self.loop.layering
        return {"layered_cells": list(self.loop.cells), "layered_length_change": lay["length_change"].tolist(),
                "layered_travel_time_change": lay["travel_time_change"].tolist(),
                "travel_time": float(np.sum(lay["travel_time"])),
                "layered_travel_time": float(np.sum(lay["cells"]) * self.h), "scheme": "euler",
                "loop": "compiled" if self._compiled() else "python"}


class CharacteristicGridPlant(LayeredPlant):
    """The characteristic-grid plant of the closed loop (``solver="characteristics"`` with
    F_d != 0): the one-section :class:`LayeredPlant` on a uniform string, with h dividing ω
    (grid ξ_j = j c h, N = ω/h): the invariants shifted exactly one node per step, the damping
    implicit by one resolvent per cell and per interior node, each with half the step's impulse (the
    two passes of the module docstring; first order in h), the top w⁻(0) = z − (c/G)u with u = κz + v (exactly non-reflecting for κ = G/c),
    the bit by implicit Euler for J y' ∈ −(ΓG/c)(y − w_in) − F_e(y).  For F_d = 0 it agrees with
    the implicit-Euler characteristics scheme up to O(h) at jumps."""

    name = "characteristics"
    options = ("initial",)

    def __init__(self, model, grid: TimeGrid, *, impedance: float = 0.0, initial: Mapping | None = None):
        secs = _sections(model)
        if len(secs) != 1:
            raise ValueError("the characteristic-grid plant needs a uniform string (constant density and "
                             "shear_modulus); use solver='layered' for a sectioned one")
        omega = secs[0][0] / math.sqrt(secs[0][2] / secs[0][1])
        if not TimeGrid.delay_of(grid.h, omega).exact:
            why = ""
            if grid.dt_requested != grid.h and TimeGrid.delay_of(grid.dt_requested, omega).exact:
                why = (f" (dt = {grid.dt_requested:.6g} divides ω, but T = {grid.T:.6g} is not a multiple of it: "
                       f"the step is T/n; choose T a multiple of dt)")
            raise ValueError(f"solver='characteristics' with distributed friction needs dt dividing ω = "
                             f"{omega:.6g} (characteristic grid ξ_j = j c dt); use dt = ω/m, got the step "
                             f"{grid.h:.6g}{why}")
        super().__init__(model, grid, impedance=impedance, initial=initial)
        self.N = self.cells


def simulate(model: DrillString, torque: Callable[[float], float] | float | np.ndarray | None = None, *,
             T: float, dt: float, initial: Mapping | None = None, scheme: str = "euler",
             stick_tol: float = 1e-12, progress: bool | None = None) -> SimulationResult:
    """Open loop of the layered string (1.1) by exact transport on the Goupillaud layering: an alias
    of ``drill.simulate(model, torque, T=T, dt=dt, solver="layered", initial=initial)`` (the one run
    pipeline, :mod:`drill.numerics.pipeline`), except that ``params["cells"]`` is the list N_i of
    cells per section (``drill.simulate`` reports their sum and the list as ``layered_cells``).

    model: a :class:`DrillString` from sections (or uniform); F_d any maximal monotone law
    (first order); torque u(t) = G φ_ξ(0,t): callable, number, array of n + 1 samples or None;
    T, dt: horizon and maximal step, the step is h = T/n, n = ceil(T/dt) (as drill.simulate),
    and must not exceed the travel time of the shortest section.  Returns a SimulationResult
    with the energy balance and params ``layered_length_change`` (ΔL_i, model units),
    ``layered_travel_time_change`` (Δτ_i), ``cells`` (N_i per section).  ``scheme``: the bit
    step, "euler" only (the midpoint step with event location of drill.numerics.characteristics is for
    the uniform string without F_d; a ValueError names it).  ``progress``: the bar over the steps, as
    ``drill.simulate``'s (:mod:`drill.numerics.progress`).
    """
    from drill.numerics.pipeline import run

    r = run(model, torque, T=T, dt=dt, solver="layered", initial=initial, scheme=scheme, stick_tol=stick_tol,
            progress=progress)
    r.params["cells"] = r.params["layered_cells"]
    return r
