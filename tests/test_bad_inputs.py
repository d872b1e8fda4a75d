"""Catalogue of bad inputs (issue 8, "Bad input"): the public Python API, the ``drill`` CLI and
TOML configs.

Each entry is (id, thunk, expected exception, regex).  The regex must match the message and
names the parameter as the user spells it (``density``, ``dt``, ``psi``, ``model.density``, …)
AND the violated condition (``> 0``, ``finite``, ``integer``, …).  For every entry the test also
checks that

* the exception was raised by toolkit code: the innermost frame of its traceback is in
  ``drill/`` or ``monotone/`` (not numpy, scipy or tomllib);
* it came quickly: a SIGALRM guard turns a hang into a failure (problem sizes are tiny).

CLI entries run ``drill.cli.main(argv)`` and expect exit status 2 with the message on stderr and
no traceback (argparse's own usage errors exit through SystemExit(2), which counts as status 2).
"""
from __future__ import annotations

import math
import os
import re
import traceback
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pytest
from _limits import time_limit

import drill
import drill._io
import drill.studies.sweep
from drill import DrillString, Funnel, FunnelController, Section
from drill.numerics import characteristics as chars
from drill.cli import main
from drill.studies.config import dumps_toml, load_config
from drill.model.friction import ArctanFriction, PaperBitFriction, RegularisedCoulomb, Stribeck
from monotone import Coulomb, MonotoneFunction, NormalCone

#: the hang guard of every entry: at least 10x the slowest entry (cli-dask-unreachable, 2.5 s: the
#: 2 s connect timeout it sets), issue 18
TIMEOUT_S = 30
PKG_DIRS = tuple(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), d) + os.sep
                 for d in ("drill", "monotone"))


# ----------------------------------------------------------------------------------------------
# small valid building blocks
# ----------------------------------------------------------------------------------------------

def _claims_monotone(law):
    """A non-monotone law that declares itself monotone (refused: its graph is sampled)."""
    law.monotone = True
    return law

def M(**kw) -> DrillString:
    base = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                bit_friction=Coulomb(0.5, 0.1))
    base.update(kw)
    return DrillString(**base)


def sim(model=None, **kw):
    base = dict(T=0.1, dt=0.01, cells=8)
    base.update(kw)
    return drill.simulate(M() if model is None else model, **base)


def ctrl(**kw) -> FunnelController:
    base = dict(psi=Funnel(8.0, 1.0, 0.1), yref=5.0, k=1.0)
    base.update(kw)
    return FunnelController(**base)


def loop(model=None, controller=None, **kw):
    base = dict(T=0.2, dt=0.01, cells=10)
    base.update(kw)
    return drill.simulate(M() if model is None else model, controller=ctrl() if controller is None else controller,
                          **base)


def cfg_dict() -> dict:
    return {"model": {"length": 1.0, "density": 1.0, "shear_modulus": 1.0, "bit_inertia": 1.0, "Gamma": 1.0,
                      "bit_friction": {"law": "coulomb", "level": 0.5, "viscous": 0.1}},
            "torque": {"form": "ramp", "value": -1.0, "ramp_time": 1.0},
            "numerics": {"T": 0.1, "dt": 0.01, "cells": 8}}


def closed_cfg_dict() -> dict:
    d = cfg_dict()
    del d["torque"]
    d["controller"] = {"funnel": {"a": 8.0, "b": 1.0, "d": 0.1}, "yref": 5.0, "k": 1.0}
    return d


def mutated(mutate, base=cfg_dict) -> dict:
    d = base()
    mutate(d)
    return d


def toml_file(tmp_path, d_or_text) -> str:
    p = tmp_path / "case.toml"
    p.write_text(d_or_text if isinstance(d_or_text, str) else dumps_toml(d_or_text))
    return str(p)


def load(mutate, base=cfg_dict):
    """A mutated config written as TOML and loaded through the public loader."""
    return lambda tp: load_config(toml_file(tp, mutated(mutate, base)))


def load_text(text):
    return lambda tp: load_config(toml_file(tp, text))


def set_(path: str, value):
    """mutation: d[a][b]... = value for the dotted path."""
    keys = path.split(".")

    def f(d):
        cur = d
        for k in keys[:-1]:
            cur = cur[k]
        cur[keys[-1]] = value
    return f


def del_(path: str):
    keys = path.split(".")

    def f(d):
        cur = d
        for k in keys[:-1]:
            cur = cur[k]
        del cur[keys[-1]]
    return f


class NaNHalf(MonotoneFunction):
    """A 'law' whose values are NaN for v > 1 (bounds not finite there)."""


@dataclass
class Case:
    id: str
    thunk: Callable  # thunk(tmp_path): raises (API) or returns argv (CLI)
    exc: type | None  # None: a CLI case (exit status 2)
    match: str


def api(id, thunk, match, exc=ValueError):
    return Case(id, thunk, exc, match)


def cli(id, argv_fn, match):
    return Case(id, argv_fn, None, match)


TINY_TOML = dumps_toml(cfg_dict())


def cli_cfg(mutate=None, base=cfg_dict):
    def f(tp):
        d = base()
        if mutate is not None:
            mutate(d)
        return toml_file(tp, d)
    return f


def _square(p):
    return {"y": p["x"] ** 2}


def _prepare_out(tp, content, link: bool, busy: bool) -> str:
    """DIR/sweep.csv with ``content`` (bytes), or as a symbolic link to another file, or DIR locked by
    another open file description (as another process holds it: ``fcntl.flock`` is per
    description); returns DIR."""
    import fcntl

    d = tp / "o"
    d.mkdir(exist_ok=True)
    if link:
        (tp / "target.csv").write_bytes(b"case_id,x,y\n")
        (d / "sweep.csv").symlink_to(tp / "target.csv")
    elif content is not None:
        (d / "sweep.csv").write_bytes(content)
    if busy:
        fd = os.open(d / drill._io.LOCK_NAME, os.O_RDWR | os.O_CREAT)
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, b"pid 1: other sweep\n")
        _HELD_FDS.append(fd)    # closed by the fixture below after the case
    return str(d)


_HELD_FDS: list[int] = []


