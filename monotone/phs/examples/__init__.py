"""Worked examples of :mod:`monotone.phs`, each checked against an exact or reference solution
in tests/phs and documented in docs/phs_*.md: the drill string (:mod:`.drill_string`), the
transmission line with a clamping diode (:mod:`.transmission_line`), the Timoshenko beam with a
dry-friction damper (:mod:`.timoshenko`), the acoustic pipe with a check valve (:mod:`.water_hammer`)."""
