"""Figures of the studies (:mod:`drill.studies.convergence`, :mod:`drill.studies.stickslip`,
:mod:`drill.studies.fieldscale`, :mod:`drill.studies.config_runs`; plotting only, nothing is computed here).

Each function takes a study result and a file path and writes one PNG (matplotlib, Agg).
"""
from __future__ import annotations

import numpy as np

from drill._io import save_figure
from drill.plotting.simulation import agg_figure

__all__ = ["plot_convergence", "plot_stickslip_laws", "plot_limit_cycles", "plot_regime_map",
           "plot_fieldscale", "plot_simulation"]


def _subplots(nrows: int = 1, ncols: int = 1, *, figsize, **kw):
    """(fig, axes) on an Agg figure outside pyplot (nothing to close, no GUI backend)."""
    fig = agg_figure(figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


def plot_convergence(res, path: str, title: str = "") -> str:
    """Log-log error against the mesh parameter (dt for time/joint, Δξ for space), one panel for
    the energy-norm error sup_t‖x_h − x‖_X and one for sup_t |y_h − y|, with order-1 and
    order-1/2 guide slopes."""
    fig, axes = _subplots(1, 2, figsize=(12.5, 4.2))
    markers = {"time": "o", "space": "s", "joint": "^"}
    styles = {"smooth": "-", "rough": "--"}
    for ax, key, lab in ((axes[0], "error", r"$\max_k \|x_h(t_k)-Px(t_k)\|_X$"),
                         (axes[1], "error_y", r"$\max_k |y_h(t_k)-y(t_k)|$")):
        hs_all = []
        for path_ in ("time", "space", "joint"):
            for data in ("smooth", "rough"):
                rows = [r for r in res.rows if r["path"] == path_ and r["data"] == data]
                if not rows:
                    continue
                h = np.array([r["dt"] if path_ != "space" else 1.0 / r["cells"] for r in rows])
                e = np.array([r[key] for r in rows])
                hs_all.append(h)
                ax.loglog(h, e, styles[data], marker=markers[path_], label=f"{path_}, {data}")
        if hs_all:
            hh = np.concatenate(hs_all)
            h0 = np.array([hh.min(), hh.max()])
            ref = max(r[key] for r in res.rows)
            ax.loglog(h0, ref * (h0 / h0[1]), ":", color="gray", label="order 1")
            ax.loglog(h0, ref * (h0 / h0[1]) ** 0.5, "-.", color="gray", label="order 1/2")
        from matplotlib.ticker import NullFormatter

        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(r"mesh parameter ($\Delta t$; $1/N$ for space)")
        ax.set_ylabel(lab)
        ax.grid(True, which="both", alpha=0.3)
    # the legend right of the panels: inside, it covered data points
    axes[1].legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                   borderaxespad=0.0)
    fig.suptitle((title + "\n" if title else "") + f"reference: {res.reference}", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def plot_stickslip_laws(res, path: str) -> str:
    """Set-valued Coulomb vs regularised ε: stuck time fraction and creep speed (measured and
    predicted ε r/√(1−r²)) against ε, and the cost per simulated second."""
    fig, axes = _subplots(1, 3, figsize=(13, 3.8))
    for scen, mk in (("below_breakaway", "o"), ("rotary_drive", "s")):
        rows = [r for r in res.laws if r["scenario"] == scen and r["law"] == "regularised_coulomb"]
        coul = [r for r in res.laws if r["scenario"] == scen and r["law"] == "coulomb"]
        eps = np.array([r["eps"] for r in rows])
        axes[0].semilogx(eps, [r["stick_fraction"] for r in rows], mk + "-", label=f"regularised, {scen}")
        if coul:
            axes[0].axhline(coul[0]["stick_fraction"], ls=":", color="C0" if scen == "below_breakaway" else "C1",
                            label=f"set-valued Coulomb, {scen}")
        axes[2].loglog(eps, [r["cost_per_sim_s"] for r in rows], mk + "-", label=f"regularised, {scen}")
        if coul:
            axes[2].axhline(coul[0]["cost_per_sim_s"], ls=":", color="C0" if scen == "below_breakaway" else "C1",
                            label=f"Coulomb, {scen}")
        if scen == "below_breakaway":
            axes[1].loglog(eps, np.abs([r["y_mean_tail"] for r in rows]), "o", label="measured mean |y| (2nd half)")
            axes[1].loglog(eps, [r["creep_predicted"] for r in rows], "k--", label=r"$\varepsilon r/\sqrt{1-r^2}$")
    axes[0].set_xlabel(r"$\varepsilon$")
    axes[0].set_ylabel("stuck time fraction (|y| <= 1e-10)")
    axes[1].set_xlabel(r"$\varepsilon$")
    axes[1].set_ylabel("creep velocity (torque 0.4 x breakaway)")
    axes[2].set_xlabel(r"$\varepsilon$")
    axes[2].set_ylabel("wall s per simulated s")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def plot_limit_cycles(res, path: str) -> str:
    """Bit and top velocity under the rotary drive for the set-valued Stribeck law and the
    paper's regularised Stribeck law: torsional stick-slip limit cycles."""
    n = len(res.series)
    fig, axes = _subplots(n, 2, figsize=(12, 3.0 * n), squeeze=False)
    for i, (name, s) in enumerate(res.series.items()):
        t, y, z, u = s["t"], s["y"], s["z"], s["u"]
        axes[i, 0].plot(t, y, label="bit velocity y")
        axes[i, 0].plot(t, z, alpha=0.7, label="top velocity z")
        axes[i, 0].set_title(name, fontsize=9)
        axes[i, 0].set_xlabel("t")
        axes[i, 0].set_ylabel("angular velocity")
        axes[i, 0].legend(fontsize=7)
        half = t.size // 2
        axes[i, 1].plot(y[half:], -u[half:], lw=0.8)
        axes[i, 1].set_xlabel("bit velocity y (second half)")
        axes[i, 1].set_ylabel("drive torque -u")
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def plot_regime_map(res, path: str) -> str:
    """Regimes (sticking / stick-slip / pure slip) over rotary speed Ω and static friction level
    μ_s, coloured by the stuck fraction of the second half of each run."""
    rows = res.regime_map
    Om = np.array([r["Omega"] for r in rows])
    mu = np.array([r["mu_s"] for r in rows])
    frac = np.array([r["stick_fraction_tail"] for r in rows])
    reg = [r["regime"] for r in rows]
    fig, ax = _subplots(figsize=(6.5, 4.8))
    sc = ax.scatter(Om, mu, c=frac, cmap="viridis_r", vmin=0, vmax=1, s=160, marker="s")
    mk = {"sticking": "x", "stick-slip": "o", "pure slip": "."}
    for name, m in mk.items():
        sel = np.array([g == name for g in reg])
        if sel.any():
            ax.scatter(Om[sel], mu[sel], marker=m, color="r" if name == "stick-slip" else "k", s=30, label=name)
    fig.colorbar(sc, label="stuck fraction (2nd half)")
    ax.set_xlabel(r"rotary table speed $\Omega$")
    ax.set_ylabel(r"static friction level $\mu_s$ ($\mu_k = 0.6\,\mu_s$)")
    ax.set_title("set-valued Stribeck bit under a torque-limited rotary drive", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def plot_fieldscale(run, closed, path: str) -> str:
    """Field-scale string: bit/top speed and top torque in open loop; bit speed and the funnel
    in closed loop (if run)."""
    ncol = 2 if closed is not None else 1
    fig, axes = _subplots(2, ncol, figsize=(6 * ncol, 6), squeeze=False)
    axes[0, 0].plot(run.t, run.y, label="bit y")
    axes[0, 0].plot(run.t, run.z, alpha=0.7, label="top z")
    axes[0, 0].set_ylabel("angular velocity [rad/s]")
    axes[0, 0].set_title("open loop, pipe + BHA sections", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].plot(run.t, run.u / 1e3)
    axes[1, 0].set_ylabel("top torque u [kN m]")
    axes[1, 0].set_xlabel("t [s]")
    if closed is not None:
        axes[0, 1].plot(closed.t, closed.y, label="bit y")
        axes[0, 1].axhline(5.0, ls=":", color="k", label="y_ref")
        axes[0, 1].set_ylabel("bit speed y [rad/s]")
        axes[0, 1].set_title("funnel loop (presets.field_scale)", fontsize=9)
        axes[0, 1].legend(fontsize=7)
        axes[1, 1].plot(closed.t, closed.w, label="w")
        axes[1, 1].plot(closed.t, closed.psi, "k--", lw=0.8, label=r"$\pm\psi(t-\omega)$")
        axes[1, 1].plot(closed.t, -closed.psi, "k--", lw=0.8)
        axes[1, 1].set_xlabel("t [s]")
        axes[1, 1].set_ylabel("corrected error w [rad/s]")
        axes[1, 1].legend(fontsize=7)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def plot_fieldscale_sections(closed, yref: float, path: str) -> str:
    """Funnel loop on the sectioned pipe + collars string (outside Theorem 4.1): bit and top
    speed against y_ref, w inside ±ψ, and the correction I."""
    fig, axes = _subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(closed.t, closed.y, label="bit y")
    axes[0].plot(closed.t, closed.z, lw=0.6, alpha=0.7, label="top z")
    axes[0].axhline(yref, ls=":", color="k", label="y_ref")
    axes[0].set_ylabel("angular velocity [rad/s]")
    axes[0].set_title("funnel loop on the pipe + collars string (Assumption 4.1 (ii) fails)", fontsize=9)
    axes[0].legend(fontsize=7)
    axes[1].plot(closed.t, closed.w, label="w")
    axes[1].plot(closed.t, closed.psi, "k--", lw=0.8, label=r"$\pm\psi(t-\omega)$")
    axes[1].plot(closed.t, -closed.psi, "k--", lw=0.8)
    top = float(min(np.max(closed.psi), 3.0 * np.max(np.abs(closed.w)) + float(np.min(closed.psi))))
    axes[1].set_ylim(-1.05 * top, 1.05 * top)
    axes[1].set_ylabel("corrected error w [rad/s]")
    axes[1].legend(fontsize=7)
    axes[2].plot(closed.t, closed.I, color="C2")
    axes[2].set_ylabel("I(t)")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def plot_simulation(res, path: str, title: str = "") -> str:
    """y, z and u of a :class:`~drill.result.SimulationResult`; in closed loop also w with ±ψ."""
    n = 3 if res.closed_loop else 2
    fig, axes = _subplots(n, 1, figsize=(8, 2.4 * n), sharex=True)
    axes[0].plot(res.t, res.y, label="bit velocity y")
    axes[0].plot(res.t, res.z, alpha=0.7, label="top velocity z")
    axes[0].set_ylabel("angular velocity")
    axes[0].legend(fontsize=7)
    axes[1].plot(res.t, res.u, color="C2")
    axes[1].set_ylabel("top torque u")
    if res.closed_loop:
        axes[2].plot(res.t, res.w, label="w")
        axes[2].plot(res.t, res.psi, "k--", lw=0.8, label=r"$\pm\psi(t-\omega)$")
        axes[2].plot(res.t, -res.psi, "k--", lw=0.8)
        axes[2].set_ylabel("corrected error w")
        axes[2].legend(fontsize=7)
    axes[-1].set_xlabel("t")
    if title:
        axes[0].set_title(title, fontsize=9)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)
