r"""Declarative linear 1-D port-Hamiltonian systems with monotone ports (issue 27).

The system on (0, ℓ), x(ξ, t) ∈ Rⁿ:

    ∂ₜx = P₁ ∂ξ(H x) + P₀ (H x) − R(ξ, H x)                                          (PHS)

with P₁ symmetric invertible, P₀ skew, H(ξ) symmetric positive definite (Le Gorrec, Zwart &
Maschke 2005, SIAM J. Control Optim. 44; Jacob & Zwart 2012, ch. 7) and R a distributed
Nemytskii relation of scalar laws (paper Prop. 3.2's F_d).  The energy is ½∫ xᵀHx dξ.

Staggered pairs.  The discretisation (:mod:`monotone.phs.discretise`) staggers the variables:
P₁ must couple them in pairs, P₁ = [[0, K], [Kᵀ, 0]] after a permutation with K diagonal
(κ_i ≠ 0): the *cell* variable q_i (a strain, a charge; its co-energy σ_i = (Hx)_{q_i} is the
*effort*) and the *node* variable p_i (a momentum, a flux; its co-energy f_i = (Hx)_{p_i} is the
*flow*).  H must not couple the two classes (block diagonal), and is taken diagonal.  Then

    d/dt ½∫xᵀHx = Σ_i κ_i [f_i σ_i]_0^ℓ − ∫ fᵀR(f)                                   (power)

so at each end and each pair the boundary port (f_i, e_i) with the power-in effort
e_i = −κ_i σ_i at ξ = 0 and e_i = +κ_i σ_i at ξ = ℓ carries the power f_i e_i into the system.

Ports (one per pair and end; the boundary operator W_B of the standard theory).
* :class:`Effort` — σ_i = u (a control input) or σ_i = 0; optional lumped ``mass`` m at the end:
  e_i = ∓κ_i u − m ḟ_i;
* :class:`Flow` — f_i = u or f_i = 0 (clamped);
* :class:`Relation` — e_i ∈ −c F(f_i) − m ḟ_i, F a :class:`monotone.ScalarLaw` (Coulomb damper,
  valve = normal cone, relay, a linear resistor ``Coulomb(0, r)``), c = ``factor`` > 0;
* :class:`Capacitor` — a lumped effort storage z = −e_i with C ż = f_i − c F(z) (a capacitive
  load, a spring), F optional (a clamping diode: the normal cone of (−∞, V_c]).
The linear part of a configuration is the matrix W_B = [W_f W_e] of the conditions
W_f f + W_e e = u at each end; it is admissible (the operator with u = 0 generates a
contraction semigroup; Le Gorrec–Zwart–Maschke Thm 4.2: maximal dissipative iff W_B has full
rank and W_B Σ W_Bᵀ ⪰ 0, Σ = [[0, I], [I, 0]]) — :func:`check_boundary_form`.  A port relation
is admissible when its graph is maximal monotone (a monotone ``ScalarLaw``; a non-monotone law
with F + γI monotone is accepted for the time-discrete problem, whose step then needs
1 − hγ·(…) > 0, checked by the banded engine).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from monotone.laws import ScalarLaw

__all__ = ["Effort", "Flow", "Relation", "Capacitor", "Port", "PortHamiltonianSystem", "piecewise_constant",
           "check_boundary_form", "BoundaryFormReport", "LinearPort"]


# ----------------------------------------------------------------------------------------------
# ports
# ----------------------------------------------------------------------------------------------
def _nonneg(name: str, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number >= 0, got {v!r}") from None
    if not np.isfinite(f) or f < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
    return f


def _pos(name: str, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0, got {v!r}") from None
    if not np.isfinite(f) or f <= 0:
        raise ValueError(f"{name} must be finite and > 0, got {v!r}")
    return f


@dataclass(frozen=True)
class Effort:
    """The effort σ_i (co-energy of the cell variable) is imposed at this end: σ_i = u(t) if
    ``input`` (a boundary control input, a column of the system's input vector), else σ_i = 0
    (a free end).  ``mass`` ≥ 0: a lumped inertia at the end node (m ḟ_i enters the node's
    balance; the drill string's top drive).  Collocated output: the flow f_i."""

    input: bool = True
    mass: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "mass", _nonneg("Effort: mass", self.mass))


@dataclass(frozen=True)
class Flow:
    """The flow f_i (co-energy of the node variable) is imposed: f_i = u(t) if ``input`` else 0
    (a clamped end).  The end node's variable is then not a state; collocated output: the
    reaction effort e_i."""

    input: bool = True


@dataclass(frozen=True)
class Relation:
    """A maximal monotone port relation e_i ∈ −c F(f_i) − m ḟ_i: ``law`` F a
    :class:`monotone.ScalarLaw` acting on the flow at the end (a dry-friction damper Coulomb(μ),
    a check valve NormalCone(0, inf), the drill bit's F_e with c = 1/Γ), ``factor`` c > 0,
    ``mass`` m ≥ 0 a lumped inertia at the end (the bit: m = J/Γ)."""

    law: ScalarLaw
    factor: float = 1.0
    mass: float = 0.0

    def __post_init__(self):
        if not isinstance(self.law, ScalarLaw):
            raise ValueError(f"Relation: law must be a monotone.ScalarLaw, got {type(self.law).__name__}")
        c = float(self.factor) if np.isscalar(self.factor) else np.nan
        if not np.isfinite(c) or c <= 0:
            raise ValueError(f"Relation: factor must be finite and > 0 (a factor <= 0 makes the port generate "
                             f"energy: e_i f_i > 0, not a monotone relation), got {self.factor!r}")
        object.__setattr__(self, "factor", c)
        object.__setattr__(self, "mass", _nonneg("Relation: mass", self.mass))


@dataclass(frozen=True)
class Capacitor:
    """A lumped effort storage at the end: state z = −e_i (the power-in effort, i.e. z = ±κ_i σ_i),
    C ż = f_i − c F(z) with ``capacitance`` C > 0 and an optional ``law`` F (a clamping diode
    NormalCone(-inf, V_c); None: a lossless load), ``factor`` c > 0.  Energy ½ C z²."""

    capacitance: float
    law: ScalarLaw | None = None
    factor: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "capacitance", _pos("Capacitor: capacitance", self.capacitance))
        if self.law is not None and not isinstance(self.law, ScalarLaw):
            raise ValueError(f"Capacitor: law must be a monotone.ScalarLaw or None, got {type(self.law).__name__}")
        object.__setattr__(self, "factor", _pos("Capacitor: factor", self.factor))


