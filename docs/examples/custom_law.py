"""Two friction laws written by a user against the public interface of :class:`monotone.ScalarLaw`,
in this file only (no toolkit file edited).  Each runs on every path of the toolkit: the fast
stepper (``drill.simulate``), its conic path (``solver="clarabel"``), the characteristics solvers
(``drill.numerics.characteristics.simulate``, the closed loop's ``solver="characteristics"``), the closed
loop on every plant, and monotone's resolvents (``prox_clarabel``, ``resolve_sum``).

* :class:`SmoothCoulomb` -- F(v) = level·v/√(v² + ε²), a smooth law: subclass
  :class:`monotone.SmoothLaw` and give ``value`` and ``derivative``; the resolvent (the root of
  v + λF(v) = x by the safeguarded Newton method of ``monotone.roots``), its slope, the image and
  the float resolvent of the hot loops are derived.  As distributed friction on the PDE plant the
  step then takes a damped Newton method on the tridiagonal system H + hΔ·diag(F'(v)) with these
  two hooks alone (``drill.numerics.dfriction``: globally convergent for monotone F, and for a
  non-monotone law with ``gamma`` under the stepper's step condition).  Optional hooks written
  here: float versions of F and F' (``math`` instead of numpy, for the sequential loops), the
  Lipschitz constant ``lipschitz`` = sup F' (the step then uses the fixed point on the factorised
  friction-free step where it contracts fast, h·L/ρ <= 0.05; measured by
  ``benchmarks/bench_custom_law.py`` the law with and without it runs within 2x of the built-in
  law on every path, so no path warns for its absence) and the conic form of the potential
  level(√(v² + ε²) − ε) (a second-order cone, for clarabel), and ``_params`` (the constructor's
  parameter names: a callable ξ ↦ SmoothCoulomb(level(ξ), …) along the string is then one law with
  array parameters, as fast as the built-in family; without it the step warns, SlowPathWarning).  Same graph as the built-in
  :class:`drill.model.friction.RegularisedCoulomb`.
* :class:`CoulombViscous` -- F(v) = level·Sgn(v) + viscous·v, a set-valued law written from
  scratch on :class:`monotone.ScalarLaw`: the two required hooks ``_resolvent`` (soft
  thresholding) and ``_bounds``, and the optional float resolver, resolvent slope (semismooth
  Newton), conic form, polyhedral pieces (exact active-set polish) and potential.  Same graph as
  the built-in :class:`monotone.Coulomb`.

Run ``python docs/examples/custom_law.py`` to see both laws drive the drill string.
"""
from __future__ import annotations

import math

import numpy as np

from monotone import ScalarLaw, SmoothLaw
from monotone.laws import law_parameter


class SmoothCoulomb(SmoothLaw):
    """F(v) = level·v/√(v² + ε²) (smooth, monotone, creeps instead of sticking).  ``level``, ``eps``:
    numbers or 1-D numpy arrays (one value per entry)."""

    # optional: the constructor's parameter names.  A callable ξ -> SmoothCoulomb(level(ξ), ...) as
    # distributed friction then merges into one law with array parameters (monotone.laws.batch_laws),
    # evaluated at the cost of one law; without it every node's law is evaluated on its own (slower,
    # and the path says so once: monotone.laws.SlowPathWarning naming `_params`)
    _params = ("level", "eps")

    def __init__(self, level=1.0, eps=1e-3):
        self.level = law_parameter("SmoothCoulomb", "level", level, ">= 0")
        self.eps = law_parameter("SmoothCoulomb", "eps", eps, "> 0")

    # required: F and F' (vectorised)
    def value(self, v):
        v = np.asarray(v, float)
        return self.level * v / np.sqrt(v * v + self.eps ** 2)

    def derivative(self, v):
        v = np.asarray(v, float)
        return self.level * self.eps ** 2 / (v * v + self.eps ** 2) ** 1.5

    # optional: float versions for the sequential hot loops
    def scalar_value(self, v: float) -> float:
        return self.level * v / math.sqrt(v * v + self.eps * self.eps)

    def scalar_derivative(self, v: float) -> float:
        e2 = self.eps * self.eps
        return self.level * e2 / (v * v + e2) ** 1.5

    # optional: sup F' (the stepper's contraction test: the fixed point where it contracts fast;
    # without it the step takes the damped Newton method, as fast), the potential and its conic form
    @property
    def lipschitz(self) -> float:
        return self.level / self.eps

    def potential(self, v):
        v = np.asarray(v, float)
        return self._out(self.level * (np.sqrt(v * v + self.eps ** 2) - self.eps), v)

    def conic_potential(self, B, cols, s, c):
        """c·level·√((s y)² + ε²): an epigraph variable t with (t, s y, ε) in a second-order cone."""
        m = cols.size
        t = B.new_vars(m)
        B.lin(t, c * self.level)
        base = 3 * np.arange(m)
        # rows of s = b - A z in the cone: (t, s*y, eps)
        B.rows_("soc", 3 * m, np.concatenate([base, base + 1]), np.concatenate([t, cols]),
                np.concatenate([-np.ones(m), -np.asarray(s, float) * np.ones(m)]),
                np.column_stack([np.zeros(m), np.zeros(m), np.broadcast_to(self.eps, (m,))]).ravel())

    def __repr__(self) -> str:
        return f"SmoothCoulomb(level={self.level}, eps={self.eps})"


