"""The discrete state of the staggered drill string and the faults of a step: what
:class:`~drill.numerics.stepper.Stepper` and its compiled loop
:class:`~drill.numerics.fastloop.LeanLoop` both produce and raise."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drill.errors import NonFiniteError

__all__ = ["StepState", "locate_nonfinite", "at_time", "check_finite_record"]


def locate_nonfinite(t: float, N: int, tau: np.ndarray, v: np.ndarray, traction: float = 0.0) -> NonFiniteError:
    """The :class:`NonFiniteError` naming the first non-finite component of (tau, v)."""
    bad_tau = np.flatnonzero(~np.isfinite(tau))
    if not math.isfinite(float(v[N])):        # the bit first: a non-finite bit law spreads from there
        comp, idx, val, where = "bit velocity y", N, float(v[N]), "in the bit velocity y"
    elif bad_tau.size:
        comp, idx, val = "strain tau", int(bad_tau[0]), float(tau[bad_tau[0]])
        where = f"in the strain tau at cell {idx}"
    else:
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            comp, idx, val = "velocity v", int(bad[0]), float(v[bad[0]])
            where = f"in the velocity v at node {idx}" + (" (the top velocity z)" if idx == 0 else "")
        elif not np.isfinite(traction):
            comp, idx, val, where = "top traction", None, float(traction), "in the top traction"
        else:
            comp, idx, val, where = "energy", None, float("inf"), "in the stored energy (overflow)"
    return NonFiniteError(f"non-finite value ({val}) at t = {t:.6g} {where}; reduce dt or check the "
                          f"friction laws and the input", t=float(t), component=comp, index=idx)


@dataclass(frozen=True)
class StepState:
    """The discrete state at time t and what the step that produced it selected.

    x: (τ, L, L_b); v: nodal velocities (v[0] = z, v[-1] = y); traction: top torque
    G τ(0,t) = impedance·z + u; u: the input u passed to the step; supplied / dissipated: the
    energy supplied at the top (−h σ̄_top z̄) and dissipated by friction (h ⟨x_k, f_k⟩) in that
    step; fe, fd: the friction torques selected (F_e(y) ∋ fe, F_d(ξ_j, v_j) ∋ fd_j);
    iterations: Newton iterations (0 for closed-form steps).
    """

    t: float
    x: np.ndarray
    v: np.ndarray
    traction: float
    u: float = 0.0
    supplied: float = 0.0
    dissipated: float = 0.0
    fe: float = 0.0
    fd: np.ndarray | None = None
    iterations: int = 0

    @property
    def y(self) -> float:
        return float(self.v[-1])

    @property
    def z(self) -> float:
        return float(self.v[0])


def at_time(exc, t: float):
    """``exc`` with the step time set (and prefixed to the message)."""
    exc.t = t
    msg = exc.args[0]
    exc.args = ((msg.replace("t = nan", f"t = {t:.6g}") if "t = nan" in msg else f"step to t = {t:.6g}: {msg}"),) \
        + exc.args[1:]
    return exc


def check_finite_record(t, series: dict, energy=None) -> None:
    """Every solver's last word on non-finite values: the recorded signals (``series``: name ->
    array over the samples t_k) and the energy balance terms must be finite.  A NaN or inf (an
    overflow of ½‖x‖² or of Σ u z for huge but finite data) is a :class:`drill.errors.NonFiniteError`
    naming the quantity and the first time, never a result with a silent NaN."""
    items = list(series.items())
    if energy is not None:
        items += [(f"energy {n}", getattr(energy, n)) for n in
                  ("stored", "supplied", "dissipated_friction", "numerical_dissipation")]
    for name, arr in items:
        a = np.asarray(arr, float)
        if a.size and not np.all(np.isfinite(a)):
            k = int(np.flatnonzero(~np.isfinite(a))[0])
            tk = float(np.asarray(t)[min(k, np.size(t) - 1)])
            raise NonFiniteError(f"non-finite value ({a[k]}) at t = {tk:.6g} in the {name} (overflow: the data "
                                 f"are too large for double precision); rescale the model or the input",
                                 t=tk, component=name, index=None)
