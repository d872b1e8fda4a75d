"""The four monotone.phs examples' figures and numbers (docs/phs_*.md).

    python experiments/phs_examples.py [--out docs/img]

Prints the tables of the docs pages and writes phs_drill_string.png, phs_transmission_line.png,
phs_timoshenko.png, phs_water_hammer.png.  About a minute on a loaded 2-core machine."""
from __future__ import annotations

import argparse
import os

import numpy as np

import monotone as mt
from monotone.phs import PHSStepper, StaggeredPHS


def orders(e):
    e = np.asarray(e, float)
    return np.log2(e[:-1] / e[1:])


def example_a(out):
    from drill.model.drill_string import DrillString, Section
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper
    from monotone.phs.examples.drill_string import drill_string

    laws = [mt.Coulomb(0.02 * (1.0 + 0.25 * i), 0.05 * (1 + i % 2)) for i in range(4)]
    fd = lambda x: laws[min(int(4 * x), 3)]
    secs = [Section(0.5, 2.0, 3.0), Section(0.3, 4.0, 5.0), Section(0.2, 3.0, 8.0)]
    ds = DrillString.from_sections(secs, 0.5, 1.5, mt.Coulomb(0.4, 0.05), distributed_friction=fd, top_inertia=0.05)
    N, h = 30, 0.01
    torque = lambda t: -1.2 * np.sin(2.0 * t) * (t < 4.0)
    g = StaggeredGrid(ds, N)
    d = StaggeredPHS(drill_string(ds.length, ds.density, ds.shear_modulus, 0.5, 1.5, ds.bit_friction, fd, top_inertia=0.05,
                                  breakpoints=[0.0, 0.5, 0.8, 1.0]), N)
    rows = []
    for scheme, th in (("euler", 1.0), ("theta", 0.5)):
        st, ps = Stepper(g, scheme=scheme, theta=th, newton_tol=1e-14), PHSStepper(d, th, tol=1e-14)
        s, worst, Y = st.initial_state(), 0.0, []
        for k in range(1, 800):
            s1 = st.step(s, k * h, torque(k * h))
            y, _, _ = ps.step(np.concatenate([g.G_c * s.x[:N], s.v]), torque((k - 1) * h), torque(k * h), h)
            ref = np.concatenate([g.G_c * s1.x[:N], s1.v])
            worst = max(worst, np.abs(y - ref).max() / np.abs(ref).max())
            Y.append((k * h, s1.v[-1], y[-1]))
            s = s1
        rows.append((scheme, worst))
        print(f"A: sectioned string, {scheme}: max relative difference per step {worst:.2e}")
    tr = PHSStepper(d, 1.0, tol=1e-14).simulate(torque, np.zeros(d.dim), mt.Partition.uniform(8.0, 800))
    print(f"A: energy balance residual max {tr.balance_residual.max():.1e}")
    import matplotlib.pyplot as plt
    from monotone.phs.plotting import plot_energy

    Y = np.array(Y)
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    ax[0].plot(Y[:, 0], Y[:, 1], "k-", lw=2, label="drill.numerics.stepper")
    ax[0].plot(Y[:, 0], Y[:, 2], "C1--", label="monotone.phs")
    ax[0].set(xlabel="t", ylabel="bit velocity y", title="sectioned string, F_d varying, θ = ½")
    ax[0].legend(fontsize=8)
    ax[1].plot(tr.times[1:], np.cumsum(tr.dissipated), label="friction work")
    ax[1].plot(tr.times, tr.energy, label="stored energy")
    ax[1].plot(tr.times[1:], np.cumsum(tr.supplied), label="supplied")
    ax[1].set(xlabel="t", title="energy (implicit Euler)")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "phs_drill_string.png"), dpi=100)
    plt.close(fig)


