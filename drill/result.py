"""Simulation results: plain objects holding arrays (no plotting, no solving here).

:class:`SimulationResult` is what :func:`drill.simulate` (Thm 3.4, generalised solutions
computed by the implicit scheme (2.2)) and the closed loop (4.3) return.  It carries

* the time series ``t, y, z, u`` (bit velocity y = φ_t(ℓ,t), top velocity z = φ_t(0,t),
  top torque u = G φ_ξ(0,t), paper (1.1)), all 1-D arrays of equal length;
* in closed loop the controller signals ``e, w, psi, v, I`` of (FC) (None in open loop);
* optionally ``fields``: the strain τ and the nodal velocity on the grid at chosen times;
* ``energy``: an :class:`EnergyBalance` (stored energy ½‖x‖² in the norm (3.3), energy
  supplied at the top, dissipated by friction, numerical dissipation of the scheme);
* ``sticking_intervals`` of the bit (|y| <= ``stick_tol``);
* ``params``: the model parameters and the numerical settings (T, dt, cells, scheme, solver,
  wall time ``wall_s``).

Results travel (issue 28): :meth:`SimulationResult.to_pandas` (the time series as a DataFrame),
:meth:`~SimulationResult.to_xarray` (an ``xarray.Dataset`` with coordinates t and, for the fields,
ξ; the parameters as attributes; the ``xarray`` extra) and :meth:`~SimulationResult.to_netcdf` /
:meth:`~SimulationResult.from_netcdf`, :meth:`~SimulationResult.save_npz` /
:meth:`~SimulationResult.load_npz`, the stick-slip metrics of :mod:`drill.metrics`
(:meth:`~SimulationResult.metrics`), and :meth:`~SimulationResult.plot`, which draws with
:mod:`drill.plotting` (matplotlib imported only then: computing never imports it).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["EnergyBalance", "SimulationResult", "sticking_intervals", "SUMMARY_KEYS"]


@dataclass
class EnergyBalance:
    """Cumulative discrete energy balance, arrays of the same length as ``t``.

    ``stored[k]`` = ½‖x_k‖²_X (norm (3.3) of the discrete state); ``supplied[k]`` = Σ_{i<=k} of
    the energy put in at the top, −h u z per step; ``dissipated_friction[k]`` = Σ h⟨x_i, f_i⟩
    with f_i ∈ B(x_i) the friction torques selected by the implicit step;
    ``numerical_dissipation[k]`` = the remainder, so that
    ``stored[k] − stored[0] = supplied[k] − dissipated_friction[k] − numerical_dissipation[k]``
    holds by construction.  For implicit Euler the remainder is Σ ½‖x_i − x_{i−1}‖² ≥ 0.
    """

    stored: np.ndarray
    supplied: np.ndarray
    dissipated_friction: np.ndarray
    numerical_dissipation: np.ndarray

    def residual(self) -> np.ndarray:
        """stored − stored[0] − supplied + dissipated_friction + numerical_dissipation (≈ 0)."""
        return (self.stored - self.stored[0] - self.supplied + self.dissipated_friction
                + self.numerical_dissipation)


def sticking_intervals(t: np.ndarray, y: np.ndarray, stick_tol: float) -> list[tuple[float, float]]:
    """Maximal runs of consecutive samples with |y| <= stick_tol, as (t_start, t_end) pairs."""
    t = np.asarray(t, float)
    stuck = np.abs(np.asarray(y, float)) <= stick_tol
    if not stuck.any():
        return []
    d = np.diff(np.concatenate([[0], stuck.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


_SERIES = ("t", "y", "z", "u")
_CLOSED = ("e", "w", "psi", "v", "I")
_ENERGY = ("stored", "supplied", "dissipated_friction", "numerical_dissipation")
_SUMMARY_PARAMS = ("wall_s", "scheme", "solver", "dt", "cells")

SUMMARY_KEYS: tuple[str, ...] = (
    "T", "steps", "y_final", "z_final", "u_final", "y_max", "y_min", "n_sticking_intervals", "stick_time",
    *(f"energy_{n}" for n in _ENERGY), "energy_balance_residual", "max_abs_e", *_SUMMARY_PARAMS)
"""Every key :meth:`SimulationResult.summary` may return, in its order (the energy terms only in
open loop, ``max_abs_e`` only in closed loop, the plant's parameters where the plant has them): the
result schema of a run, known without running it (a sweep's result columns,
:data:`drill.studies.config_runs.CASE_COLUMNS`)."""


@dataclass
class SimulationResult:
    """Time series, energy balance, sticking intervals and parameters of one simulation."""

    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    u: np.ndarray
    e: np.ndarray | None = None
    w: np.ndarray | None = None
    psi: np.ndarray | None = None
    v: np.ndarray | None = None
    I: np.ndarray | None = None
    fields: dict[str, np.ndarray] | None = None
    energy: EnergyBalance | None = None
    sticking_intervals: list[tuple[float, float]] = field(default_factory=list)
    stick_tol: float = 1e-12
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        for name in _SERIES + _CLOSED:
            a = getattr(self, name)
            if a is not None:
                setattr(self, name, np.asarray(a, dtype=float))
        n = self.t.size
        for name in _SERIES + _CLOSED:
            a = getattr(self, name)
            if a is not None and (a.ndim != 1 or a.size != n):
                raise ValueError(f"SimulationResult: {name} must be a 1-D array of length len(t)={n}, "
                                 f"got shape {a.shape}")
        if self.energy is not None:
            for name in _ENERGY:
                a = getattr(self.energy, name)
                if np.asarray(a).shape != (n,):
                    raise ValueError(f"SimulationResult: energy.{name} must have length len(t)={n}")

    @property
    def closed_loop(self) -> bool:
        """True for a closed-loop result (the controller signals e, w, psi, v, I are set)."""
        return self.e is not None

    # -- export ---------------------------------------------------------------------------------
    def to_pandas(self):
        """A pandas DataFrame of the time series (index t; columns y, z, u, closed-loop signals,
        energy terms).  pandas (a dependency of drillfunnel) is imported lazily."""
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("SimulationResult.to_pandas() needs pandas, a dependency of drillfunnel that is "
                              "missing here: python -m pip install pandas (or reinstall: python -m pip install "
                              f"-e .) ({exc})") from exc

        cols: dict[str, np.ndarray] = {}
        for name in _SERIES[1:] + _CLOSED:
            a = getattr(self, name)
            if a is not None:
                cols[name] = a
        if self.energy is not None:
            for name in _ENERGY:
                cols[f"energy_{name}"] = np.asarray(getattr(self.energy, name))
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def to_xarray(self):
        """An ``xarray.Dataset`` of the result (needs the ``xarray`` extra:
        ``python -m pip install -e ".[xarray]"``).

        Coordinate ``t`` for the series y, z, u, the closed-loop signals e, w, psi, v, I and the
        energy terms ``energy_<name>``; with stored fields, coordinates ``t_field`` (the stored
        times), ``xi_nodes`` and ``xi_cells`` (ξ ∈ [0, ℓ]) for ``velocity`` (t_field, xi_nodes)
        and ``tau`` (t_field, xi_cells); ``sticking_intervals`` (interval, bound).  Attributes:
        every scalar parameter of ``params`` (booleans as the strings "True"/"False", which
        netCDF can store), ``params_json`` (all of them, JSON) and ``stick_tol``.
        :meth:`from_xarray` inverts it."""
        try:
            import xarray as xr
        except ImportError as exc:
            raise ImportError("SimulationResult.to_xarray() needs xarray, the 'xarray' extra of drillfunnel: "
                              "python -m pip install -e \".[xarray]\" (or python -m pip install xarray)") from exc
        data: dict[str, Any] = {}
        for name in _SERIES[1:] + _CLOSED:
            a = getattr(self, name)
            if a is not None:
                data[name] = ("t", a)
        if self.energy is not None:
            for name in _ENERGY:
                data[f"energy_{name}"] = ("t", np.asarray(getattr(self.energy, name), float))
        coords: dict[str, Any] = {"t": self.t}
        if self.fields is not None:
            f = self.fields
            coords.update(t_field=np.asarray(f["times"], float), xi_nodes=np.asarray(f["xi_nodes"], float),
                          xi_cells=np.asarray(f["xi_cells"], float))
            data["velocity"] = (("t_field", "xi_nodes"), np.asarray(f["velocity"], float))
            data["tau"] = (("t_field", "xi_cells"), np.asarray(f["tau"], float))
        data["sticking_intervals"] = (("interval", "bound"),
                                      np.asarray(self.sticking_intervals, float).reshape(-1, 2))
        attrs: dict[str, Any] = {}
        for k, v in self.params.items():
            if isinstance(v, (bool, np.bool_)):
                attrs[k] = str(bool(v))
            elif isinstance(v, (int, float, str, np.integer, np.floating)):
                attrs[k] = v
        attrs["params_json"] = json.dumps(self.params, default=_json_default)
        attrs["stick_tol"] = float(self.stick_tol)
        return xr.Dataset(data, coords=coords, attrs=attrs)

    @classmethod
    def from_xarray(cls, ds) -> "SimulationResult":
        """The result that :meth:`to_xarray` made ``ds`` from (parameters from ``params_json``)."""
        kw: dict[str, Any] = {"t": np.asarray(ds["t"].values, float)}
        for name in _SERIES[1:] + _CLOSED:
            if name in ds.data_vars:
                kw[name] = np.asarray(ds[name].values, float)
        if all(f"energy_{n}" in ds.data_vars for n in _ENERGY):
            kw["energy"] = EnergyBalance(**{n: np.asarray(ds[f"energy_{n}"].values, float) for n in _ENERGY})
        if "velocity" in ds.data_vars:
            kw["fields"] = {"times": ds["t_field"].values, "xi_nodes": ds["xi_nodes"].values,
                            "xi_cells": ds["xi_cells"].values, "velocity": ds["velocity"].values,
                            "tau": ds["tau"].values}
        if "sticking_intervals" in ds.data_vars:
            kw["sticking_intervals"] = [tuple(map(float, r)) for r in ds["sticking_intervals"].values]
        kw["stick_tol"] = float(ds.attrs.get("stick_tol", 1e-12))
        kw["params"] = json.loads(ds.attrs.get("params_json", "{}"))
        return cls(**kw)

    def to_netcdf(self, path) -> None:
        """Write :meth:`to_xarray` as a netCDF file (the ``xarray`` extra; the netCDF engine
        xarray picks: netCDF4/h5netcdf where installed, else scipy's netCDF3 writer, which
        drillfunnel depends on).  Read it back with :meth:`from_netcdf`."""
        self.to_xarray().to_netcdf(os.fspath(path))

    @classmethod
    def from_netcdf(cls, path) -> "SimulationResult":
        """Read a file written by :meth:`to_netcdf` (the ``xarray`` extra)."""
        try:
            import xarray as xr
        except ImportError as exc:
            raise ImportError("SimulationResult.from_netcdf() needs xarray, the 'xarray' extra of drillfunnel: "
                              "python -m pip install -e \".[xarray]\"") from exc
        with xr.open_dataset(os.fspath(path)) as ds:
            return cls.from_xarray(ds.load())

    # -- analysis and figures (delegating to their one home) -------------------------------------
    def metrics(self, *, t_from: float = 0.0, stick_tol: float | None = None, steady_tol: float = 0.05):
        """The stick-slip metrics of this run on the window t >= ``t_from``
        (:func:`drill.metrics.stickslip_metrics`, the one home of the metrics every study
        reports): regime, stuck fraction, severity (max − min)/mean of y, limit-cycle period, mean
        bit speed, peak and RMS top torque, energy supplied ∫ −u z dt.  ``stick_tol`` defaults
        to the result's own (the bit sticks where |y| <= stick_tol)."""
        from drill.metrics import stickslip_metrics

        return stickslip_metrics(self.t, self.y, self.z, self.u, t_from=t_from,
                                 stick_tol=self.stick_tol if stick_tol is None else stick_tol,
                                 steady_tol=steady_tol)

    def plot(self, kind: str | None = None, **kw):
        """A matplotlib Figure of this result, drawn by :mod:`drill.plotting.simulation` (nothing
        is computed here; matplotlib is imported only now):

        * ``"outputs"`` (the default in open loop): y, z and u against t, sticking shaded
          (:func:`~drill.plotting.simulation.plot_outputs`);
        * ``"closed_loop"`` (the default in closed loop): w inside ±ψ, e, and v, I, u
          (:func:`~drill.plotting.simulation.plot_closed_loop`);
        * ``"energy"``: the discrete energy balance (:func:`~drill.plotting.simulation.plot_energy`);
        * ``"field"``: the space-time plot of a stored field, ``which="velocity"`` or ``"tau"``
          (:func:`~drill.plotting.simulation.plot_field`; needs ``store_fields``);
        * ``"funnel"``: the paper's §5 overview of a funnel run (:func:`drill.plotting.funnel.paper_figure`).

        Keyword arguments go to that function (e.g. ``title``)."""
        from drill.plotting import funnel as _funnel, simulation as _sim

        kinds = {"outputs": _sim.plot_outputs, "closed_loop": _sim.plot_closed_loop, "energy": _sim.plot_energy,
                 "field": _sim.plot_field, "funnel": _funnel.paper_figure}
        if kind is None:
            kind = "closed_loop" if self.closed_loop else "outputs"
        if kind not in kinds:
            raise ValueError(f"kind must be one of {sorted(kinds)} or None, got {kind!r}")
        return kinds[kind](self, **kw)

    def save_npz(self, path) -> None:
        """Write all arrays and the parameters (as JSON) to a compressed ``.npz`` file.

        Atomic (:func:`drill._io.atomic_write`): a kill during the write leaves the previous file
        or none, never a truncated one.  As with :func:`numpy.savez`, ``.npz`` is appended to a
        path without that extension."""
        data: dict[str, Any] = {}
        for name in _SERIES + _CLOSED:
            a = getattr(self, name)
            if a is not None:
                data[name] = a
        if self.energy is not None:
            for name in _ENERGY:
                data[f"energy__{name}"] = np.asarray(getattr(self.energy, name))
        if self.fields is not None:
            for k, a in self.fields.items():
                data[f"fields__{k}"] = np.asarray(a)
        data["sticking_intervals"] = np.asarray(self.sticking_intervals, float).reshape(-1, 2)
        data["stick_tol"] = np.asarray(self.stick_tol)
        data["params_json"] = np.asarray(json.dumps(self.params, default=_json_default))
        if isinstance(path, (str, os.PathLike)):
            from drill._io import atomic_write

            path = os.fspath(path)
            if not path.endswith(".npz"):
                path += ".npz"
            with atomic_write(path, "wb") as fh:
                np.savez_compressed(fh, **data)
        else:  # an open binary file object: the caller owns it
            np.savez_compressed(path, **data)

    @classmethod
    def load_npz(cls, path) -> "SimulationResult":
        """Read a file written by :meth:`save_npz`.  The sizes are checked from the ``.npy``
        headers of the zip members before any array is read (:func:`check_npz_sizes`): a crafted
        file (a zip bomb, a header claiming terabytes) is a ValueError naming the path and the
        member, never a MemoryError after gigabytes were allocated."""
        check_npz_sizes(path)
        with np.load(path, allow_pickle=False) as f:
            kw: dict[str, Any] = {name: f[name] for name in _SERIES + _CLOSED if name in f.files}
            if all(f"energy__{n}" in f.files for n in _ENERGY):
                kw["energy"] = EnergyBalance(**{n: f[f"energy__{n}"] for n in _ENERGY})
            flds = {k[len("fields__"):]: f[k] for k in f.files if k.startswith("fields__")}
            kw["fields"] = flds or None
            kw["sticking_intervals"] = [tuple(map(float, r)) for r in f["sticking_intervals"]]
            kw["stick_tol"] = float(f["stick_tol"])
            kw["params"] = json.loads(str(f["params_json"]))
        return cls(**kw)

    def summary(self) -> dict[str, Any]:
        """Key numbers: final values, extrema, total stick time, energy terms at T, wall time (the
        keys of :data:`SUMMARY_KEYS` that this run has, in that order)."""
        out: dict[str, Any] = {
            "T": float(self.t[-1]), "steps": int(self.t.size - 1),
            "y_final": float(self.y[-1]), "z_final": float(self.z[-1]), "u_final": float(self.u[-1]),
            "y_max": float(np.max(self.y)), "y_min": float(np.min(self.y)),
            "n_sticking_intervals": len(self.sticking_intervals),
            "stick_time": float(sum(b - a for a, b in self.sticking_intervals)),
        }
        if self.energy is not None:
            for name in _ENERGY:
                out[f"energy_{name}"] = float(np.asarray(getattr(self.energy, name))[-1])
            out["energy_balance_residual"] = float(np.max(np.abs(self.energy.residual())))
        if self.e is not None:
            out["max_abs_e"] = float(np.max(np.abs(self.e)))
        for k in _SUMMARY_PARAMS:
            if k in self.params:
                out[k] = self.params[k]
        return out

    def __repr__(self) -> str:
        kind = "closed loop" if self.closed_loop else "open loop"
        return (f"SimulationResult({kind}, {self.t.size} samples on [{self.t[0]:g}, {self.t[-1]:g}], "
                f"y_final={self.y[-1]:.6g})")


def check_npz_sizes(path) -> int:
    """Total bytes of the arrays of the ``.npz`` at ``path`` read from the member headers
    (:func:`numpy.lib.format.read_array_header_1_0` / ``_2_0``), without decompressing any
    data.  Raises a ValueError naming the path when a member is not a plain ``.npy`` array (object
    dtype, an unknown header version), when a header's size disagrees with the member's size in
    the zip directory, or when the total exceeds the memory available
    (:func:`drill.budget.available_memory`).  A path that is not a file path (an open file
    object) is checked the same way."""
    import zipfile

    from numpy.lib import format as npformat

    from drill.budget import available_memory

    where = os.fspath(path) if isinstance(path, (str, os.PathLike)) else repr(path)
    total = 0
    shapes: dict[str, tuple] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                with zf.open(info) as fh:
                    version = npformat.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = npformat.read_array_header_1_0(fh)
                    elif version == (2, 0):
                        shape, _, dtype = npformat.read_array_header_2_0(fh)
                    else:
                        raise ValueError(f"npy header version {version} is not supported")
                    header = fh.tell()
                if dtype.hasobject:
                    raise ValueError("object arrays are not results")
                nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
                if header + nbytes != info.file_size:
                    raise ValueError(f"its header claims {nbytes} bytes of data, the zip member holds "
                                     f"{info.file_size - header}")
                shapes[info.filename.removesuffix(".npy")] = (shape, dtype)
                total += nbytes
        info = None  # the shape check names its member itself
        _check_result_shapes(shapes)
    except (zipfile.BadZipFile, EOFError, OSError) as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        raise ValueError(f"{where} is not a result .npz: {type(exc).__name__}: {exc}") from None
    except ValueError as exc:
        name = locals().get("info")
        member = f" (member {name.filename!r})" if name is not None else ""
        raise ValueError(f"{where} is not a result .npz{member}: {exc}") from None
    cap = available_memory()
    if total > cap:
        raise ValueError(f"{where}: its arrays need {total / 1e9:.3g} GB (from the .npy headers), more than the "
                         f"{cap / 1e9:.3g} GB available; refused before reading")
    return total


#: the longest params_json a result may carry (characters; a result's parameters are a few kB)
PARAMS_JSON_MAX = 2**24


def _check_result_shapes(shapes: dict) -> None:
    """The shapes of save_npz's members, from the headers: every series and energy term of the
    length of ``t``, ``sticking_intervals`` (k, 2), scalars 0-d, params_json at most
    ``PARAMS_JSON_MAX`` characters."""
    if "t" not in shapes or len(shapes["t"][0]) != 1:
        raise ValueError("no 1-d array 't'")
    n = shapes["t"][0][0]
    for name, (shape, dtype) in shapes.items():
        if name != "params_json" and dtype.kind not in "fiu":
            raise ValueError(f"{name} has dtype {dtype}, not a real number array")
        if name in _SERIES + _CLOSED or name.startswith("energy__"):
            if shape != (n,):
                raise ValueError(f"{name} has shape {shape}, t has ({n},)")
        elif name == "sticking_intervals":
            if len(shape) != 2 or shape[1] != 2 or shape[0] > n:
                raise ValueError(f"sticking_intervals has shape {shape}, not (k <= {n}, 2)")
        elif name in ("stick_tol", "params_json"):
            if shape != ():
                raise ValueError(f"{name} has shape {shape}, not a scalar")
            if name == "params_json" and (dtype.kind != "U" or dtype.itemsize // 4 > PARAMS_JSON_MAX):
                raise ValueError(f"params_json must be a string of at most {PARAMS_JSON_MAX} characters, "
                                 f"got dtype {dtype}")
        elif not name.startswith("fields__"):
            raise ValueError(f"unknown member {name!r}")
    missing = [k for k in _SERIES + ("sticking_intervals", "stick_tol", "params_json") if k not in shapes]
    if missing:
        raise ValueError(f"members {missing} are missing")


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return repr(o)
