"""Progress of one long simulation (issue 28, drill.numerics.progress): every plant's loop runs in
chunks with its state carried between them, so that a chunked run is the unchunked one bit for bit
(every plant: the PDE plant's lean loop and its general path with distributed friction, sections, a
rotor, a Stribeck bit, stored fields; the general stepper; characteristics; the layered plant's
compiled loop in open loop and under every linear controller; the funnel loop; the phs plant); the
bar moves after every chunk and reaches the number of steps, is drawn when forced and not when
disabled, and is closed when the run is interrupted; the CLI's Ctrl-C exits 130 and writes nothing."""
from __future__ import annotations

import io
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import drill
import drill._io
from drill.control.funnel import Funnel, FunnelController
from drill.model.friction import Coulomb, LinearDrop, Stribeck
from drill.numerics import progress as pg

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def uniform(**kw):
    kw.setdefault("bit_friction", Coulomb(0.3, 0.1))
    return drill.DrillString(1.0, 1.0, 1.0, 0.5, 1.0, **kw)


def two(**kw):
    secs = [drill.Section(1.0, 1.0, 1.0), drill.Section(0.5 * math.sqrt(2.0), 2.0, 4.0)]
    kw.setdefault("bit_friction", Coulomb(0.3, 0.1))
    return drill.DrillString.from_sections(secs, bit_inertia=0.5, Gamma=1.0, **kw)


def torque(t):
    return -min(t, 1.0) + 0.2 * math.sin(5.0 * t)


_STRIB = Stribeck(0.15, 0.09, 0.2, viscous=0.01)
PI = drill.PI(1.0, 0.5, 0.5)

#: name -> (model, simulate keywords): every plant and the loops it runs
CASES = {
    "pde": (uniform(), dict(torque=torque, T=3.0, dt=0.01, cells=30)),
    "pde theta": (uniform(), dict(torque=torque, T=3.0, dt=0.01, cells=30, scheme="theta", theta=0.5)),
    "pde Fd": (uniform(distributed_friction=Coulomb(0.05, 0.02)), dict(torque=torque, T=3.0, dt=0.01, cells=30)),
    "pde Fd Stribeck": (uniform(distributed_friction=lambda x: _STRIB), dict(torque=torque, T=2.0, dt=0.02, cells=16)),
    "pde sections rotor": (two(top_inertia=0.7), dict(torque=torque, T=3.0, dt=0.01, cells=40)),
    "pde Stribeck bit": (uniform(bit_friction=Stribeck(0.5, 0.3, 0.2, 0.05)),
                         dict(torque=torque, T=3.0, dt=0.01, cells=30)),
    "pde fields": (uniform(), dict(torque=torque, T=2.0, dt=0.01, cells=20, store_fields=7)),
    "pde PI": (uniform(), dict(controller=PI, T=3.0, dt=0.01, cells=30)),
    "pde funnel": (uniform(bit_friction=Coulomb(0.5)),
                   dict(controller=FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0), T=2.0, dt=0.01, cells=50)),
    "clarabel": (uniform(), dict(torque=torque, T=2.0, dt=0.05, cells=8, solver="clarabel")),
    "characteristics": (uniform(), dict(torque=torque, T=3.0, dt=0.01, solver="characteristics")),
    "characteristics PI": (uniform(), dict(controller=PI, T=3.0, dt=0.01, solver="characteristics")),
    "layered": (two(), dict(torque=torque, T=3.0, dt=0.005, solver="layered")),
    "layered rotor Fd": (two(top_inertia=0.7, distributed_friction=lambda x: Coulomb(0.05 * (1 + x), 0.02 * x)),
                         dict(torque=torque, T=3.0, dt=0.005, solver="layered")),
    "layered three laws": (two(top_inertia=0.7, distributed_friction=lambda x: Coulomb(0.05, 0.02) if x < 0.4 else
                               (_STRIB if x < 1.0 else LinearDrop(0.15, 0.05, 0.3, viscous=0.01))),
                           dict(torque=torque, T=3.0, dt=0.005, solver="layered")),
    "layered Stribeck bit": (two(bit_friction=Stribeck(0.5, 0.3, 0.2, 0.05), distributed_friction=Coulomb(0.05, 0.02)),
                             dict(torque=torque, T=3.0, dt=0.005, solver="layered")),
    "layered PI": (two(top_inertia=0.7, distributed_friction=Coulomb(0.05, 0.02)),
                   dict(controller=PI, T=3.0, dt=0.005, solver="layered")),
    "layered SoftTorque": (two(distributed_friction=Coulomb(0.05, 0.02)),
                           dict(controller=drill.SoftTorque(1.0, reflection=0.3), T=3.0, dt=0.005, solver="layered")),
    "layered ZTorque": (two(), dict(controller=drill.ZTorque(1.0, 0.05), T=3.0, dt=0.005, solver="layered")),
    "characteristic grid PI": (uniform(distributed_friction=Coulomb(0.05, 0.02), top_inertia=0.4),
                               dict(controller=PI, T=3.0, dt=0.01, solver="characteristics")),
}


