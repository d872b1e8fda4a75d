"""Figures of the funnel closed loop (§5): plotting only, no computing.

Every function takes a closed-loop :class:`~drill.result.SimulationResult` (from
:func:`drill.control.closed_loop.simulate_closed_loop`) and an optional matplotlib ``ax``; it returns the
axes.  :func:`paper_figure` assembles the panels a reader of §5 expects; :func:`save_figures`
writes them as PNG files.  matplotlib is imported lazily (Agg backend when saving).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from drill._io import save_figure

__all__ = ["plot_tracking", "plot_funnel", "plot_funnel_log", "plot_input", "plot_integrator", "plot_error", "paper_figure",
           "save_figures"]


def _ax(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6, 3.5))
    return ax


def _yref(result):
    d = getattr(result, "diagnostics", None) or {}
    return d.get("yref")


def plot_tracking(result, ax=None):
    """Bit velocity y(t) against the reference y_ref(t)."""
    ax = _ax(ax)
    ax.plot(result.t, result.y, label="y(t) (bit)")
    yr = _yref(result)
    if yr is not None:
        ax.plot(result.t, yr, "k--", lw=1, label="y_ref(t)")
    ax.plot(result.t, result.z, lw=0.8, alpha=0.6, label="z(t) (top)")
    ax.set_xlabel("t")
    ax.set_ylabel("angular velocity")
    ax.set_title("tracking")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_funnel(result, ax=None):
    """Corrected error w(t) = y(t−ω) − y_ref(t−ω) + I(t) inside the funnel ±ψ(t−ω)."""
    ax = _ax(ax)
    ax.fill_between(result.t, -result.psi, result.psi, color="0.9", label="funnel ±ψ(t−ω)")
    ax.plot(result.t, result.psi, "k", lw=0.8)
    ax.plot(result.t, -result.psi, "k", lw=0.8)
    ax.plot(result.t, result.w, "C3", label="w(t)")
    top = float(min(np.max(result.psi), 3.0 * np.max(np.abs(result.w)) + float(np.min(result.psi))))
    ax.set_ylim(-1.05 * top, 1.05 * top)         # a wide start (ψ(−ω) = 8e^ω + d) would hide w
    ax.set_xlabel("t")
    ax.set_ylabel("w")
    ax.set_title("corrected error in the funnel")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_funnel_log(result, ax=None):
    """|w(t)| against ψ(t−ω) on a logarithmic scale (the narrow end of the funnel)."""
    ax = _ax(ax)
    ax.semilogy(result.t, result.psi, "k", lw=1, label="ψ(t−ω)")
    ax.semilogy(result.t, np.maximum(np.abs(result.w), 1e-300), "C3", label="|w(t)|")
    ax.set_xlabel("t")
    ax.set_ylabel("|w|")
    ax.set_title("|w| below ψ (log scale)")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_input(result, ax=None):
    """Top torque u(t) = κ z(t) + v(t) and the funnel part v(t)."""
    ax = _ax(ax)
    ax.plot(result.t, result.u, label="u(t)")
    ax.plot(result.t, result.v, "--", label="v(t)")
    ax.set_xlabel("t")
    ax.set_ylabel("torque")
    ax.set_title("input")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_integrator(result, ax=None):
    """The correction term I(t) of (FC)."""
    ax = _ax(ax)
    ax.plot(result.t, result.I, "C2")
    ax.set_xlabel("t")
    ax.set_ylabel("I(t)")
    ax.set_title("correction I")
    return ax


def plot_error(result, ax=None):
    """Normalised error e(t) with the bounds ±1."""
    ax = _ax(ax)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(-1.0, color="k", lw=0.8)
    ax.plot(result.t, result.e, "C4")
    ax.set_ylim(-1.1, 1.1)
    ax.set_xlabel("t")
    ax.set_ylabel("e(t)")
    ax.set_title("normalised error e")
    return ax


def paper_figure(result, title: str = ""):
    """The §5 panels in one figure: tracking, funnel, input, I, e, |w| vs ψ (log)."""
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 3, figsize=(14, 7))
    plot_tracking(result, axs[0, 0])
    plot_funnel(result, axs[0, 1])
    plot_input(result, axs[0, 2])
    plot_integrator(result, axs[1, 0])
    plot_error(result, axs[1, 1])
    plot_funnel_log(result, axs[1, 2])
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def save_figures(result, out, title: str = "") -> list[str]:
    """Write overview.png, tracking.png, funnel.png, input.png, integrator.png, error.png to ``out``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fig = paper_figure(result, title)
    p = out / "overview.png"
    save_figure(fig, p, dpi=110)
    plt.close(fig)
    paths.append(str(p))
    for name, fn in (("tracking", plot_tracking), ("funnel", plot_funnel), ("input", plot_input),
                     ("integrator", plot_integrator), ("error", plot_error)):
        fig, ax = plt.subplots(figsize=(7, 4))
        fn(result, ax)
        if title:
            ax.set_title(f"{ax.get_title()} -- {title}")
        fig.tight_layout()
        p = out / f"{name}.png"
        save_figure(fig, p, dpi=110)
        plt.close(fig)
        paths.append(str(p))
    return paths
