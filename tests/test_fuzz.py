"""Property-based fuzzing (hypothesis) of DrillString, the friction laws, torques and TOML configs.

Property (issue 8, "Bad input"): every generated input either

* is rejected with a ``ValueError`` whose message names a parameter (as the user spells it) and
  the violated condition, or
* runs a short simulation (a few cells, a few steps) with finite y, z, u and the discrete energy
  inequality of the implicit Euler scheme (2.2) (θ-scheme runs: finite results; the energy
  inequality only without friction work, see :func:`check_run`),

      E(t_k) ≤ E(0) + supplied(t_k)        (friction laws with v·F(v) ≥ 0: 0 ∈ F(0), odd laws),
      E(t_k) ≤ E(0) + supplied(t_k) − friction(t_k)     (every law: numerical dissipation ≥ 0),

  up to rounding.  The rounding allowance is ``RTOL · scale`` with scale = max over the run of
  E, |supplied| and |friction| (plus E(0)): each term of the balance is a sum of at most
  ``steps`` products of O(cells) numbers, each with relative error ~ cells · 1e-16, and the
  implicit step is solved to ~1e-13 relative (Newton/resolvent tolerances), so the balance
  closes to ~1e-12 · scale for the sizes used here.  RTOL = 1e-9 leaves three orders of margin
  for that, while a genuine violation -- an energy-producing step -- is of relative size O(1) or
  O(Δt) (≥ 1e-3 here) and cannot hide under it.
"""
from __future__ import annotations

import math
import os
import re
import tomllib
import warnings

import numpy as np
import pytest
from _limits import time_limit
from hypothesis import HealthCheck, event, given, note, settings, strategies as st

import drill
from drill import DrillString, Section
from drill.studies.config import dumps_toml, parse_config
from drill.model.friction import ArctanFriction, PaperBitFriction, RegularisedCoulomb, Stribeck
from monotone import Coulomb, MonotoneFunction

RTOL = 1e-9
#: DRILL_FUZZ_SCALE=20 multiplies every max_examples (a deeper local run; the default keeps the
#: file at a few seconds in the default suite)
SCALE = max(1, int(os.environ.get("DRILL_FUZZ_SCALE", "1")))

#: names a rejection message may use for the offending parameter (user spelling, or a key path)
PARAMS = ("length", "density", "shear_modulus", "bit_inertia", "Gamma", "bit_friction", "distributed_friction",
          "sections", "level", "viscous", "eps", "mu_s", "mu_k", "v_s", "gain", "A", "h", "Delta", "f",
          "dt", "T", "cells", "theta", "torque", "initial_velocity", "initial_strain", "initial_bit_velocity",
          "scheme")
NAMED = re.compile(r"(?<![A-Za-z_])(" + "|".join(map(re.escape, PARAMS)) + r")(?![A-Za-z_])")
CONDITION = re.compile(r"must|needs|> 0|>= 0|finite|too large|violates the step condition|not nondecreasing|not monotone|unknown key|"
                       r"not one of|missing")
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])




def assert_named_rejection(exc: ValueError, params=PARAMS) -> None:
    msg = str(exc)
    assert NAMED.search(msg) or any(p in msg for p in params if "." in p), f"no parameter named: {msg}"
    assert CONDITION.search(msg), f"no condition stated: {msg}"


# ----------------------------------------------------------------------------------------------
# strategies
# ----------------------------------------------------------------------------------------------
BAD = [0.0, -1.0, -1e-300, math.nan, math.inf, -math.inf]
EXTREME = [1e-9, 1e9, 1e-150, 1e150]


def positive(lo=1e-2, hi=1e2, bad=True):
    """Positive numbers (log-uniform); with ``bad`` also bad (0, < 0, NaN, ±inf) or extreme ones."""
    good = st.floats(math.log(lo), math.log(hi)).map(math.exp)
    return st.one_of(good, st.sampled_from(BAD), st.sampled_from(EXTREME)) if bad else good


def nonneg(hi=2.0, bad=True):
    good = st.floats(0.0, hi)
    return st.one_of(good, st.sampled_from([0.0, -0.5, math.nan, math.inf])) if bad else good


