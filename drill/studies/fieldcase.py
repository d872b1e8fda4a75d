"""Field case: the off-bottom start-up of a deviated well under a PI top drive (Aarsnes & Shor 2018).

A :class:`FieldCase` is a :class:`drill.model.wellbore.Wellbore` (survey, pipe + collars, friction
factors) with a top drive (rotor inertia J_t, PI speed loop kp, ki on a set-point ω_TD reached through
a first-order filter, r(t) = ω_TD (1 − e^{−t/τ_f})) and the bit off bottom (bit torque zero:
``monotone.laws.Zero``).  :func:`run_fieldcase` simulates the start-up from rest on a plant of the
registry (``solver="layered"``, the default: exact transport on the sections with the rotor;
``solver="pde"``: the staggered implicit-Euler plant on ``cells`` cells) with the
closed loop of :mod:`drill.control.closed_loop` and stores the torque and speed profiles along the
string at a stride; :class:`FieldCaseResult` holds the motor torque −u, the top and bit speeds, the
profiles, the analytics of :mod:`drill.studies.startup` and the measured band, period and stuck
fraction (:func:`drill.studies.startup.measure_stick_slip`), and says whether the run failed
(non-finite, a solver failure, or diverged: a speed beyond ``DIVERGED_SPEED`` × ω_TD or a motor torque
beyond ``DIVERGED_TORQUE`` × τ_m).

TOML schema (``experiments/configs/well_b.toml``; every key is checked, errors name it)::

    title = "..."
    [wellbore]
    md = [0.0, 500.0, 1600.0, 2500.0]           # survey stations [m]
    inclination_deg = [0.0, 0.0, 60.0, 60.0]
    # azimuth_deg = [...]                        # optional (minimum curvature)
    mud_density = 0.0                            # kg/m³ (buoyancy), optional
    gravity = 9.81                               # m/s², optional (9.80665)
    collars = "averaged"                         # or "pieces": sections with pieces are split
    [[wellbore.sections]]                        # from the top down
    name = "drill pipe"
    length = 2270.0
    outer_diameter = 0.146529
    inner_diameter = 0.123024
    density = 7850.0
    shear_modulus = 61e9
    fill = true                                  # this section takes up the length change of "pieces"
    [[wellbore.sections]]
    name = "collars"
    length = 230.0                               # the averaged section's length
    shear_modulus = 67e9
    pieces = [{ length = 48.70, outer_diameter = 0.150473, inner_diameter = 0.096207 }, ...]
    [field]
    mu_static = 0.3
    f_rat = 0.65                                 # kinetic/static
    law = "stribeck"                             # or "coulomb" (kinetic level, monotone)
    v_scale = 0.5                                # rad/s, the drop's velocity scale (stribeck)
    viscous = 0.0                                # N m s/m per metre
    side_force = "soft"                          # or "johancsik"
    bit_inertia = 1.0                            # kg m²
    top_inertia = 2900.0                         # kg m²
    kp = 38e3                                    # N m per rad/s
    ki = 100e3                                   # N m per rad
    rpm = 40.0                                   # set-point
    filter_time = 1.0                            # s
    [numerics]
    T = 60.0
    dt = 4e-3
    solver = "layered"                           # or "pde" (with cells)
    cells = 250
    [output]
    window = [30.0, 60.0]                        # measurement window [s] (default: the second half)
    stick_speed = 0.05                           # rad/s: |bit speed| below this counts as stuck
    snapshot_every = 0.05                        # s between stored profiles
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from drill.model.wellbore import STANDARD_GRAVITY, Survey, Tubular, Wellbore, average_tubulars
from drill.studies.config import check_keys, read_number, read_string
from drill.studies.startup import StartupAnalytics, StickSlipMeasures, measure_stick_slip, startup_analytics

__all__ = ["FieldCase", "FieldCaseResult", "run_fieldcase", "load_fieldcase", "parse_fieldcase",
           "DIVERGED_SPEED", "DIVERGED_TORQUE"]

#: a run whose top or bit speed exceeds DIVERGED_SPEED × ω_TD has diverged (counted failed)
DIVERGED_SPEED = 20.0
#: a run whose motor torque exceeds DIVERGED_TORQUE × τ_m has diverged (counted failed)
DIVERGED_TORQUE = 20.0
RPM = 2.0 * math.pi / 60.0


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
    stick_speed: float = 0.05
    snapshot_every: float = 0.05
    title: str = ""

    @property
    def omega_td(self) -> float:
        """The top-drive set-point ω_TD [rad/s]."""
        return self.rpm * RPM

    def model(self, friction: bool = True):
        """The :class:`drill.DrillString`: the wellbore's sections (ρ_steel J_p, G J_p; Γ = 1), the
        friction law along the string (none with ``friction=False``), the top rotor J_t, the bit off
        bottom (zero bit torque)."""
        from drill.model.drill_string import DrillString
        from monotone.laws import Zero

        fd = self.wellbore.distributed_friction(self.law, self.viscous) if friction else None
        return DrillString.from_sections(self.wellbore.sections(), bit_inertia=self.bit_inertia, Gamma=1.0,
                                         bit_friction=Zero(), distributed_friction=fd, top_inertia=self.top_inertia)

    def target(self):
        """r(t) = ω_TD (1 − e^{−t/τ_f}): the set-point through the first-order filter."""
        w, tf = self.omega_td, self.filter_time
        return lambda t: w * (1.0 - np.exp(-np.asarray(t, float) / tf))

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

    def _keep(self, k):
        if self._read is not None:
            self.snap_k.append(k)
            self.snaps.append(self._read())


def run_fieldcase(case: FieldCase, **overrides) -> FieldCaseResult:
    """Simulate the start-up of ``case`` (fields of the case can be overridden: T, dt, cells, solver,
    ...).  A solver failure or a non-finite value ends the run as failed (the partial series kept); the
    model's own refusals (bad input, a law the plant does not take) raise ValueError."""
    from drill.budget import check_run
    from drill.control.closed_loop import _as_hist, _run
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
    try:
        res = _run(law, snap, _as_hist(None, 0.0))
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
        measures = measure_stick_slip(t, M, y, win, case.stick_speed)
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


