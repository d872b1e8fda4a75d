r"""Piecewise-linear laws as tables: the one representation that the exact chain method
(:mod:`monotone.solvers.banded.chain`) and the compiled forward-backward passes (:mod:`monotone.solvers.banded.kernels`) of
:class:`monotone.solvers.banded.BandedInclusion` read (issue 13).

A maximal monotone piecewise-linear graph F with full domain (Coulomb with or without viscous
part, relays, dead zones, saturations: the laws whose ``pieces()`` describe them) is stored by its
kinks u_0 < ... < u_{K−1}, the interval [f_lo_k, f_hi_k] of F at each kink (a vertical piece, e.g.
Coulomb's sticking, where f_lo < f_hi) and the slopes q_0, ..., q_K of F left of u_0, between the
kinks and right of u_{K−1} (:func:`law_table`).  Its resolvent J_{μF} = (I + μF)⁻¹ is then flat,
= u_k, on [zlo_k, zhi_k] = u_k + μ[f_lo_k, f_hi_k] and affine with slope 1/(1 + μq_k) between
(:func:`resolvent_tables`); the chain method works on the graph itself (:func:`node_tables`).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["law_table", "law_tables", "entry_tables", "EntryTables", "node_tables", "resolvent_tables", "entry_resolvent_tables",
           "quantise_slopes"]


def law_table(law) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The piecewise-linear graph of a law with full domain from its ``pieces()`` hook, as
    (u (kinks, sorted), f_lo, f_hi (the values at the kinks), q (slopes: left of u_0, between the
    kinks, right of the last; len(u) + 1)); None when the law has no such description (smooth or
    barrier laws, bounded domains, non-monotone laws)."""
    if not getattr(law, "monotone", True) or float(getattr(law, "gamma", 0.0) or 0.0) > 0:
        return None
    # the table replaces the law's resolvent: only where the class that describes the pieces also
    # owns the resolvent and the bounds (a subclass overriding one of them is asked itself)
    mro = type(law).__mro__
    owner = lambda name: next((k for k in mro if name in k.__dict__), None)
    P = owner("pieces")
    for name in ("_resolvent", "resolvent_batch", "resolve", "resolvent", "_bounds", "resolvent_slope"):
        o = owner(name)
        if o is not None and o is not P and issubclass(o, P):
            return None
    try:
        pieces = law.pieces()
    except Exception:
        return None
    if not pieces:
        return None
    kinks: dict[float, list[float]] = {}
    lin = []
    for kind, p, q, lo, hi in pieces:
        if kind == 0:
            lin.append((float(lo), float(hi), float(p), float(q)))
            for u in (lo, hi):
                if math.isfinite(u):
                    kinks.setdefault(float(u), []).append(p + q * u)
        elif kind == 1:
            if not (math.isfinite(lo) and math.isfinite(hi)):
                return None                       # a vertical ray: bounded domain
            kinks.setdefault(float(p), []).extend([float(lo), float(hi)])
        else:
            return None
    lin.sort()
    if not lin or lin[0][0] != -math.inf or lin[-1][1] != math.inf:
        return None
    if not kinks:                                 # one line: a reference kink at 0
        _, _, p, q = lin[0]
        return np.zeros(1), np.array([p]), np.array([p]), np.array([q, q])
    u = np.array(sorted(kinks))
    flo = np.array([min(kinks[k]) for k in u])
    fhi = np.array([max(kinks[k]) for k in u])
    q = np.empty(u.size + 1)
    mids = np.concatenate([[u[0] - 1.0], 0.5 * (u[:-1] + u[1:]), [u[-1] + 1.0]])
    for k, m in enumerate(mids):
        cover = [pq for (lo, hi, p, pq) in lin if lo <= m <= hi]
        if not cover:
            return None
        q[k] = cover[0]
    if np.any(q < 0) or np.any(fhi < flo) or np.any(flo[1:] < fhi[:-1]):
        return None
    return u, flo, fhi, q


class EntryTables(tuple):
    """One table of K kinks per entry, stacked: (u, f_lo, f_hi) of shape (m, K), q of shape
    (m, K + 1) (a law with array parameters whose class gives ``tables()``)."""