@st.composite
def piecewise_linear(draw, monotone: bool | None = None):
    """f = np.interp through 2..6 knots with spacing >= 0.25 inside [-5, 5] (so that
    MonotoneFunction's sample grid resolves every piece), shifted to f(0) = 0; nondecreasing or
    (if ``monotone`` is False / drawn so) with a decreasing piece."""
    n = draw(st.integers(2, 6))
    xs = np.sort(draw(st.lists(st.integers(-20, 20), min_size=n, max_size=n, unique=True))) * 0.25
    slopes = np.array(draw(st.lists(st.floats(0.0, 5.0), min_size=n - 1, max_size=n - 1)))
    mono = draw(st.booleans()) if monotone is None else monotone
    if not mono:
        i = draw(st.integers(0, n - 2))
        slopes[i] = -draw(st.floats(0.1, 5.0))
    ys = np.concatenate([[0.0], np.cumsum(slopes * np.diff(xs))])
    ys = ys - np.interp(0.0, xs, ys)
    return (lambda: MonotoneFunction(lambda v, xs=xs, ys=ys: np.interp(v, xs, ys), name="pwl")), mono


def law_thunks(bad=True):
    """Thunks that build a friction law (construction may raise the ValueError under test)."""
    return st.one_of(
        st.builds(lambda a, b: lambda: Coulomb(a, b), nonneg(bad=bad), nonneg(0.5, bad)),
        st.builds(lambda a, e: lambda: RegularisedCoulomb(a, e), nonneg(bad=bad), positive(1e-3, 1.0, bad)),
        st.builds(lambda g: lambda: ArctanFriction(g), nonneg(1.0, bad)),
        st.builds(lambda ms, mk, vs, vi: lambda: Stribeck(ms, mk, vs, vi), nonneg(bad=bad), nonneg(bad=bad),
                  positive(1e-3, 1.0, bad), nonneg(0.5, bad)),
        st.builds(lambda A, e, h, D: lambda: PaperBitFriction(A, e, h, D), nonneg(bad=bad), positive(1e-3, 1e-1, bad),
                  nonneg(0.5, bad), positive(1e-2, 1.0, bad)),
        piecewise_linear(monotone=None if bad else True).map(lambda fm: fm[0]),
    )


@st.composite
def model_thunks(draw):
    """Thunks building a DrillString with fuzzed parameters (uniform or from 1-3 sections); one
    draw in three allows bad values (otherwise almost every input would be rejected)."""
    bad = draw(st.integers(0, 2)) == 0
    J, Gam = draw(positive(bad=bad)), draw(positive(bad=bad))
    bit = draw(law_thunks(bad))
    dist = draw(st.one_of(st.none(), st.builds(lambda g: lambda: ArctanFriction(g), nonneg(1.0, bad)),
                          st.builds(lambda a, b: lambda: Coulomb(a, b), nonneg(0.5, bad), nonneg(0.5, bad))))
    v0 = draw(st.one_of(st.just(0.0), st.floats(-2, 2), st.sampled_from([math.nan] if bad else [1.0])))
    if draw(st.booleans()):
        ell, rho, G = draw(positive(0.2, 5.0, bad)), draw(positive(bad=bad)), draw(positive(bad=bad))

        def build():
            return DrillString(ell, rho, G, J, Gam, bit(), distributed_friction=None if dist is None else dist(),
                               initial_velocity=v0)
    else:
        secs = draw(st.lists(st.tuples(positive(0.2, 2.0, bad), positive(bad=bad), positive(bad=bad)),
                             min_size=1, max_size=3))

        def build():
            return DrillString.from_sections([Section(*s) for s in secs], J, Gam, bit(),
                                             distributed_friction=None if dist is None else dist(),
                                             initial_velocity=v0)
    return build


TORQUES = st.one_of(
    st.none(),
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.sampled_from([math.nan, math.inf]),
    st.builds(lambda a, w: (lambda t: a * math.sin(w * t)), st.floats(-5, 5), st.floats(0, 20)),
    st.builds(lambda a, t0: (lambda t: a if t < t0 else math.nan), st.floats(-5, 5), st.floats(0, 0.2)),
    st.builds(lambda v: drill.studies.config.Torque("ramp", value=v, ramp_time=0.05), st.floats(-5, 5)),
)