@pytest.fixture(autouse=True)
def _release_held_locks():
    yield
    while _HELD_FDS:
        os.close(_HELD_FDS.pop())


def _sweep_on(tp, content, link: bool = False, busy: bool = False):
    d = _prepare_out(tp, content, link, busy)
    return drill.studies.sweep.run_sweep(_square, [{"x": 1}, {"x": 2}], os.path.join(d, "sweep.csv"), workers=1,
                                 progress=False, resume=True)


def _cli_sweep_on(tp, content, link: bool = False, busy: bool = False) -> list[str]:
    d = _prepare_out(tp, content, link, busy)
    return ["sweep", cli_cfg()(tp), "--set", "model.density=1,2", "--out", d, "--resume", "--workers", "1",
            "--no-progress"]


# ----------------------------------------------------------------------------------------------
# the catalogue
# ----------------------------------------------------------------------------------------------
CASES = [
    # -- DrillString: ℓ, ρ, G, J, Γ (Assumption 3.1 (a), (c)) -----------------------------------
    api("length-zero", lambda tp: M(length=0.0), r"length.*ℓ > 0"),
    api("length-negative", lambda tp: M(length=-1.0), r"length.*ℓ > 0"),
    api("length-nan", lambda tp: M(length=float("nan")), r"length.*finite"),
    api("length-inf", lambda tp: M(length=float("inf")), r"length.*finite"),
    api("length-string", lambda tp: M(length="1.0"), r"length must be a number"),
    api("length-None", lambda tp: M(length=None), r"length must be a number"),
    api("density-zero", lambda tp: M(density=0.0), r"density.*ρ\(ξ\) > 0"),
    api("density-negative", lambda tp: M(density=-2.0), r"density.*ρ\(ξ\) > 0"),
    api("density-nan", lambda tp: M(density=float("nan")), r"density.*finite"),
    api("density-inf", lambda tp: M(density=float("inf")), r"density.*finite"),
    api("density-array", lambda tp: M(density=np.ones(3)), r"density must be a number"),
    api("density-bool", lambda tp: M(density=True), r"density must be a number"),
    api("density-profile-negative-part", lambda tp: M(density=lambda xi: 1.0 - 2.0 * xi),
        r"density must satisfy ρ\(ξ\) > 0.*density\(0\.5"),
    api("density-profile-nan-part", lambda tp: M(density=lambda xi: np.where(xi > 0.7, np.nan, 1.0)),
        r"density must satisfy ρ\(ξ\) > 0.*density\(0\.70*\d*\) = nan"),
    api("density-profile-wrong-shape", lambda tp: M(density=lambda xi: np.ones(3)),
        r"density\(ξ\) must return an array of the shape of ξ"),
    api("density-profile-raises", lambda tp: M(density=lambda xi: 1.0 / 0), r"density must be a vectorised callable"),
    api("density-profile-degenerate", lambda tp: M(density=lambda xi: np.exp(-40.0 * xi)),
        r"density must satisfy .*bounded away from 0.*ratio"),
    api("shear_modulus-zero", lambda tp: M(shear_modulus=0.0), r"shear_modulus.*G\(ξ\) > 0"),
    api("shear_modulus-nan", lambda tp: M(shear_modulus=float("nan")), r"shear_modulus.*finite"),
    api("shear_modulus-string", lambda tp: M(shear_modulus="steel"), r"shear_modulus must be a number"),
    api("shear_modulus-profile-zero-part", lambda tp: M(shear_modulus=lambda xi: np.where(xi < 0.25, 0.0, 1.0)),
        r"shear_modulus must satisfy G\(ξ\) > 0.*shear_modulus\(0\) = 0"),
    api("bit_inertia-zero", lambda tp: M(bit_inertia=0.0), r"bit_inertia.*J > 0"),
    api("bit_inertia-negative", lambda tp: M(bit_inertia=-1.0), r"bit_inertia.*J > 0"),
    api("bit_inertia-nan", lambda tp: M(bit_inertia=float("nan")), r"bit_inertia.*finite"),
    api("Gamma-zero", lambda tp: M(Gamma=0.0), r"Gamma.*Γ > 0"),
    api("Gamma-inf", lambda tp: M(Gamma=float("inf")), r"Gamma.*finite"),
    api("Gamma-None", lambda tp: M(Gamma=None), r"Gamma must be a number"),
    api("sections-empty", lambda tp: DrillString.from_sections([], 1.0, 1.0, Coulomb(0.5)),
        r"sections must be a non-empty list"),
    api("sections-density-negative", lambda tp: DrillString.from_sections(
        [Section(0.5, 1.0, 1.0), Section(0.5, -1.0, 1.0)], 1.0, 1.0, Coulomb(0.5)), r"sections\[1\]\.density.*> 0"),
    api("sections-length-nan", lambda tp: DrillString.from_sections(
        [Section(float("nan"), 1.0, 1.0)], 1.0, 1.0, Coulomb(0.5)), r"sections\[0\]\.length.*finite"),
    # -- friction laws (Assumption 3.1 (b), (d)) -------------------------------------------------
    api("bit_friction-number", lambda tp: M(bit_friction=0.5), r"bit_friction must be a monotone\.ScalarLaw"),
    api("bit_friction-decreasing", lambda tp: M(bit_friction=MonotoneFunction(lambda v: -v)),
        r"MonotoneFunction: f is not nondecreasing"),
    api("bit_friction-nan-on-part", lambda tp: M(bit_friction=MonotoneFunction(lambda v: np.where(v > 1, np.nan, v))),
        r"MonotoneFunction: f must be finite"),
    api("bit_friction-bounded-domain", lambda tp: M(bit_friction=NormalCone(0.0, 1.0)),
        r"bit_friction must satisfy 0 ∈ int dom F_e"),
    api("coulomb-level-negative", lambda tp: Coulomb(level=-1.0), r"level must be finite and >= 0"),
    api("coulomb-viscous-negative", lambda tp: Coulomb(0.5, viscous=-0.1), r"viscous must be finite and >= 0.*not monotone"),
    api("coulomb-level-nan", lambda tp: Coulomb(level=float("nan")), r"level must be finite"),
    api("regularised-eps-zero", lambda tp: RegularisedCoulomb(1.0, eps=0.0), r"eps must be finite and > 0"),
    api("stribeck-v_s-zero", lambda tp: Stribeck(1.0, 0.5, v_s=0.0), r"v_s must be finite and > 0"),
    api("stribeck-mu_s-negative", lambda tp: Stribeck(-1.0, 0.5, 0.1), r"mu_s must be finite and >= 0"),
    api("paperbit-Delta-zero", lambda tp: PaperBitFriction(Delta=0.0), r"Delta must be finite and > 0"),
    api("arctan-gain-negative", lambda tp: ArctanFriction(gain=-0.3), r"gain must be finite and >= 0"),
    api("stribeck-step-not-unique", lambda tp: sim(M(bit_friction=Stribeck(1.0, 0.1, 1e-3)), dt=0.05, cells=4),
        r"dt=.*too large for the non-monotone bit law.*1 - dt\*g_N\*gamma/Gamma"),
    api("distributed-nan-on-part", lambda tp: M(distributed_friction=lambda xi:
                                                  ArctanFriction(0.3) if xi < 0.6 else float("nan")),
        r"distributed_friction must be a monotone\.ScalarLaw.*measurable.*ξ=0\.6"),
    api("distributed-nan-small-part-seen-by-grid", lambda tp: sim(M(distributed_friction=lambda xi:
                                                                    None if not 0.41 < xi < 0.43 else float("nan")),
                                                                  cells=200, T=0.02),
        r"distributed_friction must be a monotone\.ScalarLaw.*ξ=0\.4[123]"),
    api("distributed-raises-on-part", lambda tp: M(distributed_friction=lambda xi:
                                                     ArctanFriction(0.3 if xi < 0.5 else -1.0)),
        r"distributed_friction\(ξ\) must return a ScalarLaw.*ξ=0\.5.*gain must be finite and >= 0"),
    api("distributed-not-monotone-on-part", lambda tp: M(distributed_friction=lambda xi:
                                                           ArctanFriction(0.3) if xi < 0.5 else _claims_monotone(PaperBitFriction())),
        r"distributed_friction must be maximal monotone.*ξ=0\.5"),     # (a non-monotone law declared monotone)
    api("distributed-bounded-domain", lambda tp: M(distributed_friction=NormalCone(-1.0, 1.0)),
        r"distributed_friction must be everywhere defined"),
    api("distributed-string", lambda tp: M(distributed_friction="arctan"),
        r"distributed_friction must be None, a monotone\.ScalarLaw or a callable"),
    # -- initial data --------------------------------------------------------------------------
    api("initial_velocity-nan", lambda tp: M(initial_velocity=float("nan")), r"initial_velocity must be finite"),
    api("initial_velocity-nan-part", lambda tp: M(initial_velocity=lambda xi: np.where(xi > 0.5, np.nan, 0.0)),
        r"initial_velocity must be a vectorised callable.*finite.*initial_velocity\(0\.50\d*\) = nan"),
    api("initial_velocity-wrong-shape", lambda tp: M(initial_velocity=lambda xi: np.zeros(4)),
        r"initial_velocity must be .*shape of ξ"),
    api("initial_velocity-array", lambda tp: M(initial_velocity=np.zeros(5)),
        r"initial_velocity must be a number or a callable"),
    api("initial_strain-string", lambda tp: M(initial_strain="zero"), r"initial_strain must be a number or a callable"),
    api("initial_bit_velocity-nan", lambda tp: M(initial_bit_velocity=float("nan")),
        r"initial_bit_velocity must be finite"),
    api("initial_bit_velocity-outside-domain", lambda tp: M(bit_friction=NormalCone(-1.0, 1.0), initial_bit_velocity=2.0),
        r"initial_bit_velocity must lie in dom F_e"),
    # -- strong solutions asked for with incompatible data (Thm 3.4 (a)) -------------------------
    api("strong-top-incompatible", lambda tp: sim(torque=lambda t: -1.0, require_strong=True),
        r"require_strong.*shear_modulus\(0\)\*initial_strain\(0\) = torque\(0\)"),
    api("strong-bit-incompatible", lambda tp: sim(M(initial_velocity=1.0, initial_bit_velocity=0.0),
                                                  require_strong=True),
        r"require_strong.*initial_velocity\(ℓ\) = initial_bit_velocity"),
    api("strong-torque-jumps", lambda tp: sim(torque=drill.studies.config.Torque("step", value=-1.0, time=0.05),
                                              require_strong=True), r"require_strong.*W\^\{1,∞\}"),
    api("strong-closed-loop", lambda tp: loop(require_strong=True), r"require_strong applies to the open loop only"),
    # -- torque --------------------------------------------------------------------------------
    api("torque-nan", lambda tp: sim(torque=float("nan")), r"torque must be finite"),
    api("torque-string", lambda tp: sim(torque="-1"), r"torque must be None, a number or a callable"),
    api("torque-nan-at-0", lambda tp: sim(torque=lambda t: float("nan")), r"torque\(0\) must be finite"),
    api("torque-nan-later", lambda tp: sim(torque=lambda t: -1.0 if t < 0.05 else float("nan")),
        r"torque\(0\.05\d*\) must be finite"),
    api("torque-returns-string", lambda tp: sim(torque=lambda t: "-1"), r"torque\(0\) must be a finite number"),
    api("torque-returns-array", lambda tp: sim(torque=lambda t: np.array([1.0, 2.0])),
        r"torque\(0\) must be a finite number"),
    api("torque-char-array-wrong-length", lambda tp: chars.simulate(M(), torque=np.zeros(3), T=0.1, dt=0.01),
        r"torque given as an array must have one sample per time step"),
    api("torque-char-nan-later", lambda tp: chars.simulate(M(), torque=lambda t: 0.0 if t < 0.05 else math.inf,
                                                           T=0.1, dt=0.01), r"torque\(0\.05\) must be finite"),
    # -- numerics ------------------------------------------------------------------------------
    api("dt-zero", lambda tp: sim(dt=0.0), r"dt must be finite and > 0"),
    api("dt-nan", lambda tp: sim(dt=float("nan")), r"dt must be finite and > 0"),
    api("dt-above-T", lambda tp: sim(dt=1.0, T=0.1), r"dt must be <= T"),
    api("T-negative", lambda tp: sim(T=-1.0), r"T must be finite and > 0"),
    api("cells-zero", lambda tp: sim(cells=0), r"cells must be an integer >= 1"),
    api("cells-fraction", lambda tp: sim(cells=2.5), r"cells must be an integer >= 1"),
    api("scheme-unknown", lambda tp: sim(scheme="rk4"), r"scheme must be 'euler' or 'theta'"),
    api("theta-out-of-range", lambda tp: sim(scheme="theta", theta=0.2), r"theta must satisfy 1/2 <= theta <= 1"),
    api("stick_tol-negative", lambda tp: sim(stick_tol=-1.0), r"stick_tol must be finite and >= 0"),
    api("simulate-unknown-kwarg", lambda tp: sim(cels=8), r"unknown arguments \['cels'\]"),
    api("model-not-a-string", lambda tp: drill.simulate({"length": 1}, T=0.1, dt=0.01, cells=4),
        r"model must be a DrillString"),
    # -- funnel controller (§4, Theorem 4.1) ---------------------------------------------------
    api("psi-d-zero", lambda tp: Funnel(8.0, 1.0, 0.0), r"Funnel d must be > 0.*bounded away from zero"),
    api("psi-d-nan", lambda tp: Funnel(8.0, 1.0, float("nan")), r"Funnel d must be finite"),
    api("psi-a-negative", lambda tp: Funnel(-1.0, 1.0, 0.1), r"Funnel a must be >= 0"),
    api("psi-hits-zero", lambda tp: loop(controller=ctrl(psi=Funnel.from_callable(lambda t: np.abs(t - 0.1)))),
        r"psi: the funnel ψ must be (positive and )?bounded away from zero"),
    api("psi-nan", lambda tp: loop(controller=ctrl(psi=Funnel.from_callable(lambda t: np.where(t > 0.1, np.nan, 1.0)))),
        r"psi: the funnel ψ must be finite"),
    api("psi-not-a-funnel", lambda tp: ctrl(psi=0.1), r"psi must be a drill\.Funnel"),
    api("initial-error-outside-funnel", lambda tp: loop(y_hist=100.0), r"y_hist.*ψ.*>= 1.*leaves the funnel"),
    api("k-zero", lambda tp: ctrl(k=0.0), r"k must be > 0"),
    api("k-nan", lambda tp: ctrl(k=float("nan")), r"k must be finite"),
    api("k-below-measured-threshold", lambda tp: loop(controller=ctrl(mode="measured"), solver="characteristics"),
        r"measured mode needs k > 2‖ψ‖∞/q"),
    api("alpha-negative", lambda tp: ctrl(alpha=-1.0), r"alpha must be > 0"),
    api("mode-unknown", lambda tp: ctrl(mode="guess"), r"mode must be 'oracle' or 'measured'"),
    api("yref-nan", lambda tp: ctrl(yref=float("nan")), r"yref must be finite"),
    api("yref-callable-nan", lambda tp: loop(controller=ctrl(yref=lambda t: np.where(t > 0.1, np.nan, 5.0))),
        r"yref must be finite on \[-ω, T\]"),
    api("dt-not-resolving-omega-exact", lambda tp: loop(controller=ctrl(delays="exact"), dt=0.03, T=0.3),
        r"delays='exact' needs a time step that divides ω.*ω/dt = 33\.3"),
    api("dt-subnormal-closed-loop", lambda tp: loop(dt=3.7e-204), r"T/dt = .* too many.*dt must be >="),
    api("characteristics-too-slow-string", lambda tp: chars.simulate(M(density=1e9, shear_modulus=1e-9), T=0.03,
                                                                     dt=0.03), r"dt must be >= ω/1e\+06 = .*got dt = 0\.03"),
    api("dt-above-omega", lambda tp: loop(dt=2.0, T=4.0), r"dt must be <= ω"),
    api("delays-unknown", lambda tp: ctrl(delays="approx"), r"delays must be 'interpolate' or 'exact'"),
    api("controller-nonuniform", lambda tp: loop(M(density=lambda xi: 1.0 + xi)),
        r"needs constant density and shear_modulus.*Assumption 4\.1 \(ii\)"),
    api("paper-preset-length", lambda tp: drill.presets.paper(length=3.0), r"length must be 1\.0 or 10\.0"),
    api("characteristics-distributed", lambda tp: chars.simulate(M(distributed_friction=ArctanFriction(0.3)),
                                                                 T=0.1, dt=0.01),
        r"distributed_friction must be None"),
    api("characteristics-dt-above-omega", lambda tp: chars.CharacteristicsLoop(M(), dt=2.0), r"dt must be <= ω"),
    # -- scales the double-precision scheme cannot represent (found by the fuzzing) -------------
    api("density-subnormal", lambda tp: M(density=2.2e-311), r"density must satisfy .*lie in \[1e-50, 1e\+50\]"),
    api("length-huge", lambda tp: M(length=1e300), r"length must satisfy .*lie in \[1e-50, 1e\+50\]"),
    api("step-numerically-singular", lambda tp: sim(M(length=1e-9, Gamma=1e9), T=0.03, dt=0.03, cells=1),
        r"dt=0\.03 with cells=1 makes the implicit step numerically singular.*<= 1e\+12"),
    api("dt-subnormal", lambda tp: sim(dt=1e-310), r"T/dt = .* too many.*dt must be >="),
    api("eps-underflows", lambda tp: RegularisedCoulomb(1.0, eps=1e-300), r"eps must be finite and > 0, within"),
    api("paperbit-eps-string", lambda tp: PaperBitFriction(eps="small"), r"eps must be a number"),
    api("psi-b-overflows", lambda tp: loop(controller=ctrl(psi=Funnel(8.0, 800.0, 0.1))),
        r"Funnel a, b: ψ\(-ω\).*overflows"),
    api("store_fields-zero", lambda tp: sim(store_fields=0), r"store_fields as an integer stride must be >= 1"),
    api("initial_strain-callable-raises", lambda tp: M(initial_strain=lambda xi: xi.nonexistent),
        r"initial_strain must be a vectorised callable.*raised AttributeError"),
    api("y_hist-nan", lambda tp: loop(y_hist=float("nan")), r"y_hist must be finite"),
    api("check_step-cells-bool", lambda tp: M().check_step(0.01, True), r"cells must be an integer >= 1"),
    # -- TOML configs through load_config ------------------------------------------------------
    api("toml-unknown-key", load(set_("model.bit_fricton", 1)),
        r"unknown key 'bit_fricton' in \[model\] \(did you mean 'bit_friction'\?\)"),
    api("toml-unknown-top-table", load(set_("numerik", {})), r"unknown key 'numerik' in \[top level\].*numerics"),
    api("toml-wrong-type", load(set_("model.density", "one")), r"model\.density must be a number"),
    api("toml-bool-as-number", load(set_("numerics.T", True)), r"numerics\.T must be a number"),
    api("toml-density-negative", load(set_("model.density", -1.0)), r"model\.density must be > 0"),
    api("toml-density-nan", load(set_("model.density", float("nan"))), r"model\.density must be finite"),
    api("toml-Gamma-zero", load(set_("model.Gamma", 0.0)), r"model\.Gamma must be > 0"),
    api("toml-missing-model", load(del_("model")), r"missing table \[model\]"),
    api("toml-missing-numerics-key", load(del_("numerics.dt")), r"missing key numerics\.dt"),
    api("toml-missing-bit-friction", load(del_("model.bit_friction")), r"missing table \[model\.bit_friction\]"),
    api("toml-malformed", load_text("[model\nlength = 1"), r"is not valid TOML"),
    api("toml-file-missing", lambda tp: load_config(str(tp / "nope.toml")), r"config file .* does not exist"),
    api("toml-cells-fraction", load(set_("numerics.cells", 2.5)), r"numerics\.cells must be an integer"),
    api("toml-dt-above-T", load(set_("numerics.dt", 1.0)), r"numerics\.dt must be <= numerics\.T"),
    api("toml-theta-range", load(set_("numerics.theta", 2.0)), r"numerics\.theta must be in \[0\.5, 1\]"),
    api("toml-scheme-typo", load(set_("numerics.scheme", "implicit_eulr")),
        r"numerics\.scheme = 'implicit_eulr' is not one of.*did you mean 'implicit_euler'"),
    api("toml-friction-law-typo", load(set_("model.bit_friction.law", "colomb")),
        r"model\.bit_friction\.law = 'colomb'.*did you mean 'coulomb'"),
    api("toml-friction-level-negative", load(set_("model.bit_friction.level", -0.5)),
        r"model\.bit_friction\.level: Coulomb: level must be finite and >= 0"),
    api("toml-friction-param-typo", load(set_("model.bit_friction.levl", 0.5)),
        r"unknown key 'levl' in \[model\.bit_friction\].*did you mean 'level'"),
    api("toml-section-density-zero", load(lambda d: (d["model"].pop("length"), d["model"].pop("density"),
                                                     d["model"].pop("shear_modulus"),
                                                     d["model"].update(sections=[{"length": 1.0, "density": 0.0,
                                                                                  "shear_modulus": 1.0}]))),
        r"model\.sections\[0\]\.density must be > 0"),
    api("toml-torque-form-typo", load(set_("torque.form", "rampp")), r"torque\.form = 'rampp'.*did you mean 'ramp'"),
    api("toml-torque-and-controller", load(set_("controller", {"yref": 1.0})),
        r"give either \[torque\].*or \[controller\].*not both"),
    api("toml-controller-k-zero", load(set_("controller.k", 0.0), closed_cfg_dict), r"controller\.k must be > 0"),
    api("toml-controller-funnel-d-zero", load(set_("controller.funnel.d", 0.0), closed_cfg_dict),
        r"controller\.funnel\.d must be > 0"),
    api("toml-controller-delays-typo", load(set_("controller.delays", "exakt"), closed_cfg_dict),
        r"controller\.delays = 'exakt'.*did you mean 'exact'"),
    api("toml-require-strong-type", load(set_("numerics.require_strong", "yes")),
        r"numerics\.require_strong must be true or false"),
    api("toml-require-strong-closed-loop", load(set_("numerics.require_strong", True), closed_cfg_dict),
        r"numerics\.require_strong applies to the open loop"),
    cli("cli-config-require-strong-incompatible", lambda tp: ["simulate", cli_cfg(lambda d: (
        d["numerics"].update(require_strong=True), d["torque"].update(form="constant", value=-1.0),
        d["torque"].pop("ramp_time")))(tp), "--out", str(tp / "o"), "--no-plots"],
        r"require_strong.*shear_modulus\(0\)\*initial_strain\(0\) = torque\(0\)"),
    api("toml-title-number", load(set_("title", 5)), r"title must be a string"),
    # -- CLI -----------------------------------------------------------------------------------
    cli("cli-config-missing", lambda tp: ["simulate", str(tp / "nope.toml"), "--out", str(tp / "o")],
        r"drill simulate: error: config file .*nope\.toml does not exist"),
    cli("cli-config-unknown-key", lambda tp: ["simulate", cli_cfg(set_("model.bit_inertai", 1.0))(tp),
                                              "--out", str(tp / "o")],
        r"unknown key 'bit_inertai' in \[model\] \(did you mean 'bit_inertia'\?\)"),
    cli("cli-config-malformed", lambda tp: ["simulate", toml_file(tp, "model = [1,"), "--out", str(tp / "o")],
        r"is not valid TOML"),
    cli("cli-config-stribeck-dt", lambda tp: ["simulate", cli_cfg(set_("model.bit_friction", {
        "law": "stribeck", "mu_s": 1.0, "mu_k": 0.1, "v_s": 1e-3}))(tp), "--out", str(tp / "o"), "--no-plots"],
        r"dt=.*too large for the non-monotone bit law"),
    cli("cli-config-measured-k", lambda tp: ["simulate", cli_cfg(lambda d: (d["controller"].update(
        mode="measured", k=1.0), d["numerics"].update(solver="characteristics")), closed_cfg_dict)(tp), "--out", str(tp / "o"), "--no-plots"],
        r"measured mode needs k > 2‖ψ‖∞/q"),
    cli("cli-config-exact-delays", lambda tp: ["simulate", cli_cfg(lambda d: (d["controller"].update(delays="exact"),
                                                                              d["numerics"].update(dt=0.03, T=0.3)),
                                                                   closed_cfg_dict)(tp), "--out", str(tp / "o"),
                                               "--no-plots"],
        r"delays='exact' needs a time step that divides ω"),
    cli("cli-workers-zero", lambda tp: ["converge", cli_cfg()(tp), "--out", str(tp / "o"), "--workers", "0"],
        r"--workers must be >= 1"),
    cli("cli-workers-not-int", lambda tp: ["stickslip", "--out", str(tp / "o"), "--workers", "two"],
        r"argument --workers: invalid int value: 'two'"),
    cli("cli-resume-and-overwrite", lambda tp: ["stickslip", "--out", str(tp / "o"), "--resume", "--overwrite"],
        r"--resume and --overwrite are mutually exclusive"),
    cli("cli-unknown-subcommand", lambda tp: ["simulat", cli_cfg()(tp)], r"invalid choice: 'simulat'"),
    cli("cli-unknown-flag", lambda tp: ["simulate", cli_cfg()(tp), "--out", str(tp / "o"), "--fast"],
        r"unrecognized arguments: --fast"),
    cli("cli-missing-out", lambda tp: ["simulate", cli_cfg()(tp)], r"the following arguments are required: --out"),
    cli("cli-reproduce-length", lambda tp: ["reproduce", "paper", "--length", "3", "--out", str(tp / "o")],
        r"argument --length: invalid choice: 3\.0"),
    cli("cli-reproduce-measured-k", lambda tp: ["reproduce", "paper", "--mode", "measured", "--out", str(tp / "o")],
        r"measured mode needs k > 2‖ψ‖∞/q"),
    cli("cli-reproduce-k-negative", lambda tp: ["reproduce", "paper", "--k", "-1", "--out", str(tp / "o")],
        r"k must be > 0"),
    cli("cli-config-funnel-overflow", lambda tp: ["simulate", cli_cfg(set_("controller.funnel.b", 800.0),
                                                                      closed_cfg_dict)(tp), "--out", str(tp / "o"),
                                                  "--no-plots"], r"Funnel a, b: ψ\(-ω\).*overflows"),
    cli("cli-config-store-fields-negative", lambda tp: ["simulate", cli_cfg(set_("numerics.store_fields", -1))(tp),
                                                        "--out", str(tp / "o")],
        r"numerics\.store_fields must be an integer >= 0"),
    cli("cli-out-under-a-file", lambda tp: ["simulate", cli_cfg()(tp), "--out", cli_cfg()(tp) + "/sub", "--no-plots"],
        r"drill simulate: error: cannot use the path .*case\.toml/sub: Not a directory"),
    cli("cli-sweep-value-out-of-range", lambda tp: ["sweep", cli_cfg()(tp), "--set", "model.density=-1,1", "--out",
                                                    str(tp / "o"), "--workers", "1", "--no-progress"],
        r"with \{'model\.density': -1\}: model\.density must be > 0"),
    cli("cli-sweep-unknown-key", lambda tp: ["sweep", cli_cfg()(tp), "--set", "model.densty=1,2", "--out",
                                             str(tp / "o"), "--workers", "1", "--no-progress"],
        r"unknown key 'densty' in \[model\] \(did you mean 'density'\?\)"),
    cli("cli-sweep-wrong-type", lambda tp: ["sweep", cli_cfg()(tp), "--set", "model.density=abc", "--out",
                                            str(tp / "o"), "--workers", "1", "--no-progress"],
        r"model\.density must be a number, got 'abc'"),
    cli("cli-sweep-bad-set", lambda tp: ["sweep", cli_cfg()(tp), "--set", "model.density", "--out", str(tp / "o")],
        r"--set must look like KEY=V1,V2"),
    # -- sweeps and their files (issue 14) ---------------------------------------------------------
    api("sweep-resume-not-a-sweep-csv", lambda tp: _sweep_on(tp, b"a,b\n1,2\n3,"),
        r"sweep\.csv is not a sweep CSV \(first column must be 'case_id'\)"),
    api("sweep-resume-binary-file", lambda tp: _sweep_on(tp, bytes(range(128, 256)) + b"\n"),
        r"sweep\.csv is not a sweep CSV \(not UTF-8 text\)"),
    api("sweep-resume-field-count", lambda tp: _sweep_on(tp, b"case_id,x,y\nc1,1\n"),
        r"sweep\.csv:2 has 2 fields, header has 3"),
    api("sweep-resume-duplicate-ids", lambda tp: _sweep_on(tp, b"case_id,x,y\nc1,1,1\nc1,1,1\n"),
        r"sweep\.csv:3 duplicates case id 'c1'"),
    api("sweep-csv-symlink", lambda tp: _sweep_on(tp, None, link=True),
        r"sweep\.csv is a symbolic link; a sweep never writes through a link"),
    api("sweep-out-in-use", lambda tp: _sweep_on(tp, None, busy=True),
        r"output directory .* is in use by another process \(pid \d+: other sweep\)"),
    api("sweep-workers-bool", lambda tp: drill.studies.sweep.run_sweep(_square, [{"x": 1}], str(tp / "s.csv"), workers=True,
                                                            progress=False),
        r"workers must be an integer >= 1, got True"),
    cli("cli-sweep-resume-not-a-sweep-csv", lambda tp: _cli_sweep_on(tp, b"a,b\n1,2\n"),
        r"sweep\.csv is not a sweep CSV \(first column must be 'case_id'\)"),
    cli("cli-sweep-csv-symlink", lambda tp: _cli_sweep_on(tp, None, link=True),
        r"sweep\.csv is a symbolic link; a sweep never writes through a link"),
    cli("cli-sweep-out-in-use", lambda tp: _cli_sweep_on(tp, None, busy=True),
        r"output directory .*o is in use by another process \(pid \d+: other sweep\)"),
    # -- strict types (issue 14, second round) ----------------------------------------------------
    api("T-string", lambda tp: sim(T="0.1"), r"T must be a number, got '0\.1'"),
    api("dt-bool", lambda tp: sim(dt=True, T=1.0), r"dt must be a number, got True"),
    api("theta-string", lambda tp: sim(scheme="theta", theta="0.5"), r"theta must be a number, got '0\.5'"),
    api("stick_tol-string", lambda tp: sim(stick_tol="0"), r"stick_tol must be a number"),
    api("require_strong-string", lambda tp: sim(require_strong="no"), r"require_strong must be true or false, got 'no'"),
    api("coulomb-level-string", lambda tp: Coulomb("1.0"), r"Coulomb: level must be a number, got '1\.0'"),
    api("coulomb-level-complex", lambda tp: Coulomb(1 + 0j), r"Coulomb: level must be a number, got \(1\+0j\)"),
    api("normalcone-hi-bool", lambda tp: NormalCone(-1.0, True), r"NormalCone: hi must be a number, got True"),
    api("stribeck-mu_s-complex", lambda tp: Stribeck(1j, 0.5, 0.1), r"mu_s must be a number, got 1j"),
    api("density-complex", lambda tp: M(density=1 + 0j), r"density must be a number"),
    api("density-profile-complex", lambda tp: M(density=lambda xi: (1 + 1j) * np.ones_like(xi)),
        r"density\(ξ\) must be an array of real numbers, got complex values"),
    api("initial_velocity-profile-complex", lambda tp: M(initial_velocity=lambda xi: 1j * xi),
        r"initial_velocity\(ξ\) must be an array of real numbers, got complex"),
    api("yref-complex", lambda tp: ctrl(yref=5 + 1j), r"yref must be a finite number, got \(5\+1j\)"),
    api("yref-callable-complex", lambda tp: loop(controller=ctrl(yref=lambda t: (5 + 1j) * np.ones_like(t))),
        r"yref.*must be an array of real numbers, got complex"),
    api("linear-matrix-complex", lambda tp: __import__("monotone").Linear(2, np.eye(2) * (1 + 1j)),
        r"M must be an array of real numbers, got complex values"),
    api("space-weights-object", lambda tp: __import__("monotone").Space(np.array([1.0, "a"], object)),
        r"Space: weights must be an array of real numbers, got object"),
    api("lam-string", lambda tp: Coulomb(1.0).resolvent(1.0, "1"), r"lam must be a positive number, got '1'"),
    api("toml-huge-integer", load(set_("model.density", 10 ** 400)),
        r"model\.density must be a number within the double range.*401 digits"),
    api("toml-preset-module-attribute", load_text('[preset]\nname = "np"\n'),
        r"preset\.name = 'np' is not one of paper, field_scale"),
    api("toml-preset-constant", load_text('[preset]\nname = "FIELD_SCALE"\n'),
        r"preset\.name = 'FIELD_SCALE' is not one of"),
    api("toml-preset-wrong-parameter", load_text('[preset]\nname = "field_scale"\nlength = 2.0\n'),
        r"preset\.length does not apply to preset 'field_scale'"),
    api("toml-title-bad-mathtext", load(set_("title", "$\\frac{1$")), r"title must be valid matplotlib mathtext"),
    api("toml-binary-file", lambda tp: (tp / "b.toml").write_bytes(bytes(range(128, 256)) * 8) and
        load_config(str(tp / "b.toml")), r"config file .*b\.toml is not UTF-8 text"),
    api("toml-directory", lambda tp: load_config(str(tp)), r"config file .* is a directory"),
    api("toml-huge-file", lambda tp: _huge_file(tp) and load_config(str(tp / "h.toml")),
        r"config file .*h\.toml is larger than 16 MB"),
    # -- resources before allocation --------------------------------------------------------------
    api("cells-beyond-memory", lambda tp: sim(cells=10 ** 8), r"cells: the run \(cells = 1e\+08.*needs about .* of "
        r"memory, more than the .* available"),
    api("cells-beyond-stated-limit", lambda tp: _with_env("DRILL_MAX_MEMORY", "10M", lambda: sim(cells=20000)),
        r"cells: the run .*needs about 4.* MB of memory, more than the 10\.5 MB available"),
    api("work-beyond-limit", lambda tp: _with_env("DRILL_MAX_WORK", "1000", lambda: sim(cells=200)),
        r"cells: the run .*needs about 2e\+03 cell-steps of work, more than the limit 1e\+03"),
    api("closed-loop-cells-beyond-memory", lambda tp: loop(cells=10 ** 8),
        r"cells: the run \(cells = 1e\+08.*of memory"),
    api("npz-header-lies", lambda tp: drill.SimulationResult.load_npz(_bomb(tp, lie=True)),
        r"is not a result \.npz \(member 't\.npy'\): its header claims 8000000000 bytes"),
    api("npz-shape-mismatch", lambda tp: drill.SimulationResult.load_npz(_bomb(tp, lie=False)),
        r"is not a result \.npz: y has shape \(1000000,\), t has \(3,\)"),
    api("npz-not-a-zip", lambda tp: (tp / "x.npz").write_bytes(b"hello") and
        drill.SimulationResult.load_npz(str(tp / "x.npz")), r"x\.npz is not a result \.npz: BadZipFile"),
    cli("cli-converge-quick-levels-50", lambda tp: ["converge", cli_cfg(set_("convergence", {"quick_levels": 50}))(tp),
                                                    "--quick", "--out", str(tp / "o"), "--no-progress"],
        r"convergence\.quick_levels: the finest level of the study \(50 levels.*more than the .* available"),
    cli("cli-converge-levels-million", lambda tp: ["converge", cli_cfg(set_("convergence", {"levels": 10 ** 6}))(tp),
                                                   "--out", str(tp / "o"), "--no-progress"],
        r"convergence\.levels = 1000000 with ratio 2: .*must be smaller"),
    cli("cli-cells-1e8", lambda tp: ["simulate", cli_cfg(set_("numerics.cells", 10 ** 8))(tp), "--out", str(tp / "o"),
                                     "--no-plots"], r"cells: the run \(cells = 1e\+08"),
    # -- CLI inputs that ended in a traceback -----------------------------------------------------
    cli("cli-toml-huge-integer", lambda tp: ["simulate", toml_file(tp, TINY_TOML.replace("T = 0.1", "T = 1" + "0" * 400)),
                                             "--out", str(tp / "o")],
        r"numerics\.T must be a number within the double range"),
    cli("cli-preset-attribute", lambda tp: ["simulate", toml_file(tp, '[preset]\nname = "math"\n'), "--out",
                                            str(tp / "o")], r"preset\.name = 'math' is not one of paper, field_scale"),
    cli("cli-set-index-out-of-range", lambda tp: ["sweep", cli_cfg()(tp), "--set", "model.sections.5.length=1,2",
                                                  "--out", str(tp / "o"), "--workers", "1", "--no-progress"],
        r"--set model\.sections\.5\.length: .*not a table"),
    cli("cli-set-into-a-number", lambda tp: ["sweep", cli_cfg()(tp), "--set", "model.density.x=1,2", "--out",
                                             str(tp / "o"), "--workers", "1", "--no-progress"],
        r"--set model\.density\.x: \[model\.density\] is not a table"),
    cli("cli-binary-config", lambda tp: ["simulate", _binary(tp), "--out", str(tp / "o")],
        r"config file .*b\.toml is not UTF-8 text"),
    cli("cli-dask-unreachable", lambda tp: _dask_fast_timeout() and [
        "sweep", cli_cfg()(tp), "--set", "model.density=1,2", "--out", str(tp / "o"), "--dask", "tcp://127.0.0.1:9",
        "--no-progress"], r"dask: cannot connect to the scheduler at 'tcp://127\.0\.0\.1:9' within 2 s"),
    cli("cli-title-bad-mathtext", lambda tp: ["simulate", cli_cfg(set_("title", "$x^$"))(tp), "--out",
                                              str(tp / "o")], r"title must be valid matplotlib mathtext"),
]


