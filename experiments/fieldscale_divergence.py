"""Why the funnel loop on the pipe + collars string diverges on the layered plant and holds on the
PDE plant (docs/numerical_notes.md §5; issue 24 item 6).

    PYTHONPATH=. python experiments/fieldscale_divergence.py [--full]

The case is ``drill fieldscale``'s funnel loop on the sections
(:func:`drill.studies.fieldscale.sectioned_funnel_case`: oracle FC, ψ = 8e^{−t} + 0.2, y_ref = 5,
k = 1e4 N m, T = 30 s, dt = ω/q).  Variants: the plant (layered exact transport; the PDE plant
with implicit Euler or θ = ½, refined in cells and in dt), the string (as is; the joint removed:
one pipe section of the top impedance; the joint impedance-matched: the collars keep their
travel time and take the pipe's impedance), viscous damping along the string.  Prints one table
row per run (diverged = |y| above the study's 50 rad/s bound), then the spectrum and growth rate
of the diverging layered run against the collar section's quarter-wave frequencies, and the
layered plant's energy balance in that run.  ``--full`` adds the PDE runs at 1600 cells and at
dt = ω/3200, ω/12800 (the whole script: 7.5 min wall on the shared 2-core machine, 1.5 min
without ``--full``).
"""
from __future__ import annotations

import math
import sys
import time
import warnings

import numpy as np

from drill.control.closed_loop import simulate_closed_loop
from drill.model.drill_string import DrillString, Section
from drill.model.friction import Coulomb
from drill.numerics.inputs import history
from drill.numerics.layered import LayeredPlant
from drill.numerics.pipeline import run_closed_loop
from drill.studies.fieldscale import SPEED_BOUND, sectioned_funnel_case
from drill.studies.verdict import run_verdict

T = 30.0


def string(kind: str = "sections", eta: float = 0.0) -> DrillString:
    """The study's sectioned string; "uniform": the joint removed (the pipe all the way, same top
    impedance); "matched": the collars with the pipe's impedance and their own travel time."""
    m, _ = sectioned_funnel_case()
    p, c = m.sections
    secs = list(m.sections)
    if kind == "uniform":
        secs = [Section(length=p.length + c.length, density=p.density, shear_modulus=p.shear_modulus)]
    elif kind == "matched":
        Zp, cc = math.sqrt(p.density * p.shear_modulus), math.sqrt(c.shear_modulus / c.density)
        secs = [p, Section(length=c.length, density=Zp / cc, shear_modulus=Zp * cc)]
    return DrillString.from_sections(secs, bit_inertia=m.bit_inertia, Gamma=m.Gamma, bit_friction=m.bit_friction,
                                     distributed_friction=Coulomb(level=0.0, viscous=eta) if eta else None)


def run(kind="sections", solver="layered", q=200, cells=None, scheme="euler", eta=0.0):
    m = string(kind, eta)
    _, ctrl = sectioned_funnel_case()
    if m.is_uniform:
        ctrl.allow_nonuniform = False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        om = ctrl.bind(m, T=T).omega
        kw = {} if solver == "layered" else dict(cells=cells, scheme=scheme)
        t0 = time.perf_counter()
        r = simulate_closed_loop(m, ctrl, T=T, dt=om / q, solver=solver, warn=False, **kw)
    return r, time.perf_counter() - t0


def row(label, plant, **kw):
    r, wall = run(**kw)
    v = run_verdict(r, speed_bound=SPEED_BOUND)
    late = r.t >= T / 2
    big = np.flatnonzero(np.abs(r.y) > SPEED_BOUND)
    state = f"diverged (|y| > {SPEED_BOUND:g} at t = {r.t[big[0]]:.1f} s)" if big.size else (
        "failed: " + v.reason if v.failed else "held")
    print(f"| {label} | {plant} | {state} | {np.max(np.abs(r.y)):.3g} | [{r.y[late].min():.3g}, {r.y[late].max():.3g}] "
          f"| {np.max(np.abs(r.e)):.4f} | {wall:.1f} |", flush=True)
    return r