# ----------------------------------------------------------------------------------------------
# the TOML file
# ----------------------------------------------------------------------------------------------
_TOP = ("title", "wellbore", "field", "numerics", "output")
_WELLBORE = ("md", "inclination_deg", "azimuth_deg", "mud_density", "gravity", "collars", "sections")
_SECTION = ("name", "length", "outer_diameter", "inner_diameter", "density", "shear_modulus", "fill", "pieces")
_PIECE = ("name", "length", "outer_diameter", "inner_diameter")
_FIELD = ("mu_static", "f_rat", "law", "v_scale", "viscous", "side_force", "bit_inertia", "top_inertia", "kp", "ki",
          "rpm", "filter_time", "bit_tension")
_NUMERICS = ("T", "dt", "cells", "solver")
_OUTPUT = ("window", "stick_speed", "snapshot_every")


def _numbers(d: Mapping, key: str, where: str) -> list[float]:
    v = d.get(key)
    if not isinstance(v, list) or len(v) < 2:
        raise ValueError(f"{where}.{key} must be an array of at least 2 numbers")
    return [float(read_number({key: x}, key, f"{where}[{i}]")) for i, x in enumerate(v)]


def _tubulars(wb: Mapping, mud: float) -> list[Tubular]:
    secs = wb.get("sections")
    if not isinstance(secs, list) or not secs:
        raise ValueError("wellbore.sections must be a non-empty array of tables ([[wellbore.sections]])")
    mode = read_string(wb, "collars", "wellbore", choices=("averaged", "pieces"), required=False, default="averaged")
    out, fill_idx, fill_n = [], None, 0
    for i, s in enumerate(secs):
        w = f"wellbore.sections[{i}]"
        if not isinstance(s, Mapping):
            raise ValueError(f"{w} must be a table")
        check_keys(s, _SECTION, w)
        name = s.get("name", "")
        if not isinstance(name, str):
            raise ValueError(f"{w}.name must be a string")
        length = float(read_number(s, "length", w, cond=">0"))
        rho = float(read_number(s, "density", w, required=False, default=7850.0, cond=">0"))
        G = float(read_number(s, "shear_modulus", w, cond=">0"))
        fill = s.get("fill", False)
        if not isinstance(fill, bool):
            raise ValueError(f"{w}.fill must be true or false")
        if fill:
            fill_idx, fill_n = len(out), fill_n + 1
        if "pieces" in s:
            for k in ("outer_diameter", "inner_diameter"):
                if k in s:
                    raise ValueError(f"{w}: give either pieces or {k}, not both")
            ps = s["pieces"]
            if not isinstance(ps, list) or not ps:
                raise ValueError(f"{w}.pieces must be a non-empty array of tables")
            pieces = []
            for j, p in enumerate(ps):
                pw = f"{w}.pieces[{j}]"
                if not isinstance(p, Mapping):
                    raise ValueError(f"{pw} must be a table")
                check_keys(p, _PIECE, pw)
                pieces.append(Tubular(float(read_number(p, "length", pw, cond=">0")),
                                      float(read_number(p, "outer_diameter", pw, cond=">0")),
                                      float(read_number(p, "inner_diameter", pw, cond=">=0")), rho, G, mud,
                                      name=str(p.get("name", f"{name} {j + 1}"))))
            if mode == "averaged":
                out.append(average_tubulars(pieces, length=length, name=name))
            else:
                out.extend(pieces)
        else:
            out.append(Tubular(length, float(read_number(s, "outer_diameter", w, cond=">0")),
                               float(read_number(s, "inner_diameter", w, required=False, default=0.0, cond=">=0")),
                               rho, G, mud, name=name))
    if fill_n > 1:
        raise ValueError("wellbore.sections: at most one section may have fill = true")
    if mode == "pieces" and fill_idx is not None:
        nominal = sum(float(s["length"]) for s in secs)
        change = sum(t.length for t in out) - nominal
        f = out[fill_idx]
        if not f.length - change > 0:
            raise ValueError(f"wellbore.sections[{fill_idx}] (fill) cannot take up {change:g} m of length")
        out[fill_idx] = replace(f, length=f.length - change)
    return out


