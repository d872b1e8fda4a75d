"""The Well B field case (Aarsnes & Shor 2018): the preset and the TOML file agree, the f_rat = 1 start-up's
steady motor torque is τ_m (eq. 27) within 2 % and obeys the discrete momentum balance exactly, the
command writes its outputs and exits non-zero on a failed run."""
import json
import math
import os
import sys

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from drill import presets
from drill.numerics.grid import StaggeredGrid
from drill.studies import fieldcase as fc
from drill.studies import fieldcase_io as fio

CONFIG = os.path.join(os.path.dirname(__file__), "..", "..", "experiments", "configs", "well_b.toml")


def _config(**field):
    with open(CONFIG, "rb") as fh:
        d = tomllib.load(fh)
    d["field"].update(field)
    return d


@pytest.mark.parametrize("collars", ["averaged", "pieces"])
def test_toml_and_preset_agree(collars):
    d = _config()
    d["wellbore"]["collars"] = collars
    a, b = fio.parse_fieldcase(d), fc.well_b_case(collars=collars)
    assert [(t.length, t.polar_moment, t.area, t.shear_modulus) for t in a.wellbore.tubulars] == \
        [(t.length, t.polar_moment, t.area, t.shear_modulus) for t in b.wellbore.tubulars]
    assert sum(t.length for t in a.wellbore.tubulars) == pytest.approx(2500.0, abs=1e-9)
    assert a.analytics().to_dict() == b.analytics().to_dict()
    assert (a.kp, a.ki, a.top_inertia, a.rpm, a.filter_time, a.law) == (38e3, 100e3, 2900.0, 40.0, 1.0, "stribeck")


@pytest.mark.parametrize("kw", [dict(), dict(collars="pieces", f_rat=1.0), dict(law="linear", v_scale=0.3)])
def test_the_well_b_preset_is_the_field_case_model_and_loop(kw):
    """drill.presets.well_b (model layer: wellbore + PI, no study) and the study's well_b_case build the
    same string and the same top-drive loop: one set of Well B facts, two front doors."""
    from drill import presets

    model, ctrl, cfg = presets.well_b(**kw)
    case = fc.well_b_case(**kw)
    other, octrl = case.model(), case.controller()
    xi = np.linspace(0.0, other.length, 41)
    assert model.length == other.length and model.top_inertia == other.top_inertia == 2900.0
    assert np.array_equal(model.density(xi), other.density(xi))
    assert np.array_equal(model.shear_modulus(xi), other.shear_modulus(xi))
    assert [repr(f) for f in model.distributed_friction_laws(xi)] == [repr(f) for f in other.distributed_friction_laws(xi)]
    t = np.linspace(0.0, 5.0, 11)
    assert (ctrl.kp, ctrl.ki) == (octrl.kp, octrl.ki) and np.array_equal(ctrl._target(t), octrl._target(t))
    assert cfg == dict(T=case.T, dt=case.dt, cells=None, solver=case.solver)
    with pytest.raises(AttributeError, match="drill.studies.fieldcase.well_b_case"):
        presets.well_b_case  # noqa: B018 - the old path names the new one


def test_well_b_analytics():
    """The paper's collar averaging: J̄ = Σ lᵢ J_pᵢ / Σ lᵢ (physical J_p, no extra π); τ_m by hand from the
    soft-string side force on the vertical, build and slant parts; band [τ_m(2 f_rat − 1), τ_m]."""
    case = fc.well_b_case()
    wb = case.wellbore
    pipe, col = wb.tubulars
    pcs = presets.WELL_B["collar_pieces"]
    J = sum(l * math.pi * (o ** 4 - i ** 4) / 32 for l, o, i in pcs) / sum(l for l, _, _ in pcs)
    assert col.polar_moment == pytest.approx(J, rel=1e-14) and col.length == 230.0
    g, s60 = 9.81, math.sin(math.pi / 3)
    f = lambda t: 0.3 * t.outer_radius * t.area * 7850 * g  # noqa: E731 - μ r w per unit sin θ
    build = 1100.0 * (1 - math.cos(math.pi / 3)) / (math.pi / 3)       # ∫ sin θ over the build
    tau_m = f(pipe) * (build + (2270 - 1600) * s60) + f(col) * 230 * s60
    a = case.analytics()
    assert a.tau_m == pytest.approx(tau_m, rel=1e-12)
    assert (a.band_low, a.band_high) == (pytest.approx(tau_m * 0.3, rel=1e-12), pytest.approx(tau_m, rel=1e-12))
    print(f"Well B analytics: τ_m = {a.tau_m:.1f} N m, band [{a.band_low:.1f}, {a.band_high:.1f}] N m, Δφ(0) = "
          f"{a.twist_change:.3f} rad, t_bu = {a.build_up_time:.3f} s, t_fp = {a.fundamental_period:.3f} s "
          f"(4 × travel {a.four_travel_times:.3f} s), period ≈ {a.period:.3f} s")


