r"""Structure-preserving staggered discretisation of a :class:`PortHamiltonianSystem` (issue 27).

Generalises the drill string's staggered grid (3.4) to n = 2k variables in k pairs.
Nodes 0 = ξ_0 < … < ξ_N = ℓ (interfaces aligned with the breakpoints of H), cells c = 0..N−1.

* cell variables of pair a: efforts e_{c,a} = σ_a on the cells, with the compliance
  C_{c,a} = ∫_cell H_{qq}⁻¹ (exact compliance of the cell; the drill's harmonic-mean modulus);
* node variables of pair a: flows v_{j,a} = f_a at the nodes, with the lumped mass
  M_{j,a} = ∫_{dual cell} H_{pp}⁻¹ (dual cells [ξ_j − Δξ_{j−1}/2, ξ_j + Δξ_j/2] ∩ [0, ℓ]) plus a port's
  lumped mass at an end node;
* lumped effort storages (:class:`Capacitor`) as extra effort entries beside the end cells.

The nodes, the dual cells and the quadratures over them are :mod:`monotone.evolution.staggered`.

Semi-discrete system, in co-energy variables e (efforts: cells and capacitors) and v (flows: nodes):

    C ė = G v + g_Q u,        M v̇ = −Gᵀ e + g_P u − W F(v)                       (S)

with G the discrete κ∂ξ plus the P₀ coupling (cell c ↔ nodes c, c+1:
G_{(c,a),(c+1,b)} = κ_a δ_ab + ½Δξ_c P₀[q_a, p_b], G_{(c,a),(c,b)} = −κ_a δ_ab + ½Δξ_c P₀[q_a, p_b];
a capacitor z at an end: G_{z, end node} = 1), the inputs g (Effort ports in the node rows,
Flow ports, whose node is then not a state, through the column of G they remove) and the
relations W F (port relations c F at end nodes, distributed relations Δ_j F(ξ_j, ·) at the
nodes; relations on capacitors act in the e rows instead).  The energy ½eᵀCe + ½vᵀMv obeys

    d/dt(½eᵀCe + ½vᵀMv) = uᵀ(g_Qᵀe + g_Pᵀv) − vᵀW F(v)                               (P)

exactly (eᵀGv − vᵀGᵀe = 0: summation by parts), the discrete power balance.  The relations act
on one class only ("kept" by the step, :mod:`monotone.phs.scheme`); relations on both classes
are refused (not implemented).

At an end node that carries a port relation the distributed relation of its half dual cell is
omitted (one law per entry; as the drill string's grid, whose bit node has no F_d): an O(Δξ)
quadrature error in the dissipation, not in the structure.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from monotone.evolution import BoundaryControlSystem
from monotone.evolution.staggered import aligned_nodes, cell_integrals, dual_cell_integrals, dual_lengths
from monotone.numbers import integer
from monotone.laws import Zero
from monotone.operators import Linear
from monotone.laws import Nemytskii
from monotone.operators import Space

from .description import Capacitor, Effort, Flow, PortHamiltonianSystem, Relation

__all__ = ["StaggeredPHS"]

class StaggeredPHS:
    """The staggered discretisation (S) of a :class:`PortHamiltonianSystem` with ``cells`` cells.

    Attributes (co-energy entries; Q = efforts, P = flows):
    ``xi`` nodes, ``dxi`` cell lengths, ``dual`` dual-cell lengths (N + 1);
    ``A_Q`` (compliances, capacitances), ``A_P`` (masses), ``G`` (nQ × nP CSR), ``g_Q``, ``g_P``
    (input columns), ``kept`` ("P" or "Q": the class carrying the relations), ``laws`` / ``W``
    (one law and weight per entry of the kept class; Zero and 1 where none), ``q_index[c, a]``,
    ``p_index[j, a]`` (−1 for prescribed flows), ``cap_index[(end, a)]``.
    """

    def __init__(self, system: PortHamiltonianSystem, cells: int, *, end_distributed: bool = True):
        if not isinstance(system, PortHamiltonianSystem):
            raise ValueError(f"system must be a PortHamiltonianSystem, got {type(system).__name__}")
        N = integer("cells", cells, cond=">= 1")
        self.system, self.N, self.k = system, N, system.k
        self.end_distributed = bool(end_distributed)
        xi = aligned_nodes(system.breakpoints, N, "the breakpoints of H")
        self.xi = xi
        self.dxi = np.diff(xi)
        self.xi_cells = 0.5 * (xi[1:] + xi[:-1])
        self.dual = dual_lengths(xi)
        self._build()

    # -- construction ---------------------------------------------------------------------------
    def _build(self) -> None:
        S, N, k = self.system, self.N, self.k
        a_, b_ = self.xi[:-1], self.xi[1:]
        ends = {"left": S.left, "right": S.right}
        # the effort entries: left capacitors, cells c-major, right capacitors
        q_index = np.empty((N, k), dtype=int)
        A_Q, self.cap_index = [], {}
        for a, port in enumerate(S.left):
            if isinstance(port, Capacitor):
                self.cap_index[("left", a)] = len(A_Q)
                A_Q.append(port.capacitance)
        comp = np.array([cell_integrals(lambda x, q=pr.q: 1.0 / S.H_at(x)[:, q, q], a_, b_)
                         for pr in S.pairs]).T                         # (N, k): ∫_cell H_qq⁻¹
        for c in range(N):
            for a in range(k):
                q_index[c, a] = len(A_Q)
                A_Q.append(comp[c, a])
        for a, port in enumerate(S.right):
            if isinstance(port, Capacitor):
                self.cap_index[("right", a)] = len(A_Q)
                A_Q.append(port.capacitance)
        # the flow entries: nodes j-major, prescribed flows (Flow ports) removed
        mass = np.array([dual_cell_integrals(lambda x, p=pr.p: 1.0 / S.H_at(x)[:, p, p], self.xi)
                         for pr in S.pairs]).T                         # (N + 1, k): ∫_dual H_pp⁻¹
        self.node_mass = mass.copy()                                   # without lumped masses
        p_index = -np.ones((N + 1, k), dtype=int)
        A_P = []
        prescribed = {}                                                # (j, a) -> Flow port
        for j in range(N + 1):
            for a in range(k):
                end = "left" if j == 0 else ("right" if j == N else None)
                port = ends[end][a] if end else None
                if isinstance(port, Flow):
                    prescribed[(j, a)] = port
                    continue
                m = mass[j, a] + (getattr(port, "mass", 0.0) if port is not None else 0.0)
                p_index[j, a] = len(A_P)
                A_P.append(m)
        self.q_index, self.p_index = q_index, p_index
        self.A_Q, self.A_P = np.array(A_Q), np.array(A_P)
        nQ, nP = self.A_Q.size, self.A_P.size
        self.nQ, self.nP = nQ, nP
        # G on all nodes (prescribed ones included), then split
        rows, cols, vals = [], [], []
        full_col = lambda j, a: j * k + a
        P0 = S.P0
        for c in range(N):
            for a, pr in enumerate(S.pairs):
                r = q_index[c, a]
                rows += [r, r]
                cols += [full_col(c + 1, a), full_col(c, a)]
                vals += [pr.kappa, -pr.kappa]
                for b, pb in enumerate(S.pairs):
                    w = P0[pr.q, pb.p]
                    if w != 0.0:
                        rows += [r, r]
                        cols += [full_col(c, b), full_col(c + 1, b)]
                        vals += [0.5 * self.dxi[c] * w] * 2
        for (end, a), zi in self.cap_index.items():
            rows.append(zi)
            cols.append(full_col(0 if end == "left" else N, a))
            vals.append(1.0)
        Gfull = sp.csr_matrix((vals, (rows, cols)), shape=(nQ, (N + 1) * k))
        keep = p_index.ravel() >= 0
        order = np.argsort(p_index.ravel()[keep])
        free_cols = np.flatnonzero(keep)[order]
        self.G = Gfull[:, free_cols].tocsr()
        # inputs
        self.inputs = S.inputs
        m = len(self.inputs)
        gQ, gP = np.zeros((nQ, m)), np.zeros((nP, m))
        self._flow_inputs = {}
        for col, (end, a) in enumerate(self.inputs):
            port = ends[end][a]
            kappa = S.pairs[a].kappa
            gain = S.input_gains.get((end, a), 1.0)
            j = 0 if end == "left" else N
            if isinstance(port, Effort):
                gP[p_index[j, a], col] = (-kappa if end == "left" else kappa) * gain
            else:
                gQ[:, col] = gain * Gfull[:, full_col(j, a)].toarray().ravel()
                self._flow_inputs[col] = (j, a, gain)
        self._Gfull, self._full_col = Gfull, full_col
        self.g_Q, self.g_P = gQ, gP
        # relations
        lawsP, WP = [None] * nP, np.ones(nP)
        for end in ("left", "right"):
            j = 0 if end == "left" else N
            for a, port in enumerate(ends[end]):
                if isinstance(port, Relation):
                    lawsP[p_index[j, a]], WP[p_index[j, a]] = port.law, port.factor
        for var, _spec in S.distributed.items():
            a = S.node_vars.index(var)
            for j in range(N + 1):
                i = p_index[j, a]
                if i < 0 or lawsP[i] is not None or (not self.end_distributed and j in (0, N)):
                    continue
                law = S.distributed_law(var, self.xi[j])
                if law is not None and law.size is not None:
                    # a law with array parameters: one value per node of this grid (batch_laws
                    # makes the entries one group again)
                    if law.size != N + 1:
                        raise ValueError(f"distributed: a law with array parameters ({type(law).__name__}, "
                                         f"{law.size} entries) needs one entry per node, N + 1 = {N + 1}")
                    law = law.entry(j)
                if law is not None:
                    lawsP[i], WP[i] = law, self.dual[j]
        lawsQ, WQ = [None] * nQ, np.ones(nQ)
        for (end, a), zi in self.cap_index.items():
            port = ends[end][a]
            if port.law is not None:
                lawsQ[zi], WQ[zi] = port.law, port.factor
        hasP, hasQ = any(l is not None for l in lawsP), any(l is not None for l in lawsQ)
        if hasP and hasQ:
            raise ValueError("relations on both flows (dampers, valves, distributed friction) and lumped efforts "
                             "(capacitor laws) are not implemented: the step eliminates one class and keeps the other")
        self.kept = "Q" if hasQ else "P"
        laws, W = (lawsQ, WQ) if hasQ else (lawsP, WP)
        self.has_relations = hasP or hasQ
        zero = Zero()
        self.laws = [zero if l is None else l for l in laws]
        self.relation_mask = np.array([l is not None for l in laws])
        self.W = W

    # -- sizes and conversions -----------------------------------------------------------------
    @property
    def dim(self) -> int:
        return self.nQ + self.nP

    def split(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = np.asarray(y, float)
        return y[:self.nQ], y[self.nQ:]

    def energy(self, y: np.ndarray) -> float:
        """½ eᵀ C e + ½ vᵀ M v of a co-energy state y = (e, v)."""
        e, v = self.split(y)
        return 0.5 * float(np.dot(self.A_Q * e, e) + np.dot(self.A_P * v, v))

    def state(self, effort=None, flow=None, capacitors: dict | None = None) -> np.ndarray:
        """A co-energy state from callables (or arrays) of ξ: ``effort(ξ)`` -> (k,) per cell midpoint
        (or an (N, k) array), ``flow(ξ)`` -> (k,) per node (or (N + 1, k)); prescribed flows skipped;
        ``capacitors`` {(end, pair): z}."""
        N, k = self.N, self.k
        y = np.zeros(self.dim)
        if effort is not None:
            E = (np.array([np.broadcast_to(np.asarray(effort(x), float), (k,)) for x in self.xi_cells])
                 if callable(effort) else np.asarray(effort, float).reshape(N, k))
            y[self.q_index.ravel()] = E.ravel()
        if flow is not None:
            V = np.asarray(flow, float).reshape(N + 1, k) if not callable(flow) \
                else np.array([np.broadcast_to(np.asarray(flow(x), float), (k,)) for x in self.xi])
            mask = self.p_index >= 0
            y[self.nQ + self.p_index[mask]] = V[mask]
        for key, z in (capacitors or {}).items():
            y[self.cap_index[key]] = float(z)
        return y

    def efforts(self, y: np.ndarray) -> np.ndarray:
        """The cell efforts as an (N, k) array."""
        return np.asarray(y, float)[self.q_index]

    def flows(self, y: np.ndarray, u=None) -> np.ndarray:
        """The node flows as an (N + 1, k) array (prescribed flows from the input ``u``, else NaN)."""
        y = np.asarray(y, float)
        out = np.full((self.N + 1, self.k), np.nan)
        mask = self.p_index >= 0
        out[mask] = y[self.nQ + self.p_index[mask]]
        if u is not None:
            u = np.atleast_1d(np.asarray(u, float))
            for col, (j, a, gain) in self._flow_inputs.items():
                out[j, a] = gain * u[col]
        for (j, a) in zip(*np.nonzero(~mask)):
            if np.isnan(out[j, a]):
                port = (self.system.left if j == 0 else self.system.right)[a]
                if not port.input:
                    out[j, a] = 0.0
        return out

    # -- the boundary control system (paper §2.2) ------------------------------------------------
    def boundary_control_system(self) -> BoundaryControlSystem:
        """(S) as a :class:`monotone.BoundaryControlSystem` 𝔄(x, s) = Dx + Es + B(x), 𝔭(x, s) = s.

        State x = A y / W (A = (C, M), W the relation weights, 1 where none) in the space with the
        weights W²/A (so ½‖x‖² is the energy), D = −W⁻¹ J diag(W/A), J = [[0, G], [−Gᵀ, 0]]
        (skew-adjoint: diag(W²/A) D = −diag(W/A) J diag(W/A) is antisymmetric), E = −W⁻¹ g,
        B = Nemytskii(laws, scale W/A) (x ↦ F(y)).  Lifts (Lemma 2.8): an Effort input of pair a —
        the constant effort σ_a = 1 on the cells; a Flow input — the constant flow f_a = 1 on the
        free nodes of pair a that carry no relation; neither touches a relation entry, so
        B(x + P u) = B(x) (2.5)."""
        A = np.concatenate([self.A_Q, self.A_P])
        Wfull = np.ones(self.dim)
        lawsfull = [Zero()] * self.dim
        off = 0 if self.kept == "Q" else self.nQ
        nK = self.nQ if self.kept == "Q" else self.nP
        Wfull[off:off + nK] = self.W
        lawsfull[off:off + nK] = self.laws
        J = sp.bmat([[None, self.G], [-self.G.T, None]], format="csr")
        s = Wfull / A
        D = (-sp.diags(1.0 / Wfull) @ J @ sp.diags(s)).tocsr()
        X = Space(Wfull ** 2 / A, name="X_h")
        g = np.vstack([self.g_Q, self.g_P])
        E = -g / Wfull[:, None]
        B = Nemytskii(X, lawsfull, scale=s, name="B_h") if self.has_relations else None
        P = np.zeros((self.dim, max(self.m, 1)))[:, :self.m]
        rel = np.zeros(self.dim, dtype=bool)
        rel[off:off + nK] = self.relation_mask
        for col, (end, a) in enumerate(self.inputs):
            port = (self.system.left if end == "left" else self.system.right)[a]
            y = np.zeros(self.dim)
            if isinstance(port, Effort):
                y[self.q_index[:, a]] = 1.0
            else:
                idx = self.nQ + self.p_index[:, a][self.p_index[:, a] >= 0]
                y[idx] = 1.0
            y[rel] = 0.0
            P[:, col] = A * y / Wfull
        self._bcs_scale = A / Wfull
        return BoundaryControlSystem(X, Linear(X, D, name="D_h"), E, B, lifts=P)

    def to_bcs_state(self, y: np.ndarray) -> np.ndarray:
        """x = A y / W (the state of :meth:`boundary_control_system`)."""
        if not hasattr(self, "_bcs_scale"):
            self.boundary_control_system()
        return self._bcs_scale * np.asarray(y, float)

    def from_bcs_state(self, x: np.ndarray) -> np.ndarray:
        if not hasattr(self, "_bcs_scale"):
            self.boundary_control_system()
        return np.asarray(x, float) / self._bcs_scale

    @property
    def m(self) -> int:
        return len(self.inputs)

    def __repr__(self) -> str:
        return f"StaggeredPHS(N={self.N}, k={self.k}, nQ={self.nQ}, nP={self.nP}, kept={self.kept!r}, m={self.m})"
