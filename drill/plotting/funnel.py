"""Figures of the funnel closed loop (§5): plotting only, no computing.

Every function takes a closed-loop :class:`~drill.result.SimulationResult` (from
:func:`drill.control.closed_loop.simulate_closed_loop`) and an optional matplotlib ``ax``; it returns the
axes.  :func:`paper_figure` assembles the panels a reader of §5 expects; :func:`save_figures`
writes them as PNG files.  matplotlib is imported lazily; :func:`save_figures` draws on Agg
figures outside pyplot.  Lines are drawn min/max-decimated per pixel column
(:func:`drill.plotting.simulation.decimate`: peaks and plateaus stay); a run whose recorded w leaves the
funnel (|w| ≥ ψ, Theorem 4.1 (iii)) is marked in red at the first exit, and the titles say when.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from drill._io import save_figure
from drill.plotting.simulation import agg_figure, decimate

__all__ = ["plot_tracking", "plot_funnel", "plot_funnel_log", "plot_input", "plot_integrator", "plot_error", "paper_figure",
           "save_figures", "funnel_exit_time"]

#: fixed margins (what tight_layout gave for these panels, with room for 5-character tick labels):
#: one draw per figure instead of two
_SINGLE = dict(left=0.125, right=0.979, bottom=0.145, top=0.909)
_OVERVIEW = dict(left=0.045, right=0.989, bottom=0.083, top=0.902, wspace=0.22, hspace=0.321)
_PNG = dict(dpi=110, pil_kwargs={"compress_level": 3})


def _ax(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6, 3.5))
    return ax


def _yref(result):
    d = getattr(result, "diagnostics", None) or {}
    return d.get("yref")


def _line(ax, t, *ys):
    """(t, *ys) decimated for the pixel width of ``ax`` (2 columns per pixel of margin)."""
    return decimate(t, *ys, columns=max(200, int(2 * ax.bbox.width)))


def funnel_exit_time(result) -> float | None:
    """The first time t at which the recorded corrected error is not inside the funnel,
    |w(t)| ≥ ψ(t−ω) or w not finite (Theorem 4.1 (iii) fails), or None if it stays inside."""
    w, psi = getattr(result, "w", None), getattr(result, "psi", None)
    if w is None or psi is None:
        return None
    out = ~(np.abs(np.asarray(w)) < np.asarray(psi))
    if not out.any():
        return None
    return float(np.asarray(result.t)[int(np.argmax(out))])


def _mark_exit(ax, result, te, label: bool = False) -> None:
    if te is None:
        return
    ax.axvline(te, color="red", lw=1.2, ls="--", zorder=5,
               label=f"left the funnel at t = {te:.4g}" if label else None)


def _exit_text(te) -> str:
    return "" if te is None else f"left the funnel at t = {te:.4g}"


def plot_tracking(result, ax=None):
    """Bit velocity y(t) against the reference y_ref(t)."""
    ax = _ax(ax)
    ax.plot(*_line(ax, result.t, result.y), label="y(t) (bit)")
    yr = _yref(result)
    if yr is not None:
        ax.plot(*_line(ax, result.t, yr), "k--", lw=1, label="y_ref(t)")
    ax.plot(*_line(ax, result.t, result.z), lw=0.8, alpha=0.6, label="z(t) (top)")
    ax.set_xlabel("t")
    ax.set_ylabel("angular velocity")
    ax.set_title("tracking")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_funnel(result, ax=None):
    """Corrected error w(t) = y(t−ω) − y_ref(t−ω) + I(t) inside the funnel ±ψ(t−ω); a red dashed
    line and marker at the first exit (:func:`funnel_exit_time`) if w leaves it."""
    ax = _ax(ax)
    tp, psi = _line(ax, result.t, result.psi)
    ax.fill_between(tp, -psi, psi, color="0.9", label="funnel ±ψ(t−ω)")
    ax.plot(tp, psi, "k", lw=0.8)
    ax.plot(tp, -psi, "k", lw=0.8)
    ax.plot(*_line(ax, result.t, result.w), "C3", label="w(t)")
    top = float(min(np.max(result.psi), 3.0 * np.max(np.abs(result.w)) + float(np.min(result.psi))))
    if np.isfinite(top) and top > 0:
        ax.set_ylim(-1.05 * top, 1.05 * top)     # a wide start (ψ(−ω) = 8e^ω + d) would hide w
    te = funnel_exit_time(result)
    _mark_exit(ax, result, te, label=True)
    if te is not None:
        i = int(np.searchsorted(result.t, te))
        lo, hi = ax.get_ylim()
        ax.plot([te], [float(np.clip(np.nan_to_num(result.w[i]), lo, hi))], "o", color="red", ms=6, zorder=6)
    ax.set_xlabel("t")
    ax.set_ylabel("w")
    if te is None:
        ax.set_title("corrected error in the funnel")
    else:
        ax.set_title(f"corrected error in the funnel: left at t = {te:.4g}", color="red")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_funnel_log(result, ax=None):
    """|w(t)| against ψ(t−ω) on a logarithmic scale (the narrow end of the funnel)."""
    ax = _ax(ax)
    ax.semilogy(*_line(ax, result.t, result.psi), "k", lw=1, label="ψ(t−ω)")
    ax.semilogy(*_line(ax, result.t, np.maximum(np.abs(result.w), 1e-300)), "C3", label="|w(t)|")
    _mark_exit(ax, result, funnel_exit_time(result))
    ax.set_xlabel("t")
    ax.set_ylabel("|w|")
    ax.set_title("|w| below ψ (log scale)")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_input(result, ax=None):
    """Top torque u(t) = κ z(t) + v(t) and the funnel part v(t)."""
    ax = _ax(ax)
    ax.plot(*_line(ax, result.t, result.u), label="u(t)")
    ax.plot(*_line(ax, result.t, result.v), "--", label="v(t)")
    ax.set_xlabel("t")
    ax.set_ylabel("torque")
    ax.set_title("input")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_integrator(result, ax=None):
    """The correction term I(t) of (FC)."""
    ax = _ax(ax)
    ax.plot(*_line(ax, result.t, result.I), "C2")
    ax.set_xlabel("t")
    ax.set_ylabel("I(t)")
    ax.set_title("correction I")
    return ax


def plot_error(result, ax=None):
    """Normalised error e(t) with the bounds ±1."""
    ax = _ax(ax)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(-1.0, color="k", lw=0.8)
    ax.plot(*_line(ax, result.t, result.e), "C4")
    _mark_exit(ax, result, funnel_exit_time(result))
    ax.set_ylim(-1.1, 1.1)
    ax.set_xlabel("t")
    ax.set_ylabel("e(t)")
    ax.set_title("normalised error e")
    return ax


def _overview(fig, result, title: str):
    axs = fig.subplots(2, 3)
    fig.subplots_adjust(**_OVERVIEW)
    plot_tracking(result, axs[0, 0])
    plot_funnel(result, axs[0, 1])
    plot_input(result, axs[0, 2])
    plot_integrator(result, axs[1, 0])
    plot_error(result, axs[1, 1])
    plot_funnel_log(result, axs[1, 2])
    te = _exit_text(funnel_exit_time(result))
    full = " -- ".join(x for x in (title, te) if x)
    if full:
        fig.suptitle(full, color="red" if te else "black")
    return fig


def paper_figure(result, title: str = ""):
    """The §5 panels in one figure: tracking, funnel, input, I, e, |w| vs ψ (log); a run that left
    the funnel says so (in red) in the figure title."""
    import matplotlib.pyplot as plt

    return _overview(plt.figure(figsize=(14, 7)), result, title)


def save_figures(result, out, title: str = "") -> list[str]:
    """Write overview.png, tracking.png, funnel.png, input.png, integrator.png, error.png to ``out``
    (Agg figures outside pyplot, fixed margins: one draw per figure; another format inside
    :func:`drill._io.figure_options`); returns the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fig = _overview(agg_figure((14, 7)), result, title)
    paths.append(save_figure(fig, out / "overview.png", **_PNG))
    for name, fn in (("tracking", plot_tracking), ("funnel", plot_funnel), ("input", plot_input),
                     ("integrator", plot_integrator), ("error", plot_error)):
        fig = agg_figure((7, 4))
        ax = fig.add_subplot()
        fig.subplots_adjust(**_SINGLE)
        fn(result, ax)
        if title:
            full = f"{ax.get_title()} -- {title}"
            if len(full) > 64:                   # two lines rather than a title wider than the figure
                full = f"{ax.get_title()}\n{title}"
                fig.subplots_adjust(top=0.86)
            ax.set_title(full)
        paths.append(save_figure(fig, out / f"{name}.png", **_PNG))
    return paths