@dataclass(frozen=True)
class LinearPort:
    """A linear boundary condition w_f f_i + w_e e_i = u (one row of W_B for one pair, in the
    power-in convention): normalised to :class:`Flow` (w_e = 0), :class:`Effort` (w_f = 0) or, for
    ``input=False``, a resistor e_i = −r f_i with r = w_f/w_e — admissible iff w_f w_e >= 0 (the
    row's W Σ Wᵀ = 2 w_f w_e, :func:`check_boundary_form`), else refused with the reason."""

    wf: float
    we: float
    input: bool = False

    def normalised(self, kappa: float, end: str):
        wf, we = float(self.wf), float(self.we)
        if not (np.isfinite(wf) and np.isfinite(we)) or (wf == 0 and we == 0):
            raise ValueError(f"LinearPort: (wf, we) must be finite and not both 0, got ({self.wf}, {self.we})")
        rep = check_boundary_form([[wf, we]])
        if not rep.ok:
            raise ValueError(f"LinearPort(wf={wf:g}, we={we:g}) at the {end} end refused: {rep.reason}")
        if we == 0:
            return Flow(self.input), 1.0 / wf
        if wf == 0:
            # e = u/we; Effort's input is the physical σ with e = ∓κσ
            sgn = -kappa if end == "left" else kappa
            return Effort(self.input), 1.0 / (we * sgn)
        if self.input:
            raise ValueError("LinearPort: an input on a resistive row (wf, we both nonzero) is not implemented; "
                             "use input=False or an Effort port")
        from monotone.laws import Coulomb
        return Relation(Coulomb(0.0, wf / we)), 1.0


