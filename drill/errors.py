"""The drill-string solver failures, under :class:`monotone.errors.SolverFailure`.

``SolverFailure`` (a ``RuntimeError``)
    ``monotone.NonFiniteError``
        :class:`NonFiniteError`      a NaN/inf in the discrete state of the drill step
    ``monotone.ConvergenceError``    an iterative resolvent did not converge
    :class:`StepSolveError`          the implicit step (3.2) could not be solved
    :class:`FunnelViolation`         the closed loop (FC) cannot keep e inside the funnel
        :class:`FunnelAssumptionError`  ... because the data violate Assumption 4.1 (iv);
                                        bad input, so also a ``ValueError``
    :class:`RunFailed`               a run ended but failed its verdict (diverged past a stated
                                     bound, left its funnel: :mod:`drill.studies.verdict`)

The classes are importable from where they were defined before (``drill.numerics.stepper``,
``drill.control.funnel``); the ``drill`` command exits 1 for a :class:`SolverFailure` and 2 for a
``ValueError`` (bad input).
"""
from __future__ import annotations

import os
import sys

from monotone.errors import ConvergenceError, SolverFailure
from monotone.errors import NonFiniteError as _MonotoneNonFiniteError

__all__ = ["SolverFailure", "ConvergenceError", "NonFiniteError", "StepSolveError", "FunnelViolation", "user_stacklevel",
           "FunnelAssumptionError", "RunFailed", "PlausibilityWarning"]


class PlausibilityWarning(UserWarning):
    """A physical input outside its plausible range, most likely a unit slip (a diameter in mm
    where the model wants m, a density in g/cm³ where it wants kg/m³): the run goes on as asked.
    Silence it on purpose with ``warnings.simplefilter("ignore", drill.errors.PlausibilityWarning)``."""


class NonFiniteError(_MonotoneNonFiniteError):
    """A NaN or inf appeared in the discrete state at the step to time ``t``.

    A subclass of :class:`monotone.NonFiniteError` (a :class:`SolverFailure`): one ``except``
    catches non-finite values from the abstract scheme and from the drill loops alike.

    ``component`` is ``"strain tau"`` (``index`` = cell), ``"velocity v"`` (``index`` = node,
    0 = top velocity z), ``"bit velocity y"`` (``index`` = N) or ``"top traction"`` / ``"energy"``
    (``index`` None).  Raised at the first step where it appears (one reduction per step; the
    full scan only when that reduction is not finite)."""

    def __init__(self, msg: str, *, t: float, component: str, index: int | None):
        SolverFailure.__init__(self, msg)
        self.t, self.component, self.index = t, component, index
        self.step, self.source = None, "drill step"


class StepSolveError(SolverFailure):
    """The step to time ``t`` could not be solved: ``solver`` ("newton", "admm", "picard",
    "clarabel", "cholesky"), ``status`` (clarabel's status or the reason) and ``residual``
    (the last residual of the iteration, or None)."""

    def __init__(self, msg: str, *, t: float, solver: str, status: str, residual: float | None = None):
        super().__init__(msg)
        self.t, self.solver, self.status, self.residual = t, solver, status, residual


class FunnelViolation(SolverFailure):
    """The closed loop (FC) cannot keep the error inside the funnel: |e| reached 1 during the run
    (explicit update, the measured mode's reconstruction defect, a diverging plant; Theorem 4.1's
    hypotheses not met by the discretisation).  The loops attach the partial ``result`` and the
    ``time`` of the failure."""


class FunnelAssumptionError(FunnelViolation, ValueError):
    """The initial data leave the funnel before the run starts (Assumption 4.1 (iv):
    |y(t) − y_ref(t)| < ψ(t) on [−ω, 0]).  Bad input, hence a ``ValueError``; a
    :class:`FunnelViolation` too, so that ``except FunnelViolation`` still sees it."""


class RunFailed(SolverFailure):
    """A run ended but failed the verdict of :func:`drill.studies.verdict.run_verdict` (its output
    went non-finite or past the bound its study states, or its funnel loop left the funnel): raised
    where that run was the point (``reason`` the verdict's one line)."""

    def __init__(self, msg: str, *, reason: str = ""):
        super().__init__(msg)
        self.reason = reason or msg


_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep


def user_stacklevel() -> int:
    """The ``stacklevel`` for :func:`warnings.warn` that points at the first frame outside the
    ``drill`` package: the user's own line, however deep inside drill the warning is raised
    (``warnings.warn(msg, stacklevel=user_stacklevel())``, called from the warning function)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_code.co_filename.startswith(_PACKAGE_DIR):
        frame, level = frame.f_back, level + 1
    return level