def example_b(out):
    from monotone.phs.examples.transmission_line import characteristics, load_voltage, transmission_line, u_input

    T = 6.0
    ref = characteristics(T, 8000)
    errs, runs = [], []
    for N in (10, 20, 40, 80, 160, 320):
        d = StaggeredPHS(transmission_line(), N)
        tr = PHSStepper(d).simulate(u_input, np.zeros(d.dim), mt.Partition.uniform(T, 6 * N))
        errs.append(mt.Trajectory(tr.times, load_voltage(d, tr.values)[:, None]).sup_distance(ref))
        runs.append((d, tr))
    print("B: N, sup|V_L - exact| (M = 8000), order:", [(N, f"{e:.3e}") for N, e in zip((10, 20, 40, 80, 160, 320), errs)],
          np.round(orders(errs), 2))
    d, tr = runs[-1]
    print(f"B: max V_L = {load_voltage(d, tr.values).max():.15g}, energy residual {tr.balance_residual.max():.1e}")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    ax[0].plot(ref.times, ref.values[:, 0], "k-", lw=1, label="characteristics (exact)")
    ax[0].step(tr.times, load_voltage(d, tr.values), where="pre", lw=1, label="monotone.phs, N = 320")
    ax[0].axhline(1.2, color="r", ls="--", lw=0.8, label="clamp V_c")
    ax[0].set(xlabel="t", ylabel="V_L", title="load voltage")
    ax[0].legend(fontsize=8)
    ax[1].loglog(1.0 / np.array([10, 20, 40, 80, 160, 320]), errs, "o-", label="sup |V_L − exact|")
    ax[1].set(xlabel="h = Δξ", title="space-time convergence")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "phs_transmission_line.png"), dpi=100)
    plt.close(fig)


def example_c(out):
    from monotone.phs.examples.timoshenko import (BEAM, clamped_free_frequencies, discrete_frequencies, discrete_mode,
                                                  timoshenko_beam)

    ref = clamped_free_frequencies(4)
    print("C: frequency equation roots ω [rad/s]:", np.round(ref, 4))
    E = []
    for N in (20, 40, 80, 160):
        f = discrete_frequencies(StaggeredPHS(timoshenko_beam(), N), 4)
        E.append(np.abs(f - ref) / ref)
        print(f"C: N = {N}: relative errors", " ".join(f"{x:.2e}" for x in E[-1]))
    print("C: orders", np.round(np.log2(np.array(E[:-1]) / np.array(E[1:])), 2))
    d = StaggeredPHS(timoshenko_beam(), 20)
    om, exact = discrete_mode(d, 0)
    for th in (1.0, 0.5):
        errs = []
        for n in (100, 200, 400):
            tr = PHSStepper(d, th).simulate(0.0, exact(0.0), mt.Partition.uniform(2 * np.pi / om, n))
            errs.append(max(np.abs(tr.values[k] - exact(tr.times[k])).max() for k in range(n + 1)))
        print(f"C: θ = {th}: one period of mode 1, errors {np.array2string(np.array(errs), precision=3)} orders {np.round(orders(errs), 2)}")
    mu, P = 500.0, 2000.0
    d = StaggeredPHS(timoshenko_beam(damper=mu), 80)
    y0 = d.state(effort=lambda x: np.array([P, -P * (BEAM["length"] - x)]))
    tr = PHSStepper(d).simulate(0.0, y0, mt.Partition.uniform(0.1, 2000))
    vt = tr.values[:, d.nQ + d.p_index[80, 0]]
    last = np.flatnonzero(vt[1:] != 0)[-1]
    print(f"C: damper μ = {mu} N: tip stuck for good from t = {tr.times[last + 1]:.5f} s; max |Q(ℓ)| = "
          f"{np.abs(tr.selections).max():.12g}; energy {tr.energy[0]:.4f} -> {tr.energy[-1]:.2e} J")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 3.6))
    h = 1.0 / np.array([20, 40, 80, 160])
    for i in range(4):
        ax[0].loglog(h, np.array(E)[:, i], "o-", label=f"mode {i + 1}")
    ax[0].loglog(h, np.array(E)[-1, 0] * (h / h[-1]) ** 2, "k--", lw=0.8, label="O(Δξ²)")
    ax[0].set(xlabel="Δξ", ylabel="relative frequency error", title="clamped–free frequencies")
    ax[0].legend(fontsize=8)
    ax[1].plot(tr.times, vt, lw=1)
    ax[1].set(xlabel="t [s]", ylabel="tip velocity w_t(ℓ) [m/s]", title="Coulomb damper: the tip sticks")
    ax[2].plot(tr.times[1:], -tr.selections[:, 0], lw=1)
    ax[2].axhline(mu, color="r", ls="--", lw=0.8)
    ax[2].axhline(-mu, color="r", ls="--", lw=0.8)
    ax[2].set(xlabel="t [s]", ylabel="tip shear force Q(ℓ) [N]", title="|Q(ℓ)| ≤ μ")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "phs_timoshenko.png"), dpi=100)
    plt.close(fig)


