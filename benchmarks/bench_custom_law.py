"""CPU time of a user-defined friction law (docs/examples/custom_law.py) against the built-in law of
the same graph, on each path (issue 12, item 1 and issue 26, item 5: within 2x of the built-in).
Medians of ``--repeat`` interleaved runs of process CPU time, in one process; the ratio user /
built-in is what counts, with its spread (the ratios of the individual rounds, min-max).  "user,
no lipschitz" is the recipe's smooth law without the optional ``lipschitz`` hook (only
``value``/``derivative`` and their float forms); for context also ``monotone.MonotoneFunction``
standing for the same law (the generic path).

    PYTHONPATH=. python benchmarks/bench_custom_law.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import importlib.util
import statistics
from pathlib import Path

import numpy as np

import drill
from monotone.solvers.banded import BandedInclusion
from drill.bench.timing import alternating
import drill.numerics.characteristics as ch
import monotone as mt
from drill.control.closed_loop import simulate_closed_loop
from drill.model.friction import RegularisedCoulomb
from drill.control.funnel import Funnel, FunnelController

_EX = Path(__file__).resolve().parents[1] / "docs" / "examples" / "custom_law.py"
_spec = importlib.util.spec_from_file_location("custom_law", _EX)
custom_law = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(custom_law)


def model(bit, fd=None):
    return drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, bit, distributed_friction=fd)


def torque(t):
    return 1.5 * np.sin(2.0 * t)


class NoLipschitz(custom_law.SmoothCoulomb):
    """The recipe's smooth law without the optional ``lipschitz`` hook (the PDE step takes the damped
    Newton method of drill.numerics.dfriction instead of the fixed point)."""

    lipschitz = None


class NoLipschitzFamily(NoLipschitz):
    """The same, declaring ``_params`` (a callable ξ -> law(level(ξ)) merges into one law)."""

    _params = ("level", "eps")


def varying(cls):
    """F_d(ξ, ·) = cls(0.02 (1 + ξ), 0.05 + 0.02 ξ): a law varying along the string (a callable)."""
    return lambda xi: cls(0.02 * (1.0 + xi), 0.05 + 0.02 * xi)


def banded_solves(law, n=400, rounds=40):
    """monotone's BandedInclusion with the smooth ``law`` at every entry: ``rounds`` solves of a
    tridiagonal H y + λ W F(y) ∋ b (b random, warm-started from the last solution)."""
    rng = np.random.default_rng(1)
    d, e = np.full(n, 2.2), np.full(n - 1, -1.0)
    inc = BandedInclusion([d, e], law, np.ones(n), 0.05, tol=1e-12, rows=True)
    y = np.zeros(n)
    for _ in range(rounds):
        y = inc.solve(rng.normal(scale=0.5, size=n), y0=y).value
    return y


def generic(level, eps):
    return mt.MonotoneFunction(lambda v: level * v / np.sqrt(v * v + eps * eps), lipschitz=level / eps)


CASES = {
    # path: (run(bit_law, fd_law), {name: (bit factory, fd factory)})
    "fast stepper, smooth bit + smooth F_d (drill.simulate)": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=20.0, dt=1e-2, cells=50),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), lambda: RegularisedCoulomb(0.02, 0.05)),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: custom_law.SmoothCoulomb(0.02, 0.05)),
         "user, no lipschitz": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: NoLipschitz(0.02, 0.05)),
         "MonotoneFunction": (lambda: generic(0.5, 1e-3), lambda: generic(0.02, 0.05))}),
    "fast stepper, smooth bit + smooth F_d, 5000 cells": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=2.0, dt=1e-2, cells=5000),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), lambda: RegularisedCoulomb(0.02, 0.05)),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: custom_law.SmoothCoulomb(0.02, 0.05)),
         "user, no lipschitz": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: NoLipschitz(0.02, 0.05))}),
    "fast stepper, Coulomb bit + smooth F_d (drill.simulate)": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=20.0, dt=1e-2, cells=50),
        {"built-in": (lambda: mt.Coulomb(0.5, 0.1), lambda: RegularisedCoulomb(0.02, 0.05)),
         "user": (lambda: custom_law.CoulombViscous(0.5, 0.1), lambda: custom_law.SmoothCoulomb(0.02, 0.05)),
         "user, no lipschitz": (lambda: custom_law.CoulombViscous(0.5, 0.1), lambda: NoLipschitz(0.02, 0.05))}),
    "fast stepper, Coulomb bit + smooth F_d varying along the string": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=20.0, dt=1e-2, cells=50),
        {"built-in": (lambda: mt.Coulomb(0.5, 0.1), lambda: varying(RegularisedCoulomb)),
         "user": (lambda: custom_law.CoulombViscous(0.5, 0.1), lambda: varying(custom_law.SmoothCoulomb)),
         "user, no lipschitz": (lambda: custom_law.CoulombViscous(0.5, 0.1), lambda: varying(NoLipschitzFamily))}),
    "layered plant, Coulomb bit + smooth F_d varying along the string": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=20.0, dt=1e-2, solver="layered"),
        {"built-in": (lambda: mt.Coulomb(0.5, 0.1), lambda: varying(RegularisedCoulomb)),
         "user": (lambda: custom_law.CoulombViscous(0.5, 0.1), lambda: varying(custom_law.SmoothCoulomb)),
         "user, no lipschitz": (lambda: custom_law.CoulombViscous(0.5, 0.1), lambda: varying(NoLipschitzFamily))}),
    "closed loop, PDE plant (smooth bit, smooth F_d)": (
        lambda b, f: simulate_closed_loop(model(b, f), FunnelController(Funnel(8.0, 1.0, 0.1), 2.0, 1.0),
                                          T=10.0, dt=0.01, cells=50),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), lambda: RegularisedCoulomb(0.02, 0.05)),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: custom_law.SmoothCoulomb(0.02, 0.05)),
         "user, no lipschitz": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: NoLipschitz(0.02, 0.05))}),
    "layered plant, smooth bit + smooth F_d (solver='layered')": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=20.0, dt=1e-2, solver="layered"),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), lambda: RegularisedCoulomb(0.02, 0.05)),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: custom_law.SmoothCoulomb(0.02, 0.05)),
         "user, no lipschitz": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: NoLipschitz(0.02, 0.05))}),
    "closed loop, characteristic grid (smooth bit, smooth F_d)": (
        lambda b, f: simulate_closed_loop(model(b, f), FunnelController(Funnel(8.0, 1.0, 0.1), 2.0, 1.0),
                                          T=10.0, dt=0.01, solver="characteristics"),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), lambda: RegularisedCoulomb(0.02, 0.05)),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: custom_law.SmoothCoulomb(0.02, 0.05)),
         "user, no lipschitz": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: NoLipschitz(0.02, 0.05))}),
    "monotone BandedInclusion (smooth law at 400 entries, 40 solves)": (
        lambda b, f: banded_solves(b),
        {"built-in": (lambda: RegularisedCoulomb(0.3, 0.05), None),
         "user": (lambda: custom_law.SmoothCoulomb(0.3, 0.05), None),
         "user, no lipschitz": (lambda: NoLipschitz(0.3, 0.05), None)}),
    "fast stepper, Coulomb bit + Coulomb F_d (drill.simulate)": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=20.0, dt=1e-2, cells=50),
        {"built-in": (lambda: mt.Coulomb(0.5, 0.1), lambda: mt.Coulomb(0.02, 0.05)),
         "user": (lambda: custom_law.CoulombViscous(0.5, 0.1), lambda: custom_law.CoulombViscous(0.02, 0.05))}),
    "fast stepper, bit only (lean loop)": (
        lambda b, f: drill.simulate(model(b), torque=torque, T=50.0, dt=1e-2, cells=50),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), None),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), None),
         "MonotoneFunction": (lambda: generic(0.5, 1e-3), None)}),
    "characteristics solver (smooth bit)": (
        lambda b, f: ch.simulate(model(b), torque=torque, T=20.0, dt=1e-3),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), None),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), None),
         "MonotoneFunction": (lambda: generic(0.5, 1e-3), None)}),
    "characteristics solver (Coulomb bit)": (
        lambda b, f: ch.simulate(model(b), torque=torque, T=20.0, dt=1e-3),
        {"built-in": (lambda: mt.Coulomb(0.5, 0.1), None),
         "user": (lambda: custom_law.CoulombViscous(0.5, 0.1), None)}),
    "closed loop, PDE plant (smooth bit, Coulomb F_d)": (
        lambda b, f: simulate_closed_loop(model(b, f), FunnelController(Funnel(8.0, 1.0, 0.1), 2.0, 1.0),
                                          T=10.0, dt=0.01, cells=50),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), lambda: mt.Coulomb(0.02, 0.05)),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: custom_law.CoulombViscous(0.02, 0.05))}),
    "solver='clarabel' (smooth bit, Coulomb F_d)": (
        lambda b, f: drill.simulate(model(b, f), torque=torque, T=2.0, dt=1e-2, cells=20, solver="clarabel"),
        {"built-in": (lambda: RegularisedCoulomb(0.5, 1e-3), lambda: mt.Coulomb(0.02, 0.05)),
         "user": (lambda: custom_law.SmoothCoulomb(0.5, 1e-3), lambda: custom_law.CoulombViscous(0.02, 0.05))}),
}


def main(repeat: int = 5, only: str = "") -> list[tuple[str, str, float, float, float, float]]:
    rows = []
    for path, (run, laws) in CASES.items():
        if only not in path:
            continue
        for k, (b, f) in laws.items():      # warm-up (imports, caches)
            run(b(), f() if f else None)
        times: dict[str, list[float]] = {k: [] for k in laws}
        for _ in range(repeat):             # fresh laws every round, the paths in turn
            made = {k: (b(), f() if f else None) for k, (b, f) in laws.items()}
            for k, ts in alternating({k: (lambda bf=bf: run(*bf)) for k, bf in made.items()}, 1)[0].items():
                times[k] += ts
        ref = statistics.median(times["built-in"])
        for k, ts in times.items():
            med = statistics.median(ts)
            pair = [a / b for a, b in zip(ts, times["built-in"])]      # the ratio of each round
            rows.append((path, k, med, med / ref, min(pair), max(pair)))
            print(f"{path:62s} {k:18s} CPU {med * 1e3:9.1f} ms   x{med / ref:5.2f} of built-in "
                  f"(rounds {min(pair):.2f}-{max(pair):.2f})", flush=True)
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", default="", help="run the paths whose name contains this text")
    a = ap.parse_args()
    main(a.repeat, a.only)
