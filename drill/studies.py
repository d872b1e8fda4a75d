"""Research studies on the drill string: mesh-refinement convergence, stick-slip, field scale,
config sweeps, and the paper-reproduction report.

Every study is a plain function returning a plain result object (arrays, rows) and writing CSV /
JSON files; the figures are drawn by :mod:`drill.study_plots` (computing and plotting are
separate).  The sweeping studies run their cases through :func:`drill.sweep.run_sweep` (local
process pool or Dask, resumable, one CSV row per finished case).

Time marching
-------------
The studies drive the implicit one-step map :class:`drill.stepper.Stepper` (each step one
resolvent, scheme (2.2)) on the staggered grid :class:`drill.grid.StaggeredGrid` directly, so
that they can (i) record the full discrete state x = (τ, L, L_b) at chosen times (energy-norm
errors, norm (3.3)) and (ii) close the top boundary with a rotary-table drive (stick-slip).
"""
from __future__ import annotations

import itertools
import json
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ._io import atomic_write
from .timegrid import TimeGrid
from .config import Torque, build_friction, load_config, parse_config
from .sweep import SweepResult, run_sweep

__all__ = [
    "march", "RotaryDrive", "ConvergenceSpec", "ConvergenceResult", "convergence_study",
    "convergence_from_config", "project_state", "exact_state", "energy_distance",
    "StickSlipResult", "stickslip_study", "classify_regime", "creep_velocity", "cycle_period",
    "fieldscale_study", "run_config", "config_sweep", "paper_report",
]