def test_startup_without_drop_gives_the_break_off_torque():
    """f_rat = 1 (Coulomb at the static level along the string): after break-off every node slides, so over
    the window [10, 30] s the motor torque's mean is Σ_j F_c(ξ_j) Δ_j + ΔP/Δt (P the discrete angular
    momentum, the rotor included; implicit Euler keeps it exactly), and that is τ_m within 2 % (PDE plant,
    50 cells, dt = 0.01 s: the grid's quadrature of τ_m and the remaining torsional oscillation)."""
    case = fc.well_b_case(f_rat=1.0, cells=50, dt=0.01, T=30.0, solver="pde")
    r = fc.run_fieldcase(case, window=(10.0, 30.0), snapshot_every=0.05)
    assert not r.failed and r.plant == "PDEPlant"
    a, m = r.analytics, r.measures
    g = StaggeredGrid(case.model(), 50)
    win = (r.snap_t >= 10.0 - 1e-9) & (r.snap_t <= 30.0 + 1e-9)
    assert r.speed_profiles[win].min() > 0.0          # every node slides: friction = its level exactly
    disc = sum(law.level * d for law, d in zip(g.fd_laws, g.dual))
    mass = g.rho_n * g.dual
    P = r.speed_profiles[:, :-1] @ mass + g.J / g.Gamma * r.speed_profiles[:, -1]
    (i0, i1) = np.flatnonzero(win)[[0, -1]]
    k0, k1 = (int(np.argmin(np.abs(r.t - r.snap_t[i]))) for i in (i0, i1))
    h = r.t[1] - r.t[0]
    lhs = h * np.sum(r.motor_torque[k0 + 1:k1 + 1])
    rhs = P[i1] - P[i0] + h * (k1 - k0) * disc
    assert lhs == pytest.approx(rhs, rel=1e-9)
    print(f"f_rat = 1, PDE plant 50 cells, dt 0.01: mean motor torque {m.torque_mean:.1f} N m = "
          f"{m.torque_mean / a.tau_m:.4f} τ_m (grid quadrature Σ F_c Δ = {disc / a.tau_m:.4f} τ_m), "
          f"oscillating in [{m.torque_min:.0f}, {m.torque_max:.0f}] N m")
    assert m.torque_mean == pytest.approx(a.tau_m, rel=0.02)
    assert m.stuck_fraction == 0.0 and m.onsets.size == 0 and m.onset_period is None


def test_startup_without_drop_layered_plant():
    """The same on the layered plant (the default; exact transport, rotor, 89 cells at dt = 0.01 s): the mean
    motor torque over [10, 30] s is τ_m within 2 %, and the transmitted torque at the top of the string
    differs from the motor torque by the rotor's J_t z' only (its mean over the window: J_t Δz/Δt)."""
    case = fc.well_b_case(f_rat=1.0, dt=0.01, T=30.0)
    r = fc.run_fieldcase(case, window=(10.0, 30.0))
    assert not r.failed and r.plant == "LayeredPlant"
    m, a = r.measures, r.analytics
    print(f"f_rat = 1, layered plant {r.cells} cells, dt 0.01: mean motor torque {m.torque_mean / a.tau_m:.4f} τ_m, "
          f"in [{m.torque_min:.0f}, {m.torque_max:.0f}] N m")
    assert m.torque_mean == pytest.approx(a.tau_m, rel=0.02)
    k = np.searchsorted(r.t, r.snap_t)
    rotor = r.motor_torque[k] - r.torque_profiles[:, 0]              # J_t z'(t_k), implicit Euler
    zdot = (r.top_speed[k] - r.top_speed[k - 1]) / (r.t[1] - r.t[0])
    np.testing.assert_allclose(rotor[1:], case.top_inertia * zdot[1:], rtol=1e-9, atol=1e-6 * a.tau_m)


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["pde", "layered"])
def test_startup_without_drop_fine_grid(solver):
    """The same at 250 cells (10 m) / 224 layered cells, dt = 4 ms over 40 s."""
    r = fc.run_fieldcase(fc.well_b_case(f_rat=1.0, solver=solver), T=40.0, window=(20.0, 40.0))
    assert not r.failed
    print(f"f_rat = 1, {r.plant} {r.cells} cells: mean {r.measures.torque_mean / r.analytics.tau_m:.4f} τ_m")
    assert r.measures.torque_mean == pytest.approx(r.analytics.tau_m, rel=0.02)


