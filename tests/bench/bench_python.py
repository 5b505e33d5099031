#!/usr/bin/python3
"""Throughput of pkmx.evaluate (the Python module) for N = 1e3, 1e5, 1e6 samples on 1 and 2 threads,
best of R calls (wall time, perf_counter; and process CPU time, which a busy machine disturbs
less), beside the vectorised-NumPy figure of issue 14 (3e5/s).
Not a test.   PYTHONPATH=build/python tests/bench/bench_python.py [JOB.toml] [--repeat R]"""
import argparse
import os
import time

import numpy as np

import pkmx

here = os.path.dirname(os.path.abspath(__file__))
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("job", nargs="?", default=os.path.join(here, "offsets21.toml"))
ap.add_argument("--repeat", type=int, default=5)
ap.add_argument("--sizes", default="1000,100000,1000000")
args = ap.parse_args()

design = pkmx.load_job(args.job).design()
rng = np.random.default_rng(0)
print(f"pkmx.evaluate on {args.job}, mode -++, best of {args.repeat}; load average {os.getloadavg()[0]:.1f} "
      f"on {os.cpu_count()} CPUs")
print("       N  threads  wall s/call   evaluations/s   per CPU-second   reachable")
for n in (int(s) for s in args.sizes.split(",")):
    p = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.5, 0.5, n)])
    v, a = rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-3, 3, (n, 3))
    for threads in (1, 2):
        best, cpu, ev = float("inf"), float("inf"), None
        repeat = args.repeat if n < 1_000_000 else max(2, args.repeat // 2)
        for _ in range(repeat):
            t, c = time.perf_counter(), time.process_time()
            ev = pkmx.evaluate(design, p, v, a, mode="-++", threads=threads)
            best = min(best, time.perf_counter() - t)
            cpu = min(cpu, time.process_time() - c)
        print(f"{n:8d}  {threads:7d}  {best:11.6f}  {n / best:14.4g}  {n / max(cpu, 1e-9):15.4g}  "
              f"{ev['reachable'].mean():9.1%}")
print("vectorised NumPy (issue 14): about 3e5 evaluations/s")
