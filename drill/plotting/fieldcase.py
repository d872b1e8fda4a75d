"""Figures of a field start-up (:class:`drill.studies.fieldcase.FieldCaseResult`; plotting only).

* :func:`plot_startup`: motor torque against time with the analytic break-off torque τ_m and the band
  τ_m(1 − 2(1 − f_rat)) … τ_m (Aarsnes & Shor 2018, eqs. 27, 30) as lines; top and bit speed [rpm];
* :func:`plot_profiles`: the transmitted torque −G J_p φ_ξ and the speed along the string at the instants of
  :meth:`FieldCaseResult.instants` (the build-up while the bit is stuck, the release, the slip).
"""
from __future__ import annotations

import numpy as np

from drill._io import save_figure
from drill.plotting.simulation import agg_figure, decimate

__all__ = ["plot_startup", "plot_profiles"]

RPM = 60.0 / (2.0 * np.pi)


def _label(res) -> str:
    c = res.case
    law = (f"{c.law} (f_rat = {c.wellbore.f_rat:g}"
           + (f", v_s = {c.wellbore.v_scale:g} rad/s)" if c.law == "stribeck" else ")"))
    return f"{res.plant}, {res.cells} cells, dt = {c.dt:g} s; friction {law}, {c.wellbore.form} side force"


def plot_startup(res, path: str) -> str:
    """Motor torque [kN m] with τ_m and the band; top and bit speed [rpm] with the set-point."""
    fig = agg_figure((11.0, 6.6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t, M, z, y, r = decimate(res.t, res.motor_torque, res.top_speed, res.bit_speed, res.target, columns=3000)
    a = res.analytics
    ax1.plot(t, M / 1e3, lw=0.9, color="C0", label="motor torque −u")
    ax1.axhline(a.tau_m / 1e3, color="C3", ls="--", lw=1.1, label=r"$\tau_m$ (eq. 27)")
    if a.f_rat < 1.0:
        ax1.axhline(a.band_low / 1e3, color="C3", ls=":", lw=1.1, label=r"$\tau_m(1-2(1-f_{rat}))$ (eq. 30)")
    if res.measures is not None:
        w = res.measures.window
        ax1.axvspan(w[0], w[1], color="0.9", zorder=0, label="measurement window")
    ax1.set_ylabel("torque [kN m]")
    ax1.legend(loc="lower right", fontsize=8)
    ax1.set_title((res.case.title or "field start-up") + "\n" + _label(res), fontsize=9)
    ax2.plot(t, z * RPM, lw=0.9, label="top drive")
    ax2.plot(t, y * RPM, lw=0.9, label="bit")
    ax2.plot(t, r * RPM, lw=0.8, color="k", ls="--", label="set-point (filtered)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("speed [rpm]")
    ax2.legend(loc="upper right", fontsize=8)
    return save_figure(fig, path)


def plot_profiles(res, path: str) -> str:
    """Torque [kN m] and speed [rpm] along the string at :meth:`FieldCaseResult.instants`."""
    inst = res.instants()
    fig = agg_figure((11.0, 6.0))
    ax1, ax2 = fig.subplots(1, 2, sharey=True)
    if not inst:
        ax1.text(0.5, 0.5, f"the {res.plant} stores no profiles", ha="center", transform=ax1.transAxes)
    for k, (name, i) in enumerate(inst.items()):
        lab = f"{name}, t = {res.snap_t[i]:.2f} s"
        ax1.plot(res.torque_profiles[i] / 1e3, res.xi_torque, color=f"C{k}", label=lab)
        ax2.plot(res.speed_profiles[i] * RPM, res.xi_speed, color=f"C{k}", label=lab)
    ax1.invert_yaxis()
    ax1.set_ylabel("measured depth ξ [m]")
    ax1.set_xlabel(r"transmitted torque $-GJ_p\varphi_\xi$ [kN m]")
    ax2.set_xlabel("speed [rpm]")
    ax1.legend(fontsize=8)
    ax1.set_title(_label(res), fontsize=8)
    return save_figure(fig, path)