def test_well_b_sticks_and_slips():
    """f_rat = 0.65 with the Stribeck drop (v_s = 0.5 rad/s) along the string, layered plant, dt = 0.01 s: the
    bit sticks and slips (a stuck share and slip onsets every period in the window [30, 60] s), the motor
    torque's band lies inside Aarsnes & Shor's [τ_m(2 f_rat − 1), τ_m] widened by 15 %, and the band, the
    period and the stuck fraction are printed beside the estimates (measured on this machine: band
    [6560, 18921] N m against [5859, 19531], period 6.03 s against t_bu + t_fp = 9.79 s, stuck 0.40).  The
    layered plant's compiled loop runs it in about a second of CPU."""
    case = fc.well_b_case(dt=0.01, T=60.0)
    r = fc.run_fieldcase(case, window=(30.0, 60.0))
    assert not r.failed, r.reason
    m, a = r.measures, r.analytics
    print(f"{r.plant} {r.cells} cells, dt {case.dt}: band [{m.torque_min:.0f}, {m.torque_max:.0f}] N m against "
          f"[{a.band_low:.0f}, {a.band_high:.0f}]; period {m.period:.3f} s (onsets {m.onset_period}) against "
          f"{a.period:.2f} s (t_bu {a.build_up_time:.2f} + t_fp {a.fundamental_period:.2f}); stuck fraction "
          f"{m.stuck_fraction:.3f}")
    assert 0.1 < m.stuck_fraction < 0.9 and m.onsets.size >= 4
    assert m.period == pytest.approx(m.onset_period, rel=0.05)
    assert 0.85 * a.band_low < m.torque_min and m.torque_max < 1.15 * a.band_high
    assert m.torque_max - m.torque_min > 0.5 * (a.band_high - a.band_low)


def _write_config(tmp_path, **field):
    import tomli_w

    d = _config(**field)
    p = tmp_path / "case.toml"
    p.write_text(tomli_w.dumps(d))
    return str(p)


def test_command_writes_its_outputs(tmp_path):
    from drill.cli import main

    cfg = _write_config(tmp_path, f_rat=1.0, law="coulomb")
    out = tmp_path / "out"
    rc = main(["fieldcase", cfg, "--out", str(out), "--quick", "--T", "12"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    from drill.numerics.layered import layering

    assert s["status"] == "ok" and s["plant"] == "LayeredPlant" and s["dt"] == fio.QUICK["dt"]
    assert s["cells"] == int(layering(fc.well_b_case(f_rat=1.0).model(), fio.QUICK["dt"])["cells"].sum())
    assert s["analytics"]["tau_m"] == pytest.approx(fc.well_b_case(f_rat=1.0).analytics().tau_m)
    for f in ("timeseries.csv", "profiles.npz", "startup.png", "profiles.png"):
        assert (out / f).stat().st_size > 0
    with np.load(out / "profiles.npz") as z:
        assert z["torque"].shape == z["speed"].shape == (z["t"].size, z["xi_speed"].size)
        np.testing.assert_allclose(z["xi_speed"][[0, -1]], [0.0, 2500.0])


def test_command_exits_nonzero_on_a_failed_run(tmp_path, monkeypatch, capsys):
    """A run beyond the divergence bound is reported failed (summary status, stderr) with exit status 1."""
    from drill.cli import main

    monkeypatch.setattr(fc, "DIVERGED_TORQUE", 1e-3)
    cfg = _write_config(tmp_path, f_rat=1.0, law="coulomb")
    out = tmp_path / "out"
    rc = main(["fieldcase", cfg, "--out", str(out), "--quick", "--T", "2"])
    assert rc == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and "diverged" in s["reason"]
    assert "the run failed" in capsys.readouterr().err


def test_stribeck_law_along_the_string_is_accepted():
    """f_rat < 1: the Stribeck drop is a non-monotone law along the string (defect γ = (1 − f_rat)F_c/v_s > 0),
    which the model takes (issue 24 item 1) with its γ; a dt beyond the PDE plant's step condition
    dt·γ(ξ) < ρ(ξ) is refused naming dt."""
    from drill.model.friction import Stribeck

    case = fc.well_b_case()
    law = case.wellbore.distributed_friction("stribeck")(2000.0)
    assert isinstance(law, Stribeck) and law.gamma == pytest.approx(0.35 * law.mu_s / 0.5, rel=1e-12)
    case.model()
    with pytest.raises(ValueError, match="dt"):
        fc.run_fieldcase(case, solver="pde", cells=50, dt=0.2, T=0.4)


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["field"].update(mu_static=-1.0), "field.mu_static"),
    (lambda d: d["field"].update(f_rt=0.5), "f_rt"),
    (lambda d: d["wellbore"].update(collars="split"), "wellbore.collars"),
    (lambda d: d["wellbore"]["sections"][1]["pieces"][0].update(outer_diameter=0.0), "pieces\\[0\\].outer_diameter"),
    (lambda d: d["wellbore"]["sections"][0].update(length=3000.0), "longer than the survey"),
    (lambda d: d.update(title="$\\frac{1$"), "title"),           # refused before any run, as for every config
])
def test_bad_config(edit, match):
    d = _config()
    edit(d)
    with pytest.raises(ValueError, match=match):
        fio.parse_fieldcase(d)
