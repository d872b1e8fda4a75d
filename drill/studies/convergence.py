"""Mesh-refinement convergence study of the drill-string scheme (Thm 3.4; Def. 2.4 topology:
sup_t in the energy norm (3.3)), ``drill converge CONFIG --out DIR``.

* energy-norm distances between discrete states (:func:`energy_distance`), the L² projection of a
  fine state onto a coarse grid (:func:`project_state`) and of the exact state
  (:class:`ExactSolution`, Thm 3.5: the Riemann invariants transported exactly, uniform string
  with F_d = 0) onto a grid (:func:`exact_state`);
* :func:`run_convergence`: time / space / joint refinement, smooth and rough data, against the
  exact solution or self-refinement, with the observed orders; its runs are the cases of a
  :func:`drill.studies.sweep.run_sweep` (local pool or Dask, resumable).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from drill._io import output_lock, output_set, write_csv
from drill.budget import check_run
from drill.studies.config import TORQUE_FORMS, Torque, check_keys, load_config, parse_config, read_number, read_string
from drill.studies.marching import March, march
from drill.studies.sweep import SweepResult, run_sweep
from monotone.evolution import observed_orders

__all__ = ["interval_average", "project_state", "energy_distance", "ExactSolution", "exact_state",
           "ConvergenceSpec", "ConvergenceResult", "run_convergence", "convergence_from_config"]


def interval_average(a: np.ndarray, b: np.ndarray, f: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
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
    tau_c = interval_average(xf[:-1], xf[1:], tau, xc[:-1], xc[1:])
    lo_f, hi_f = _dual_intervals(fine)
    lo_c, hi_c = _dual_intervals(coarse)
    L_c = interval_average(lo_f, hi_f, L, lo_c, hi_c)
    return coarse.join(tau_c, L_c, Lb)


def energy_distance(x: np.ndarray, x_ref: np.ndarray, grid) -> float:
    """‖x − x_ref‖ in the discrete energy norm (3.3) of ``grid``."""
    d = np.asarray(x, float) - np.asarray(x_ref, float)
    return float(np.sqrt(max(grid.X.inner(d, d), 0.0)))


class ExactSolution:
    """The exact solution of the uniform string with F_d = 0 from a (fine) characteristics run:
    the Riemann invariants w± = v ± cτ are transported exactly (drill.numerics.characteristics), so

        w⁻(ξ,t) = w⁻(0, t − ξ/c)  (t ≥ ξ/c),   w⁻₀(ξ − ct) otherwise,
        w⁺(ξ,t) = w⁺(ℓ, t − (ℓ−ξ)/c)  (t ≥ (ℓ−ξ)/c),   w⁺₀(ξ + ct) otherwise,

    with w⁻(0,t) = z − (c/G)u, w⁺(ℓ,t) = 2y − w⁻(ℓ,t); v = (w⁺ + w⁻)/2, τ = (w⁺ − w⁻)/(2c).
    The boundary histories are interpolated linearly from the run (dt_ref ≪ the meshes tested).
    """

    def __init__(self, model, torque, T: float, dt_ref: float):
        from drill.numerics import characteristics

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
        """The Riemann invariant w⁻ = v − cτ at (ξ, t), transported from the top (or the initial data)."""
        xi = np.asarray(xi, float)
        s = t - xi / self.c
        past = s >= 0
        out = np.where(past, np.interp(np.maximum(s, 0.0), self.t, self.w_top),
                       self._w0(np.clip(xi - self.c * t, 0.0, self.ell), -1.0))
        return float(out) if _bit else out

    def w_plus(self, xi, t):
        """The Riemann invariant w⁺ = v + cτ at (ξ, t), transported from the bit (or the initial data)."""
        xi = np.asarray(xi, float)
        s = t - (self.ell - xi) / self.c
        past = s >= 0
        return np.where(past, np.interp(np.maximum(s, 0.0), self.t, self.w_bit),
                        self._w0(np.clip(xi + self.c * t, 0.0, self.ell), +1.0))

    def fields(self, xi, t):
        """The exact velocity v and strain τ at (ξ, t): ((w⁺ + w⁻)/2, (w⁺ − w⁻)/(2c))."""
        wp, wm = self.w_plus(xi, t), self.w_minus(xi, t)
        return 0.5 * (wp + wm), (wp - wm) / (2 * self.c)       # v, τ

    def y(self, t):
        """The exact bit velocity y(t) (interpolated from the fine characteristics run)."""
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
        """The spec of a ``[convergence]`` table (keys checked, named by ``where``), with defaults from
        ``numerics``."""
        table = dict(table or {})
        check_keys(table, ("refine", "data", "reference", "levels", "ratio", "quick_levels"), where)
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
            kw["reference"] = read_string(table, "reference", where, choices=_REFS)
        for key in ("levels", "ratio", "quick_levels"):
            if key in table:
                v = read_number(table, key, where, integer=True)
                if v < 2:
                    raise ValueError(f"{where}.{key} must be >= 2, got {v}")
                kw[key] = int(v)
        kw["T"] = float(numerics["T"])
        kw["dt0"] = float(numerics["dt"])
        if "cells" not in numerics:
            raise ValueError("numerics.cells must be given for a convergence study (it refines the staggered grid)")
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


#: the result columns of a convergence case (what :func:`_conv_case` returns)
_CONV_COLUMNS = ("error", "error_y", "rel_error", "wall_s", "steps")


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


def _self_ref_cache(p, model, torque, spec, T, every) -> March:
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
    from drill.model.drill_string import DrillString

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
        """The study as a plain-text table: path, data, dt, cells, errors and observed orders, wall time."""
        head = f"{'path':6} {'data':6} {'dt':>9} {'cells':>6} {'error':>10} {'order':>6} {'error_y':>10} {'order_y':>7} {'wall_s':>7}"
        lines = [f"reference: {self.reference}", head]
        for r in self.rows:
            lines.append(f"{r['path']:6} {r['data']:6} {r['dt']:9.3g} {r['cells']:6d} {r['error']:10.3e} "
                         f"{_f(r['order']):>6} {r['error_y']:10.3e} {_f(r['order_y']):>7} {r['wall_s']:7.3f}")
        return "\n".join(lines)

    def orders(self, path: str, data: str, which: str = "order") -> np.ndarray:
        """The observed orders (``which``: "order" or "order_y") of one refinement path and data kind."""
        return np.array([r[which] for r in self.rows if r["path"] == path and r["data"] == data], float)


def _f(x) -> str:
    return "" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.2f}"


def _check_finest_level(spec: ConvergenceSpec, L: int, name: str) -> None:
    """Memory and work of the study's largest run (the self-refined reference of the finest
    level: cells0·r^(L+1) cells, T·r^(L+1)/dt0 steps; every other level and reference is
    smaller), in logarithms so that no size overflows; refused naming ``name`` before any run."""
    e = (L + 1) * math.log(spec.ratio)
    if e > 700:  # r^(L+1) beyond the double range: no machine holds it
        raise ValueError(f"{name} = {L} with ratio {spec.ratio}: the finest level needs about "
                         f"{spec.ratio}^{L + 1} times the coarsest cells and steps (more than 1e300); must be smaller")
    check_run(spec.cells0 * math.exp(e), spec.T / spec.dt0 * math.exp(e), name=name,
              what=f"the finest level of the study ({L} levels, ratio {spec.ratio}, its reference run)")


def run_convergence(cfg, out: str, *, quick: bool = False, workers: int | None = None, dask=None,
                      resume: bool = False, overwrite: bool = False, progress: bool = True,
                      plots: bool = True) -> ConvergenceResult:
    """Mesh-refinement study (Def. 2.4 topology: sup_t in the energy norm (3.3)) for a validated
    open-loop :class:`~drill.studies.config.RunConfig` with a [convergence] table, written to
    ``out`` (a ``run_*`` of the studies, like ``run_config``; :func:`monotone.convergence_study`
    is the observed order of a scheme over partitions).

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
        if not spec.T > 0:
            raise ValueError(f"numerics.dt = {spec.dt0:g}: --quick runs the horizon min(T, 2) = "
                             f"{min(float(cfg.numerics['T']), 2.0):g} rounded to whole steps of dt, which is 0 steps; "
                             f"dt must be at most {2 * min(float(cfg.numerics['T']), 2.0):g} (or run without --quick)")
    model = cfg.build_model()
    exact_ok = model.is_uniform and model.distributed_friction is None
    if spec.reference == "characteristics" and not exact_ok:
        raise ValueError("convergence.reference = 'characteristics' needs a uniform string with F_d = 0 "
                         "(Thm 3.5); use 'self' (self-refinement) for variable coefficients or F_d != 0")
    ref_kind = ("characteristics" if exact_ok else "self") if spec.reference == "auto" else spec.reference
    r = spec.ratio
    _check_finest_level(spec, L, "convergence." + ("quick_levels" if quick else "levels"))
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
    if progress:    # what the study will run, before it runs (a fine [numerics] grid makes it long)
        from drill._io import progress_message

        refs = {(c["data"], c["ref_kind"], c["ref_dt"], c["ref_cells"]) for c in cases}
        work = (sum(c["cells"] * spec.T / c["dt"] for c in cases)
                + sum(rc * spec.T / rdt for _, kind, rdt, rc in refs if kind == "self"))
        progress_message(f"converge: {len(cases)} runs ({L} levels x {len(spec.refine)} paths x {len(spec.data)} data) "
                         f"and {len(refs)} references on T = {spec.T:g} from dt = {spec.dt0:g}, {spec.cells0} cells "
                         f"(finest dt {dt_fine:g}, {cells_fine} cells; references to {max(c['ref_cells'] for c in cases)} "
                         f"cells): about {work:.2g} cell-steps")
    os.makedirs(out, exist_ok=True)
    sw = run_sweep(_conv_case, cases, os.path.join(out, "convergence_cases.csv"), workers=workers, dask=dask,
                   resume=resume, overwrite=overwrite, progress=progress, label="converge", columns=_CONV_COLUMNS)
    rows = []
    for path in spec.refine:
        for data in spec.data:
            prev = None
            for rr in sw.rows:
                if rr["path"] != path or rr["data"] != data:
                    continue
                row = {k: rr[k] for k in ("path", "data", "level", "dt", "cells", "ref_kind", "error",
                                          "error_y", "rel_error", "wall_s", "steps")}
                for key in ("error", "error_y"):
                    row["order" + key[5:]] = float(observed_orders([prev[key], row[key]], r)[0]) if prev else float("nan")
                rows.append(row)
                prev = row
    res = ConvergenceResult(rows=rows, reference=ref_kind, sweep=sw)
    res.csv_path = os.path.join(out, "convergence.csv")
    # the study's own files (the cases' CSV is the sweep's) replace an earlier set as a whole or
    # not at all (drill._io.output_set)
    with output_lock(out, "drill converge"), output_set(out) as stage:
        write_csv(os.path.join(stage, "convergence.csv"), rows, ["path", "data", "level", "dt", "cells", "ref_kind",
                                                                 "error", "order", "error_y", "order_y", "rel_error",
                                                                 "wall_s", "steps"])
        if plots:
            from drill.plotting.studies import plot_convergence

            png = plot_convergence(res, os.path.join(stage, "convergence.png"), title=cfg.title)
            res.png_path = os.path.join(out, os.path.basename(png))
    return res


def convergence_from_config(path: str, out: str, **kw) -> ConvergenceResult:
    """`drill converge CONFIG --out DIR`: :func:`run_convergence` of a TOML file (an ``[output]``
    table with keys is refused: the study writes a fixed set of files)."""
    cfg = load_config(path)
    if cfg.output:
        raise ValueError(f"[output] has keys ({', '.join(cfg.output)}) that drill converge does not read; remove the table")
    return run_convergence(cfg, out, **kw)


def _config_dict(cfg) -> dict:
    d: dict[str, Any] = {"title": cfg.title, "model": cfg.model, "numerics": cfg.numerics}
    tq = cfg.torque
    tdict = {"form": tq.form}
    req, opt = TORQUE_FORMS[tq.form]
    for k in req + opt:
        tdict[k] = getattr(tq, k)
    d["torque"] = tdict
    return d
