"""Figures of a :class:`~drill.result.SimulationResult` (no computation here: every function
only draws arrays the result already holds and returns a matplotlib ``Figure``)."""
from __future__ import annotations

import numpy as np


__all__ = ["plot_outputs", "plot_energy", "plot_field", "plot_closed_loop", "decimate", "agg_figure"]


def _figure(nrows: int = 1, ncols: int = 1, **kw):
    import matplotlib.pyplot as plt  # lazy: importing drill does not import matplotlib

    return plt.subplots(nrows, ncols, **kw)


def agg_figure(figsize: tuple[float, float]):
    """A matplotlib ``Figure`` on an Agg canvas, outside pyplot's figure manager (for figures
    that are only saved: nothing to close, no GUI backend is resolved)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def decimate(t, *series, columns: int = 1000):
    """Min/max decimation for line plots: ``(t_d, *series_d)`` with at most 4 samples per pixel
    column, so that a line drawn at ``columns`` pixel columns looks the same as the full one.

    The samples are split into ``columns`` consecutive bins of equal index length; each bin keeps
    its first and last sample and the samples of its minimum and maximum (in time order), of every
    series, so peaks, steps and sticking plateaus stay exactly where they are.  Non-finite values
    are kept.  With ``len(t) <= 4 * columns`` the arrays are returned unchanged.  All series share
    the kept indices (the union over the series)."""
    t = np.asarray(t)
    ys = [np.asarray(y) for y in series]
    n = t.shape[0]
    if columns < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    if any(y.shape != t.shape for y in ys):
        raise ValueError("decimate: every series must have the shape of t")
    if n <= 4 * columns:
        return (t, *ys)
    edges = np.linspace(0, n, columns + 1).astype(np.intp)
    keep = np.zeros(n, bool)
    keep[edges[:-1]] = True
    keep[edges[1:] - 1] = True
    width = int(np.max(np.diff(edges)))
    starts = edges[:-1]
    lengths = np.diff(edges)
    # a padded (columns, width) view of each series; padding repeats the bin's last sample
    idx = starts[:, None] + np.minimum(np.arange(width)[None, :], lengths[:, None] - 1)
    for y in ys:
        b = y[idx]
        keep[starts + np.argmin(b, axis=1)] = True
        keep[starts + np.argmax(b, axis=1)] = True
        bad = ~np.isfinite(y)
        keep |= bad
    return (t[keep], *(y[keep] for y in ys))


#: the fields every figure of this module reads from a :class:`~drill.result.SimulationResult`
_FIELDS = ("t", "y", "z", "u", "params")


def _check(result) -> "SimulationResult":
    """``result`` itself when it carries a run's record (the fields of :data:`_FIELDS`); checked
    by its fields, so that :mod:`drill.result` can draw through this module without a circle."""
    if not all(hasattr(result, f) for f in _FIELDS) or not callable(getattr(result, "to_pandas", None)):
        raise ValueError(f"result must be a SimulationResult, got {type(result).__name__}")
    return result


def plot_outputs(result: SimulationResult, *, show_sticking: bool = True, title: str | None = None):
    """Bit velocity y, top velocity z (top axes) and top torque u (bottom axes) against t;
    sticking intervals of the bit shaded."""
    r = _check(result)
    fig, (ax1, ax2) = _figure(2, 1, sharex=True, figsize=(8, 5.5), constrained_layout=True)
    ax1.plot(r.t, r.y, label="y = φ_t(ℓ, t) (bit)")
    ax1.plot(r.t, r.z, label="z = φ_t(0, t) (top)", alpha=0.8)
    if show_sticking:
        for k, (a, b) in enumerate(r.sticking_intervals):
            ax1.axvspan(a, max(b, a + 1e-12), color="0.85", zorder=0, label="bit sticks" if k == 0 else None)
    ax1.set_ylabel("angular velocity")
    ax1.legend(loc="best")
    ax2.plot(r.t, r.u, color="C3", label="u = G φ_ξ(0, t)")
    ax2.set_xlabel("t")
    ax2.set_ylabel("top torque")
    ax2.legend(loc="best")
    if title:
        ax1.set_title(title)
    return fig


def plot_energy(result: SimulationResult, *, title: str | None = None):
    """The discrete energy balance: stored − stored(0), supplied, friction and numerical
    dissipation (cumulative), and the balance residual."""
    r = _check(result)
    if r.energy is None:
        raise ValueError("result has no energy balance")
    e = r.energy
    fig, ax = _figure(figsize=(8, 4.5), constrained_layout=True)
    ax.plot(r.t, e.stored - e.stored[0], label="stored − stored(0)")
    ax.plot(r.t, e.supplied, label="supplied at the top")
    ax.plot(r.t, e.dissipated_friction, label="dissipated by friction")
    ax.plot(r.t, e.numerical_dissipation, label="numerical dissipation")
    ax.set_xlabel("t")
    ax.set_ylabel("energy")
    ax.legend(loc="best")
    ax.set_title(title or f"energy balance (max residual {np.max(np.abs(e.residual())):.1e})")
    return fig


def plot_field(result: SimulationResult, which: str = "velocity", *, title: str | None = None):
    """Space-time plot of the stored field ``which`` ("velocity" at the nodes incl. the bit, or
    "tau" the strain at the cells); needs ``simulate(..., store_fields=...)``."""
    r = _check(result)
    if r.fields is None:
        raise ValueError("result has no fields; simulate with store_fields=True, a stride or times")
    if which not in ("velocity", "tau"):
        raise ValueError(f"which must be 'velocity' or 'tau', got {which!r}")
    f = r.fields
    xi = f["xi_nodes"] if which == "velocity" else f["xi_cells"]
    data = f[which]
    fig, ax = _figure(figsize=(8, 4.5), constrained_layout=True)
    if data.shape[0] >= 2:
        m = ax.pcolormesh(f["times"], xi, data.T, shading="nearest", cmap="RdBu_r")
        fig.colorbar(m, ax=ax, label="φ_t" if which == "velocity" else "τ = φ_ξ")
        ax.set_xlabel("t")
        ax.set_ylabel("ξ")
    else:
        ax.plot(xi, data[0])
        ax.set_xlabel("ξ")
        ax.set_ylabel(which)
    ax.set_title(title or f"{which} field")
    return fig


def plot_closed_loop(result: SimulationResult, *, title: str | None = None):
    """Closed-loop signals of (FC): w and the funnel ±ψ, the error e, and the input parts v, I."""
    r = _check(result)
    if not r.closed_loop:
        raise ValueError("result is not a closed-loop result (no e, w, psi)")
    fig, axs = _figure(3, 1, sharex=True, figsize=(8, 7), constrained_layout=True)
    if r.psi is not None and r.w is not None:
        axs[0].fill_between(r.t, -r.psi, r.psi, color="0.9", label="funnel ±ψ")
        axs[0].plot(r.t, r.w, label="w")
    axs[0].legend(loc="best")
    axs[1].plot(r.t, r.e, label="e")
    axs[1].axhline(1.0, color="k", lw=0.5)
    axs[1].axhline(-1.0, color="k", lw=0.5)
    axs[1].legend(loc="best")
    if r.v is not None:
        axs[2].plot(r.t, r.v, label="v")
    if r.I is not None:
        axs[2].plot(r.t, r.I, label="I")
    axs[2].plot(r.t, r.u, label="u", alpha=0.7)
    axs[2].set_xlabel("t")
    axs[2].legend(loc="best")
    if title:
        axs[0].set_title(title)
    return fig