class CoulombViscous(ScalarLaw):
    """F(v) = level·Sgn(v) + viscous·v with Sgn(0) = [-1, 1]: exact sticking."""

    def __init__(self, level: float = 1.0, viscous: float = 0.0):
        if not (math.isfinite(level) and level >= 0 and math.isfinite(viscous) and viscous >= 0):
            raise ValueError(f"CoulombViscous: level and viscous must be finite and >= 0, got {level}, {viscous}")
        self.level, self.viscous = float(level), float(viscous)

    # required: the resolvent (soft thresholding) and the image bounds
    def _resolvent(self, x, lam):
        return np.sign(x) * np.maximum(np.abs(x) - lam * self.level, 0.0) / (1.0 + lam * self.viscous)

    def _bounds(self, v):
        v = np.asarray(v, float)
        lo = np.where(v > 0, self.level, -self.level) + self.viscous * v
        hi = np.where(v < 0, -self.level, self.level) + self.viscous * v
        return lo, hi

    # optional: float resolvent, its slope, conic form, polyhedral pieces, potential
    def scalar_resolver(self):
        a, b = self.level, self.viscous

        def res(x: float, lam: float, v0: float | None = None) -> float:
            m = abs(x) - lam * a
            return math.copysign(m, x) / (1.0 + lam * b) if m > 0.0 else 0.0
        return res

    def resolvent_slope(self, x, lam):
        x = np.asarray(x, float)
        return np.where(np.abs(x) > lam * self.level, 1.0 / (1.0 + lam * self.viscous), 0.0)

    def conic_potential(self, B, cols, s, c):
        """c·(level |s y| + viscous (s y)²/2): an epigraph t >= |y| and a quadratic term."""
        if self.viscous > 0:
            B.quad(cols, c * self.viscous * s * s)
        if self.level > 0:
            t = B.new_vars(cols.size)
            B.lin(t, c * self.level * s)
            B.leq([(cols, 1.0), (t, -1.0)], np.zeros(t.size))
            B.leq([(cols, -1.0), (t, -1.0)], np.zeros(t.size))

    def pieces(self):
        a, b = self.level, self.viscous
        if a == 0:
            return [(0, 0.0, b, -np.inf, np.inf)]
        return [(1, 0.0, 0.0, -a, a), (0, a, b, 0.0, np.inf), (0, -a, b, -np.inf, 0.0)]

    def potential(self, v):
        v = np.asarray(v, float)
        return self._out(self.level * np.abs(v) + 0.5 * self.viscous * v * v, v)

    def __repr__(self) -> str:
        return f"CoulombViscous(level={self.level}, viscous={self.viscous})"


if __name__ == "__main__":
    import drill

    for bit in (SmoothCoulomb(0.5, 1e-3), CoulombViscous(0.5, 0.1)):
        m = drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, bit, distributed_friction=CoulombViscous(0.02, 0.05))
        for solver in ("fast", "clarabel"):
            r = drill.simulate(m, torque=1.0, T=5.0, dt=1e-2, cells=50, solver=solver)
            print(f"{bit!r:45s} solver={solver:9s} y(5) = {r.y[-1]:.12f}")