Port = Effort | Flow | Relation | Capacitor | LinearPort


# ----------------------------------------------------------------------------------------------
# the boundary form (Le Gorrec, Zwart & Maschke 2005, Thm 4.2)
# ----------------------------------------------------------------------------------------------
@dataclass
class BoundaryFormReport:
    """Outcome of :func:`check_boundary_form`: ``ok``; ``rank`` of W_B; ``min_eig`` the smallest
    eigenvalue of W_B Σ W_Bᵀ; ``reason`` (empty if ok)."""

    ok: bool
    rank: int
    min_eig: float
    reason: str = ""


def check_boundary_form(W, *, tol: float = 1e-12) -> BoundaryFormReport:
    """Admissibility of linear boundary conditions W_f f + W_e e = 0 (W = [W_f W_e], r × 2r,
    (f, e) the boundary flows and power-in efforts): the operator is maximal dissipative iff W
    has full row rank r and W Σ Wᵀ ⪰ 0 with Σ = [[0, I], [I, 0]] (Le Gorrec, Zwart & Maschke
    2005, Thm 4.2; Jacob & Zwart 2012, Thm 7.2.4).  Then f·e ≤ 0 on the kernel: no boundary
    generates energy."""
    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or W.shape[1] != 2 * W.shape[0] or W.shape[0] < 1:
        raise ValueError(f"W must have shape (r, 2r), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError("W must be finite")
    r = W.shape[0]
    rank = int(np.linalg.matrix_rank(W))
    Wf, We = W[:, :r], W[:, r:]
    S = Wf @ We.T + We @ Wf.T
    ev = float(np.min(np.linalg.eigvalsh(0.5 * (S + S.T))))
    scale = max(1.0, float(np.abs(W).max()) ** 2)
    if rank < r:
        return BoundaryFormReport(False, rank, ev, f"W_B has rank {rank} < {r}: fewer independent boundary "
                                  f"conditions than needed (the operator is not maximal)")
    if ev < -tol * scale:
        return BoundaryFormReport(False, rank, ev, f"W_B Σ W_Bᵀ has the eigenvalue {ev:.3g} < 0: some boundary "
                                  f"flow/effort pair allowed by the conditions supplies energy (f·e > 0), "
                                  f"the operator is not dissipative")
    return BoundaryFormReport(True, rank, ev)


# ----------------------------------------------------------------------------------------------
# coefficients
# ----------------------------------------------------------------------------------------------
class piecewise_constant:
    """H(ξ) = values[s] on the section [breakpoints[s], breakpoints[s+1]) (the last closed);
    the discretisation aligns cell interfaces with ``breakpoints`` (as the drill string's grid).
    ``values``: one (n, n) matrix or one length-n diagonal per section."""

    def __init__(self, breakpoints: Sequence[float], values: Sequence):
        b = np.asarray(breakpoints, dtype=float)
        if b.ndim != 1 or b.size < 2 or not np.all(np.isfinite(b)) or np.any(np.diff(b) <= 0):
            raise ValueError("piecewise_constant: breakpoints must be a strictly increasing finite sequence of >= 2 points")
        vals = [np.asarray(v, dtype=float) for v in values]
        if len(vals) != b.size - 1:
            raise ValueError(f"piecewise_constant: need {b.size - 1} values (one per section), got {len(vals)}")
        vals = [np.diag(v) if v.ndim == 1 else v for v in vals]
        self.breakpoints, self.values = b, np.array(vals)

    def __call__(self, xi):
        xi = np.asarray(xi, dtype=float)
        s = np.clip(np.searchsorted(self.breakpoints, xi, side="right") - 1, 0, len(self.values) - 1)
        return self.values[s]


def _law_at(spec, xi: float) -> ScalarLaw | None:
    law = spec(xi) if (callable(spec) and not isinstance(spec, ScalarLaw)) else spec
    if law is not None and not isinstance(law, ScalarLaw):
        raise ValueError(f"distributed: a law must be a monotone.ScalarLaw (or a callable ξ -> ScalarLaw), got "
                         f"{type(law).__name__} at ξ = {xi:g}")
    return law


# ----------------------------------------------------------------------------------------------
# the description
# ----------------------------------------------------------------------------------------------
@dataclass
class _Pair:
    q: int          # cell variable (effort σ = (Hx)_q)
    p: int          # node variable (flow f = (Hx)_p)
    kappa: float    # P1[q, p]


class PortHamiltonianSystem:
    """A linear 1-D port-Hamiltonian system (PHS) with monotone ports (module docstring).

    Parameters
    ----------
    P1: (n, n) symmetric invertible; must pair the variables (module docstring).
    H: (n, n) constant, a callable ξ ↦ (n, n) (a vectorised callable may return (m, n, n) for m
        points), or :class:`piecewise_constant`; symmetric positive definite, diagonal.
    length: ℓ > 0.
    P0: (n, n) skew (default 0); only couplings between cell and node variables.
    left, right: the ports at ξ = 0 and ξ = ℓ: a sequence of one port per pair (pairs ordered by
        their cell variable) or a mapping {variable index (cell or node variable of the pair): port}.
    distributed: {node variable index: ScalarLaw or callable ξ ↦ ScalarLaw} — the relation
        −F(ξ, f_i) in the equation of that node variable (a Nemytskii operator; non-monotone laws
        with F + γI monotone allowed under the step-size condition of the banded engine).
    nodes: the indices of the node variables (momenta, fluxes); default: in each pair the larger index.
    names: optional variable names (for messages and results).
    sections: extra breakpoints to align cells with (a callable H's jumps).

    Raises ``ValueError`` naming the parameter for bad input and refusing inadmissible boundary
    configurations with the reason (:meth:`admissibility`).
    """

    def __init__(self, P1, H, length: float, *, P0=None, left=None, right=None,
                 distributed: Mapping[int, ScalarLaw | Callable] | None = None, nodes: Sequence[int] | None = None,
                 names: Sequence[str] | None = None, sections: Sequence[float] | None = None):
        P1 = np.asarray(P1, dtype=float)
        if P1.ndim != 2 or P1.shape[0] != P1.shape[1] or P1.shape[0] < 2:
            raise ValueError(f"P1 must be a square (n, n) matrix with n >= 2, got shape {P1.shape}")
        if not np.all(np.isfinite(P1)):
            raise ValueError("P1 must be finite")
        n = P1.shape[0]
        sc = max(float(np.abs(P1).max()), 1e-300)
        if np.abs(P1 - P1.T).max() > 1e-12 * sc:
            raise ValueError("P1 must be symmetric")
        if abs(np.linalg.det(P1 / sc)) < 1e-12:
            raise ValueError("P1 must be invertible (every variable must travel: a singular P1 has a stationary part)")
        self.n, self.P1 = n, P1
        if P0 is None:
            P0 = np.zeros((n, n))
        P0 = np.asarray(P0, dtype=float)
        if P0.shape != (n, n) or not np.all(np.isfinite(P0)):
            raise ValueError(f"P0 must be a finite ({n}, {n}) matrix, got shape {P0.shape}")
        if np.abs(P0 + P0.T).max() > 1e-12 * max(float(np.abs(P0).max()), 1e-300):
            raise ValueError("P0 must be skew-symmetric (P0 = -P0ᵀ): a symmetric part would be a source or a sink, "
                             "put dissipation into `distributed`")
        self.P0 = P0
        try:
            ell = float(length)
        except (TypeError, ValueError):
            raise ValueError(f"length must be a number > 0, got {length!r}") from None
        if not np.isfinite(ell) or ell <= 0:
            raise ValueError(f"length must be finite and > 0, got {length!r}")
        self.length = ell
        self.names = list(names) if names is not None else [f"x{i}" for i in range(n)]
        if len(self.names) != n:
            raise ValueError(f"names must have n = {n} entries, got {len(self.names)}")
        self.pairs = self._pairs(P1, nodes)
        self.k = len(self.pairs)
        self.H = H
        bps = [0.0, ell]
        if isinstance(H, piecewise_constant):
            if abs(H.breakpoints[0]) > 1e-12 * ell or abs(H.breakpoints[-1] - ell) > 1e-12 * ell:
                raise ValueError(f"H: the breakpoints must run from 0 to length = {ell:g}, got "
                                 f"[{H.breakpoints[0]:g}, {H.breakpoints[-1]:g}]")
            bps = list(H.breakpoints)
        if sections is not None:
            s = np.asarray(sections, dtype=float).ravel()
            if not np.all(np.isfinite(s)) or np.any((s <= 0) | (s >= ell)):
                raise ValueError(f"sections must be finite points inside (0, length = {ell:g})")
            bps = bps + list(s)
        self.breakpoints = np.unique(np.asarray(bps, dtype=float))
        self._check_H()
        self._check_P0()
        self.input_gains: dict[tuple[str, int], float] = {}   # LinearPort inputs: σ (or f) = gain · u
        self.left = self._ports(left, "left")
        self.right = self._ports(right, "right")
        self.distributed = self._distributed(distributed)
        rep = self.admissibility()
        if not rep["ok"]:
            raise ValueError("boundary configuration refused: " + "; ".join(rep["reasons"]))

    # -- structure ------------------------------------------------------------------------------
    def _pairs(self, P1: np.ndarray, nodes) -> list[_Pair]:
        n = self.n
        nz = np.abs(P1) > 1e-14 * np.abs(P1).max()
        if np.any(np.diag(nz)) or np.any(nz.sum(axis=1) != 1):
            raise ValueError("P1 must pair the variables (each row one nonzero, off the diagonal: P1 = [[0, K], [Kᵀ, 0]] "
                             "with K diagonal after a permutation); the staggered discretisation implements only that "
                             "form (a general P1 of balanced signature needs a congruence first)")
        partner = np.argmax(nz, axis=1)
        if nodes is None:
            node_set = {max(i, int(partner[i])) for i in range(n)}
        else:
            try:
                node_set = {int(i) for i in nodes}
            except (TypeError, ValueError):
                raise ValueError(f"nodes must be a sequence of variable indices, got {nodes!r}") from None
            if any(not 0 <= i < n for i in node_set):
                raise ValueError(f"nodes: indices must lie in 0..{n - 1}, got {sorted(node_set)}")
            bad = [i for i in range(n) if (i in node_set) == (int(partner[i]) in node_set)]
            if bad:
                raise ValueError(f"nodes must contain exactly one variable of each pair; variable {bad[0]} "
                                 f"({self.names[bad[0]]}) and its partner {int(partner[bad[0]])} are both in or both out")
        pairs = sorted((_Pair(int(partner[i]), i, float(P1[partner[i], i])) for i in node_set), key=lambda pr: pr.q)
        return pairs

    @property
    def cell_vars(self) -> list[int]:
        return [pr.q for pr in self.pairs]

    @property
    def node_vars(self) -> list[int]:
        return [pr.p for pr in self.pairs]

    def H_at(self, xi) -> np.ndarray:
        """H at the points ``xi`` as an array (m, n, n)."""
        xi = np.atleast_1d(np.asarray(xi, dtype=float))
        H = self.H
        if callable(H):
            try:
                out = np.asarray(H(xi), dtype=float)
            except Exception:
                out = None
            if out is None or out.shape != (xi.size, self.n, self.n):
                out = np.array([np.asarray(H(float(s)), dtype=float) for s in xi])
        else:
            out = np.broadcast_to(np.asarray(H, dtype=float), (xi.size, self.n, self.n))
        if out.shape != (xi.size, self.n, self.n):
            raise ValueError(f"H must give an ({self.n}, {self.n}) matrix at each ξ, got shape {out.shape[1:]}")
        return out

    def _check_H(self) -> None:
        xi = np.concatenate([np.linspace(0.0, self.length, 33), self.breakpoints])
        Hs = self.H_at(xi)
        if not np.all(np.isfinite(Hs)):
            raise ValueError("H must be finite on [0, length]")
        off = Hs - np.einsum("mii->mi", Hs)[:, :, None] * np.eye(self.n)
        if np.abs(off).max() > 1e-14 * np.abs(Hs).max():
            raise ValueError("H must be diagonal (in this version: the staggered scheme lumps the energy per "
                             "variable; a non-diagonal SPD H is not implemented)")
        d = np.einsum("mii->mi", Hs)
        if np.any(d <= 0):
            m, i = np.argwhere(d <= 0)[0]
            raise ValueError(f"H must be positive definite: H[{i}, {i}] = {d[m, i]:g} at ξ = {xi[m]:g} "
                             f"({self.names[i]})")

    def _check_P0(self) -> None:
        cls = np.zeros(self.n, dtype=int)
        cls[self.node_vars] = 1
        same = (cls[:, None] == cls[None, :]) & (np.abs(self.P0) > 0)
        if np.any(same):
            i, j = np.argwhere(same)[0]
            raise ValueError(f"P0: the coupling P0[{i}, {j}] between {self.names[i]} and {self.names[j]} (both "
                             f"{'node' if cls[i] else 'cell'} variables) is not implemented; P0 may couple cell and "
                             f"node variables only")

    def _pair_of(self, i: int, what: str) -> int:
        for a, pr in enumerate(self.pairs):
            if i in (pr.q, pr.p):
                return a
        raise ValueError(f"{what}: {i} is not a variable index in 0..{self.n - 1}")

    def _ports(self, spec, end: str) -> list:
        if spec is None:
            raise ValueError(f"{end} must give one port per pair ({self.k}): Effort, Flow, Relation or Capacitor")
        if isinstance(spec, (Effort, Flow, Relation, Capacitor, LinearPort)):
            spec = [spec]
        if isinstance(spec, Mapping):
            out = [None] * self.k
            for i, port in spec.items():
                a = self._pair_of(int(i), end)
                if out[a] is not None:
                    raise ValueError(f"{end}: two ports for the pair ({self.names[self.pairs[a].q]}, "
                                     f"{self.names[self.pairs[a].p]})")
                out[a] = port
        else:
            out = list(spec)
        if len(out) != self.k or any(p is None for p in out):
            raise ValueError(f"{end} must give exactly one port per pair: {self.k} pair(s) "
                             f"{[(self.names[p.q], self.names[p.p]) for p in self.pairs]}, got {len(out)} "
                             f"({sum(p is not None for p in out)} set)")
        for a, p in enumerate(out):
            if isinstance(p, LinearPort):
                out[a], gain = p.normalised(self.pairs[a].kappa, end)
                if gain != 1.0 and out[a].input:
                    self.input_gains[(end, a)] = gain
            elif not isinstance(p, (Effort, Flow, Relation, Capacitor)):
                raise ValueError(f"{end}[{a}] must be an Effort, Flow, Relation, Capacitor or LinearPort port, "
                                 f"got {type(p).__name__}")
        return out

    def _distributed(self, spec) -> dict[int, object]:
        if spec is None:
            return {}
        if not isinstance(spec, Mapping):
            raise ValueError("distributed must be a mapping {node variable index: law or callable ξ -> law}")
        out = {}
        for i, law in spec.items():
            i = int(i)
            if i not in self.node_vars:
                raise ValueError(f"distributed: variable {i} is not a node variable ({self.node_vars}); distributed "
                                 f"relations act on flows (velocities, currents)")
            for xi in (0.0, 0.5 * self.length, self.length):
                _law_at(law, xi)
            out[i] = law
        return out

    # -- admissibility --------------------------------------------------------------------------
    def W_B(self) -> np.ndarray:
        """The linear part of the boundary conditions as W_B = [W_f W_e] (n × 2n), columns
        (f at 0, f at ℓ | e at 0, e at ℓ) per pair, rows the conditions W_f f + W_e e = u: an Effort
        port gives the row e_i = ∓κ_i u (coefficient 1 on e_i), a Flow port f_i = u, a Relation or
        Capacitor its linearisation at a slope 0 of F (e_i + c F'(0)·f_i = 0, resp. the dynamic
        port's static limit e_i = 0 — a storage is lossless); masses are storage and do not enter."""
        k = self.k
        W = np.zeros((2 * k, 4 * k))
        for end, ports in enumerate((self.left, self.right)):
            for a, port in enumerate(ports):
                r, cf, ce = end * k + a, end * k + a, 2 * k + end * k + a
                if isinstance(port, Flow):
                    W[r, cf] = 1.0
                else:
                    W[r, ce] = 1.0
                    if isinstance(port, Relation):
                        slope = _slope0(port.law)
                        W[r, cf] = port.factor * slope
        return W

    def admissibility(self) -> dict:
        """{'ok', 'reasons', 'notes', 'boundary_form'}: the boundary form of :meth:`W_B` checked by
        :func:`check_boundary_form`; every port relation maximal monotone (monotone ScalarLaw;
        non-monotone laws noted); a mass at a flow input refused (no state there)."""
        reasons, notes = [], []
        rep = check_boundary_form(self.W_B())
        if not rep.ok:
            reasons.append(rep.reason)
        for end, ports in (("left", self.left), ("right", self.right)):
            for a, port in enumerate(ports):
                pr = self.pairs[a]
                tag = f"{end} port of ({self.names[pr.q]}, {self.names[pr.p]})"
                law = getattr(port, "law", None)
                if law is not None and not law.monotone:
                    notes.append(f"{tag}: {type(law).__name__} is not monotone (F + γI monotone, γ = {law.gamma:g}); "
                                 f"the step is uniquely solvable only for small enough dt (checked per step size)")
        return {"ok": not reasons, "reasons": reasons, "notes": notes, "boundary_form": rep}

    @property
    def inputs(self) -> list[tuple[str, int]]:
        """The control inputs in order: (end, pair index) for every Effort/Flow port with input=True."""
        out = []
        for end, ports in (("left", self.left), ("right", self.right)):
            for a, port in enumerate(ports):
                if isinstance(port, (Effort, Flow)) and port.input:
                    out.append((end, a))
        return out

    @property
    def m(self) -> int:
        return len(self.inputs)

    def distributed_law(self, var: int, xi: float) -> ScalarLaw | None:
        spec = self.distributed.get(var)
        return None if spec is None else _law_at(spec, float(xi))

    def __repr__(self) -> str:
        return (f"PortHamiltonianSystem(n={self.n}, length={self.length:g}, pairs="
                f"{[(self.names[p.q], self.names[p.p]) for p in self.pairs]}, m={self.m})")


def _slope0(law: ScalarLaw) -> float:
    """A slope of the graph of F at its point over 0 (for the linear part of W_B): the viscous
    part of Coulomb-type laws, the derivative of a smooth law, else 0 (a set-valued law's
    linear part is its lossless limit; its dissipativity is its monotonicity)."""
    v = getattr(law, "viscous", None)
    if v is not None and np.isscalar(v):
        return float(v)
    if getattr(law, "is_smooth", False):
        try:
            return float(law.derivative(0.0))
        except Exception:
            return 0.0
    return 0.0
