#!/usr/bin/env python3
"""The overhead of fes.population's Dask path against the local one
(docs/population.md): the same population (the paper's muscle, A, tau1 and
Km spread, the PID scenario on the staircase: the cheapest subject, so the
overhead shows) at 10^3 and 10^4 subjects, locally on every core and on a
LocalCluster of one single-threaded worker process per core. The cluster is
started (and warmed up) once, outside the timings; each figure is the best
of three. Optional: skipped with a line when dask.distributed is missing.

usage: PYTHONPATH=build/python /usr/bin/python3 bench/bench_population.py
(scripts/bench.sh runs it when the module and distributed are there)
"""
import os
import time

import fes

SPREAD = {"A": 0.3, "tau1": 0.2, "Km": 0.3}
GAINS = (0.0935, 0.0012, 0.1511)


def best(fn, n=3):
    v = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        v.append(time.perf_counter() - t0)
    return min(v)


def main():
    try:
        from distributed import Client, LocalCluster
    except ImportError as e:
        print(f"bench_population.py skipped: dask.distributed cannot be imported ({e})")
        return
    cores = os.cpu_count() or 1
    with LocalCluster(n_workers=cores, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        fes.population("paper", SPREAD, 64, gains=GAINS, client=client)  # warm the workers
        for n, tag in ((1000, "1e3"), (10000, "1e4")):
            local = best(lambda: fes.population("paper", SPREAD, n, gains=GAINS))
            dask = best(lambda: fes.population("paper", SPREAD, n, gains=GAINS, client=client))
            print(f"population pid, {n} subjects, {cores} cores: local {local:.4f} s, "
                  f"dask {dask:.4f} s ({cores} workers, {(n + 63) // 64}-subject chunks)")
            print(f"population_dask_over_local_{tag}: {dask / local:.4g} x")
            print(f"population_dask_overhead_{tag}_per_subject: {1e6 * (dask - local) / n:.4g} us")


if __name__ == "__main__":
    main()