def entry_tables(law):
    """The :func:`law_table` of each entry of a law with array parameters: :class:`EntryTables`
    from the class's vectorised ``tables()`` hook (the same tables, e.g. Coulomb's), else a list
    of one table per entry; None if an entry has no table."""
    first = law_table(law.entry(0))
    if first is None:
        return None
    mro = type(law).__mro__
    owner = lambda name: next((k for k in mro if name in k.__dict__), None)
    if owner("tables") is not None and owner("tables") is owner("pieces"):
        return EntryTables(law.tables())
    memo: dict = {}
    out = []
    names = type(law)._params
    n = law.size
    vals = [np.broadcast_to(getattr(law, p), (n,)) for p in names]
    for i in range(n):
        key = tuple(float(v[i]) for v in vals)
        t = memo.get(key, False)
        if t is False:
            t = memo[key] = law_table(law.entry(i))
        if t is None:
            return None
        out.append(t)
    return out


def law_tables(groups) -> list | None:
    """The :func:`law_table` of each group (law, indices) of :func:`monotone.laws.batch_laws`:
    one table for a law with numbers as parameters, a list of one table per entry for a law with
    array parameters; None if some law has no table."""
    tables = []
    for law, idx in groups:
        t = law_table(law) if law.size is None else entry_tables(law)
        if t is None:
            return None
        tables.append(t)
    return tables


def _cat(parts, i):
    return np.ascontiguousarray(np.concatenate([p[i] for p in parts]), dtype=float)


def node_tables(groups, tables, n: int):
    """The tables as :func:`monotone.solvers.banded.chain.chain_solve` takes them: (node → table, offsets, kinks,
    values f_lo, f_hi, slopes) and a point f⁰_j of F_j(0) per entry (for the comparison box);
    ``groups`` and ``tables`` as :func:`law_tables` takes and gives them."""
    tabs, node = [], np.empty(n, np.int64)
    f0 = np.empty(n)
    for (law, idx), t in zip(groups, tables):
        idx = np.asarray(idx)
        if isinstance(t, EntryTables):
            t = [tuple(a[i] for a in t) for i in range(idx.size)]
        if isinstance(t, list):          # one table per entry
            node[idx] = len(tabs) + np.arange(idx.size)
            tabs.extend(t)
        else:
            node[idx] = len(tabs)
            tabs.append(t)
        lo, hi = law.bounds(np.zeros(idx.size))
        f0[idx] = np.minimum(np.maximum(0.0, lo), hi)
    off = np.zeros(len(tabs) + 1, np.int64)
    for k, t in enumerate(tabs):
        off[k + 1] = off[k] + t[0].size
    return node, off, _cat(tabs, 0), _cat(tabs, 1), _cat(tabs, 2), _cat(tabs, 3), f0


def resolvent_tables(runs, tables, n: int):
    """The tables of :func:`monotone.solvers.banded.kernels.pwl_eval` for the entries in contiguous ``runs``
    (lo, hi, table, μ, first), sorted and covering 0..n−1 (``table`` an index into ``tables``;
    ``first`` the position of entry lo in that table's list when it has one table per entry):
    (cuts, offsets of the kinks, kinks u_k, flat parts zlo_k, zhi_k, slopes a = 1/(1 + μq), the
    slopes as :func:`quantise_slopes` gives them, offsets of the slopes, kinks per entry (0: one
    table for the run)).  A run of one-table-per-entry laws is split where the number of kinks
    changes.  None if the runs do not cover 0..n−1 exactly once."""
    cut, parts, kn = [0], [], []
    for lo, hi, key, mu, first in sorted(runs, key=lambda r: r[0]):
        if lo != cut[-1]:
            return None
        t = tables[key]
        if isinstance(t, EntryTables):       # stacked: vectorised
            u, flo, fhi, q = (a[first:first + hi - lo] for a in t)
            a = 1.0 / (1.0 + mu * q)
            parts.append((u.ravel(), (u + mu * flo).ravel(), (u + mu * fhi).ravel(), a.ravel(),
                          quantise_slopes(a).ravel()))
            kn.append(u.shape[1])
            cut.append(hi)
            continue
        if not isinstance(t, list):
            cut.append(hi)
            kn.append(0)
            parts.append(_resolvent_part(t, mu))
            continue
        ents = t[first:first + hi - lo]
        j = 0
        while j < len(ents):                 # runs of entries with the same number of kinks
            K = ents[j][0].size
            k = j
            while k < len(ents) and ents[k][0].size == K:
                k += 1
            pp = [_resolvent_part(e, mu) for e in ents[j:k]]
            parts.append(tuple(np.concatenate([q[i] for q in pp]) for i in range(5)))
            kn.append(K)
            cut.append(lo + k)
            j = k
    if cut[-1] != n:
        return None
    off = np.zeros(len(parts) + 1, np.int64)
    aoff = np.zeros(len(parts) + 1, np.int64)
    for k, pt in enumerate(parts):
        off[k + 1] = off[k] + pt[0].size
        aoff[k + 1] = aoff[k] + pt[3].size
    return (np.asarray(cut, np.int64), off, _cat(parts, 0), _cat(parts, 1), _cat(parts, 2), _cat(parts, 3),
            _cat(parts, 4), aoff, np.asarray(kn, np.int64))