def phs_case():
    from drill.numerics.phs_plant import PHSPlant

    return uniform(), dict(controller=PI, T=2.0, dt=0.01, solver=PHSPlant)


def run(name, sizes=None, **kw):
    m, opts = phs_case() if name == "phs" else CASES[name]
    opts = {**opts, **kw}
    if sizes is None:
        return drill.simulate(m, **opts)
    with pg.chunking(sizes):
        return drill.simulate(m, **opts)


def arrays(r) -> dict:
    out = {k: getattr(r, k) for k in ("t", "y", "z", "u")}
    if r.energy is not None:
        out.update({f: getattr(r.energy, f) for f in ("stored", "supplied", "dissipated_friction",
                                                       "numerical_dissipation")})
    for f in ("e", "I", "v", "w", "psi"):
        if isinstance(getattr(r, f, None), np.ndarray):
            out[f] = getattr(r, f)
    if r.fields is not None:
        out.update(tau=r.fields["tau"], velocity=r.fields["velocity"])
    return out


def assert_same(a, b):
    A, B = arrays(a), arrays(b)
    assert A.keys() == B.keys()
    for k in A:
        np.testing.assert_array_equal(A[k], B[k], err_msg=k)


_WHOLE = 10 ** 9          # one chunk: the loop of a single call, as before chunking


@pytest.mark.parametrize("name", list(CASES) + ["phs"])
def test_chunk_boundaries_do_not_change_the_result(name):
    ref = run(name, _WHOLE)
    assert np.max(np.abs(ref.y)) > 0.05 and np.all(np.isfinite(ref.y))     # the bit moved
    for sizes in ([1], [7, 3, 50], [64]):
        assert_same(run(name, sizes), ref)
    assert_same(run(name), ref)                  # the timed chunks of an ordinary run
    if "layered" in name or name.startswith("characteristic grid"):
        assert ref.params["loop"] == "compiled"  # the compiled loop is what was chunked


@settings(max_examples=15, deadline=None)
@given(st.lists(st.integers(1, 120), min_size=1, max_size=6), st.sampled_from(["pde", "pde Fd", "layered",
                                                                                 "layered PI", "characteristics"]))
def test_random_chunk_sizes_give_the_same_bits(sizes, name):
    assert_same(run(name, sizes), run(name, _WHOLE))


# -- the bar ---------------------------------------------------------------------------------------
class Recorder:
    """A stand-in for the tqdm bar: records its total and every update."""

    made: list = []

    def __init__(self, total, **kw):
        self.total, self.kw, self.updates, self.closed = total, kw, [], False
        Recorder.made.append(self)

    def update(self, n):
        assert not self.closed
        self.updates.append(n)

    def unpause(self):
        pass

    def close(self):
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


@pytest.fixture
def recorder(monkeypatch):
    Recorder.made = []
    monkeypatch.setattr(drill._io, "progress_bar", Recorder)
    return Recorder


@pytest.mark.parametrize("name", ["pde", "pde Fd", "pde fields", "pde PI", "pde funnel", "clarabel", "characteristics",
                                  "layered", "layered PI", "characteristic grid PI", "phs"])
