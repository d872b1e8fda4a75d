"""Strict numeric types in the Python API (issue 28, "Strict numeric types are not enforced in the
Python API"; the one home is :mod:`monotone.numbers`).

A parameter the mathematics wants to be a real number (or an integer, or a flag) accepts exactly
those: a string ``'3'``, a bool or ``numpy.bool_`` (True is not the 1.0 the user meant), a complex
number (its imaginary part would be dropped) is a ValueError or TypeError whose message names the
parameter -- never a silent result.  Two tests:

* ``test_catalogue``: the probes of the issue, each a call that must be refused naming its parameter;
* ``test_junk_is_refused_naming_the_parameter``: a hypothesis property over the public
  constructors and entry points (``SITES``): junk of those types in any numeric parameter is
  refused naming it.
"""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings, strategies as st

import drill
import monotone as mt
from drill.control.controllers import PI, SoftTorque, ZTorque
from drill.control.funnel import FunnelController
from drill.friction import Coulomb as DrillCoulomb
from monotone.operators.spaces import Space

N = 12
T_GRID = np.linspace(0.0, 1.0, 11)


def _model(**kw):
    base = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                bit_friction=DrillCoulomb(level=0.5, viscous=0.1))
    base.update(kw)
    return drill.DrillString(**base)


def _H():
    return sp.diags([2.0 * np.ones(N), -np.ones(N - 1), -np.ones(N - 1)], [0, -1, 1]).tocsr()


def _inclusion(**kw):
    args = dict(H=_H(), laws=[mt.Coulomb()] * N, weights=np.ones(N), lam=1.0)
    args.update(kw)
    return mt.BandedInclusion(**args)


def _funnel(**kw):
    _, ctrl, _ = drill.presets.paper(length=1.0)
    args = dict(psi=ctrl.psi, yref=ctrl.yref, k=ctrl.k)
    args.update(kw)
    return FunnelController(**args)


def _simulate(**kw):
    args = dict(torque=0.0, T=0.1, dt=1e-2, cells=10)
    args.update(kw)
    return drill.simulate(_model(), **args)


def _characteristics(torque):
    return drill.characteristics.simulate(_model(), torque=torque, T=0.1, dt=1e-2)