def check_run(res, law_gives_vf_nonneg: bool, scheme: str = "euler", energy_unit: float = 0.0) -> None:
    for name in ("y", "z", "u"):
        arr = getattr(res, name)
        assert np.all(np.isfinite(arr)), f"{name} not finite: {arr}"
    E = res.energy
    for arr in (E.stored, E.supplied, E.dissipated_friction, E.numerical_dissipation):
        assert np.all(np.isfinite(arr))
    scale = float(np.max(np.abs(E.stored)) + np.max(np.abs(E.supplied)) + np.max(np.abs(E.dissipated_friction)))
    # plus an absolute floor: velocities are exact only to an absolute level -- the step solvers
    # stop at residuals ~1e-14 (1 + |v|), and drill.numerics.fastloop's subnormal guard rounds at ulp(1e-100)
    # ≈ 1e-116 (measured: from zero data and zero input, J = 1e-9, one step gives y = -1.3e-116 and
    # E = 4e-233) -- worth at most ~½ m (1e-14)² = 5e-29 m of energy per step; 1e-24 m per step
    # is far below any physical energy of these runs (E_unit = m·(1 unit of velocity)²)
    tol = RTOL * scale + 1e-24 * energy_unit * res.t.size + 1e-300
    if scheme != "euler":
        # θ-scheme: the friction work of a step is h⟨f_k, v̄⟩ (v̄ the θ-average), which has no sign
        # in general; without friction work, θ >= 1/2 dissipates (θ - 1/2)‖Δx‖² >= 0
        if np.all(E.dissipated_friction == 0.0):
            assert np.all(E.stored <= E.stored[0] + E.supplied + tol), (E.stored - E.stored[0] - E.supplied).max()
        return
    # numerical dissipation of the implicit scheme is nonnegative: E_k <= E_0 + supplied_k - friction_k
    assert np.all(E.stored <= E.stored[0] + E.supplied - E.dissipated_friction + tol), \
        (E.stored - E.stored[0] - E.supplied + E.dissipated_friction).max()
    if law_gives_vf_nonneg:
        assert np.all(E.dissipated_friction >= -tol)
        assert np.all(E.stored <= E.stored[0] + E.supplied + tol), (E.stored - E.stored[0] - E.supplied).max()


# ----------------------------------------------------------------------------------------------
# properties
# ----------------------------------------------------------------------------------------------
@settings(max_examples=150 * SCALE, **SETTINGS)
@given(build=model_thunks(), torque=TORQUES, dt=st.floats(1e-3, 5e-2), steps=st.integers(1, 12),
       cells=st.integers(1, 12), scheme=st.sampled_from(["euler", "theta"]), theta=st.floats(0.5, 1.0))
def test_drill_string_runs_or_is_rejected_by_name(build, torque, dt, steps, cells, scheme, theta):
    with time_limit():
        try:
            model = build()
            note(f"{model!r} sections={model.sections} dist={model.distributed_friction!r} "
                 f"v0={model.initial_velocity(np.array([0.0, model.length]))!r} y0={model.initial_bit_velocity!r}")
            res = drill.simulate(model, torque=torque, T=steps * dt, dt=dt, cells=cells, scheme=scheme, theta=theta)
        except ValueError as exc:
            assert_named_rejection(exc)
            event("rejected")
            event("why: " + re.sub(r"[-0-9.e+]+", "#", str(exc))[:60])
            return
        event("ran")
        # every law generated here satisfies v·F(v) >= 0 (odd laws, or piecewise linear with f(0) = 0
        # and nondecreasing): the energy can only grow by what is supplied at the top
        unit = model.length * float(np.max(model.density(np.linspace(0, model.length, 9)))) + \
            model.bit_inertia / model.Gamma  # energy of unit velocity
        check_run(res, law_gives_vf_nonneg=True, scheme=scheme, energy_unit=unit)
        if model.is_uniform and model.distributed_friction is None:
            # the exact characteristics solver on the same input: finite, or a named rejection
            # (dt > ω, the non-monotone law's step condition)
            try:
                rc = drill.numerics.characteristics.simulate(model, torque=torque, T=steps * dt, dt=dt)
            except ValueError as exc:
                assert_named_rejection(exc)
                event("characteristics rejected")
                return
            event("characteristics ran")
            for name in ("y", "z", "u"):
                assert np.all(np.isfinite(getattr(rc, name))), name


