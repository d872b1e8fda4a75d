"""The errors of a numerical method that failed: one root, :class:`SolverFailure`.

Bad input (a parameter outside its range, a malformed array, a relation that is not monotone)
is a ``ValueError`` naming the parameter and the violated condition.  A computation that was
*posed correctly* and still did not produce a trustworthy answer is a :class:`SolverFailure`
(a ``RuntimeError``, deliberately not a ``ValueError``):

``SolverFailure``
    ``NonFiniteError``     a NaN or inf appeared during an implicit-Euler scheme (Def. 2.4);
                           a user's scheme may subclass it
    ``ConvergenceError``   an iterative resolvent J_λ = (I + λA)⁻¹ (Lemma 2.3) did not reach
                           its tolerance (splitting, Newton, clarabel's interior point method)

and the failures that the programs built on this package derive from it (a step that could not
be solved, a closed loop that left its funnel).  ``except SolverFailure`` catches every one of
them; a command line tool exits with status 1 for these and with status 2 for bad input.
"""
from __future__ import annotations

__all__ = ["SolverFailure", "NonFiniteError", "ConvergenceError"]


class SolverFailure(RuntimeError):
    """A well-posed computation failed numerically (non-finite values, no convergence, a step
    that could not be solved, the closed loop leaving its funnel).  Not a ``ValueError``: the
    input was acceptable, the method did not deliver."""


class NonFiniteError(SolverFailure):
    """A NaN or inf appeared during :func:`monotone.implicit_euler` (in the resolvent's value, in
    the step value f_k, or in the resolvent argument x_{k-1} + h_k f_k).  Raised at the first step
    where it appears; ``step`` (k), ``t`` (t_k), ``component`` (the first non-finite index) and
    ``source`` (``"resolvent"``, ``"f"`` or ``"argument"``) say where."""

    def __init__(self, msg: str, *, step: int, t: float, component: int, source: str):
        super().__init__(msg)
        self.step, self.t, self.component, self.source = step, t, component, source


class ConvergenceError(SolverFailure):
    """An iterative resolvent did not reach its tolerance; the message gives the reason (solvers
    that report a status attach it as ``status``)."""
