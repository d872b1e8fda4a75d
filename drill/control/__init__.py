"""drill.control: the controller protocol (:mod:`~drill.control.protocol`), the funnel controller (FC)
(4.1) (:mod:`~drill.control.funnel`), the industrial stick-slip controllers PI, SoftTorque, ZTorque
(:mod:`~drill.control.controllers`) and the closed loop that runs any of them on any plant
(:mod:`~drill.control.closed_loop`; for the FC the closed loop (4.3), Theorem 4.1)."""