def example_d(out):
    from monotone.phs.examples.water_hammer import WATER, check_valve_exact, closure, joukowsky_exact, pipe, pump_trip

    c = np.sqrt(WATER["K"] / WATER["rho"])
    Z, om, ell = WATER["rho"] * c, WATER["length"] / c, WATER["length"]
    u = closure(1.0, 1.0)
    levels = (20, 40, 80, 160, 320)
    for th in (1.0, 0.5):
        errs = []
        for N in levels:
            d = StaggeredPHS(pipe(), N)
            tr = PHSStepper(d, th).simulate(u, d.state(flow=lambda x: 1.0), mt.Partition.uniform(4 * om, 4 * N))
            p = tr.boundary_effort("right")
            t_read = tr.times - (1 - th) * np.r_[0.0, np.diff(tr.times)]
            errs.append(np.nanmax(np.abs(p - joukowsky_exact(t_read, u))) / Z)
        print(f"D: valve closure, θ = {th}: sup|p(ℓ) − exact|/ρcv0 {np.array2string(np.array(errs), precision=3)}, "
              f"orders {np.round(orders(errs), 2)}; max p(ℓ)/ρcv0 = {np.nanmax(p) / Z:.9f}")
    p_in = pump_trip(Z, 0.2, 1.5)
    perr = []
    for N in levels:
        d = StaggeredPHS(pipe(outlet="check", inlet_input=True), N)
        tr = PHSStepper(d).simulate(p_in, d.state(flow=lambda x: 1.0), mt.Partition.uniform(6 * om, 6 * N))
        v, p = tr.flows_at(N, 0), tr.boundary_effort("right")
        ve, pe, R = check_valve_exact(tr.times, p_in, 1.0)
        perr.append(np.nanmax(np.abs(p[1:] - pe[1:])) / Z)
        cl = tr.times[1:][v[1:] == 0]
        cle = tr.times[1:][R[1:] <= 0]
        print(f"D: check valve, N = {N}: closed [{cl[0]:.4f}, {cl[-1]:.4f}] s, exact [{cle[0]:.4f}, {cle[-1]:.4f}] s "
              f"(step {tr.steps[0]:.4f}); sup|p(ℓ) − exact|/ρcv0 = {perr[-1]:.3e}")
    print("D: check valve pressure orders", np.round(orders(perr), 2))
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    ax[0].plot(tr.times, v, label="v(ℓ), N = 320")
    ax[0].plot(tr.times, ve, "k--", lw=0.8, label="exact")
    ax[0].fill_between(tr.times, 0, 1.2, where=np.r_[False, v[1:] == 0], color="r", alpha=0.15, label="valve closed")
    ax[0].set(xlabel="t [s]", ylabel="outlet velocity [m/s]", title="check valve under a pump trip")
    ax[0].legend(fontsize=8)
    ax[1].plot(tr.times, p / 1e5, label="p(ℓ), N = 320")
    ax[1].plot(tr.times, pe / 1e5, "k--", lw=0.8, label="exact")
    ax[1].set(xlabel="t [s]", ylabel="outlet pressure [bar]", title="the valve holds a suction only while closed")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "phs_water_hammer.png"), dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    os.makedirs(args.out, exist_ok=True)
    for f in (example_a, example_b, example_c, example_d):
        f(args.out)


if __name__ == "__main__":
    main()