def spectrum(r, a: float, b: float, n: int = 6) -> str:
    h = r.t[1] - r.t[0]
    s = (r.t >= a) & (r.t < b)
    x = (r.y[s] - r.y[s].mean()) * np.hanning(int(s.sum()))
    F, f = np.abs(np.fft.rfft(x)), np.fft.rfftfreq(x.size, h)
    top = sorted(np.argsort(F)[::-1][:n])
    return ", ".join(f"{f[i]:.1f}" for i in top)


def energy_balance(q: int = 200) -> tuple[float, float, float, float]:
    """The layered plant's balance r_k = E_{k−1} + supplied_k − dissipated_k − E_k in the diverging
    loop: (min r_k/E_k, max r_k/E_k, total supplied, E(T))."""
    m, ctrl = sectioned_funnel_case()
    rec = []

    class Recording(LayeredPlant):
        def step(self, k, v):
            out = super().step(k, v)
            rec.append(self.step_energy()[:3])
            return out

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        law = ctrl.law(m, T=T, warn=False)
        grid = law.time_grid(T, law.bound.omega / q)
        plant = Recording(m, grid, impedance=law.prepare(grid))
        run_closed_loop(law, plant, history(None, 0.0))
    E = np.array(rec)
    r = E[:-1, 0] + E[1:, 1] - E[1:, 2] - E[1:, 0]
    rel = r / np.maximum(np.abs(E[1:, 0]), 1e-300)
    return float(rel.min()), float(rel.max()), float(E[1:, 1].sum()), float(E[-1, 0])


def main(full: bool) -> None:
    print("| string | plant, dt = ω/q | T = 30 s | max\\|y\\| | y on [15, 30] | max\\|e\\| | wall s |")
    print("|---|---|---|---|---|---|---|")
    lay = {q: row("pipe + collars", f"layered, q = {q}", q=q) for q in (100, 200, 400, 800)}
    row("joint removed (pipe only)", "layered, q = 200", kind="uniform")
    row("joint impedance-matched", "layered, q = 200", kind="matched")
    for eta in (0.1, 0.3, 1.0):
        row(f"pipe + collars, F_d = {eta:g}·v N m/m", "layered, q = 200", eta=eta)
    for n in (200, 400, 800) + ((1600,) if full else ()):
        row("pipe + collars", f"PDE implicit Euler, {n} cells, q = {n}", solver="pde", cells=n, q=n)
    if full:
        for q in (3200, 12800):
            row("pipe + collars", f"PDE implicit Euler, 200 cells, q = {q}", solver="pde", cells=200, q=q)
    for n in (200, 400):
        row("pipe + collars", f"PDE θ = ½, {n} cells, q = {n}", solver="pde", cells=n, q=n, scheme="theta")
    m = string()
    c = m.sections[1]
    tau_c = c.length / math.sqrt(c.shear_modulus / c.density)
    r = lay[400]
    env = [float(np.max(np.abs(r.y[(r.t >= a) & (r.t < a + 1)]))) for a in range(15, 29)]
    print(f"\nlayered q = 400: spectral peaks of y on [20, 30] s: {spectrum(r, 20, 30)} Hz; collar quarter-wave "
          f"frequencies (2n+1)/(4τ_c), τ_c = {tau_c:.5f} s: "
          + ", ".join(f"{(2 * n + 1) / (4 * tau_c):.1f}" for n in range(5)) + " Hz")
    print(f"growth rate of max|y| over 1 s windows, 15..29 s: mean {np.mean(np.diff(np.log(env))):.2f} /s")
    lo, hi, sup, ET = energy_balance()
    print(f"layered plant energy balance in the diverging loop (q = 200): r_k/E_k in [{lo:.2e}, {hi:.2e}] "
          f"(>= 0 up to rounding: the plant is passive); supplied by the top {sup:.3e}, E(T) = {ET:.3e}")


if __name__ == "__main__":
    main("--full" in sys.argv[1:])