def test_the_counter_reaches_the_number_of_steps(name, recorder):
    with pg.chunking([5, 17, 40]):
        r = run(name, progress=True)
    n = r.t.size - 1
    (bar,) = recorder.made
    assert bar.total == n and bar.closed
    want, left = [], n
    for size in [5, 17] + [40] * n:               # the forced chunks, the last size repeated
        if left <= 0:
            break
        want.append(min(size, left))
        left -= size
    assert bar.updates == want and sum(bar.updates) == n


def test_no_bar_when_disabled_or_short_or_not_a_terminal(recorder):
    run("pde", progress=False)
    run("pde")                                   # auto, stderr captured (not a terminal)
    with pg.progress_default(False):
        run("pde")
    assert recorder.made == []
    with pg.progress_default(True):              # the CLI's --progress: a bar for progress=None
        run("pde")
    assert len(recorder.made) == 1
    with pg.progress_default(True):              # an explicit False wins
        run("pde", progress=False)
    assert len(recorder.made) == 1


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def test_auto_mode_is_a_delayed_bar_on_a_terminal_only(recorder):
    lazy = pg.loop_bar(None, 10_000, "x", stream=FakeTerminal())
    assert lazy.delay == pg.AUTO_DELAY and lazy.bar is None and recorder.made == []
    lazy.delay = 0.0                             # as if the loop had run for AUTO_DELAY: the bar is made
    lazy.update(30)
    lazy.update(12)
    (bar,) = recorder.made
    assert lazy.bar is bar and bar.total == 10_000 and bar.updates == [30, 12]
    lazy.close()
    assert bar.closed
    assert isinstance(pg.loop_bar(True, 10_000, "x", stream=FakeTerminal()), Recorder)
    assert isinstance(pg.loop_bar(True, 10_000, "x", stream=io.StringIO()), Recorder)
    assert pg.loop_bar(None, 10_000, "x", stream=io.StringIO()) is None          # not a terminal
    assert pg.loop_bar(None, pg.AUTO_MIN_STEPS - 1, "x", stream=FakeTerminal()) is None
    assert pg.loop_bar(False, 10_000, "x", stream=FakeTerminal()) is None


def test_the_bar_is_drawn_on_stderr_when_forced(capsys):
    r = run("layered", progress=True)
    n = r.t.size - 1
    err = capsys.readouterr().err
    assert "simulate (layered)" in err and f"{n}/{n} steps" in err
    run("layered", progress=False)
    run("layered")
    assert "steps" not in capsys.readouterr().err


def test_bad_progress_is_a_value_error_naming_it():
    m, opts = CASES["pde"]
    for bad in ("yes", 1, np.True_):
        with pytest.raises(ValueError, match="progress"):
            drill.simulate(m, **opts, progress=bad)
    with pytest.raises(ValueError, match="sizes"):
        with pg.chunking(0):
            pass


@pytest.mark.parametrize("name", ["pde", "pde Fd", "characteristics", "layered", "layered PI", "pde PI"])
def test_an_interrupt_closes_the_bar_and_propagates(name, recorder, monkeypatch):
    """Ctrl-C in the middle of the loop (KeyboardInterrupt from the torque, from a step of the closed
    loop, or between two chunks of the layered plant's compiled closed loop) reaches the caller, and
    the bar is closed where the run stopped."""
    import drill.numerics.layered as lay
    from drill.numerics.plant import Plant

    def stop(t):
        if t > 1.0:
            raise KeyboardInterrupt
        return torque(t)

    step, chunk = Plant.step, lay.LayeredString.run_compiled

    def stopping_step(self, k, v):
        if self.grid.t[k] > 1.0:
            raise KeyboardInterrupt
        return step(self, k, v)

    def stopping_chunk(self, n, *a, **kw):
        if self.k * self.dt > 1.0:
            raise KeyboardInterrupt
        return chunk(self, n, *a, **kw)

    monkeypatch.setattr(Plant, "step", stopping_step)
    monkeypatch.setattr(lay.LayeredString, "run_compiled", stopping_chunk)
    m, opts = CASES[name]
    if "controller" not in opts:
        opts = {**opts, "torque": stop}
    with pg.chunking(10), pytest.raises(KeyboardInterrupt):
        drill.simulate(m, **opts, progress=True)
    (bar,) = recorder.made
    assert bar.closed and 0 < sum(bar.updates) < bar.total