def _dask_fast_timeout() -> bool:
    pytest.importorskip("dask.distributed")
    _SAVED["DASK_CONNECT_S"] = drill.studies.sweep.DASK_CONNECT_S
    drill.studies.sweep.DASK_CONNECT_S = 2   # restored by the fixture after the case
    return True


_SAVED: dict = {}


@pytest.fixture(autouse=True)
def _restore_module_settings():
    yield
    if "DASK_CONNECT_S" in _SAVED:
        drill.studies.sweep.DASK_CONNECT_S = _SAVED.pop("DASK_CONNECT_S")


def _huge_file(tp) -> bool:
    with open(tp / "h.toml", "wb") as fh:
        fh.truncate(17 * 2 ** 20)   # sparse: 17 MB of zeros without writing them
    return True


def _binary(tp) -> str:
    (tp / "b.toml").write_bytes(bytes(range(128, 256)) * 8)
    return str(tp / "b.toml")


def _with_env(name, value, thunk):
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        return thunk()
    finally:
        if old is None:
            del os.environ[name]
        else:
            os.environ[name] = old


def _bomb(tp, lie: bool) -> str:
    """A crafted .npz: a header claiming 8 GB over 16 MB of data (lie), or a consistent 8 MB
    member 'y' beside a 3-sample 't' (caught by the shape check before any array is read)."""
    import zipfile

    from numpy.lib import format as npformat

    path = str(tp / "bomb.npz")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        if lie:
            with z.open("t.npy", "w", force_zip64=True) as fh:
                npformat.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 9,)})
                fh.write(bytes(2 ** 24))
        else:
            with z.open("t.npy", "w") as fh:
                npformat.write_array(fh, np.zeros(3))
            with z.open("y.npy", "w") as fh:
                npformat.write_array(fh, np.zeros(10 ** 6))
    return path

