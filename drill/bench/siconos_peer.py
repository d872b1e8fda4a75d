"""Peer of figure 5 of ``drill bench``: Siconos (Debian ``python3-siconos``) on the toolkit's
staggered semi-discretisation.

The open-loop case (:class:`drill.bench.cases.OpenLoopCase`) on a uniform staggered grid with N cells, h = ℓ/N
(docs/architecture.md): x = (τ_0..τ_{N−1}, v_0..v_{N−1}, v_N),

    τ_c' = (v_{c+1} − v_c)/h,
    ρ (h/2) v_0' = G τ_0 − u(t),
    ρ h v_j'     = G (τ_j − τ_{j−1}),                 j = 1..N−1,
    J_h v_N'     ∈ −Γ G τ_{N−1} − viscous·v_N − μ Sgn(v_N),   J_h = J + Γ ρ h/2,

(the bit carries the string's last half dual cell, as ``drill.numerics.grid.StaggeredGrid`` does by
default, ``lump_bit_mass=True``; with ``lump_bit_mass=False`` J_h = J),
i.e. x' = A x + b(t) + B λ with the relay law λ ∈ −Sgn(C x), C x = v_N, B = (μ/J_h) e_N: a
``FirstOrderLinearDS`` + ``FirstOrderLinearTIR`` + ``RelayNSL(1, −1, 1)``, integrated by
``EulerMoreauOSI(θ = 1)`` (Euler–Moreau = implicit Euler for this system) with a ``Relay``
one-step problem, in a hand-written time loop (Siconos' style) that sets b(t_{k+1}) each step.
Siconos' matrices are dense.

Siconos installs for the Debian system interpreter (``/usr/bin/python3``), not the toolkit's
Python, so this file is both the script run under that interpreter (``__main__``, needs numpy and
siconos only: the module imports nothing of the toolkit at its top) and the wrapper
:func:`run_siconos` that runs it, located by this module's own path inside the installed
package, in a subprocess.
:func:`implicit_euler_staggered` integrates the *same* semi-discrete system by plain implicit
Euler (sparse LU, closed-form Coulomb resolvent) so that the Siconos wiring can be checked.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["SiconosUnavailable", "SiconosResult", "siconos_python", "siconos_available",
           "run_siconos", "bit_mass", "staggered_matrices", "implicit_euler_staggered"]

_CASE_KEYS = ("length", "density", "shear_modulus", "bit_inertia", "Gamma", "mu", "viscous",
              "T", "ramp_time", "amplitude")


class SiconosUnavailable(RuntimeError):
    """Siconos cannot be run here; the message says exactly why."""


@dataclass
class SiconosResult:
    t: np.ndarray
    y: np.ndarray
    wall_time: float          # time of the stepping loop only
    setup_time: float         # building the Siconos objects
    steps: int
    cells: int
    dt: float
    info: dict = field(default_factory=dict)


def _case_dict(case) -> dict:
    return {k: float(getattr(case, k)) for k in _CASE_KEYS}


def bit_mass(cells: int, p: dict, lump_bit_mass: bool = True) -> float:
    """J_h = J + Γ ρ h/2 (lumped) or J."""
    return p["bit_inertia"] + (p["Gamma"] * p["density"] * p["length"] / (2 * int(cells))
                               if lump_bit_mass else 0.0)


def staggered_matrices(cells: int, p: dict, lump_bit_mass: bool = True):
    """Dense (A, b_unit, bit index) of the staggered semi-discretisation (module docstring):
    x' = A x + b_unit·u(t) + (μ/J_h) e_bit λ."""
    N = int(cells)
    if N != cells or N < 1:
        raise ValueError(f"cells must be a positive integer, got {cells!r}")
    h = p["length"] / N
    G, rho, Gam = p["shear_modulus"], p["density"], p["Gamma"]
    J = bit_mass(N, p, lump_bit_mass)
    n = 2 * N + 1
    A = np.zeros((n, n))
    iv = N  # first velocity index; velocity j is x[N + j], j = 0..N (j = N: bit)
    for c in range(N):
        A[c, iv + c + 1] = 1.0 / h
        A[c, iv + c] = -1.0 / h
    A[iv + 0, 0] = 2.0 * G / (rho * h)
    for j in range(1, N):
        A[iv + j, j] = G / (rho * h)
        A[iv + j, j - 1] = -G / (rho * h)
    A[iv + N, N - 1] = -Gam * G / J
    A[iv + N, iv + N] = -p["viscous"] / J
    b_unit = np.zeros(n)
    b_unit[iv] = -2.0 / (rho * h)
    return A, b_unit, iv + N


