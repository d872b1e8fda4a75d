"""Field case: the off-bottom start-up of a deviated well under a PI top drive (Aarsnes & Shor 2018).

A :class:`FieldCase` is a :class:`drill.model.wellbore.Wellbore` (survey, pipe + collars, friction
factors) with a top drive (rotor inertia J_t, PI speed loop kp, ki on a set-point ω_TD reached through
a first-order filter, r(t) = ω_TD (1 − e^{−t/τ_f})) and the bit off bottom (bit torque zero:
``monotone.laws.Zero``).  :func:`run_fieldcase` simulates the start-up from rest on a plant of the
registry (``solver="layered"``, the default: exact transport on the sections with the rotor;
``solver="pde"``: the staggered implicit-Euler plant on ``cells`` cells) with the
closed loop of every controller (:func:`drill.numerics.pipeline.run_closed_loop`) and stores the torque
and speed profiles along the string at a stride; :class:`FieldCaseResult` holds the motor torque −u, the top and bit speeds, the
profiles, the analytics of :mod:`drill.studies.startup` and the measured band, period and stuck
fraction (:func:`drill.studies.startup.measure_stick_slip`: stuck while |bit speed| <= ``stick_speed``,
default 5 % of ω_TD — on the PDE plant the bit end carries no distributed friction and creeps at about
3 % of ω_TD while the collars are stuck; the layered plant puts the bit's half cell on the bit; slip onsets with hysteresis up to ``slip_speed``, default
ω_TD/2), and says whether the run failed
(non-finite, a solver failure, or diverged: a speed beyond ``DIVERGED_SPEED`` × ω_TD or a motor torque
beyond ``DIVERGED_TORQUE`` × τ_m).

The TOML file of a case and the command's study: :mod:`drill.studies.fieldcase_io`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from drill.model.wellbore import RPM, Wellbore
from drill.studies.startup import StartupAnalytics, StickSlipMeasures, measure_stick_slip, startup_analytics

__all__ = ["FieldCase", "FieldCaseResult", "run_fieldcase", "well_b_case", "DIVERGED_SPEED", "DIVERGED_TORQUE"]

#: a run whose top or bit speed exceeds DIVERGED_SPEED × ω_TD has diverged (counted failed)
DIVERGED_SPEED = 20.0
#: a run whose motor torque exceeds DIVERGED_TORQUE × τ_m has diverged (counted failed)
DIVERGED_TORQUE = 20.0


@dataclass
class FieldCase:
    """A field start-up (module docstring).  ``law``: "coulomb" (the kinetic level f_rat·F_c, monotone)
    or "stribeck" (static F_c, kinetic f_rat·F_c, drop over ``wellbore.v_scale``)."""

    wellbore: Wellbore
    top_inertia: float = 2900.0
    bit_inertia: float = 1.0
    kp: float = 38e3
    ki: float = 100e3
    rpm: float = 40.0
    filter_time: float = 1.0
    law: str = "stribeck"
    viscous: float = 0.0
    T: float = 60.0
    dt: float = 4e-3
    cells: int | None = 250
    solver: str = "layered"
    window: tuple | None = None
    stick_speed: float | None = None
    slip_speed: float | None = None
    snapshot_every: float = 0.05
    title: str = ""

    @property
    def omega_td(self) -> float:
        """The top-drive set-point ω_TD [rad/s]."""
        return self.rpm * RPM

    def model(self, friction: bool = True):
        """The :class:`drill.DrillString`: the wellbore's sections (ρ_steel J_p, G J_p; Γ = 1), the
        friction law along the string (none with ``friction=False``), the top rotor J_t, the bit off
        bottom (zero bit torque): :meth:`drill.model.wellbore.Wellbore.drill_string`."""
        return self.wellbore.drill_string(self.law, self.viscous, bit_inertia=self.bit_inertia,
                                          top_inertia=self.top_inertia, friction=friction)

    def target(self):
        """r(t) = ω_TD (1 − e^{−t/τ_f}): the set-point through the first-order filter
        (:func:`drill.control.controllers.filtered_setpoint`)."""
        from drill.control.controllers import filtered_setpoint

        return filtered_setpoint(self.omega_td, self.filter_time)

    def controller(self):
        """The PI speed loop −u = kp (r − z) + ki ∫ (r − z) (:class:`drill.PI`)."""
        from drill.control.controllers import PI

        return PI(self.target(), kp=self.kp, ki=self.ki)

    def analytics(self, model=None) -> StartupAnalytics:
        """Aarsnes & Shor's estimates (eqs. 27–35) for this case."""
        model = self.model(friction=False) if model is None else model
        wb = self.wellbore
        return startup_analytics(model, wb.friction_torque, f_rat=wb.f_rat, omega_td=self.omega_td,
                                 pieces=wb.pieces())


