"""Controller comparison study, ``drill compare-controllers``: the four top-drive controllers (a
stiff PI speed loop, SoftTorque, ZTorque, the funnel controller FC; :mod:`drill.control.controllers`)
on the same strings with a set-valued Stribeck bit, over a range of target speeds and static
friction levels.

Strings: the paper's nondimensional string (ℓ = ρ = G = J = Γ = 1, impedance Z = 1; the exact
characteristics plant) and the field-scale pipe + collars string of
``experiments/configs/field_scale_open_loop.toml`` (effective coefficients ρ_m I_p, G_m I_p, so
Z = I_p √(G_m ρ_m) = 296 N m s at the top; the PDE plant; the FC runs outside Theorem 4.1 there,
``allow_nonuniform``).  Bit: Stribeck μ_s, μ_k = 0.6 μ_s, v_s (0.1 and 1 rad/s), small viscous part.

Outputs (``out``): ``controllers_map.csv`` (one row per string × controller × target × μ_s with the
metrics of :func:`drill.metrics.stickslip_metrics` on the second half of the run),
``controllers_series.csv`` (bit speed and top torque of every controller at one case per string),
``controllers_metrics.md`` (the table), and the figures ``controllers_regimes_<string>.png``,
``controllers_series.png``.  The predicted boundary of the regime maps is the speed r* where the
bit law's negative slope equals the string's damping at the bit, (μ_s − μ_k)/v_s e^{−r*/v_s} −
viscous = Γ Z: below it no top condition makes the steady state linearly stable.
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from drill._io import atomic_write, output_lock, output_set, write_csv
from drill.studies.sweep import run_sweep

__all__ = ["CONTROLLER_STUDY", "ControllerStudyResult", "compare_controllers", "slope_boundary", "speed_bound"]

#: the study's choices (one home): strings, laws, gains relative to the string's Z and ω₁
CONTROLLER_STUDY = {
    "unit": dict(mu_k_ratio=0.6, v_s=0.1, viscous=0.05, targets=(0.1, 1.5), mu_s=(0.3, 1.5), T=80.0, T_quick=40.0,
                 dt=0.01, cells=None, solver="characteristics", series=dict(target=0.25, mu_s=1.0)),
    "field": dict(mu_k_ratio=0.6, v_s=1.0, viscous=10.0, targets=(2.0, 12.0), mu_s=(4000.0, 12000.0), T=60.0,
                  T_quick=20.0, dt=4e-3, cells=100, solver="pde", series=dict(target=6.0, mu_s=8000.0)),
    # stiff PI: kp = ki/ω-scale = 50 Z (|r| ≈ 0.96); ZTorque ki = 0.25 Z ω₁ (|r(iω₁)| ≈ 0.125);
    # SoftTorque reflection 0.1; FC: ψ = 2r e^{−t} + 0.1 r, k = Z r (the natural torque scale)
    "pi_ratio": 50.0, "ztorque_ki_ratio": 0.25, "softtorque_reflection": 0.1,
    # the study's divergence bound (drill.studies.verdict): a run whose bit speed exceeds
    # 10 (r + μ_s/(ΓZ)) has failed (r the target; μ_s/(ΓZ) the speed at which the string's impedance
    # carries the static torque).  Measured on the quick map: the runs that did not diverge stay below
    # 0.18 of it, the field-string FC runs that blew up reach 1e3 - 1e4 times it.  (No torque bound:
    # the stiff PI's start-up kick kp r is a large torque by design.)
    "bound_factor": 10.0,
}
CONTROLLER_NAMES = ("PI", "SoftTorque", "ZTorque", "FC")


def _string(name: str, mu_s: float):
    """The drill string of the study with a Stribeck bit of static level μ_s."""
    from drill.model.drill_string import DrillString
    from drill.model.friction import Stribeck

    P = CONTROLLER_STUDY[name]
    law = Stribeck(mu_s, P["mu_k_ratio"] * mu_s, P["v_s"], P["viscous"])
    if name == "unit":
        return DrillString(1.0, 1.0, 1.0, 1.0, 1.0, law)
    from drill.studies.fieldscale import field_sections_model

    return field_sections_model(bit_friction=law)


def make_controller(kind: str, model, target: float):
    """The study's controller ``kind`` (one of :data:`CONTROLLER_NAMES`) for ``model`` at ``target``."""
    from drill.control.controllers import PI, SoftTorque, ZTorque, lowest_mode, string_impedance
    from drill.control.funnel import Funnel, FunnelController

    Z = string_impedance(model)
    om1 = lowest_mode(model)[0]
    S = CONTROLLER_STUDY
    if kind == "PI":
        return PI(target, S["pi_ratio"] * Z, S["pi_ratio"] * Z)
    if kind == "SoftTorque":
        return SoftTorque(target, reflection=S["softtorque_reflection"])
    if kind == "ZTorque":
        return ZTorque(target, S["ztorque_ki_ratio"] * Z * om1)
    if kind == "FC":
        return FunnelController(Funnel(2.0 * target, 1.0, 0.1 * target), yref=target, k=Z * target,
                                allow_nonuniform=not model.is_uniform)
    raise ValueError(f"controller kind must be one of {CONTROLLER_NAMES}, got {kind!r}")