def entry_resolvent_tables(groups, tables, mu: np.ndarray, n: int):
    """The tables of :func:`monotone.solvers.banded.kernels.pwl_eval` with one table per entry, each
    at the entry's own μ_i (``mu``, length n): one run over 0..n−1 however the entries' laws and μ
    are interleaved (where :func:`resolvent_tables` would need more runs than it pays for).
    ``groups`` and ``tables`` as :func:`law_tables` takes and gives them, covering 0..n−1.  Entries
    with fewer kinks than the most are padded with kinks on their last piece (u_last + 1, + 2, ...:
    points of the graph, so J is unchanged).  The same tuple as :func:`resolvent_tables`."""
    per = []
    for (law, idx), t in zip(groups, tables):
        idx = np.asarray(idx)
        if isinstance(t, EntryTables):
            per.append((idx,) + tuple(np.asarray(a, float) for a in t))
        elif isinstance(t, list):
            if len({e[0].size for e in t}) != 1:
                for i, e in zip(idx, t):
                    per.append((np.array([i]),) + tuple(np.asarray(a, float)[None, :] for a in e))
            else:
                per.append((idx,) + tuple(np.stack([np.asarray(e[k], float) for e in t]) for k in range(4)))
        else:
            per.append((idx,) + tuple(np.broadcast_to(np.asarray(a, float), (idx.size, np.size(a))) for a in t))
    K = max(p[1].shape[1] for p in per)
    U, FLO, FHI, Q = np.empty((n, K)), np.empty((n, K)), np.empty((n, K)), np.empty((n, K + 1))
    seen = np.zeros(n, bool)
    for idx, u, flo, fhi, q in per:
        k = u.shape[1]
        U[idx, :k], FLO[idx, :k], FHI[idx, :k], Q[idx, :k + 1] = u, flo, fhi, q
        if k < K:                                        # pad along the last piece
            step = np.arange(1, K - k + 1, dtype=float)
            U[idx, k:] = u[:, -1:] + step
            FLO[idx, k:] = fhi[:, -1:] + q[:, -1:] * step
            FHI[idx, k:] = FLO[idx, k:]
            Q[idx, k + 1:] = q[:, -1:]
        seen[idx] = True
    if not seen.all():
        return None
    m = np.asarray(mu, float)[:, None]
    a = 1.0 / (1.0 + m * Q)
    return (np.array([0, n], np.int64), np.array([0, n * K], np.int64), np.ascontiguousarray(U.ravel()),
            np.ascontiguousarray((U + m * FLO).ravel()), np.ascontiguousarray((U + m * FHI).ravel()),
            np.ascontiguousarray(a.ravel()), np.ascontiguousarray(quantise_slopes(a).ravel()),
            np.array([0, n * (K + 1)], np.int64), np.array([K], np.int64))


def _resolvent_part(t, mu):
    u, flo, fhi, q = t
    a = 1.0 / (1.0 + mu * q)
    return u, u + mu * flo, u + mu * fhi, a, quantise_slopes(a)


def quantise_slopes(P):
    """Slopes in [0, 1] on the grid 2^-30: exact 0 / 1 / constant slopes of piecewise-linear laws
    survive a forward difference's rounding, so an unchanged active set reuses the factorisation."""
    return np.round(np.clip(P, 0.0, 1.0) * 1073741824.0) * (1.0 / 1073741824.0)