def well_b_case(collars: str = "averaged", f_rat: float | None = None, law: str | None = None,
                v_scale: float = 0.5, viscous: float = 0.0, side_force: str = "soft", mud_density: float = 0.0,
                g: float = 9.81, bit_inertia: float = 1.0, T: float = 60.0, dt: float = 4e-3, cells: int = 250,
                solver: str = "layered") -> FieldCase:
    """Well B (Aarsnes & Shor 2018, :data:`drill.presets.WELL_B`) as a :class:`FieldCase`: the wellbore
    of :func:`drill.presets.well_b_wellbore` (``collars``, ``f_rat``, ``v_scale``, ``side_force``,
    ``mud_density``, ``g``), the law along it :func:`drill.presets.well_b_law` ("stribeck" for f_rat < 1,
    "coulomb" for f_rat = 1, unless ``law``), top drive J_t = 2900 kg m², PI kp = 38 kN m s/rad, ki = 100
    kN m/rad, set-point 40 rpm through a first-order filter of 1 s; bit off bottom (zero bit torque) with
    a lumped bit inertia ``bit_inertia`` [kg m²] (a choice: the paper's bit end is free).  Numerics:
    ``solver`` "layered" (exact transport on the sections, the layering follows from ``dt``: 224 cells
    at 4 ms) or "pde" (``cells`` cells, 10 m), step ``dt``."""
    from drill.presets import WELL_B, well_b_law, well_b_wellbore

    d = WELL_B
    wb = well_b_wellbore(collars=collars, f_rat=f_rat, v_scale=v_scale, side_force=side_force,
                         mud_density=mud_density, g=g)
    law = well_b_law(wb.f_rat, law)
    return FieldCase(wellbore=wb, top_inertia=d["top_inertia_kg_m2"], bit_inertia=bit_inertia, kp=d["kp_Nm_s"],
                     ki=d["ki_Nm"], rpm=d["rpm"], filter_time=d["filter_time_s"], law=law, viscous=viscous, T=T, dt=dt,
                     cells=cells, solver=solver, title=f"Well B (Aarsnes & Shor 2018), collars {collars}, "
                                                      f"f_rat = {wb.f_rat:g}, {law}")


@dataclass
class FieldCaseResult:
    """A field start-up run: time series (t, motor torque −u [N m], top speed z, bit speed y [rad/s]),
    the profiles along the string at ``snap_t`` (transmitted torque −G φ_ξ [N m] at ``xi_torque``, speed [rad/s] at
    ``xi_speed``: the PDE plant's cells and nodes, the layered plant's nodes), the analytics, the
    measures and the run's status."""

    case: FieldCase
    t: np.ndarray
    motor_torque: np.ndarray
    top_speed: np.ndarray
    bit_speed: np.ndarray
    target: np.ndarray
    analytics: StartupAnalytics
    measures: StickSlipMeasures | None
    plant: str
    cells: int | None
    snap_t: np.ndarray
    xi_torque: np.ndarray
    xi_speed: np.ndarray
    torque_profiles: np.ndarray
    speed_profiles: np.ndarray
    failed: bool
    reason: str
    params: dict = field(default_factory=dict)

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame({"t_s": self.t, "motor_torque_Nm": self.motor_torque, "top_speed_rad_s": self.top_speed,
                             "bit_speed_rad_s": self.bit_speed, "target_rad_s": self.target})

    def instants(self) -> dict:
        """Indices into ``snap_t`` of profiles worth drawing: during the build-up (the middle of the last
        stuck interval of the bit before its last slip onset in the window) and at the release (the
        first stored profile after that onset); for a run without slip onsets, the first and the last."""
        if self.snap_t.size == 0:
            return {}
        m = self.measures
        if m is None or m.onsets.size == 0:
            return {"start": 0, "end": int(self.snap_t.size - 1)}
        onset = float(m.onsets[-1] if m.onsets.size == 1 else m.onsets[-2])
        stuck = np.abs(self.bit_speed) <= m.stick_speed
        k = int(np.searchsorted(self.t, onset)) - 1
        j = k
        while j > 0 and stuck[j - 1]:
            j -= 1
        mid = 0.5 * (self.t[j] + self.t[max(k, j)])
        i_build = int(np.argmin(np.abs(self.snap_t - mid)))
        late = np.flatnonzero(self.snap_t >= onset)
        i_rel = int(late[0]) if late.size else int(self.snap_t.size - 1)
        i_end = int(np.argmin(np.abs(self.snap_t - (onset + 0.5 * (m.period or 1.0)))))
        return {"build-up": i_build, "release": i_rel, "slip": i_end}

    def summary(self) -> dict:
        a = self.analytics
        out: dict[str, Any] = {
            "title": self.case.title, "status": "failed" if self.failed else "ok", "reason": self.reason,
            "plant": self.plant, "cells": self.cells, "T": float(self.t[-1]) if self.t.size else 0.0,
            "dt": self.case.dt, "law": self.case.law, "f_rat": self.case.wellbore.f_rat,
            "v_scale": self.case.wellbore.v_scale, "viscous": self.case.viscous,
            "side_force": self.case.wellbore.form, "analytics": a.to_dict()}
        if self.measures is not None:
            m = self.measures.to_dict()
            out["measured"] = m
            out["comparison"] = {
                "torque_max_over_tau_m": m["torque_max"] / a.tau_m,
                "torque_min_over_band_low": (m["torque_min"] / a.band_low) if a.band_low != 0 else None,
                "torque_mean_over_tau_m_kinetic": m["torque_mean"] / (a.f_rat * a.tau_m),
                "period_over_estimate": (m["period"] / a.period) if m["period"] is not None else None}
        out["params"] = {k: v for k, v in self.params.items() if isinstance(v, (int, float, str, bool))}
        return out