def parse_fieldcase(data: Mapping, source: str = "<string>") -> FieldCase:
    """A :class:`FieldCase` from a TOML dict (module docstring); errors name the key."""
    if not isinstance(data, Mapping):
        raise ValueError("the configuration must be a TOML table")
    check_keys(data, _TOP, "top level")
    title = data.get("title", "")
    if not isinstance(title, str):
        raise ValueError("title must be a string")
    wb = data.get("wellbore")
    if not isinstance(wb, Mapping):
        raise ValueError("missing table [wellbore]")
    check_keys(wb, _WELLBORE, "wellbore")
    md = _numbers(wb, "md", "wellbore")
    inc = _numbers(wb, "inclination_deg", "wellbore")
    az = _numbers(wb, "azimuth_deg", "wellbore") if "azimuth_deg" in wb else None
    mud = float(read_number(wb, "mud_density", "wellbore", required=False, default=0.0, cond=">=0"))
    g = float(read_number(wb, "gravity", "wellbore", required=False, default=STANDARD_GRAVITY, cond=">0"))
    survey = Survey(md, inc, az)
    tubulars = _tubulars(wb, mud)
    fd = data.get("field")
    if not isinstance(fd, Mapping):
        raise ValueError("missing table [field]")
    check_keys(fd, _FIELD, "field")
    num = lambda k, d, c=">0": float(read_number(fd, k, "field", required=False, default=d, cond=c))  # noqa: E731
    f_rat = num("f_rat", 1.0)
    law = read_string(fd, "law", "field", choices=("coulomb", "stribeck"), required=False,
                      default="coulomb" if f_rat == 1.0 else "stribeck")
    wellbore = Wellbore(survey, tubulars, mu_static=float(read_number(fd, "mu_static", "field", cond=">=0")),
                        f_rat=f_rat, v_scale=num("v_scale", 0.5),
                        form=read_string(fd, "side_force", "field", choices=("soft", "johancsik"), required=False,
                                         default="soft"),
                        bit_tension=float(read_number(fd, "bit_tension", "field", required=False, default=0.0)), g=g)
    nm = data.get("numerics", {})
    if not isinstance(nm, Mapping):
        raise ValueError("numerics must be a table")
    check_keys(nm, _NUMERICS, "numerics")
    out = data.get("output", {})
    if not isinstance(out, Mapping):
        raise ValueError("output must be a table")
    check_keys(out, _OUTPUT, "output")
    window = None
    if "window" in out:
        w = _numbers(out, "window", "output")
        if len(w) != 2 or not w[0] < w[1]:
            raise ValueError(f"output.window must be [t0, t1] with t0 < t1, got {out['window']!r}")
        window = (w[0], w[1])
    from drill.numerics.plant import solver_names

    T = float(read_number(nm, "T", "numerics", required=False, default=60.0, cond=">0"))
    cells = nm.get("cells", 250)
    if cells is not None:
        cells = int(read_number(nm, "cells", "numerics", required=False, default=250, cond=">=1", integer=True))
    return FieldCase(wellbore=wellbore, top_inertia=num("top_inertia", 2900.0, ">=0"), bit_inertia=num("bit_inertia", 1.0),
                     kp=num("kp", 38e3, ">=0"), ki=num("ki", 100e3, ">=0"), rpm=num("rpm", 40.0),
                     filter_time=num("filter_time", 1.0), law=law, viscous=num("viscous", 0.0, ">=0"), T=T,
                     dt=float(read_number(nm, "dt", "numerics", required=False, default=4e-3, cond=">0")), cells=cells,
                     solver=read_string(nm, "solver", "numerics", choices=solver_names(), required=False,
                                        default="layered"),
                     window=window,
                     stick_speed=float(read_number(out, "stick_speed", "output", required=False, default=0.05,
                                                   cond=">0")),
                     snapshot_every=float(read_number(out, "snapshot_every", "output", required=False, default=0.05,
                                                      cond=">0")),
                     title=title)


