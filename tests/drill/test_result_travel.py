"""Results that travel (issue 28): to_pandas, to_xarray / netCDF, the stick-slip metrics on the result,
plot() through drill.plotting, the versions and py.typed."""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import drill
import monotone
from drill.friction import Coulomb
from drill.result import SimulationResult
from drill.studies.metrics import stickslip_metrics

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def open_loop():
    m = drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                          bit_friction=Coulomb(level=0.5, viscous=0.1))
    # the README's example, coarser: the bit sticks at the start (|u| < the Coulomb level), then slides
    return drill.simulate(m, torque=lambda t: -min(t, 1.0), T=4.0, dt=1e-2, cells=40, store_fields=10)


@pytest.fixture(scope="module")
def closed_loop():
    m, ctrl, cfg = drill.presets.paper(length=1.0)
    cfg = dict(cfg, T=1.0)
    with pytest.warns(UserWarning, match="Theorem 4.1"):
        return drill.simulate(m, controller=ctrl, **cfg)


def test_to_pandas_holds_the_series(open_loop):
    df = open_loop.to_pandas()
    assert df.index.name == "t" and np.array_equal(df.index.values, open_loop.t)
    for name in ("y", "z", "u"):
        assert np.array_equal(df[name].values, getattr(open_loop, name))


def test_to_pandas_without_pandas_names_the_cure(open_loop, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)     # import pandas raises ImportError
    with pytest.raises(ImportError, match=r"needs pandas.*pip install"):
        open_loop.to_pandas()


def test_pandas_is_a_core_dependency():
    """The README's first command installs the core dependencies only, and its example calls
    to_pandas(): pandas is one of them."""
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(d.split(">")[0].split("=")[0].strip() == "pandas" for d in deps), deps


def test_to_xarray_has_coordinates_and_parameters(open_loop):
    xr = pytest.importorskip("xarray")
    ds = open_loop.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert np.array_equal(ds["t"].values, open_loop.t)
    assert ds["y"].dims == ("t",) and np.array_equal(ds["y"].values, open_loop.y)
    f = open_loop.fields
    assert ds["velocity"].dims == ("t_field", "xi_nodes") and ds["tau"].dims == ("t_field", "xi_cells")
    assert np.array_equal(ds["xi_nodes"].values, f["xi_nodes"]) and np.array_equal(ds["t_field"].values, f["times"])
    # ξ runs over [0, ℓ]; the velocity at ξ = ℓ is the bit's y at the stored times
    assert ds["xi_nodes"].values[0] == 0.0 and ds["xi_nodes"].values[-1] == pytest.approx(1.0)
    idx = np.searchsorted(open_loop.t, f["times"])
    np.testing.assert_allclose(ds["velocity"].values[:, -1], open_loop.y[idx], rtol=0, atol=1e-12)
    assert ds.attrs["cells"] == 40 and ds.attrs["dt"] == open_loop.params["dt"]
    assert ds.attrs["stick_tol"] == open_loop.stick_tol


def test_netcdf_round_trip(open_loop, closed_loop, tmp_path):
    pytest.importorskip("xarray")
    for k, r in enumerate((open_loop, closed_loop)):
        path = tmp_path / f"r{k}.nc"
        r.to_netcdf(path)
        back = SimulationResult.from_netcdf(path)
        for name in ("t", "y", "z", "u", "e", "w", "psi", "v", "I"):
            a, b = getattr(r, name), getattr(back, name)
            assert (a is None) == (b is None), name
            if a is not None:
                assert np.array_equal(a, b), name
        assert back.sticking_intervals == r.sticking_intervals
        assert back.params == r.params
        if r.fields is not None:
            for key in r.fields:
                assert np.array_equal(back.fields[key], r.fields[key]), key
        assert (back.energy is None) == (r.energy is None)
        if r.energy is not None:
            np.testing.assert_array_equal(back.energy.residual(), r.energy.residual())


def test_to_xarray_without_xarray_names_the_extra(open_loop, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match=r"'xarray' extra"):
        open_loop.to_xarray()


def test_metrics_agree_with_the_sticking_intervals(open_loop):
    """result.metrics() is drill.studies.metrics.stickslip_metrics on the result's record, and its
    stuck fraction counts the same samples as the result's sticking intervals."""
    met = open_loop.metrics()
    np.testing.assert_equal(met.as_dict(), stickslip_metrics(open_loop.t, open_loop.y, open_loop.z, open_loop.u,
                                                             stick_tol=open_loop.stick_tol).as_dict())
    t = open_loop.t
    stuck = sum(int(np.sum((t >= a) & (t <= b))) for a, b in open_loop.sticking_intervals)
    assert 0 < met.stuck_fraction == pytest.approx(stuck / t.size)
    assert met.regime == "stick-slip"
    late = open_loop.metrics(t_from=2.0)
    assert late.stuck_fraction == 0.0 and late.regime in ("steady", "oscillating")


def test_plot_draws_the_result(open_loop, closed_loop):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    fig = open_loop.plot()
    assert isinstance(fig, Figure)
    ydata = [ln.get_ydata() for ln in fig.axes[0].get_lines()]
    assert any(np.array_equal(d, open_loop.y) for d in ydata)
    for kind in ("energy", "field"):
        assert isinstance(open_loop.plot(kind), Figure)
    assert isinstance(open_loop.plot("field", which="tau"), Figure)
    fig2 = closed_loop.plot()
    assert any(np.array_equal(ln.get_ydata(), closed_loop.w) for ln in fig2.axes[0].get_lines())
    assert isinstance(closed_loop.plot("funnel"), Figure)
    with pytest.raises(ValueError, match="kind must be one of"):
        open_loop.plot("bode")
    plt.close("all")


def test_computing_does_not_import_matplotlib():
    code = ("import sys, drill; from drill.friction import Coulomb\n"
            "m = drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0, "
            "bit_friction=Coulomb(level=0.5))\n"
            "r = drill.simulate(m, torque=-1.0, T=0.1, dt=1e-2, cells=10); r.metrics(); r.to_pandas()\n"
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_versions_are_the_distribution_version():
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert drill.__version__ == monotone.__version__ == version
    out = subprocess.run([sys.executable, "-m", "drill.cli", "--version"], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == f"drill {version}"


def test_py_typed_ships_in_both_packages():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    for pkg in ("monotone", "drill"):
        assert (ROOT / pkg / "py.typed").is_file()
        assert "py.typed" in data[pkg]