# (id, the call, the parameter its message must name)
CATALOGUE = [
    ("Space(2.5)", lambda: Space(2.5), "dimension"),
    ("Space(True)", lambda: Space(True), "dimension"),
    ("Space('3')", lambda: Space("3"), "dimension"),
    ("Space(np.True_)", lambda: Space(np.True_), "dimension"),
    ("Space(10**12)", lambda: Space(10**12), "dimension"),
    ("MonotoneFunction(tol='0.5')", lambda: mt.MonotoneFunction(lambda v: v, tol="0.5"), "tol"),
    ("MonotoneFunction(tol=True)", lambda: mt.MonotoneFunction(lambda v: v, tol=True), "tol"),
    ("implicit_euler(law, '1', t)", lambda: mt.implicit_euler(mt.Coulomb(), "1", T_GRID), "x0"),
    ("implicit_euler(law, True, t)", lambda: mt.implicit_euler(mt.Coulomb(), True, T_GRID), "x0"),
    ("implicit_euler(law, 1+1j, t)", lambda: mt.implicit_euler(mt.Coulomb(), 1 + 1j, T_GRID), "x0"),
    ("Coulomb().resolvent(3+4j, 1)", lambda: mt.Coulomb().resolvent(3 + 4j, 1), "x"),
    ("Coulomb().resolvent([3+4j], 1)", lambda: mt.Coulomb().resolvent(np.array([3 + 4j]), 1), "x"),
    ("Coulomb().resolvent('3', 1)", lambda: mt.Coulomb().resolvent("3", 1), "x"),
    ("Coulomb().resolvent(True, 1)", lambda: mt.Coulomb().resolvent(True, 1), "x"),
    ("Coulomb().resolvent(1, True)", lambda: mt.Coulomb().resolvent(1.0, True), "lam"),
    ("BandedInclusion(tol=True)", lambda: _inclusion(tol=True), "tol"),
    ("BandedInclusion(tol='1e-12')", lambda: _inclusion(tol="1e-12"), "tol"),
    ("BandedInclusion(max_iter=2.5)", lambda: _inclusion(max_iter=2.5), "max_iter"),
    ("BandedInclusion(weights=complex)", lambda: _inclusion(weights=np.ones(N) * (1 + 1j)), "weights"),
    ("BandedInclusion.solve(complex b)", lambda: _inclusion().solve(np.ones(N) * (1 + 1j)), "b"),
    ("BandedInclusion.solve(bool b)", lambda: _inclusion().solve(np.ones(N, bool)), "b"),
    ("BandedInclusion.solve(1e308)", lambda: _inclusion().solve(np.full(N, 1e308)), "b"),
    ("BandedInclusion.solve(1e200)", lambda: _inclusion().solve(np.full(N, 1e200)), "b"),
    ("DrillString(initial_bit_velocity='1')", lambda: _model(initial_bit_velocity="1"), "initial_bit_velocity"),
    ("DrillString(initial_bit_velocity=True)", lambda: _model(initial_bit_velocity=True), "initial_bit_velocity"),
    ("DrillString(top_inertia='1')", lambda: _model(top_inertia="1"), "top_inertia"),
    ("DrillString(top_inertia=np.True_)", lambda: _model(top_inertia=np.True_), "top_inertia"),
    ("DrillString(top_inertia=1j)", lambda: _model(top_inertia=1j), "top_inertia"),
    ("simulate(store_fields='1')", lambda: _simulate(store_fields="1"), "store_fields"),
    ("simulate(T='1')", lambda: _simulate(T="1"), "T"),
    ("characteristics.simulate(torque='1.5')", lambda: _characteristics("1.5"), "torque"),
    ("characteristics.simulate(torque=True)", lambda: _characteristics(True), "torque"),
    ("characteristics.simulate(torque=complex array)", lambda: _characteristics(np.ones(11) * (1 + 1j)), "torque"),
    ("characteristics.simulate(torque=lambda t: '2')", lambda: _characteristics(lambda t: "2"), "torque"),
    ("PI(kp=True)", lambda: PI(target=1.0, kp=True, ki=0.0), "kp"),
    ("PI(kp='1')", lambda: PI(target=1.0, kp="1", ki=0.0), "kp"),
    ("PI(target='5')", lambda: PI(target="5", kp=1.0, ki=0.0), "target"),
    ("SoftTorque(reflection='0.5')", lambda: SoftTorque(target=1.0, reflection="0.5"), "reflection"),
    ("ZTorque(impedance='3')", lambda: ZTorque(target=1.0, ki=0.1, impedance="3"), "impedance"),
    ("FunnelController(allow_nonuniform='no')", lambda: _funnel(allow_nonuniform="no"), "allow_nonuniform"),
]


def _named(exc: BaseException, name: str) -> bool:
    return re.search(r"(?<![A-Za-z_])" + re.escape(name) + r"(?![A-Za-z_])", str(exc)) is not None