@settings(max_examples=120 * SCALE, **SETTINGS)
@given(law=law_thunks(), x=st.floats(-1e3, 1e3), lam=st.floats(1e-4, 10.0))
def test_friction_law_resolvent_or_named_rejection(law, x, lam):
    """A law either fails to construct with a named parameter, or its resolvent J = (I + λF)⁻¹
    (λ within the step restriction 1 − λγ > 0 for non-monotone laws) is finite and satisfies
    (x − J x)/λ ∈ F(J x)."""
    try:
        F = law()
    except ValueError as exc:
        assert_named_rejection(exc)
        return
    gamma = drill.model.friction.law_gamma(F)
    if gamma > 0 and not 1.0 - lam * gamma > 0:
        with pytest.raises(ValueError, match=r"1 - lam\*gamma|reduce the step size dt"):
            F.resolvent(x, lam)
        return
    v = float(F.resolvent(x, lam))
    assert math.isfinite(v)
    w = (x - v) / lam
    # backward error: J x is a root of v + λF(v) = x to ~1e-15 (1 + |x|) in v; in a steep core
    # (RegularisedCoulomb with ε = 1e-9: F' = 1/ε) that moves F(v) by F'·δv, so the inclusion is
    # checked on the image of [v − δ, v + δ], δ = 1e-12 (1 + |x|)
    d = 1e-12 * (1.0 + abs(x))
    lo, hi = F.bounds(np.array([v - d, v, v + d]))
    slack = 1e-9 * (1.0 + abs(x)) / lam
    assert np.min(lo) - slack <= w <= np.max(hi) + slack, (x, lam, v, w, lo, hi)


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(fm=piecewise_linear(monotone=False))
def test_non_monotone_piecewise_linear_law_is_rejected(fm):
    """A piecewise-linear f with a decreasing piece is never accepted as a MonotoneFunction, so
    it can never reach the stepper as a bit or distributed law."""
    with pytest.raises(ValueError, match=r"MonotoneFunction: f is not nondecreasing"):
        fm[0]()


# configs ----------------------------------------------------------------------------------------
def base_config() -> dict:
    return {"model": {"length": 1.0, "density": 1.0, "shear_modulus": 1.0, "bit_inertia": 1.0, "Gamma": 1.0,
                      "bit_friction": {"law": "coulomb", "level": 0.5, "viscous": 0.1}},
            "torque": {"form": "ramp", "value": -1.0, "ramp_time": 1.0},
            "numerics": {"T": 0.05, "dt": 0.01, "cells": 6}}


LEAVES = [("model", "length"), ("model", "density"), ("model", "shear_modulus"), ("model", "bit_inertia"),
          ("model", "Gamma"), ("model", "bit_friction", "level"), ("model", "bit_friction", "viscous"),
          ("model", "initial_velocity"), ("torque", "value"), ("torque", "ramp_time"), ("numerics", "T"),
          ("numerics", "dt"), ("numerics", "cells"), ("numerics", "theta")]
VALUES = st.one_of(st.floats(-2, 2), st.floats(1e-3, 1e3), st.sampled_from([0, 1, 3, -1, math.nan, math.inf]),
                   st.text(max_size=3), st.booleans(), st.lists(st.integers(), max_size=2))
MUTATIONS = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(LEAVES), VALUES),
    st.tuples(st.just("delete"), st.sampled_from(LEAVES + [("model",), ("numerics",), ("torque",),
                                                           ("model", "bit_friction")]), st.none()),
    st.tuples(st.just("unknown"), st.sampled_from([("model", "densty"), ("numerics", "dtt"), ("torqu",),
                                                  ("model", "bit_friction", "levle")]), VALUES),
    st.tuples(st.just("law"), st.sampled_from(["coulomb", "regularised_coulomb", "arctan", "paper_bit", "stribeck",
                                               "colomb"]), st.none()),
)


def apply(d: dict, m) -> None:
    kind, path, value = m
    cur = d
    for k in path[:-1]:
        if not isinstance(cur.get(k), dict):
            return
        cur = cur[k]
    if kind == "delete":
        cur.pop(path[-1], None)
    elif kind == "law":
        if isinstance(d.get("model"), dict) and isinstance(d["model"].get("bit_friction"), dict):
            d["model"]["bit_friction"] = {"law": path} if path != "stribeck" else {
                "law": "stribeck", "mu_s": 1.0, "mu_k": 0.5, "v_s": 0.1}
    else:
        cur[path[-1]] = value