# ==============================================================================================
# time marching on the staggered grid
# ==============================================================================================
@dataclass(frozen=True)
class RotaryDrive:
    """A rotary table turning at speed Ω that drives the top through a torsional spring k_s and
    damper c_s, with a motor torque limit u_max (stall):

        M(t) = sat_{u_max}( k_s (Ω t − φ(0,t)) + c_s (Ω − z(t)) ),     u = G φ_ξ(0,t) = −M(t)

    (negative torque spins the bit positively, paper (1.1)).  In the step t_{k−1} → t_k the
    spring angle is φ(0,t_k) = φ(0,t_{k−1}) + h z_k, so the unsaturated torque is affine in z_k:
    u_k = −k_s(Ω t_k − φ_{k−1}) − c_s Ω + (k_s h + c_s) z_k, an *implicit* top impedance
    k_s h + c_s ≥ 0 (a dissipative, monotone top condition).  When the trial step's torque
    exceeds u_max the step is redone with u_k = ∓u_max.
    """

    Omega: float
    k_s: float = 1.0
    c_s: float = 0.2
    u_max: float = 1.0

    def __post_init__(self):
        for name in ("k_s", "c_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"RotaryDrive.{name} must be finite and >= 0, got {getattr(self, name)}")
        if not (math.isfinite(self.u_max) and self.u_max > 0):
            raise ValueError(f"RotaryDrive.u_max must be finite and > 0, got {self.u_max}")
        if not math.isfinite(self.Omega):
            raise ValueError(f"RotaryDrive.Omega must be finite, got {self.Omega}")


@dataclass
class March:
    """Output of :func:`march`: time series, sampled states, the grid, cost."""

    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    u: np.ndarray
    sample_t: np.ndarray
    samples: np.ndarray          # (len(sample_t), dim) discrete states x = (τ, L, L_b)
    grid: Any
    wall_s: float
    iterations: int


def march(model, T: float, dt: float, cells: int, *, torque: Callable | None = None,
          drive: RotaryDrive | None = None, scheme: str = "euler", theta: float = 0.5,
          solver: str = "fast", sample_every: float | None = None) -> March:
    """Integrate the discrete drill string (staggered grid, implicit θ-scheme; θ = 1 is the
    paper's implicit Euler (2.2)) on [0, T] with step dt (T/dt must be an integer) under a top
    torque ``torque(t)`` or a :class:`RotaryDrive`.  States are recorded at multiples of
    ``sample_every`` (which must be a multiple of dt)."""
    from .grid import StaggeredGrid
    from .stepper import Stepper

    if (torque is None) == (drive is None):
        raise ValueError("march needs exactly one of torque= or drive=")
    n = _steps(T, dt, "dt")
    every = n if sample_every is None else _steps(sample_every, dt, "dt (sample_every / dt)")
    if n % every:
        raise ValueError(f"sample_every must divide T: T/sample_every = {T / sample_every:.12g}")
    g = StaggeredGrid(model, cells)
    st = Stepper(g, scheme=scheme, theta=theta, solver=solver)
    h = T / n
    y = np.empty(n + 1)
    z = np.empty(n + 1)
    u = np.empty(n + 1)
    samples = np.empty((n // every + 1, g.dim))
    if drive is None:
        u0 = float(torque(0.0))
        s = st.initial_state(u0=u0)
    else:
        s = st.initial_state(u0=-_sat(drive.c_s * drive.Omega, drive.u_max))
    y[0], z[0], u[0] = s.y, s.z, s.traction
    samples[0] = s.x
    phi_top = 0.0
    its = 0
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        tk = k * h
        if drive is None:
            s = st.step(s, tk, float(torque(tk)))
        else:
            imp = drive.k_s * h + drive.c_s
            trial = st.step(s, tk, -drive.k_s * (drive.Omega * tk - phi_top) - drive.c_s * drive.Omega,
                            impedance=imp)
            if abs(trial.traction) > drive.u_max:
                trial = st.step(s, tk, math.copysign(drive.u_max, trial.traction))
            s = trial
            phi_top += h * s.z
        its += s.iterations
        y[k], z[k], u[k] = s.y, s.z, s.traction
        if k % every == 0:
            samples[k // every] = s.x
    wall = time.perf_counter() - t0
    return March(t=h * np.arange(n + 1), y=y, z=z, u=u, sample_t=h * every * np.arange(n // every + 1),
                 samples=samples, grid=g, wall_s=wall, iterations=its)


def _sat(x: float, m: float) -> float:
    return max(-m, min(m, x))


def _steps(T: float, dt: float, what: str) -> int:
    """T/dt, validated by :meth:`drill.timegrid.TimeGrid.step_count` (T an integer multiple of dt)."""
    return TimeGrid.step_count(T, dt, rule="exact", what=what)[2]


# ==============================================================================================
# energy-norm distances between discrete states and to the exact solution
# ==============================================================================================
def _interval_average(a: np.ndarray, b: np.ndarray, f: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Averages over coarse intervals [A_j, B_j] of the piecewise-constant function equal to f_i
    on the fine intervals [a_i, b_i] (exact L² projection onto piecewise constants)."""
    out = np.zeros(A.size)
    for j in range(A.size):
        ov = np.clip(np.minimum(b, B[j]) - np.maximum(a, A[j]), 0.0, None)
        out[j] = np.dot(ov, f) / (B[j] - A[j])
    return out


def _dual_intervals(g) -> tuple[np.ndarray, np.ndarray]:
    x = g.xi_nodes
    lo = np.concatenate([[x[0]], 0.5 * (x[:-2] + x[1:-1])])
    hi = 0.5 * (x[:-1] + x[1:])
    return lo, hi


def project_state(x_fine: np.ndarray, fine, coarse) -> np.ndarray:
    """The L² projection of a fine-grid state onto the coarse grid's space: strain averaged over
    the coarse cells, momentum density averaged over the coarse dual cells, the bit momentum
    unchanged (the grids must cover the same string)."""
    tau, L, Lb = fine.split(x_fine)
    xc, xf = coarse.xi_nodes, fine.xi_nodes
    tau_c = _interval_average(xf[:-1], xf[1:], tau, xc[:-1], xc[1:])
    lo_f, hi_f = _dual_intervals(fine)
    lo_c, hi_c = _dual_intervals(coarse)
    L_c = _interval_average(lo_f, hi_f, L, lo_c, hi_c)
    return coarse.join(tau_c, L_c, Lb)


def energy_distance(x: np.ndarray, x_ref: np.ndarray, grid) -> float:
    """‖x − x_ref‖ in the discrete energy norm (3.3) of ``grid``."""
    d = np.asarray(x, float) - np.asarray(x_ref, float)
    return float(np.sqrt(max(grid.X.inner(d, d), 0.0)))


class ExactSolution:
    """The exact solution of the uniform string with F_d = 0 from a (fine) characteristics run:
    the Riemann invariants w± = v ± cτ are transported exactly (drill.characteristics), so

        w⁻(ξ,t) = w⁻(0, t − ξ/c)  (t ≥ ξ/c),   w⁻₀(ξ − ct) otherwise,
        w⁺(ξ,t) = w⁺(ℓ, t − (ℓ−ξ)/c)  (t ≥ (ℓ−ξ)/c),   w⁺₀(ξ + ct) otherwise,

    with w⁻(0,t) = z − (c/G)u, w⁺(ℓ,t) = 2y − w⁻(ℓ,t); v = (w⁺ + w⁻)/2, τ = (w⁺ − w⁻)/(2c).
    The boundary histories are interpolated linearly from the run (dt_ref ≪ the meshes tested).
    """

    def __init__(self, model, torque, T: float, dt_ref: float):
        from . import characteristics

        self.model = model
        self.rho, self.G = float(model.density(np.array([0.0]))[0]), float(model.shear_modulus(np.array([0.0]))[0])
        self.c = math.sqrt(self.G / self.rho)
        self.ell = model.length
        r = characteristics.simulate(model, torque=torque, T=T, dt=dt_ref)
        self.result = r
        self.t = r.t
        self.w_top = r.z - (self.c / self.G) * r.u                  # w⁻(0, t)
        w_in = np.array([self.w_minus(self.ell, tk, _bit=True) for tk in r.t])
        self.w_bit = 2.0 * r.y - w_in                               # w⁺(ℓ, t)

    def _w0(self, xi, sign):
        m = self.model
        xi = np.asarray(xi, float)
        return m.initial_velocity(xi) + sign * self.c * m.initial_strain(xi)

    def w_minus(self, xi, t, _bit=False):
        xi = np.asarray(xi, float)
        s = t - xi / self.c
        past = s >= 0
        out = np.where(past, np.interp(np.maximum(s, 0.0), self.t, self.w_top),
                       self._w0(np.clip(xi - self.c * t, 0.0, self.ell), -1.0))
        return float(out) if _bit else out

    def w_plus(self, xi, t):
        xi = np.asarray(xi, float)
        s = t - (self.ell - xi) / self.c
        past = s >= 0
        return np.where(past, np.interp(np.maximum(s, 0.0), self.t, self.w_bit),
                        self._w0(np.clip(xi + self.c * t, 0.0, self.ell), +1.0))

    def fields(self, xi, t):
        wp, wm = self.w_plus(xi, t), self.w_minus(xi, t)
        return 0.5 * (wp + wm), (wp - wm) / (2 * self.c)       # v, τ

    def y(self, t):
        return np.interp(t, self.t, self.result.y)


def exact_state(ex: ExactSolution, grid, t: float, quad: int = 8) -> np.ndarray:
    """The L² projection of the exact state at time t onto ``grid``: strain averaged over the
    cells and momentum density over the dual cells (``quad``-point midpoint rule per interval;
    the fields are piecewise smooth), the exact bit momentum J y(t)."""
    s = (np.arange(quad) + 0.5) / quad
    xn = grid.xi_nodes
    pts = xn[:-1, None] + s[None, :] * (xn[1:] - xn[:-1])[:, None]
    _, tau = ex.fields(pts.ravel(), t)
    tau_c = tau.reshape(pts.shape).mean(axis=1)
    lo, hi = _dual_intervals(grid)
    pd = lo[:, None] + s[None, :] * (hi - lo)[:, None]
    v, _ = ex.fields(pd.ravel(), t)
    L = (ex.rho * v).reshape(pd.shape).mean(axis=1)
    return grid.join(tau_c, L, grid.J * float(ex.y(t)))


# ==============================================================================================
# mesh-refinement convergence study
# ==============================================================================================
_PATHS = ("time", "space", "joint")
_DATA = ("smooth", "rough")
_REFS = ("auto", "characteristics", "self")


@dataclass
class ConvergenceSpec:
    """The [convergence] table.

    refine: subset of ("time", "space", "joint"); data: subset of ("smooth", "rough");
    reference: "characteristics" (exact, uniform string with F_d = 0), "self" (the finest run)
    or "auto"; levels, ratio: meshes per path, each refining by ``ratio``; quick_levels: levels
    with --quick; dt0, cells0, T: the coarsest mesh and the horizon (from [numerics]).

    Data: "smooth" = the configured model with zero initial data and the torque replaced by the
    C¹ ramp u(t) = U s(t/t_r), s(x) = 3x² − 2x³ (U, t_r of a ramp torque): compatible data with
    u ∈ W^{2,∞}, the strong solutions of Thm 3.4 (a).  "rough" = in addition a discontinuous
    initial state (v₀ = V·1[ξ < ℓ/3], τ₀ = S·1[ξ > 2ℓ/3], V = |U|, S = U/(2G(0))), L² but not in
    dom(D_f): generalised solutions, Thm 3.4 (b).
    """

    refine: tuple[str, ...] = _PATHS
    data: tuple[str, ...] = _DATA
    reference: str = "auto"
    levels: int = 4
    ratio: int = 2
    quick_levels: int = 3
    T: float = 4.0
    dt0: float = 0.02
    cells0: int = 16
    scheme: str = "euler"

    @classmethod
    def from_table(cls, table: Mapping | None, numerics: Mapping, where: str = "convergence") -> "ConvergenceSpec":
        from .config import _num, _str, _unknown

        table = dict(table or {})
        _unknown(table, ("refine", "data", "reference", "levels", "ratio", "quick_levels"), where)
        kw: dict[str, Any] = {}
        for key, allowed in (("refine", _PATHS), ("data", _DATA)):
            if key in table:
                v = table[key]
                if isinstance(v, str):
                    v = [v]
                if not isinstance(v, list) or not v:
                    raise ValueError(f"{where}.{key} must be a non-empty list of {', '.join(allowed)}")
                for x in v:
                    if x not in allowed:
                        raise ValueError(f"{where}.{key} entry '{x}' is not one of {', '.join(allowed)}")
                kw[key] = tuple(v)
        if "reference" in table:
            kw["reference"] = _str(table, "reference", where, choices=_REFS)
        for key in ("levels", "ratio", "quick_levels"):
            if key in table:
                v = _num(table, key, where, integer=True)
                if v < 2:
                    raise ValueError(f"{where}.{key} must be >= 2, got {v}")
                kw[key] = int(v)
        kw["T"] = float(numerics["T"])
        kw["dt0"] = float(numerics["dt"])
        kw["cells0"] = int(numerics["cells"])
        kw["scheme"] = numerics.get("scheme", "euler")
        return cls(**kw)


def _smooth_torque(torque: Torque) -> Torque:
    if torque.form == "ramp":
        return Torque(form="smooth_ramp", value=torque.value, ramp_time=torque.ramp_time, start=torque.start)
    return torque


def _rough_initial(model, U: float):
    ell = model.length
    G0 = float(model.shear_modulus(np.array([0.0]))[0])
    V, S = abs(U) if U else 1.0, (U if U else 1.0) / (2 * G0)
    return (lambda xi: np.where(np.asarray(xi) < ell / 3, V, 0.0),
            lambda xi: np.where(np.asarray(xi) > 2 * ell / 3, S, 0.0))


def _with_data(model_builder: Callable, data: str, U: float):
    m = model_builder()
    if data == "smooth":
        return m
    v0, tau0 = _rough_initial(m, U)
    return model_builder(initial_velocity=v0, initial_strain=tau0, initial_bit_velocity=0.0)


def _conv_case(p: dict) -> dict:
    """One run of the convergence study (a sweep case): errors of one mesh against its
    reference (worker side; rebuilds everything from plain parameters)."""
    cfg = parse_config(json.loads(p["config_json"]))
    spec = ConvergenceSpec(**json.loads(p["spec_json"]))
    torque = _smooth_torque(cfg.torque)
    U = torque.value if torque.form in ("ramp", "smooth_ramp", "constant", "step") else torque.amplitude
    builder = _model_builder(cfg)
    model = _with_data(builder, p["data"], U)
    T, every = spec.T, spec.dt0
    run = march(model, T, p["dt"], p["cells"], torque=torque, scheme=spec.scheme, sample_every=every)
    if p["ref_kind"] == "characteristics":
        ex = _exact_cache(p, model, torque, T)
        errs = [energy_distance(x, exact_state(ex, run.grid, t), run.grid) for t, x in zip(run.sample_t, run.samples)]
        yerr = np.abs(run.y - ex.y(run.t))
    else:
        ref = _self_ref_cache(p, model, torque, spec, T, every)
        errs = [energy_distance(x, project_state(xr, ref.grid, run.grid), run.grid)
                for x, xr in zip(run.samples, ref.samples)]
        stride = int(round(p["dt"] / p["ref_dt"]))
        yerr = np.abs(run.y - ref.y[::stride][: run.y.size])
    xnorm = max(energy_distance(x, 0 * x, run.grid) for x in run.samples)
    return {"error": float(max(errs)), "error_y": float(np.max(yerr)), "rel_error": float(max(errs) / max(xnorm, 1e-300)),
            "wall_s": run.wall_s, "steps": int(run.t.size - 1)}


_EXACT: dict[str, ExactSolution] = {}
_SELF: dict[str, March] = {}


def _self_ref_cache(p, model, torque, spec, T, every) -> "March":
    key = f"{p['config_json']}|{p['data']}|{p['ref_dt']}|{p['ref_cells']}"
    if key not in _SELF:
        if len(_SELF) > 2:
            _SELF.clear()
        _SELF[key] = march(model, T, p["ref_dt"], p["ref_cells"], torque=torque, scheme=spec.scheme,
                           sample_every=every)
    return _SELF[key]


def _exact_cache(p, model, torque, T) -> ExactSolution:
    key = f"{p['config_json']}|{p['data']}|{p['ref_dt']}"
    if key not in _EXACT:
        _EXACT.clear()
        _EXACT[key] = ExactSolution(model, torque, T, p["ref_dt"])
    return _EXACT[key]


def _model_builder(cfg):
    """A function (**overrides) -> DrillString for the configured model (initial data overrides)."""
    from .model import DrillString

    m = cfg.model

    def build(**over):
        base = cfg.build_model()
        if not over:
            return base
        kw = dict(bit_inertia=base.bit_inertia, Gamma=base.Gamma, bit_friction=base.bit_friction,
                  distributed_friction=base.distributed_friction, **over)
        if base.sections is not None:
            return DrillString.from_sections(list(base.sections), **kw)
        return DrillString(length=base.length, density=float(m["density"]), shear_modulus=float(m["shear_modulus"]), **kw)
    return build


@dataclass
class ConvergenceResult:
    """Rows (path, data, level, dt, cells, error, error_y, order, order_y, ...) of a study."""

    rows: list[dict]
    reference: str
    csv_path: str = ""
    png_path: str = ""
    sweep: SweepResult | None = None

    def table(self) -> str:
        head = f"{'path':6} {'data':6} {'dt':>9} {'cells':>6} {'error':>10} {'order':>6} {'error_y':>10} {'order_y':>7} {'wall_s':>7}"
        lines = [f"reference: {self.reference}", head]
        for r in self.rows:
            lines.append(f"{r['path']:6} {r['data']:6} {r['dt']:9.3g} {r['cells']:6d} {r['error']:10.3e} "
                         f"{_f(r['order']):>6} {r['error_y']:10.3e} {_f(r['order_y']):>7} {r['wall_s']:7.3f}")
        return "\n".join(lines)

    def orders(self, path: str, data: str, which: str = "order") -> np.ndarray:
        return np.array([r[which] for r in self.rows if r["path"] == path and r["data"] == data], float)


def _f(x) -> str:
    return "" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.2f}"


def convergence_study(cfg, out: str, *, quick: bool = False, workers: int | None = None, dask=None,
                      resume: bool = False, overwrite: bool = False, progress: bool = True,
                      plots: bool = True) -> ConvergenceResult:
    """Mesh-refinement study (Def. 2.4 topology: sup_t in the energy norm (3.3)) for a validated
    open-loop :class:`~drill.config.RunConfig` with a [convergence] table.

    For each path (time: dt_i = dt0/r^i at the finest cells, against the same cells at
    dt_fine/r², i.e. the time error of the scheme; space: cells_i = cells0 r^i at the fixed
    step dt_fine/r, against cells_fine·r² at the same step, i.e. the space error; joint: both
    refined together, against the exact solution or the run refined twice more) and
    each data kind, it measures E = max over the sample times t = k·dt0 of ‖x_h(t) − P x(t)‖_X
    (P the L² projection onto the mesh's space, :func:`project_state` / :func:`exact_state`)
    and E_y = max_k |y_k − y(t_k)| (all steps of the mesh), and the observed orders
    log(E_{i−1}/E_i)/log r.  The joint reference is the exact characteristics solution
    (:class:`ExactSolution`; uniform string, F_d = 0) or, by self-refinement, the run with
    dt_fine/r², cells_fine·r² (variable coefficients, F_d ≠ 0).
    """
    if cfg.torque is None or cfg.controller is not None or cfg.preset is not None:
        raise ValueError("the convergence study needs an open-loop [model] + [torque] configuration")
    spec = ConvergenceSpec.from_table(cfg.convergence, cfg.numerics)
    L = spec.quick_levels if quick else spec.levels
    if quick:
        spec.T = min(spec.T, 2.0)
        spec.T = spec.dt0 * round(spec.T / spec.dt0)
    model = cfg.build_model()
    exact_ok = model.is_uniform and model.distributed_friction is None
    if spec.reference == "characteristics" and not exact_ok:
        raise ValueError("convergence.reference = 'characteristics' needs a uniform string with F_d = 0 "
                         "(Thm 3.5); use 'self' (self-refinement) for variable coefficients or F_d != 0")
    ref_kind = ("characteristics" if exact_ok else "self") if spec.reference == "auto" else spec.reference
    r = spec.ratio
    cfg_json = json.dumps(_config_dict(cfg))
    spec_json = json.dumps(spec.__dict__)
    cases = []
    dt_fine = spec.dt0 / r ** (L - 1)
    cells_fine = spec.cells0 * r ** (L - 1)
    for path in spec.refine:
        for data in spec.data:
            for i in range(L):
                if path == "time":
                    dt, cells = spec.dt0 / r ** i, cells_fine
                elif path == "space":
                    dt, cells = dt_fine / r, spec.cells0 * r ** i
                else:
                    dt, cells = spec.dt0 / r ** i, spec.cells0 * r ** i
                if path == "time":      # the time-semi-discrete limit at these cells
                    kind, ref_dt, ref_cells = "self", dt_fine / r ** 2, cells
                elif path == "space":   # the space-semi-discrete limit at this dt
                    kind, ref_dt, ref_cells = "self", dt, cells_fine * r ** 2
                elif ref_kind == "self":
                    kind, ref_dt, ref_cells = "self", dt_fine / r ** 2, cells_fine * r ** 2
                else:
                    kind, ref_dt, ref_cells = "characteristics", dt_fine / r ** 3, 0
                cases.append({"case_id": f"{path}-{data}-{i}", "path": path, "data": data, "level": i,
                              "dt": dt, "cells": int(cells), "ref_kind": kind, "ref_dt": ref_dt,
                              "ref_cells": int(ref_cells), "config_json": cfg_json, "spec_json": spec_json})
    os.makedirs(out, exist_ok=True)
    sw = run_sweep(_conv_case, cases, os.path.join(out, "convergence_cases.csv"), workers=workers, dask=dask,
                   resume=resume, overwrite=overwrite, progress=progress, label="converge")
    rows = []
    for path in spec.refine:
        for data in spec.data:
            prev = None
            for rr in sw.rows:
                if rr["path"] != path or rr["data"] != data:
                    continue
                row = {k: rr[k] for k in ("path", "data", "level", "dt", "cells", "ref_kind", "error",
                                          "error_y", "rel_error", "wall_s", "steps")}
                row["order"] = math.log(prev["error"] / row["error"]) / math.log(r) if prev and row["error"] > 0 and prev["error"] > 0 else float("nan")
                row["order_y"] = math.log(prev["error_y"] / row["error_y"]) / math.log(r) if prev and row["error_y"] > 0 and prev["error_y"] > 0 else float("nan")
                rows.append(row)
                prev = row
    res = ConvergenceResult(rows=rows, reference=ref_kind, sweep=sw)
    res.csv_path = os.path.join(out, "convergence.csv")
    _write_csv(res.csv_path, rows, ["path", "data", "level", "dt", "cells", "ref_kind", "error", "order",
                                    "error_y", "order_y", "rel_error", "wall_s", "steps"])
    if plots:
        from .study_plots import plot_convergence

        res.png_path = os.path.join(out, "convergence.png")
        plot_convergence(res, res.png_path, title=cfg.title)
    return res


def convergence_from_config(path: str, out: str, **kw) -> ConvergenceResult:
    """`drill converge CONFIG --out DIR`: :func:`convergence_study` of a TOML file."""
    return convergence_study(load_config(path), out, **kw)


def _config_dict(cfg) -> dict:
    d: dict[str, Any] = {"title": cfg.title, "model": cfg.model, "numerics": cfg.numerics}
    tq = cfg.torque
    tdict = {"form": tq.form}
    from .config import TORQUE_FORMS

    req, opt = TORQUE_FORMS[tq.form]
    for k in req + opt:
        tdict[k] = getattr(tq, k)
    d["torque"] = tdict
    return d


def _write_csv(path: str, rows: Sequence[Mapping], cols: Sequence[str]) -> None:
    import csv

    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([repr(r[c]) if isinstance(r.get(c), float) else r.get(c, "") for c in cols])


# ==============================================================================================
# stick-slip
# ==============================================================================================
def creep_velocity(level: float, eps: float, torque: float, Gamma: float = 1.0) -> float:
    """Steady creep speed of a bit under the regularised law level·v/√(v²+ε²) and a constant top
    torque u below the breakaway level: in steady rigid rotation G τ ≡ u, so the bit equation
    gives level·v/√(v²+ε²) = Γ|u|, v = ε r/√(1 − r²), r = Γ|u|/level (set-valued Coulomb: 0)."""
    rr = Gamma * abs(torque) / level
    if not rr < 1:
        raise ValueError(f"torque must be below the breakaway level: Γ|u|/level = {rr:.3g} >= 1")
    return eps * rr / math.sqrt(1 - rr * rr)


def cycle_period(t: np.ndarray, y: np.ndarray) -> float:
    """Mean period of an oscillation over the second half of a record: spacing of the upward
    crossings of the mid level (max + min)/2 (nan if fewer than two crossings)."""
    t, y = np.asarray(t), np.asarray(y)
    h = t.size // 2
    tt, yy = t[h:], y[h:]
    mid = 0.5 * (yy.max() + yy.min())
    if yy.max() - yy.min() <= 1e-9 * max(1.0, abs(mid)):
        return float("nan")
    up = np.flatnonzero((yy[:-1] < mid) & (yy[1:] >= mid))
    if up.size < 2:
        return float("nan")
    tc = tt[up] + (mid - yy[up]) / (yy[up + 1] - yy[up]) * (tt[up + 1] - tt[up])
    return float(np.mean(np.diff(tc)))


def classify_regime(y: np.ndarray, stick_tol: float) -> tuple[str, float]:
    """Regime of a bit-velocity record (use the final part of a run): "sticking" (|y| <= tol
    throughout), "pure slip" (never), "stick-slip" (both); and the stuck fraction."""
    stuck = np.abs(np.asarray(y)) <= stick_tol
    frac = float(np.mean(stuck))
    if stuck.all():
        return "sticking", frac
    if not stuck.any():
        return "pure slip", frac
    return "stick-slip", frac


def _law(p: Mapping):
    from .friction import Coulomb, PaperBitFriction, RegularisedCoulomb, Stribeck

    kind = p["law"]
    if kind == "coulomb":
        return Coulomb(level=p["level"], viscous=p.get("viscous", 0.0))
    if kind == "regularised_coulomb":
        return RegularisedCoulomb(level=p["level"], eps=p["eps"])
    if kind == "stribeck":
        return Stribeck(mu_s=p["mu_s"], mu_k=p["mu_k"], v_s=p["v_s"], viscous=p.get("viscous", 0.0))
    if kind == "paper_bit":
        return PaperBitFriction(A=p["A"], eps=p["eps"], h=p["h"], Delta=p["Delta"])
    raise ValueError(f"unknown law {kind!r}")


def _unit_string(law):
    from .model import DrillString

    return DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0, bit_friction=law)


def _ss_case(p: dict) -> dict:
    """A stick-slip case (sweep worker): one law, one drive, classification of the final half."""
    law = _law(p)
    m = _unit_string(law)
    if p["drive"] == "torque":
        tq = Torque(form="ramp", value=p["torque"], ramp_time=p["ramp_time"])
        run = march(m, p["T"], p["dt"], p["cells"], torque=tq)
    else:
        run = march(m, p["T"], p["dt"], p["cells"],
                    drive=RotaryDrive(Omega=p["Omega"], k_s=p["k_s"], c_s=p["c_s"], u_max=p["u_max"]))
    y = run.y
    tail = y[y.size // 2:]
    regime, frac_tail = classify_regime(tail, p["stick_tol"])
    return {"stick_fraction": float(np.mean(np.abs(y) <= p["stick_tol"])), "stick_fraction_tail": frac_tail,
            "regime": regime, "y_mean_tail": float(np.mean(tail)), "y_min_tail": float(tail.min()),
            "y_max_tail": float(tail.max()), "wall_s": run.wall_s,
            "cost_per_sim_s": run.wall_s / p["T"], "newton_iterations": run.iterations}


@dataclass
class StickSlipResult:
    """Tables of the stick-slip study and the paths of its files."""

    laws: list[dict]                  # Coulomb vs regularised (eps), two scenarios
    regime_map: list[dict]            # Stribeck map over (Omega, mu_s)
    series: dict[str, dict]           # time series of the limit-cycle comparison
    files: list[str] = field(default_factory=list)

    def text(self) -> str:
        lines = ["law                      eps       scenario        stick_frac  y_mean_tail  predicted_creep  cost/sim-s"]
        for r in self.laws:
            lines.append(f"{r['law']:24} {r.get('eps', 0.0):<9.2g} {r['scenario']:15} {r['stick_fraction']:10.3f} "
                         f"{r['y_mean_tail']:12.3e} {r.get('creep_predicted', float('nan')):16.3e} {r['cost_per_sim_s']:10.4f}")
        counts: dict[str, int] = {}
        for r in self.regime_map:
            counts[r["regime"]] = counts.get(r["regime"], 0) + 1
        lines.append(f"regime map: {len(self.regime_map)} cases: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        for name, s in self.series.items():
            lines.append(f"limit cycle, {name}: period {s['period']:.3f}, max y {np.max(s['y']):.3f}, "
                         f"stuck fraction {np.mean(np.abs(s['y']) <= 1e-10):.3f}")
        lines += [f"wrote {f}" for f in self.files]
        return "\n".join(lines)


#: Defaults of the stick-slip study (nondimensional string ℓ = ρ = G = J = Γ = 1, c = ω = 1).
STICKSLIP = dict(level=0.5, r_below=0.4, ramp_time=2.0, eps=(1e-1, 1e-2, 1e-3, 1e-4),
                 k_s=1.0, c_s=0.2, u_max=1.0, Omega_ss=0.3, mu_k_ratio=0.6, v_s=0.1, viscous=0.05,
                 stick_tol=1e-10)


def stickslip_study(out: str, *, quick: bool = False, workers: int | None = None, dask=None,
                    resume: bool = False, overwrite: bool = False, progress: bool = True,
                    plots: bool = True) -> StickSlipResult:
    """Stick-slip study on the nondimensional string (ℓ = ρ = G = J = Γ = 1).

    1. Set-valued Coulomb (level 0.5) against RegularisedCoulomb(level, ε), ε ∈ {1e-1 … 1e-4},
       in two scenarios: (a) a top torque ramped to 0.4·level (below breakaway): Coulomb sticks
       exactly, the regularised law creeps at ε r/√(1−r²) (:func:`creep_velocity`); (b) the rotary
       drive (:class:`RotaryDrive`, Ω = 0.3) in the stick-slip regime.  Sticking time fraction
       (|y| <= 1e-10), mean tail velocity, cost per simulated second.
    2. Limit cycles: set-valued Stribeck (μ_s = 1, μ_k = 0.6, v_s = 0.1) and the paper's regularised
       Stribeck bit law (A = 0.6, h = 2/3 so that the peak is ≈ 1, Δ = 0.1, ε = 1e-2) under the drive.
    3. Regime map over rotary speed Ω and static level μ_s (μ_k = 0.6 μ_s): sticking (stall) /
       stick-slip / pure slip, classified on the second half of each run; a sweep.
    """
    P = STICKSLIP
    T = 16.0 if quick else 60.0
    dt = 0.01
    cells = 24 if quick else 48
    base = {"T": T, "dt": dt, "cells": cells, "stick_tol": P["stick_tol"], "k_s": P["k_s"], "c_s": P["c_s"],
            "u_max": P["u_max"], "ramp_time": P["ramp_time"]}
    os.makedirs(out, exist_ok=True)
    sweep_kw = dict(workers=workers, dask=dask, resume=resume, overwrite=overwrite, progress=progress)
    # 1. Coulomb vs regularised
    eps_list = P["eps"][:2] if quick else P["eps"]
    law_cases = []
    for scen in ("below_breakaway", "rotary_drive"):
        drive = {"drive": "torque", "torque": -P["r_below"] * P["level"], "Omega": 0.0} if scen == "below_breakaway" \
            else {"drive": "rotary", "torque": 0.0, "Omega": P["Omega_ss"]}
        law_cases.append({**base, **drive, "scenario": scen, "law": "coulomb", "level": P["level"], "eps": 0.0})
        for eps in eps_list:
            law_cases.append({**base, **drive, "scenario": scen, "law": "regularised_coulomb", "level": P["level"],
                              "eps": eps})
    sw1 = run_sweep(_ss_case, law_cases, os.path.join(out, "stickslip_laws.csv"), label="stickslip laws", **sweep_kw)
    laws = []
    for r in sw1.rows:
        r = dict(r)
        if r["scenario"] == "below_breakaway":
            r["creep_predicted"] = creep_velocity(r["level"], r["eps"], r["torque"]) if r["law"] != "coulomb" else 0.0
        laws.append(r)
    # 2. limit cycles, time series
    series = {}
    for name, lp in (("stribeck (set-valued)", {"law": "stribeck", "mu_s": 1.0, "mu_k": 0.6, "v_s": P["v_s"],
                                               "viscous": P["viscous"]}),
                     ("paper bit law (regularised)", {"law": "paper_bit", "A": 0.6, "eps": 1e-3, "h": 2.0 / 3.0,
                                                     "Delta": P["v_s"]})):
        run = march(_unit_string(_law(lp)), T, dt, cells,
                    drive=RotaryDrive(Omega=P["Omega_ss"], k_s=P["k_s"], c_s=P["c_s"], u_max=P["u_max"]))
        series[name] = {"t": run.t, "y": run.y, "z": run.z, "u": run.u, "wall_s": run.wall_s,
                        "period": cycle_period(run.t, run.y)}
    # 3. regime map
    Om = np.round(np.linspace(0.1, 1.5, 3 if quick else 15), 6)
    mus = np.round(np.linspace(0.3, 1.5, 3 if quick else 13), 6)
    map_cases = [{**base, "drive": "rotary", "torque": 0.0, "Omega": float(o), "law": "stribeck", "mu_s": float(m),
                  "mu_k": float(P["mu_k_ratio"] * m), "v_s": P["v_s"], "viscous": P["viscous"]}
                 for m in mus for o in Om]
    sw2 = run_sweep(_ss_case, map_cases, os.path.join(out, "stickslip_map.csv"), label="stickslip map", **sweep_kw)
    res = StickSlipResult(laws=laws, regime_map=[dict(r) for r in sw2.rows], series=series,
                          files=[sw1.path, sw2.path])
    names = list(series)
    t = series[names[0]]["t"]
    tags = dict(zip(names, ("stribeck", "paper_bit")))
    cyc_rows = [{"t": float(t[i]), **{f"{k}_{tags[n]}": float(series[n][k][i]) for n in names
                                      for k in ("y", "z", "u")}} for i in range(t.size)]
    cyc_path = os.path.join(out, "stickslip_limit_cycles.csv")
    _write_csv(cyc_path, cyc_rows, list(cyc_rows[0]))
    res.files.append(cyc_path)
    _write_csv(os.path.join(out, "stickslip_laws_summary.csv"), laws,
               ["scenario", "law", "eps", "stick_fraction", "y_mean_tail", "creep_predicted", "cost_per_sim_s",
                "newton_iterations", "regime"])
    res.files.append(os.path.join(out, "stickslip_laws_summary.csv"))
    if plots:
        from .study_plots import plot_limit_cycles, plot_regime_map, plot_stickslip_laws

        for fn, f in ((plot_stickslip_laws, "stickslip_laws.png"), (plot_limit_cycles, "stickslip_limit_cycles.png"),
                      (plot_regime_map, "stickslip_regime_map.png")):
            pth = os.path.join(out, f)
            fn(res, pth)
            res.files.append(pth)
    return res


# ==============================================================================================
# field scale
# ==============================================================================================
FIELD_CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "experiments",
                            "configs", "field_scale_open_loop.toml")


def fieldscale_study(out: str, *, quick: bool = False, plots: bool = True, config: str | None = None) -> dict:
    """Field-scale case: a 2000 m steel string, 1800 m of 5" drill pipe + 200 m of 6.5" collars
    (piecewise-constant sections, effective coefficients ρ_m I_p, G_m I_p; SI units; config
    ``experiments/configs/field_scale_open_loop.toml``), open loop under a ramped rotary-table
    torque; and the funnel loop on :func:`drill.presets.field_scale` (uniform pipe, BHA lumped into
    J: the controller's theory (§4) needs constant ρ, G).  Writes fieldscale.json, CSVs, PNGs."""
    cfg = load_config(config or FIELD_CONFIG)
    model = cfg.build_model()
    T = cfg.numerics["T"] if not quick else 6.0
    dt = cfg.numerics["dt"] if not quick else 4e-3
    cells = cfg.numerics["cells"] if not quick else 60
    run = march(model, T, dt, cells, torque=cfg.torque)
    os.makedirs(out, exist_ok=True)
    rho = model.density(model.breakpoints[:-1])
    G = model.shear_modulus(model.breakpoints[:-1])
    c = np.sqrt(G / rho)
    travel = float(np.sum(np.diff(model.breakpoints) / c))
    level = cfg.model["bit_friction"]["level"]
    visc = cfg.model["bit_friction"].get("viscous", 0.0)
    U = abs(cfg.torque.value)
    y_pred = (U * model.Gamma - level) / visc if visc > 0 and U * model.Gamma > level else 0.0
    summary: dict[str, Any] = {
        "open_loop": {"length_m": model.length, "sections": model.parameters().get("sections"),
                      "wave_speed_m_s": c.tolist(), "travel_time_s": travel, "T": T, "dt": dt, "cells": cells,
                      "steps": int(run.t.size - 1), "wall_s": run.wall_s, "y_final_rad_s": float(run.y[-1]),
                      "y_mean_last_quarter": float(np.mean(run.y[3 * run.y.size // 4:])),
                      "y_steady_rigid_prediction": y_pred, "z_final_rad_s": float(run.z[-1]),
                      "stick_time_s": float(np.sum(np.abs(run.y[1:]) <= 1e-10) * (T / (run.t.size - 1)))}}
    _write_csv(os.path.join(out, "fieldscale_open_loop.csv"),
               [{"t": float(a), "y": float(b), "z": float(cc), "u": float(d)} for a, b, cc, d in zip(run.t, run.y, run.z, run.u)],
               ["t", "y", "z", "u"])
    closed = None
    try:
        from .presets import field_scale

        m2, ctrl, cfg2 = field_scale()
        cfg2 = dict(cfg2)
        if quick:
            cfg2["T"] = min(cfg2["T"], 6.0)
        from .closed_loop import simulate_closed_loop

        t0 = time.perf_counter()
        closed = simulate_closed_loop(m2, ctrl, T=cfg2["T"], dt=cfg2["dt"], cells=cfg2["cells"], solver="pde")
        wall = time.perf_counter() - t0
        w_ok = bool(np.all(np.abs(closed.w) < closed.psi))
        summary["funnel_loop"] = {"preset": "drill.presets.field_scale()", "T": float(closed.t[-1]),
                                  "dt": float(closed.t[1] - closed.t[0]), "wall_s": wall,
                                  "solver": closed.params.get("solver"), "funnel_held": w_ok,
                                  "max_abs_e": float(np.max(np.abs(closed.e))), "y_final_rad_s": float(closed.y[-1]),
                                  "yref": 5.0,
                                  "u_max_abs_Pa": float(np.max(np.abs(closed.u))),
                                  "top_torque_max_Nm": float(m2.Gamma * np.max(np.abs(closed.u))),
                                  "units": "per unit polar moment (preset): u = G phi_xi(0) is a shear "
                                           "stress [Pa], the torque is Gamma * u with Gamma = I_p [m^4]"}
        _write_csv(os.path.join(out, "fieldscale_funnel_loop.csv"),
                   [{"t": float(a), "y": float(b), "u": float(d), "w": float(e), "psi": float(f)}
                    for a, b, d, e, f in zip(closed.t, closed.y, closed.u, closed.w, closed.psi)],
                   ["t", "y", "u", "w", "psi"])
    except (ImportError, AttributeError) as exc:  # the funnel pieces are not there
        summary["funnel_loop"] = {"skipped": f"{type(exc).__name__}: {exc}"}
    sectioned = _fieldscale_sectioned_funnel(model, T=12.0 if quick else 30.0, cells=60 if quick else cells)
    summary["funnel_loop_sections"] = sectioned.pop("summary")
    closed_s = sectioned["result"]
    _write_csv(os.path.join(out, "fieldscale_funnel_sections.csv"),
               [{"t": float(a), "y": float(b), "z": float(cc), "u": float(d), "w": float(e), "psi": float(f), "I": float(g)}
                for a, b, cc, d, e, f, g in zip(closed_s.t, closed_s.y, closed_s.z, closed_s.u, closed_s.w,
                                                closed_s.psi, closed_s.I)],
               ["t", "y", "z", "u", "w", "psi", "I"])
    with atomic_write(os.path.join(out, "fieldscale.json"), "w") as fh:
        json.dump(summary, fh, indent=2, default=float)
    if plots:
        from .study_plots import plot_fieldscale, plot_fieldscale_sections

        plot_fieldscale(run, closed, os.path.join(out, "fieldscale.png"))
        plot_fieldscale_sections(closed_s, 5.0, os.path.join(out, "fieldscale_funnel_sections.png"))
    return summary


def _fieldscale_sectioned_funnel(model, T: float, cells: int, k: float = 1e4) -> dict:
    """The funnel loop on the sectioned pipe + collars string itself, outside Theorem 4.1
    (Assumption 4.1 (ii) fails): oracle mode, dimensional gains from the top impedance
    (``FunnelController(allow_nonuniform=True)``), ψ = 8e^{−t} + 0.2 rad/s, y_ref = 5 rad/s,
    k in N m (the sectioned model's u is a torque).  The funnel guarantee is on w, which contains
    I; the impedance jump at the pipe/collar joint reflects most of each wave, so I no longer
    cancels the delayed input and the bit need not track y_ref: this run measures what happens."""
    import warnings as _w

    from .closed_loop import simulate_closed_loop
    from .funnel import Funnel, FunnelController

    ctrl = FunnelController(psi=Funnel(a=8.0, b=1.0, d=0.2), yref=5.0, k=k, allow_nonuniform=True)
    with _w.catch_warnings():
        _w.simplefilter("ignore")
        bound = ctrl.bind(model, T=T)
        t0 = time.perf_counter()
        res = simulate_closed_loop(model, ctrl, T=T, dt=bound.omega / 200, cells=cells, solver="pde", warn=False)
    wall = time.perf_counter() - t0
    z_top = np.sqrt(model.shear_modulus(np.array([0.0])) * model.density(np.array([0.0])))[0]
    z_bit = np.sqrt(model.shear_modulus(np.array([model.length])) * model.density(np.array([model.length])))[0]
    late = res.t >= res.t[-1] / 2
    summary = {"controller": "FunnelController(allow_nonuniform=True), oracle, dimensional gains", "k": k,
               "T": float(res.t[-1]), "dt": float(res.t[1] - res.t[0]), "cells": int(cells), "wall_s": wall,
               "travel_time_s": float(bound.omega), "kappa": float(bound.kappa), "alpha": float(bound.alpha),
               "beta": float(bound.beta), "notes": list(bound.notes),
               "joint_reflection_coefficient": float((z_bit - z_top) / (z_bit + z_top)),
               "funnel_held": bool(np.all(np.abs(res.w) < res.psi)), "max_abs_e": float(np.max(np.abs(res.e))),
               "y_second_half_mean": float(np.mean(res.y[late])), "y_second_half_min": float(np.min(res.y[late])),
               "y_second_half_max": float(np.max(res.y[late])),
               "stuck_fraction_second_half": float(np.mean(np.abs(res.y[late]) <= 1e-10)),
               "y_cycle_period_s": cycle_period(res.t, res.y), "yref": 5.0}
    return {"summary": summary, "result": res}


# ==============================================================================================
# simulate a TOML config, sweep a config
# ==============================================================================================
def run_config(path: str, out: str, *, quick: bool = False, plots: bool = True) -> dict:
    """`drill simulate CONFIG --out DIR`: run the configured case with :func:`drill.simulate`,
    write result.npz, timeseries.csv, summary.json and (optionally) simulation.png."""
    import drill

    cfg = load_config(path)
    kw = cfg.simulate_kwargs()
    if quick:
        kw["dt"] = kw["dt"] * 4
        kw["T"] = kw["dt"] * max(1, round(kw["T"] / kw["dt"]))
        if "cells" in kw:
            kw["cells"] = max(4, kw["cells"] // 4)
    t0 = time.perf_counter()
    res = drill.simulate(**kw)
    wall = time.perf_counter() - t0
    os.makedirs(out, exist_ok=True)
    res.save_npz(os.path.join(out, "result.npz"))
    df = res.to_pandas()
    with atomic_write(os.path.join(out, "timeseries.csv"), "w", newline="") as fh:
        df.to_csv(fh)
    summary = res.summary()
    summary.update({"config": os.path.abspath(path), "title": cfg.title, "wall_s_total": wall})
    if res.closed_loop:
        summary["funnel_held"] = bool(np.all(np.abs(res.w) < res.psi))
    with atomic_write(os.path.join(out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=2, default=str)
    if plots:
        from .study_plots import plot_simulation

        plot_simulation(res, os.path.join(out, "simulation.png"), title=cfg.title)
    return summary


def _set_path(d: dict, dotted: str, value) -> None:
    keys = dotted.split(".")
    cur = d
    for i, k in enumerate(keys[:-1]):
        if k.endswith("]") and "[" in k:
            name, idx = k[:-1].split("[")
            cur = cur[name][int(idx)]
        else:
            if k not in cur or not isinstance(cur[k], dict):
                raise ValueError(f"--set {dotted}: [{'.'.join(keys[:i + 1])}] is not a table of the config")
            cur = cur[k]
    cur[keys[-1]] = value


def _parse_value(s: str):
    for cast in (int, float):
        try:
            return cast(s)
        except ValueError:
            pass
    return s


def _cfg_case(p: dict) -> dict:
    import drill

    data = json.loads(p["config_json"])
    for k, v in p.items():
        if k not in ("config_json", "case_id"):
            _set_path(data, k, v)
    cfg = parse_config(data)
    r = drill.simulate(**cfg.simulate_kwargs())
    s = r.summary()
    return {k: v for k, v in s.items() if isinstance(v, (int, float, str, bool))}


def config_sweep(path: str, axes: Mapping[str, Sequence[str]], out: str, **sweep_kw) -> SweepResult:
    """`drill sweep CONFIG --set KEY=V1,V2 ... --out DIR`: every combination of the axes is a
    case (the config with those keys replaced, validated before anything runs); one row of
    :meth:`SimulationResult.summary` numbers per case in DIR/sweep.csv."""
    import tomllib

    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    names = list(axes)
    combos = list(itertools.product(*[[_parse_value(v) for v in axes[k]] for k in names]))
    cases = []
    for combo in combos:
        d = json.loads(json.dumps(data))
        case = {}
        for k, v in zip(names, combo):
            _set_path(d, k, v)
            case[k] = v
        try:                                            # validate every case up front
            c = parse_config(d, source=path)
            if c.preset is None:
                c.build_model()
        except ValueError as exc:
            raise ValueError(f"{path} with {case}: {exc}") from None
        case["config_json"] = json.dumps(data)
        cases.append(case)
    os.makedirs(out, exist_ok=True)
    return run_sweep(_cfg_case, cases, os.path.join(out, "sweep.csv"), label="sweep", **sweep_kw)


# ==============================================================================================
# paper reproduction report
# ==============================================================================================
def paper_report(out: str, *, quick: bool = False) -> str:
    """Run :func:`drill.reproduce.reproduce_paper` for ℓ ∈ {1, 10} × mode ∈ {oracle, measured}
    with the plants :func:`~drill.reproduce.reproduce_paper` chooses (oracle: the PDE scheme with
    Table 1; measured: the exact characteristics loop, where the §4 reconstruction is exact),
    the measured mode with k = 1.5 × its threshold 2‖ψ‖∞/c (Table 1's k = 1 is below it), and,
    where supported, the measured mode with Table 1's F_d (the reconstruction then carries the
    damping defect); write DIR/report.md, DIR/report.html and DIR/report.json with the figures
    and a summary table.  A run that stops or is refused is reported with its reason."""
    from .reproduce import reproduce_paper

    os.makedirs(out, exist_ok=True)
    import inspect

    has_damping = "damping" in inspect.signature(reproduce_paper).parameters
    rows = []
    runs = [(L, m, {}) for L in (1.0, 10.0) for m in ("oracle", "measured")]
    if has_damping:   # the measured mode with Table 1's F_d: the reconstruction carries a defect
        runs += [(L, "measured", {"damping": True}) for L in (1.0, 10.0)]
    for length, mode, extra in runs:
        sub = os.path.join(out, f"l{int(length)}_{mode}" + ("_damping" if extra else ""))
        k, note = None, ""
        if mode == "measured":
            # Table 1's k = 1 is below the measured-mode threshold 2‖ψ‖∞/c (§4; DESIGN.md):
            # run with k = 1.5 × threshold and say so.
            from .presets import paper

            m, c, cfg = paper(length=length, mode="oracle")
            thr = c.bind(m, T=cfg["T"], warn=False).threshold
            k = 1.5 * thr
            note = f"k = {k:.4g} = 1.5 x threshold 2 sup psi / c = {thr:.4g} (Table 1's k = 1 is below it)"
        try:
            s = dict(reproduce_paper(length=length, mode=mode, out=sub, quick=quick, k=k, **extra))
            fail = s.get("failure")
            s["status"] = ("ok" if not fail else f"stopped: {fail}") + (f"; {note}" if note else "")
        except ValueError as exc:
            s = {"status": f"not run: {exc}" + (f" ({note})" if note else "")}
        s["length"], s["mode"], s["dir"] = length, mode, os.path.relpath(sub, out)
        solver = s.get("solver", "?")
        damping = s.get("damping", solver == "pde")
        s["plant"] = f"{solver}, " + ("F_d = 0.3 arctan (Table 1)" if damping else "F_d = 0")
        s["figures"] = sorted(f for f in os.listdir(sub) if f.endswith(".png")) if os.path.isdir(sub) else []
        rows.append(s)
    cols = ["length", "mode", "plant", "status", "funnel_held", "max_abs_e", "y_final", "T", "dt", "cells", "wall_s"]
    md = ["# Paper reproduction (Berger et al., section 5)", "",
          "Funnel loop (FC) on the drill string, Table 1; both lengths, both controller modes "
          "(oracle: true y(t-omega); measured: reconstructed from z, section 4)." + (" Quick run." if quick else ""), "",
          "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for s in rows:
        md.append("| " + " | ".join(_cell(s.get(c, "")) for c in cols) + " |")
    for s in rows:
        md += ["", f"## l = {s['length']:g}, {s['mode']}, {s['plant']}", "", f"status: {s['status']}", ""]
        md += [f"![{f}]({s['dir']}/{f})" for f in s["figures"]]
    md_path = os.path.join(out, "report.md")
    with atomic_write(md_path, "w") as fh:
        fh.write("\n".join(md) + "\n")
    html = ["<!doctype html><html><head><meta charset='utf-8'><title>Paper reproduction</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #999;padding:3px 8px}img{max-width:100%}</style></head><body>",
            "<h1>Paper reproduction (Berger et al., section 5)</h1>", "<table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>"]
    for s in rows:
        html.append("<tr>" + "".join(f"<td>{_cell(s.get(c, ''))}</td>" for c in cols) + "</tr>")
    html.append("</table>")
    for s in rows:
        html.append(f"<h2>l = {s['length']:g}, {s['mode']}, {s['plant']}</h2><p>status: {s['status']}</p>")
        html += [f"<img src='{s['dir']}/{f}' alt='{f}'>" for f in s["figures"]]
    html.append("</body></html>")
    with atomic_write(os.path.join(out, "report.html"), "w") as fh:
        fh.write("\n".join(html))
    with atomic_write(os.path.join(out, "report.json"), "w") as fh:
        json.dump(rows, fh, indent=2, default=str)
    return md_path


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).replace("|", "/")
