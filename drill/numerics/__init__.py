"""drill.numerics: the discretisations and the plants that advance them by a step.

* :mod:`~drill.numerics.grid` -- the staggered grid: the discrete energy space, D (skew), B, lifting
  (a ``monotone.BoundaryControlSystem``), (3.4);
* :mod:`~drill.numerics.stepper` -- one implicit step = one resolvent (2.2), its compiled form
  :mod:`~drill.numerics.fastloop`, the distributed-friction solvers :mod:`~drill.numerics.dfriction`;
* :mod:`~drill.numerics.characteristics`, :mod:`~drill.numerics.uniform` -- exact transport on a
  uniform string (Thm 3.5, (3.12)); :mod:`~drill.numerics.layered` -- exact transport on a
  sectioned string (Goupillaud layering);
* :mod:`~drill.numerics.plant` -- the one step contract every plant implements, the solver registry
  and the open-loop driver; :mod:`~drill.numerics.timegrid` -- the one time grid.
"""
