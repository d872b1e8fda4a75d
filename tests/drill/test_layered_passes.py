"""The layered plant's two friction passes (drill.numerics.layered, "Distributed friction"): the node pass
and the cell pass, each with half a step's impulse, and the bit's half cell.

* The characteristic grid's (j + k) sublattices: with friction at the nodes only, w⁺ at (j, k) comes from
  (j + 1, k − 1) and w⁻ from (j − 1, k − 1), so the even and the odd sublattice are two independent
  solutions coupled only through the rotor and the bit; in stick-slip they drift apart (a speed profile
  zigzagging node to node by up to the top drive's speed on Well B).  The cell pass (the packets that
  crossed in a cell meet there at the half step) couples them: the profile's alternating component
  must vanish under refinement.
* ∫F_c: the node pass (trapezoid weights, the bit's half cell on the bit, the top's folded into cell 0)
  and the cell pass (midpoint weights) each carry half of the friction, so a uniform law's friction
  impulse per step is h F × (the layered length) exactly: the discrete angular momentum of a sliding
  string falls by exactly that much per step.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import drill
from drill.model.friction import LinearDrop
from drill.numerics import layered
from monotone import Coulomb, Zero


def _momentum(loop: layered.LayeredString) -> float:
    """Π = Σ (Z_i h/2) w over the packets the state counts (those of the stored energy) + (J/Γ) y + J_t z."""
    lay = loop.layering
    N = lay["cells"]
    Zn = np.repeat(lay["impedance"], N + 1)
    h = loop.dt
    return float(np.sum((loop._wP > 0) * Zn * h / 2 * loop.P) + np.sum((loop._wM > 0) * Zn * h / 2 * loop.M)
                 + loop.J / loop.Gamma * loop.y + loop.Jt * loop.z)


@pytest.mark.parametrize("dt", [0.01, 0.0037])
def test_the_friction_impulse_of_a_uniform_law_is_exact(dt):
    """A sliding three-section string (every point faster than one step's friction can stop), no top
    torque, a free bit: Π_k − Π_{k−1} = −h F Σ_i N_i c_i h to rounding (trapezoid + midpoint halves, the
    bit's and the top's half cells included); without the bit's half cell it would miss h F c_m h/4."""
    F = 0.1
    secs = [drill.Section(1.0, 1.0, 1.0), drill.Section(0.4, 2.0, 4.0), drill.Section(0.25, 3.0, 1.5)]
    m = drill.DrillString.from_sections(secs, bit_inertia=0.5, Gamma=1.3, bit_friction=Zero(),
                                        distributed_friction=Coulomb(F), initial_velocity=5.0)
    loop = layered.LayeredString(m, dt)
    lay = loop.layering
    length = float(np.sum(lay["cells"] * lay["wave_speed"] * dt))
    loop.step(0.0)
    prev = _momentum(loop)
    for _ in range(60):
        loop.step(0.0)
        now = _momentum(loop)
        assert now - prev == pytest.approx(-dt * F * length, rel=1e-9, abs=1e-13 * abs(prev))
        prev = now
    v = 0.5 * (loop.P + loop.M)
    assert np.min(v[1:-1]) > 4.0 and loop.y > 4.0                   # still sliding everywhere


def _alternating_rms(speed_profiles: np.ndarray, n_pipe: int) -> float:
    """rms over the profiles of the pipe's alternating (even − odd node) component: (−1)^j times the second
    difference v_j − (v_{j−1} + v_{j+1})/2, averaged over 21 neighbouring nodes (a jump of the profile, a
    stick/slip front, contributes its size/21 at two places; a sublattice mode its full amplitude)."""
    v = speed_profiles[:, 1:n_pipe]
    zz = (v[:, 1:-1] - 0.5 * (v[:, 2:] + v[:, :-2])) * (-1.0) ** np.arange(v.shape[1] - 2)
    ker = np.ones(21) / 21
    sm = np.array([np.convolve(row, ker, mode="valid") for row in zz])
    return float(np.sqrt(np.mean(sm ** 2)))


def test_the_sublattice_mode_vanishes_under_refinement():
    """Well B (LinearDrop along the string, 20 s of the start-up, stick-slip from about 8 s): the speed
    profile's alternating component, relative to the top drive's speed, is small and falls with the grid
    (friction at the nodes only gave 27 %, 24 %, 2.5 % at 100, 200, 400 cells)."""
    from drill.studies.fieldcase import run_fieldcase, well_b_case

    wb = well_b_case(f_rat=0.65, T=20.0, law="linear")
    m = wb.model()
    travel = sum(s.length / math.sqrt(s.shear_modulus / s.density) for s in m.sections)
    alt = []
    for cells in (100, 200, 400):
        dt = travel / cells
        r = run_fieldcase(wb, dt=dt, snapshot_every=dt * round(0.05 / dt))
        assert not r.failed and r.measures.stuck_fraction > 0.2             # stick-slip
        keep = r.snap_t >= 5.0
        alt.append(_alternating_rms(r.speed_profiles[keep], r.params["layered_cells"][0]) / wb.omega_td)
    assert max(alt) <= 0.02, alt
    assert alt[2] <= 0.7 * alt[0], alt