def _torque(t: float, p: dict) -> float:
    return p["amplitude"] * min(t / p["ramp_time"], 1.0)


def implicit_euler_staggered(cells: int, dt: float, case, lump_bit_mass: bool = True
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Plain implicit Euler on the same semi-discretisation: (I − dt A) x_k = x_{k−1} + dt b_k
    + dt (μ/J_h) e_bit λ_k, λ_k ∈ −Sgn(v_N,k), solved exactly (sparse LU + soft threshold).
    Returns (t, y)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    p = _case_dict(case)
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    A, b_unit, ib = staggered_matrices(cells, p, lump_bit_mass)
    Jh = bit_mass(cells, p, lump_bit_mass)
    n = A.shape[0]
    steps = int(round(p["T"] / dt))
    if abs(steps * dt - p["T"]) > 1e-9 * p["T"]:
        raise ValueError(f"dt must divide T = {p['T']}, got dt = {dt}")
    lu = splu(sp.csc_matrix(np.eye(n) - dt * A))
    e = np.zeros(n)
    e[ib] = 1.0
    g = lu.solve(e)
    kappa = dt * p["mu"] / Jh * g[ib]
    x = np.zeros(n)
    t = dt * np.arange(steps + 1)
    y = np.zeros(steps + 1)
    for k in range(1, steps + 1):
        xf = lu.solve(x + dt * _torque(t[k], p) * b_unit)
        vf = xf[ib]
        lam = -np.clip(vf / kappa, -1.0, 1.0) if kappa > 0 else 0.0
        x = xf + dt * p["mu"] / Jh * lam * g
        y[k] = x[ib]
    return t, y


# ------------------------------------------------------------------ subprocess wrapper --------

def siconos_python() -> str | None:
    """The interpreter that has Siconos: $SICONOS_PYTHON, else /usr/bin/python3 if it exists."""
    cand = os.environ.get("SICONOS_PYTHON") or "/usr/bin/python3"
    return cand if (os.path.exists(cand) or shutil.which(cand)) else None


def siconos_available() -> tuple[bool, str]:
    """(True, version) if Siconos runs; else (False, the exact reason)."""
    py = siconos_python()
    if py is None:
        return False, ("no interpreter with Siconos: /usr/bin/python3 does not exist and "
                       "SICONOS_PYTHON is not set (apt-get install python3-siconos)")
    try:
        out = subprocess.run([py, "-c", "import numpy, siconos.kernel as k; import siconos;"
                              "print(getattr(siconos, '__version__', '?'))"],
                             capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"running {py} failed: {exc}"
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["?"])[-1]
        return False, f"{py} cannot import siconos ({last}); apt-get install python3-siconos"
    version = out.stdout.strip()
    try:  # the Python module reports no version; the Debian package does
        dq = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "python3-siconos"],
                            capture_output=True, text=True, timeout=10)
        if dq.returncode == 0 and dq.stdout.strip():
            version = dq.stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        pass
    return True, version


