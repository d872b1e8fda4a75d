"""Figures of the controller comparison (:mod:`drill.studies.controllers`): regime maps per
controller over target speed × static friction, and the bit speed and top torque side by side.
Plotting only; nothing is computed here."""
from __future__ import annotations

import numpy as np

from drill._io import save_figure

__all__ = ["plot_controller_regimes", "plot_controller_series"]

_MARK = {"steady": ("s", "tab:green"), "oscillating": ("D", "tab:olive"), "stick-slip": ("o", "tab:red"),
         "sticking": ("x", "k"), "failed": ("^", "tab:gray")}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_controller_regimes(rows: list[dict], string: str, path: str) -> str:
    """One panel per controller: the regime of every (target, μ_s) case (marker), coloured by the
    severity, with the predicted boundary r*(μ_s) where the bit's negative slope equals ΓZ."""
    plt = _plt()
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = plt.subplots(1, len(ctrls), figsize=(3.3 * len(ctrls), 3.6), sharey=True, squeeze=False)
    for ax, c in zip(axes[0], ctrls):
        rr = [r for r in rows if r["controller"] == c]
        for reg, (mk, col) in _MARK.items():
            sel = [r for r in rr if r["regime"] == reg]
            if sel:
                ax.scatter([r["target"] for r in sel], [r["mu_s"] for r in sel], marker=mk, color=col, s=40,
                           label=reg)
        mus = sorted({r["mu_s"] for r in rr})
        rs = {r["mu_s"]: r["r_star"] for r in rr}
        ax.plot([rs[m] for m in mus], mus, "b--", lw=1, label=r"$r^*$: slope $=\Gamma Z$")
        ax.set_title(c, fontsize=9)
        ax.set_xlabel("target speed [rad/s]")
    axes[0, 0].set_ylabel(r"static friction $\mu_s$")
    axes[0, -1].legend(fontsize=6, loc="best")
    fig.suptitle(f"regimes of the {string} string (second half of each run)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
    plt.close(fig)


def plot_controller_series(series: dict, study: dict, path: str) -> str:
    """Bit speed (top row) and top torque −u (bottom row), every controller, one column per string."""
    plt = _plt()
    names = list(series)
    fig, axes = plt.subplots(2, len(names), figsize=(6.0 * len(names), 5.6), squeeze=False)
    for j, name in enumerate(names):
        case = study[name]["series"]
        T = max(float(s["t"][-1]) for s in series[name].values())
        torques = []
        for c, s in series[name].items():
            failed = float(s["t"][-1]) < T
            label = f"{c} (failed at t = {s['t'][-1]:.3g})" if failed else c
            axes[0, j].plot(s["t"], s["y"], lw=0.9, label=label)
            axes[1, j].plot(s["t"], -np.asarray(s["u"]), lw=0.9, label=label)
            if not failed:
                torques.append(-np.asarray(s["u"]))
        # the axes of the runs that finished (a failed run's blow-up would hide them)
        axes[0, j].set_ylim(-0.5 * case["target"], 4.0 * case["target"])
        if torques:
            lo, hi = np.percentile(np.concatenate(torques), [0.5, 99.5])
            pad = 0.15 * (hi - lo) + 1e-12 * max(1.0, abs(hi))
            axes[1, j].set_ylim(lo - pad, hi + pad)
        axes[0, j].axhline(case["target"], color="k", lw=0.6, ls=":")
        axes[0, j].set_title(f"{name} string: target {case['target']:g}, μ_s = {case['mu_s']:g}", fontsize=9)
        axes[0, j].set_ylabel("bit speed y [rad/s]")
        axes[1, j].set_ylabel("motor torque −u")
        axes[1, j].set_xlabel("t [s]")
        axes[0, j].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
    plt.close(fig)
