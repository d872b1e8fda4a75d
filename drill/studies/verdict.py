"""Whether a run succeeded: one home for every study and command.

A run *fails* (GUIDE: never reported as a success) when

* its record holds a non-finite value (y, z, u, or a closed-loop signal e, w, ψ, v, I);
* its funnel loop leaves the funnel: |w(t_k)| >= ψ(t_k − ω) at some sample (Theorem 4.1 (iii),
  checked on the recorded w, as :func:`drill.control.closed_loop.funnel_check` does);
* its output goes beyond a bound the study states: the bit speed |y| above ``speed_bound`` or the
  top torque |u| above ``torque_bound`` (a funnel bounds w = y(t−ω) − y_ref + I, not y: I can
  absorb a bit speed that grows without bound, so a funnel loop needs the speed bound too);
* it raised a :class:`monotone.errors.SolverFailure` (:meth:`RunVerdict.of_failure`).

:func:`run_verdict` returns a :class:`RunVerdict` (``failed``, one-line ``reason`` naming the
quantity, the value, the bound and the first time).  Studies that count cases count a failed one
as "failed"; commands whose point is the run say so on the console and exit 1
(:mod:`drill.cli`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RunVerdict", "run_verdict"]


@dataclass(frozen=True)
class RunVerdict:
    """The verdict on one run: ``failed`` and, if so, ``reason`` (one line; "" on success)."""

    failed: bool
    reason: str = ""

    @property
    def ok(self) -> bool:
        """True when the run did not fail."""
        return not self.failed

    @classmethod
    def of_failure(cls, exc: BaseException) -> "RunVerdict":
        """The verdict on a run that raised ``exc`` (a SolverFailure: no result, or a partial one)."""
        msg = " ".join(str(exc).splitlines()).strip()
        return cls(True, f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__)

    def as_dict(self) -> dict:
        """The verdict as {"failed": bool, "failure": the reason ("" on success)}."""
        return {"failed": self.failed, "failure": self.reason}

    def raise_if_failed(self, what: str) -> None:
        """Raise :class:`drill.errors.RunFailed` "<what>: <reason>" if the run failed."""
        if self.failed:
            from drill.errors import RunFailed

            raise RunFailed(f"{what}: {self.reason}", reason=self.reason)


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def run_verdict(result, *, speed_bound: float | None = None, torque_bound: float | None = None,
                speed_unit: str = "", torque_unit: str = "") -> RunVerdict:
    """The verdict on ``result`` (a :class:`drill.result.SimulationResult`, open or closed loop):
    the checks of the module docstring; the reason is that of the check failing first in time.
    ``speed_bound`` / ``torque_bound``: the study's bounds on |y| and |u| (None: not checked);
    the units are only printed."""
    for name, b in (("speed_bound", speed_bound), ("torque_bound", torque_bound)):
        if b is not None and not (isinstance(b, (int, float)) and not isinstance(b, bool) and np.isfinite(b) and b > 0):
            raise ValueError(f"{name} must be None or a finite number > 0, got {b!r}")
    t = np.asarray(result.t, float)
    found: list[tuple[int, str]] = []           # (first sample, reason) of every check that fails
    names = ("y", "z", "u") + (("e", "w", "psi", "v", "I") if getattr(result, "closed_loop", False) else ())
    for name in names:
        a = getattr(result, name, None)
        if a is None:
            continue
        k = _first(~np.isfinite(np.asarray(a, float)))
        if k is not None:
            found.append((k, f"non-finite {name} at t = {t[min(k, t.size - 1)]:.6g}"))
    w, psi = getattr(result, "w", None), getattr(result, "psi", None)
    if w is not None and psi is not None:
        w, psi = np.asarray(w, float), np.asarray(psi, float)
        k = _first(~(np.abs(w) < psi))
        if k is not None:
            found.append((k, f"left the funnel at t = {t[k]:.6g}: |w| = {abs(w[k]):.6g} >= ψ(t-ω) = {psi[k]:.6g}"))
    for name, a, b, unit, what in (("y", result.y, speed_bound, speed_unit, "bit speed"),
                                   ("u", result.u, torque_bound, torque_unit, "top torque")):
        if b is None:
            continue
        a = np.abs(np.asarray(a, float))
        k = _first(a > b)
        if k is not None:
            un = f" {unit}" if unit else ""
            found.append((k, f"diverged: the {what} |{name}| = {a[k]:.6g}{un} exceeds the study's bound {b:g}{un} "
                             f"at t = {t[k]:.6g} (max |{name}| = {float(np.nanmax(a)):.6g}{un})"))
    if not found:
        return RunVerdict(False, "")
    found.sort(key=lambda x: x[0])
    return RunVerdict(True, found[0][1])
