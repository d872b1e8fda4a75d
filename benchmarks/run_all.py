"""Run every benchmark in one go:  python benchmarks/run_all.py [--quick]

Runs bench_open_loop.py, bench_funnel.py and (if present) bench_resolvent.py, each in its own
process (so one failing benchmark does not stop the others), prints their tables and a summary,
and leaves the CSV files in benchmarks/results/.  Exit status 1 if any benchmark failed.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHMARKS = ["bench_open_loop.py", "bench_funnel.py", "bench_resolvent.py"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="run all benchmarks")
    ap.add_argument("--quick", action="store_true", help="short versions (fewer resolutions)")
    ap.add_argument("--only", nargs="*", help="run only these benchmark files")
    args = ap.parse_args(argv)
    names = args.only or BENCHMARKS
    summary = []
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE.parent), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    for name in names:
        path = HERE / name
        if not path.exists():
            summary.append((name, "absent", 0.0))
            continue
        print(f"\n{'=' * 30} {name} {'=' * 30}", flush=True)
        t0 = time.perf_counter()
        cmd = [sys.executable, str(path)] + (["--quick"] if args.quick else [])
        rc = subprocess.call(cmd, cwd=str(HERE.parent), env=env)
        summary.append((name, "ok" if rc == 0 else f"FAILED (exit {rc})", time.perf_counter() - t0))
    print("\nsummary")
    for name, status, wall in summary:
        print(f"  {name:<22} {status:<18} {wall:7.1f} s")
    print(f"results in {HERE / 'results'}")
    return 0 if all(s in ("ok", "absent") for _, s, _ in summary) else 1


if __name__ == "__main__":
    sys.exit(main())