def load_fieldcase(path: str) -> FieldCase:
    """Read and validate a field-case TOML file (module docstring)."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ValueError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path} is not valid TOML: {exc}") from None
    try:
        return parse_fieldcase(data, source=str(path))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


# ----------------------------------------------------------------------------------------------
# the command's study: run, write, report
# ----------------------------------------------------------------------------------------------
#: ``--quick``: a coarse grid and a short horizon (the same physics; for a smoke test)
QUICK = dict(T=20.0, dt=0.01, cells=50)


def fieldcase_study(config: str, out: str, *, quick: bool = False, **overrides) -> tuple[dict, FieldCaseResult]:
    """``drill fieldcase CONFIG --out DIR``: run the case of ``config`` (a TOML path or a
    :class:`FieldCase`) and write to ``out`` (one output set, :func:`drill._io.output_set`):
    ``summary.json`` (analytics, measured band, period, stuck fraction, the plant, the status),
    ``timeseries.csv`` (t, motor torque, top and bit speed, set-point), ``profiles.npz`` (the stored
    profiles), ``startup.png`` and ``profiles.png``.  Returns (summary, result); a failed run is written
    too (status "failed" and the reason) — the command then exits 1."""
    import json
    import os

    from drill._io import atomic_write, output_lock, output_set, write_csv
    from drill.plotting.fieldcase import plot_profiles, plot_startup

    case = config if isinstance(config, FieldCase) else load_fieldcase(config)
    kw = dict(QUICK) if quick else {}
    if quick and case.window is not None:
        kw["window"] = None
    kw.update({k: v for k, v in overrides.items() if v is not None})
    res = run_fieldcase(case, **kw)
    summary = res.summary()
    summary["quick"] = bool(quick)
    with output_lock(out, "drill fieldcase"), output_set(out) as stage:
        with atomic_write(os.path.join(stage, "summary.json"), "w") as fh:
            json.dump(summary, fh, indent=2, default=str)
        cols = ("t_s", "motor_torque_Nm", "top_speed_rad_s", "bit_speed_rad_s", "target_rad_s")
        data = (res.t, res.motor_torque, res.top_speed, res.bit_speed, res.target)
        write_csv(os.path.join(stage, "timeseries.csv"),
                  [dict(zip(cols, map(float, row))) for row in zip(*data)], cols)
        np.savez_compressed(os.path.join(stage, "profiles.npz"), t=res.snap_t, xi_torque=res.xi_torque,
                            xi_speed=res.xi_speed, torque=res.torque_profiles, speed=res.speed_profiles)
        if res.t.size > 1:
            plot_startup(res, os.path.join(stage, "startup.png"))
            plot_profiles(res, os.path.join(stage, "profiles.png"))
    return summary, res