def _profile_reader(plant, model):
    """(ξ of the torque samples, ξ of the speed samples, read) for the plant: ``read()`` returns the
    transmitted torque −G φ_ξ [N m] (the motor torque −u at the top, positive when driving) and the speed
    along the string at the current sample.  The PDE plant: the strain
    on its cells and the velocity on its nodes (:meth:`Plant.fields`); the layered plant: its invariants
    w± on the nodes of the layering, v = (w⁺ + w⁻)/2, σ = Z_i (w⁺ − w⁻)/2, at the nodes' original
    positions (the affine map of each layered section onto the original one).  None if the plant has
    neither."""
    if hasattr(plant, "staggered"):
        g = plant.staggered
        Gc = np.asarray(model.shear_modulus(g.xi_cells), float)

        def read_pde():
            tau, vel = plant.fields()
            return -Gc * np.asarray(tau, float), np.array(vel, float)
        return g.xi_cells.copy(), g.xi_nodes.copy(), read_pde
    loop = getattr(plant, "loop", None)
    lay = getattr(loop, "layering", None)
    if lay is None or not hasattr(loop, "P"):
        return None
    N = np.asarray(lay["cells"], int)
    L = np.asarray(lay["length"], float)
    bp = np.concatenate([[0.0], np.cumsum(L)])
    xi = np.concatenate([bp[i] + L[i] * np.arange(N[i] + 1) / N[i] for i in range(N.size)])
    Z = np.repeat(np.asarray(lay["impedance"], float), N + 1)

    def read_layered():
        P, M = loop.P, loop.M
        return -0.5 * Z * (P - M), 0.5 * (P + M)
    return xi, xi.copy(), read_layered


class _Snapshots:
    """A plant that records the torque and speed profiles of the wrapped plant every ``stride`` steps
    (closed loops store no fields); everything else is the wrapped plant's."""

    def __init__(self, plant, stride: int, reader):
        self._plant, self._stride, self._read = plant, max(1, int(stride)), reader
        self.snap_k: list[int] = []
        self.snaps: list[tuple[np.ndarray, np.ndarray]] = []

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def start(self, v0):
        out = self._plant.start(v0)
        self._keep(0)
        return out

    def step(self, k, v):
        out = self._plant.step(k, v)
        if k % self._stride == 0:
            self._keep(k)
        return out

    def run_law(self, law, y_hist, bar=None):
        """The wrapped plant's compiled closed loop (the layered plant) with the profiles read every
        ``stride`` samples between its chunks; None where the plant has none."""
        f = getattr(type(self._plant), "run_law", None)
        return None if f is None else f(self._plant, law, y_hist, every=self._stride, on_sample=self._keep, bar=bar)

    def _keep(self, k):
        if self._read is not None:
            self.snap_k.append(k)
            self.snaps.append(self._read())