def slope_boundary(name: str, mu_s: float) -> float:
    """r* with (μ_s − μ_k)/v_s e^{−r*/v_s} − viscous = Γ Z (module docstring); 0 if the slope never
    exceeds Γ Z."""
    from drill.control.controllers import string_impedance

    P = CONTROLLER_STUDY[name]
    m = _string(name, mu_s)
    d = (1.0 - P["mu_k_ratio"]) * mu_s / P["v_s"]
    damp = m.Gamma * string_impedance(m) + P["viscous"]
    return P["v_s"] * math.log(d / damp) if d > damp else 0.0


def speed_bound(name: str, target: float, mu_s: float) -> float:
    """The bit-speed bound of a case, ``bound_factor`` (r + μ_s/(ΓZ)) (:data:`CONTROLLER_STUDY`):
    beyond it the run has diverged and counts as failed."""
    from drill.control.controllers import string_impedance

    m = _string(name, mu_s)
    return CONTROLLER_STUDY["bound_factor"] * (abs(target) + mu_s / (m.Gamma * string_impedance(m)))


def _run(name: str, kind: str, target: float, mu_s: float, T: float):
    from drill.simulation import simulate

    P = CONTROLLER_STUDY[name]
    m = _string(name, mu_s)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")             # the FC outside Theorem 4.1 (non-monotone F_e) says so
        return simulate(m, controller=make_controller(kind, m, target), T=T, dt=P["dt"], cells=P["cells"],
                        solver=P["solver"], warn=False)


def _case(p: dict) -> dict:
    """One case of the map (a sweep worker): the metrics of the second half, or the failure (a
    SolverFailure, a funnel left, or a run past :func:`speed_bound`:
    :func:`drill.studies.verdict.run_verdict`) with its reason in ``note``."""
    from drill.errors import SolverFailure
    from drill.metrics import stickslip_metrics
    from drill.studies.verdict import RunVerdict, run_verdict

    try:
        r = _run(p["string"], p["controller"], p["target"], p["mu_s"], p["T"])
        verdict = run_verdict(r, speed_bound=speed_bound(p["string"], p["target"], p["mu_s"]))
    except SolverFailure as exc:
        verdict = RunVerdict.of_failure(exc)
    if verdict.failed:
        out = {k: float("nan") for k in _COLUMNS[1:-1]}
        return {"regime": "failed", **out, "note": verdict.reason[:160]}
    mt = stickslip_metrics(r.t, r.y, r.z, r.u, t_from=0.5 * p["T"])
    return {**mt.as_dict(), "note": ""}


def _columns() -> tuple[str, ...]:
    from dataclasses import fields

    from drill.metrics import StickSlipMetrics

    return (*(f.name for f in fields(StickSlipMetrics)), "note")


#: the map's result columns (what :func:`_case` returns): the fields of
#: :class:`drill.metrics.StickSlipMetrics` (the regime first) and the failure's ``note``
_COLUMNS = _columns()