def test_a_real_bar_is_gone_after_an_interrupt():
    from tqdm import tqdm

    def stop(t):
        if t > 1.0:
            raise KeyboardInterrupt
        return 0.0

    m, opts = CASES["layered"]
    with pytest.raises(KeyboardInterrupt):
        drill.simulate(m, **{**opts, "torque": stop}, progress=True)
    assert not list(getattr(tqdm, "_instances", []))


# -- the CLI ---------------------------------------------------------------------------------------
def test_cli_flags_set_the_runs_default(monkeypatch, tmp_path):
    from drill import cli
    import drill.studies

    seen = []

    def fake(path, out, **kw):
        seen.append(pg._DEFAULT.get())
        os.makedirs(out, exist_ok=True)
        return {"title": "x"}

    monkeypatch.setattr(drill.studies, "run_config", fake)
    cfg = os.path.join(ROOT, "experiments", "configs", "open_loop_coulomb.toml")
    for flags, want in (([], None), (["--progress"], True), (["--no-progress"], False)):
        assert cli.main(["simulate", cfg, "--out", str(tmp_path / "o"), *flags]) == 0
        assert seen[-1] is want
    assert pg._DEFAULT.get() is None             # reset after the command


def test_ctrl_c_during_a_long_simulate_exits_130_and_writes_nothing(tmp_path):
    cfg = open(os.path.join(ROOT, "experiments", "configs", "open_loop_coulomb.toml")).read()
    cfg = cfg.replace("T = 10.0", "T = 500.0").replace('solver = "fast"', 'solver = "layered"')
    cfg = "\n".join(l for l in cfg.splitlines() if not l.startswith("cells"))
    (tmp_path / "long.toml").write_text(cfg)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("the user's")
    env = dict(os.environ, PYTHONPATH=ROOT)
    p = subprocess.Popen([sys.executable, "-m", "drill.cli", "simulate", str(tmp_path / "long.toml"), "--out", str(out),
                          "--progress"], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env)
    lines = []
    for line in p.stderr:                        # wait for the bar: the loop is running
        lines.append(line)
        if "steps" in line:
            break
    p.send_signal(signal.SIGINT)
    rest = p.stderr.read()
    rc = p.wait(timeout=120)
    err = "".join(lines) + rest
    assert rc == 130, err
    assert "interrupted; nothing of this run was written" in err and "Traceback" not in err
    assert sorted(os.listdir(out)) == ["keep.txt"]


@pytest.mark.parametrize("sub", ["simulate", "reproduce", "fieldscale", "fieldcase"])
def test_the_commands_of_one_simulation_take_the_flags(sub, capsys):
    from drill import cli

    with pytest.raises(SystemExit) as ei:
        cli.main([sub, "--help"])
    assert ei.value.code == 0
    text = capsys.readouterr().out
    assert "--progress, --no-progress" in text


def test_the_field_case_run_moves_a_bar_to_its_steps(recorder):
    """drill fieldcase's run (the PI start-up, its snapshots read between the compiled chunks)."""
    from drill.studies import fieldcase as fc

    for solver in ("layered", "pde"):
        recorder.made = []
        with pg.progress_default(True):
            r = fc.run_fieldcase(fc.well_b_case(T=3.0, dt=0.02, cells=40, solver=solver), snapshot_every=0.5)
        (bar,) = recorder.made
        assert bar.closed and sum(bar.updates) == bar.total == r.t.size - 1 == 150


def test_the_aliases_take_progress(recorder):
    from drill.numerics import characteristics, layered

    m = uniform()
    characteristics.simulate(m, torque, T=1.0, dt=0.01, progress=True)
    layered.simulate(m, torque, T=1.0, dt=0.01, progress=True)
    characteristics.simulate(m, torque, T=1.0, dt=0.01, progress=False)
    assert [b.total for b in recorder.made] == [100, 100] and all(b.closed for b in recorder.made)
