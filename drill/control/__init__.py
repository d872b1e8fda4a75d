"""drill.control: the funnel controller (FC) (4.1) (:mod:`~drill.control.funnel`) and the closed
loop (4.3) that runs it on any plant (:mod:`~drill.control.closed_loop`), Theorem 4.1."""