assert len({c.id for c in CASES}) == len(CASES), "duplicate ids"


# ----------------------------------------------------------------------------------------------
# the runner
# ----------------------------------------------------------------------------------------------


def innermost_frame(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    return frames[-1].filename if frames else ""


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_rejected_with_a_named_condition(case, tmp_path, capsys, recwarn):
    with time_limit(TIMEOUT_S):
        if case.exc is None:
            argv = case.thunk(tmp_path)
            try:
                rc = main(argv)
            except SystemExit as e:  # argparse usage errors
                rc = e.code
            err = capsys.readouterr().err
            assert rc == 2, (rc, err)
            assert re.search(case.match, err), err
            assert "Traceback" not in err
            return
        with pytest.raises(Exception) as info:
            case.thunk(tmp_path)
    exc = info.value
    assert isinstance(exc, case.exc), f"{type(exc).__name__}: {exc}"
    msg = str(exc)
    assert re.search(case.match, msg), msg
    where = innermost_frame(exc)
    assert where.startswith(PKG_DIRS), f"raised from {where}, not from toolkit code: {msg}"


def test_catalogue_size():
    """The issue asks for at least 40 distinct bad inputs."""
    n_api = sum(c.exc is not None for c in CASES)
    n_cli = sum(c.exc is None for c in CASES)
    assert len(CASES) >= 40 and n_cli >= 10 and n_api >= 40, (n_api, n_cli)


# ----------------------------------------------------------------------------------------------
# the new checks accept what they should (so they cannot reject everything)
# ----------------------------------------------------------------------------------------------
def test_require_strong_accepts_compatible_data():
    r = sim(M(initial_strain=-1.0), torque=-1.0, require_strong=True)  # G τ0(0) = −1 = u(0), v0(ℓ) = y(0)
    assert r.params["strong_compatible"] and np.all(np.isfinite(r.y))
    r = sim(torque=drill.studies.config.Torque("smooth_ramp", value=-1.0, ramp_time=0.05), require_strong=True)
    assert r.params["strong_compatible"]


def test_exact_delays_accepted_when_dt_divides_omega():
    r = loop(controller=ctrl(delays="exact"), dt=0.01, T=0.3)  # ω = 1 = 100 dt
    assert r.params["exact_delay"] and np.all(np.abs(r.e) < 1)


def test_check_step_accepts_the_paper_and_field_scale_grids():
    for model, _, cfg in (drill.presets.paper(1.0), drill.presets.paper(10.0), drill.presets.field_scale()):
        model.check_step(cfg["dt"], cfg["cells"])
    M().check_step(1.0, 3200)  # (c dt/Δξ)² = 1e7: stiff but well inside 1e12