def run_siconos(cells: int, dt: float, case, *, theta: float = 1.0, timeout: float = 600.0,
                sample_every: int = 1, threads: int = 1, lump_bit_mass: bool = True
                ) -> SiconosResult:
    """Run the Siconos peer in a subprocess with the Siconos interpreter.

    ``threads`` sets OPENBLAS/OMP/MKL_NUM_THREADS of the subprocess (default 1, like the
    toolkit's single-threaded step; on a loaded 2-core machine threaded BLAS was 4x slower).

    Raises :class:`SiconosUnavailable` with the reason if Siconos cannot be run."""
    ok, why = siconos_available()
    if not ok:
        raise SiconosUnavailable(why)
    version = why
    if int(cells) != cells or cells < 1:
        raise ValueError(f"cells must be a positive integer, got {cells!r}")
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if not 0.0 < theta <= 1.0:
        raise ValueError(f"theta must be in (0, 1], got {theta!r}")
    args = {"cells": int(cells), "dt": float(dt), "theta": float(theta),
            "sample_every": int(sample_every), "case": _case_dict(case),
            "lump_bit_mass": bool(lump_bit_mass)}
    env = dict(os.environ)
    threads = str(int(threads))
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = threads
    # run this file as __main__ without putting the package directory on the child's sys.path
    launch = "import runpy, sys; path = sys.argv[1]; sys.argv = sys.argv[1:]; runpy.run_path(path, run_name='__main__')"
    out = subprocess.run([siconos_python(), "-c", launch, str(Path(__file__).resolve()), json.dumps(args)],
                         capture_output=True, text=True, timeout=timeout, env=env)
    if out.returncode != 0:
        raise SiconosUnavailable(f"Siconos run failed (exit {out.returncode}): "
                                 + out.stderr.strip()[-2000:])
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1]
    res = json.loads(line)
    return SiconosResult(t=np.array(res["t"]), y=np.array(res["y"]), wall_time=res["wall"],
                         setup_time=res["setup"], steps=res["steps"], cells=int(cells),
                         dt=float(dt), info={"version": version, "cpu": res.get("cpu"),
                                             "solver": res.get("solver")})


# ------------------------------------------------------------------ the Siconos script --------

def _siconos_main(args: dict) -> dict:  # runs under the Siconos interpreter
    import siconos
    import siconos.kernel as sk

    p = args["case"]
    cells, dt, theta = args["cells"], args["dt"], args["theta"]
    t0 = time.perf_counter()
    lump = args.get("lump_bit_mass", True)
    A, b_unit, ib = staggered_matrices(cells, p, lump)
    n = A.shape[0]
    ds = sk.FirstOrderLinearDS(np.zeros(n), A)
    ds.setbPtr(np.zeros(n))
    C = np.zeros((1, n))
    C[0, ib] = 1.0
    B = np.zeros((n, 1))
    B[ib, 0] = p["mu"] / bit_mass(cells, p, lump)
    rel = sk.FirstOrderLinearTIR(C, B)
    rel.setDPtr(np.zeros((1, 1)))
    inter = sk.Interaction(sk.RelayNSL(1, -1.0, 1.0), rel)
    nsds = sk.NonSmoothDynamicalSystem(0.0, p["T"])
    nsds.insertDynamicalSystem(ds)
    nsds.link(inter, ds)
    osi = sk.EulerMoreauOSI(theta)
    td = sk.TimeDiscretisation(0.0, dt)
    relay = sk.Relay()
    sim = sk.TimeStepping(nsds, td, osi, relay)
    setup = time.perf_counter() - t0
    ts, ys = [0.0], [0.0]
    steps = 0
    every = max(1, args.get("sample_every", 1))
    t1 = time.perf_counter()
    c1 = time.process_time()
    while sim.hasNextEvent():
        t = sim.nextTime()
        ds.setbPtr(_torque(t, p) * b_unit)
        sim.computeOneStep()
        steps += 1
        if steps % every == 0:
            ts.append(t)
            ys.append(float(ds.x()[ib]))
        sim.nextStep()
    wall = time.perf_counter() - t1
    cpu = time.process_time() - c1
    return {"t": ts, "y": ys, "wall": wall, "cpu": cpu, "setup": setup, "steps": steps,
            "version": getattr(siconos, "__version__", "?"), "solver": "Relay (default solver)"}


if __name__ == "__main__":
    print(json.dumps(_siconos_main(json.loads(sys.argv[1]))))
