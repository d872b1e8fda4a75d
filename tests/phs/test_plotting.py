"""monotone.phs.plotting draws from finished runs (no computing inside): fields, energy, convergence."""
import matplotlib

matplotlib.use("Agg")
import numpy as np

from monotone import Partition
from monotone.phs import PHSStepper, StaggeredPHS
from monotone.phs.examples.transmission_line import transmission_line, u_input
from monotone.phs.plotting import plot_convergence, plot_energy, plot_fields


def test_figures_from_a_run():
    d = StaggeredPHS(transmission_line(), 10)
    tr = PHSStepper(d).simulate(u_input, np.zeros(d.dim), Partition.uniform(2.0, 20))
    f1, f2 = plot_fields(tr), plot_energy(tr)
    f3 = plot_convergence([0.1, 0.05], {"e": [0.2, 0.1]})
    assert len(f1.axes) == 2 and len(f2.axes) == 2 and len(f3.axes) == 1
    assert f1.axes[1].get_xlabel() == "ξ" and len(f1.axes[0].lines) == 5
    import matplotlib.pyplot as plt
    for f in (f1, f2, f3):
        plt.close(f)