@pytest.mark.parametrize("call,name", [pytest.param(c, n, id=i) for i, c, n in CATALOGUE])
def test_catalogue(call, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises((ValueError, TypeError)) as info:
            call()
    assert not isinstance(info.value, MemoryError)
    assert _named(info.value, name), f"message does not name {name!r}: {info.value}"


def test_the_refusals_leave_real_numbers_alone():
    """The strict checks do not refuse what they should accept: numpy integers and floats, and
    0-d real arrays, are numbers."""
    assert Space(np.int64(3)).dim == 3
    assert mt.Coulomb().resolvent(np.float32(3.0), np.int64(1)) == pytest.approx(2.0)
    assert mt.MonotoneFunction(lambda v: v, tol=np.float64(1e-12)).resolvent_tol == 1e-12
    r = _inclusion(tol=np.float64(1e-12)).solve(np.linspace(-3, 3, N))
    assert np.all(np.isfinite(r.value))
    assert _model(initial_bit_velocity=np.float64(0.5), top_inertia=np.int32(1)).initial_bit_velocity == 0.5


def test_store_fields_numpy_true_is_the_flag_not_a_time():
    """simulate(store_fields=np.True_) (the issue's probe: once taken as the time 1.0) stores every
    sample, as store_fields=True does; a time array stores the nearest samples."""
    r = _simulate(store_fields=np.True_)
    assert r.fields["times"].size == r.t.size
    assert _simulate(store_fields=np.array([0.05])).fields["times"].size == 1


# -- the property ----------------------------------------------------------------------------------
# junk for a real number: strings, bools (Python and numpy), complex numbers (also with zero imaginary
# part: the type, not the value, is wrong), bytes
JUNK_NUMBER = st.one_of(
    st.text(max_size=6),
    st.sampled_from(["1", "0.5", "1e3", "nan", "inf", "", " 2 "]),
    st.booleans(),
    st.sampled_from([np.True_, np.False_]),
    st.complex_numbers(allow_nan=False, allow_infinity=False, max_magnitude=1e6),
    st.builds(np.complex128, st.floats(-10, 10), st.floats(-10, 10)),
    st.binary(max_size=4),
)
# junk for a flag: anything but True/False
JUNK_FLAG = st.one_of(st.text(max_size=4), st.integers(-2, 2), st.floats(-1, 1), st.none())
# junk for an array of real numbers: string, bool and complex arrays
JUNK_ARRAY = st.one_of(
    st.builds(lambda v: np.full(N, v), st.sampled_from(["1", "x"])),
    st.builds(lambda v: np.full(N, v), st.booleans()),
    st.builds(lambda a, b: np.full(N, complex(a, b)), st.floats(-5, 5), st.floats(-5, 5)),
)

# (site, the call with the junk value, the parameter its message must name, the junk strategy)
SITES = [
    ("Space", lambda v: Space(v), "dimension", JUNK_NUMBER),
    ("MonotoneFunction.tol", lambda v: mt.MonotoneFunction(lambda x: x, tol=v), "tol", JUNK_NUMBER),
    ("MonotoneFunction.lipschitz", lambda v: mt.MonotoneFunction(lambda x: x, lipschitz=v), "lipschitz",
     JUNK_NUMBER),
    ("Coulomb.level", lambda v: mt.Coulomb(level=v), "level", JUNK_NUMBER),
    ("Saturation.slope", lambda v: mt.Saturation(slope=v), "slope", JUNK_NUMBER),
    ("DeadZone.width", lambda v: mt.DeadZone(width=v), "width", JUNK_NUMBER),
    ("NormalCone.hi", lambda v: mt.NormalCone(hi=v), "hi", JUNK_NUMBER),
    ("Relay.lo", lambda v: mt.Relay(lo=v), "lo", JUNK_NUMBER),
    ("Scaled.c", lambda v: mt.Scaled(mt.ZeroOperator(2), v), "c", JUNK_NUMBER),
    ("Interval.lo", lambda v: mt.Interval(v, 1.0), "lo", JUNK_NUMBER),
    ("Point.p", lambda v: mt.Point(v), "p", JUNK_NUMBER),
    ("resolvent.x", lambda v: mt.Coulomb().resolvent(v, 1.0), "x", JUNK_NUMBER),
    ("resolvent.lam", lambda v: mt.Coulomb().resolvent(1.0, v), "lam", JUNK_NUMBER),
    ("yosida.x", lambda v: mt.Coulomb().yosida(v, 1.0), "x", JUNK_NUMBER),
    ("implicit_euler.x0", lambda v: mt.implicit_euler(mt.Coulomb(), v, T_GRID), "x0", JUNK_NUMBER),
    ("BandedInclusion.lam", lambda v: _inclusion(lam=v), "lam", JUNK_NUMBER),
    ("BandedInclusion.tol", lambda v: _inclusion(tol=v), "tol", JUNK_NUMBER),
    ("BandedInclusion.beta", lambda v: _inclusion(beta=v), "beta", JUNK_NUMBER),
    ("BandedInclusion.max_iter", lambda v: _inclusion(max_iter=v), "max_iter", JUNK_NUMBER),
    ("BandedInclusion.rows", lambda v: _inclusion(rows=v), "rows", JUNK_FLAG),
    ("BandedInclusion.weights", lambda v: _inclusion(weights=v), "weights", JUNK_ARRAY),
    ("BandedInclusion.solve.b", lambda v: _inclusion().solve(v), "b", JUNK_ARRAY),
    ("DrillString.initial_bit_velocity", lambda v: _model(initial_bit_velocity=v), "initial_bit_velocity",
     JUNK_NUMBER),
    ("DrillString.top_inertia", lambda v: _model(top_inertia=v), "top_inertia", JUNK_NUMBER),
    ("DrillString.length", lambda v: _model(length=v), "length", JUNK_NUMBER),
    ("DrillString.bit_inertia", lambda v: _model(bit_inertia=v), "bit_inertia", JUNK_NUMBER),
    ("DrillString.Gamma", lambda v: _model(Gamma=v), "Gamma", JUNK_NUMBER),
    ("DrillString.density", lambda v: _model(density=v), "density", JUNK_NUMBER),
    ("drill Coulomb.level", lambda v: DrillCoulomb(level=v), "level", JUNK_NUMBER),
    ("simulate.T", lambda v: _simulate(T=v), "T", JUNK_NUMBER),
    ("simulate.dt", lambda v: _simulate(dt=v), "dt", JUNK_NUMBER),
    ("characteristics.torque", _characteristics, "torque", JUNK_NUMBER),
    ("characteristics.torque()", lambda v: _characteristics(lambda t: v), "torque", JUNK_NUMBER),
    ("PI.kp", lambda v: PI(target=1.0, kp=v, ki=0.0), "kp", JUNK_NUMBER),
    ("PI.ki", lambda v: PI(target=1.0, kp=1.0, ki=v), "ki", JUNK_NUMBER),
    ("PI.target", lambda v: PI(target=v, kp=1.0, ki=0.0), "target", JUNK_NUMBER),
    ("SoftTorque.reflection", lambda v: SoftTorque(target=1.0, reflection=v), "reflection", JUNK_NUMBER),
    ("SoftTorque.kp_ratio", lambda v: SoftTorque(target=1.0, kp_ratio=v), "kp_ratio", JUNK_NUMBER),
    ("ZTorque.impedance", lambda v: ZTorque(target=1.0, ki=0.1, impedance=v), "impedance", JUNK_NUMBER),
    ("FunnelController.allow_nonuniform", lambda v: _funnel(allow_nonuniform=v), "allow_nonuniform", JUNK_FLAG),
]


@st.composite
def site_and_junk(draw):
    label, call, name, junk = draw(st.sampled_from(SITES))
    return label, call, name, draw(junk)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=site_and_junk())
def test_junk_is_refused_naming_the_parameter(case):
    label, call, name, value = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            out = call(value)
        except (ValueError, TypeError) as exc:
            assert _named(exc, name), f"{label}({value!r}): the message does not name {name!r}: {exc}"
            return
    pytest.fail(f"{label}({value!r}) was accepted: {out!r}"[:300])


def test_every_site_is_drawn():
    """The property's sites cover the catalogue's constructors (a site list that silently lost one
    would leave that constructor unfuzzed)."""
    labels = {s[0].split(".")[0] for s in SITES}
    for needed in ("Space", "MonotoneFunction", "BandedInclusion", "DrillString", "PI", "SoftTorque", "ZTorque",
                   "FunnelController", "characteristics", "implicit_euler", "resolvent"):
        assert needed in labels
