"""Mesh-refinement convergence study (time, space, joint; smooth and rough data).

    python experiments/convergence.py [CONFIG.toml] [--out DIR] [--quick] [--workers N] [--dask ADDR] [--resume]

Thin wrapper around ``drill converge`` (drill.studies.convergence.run_convergence); the default config is
experiments/configs/convergence_open_loop.toml (exact characteristics reference).  See
experiments/configs/convergence_variable_coefficients.toml for self-refinement.
"""
import os
import sys

from drill.cli import main

HERE = os.path.dirname(os.path.abspath(__file__))

if __name__ == "__main__":
    args = sys.argv[1:]
    if not args or args[0].startswith("-"):
        args = [os.path.join(HERE, "configs", "convergence_open_loop.toml")] + args
    if "--out" not in args:
        args += ["--out", "results/convergence"]
    sys.exit(main(["converge"] + args))
