"""Friction that varies along the string (a deviated well: the level follows the inclination),
written as the documented callable ξ ↦ Coulomb(level(ξ), …): the plants merge the family into one
law with array parameters (monotone.laws.batch_laws).  On every plant it equals the per-law path
(the same laws as objects of a class that is never merged: one group and one resolvent per node)
to rounding (issue 25, item 1)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import drill
from drill.control.controllers import PI
from drill.model.friction import Coulomb, LinearDrop, Stribeck
from monotone.laws import batch_laws
from drill.numerics import layered


class _Solo(Coulomb):
    """Coulomb that batch_laws never merges (no ``_params`` of its own): the per-law reference."""


def _level(xi: float) -> float:
    return 0.3 * (1.0 + 0.5 * math.sin(2 * math.pi * xi))


def _model(cls, **kw):
    return drill.DrillString(1.0, 1.0, 1.0, 0.5, 1.0, Coulomb(0.5), top_inertia=0.2,
                             distributed_friction=lambda xi: cls(_level(xi), 0.01),
                             initial_velocity=lambda x: np.cos(3 * np.pi * x), initial_bit_velocity=0.5, **kw)


@pytest.mark.parametrize("solver, cells, T", [("pde", 200, 0.6), ("clarabel", 8, 0.02)])
def test_callable_family_equals_the_per_law_path_on_the_pde_plant(solver, cells, T):
    """The PDE plant (fast path: the banded step; and the clarabel path on a small grid) under a PI
    controller with a top rotor: the family as one array law gives the per-law run to rounding."""
    runs = [drill.simulate(_model(cls), controller=PI(1.0, 1.0, 0.5), T=T, dt=1e-3, cells=cells, solver=solver)
            for cls in (Coulomb, _Solo)]
    a, b = runs
    tol = 1e-10 if solver == "pde" else 1e-6          # clarabel: its interior-point tolerance
    assert np.max(np.abs(a.y - b.y)) <= tol
    assert np.max(np.abs(a.z - b.z)) <= tol
    assert np.max(np.abs(a.u - b.u)) <= tol * 10
    assert np.max(np.abs(a.y)) > 0.05                # the bit moved: a run with stick and slip


def test_callable_family_equals_the_per_law_path_on_the_layered_plant():
    """The layered (exact transport) plant on a two-section string: the family as one array law
    gives the per-law run bit for bit up to rounding."""
    def model(cls):
        return drill.DrillString.from_sections(
            [drill.Section(1.0, 1.0, 1.0), drill.Section(0.3, 4.0, 2.0)], bit_inertia=1.0, Gamma=1.0,
            bit_friction=Coulomb(0.5, 0.1), distributed_friction=lambda xi: cls(_level(xi), 0.01),
            initial_velocity=lambda x: 0.5 * np.cos(3 * x))
    tq = lambda t: -min(t, 1.0)
    a, b = (layered.simulate(model(cls), tq, T=1.5, dt=0.01) for cls in (Coulomb, _Solo))
    plant = layered.LayeredString(model(Coulomb), 0.01)
    assert len(plant._fd) <= 2                       # one group per section's damped nodes, not per node
    assert np.max(np.abs(a.y - b.y)) <= 1e-12 and np.max(np.abs(a.z - b.z)) <= 1e-12


def test_stribeck_family_with_array_parameters_equals_the_per_law_path():
    """Stribeck with μ_s, μ_k following the inclination (monotone here: viscous >= (μ_s − μ_k)/v_s):
    one array law on the PDE plant, the per-law run to the step tolerance."""
    class _SoloStribeck(Stribeck):
        pass

    def model(cls):
        return drill.DrillString(1.0, 1.0, 1.0, 0.5, 1.0, Coulomb(0.5), distributed_friction=lambda xi: cls(
            _level(xi), 0.8 * _level(xi), 0.5, 0.2), initial_velocity=lambda x: np.cos(3 * np.pi * x))
    tq = lambda t: -min(t, 1.0)
    a, b = (drill.simulate(model(c), tq, T=0.3, dt=1e-3, cells=100) for c in (Stribeck, _SoloStribeck))
    assert np.max(np.abs(a.y - b.y)) <= 1e-9 and np.max(np.abs(a.z - b.z)) <= 1e-9


class _SoloStribeckNM(Stribeck):
    """Stribeck that batch_laws never merges: the per-law reference."""


class _SoloDropNM(LinearDrop):
    """LinearDrop that batch_laws never merges: the per-law reference."""


@pytest.mark.parametrize("cls, solo", [(Stribeck, _SoloStribeckNM), (LinearDrop, _SoloDropNM)])
def test_nonmonotone_family_equals_the_per_law_path_on_the_pde_plant(cls, solo):
    """A non-monotone velocity-weakening family along the string (level m(ξ), drop to 0.7 m(ξ) over
    v_s = 0.5: γ(ξ) = 0.6 m(ξ) − 0.01 varies with ξ) under a PI controller with a top rotor: ONE law
    with array parameters and each node's own γ (before, one group per node), the per-law run to the
    step tolerance."""
    law = lambda c: (lambda xi: c(_level(xi), 0.7 * _level(xi), 0.5, 0.01))
    xi = np.linspace(0.0, 1.0, 50)
    groups = batch_laws([law(cls)(x) for x in xi])
    assert len(groups) == 1 and groups[0][0].size == 50 and np.ptp(groups[0][0].defects()) > 0.05
    runs = []
    for c in (cls, solo):
        mdl = drill.DrillString(1.0, 1.0, 1.0, 0.5, 1.0, Coulomb(0.5), top_inertia=0.2, distributed_friction=law(c),
                                initial_velocity=lambda x: np.cos(3 * np.pi * x), initial_bit_velocity=0.5)
        runs.append(drill.simulate(mdl, controller=PI(1.0, 1.0, 0.5), T=0.4, dt=1e-3, cells=100))
    a, b = runs
    assert np.max(np.abs(a.y - b.y)) <= 1e-9 and np.max(np.abs(a.z - b.z)) <= 1e-9
    assert np.max(np.abs(a.y)) > 0.05


@pytest.mark.parametrize("cls, solo", [(Stribeck, _SoloStribeckNM), (LinearDrop, _SoloDropNM)])
def test_nonmonotone_family_equals_the_per_law_path_on_the_layered_plant(cls, solo):
    """The layered plant with the same non-monotone family: the merged law gives the per-law run."""
    def model(c):
        return drill.DrillString.from_sections(
            [drill.Section(1.0, 1.0, 1.0), drill.Section(0.3, 4.0, 2.0)], bit_inertia=1.0, Gamma=1.0,
            bit_friction=Coulomb(0.5, 0.1),
            distributed_friction=lambda xi: c(_level(xi), 0.7 * _level(xi), 0.5, 0.01),
            initial_velocity=lambda x: 0.5 * np.cos(3 * x))
    tq = lambda t: -min(t, 1.0)
    a, b = (layered.simulate(model(c), tq, T=1.5, dt=0.01) for c in (cls, solo))
    assert np.max(np.abs(a.y - b.y)) <= 1e-9 and np.max(np.abs(a.z - b.z)) <= 1e-9