@dataclass
class ControllerStudyResult:
    """The rows of the map, the time series and the written files."""

    rows: list[dict]
    series: dict
    files: list[str] = field(default_factory=list)

    def failed(self) -> list[dict]:
        """The rows of the map whose run failed (regime "failed"; the reason in ``note``)."""
        return [r for r in self.rows if r["regime"] == "failed"]

    def table(self) -> str:
        """A Markdown table of the metrics, one line per string × controller (medians over the map)
        and the counts of the regimes."""
        lines = ["| string | controller | steady | oscillating | stick-slip | sticking | failed | median severity | "
                 "median peak torque | median energy |", "|" + "---|" * 10]
        for s in dict.fromkeys(r["string"] for r in self.rows):
            for c in CONTROLLER_NAMES:
                rr = [r for r in self.rows if r["string"] == s and r["controller"] == c]
                cnt = {g: sum(r["regime"] == g for r in rr) for g in ("steady", "oscillating", "stick-slip",
                                                                       "sticking", "failed")}
                ok = [r for r in rr if r["regime"] != "failed"]
                med = (lambda k: float(np.median([r[k] for r in ok])) if ok else float("nan"))
                lines.append(f"| {s} | {c} | " + " | ".join(str(cnt[g]) for g in cnt)
                             + f" | {med('severity'):.3g} | {med('peak_torque'):.4g} | {med('energy_supplied'):.4g} |")
        return "\n".join(lines)


def compare_controllers(out: str, *, quick: bool = False, workers: int | None = None, dask=None,
                        resume: bool = False, overwrite: bool = False, progress: bool = True,
                        plots: bool = True) -> ControllerStudyResult:
    """The study of the module docstring.  ``quick``: 3 × 3 map on the unit string and 2 × 2 on the
    field string, shorter runs."""
    os.makedirs(out, exist_ok=True)
    cases = []
    for name in ("unit", "field"):
        P = CONTROLLER_STUDY[name]
        n = (3 if name == "unit" else 2) if quick else (7 if name == "unit" else 5)
        T = P["T_quick"] if quick else P["T"]
        for mu in np.round(np.linspace(*P["mu_s"], n), 6):
            for r in np.round(np.linspace(*P["targets"], n), 6):
                for c in CONTROLLER_NAMES:
                    cases.append({"string": name, "controller": c, "target": float(r), "mu_s": float(mu), "T": T,
                                  "r_star": slope_boundary(name, float(mu))})
    sw = run_sweep(_case, cases, os.path.join(out, "controllers_map.csv"), label="compare-controllers", columns=_COLUMNS,
                   workers=workers, dask=dask, resume=resume, overwrite=overwrite, progress=progress)
    series = {}
    for name in ("unit", "field"):
        P = CONTROLLER_STUDY[name]
        T = P["T_quick"] if quick else P["T"]
        series[name] = {}
        for c in CONTROLLER_NAMES:
            try:
                r = _run(name, c, P["series"]["target"], P["series"]["mu_s"], T)
                series[name][c] = {"t": r.t, "y": r.y, "u": r.u}
            except Exception as exc:  # noqa: BLE001 - a failed controller is a result of the study
                from drill.errors import SolverFailure

                if not isinstance(exc, SolverFailure):
                    raise
                part = getattr(exc, "result", None)
                if part is not None:
                    series[name][c] = {"t": part.t, "y": part.y, "u": part.u}
    res = ControllerStudyResult(rows=[dict(r) for r in sw.rows], series=series, files=[sw.path])
    srows = []
    for name, ss in series.items():
        for c, s in ss.items():
            step = max(1, s["t"].size // 2000)
            srows += [{"string": name, "controller": c, "t": float(a), "y": float(b), "u": float(d)}
                      for a, b, d in zip(s["t"][::step], s["y"][::step], s["u"][::step])]
    # the study's own files (the map's CSV is the sweep's) replace an earlier set as a whole or not
    # at all (drill._io.output_set)
    with output_lock(out, "drill compare-controllers"), output_set(out) as stage:
        write_csv(os.path.join(stage, "controllers_series.csv"), srows, ["string", "controller", "t", "y", "u"])
        with atomic_write(os.path.join(stage, "controllers_metrics.md")) as fh:
            fh.write(res.table() + "\n")
        if plots:
            from drill.plotting.controllers import plot_controller_regimes, plot_controller_series

            for name in ("unit", "field"):
                plot_controller_regimes([r for r in res.rows if r["string"] == name], name,
                                        os.path.join(stage, f"controllers_regimes_{name}.png"))
            plot_controller_series(series, CONTROLLER_STUDY, os.path.join(stage, "controllers_series.png"))
        written = sorted(os.listdir(stage))
    res.files += [os.path.join(out, f) for f in written]
    return res
