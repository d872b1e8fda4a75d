"""Figures of :mod:`monotone.phs` runs (plotting separate from computing: every function takes a
finished :class:`~monotone.phs.PHSTrajectory` or arrays and returns the matplotlib Figure)."""
from __future__ import annotations

import numpy as np

__all__ = ["plot_fields", "plot_energy", "plot_convergence"]


def plot_fields(tr, *, times=None, pair: int = 0, title: str = ""):
    """Effort (cells) and flow (nodes) of ``pair`` along ξ at a few ``times`` (default 5)."""
    import matplotlib.pyplot as plt

    d = tr.disc
    idx = np.linspace(0, tr.times.size - 1, 5).astype(int) if times is None else [tr.index(t) for t in times]
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    for k in idx:
        ax[0].plot(d.xi_cells, tr.efforts(k)[:, pair], label=f"t = {tr.times[k]:.3g}")
        ax[1].plot(d.xi, tr.flows(k)[:, pair])
    names = d.system.names
    ax[0].set(xlabel="ξ", ylabel=f"effort (co-energy of {names[d.system.pairs[pair].q]})", title=title)
    ax[1].set(xlabel="ξ", ylabel=f"flow (co-energy of {names[d.system.pairs[pair].p]})")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_energy(tr, *, title: str = "energy balance"):
    """Stored energy, cumulative supplied, dissipated by the relations and numerical dissipation,
    and the relative residual of the discrete balance per step."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    t1 = tr.times[1:]
    ax[0].plot(tr.times, tr.energy, label="stored E")
    ax[0].plot(t1, np.cumsum(tr.supplied), label="supplied")
    ax[0].plot(t1, np.cumsum(tr.dissipated), label="dissipated by the relations")
    ax[0].plot(t1, np.cumsum(tr.numerical), label="numerical (θ − ½)‖Δx‖²")
    ax[0].set(xlabel="t", ylabel="energy", title=title)
    ax[0].legend(fontsize=8)
    ax[1].semilogy(t1, np.maximum(tr.balance_residual, 1e-18), ".", ms=2)
    ax[1].set(xlabel="t", ylabel="relative residual of (EB)", title="per step")
    fig.tight_layout()
    return fig


def plot_convergence(h, errors: dict, *, xlabel: str = "h", title: str = "convergence"):
    """log-log errors against the mesh for each labelled series, with O(h) and O(h²) guides."""
    import matplotlib.pyplot as plt

    h = np.asarray(h, float)
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    for lab, e in errors.items():
        ax.loglog(h, e, "o-", label=lab)
    e0 = min(np.asarray(e, float)[-1] for e in errors.values())
    ax.loglog(h, e0 * h / h[-1], "k:", lw=0.8, label="O(h)")
    ax.loglog(h, e0 * (h / h[-1]) ** 2, "k--", lw=0.8, label="O(h²)")
    ax.set(xlabel=xlabel, ylabel="error", title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