@settings(max_examples=150 * SCALE, **SETTINGS)
@given(mutations=st.lists(MUTATIONS, min_size=1, max_size=4))
def test_config_is_rejected_by_key_path_or_runs(mutations, tmp_path_factory):
    d = base_config()
    for m in mutations:
        apply(d, m)
    text = dumps_toml(d)
    assert tomllib.loads(text) == d or any(isinstance(v, float) and math.isnan(v) for v in _leaves(d))
    with time_limit():
        try:
            cfg = parse_config(tomllib.loads(text))
            kw = cfg.simulate_kwargs()
            if kw["T"] / kw["dt"] > 2000:  # a valid but long run (dt = 1e-8): validated, not run here
                event("valid, too long to run here")
                return
            res = drill.simulate(**kw)
        except ValueError as exc:
            msg = str(exc)
            paths = [".".join(p) for p in LEAVES] + ["model", "numerics", "torque", "top level", "bit_friction"]
            assert any(p in msg for p in paths) or NAMED.search(msg), f"no key named: {msg}"
            assert CONDITION.search(msg), f"no condition stated: {msg}"
            event("rejected")
            return
        event("ran")
        m = kw["model"]
        check_run(res, law_gives_vf_nonneg=True, scheme=kw.get("scheme", "euler"),
                  energy_unit=m.length * float(np.max(m.density(np.linspace(0, m.length, 9)))) + m.bit_inertia / m.Gamma)


def _leaves(d):
    for v in d.values():
        if isinstance(v, dict):
            yield from _leaves(v)
        else:
            yield v


# closed-loop configs ------------------------------------------------------------------------------
def closed_config() -> dict:
    d = base_config()
    del d["torque"]
    d["controller"] = {"funnel": {"a": 8.0, "b": 1.0, "d": 0.1}, "yref": 5.0, "k": 1.0}
    d["numerics"] = {"T": 0.1, "dt": 0.01, "cells": 6}
    return d


CL_LEAVES = [("controller", "k"), ("controller", "yref"), ("controller", "alpha"), ("controller", "beta"),
             ("controller", "v_hat"), ("controller", "shaping_time"), ("controller", "funnel", "a"),
             ("controller", "funnel", "b"), ("controller", "funnel", "d"), ("numerics", "dt"), ("numerics", "T"),
             ("model", "Gamma"), ("model", "bit_friction", "level")]
CL_MUTATIONS = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(CL_LEAVES), VALUES),
    st.tuples(st.just("set"), st.sampled_from([("controller", "mode"), ("controller", "delays"),
                                               ("numerics", "solver")]),
              st.sampled_from(["oracle", "measured", "exact", "interpolate", "pde", "characteristics", "fast",
                               "orcale", 3])),
    st.tuples(st.just("delete"), st.sampled_from(CL_LEAVES + [("controller", "funnel")]), st.none()),
)


@settings(max_examples=80 * SCALE, **SETTINGS)
@given(mutations=st.lists(CL_MUTATIONS, min_size=1, max_size=4))
def test_closed_loop_config_is_rejected_by_key_path_or_stays_in_the_funnel(mutations):
    """A funnel-loop config either fails validation / binding / feasibility with a ValueError
    (FunnelViolation included) naming the key, parameter or funnel condition, or runs with finite
    signals and |e| < 1 (the implicit update keeps e inside the funnel for every step size)."""
    d = closed_config()
    for m in mutations:
        apply(d, m)
    with time_limit():
        try:
            cfg = parse_config(tomllib.loads(dumps_toml(d)))
            kw = cfg.simulate_kwargs()
            if kw["T"] / kw["dt"] > 2000:  # a valid but long run (dt = 1e-8): validated, not run here
                event("valid, too long to run here")
                return
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Theorem 4.1 notes (alpha, beta off the theorem's values, …)
                res = drill.simulate(**kw)
        except (ValueError, drill.FunnelViolation) as exc:
            msg = str(exc)
            paths = [".".join(p) for p in CL_LEAVES] + ["controller", "numerics", "model"]
            named = any(p in msg for p in paths) or NAMED.search(msg) or re.search(
                r"(?<![A-Za-z_])(k|psi|ψ|yref|y_hist|alpha|beta|mode|solver|delays|e\(0\)|\|e\|)(?![A-Za-z_])", msg)
            assert named, f"no key named: {msg}"
            assert CONDITION.search(msg) or re.search(r"funnel|Assumption", msg), f"no condition stated: {msg}"
            event("rejected")
            return
        event("ran")
        for name in ("y", "z", "u", "e", "v", "I"):
            arr = getattr(res, name)
            assert np.all(np.isfinite(arr)), f"{name} not finite"
        assert np.all(np.abs(res.e) < 1.0)