def run_fieldcase(case: FieldCase, **overrides) -> FieldCaseResult:
    """Simulate the start-up of ``case`` (fields of the case can be overridden: T, dt, cells, solver,
    ...).  A solver failure or a non-finite value ends the run as failed (the partial series kept); the
    model's own refusals (bad input, a law the plant does not take) raise ValueError."""
    from drill.budget import check_run
    from drill.numerics.inputs import history
    from drill.numerics.pipeline import run_closed_loop
    from drill.errors import SolverFailure
    from drill.numerics.plant import PDEPlant, plant_class

    case = replace(case, **overrides) if overrides else case
    analytics = case.analytics()
    model = case.model()
    ctrl = case.controller()
    law = ctrl.law(model, T=case.T, warn=False)
    grid = law.time_grid(case.T, case.dt)
    kappa = law.prepare(grid)
    cls, fixed = plant_class(case.solver)
    if issubclass(cls, PDEPlant):
        if case.cells is None:
            raise ValueError("cells must be given for the PDE plant")
        model.check_step(case.dt, case.cells)
        check_run(case.cells, grid.n)
        plant = cls(model, grid, impedance=kappa, cells=case.cells, **fixed)
    else:
        plant = cls(model, grid, impedance=kappa, **fixed)
    reader = _profile_reader(plant, model)
    snap = _Snapshots(plant, round(case.snapshot_every / grid.h), reader[2] if reader else None)
    failed, reason = False, ""
    from drill.numerics.progress import loop_bar

    bar = loop_bar(None, grid.n, f"fieldcase ({cls.name})")      # drill.simulate's progress=None (the CLI's flag)
    try:
        if bar is None:
            res = run_closed_loop(law, snap, history(None, 0.0))
        else:
            with bar:
                res = run_closed_loop(law, snap, history(None, 0.0), bar=bar)
        t, y, z, u = res.t, res.y, res.z, res.u
        r = res.diagnostics["target"]
    except SolverFailure as exc:
        failed, reason = True, f"{type(exc).__name__}: {exc}"
        part = getattr(exc, "result", None)
        if part is None:
            t = y = z = u = r = np.zeros(0)
        else:
            t, y, z, u = part.t, part.y, part.z, part.u
            r = part.diagnostics["target"] if getattr(part, "diagnostics", None) else np.full(t.size, np.nan)
    M = -np.asarray(u, float)
    if not failed:
        bad = ~(np.isfinite(M) & np.isfinite(y) & np.isfinite(z))
        if np.any(bad):
            failed, reason = True, f"non-finite output at t = {t[np.flatnonzero(bad)[0]]:.6g} s"
        elif max(np.max(np.abs(y)), np.max(np.abs(z))) > DIVERGED_SPEED * case.omega_td:
            failed, reason = True, (f"diverged: speed {max(np.max(np.abs(y)), np.max(np.abs(z))):.4g} rad/s > "
                                    f"{DIVERGED_SPEED:g} × ω_TD")
        elif np.max(np.abs(M)) > DIVERGED_TORQUE * analytics.tau_m:
            failed, reason = True, f"diverged: motor torque {np.max(np.abs(M)):.4g} N m > {DIVERGED_TORQUE:g} × τ_m"
    measures = None
    if t.size > 2 and not failed:
        win = case.window if case.window is not None else (0.5 * float(t[-1]), float(t[-1]))
        stick = 0.05 * case.omega_td if case.stick_speed is None else case.stick_speed
        slip = 0.5 * case.omega_td if case.slip_speed is None else case.slip_speed
        measures = measure_stick_slip(t, M, y, win, stick, slip)
    if snap.snaps:
        xi_c, xi_n = reader[0], reader[1]
        tp = np.array([s[0] for s in snap.snaps])
        vp = np.array([s[1] for s in snap.snaps])
        st = grid.t[np.array(snap.snap_k)]
    else:
        xi_c = xi_n = st = np.zeros(0)
        tp = vp = np.zeros((0, 0))
    params = dict(plant.params()) if hasattr(plant, "params") else {}
    params.update({"steps": grid.n, "dt": grid.h, "solver": case.solver, "kappa": kappa})
    return FieldCaseResult(case=case, t=np.asarray(t), motor_torque=M, top_speed=np.asarray(z), bit_speed=np.asarray(y),
                           target=np.asarray(r), analytics=analytics, measures=measures, plant=type(plant).__name__,
                           cells=getattr(plant, "cells", None), snap_t=st, xi_torque=xi_c, xi_speed=xi_n,
                           torque_profiles=tp, speed_profiles=vp, failed=failed, reason=reason, params=params)
