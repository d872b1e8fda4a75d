"""The one time grid of every drill run: a uniform :class:`monotone.Partition` of [0, T]
(Def. 2.4 (b)) with the step h = T/n, n = ceil(T/dt), and, for the delayed loops, the relation
of h to the delay ω = ℓ/c (§4 and Thm 3.5).

Every entry point validates its (T, dt) here, and only here: the open loop
(:func:`drill.simulate`), the closed loop (:func:`drill.control.closed_loop.simulate_closed_loop`,
:meth:`drill.FunnelController.check_time_grid`), the characteristics solver
(:func:`drill.numerics.characteristics.simulate`, :class:`drill.numerics.characteristics.CharacteristicsLoop`) and
the studies (``rule="exact"``: T an integer multiple of dt).

    g = TimeGrid(T=10.0, dt=1e-3)                  # g.t, g.n, g.h, g.dt_requested
    g = TimeGrid(10.0, 0.01, omega=1.0, delays="exact", dt_above_T="one step")
    g.delay.exact, g.delay.steps                   # ω/h an integer (to 1e-9), that integer
    d = TimeGrid.delay_of(h, omega)                # the delay check alone (a step, no horizon)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from monotone.evolution import Partition
from monotone.numbers import real_number

__all__ = ["TimeGrid", "Delay"]


@dataclass(frozen=True)
class Delay:
    """How a step h resolves the delay ω: ``ratio`` = ω/h; ``exact`` iff ω/h is an integer (to
    1e-9 relative), then ``steps`` is that integer (delayed values are index shifts), else None
    (delayed values are interpolated linearly between two samples)."""

    omega: float
    h: float
    ratio: float
    exact: bool
    steps: int | None


class TimeGrid(Partition):
    """The uniform partition t_k = k h, h = T/n of [0, T] of a drill run (see the module docstring).

    Parameters
    ----------
    T, dt: horizon and maximal step; n = ceil(T/dt) (``rule="ceil"``) or T/dt exactly
        (``rule="exact"``); at most 5e7 steps (:attr:`Partition.MAX_STEPS`).
    omega: the delay ω = ℓ/c, or None (no delay to resolve).  With ω the step must satisfy
        h <= ω (the delayed values lie in the past of the step).
    delays: "interpolate" (any h <= ω) or "exact" (ω/h must be an integer).
    dt_above_T: "error" (open loop: dt <= T required) or "one step" (closed loop: dt > T gives
        the single step h = T).
    what: the name of the step in the messages ("dt").
    max_delay_samples: bound on ω/h (the characteristics solver stores ω/h samples of the data).

    Attributes: ``t`` (points), ``n``, ``T``, ``h`` (= T/n), ``dt_requested``, ``delay`` (a
    :class:`Delay` or None).  A ``dt`` that divides ω on a horizon T that it does not divide
    warns: the step T/n no longer divides ω and the delayed values become interpolated.  Every bad input is a ValueError naming T or dt and the condition.
    """

    def __init__(self, T, dt, *, omega: float | None = None, delays: str = "interpolate", rule: str = "ceil",
                 dt_above_T: str = "error", what: str = "dt", max_delay_samples: int | None = None):
        T, h0, n = Partition.step_count(T, dt, rule=rule, what=what, dt_above_T=dt_above_T)
        super().__init__(np.linspace(0.0, T, n + 1))
        self.h = T / n
        self.dt_requested = h0
        self.delay = None if omega is None else self.delay_of(self.h, omega, delays=delays, requested=h0,
                                                               max_samples=max_delay_samples)
        if self.delay is not None and not self.delay.exact and h0 != self.h:
            q0 = self.delay.omega / h0
            if abs(q0 - round(q0)) <= 1e-9 * max(1.0, q0):
                import warnings

                from drill.errors import user_stacklevel

                warnings.warn(f"{what} = {h0:.6g} divides ω = {self.delay.omega:.6g}, but T = {T:.6g} is not a multiple "
                              f"of it: the step is T/n = {self.h:.6g}, so the delayed values are interpolated "
                              f"(O(h²)) instead of exact index shifts; choose T a multiple of {what} to keep them exact",
                              UserWarning, stacklevel=user_stacklevel())

    @property
    def exact_delay(self) -> bool:
        """Whether ω/h is an integer (False without a delay)."""
        return bool(self.delay is not None and self.delay.exact)

    @staticmethod
    def delay_of(h: float, omega: float, *, delays: str = "interpolate", requested: float | None = None,
                 max_samples: int | None = None, what: str = "dt") -> Delay:
        """Check the step ``h`` against the delay ω and describe it (:class:`Delay`).

        h <= ω (to 1e-12 relative) is required; with ``delays="exact"`` ω/h must be an integer
        (to 1e-9); ``max_samples`` bounds ω/h.  ``requested`` is the dt the user gave (named in
        the messages; default h)."""
        h = real_number(what, h, kind="a number", cond="> 0")          # "dt must be finite and > 0"
        omega = real_number("ω = ℓ/c", omega, cond="> 0")
        dt = h if requested is None else real_number(what, requested, kind="a number", cond="> 0")
        if delays not in ("interpolate", "exact"):
            raise ValueError(f"delays must be 'interpolate' or 'exact', got {delays!r}")
        if h > omega * (1.0 + 1e-12):
            raise ValueError(f"{what} must be <= ω = ℓ/c = {omega:.6g} (the delayed values y(t-ω), v(t-2ω) and the "
                             f"delayed invariants must lie in the past of the step), got {what} = {dt:.6g}")
        q = omega / h
        if max_samples is not None and not q <= max_samples:
            raise ValueError(f"{what} must be >= ω/{max_samples:.0e} = {omega / max_samples:.3g} (ω = ℓ/c "
                             f"= {omega:.6g}: the solver keeps ω/dt samples of the initial data, here {q:.3g}), "
                             f"got {what} = {dt:g}; increase dt, or use drill.simulate for a string this slow")
        D = round(q)
        exact = abs(q - D) <= 1e-9 * max(1.0, q)
        if delays == "exact" and not exact:
            m_near = max(1, D)
            raise ValueError(f"delays='exact' needs a time step that divides ω: {what} = {dt:.6g} (step T/n = {h:.6g}) "
                             f"gives ω/dt = {q:.6g}, not an integer; use dt = ω/m, e.g. dt = {omega / m_near:.6g} "
                             f"(m = {m_near}), and T a multiple of it")
        return Delay(omega, h, q, bool(exact), int(D) if exact else None)

    def __repr__(self) -> str:
        d = "" if self.delay is None else f", omega={self.delay.omega:g}, exact_delay={self.delay.exact}"
        return f"TimeGrid(T={self.T:g}, n={self.n}, h={self.h:.6g}{d})"
