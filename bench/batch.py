"""Benchmark of fleet planning: missions per second on a process pool and on a Dask cluster.

    python bench/batch.py [--missions 100] [--workers 1,2,4,8] [--dask-workers 1,2,4] [--planner exact]

The fleet: ``--missions`` start/goal pairs drawn (seeded) among the free cells of
the bundled DSM map (missions/geotiff_dsm.yaml, 120 x 120 cells), at least 40
cells apart, each planned and written as a .plan file. The same fleet runs on
the process pool with each worker count, then on a Dask LocalCluster on
127.0.0.1 with each worker count (one process and one thread a worker). On a
2-core machine more than two workers are simulated: they share the two cores.
Times are wall times from submitting the first mission to the last result,
after one warm-up mission per engine, with the CPU time spent meanwhile beside
them: this process's plus the workers' (pool workers are child processes,
counted once the pool has shut down; Dask workers report their own process
time before and after). ``--repeat`` runs each row again. Prints one Markdown
table.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bcaca_mav.batch import run_batch  # noqa: E402
from bcaca_mav.config import FleetEntry, load_mission  # noqa: E402

MISSION = Path(__file__).resolve().parents[1] / "missions" / "geotiff_dsm.yaml"


def fleet(n: int, planner: str, seed: int) -> list[FleetEntry]:
    base = load_mission(MISSION, planner=planner, seed=seed)
    free = np.argwhere(base.grid.free)
    rng = np.random.default_rng(seed)
    entries = []
    while len(entries) < n:
        s, g = free[rng.integers(len(free))], free[rng.integers(len(free))]
        if np.hypot(*(s - g)) < 40:
            continue
        config = dataclasses.replace(base, start=tuple(map(int, s)), goal=tuple(map(int, g)))
        entries.append(FleetEntry(name=f"v{len(entries):03d}", config=config))
    return entries


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _dask_workers_cpu_s(address: str) -> float:
    from distributed import Client

    with Client(address, set_as_default=False) as client:
        return sum(client.run(time.process_time).values())


def timed(entries, **engine) -> tuple[float, float, int]:
    """Wall and CPU seconds of one batch, and how many missions it planned."""
    run_batch(entries[:1], "plan", **engine)  # warm-up: workers started, modules imported
    dask = engine.get("dask_address")
    workers_before = _dask_workers_cpu_s(dask) if dask else _children_cpu_s()
    cpu_started, started = time.process_time(), time.perf_counter()
    outcomes = run_batch(entries, "plan", **engine)
    wall_s = time.perf_counter() - started
    workers_after = _dask_workers_cpu_s(dask) if dask else _children_cpu_s()
    cpu_s = time.process_time() - cpu_started + workers_after - workers_before
    return wall_s, cpu_s, sum(o.success for o in outcomes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=100)
    ap.add_argument("--workers", default="1,2,4,8", help="process pool sizes")
    ap.add_argument("--dask-workers", default="1,2,4", help="Dask LocalCluster sizes ('' to skip)")
    ap.add_argument("--planner", default="exact")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each row")
    args = ap.parse_args()
    entries = fleet(args.missions, args.planner, args.seed)
    rows = []
    for n in [int(x) for x in args.workers.split(",") if x]:
        for _ in range(args.repeat):
            rows.append(("process pool", n, *timed(entries, workers=n)))
    if args.dask_workers:
        from distributed import LocalCluster

        for n in [int(x) for x in args.dask_workers.split(",") if x]:
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None) as cluster:
                for _ in range(args.repeat):
                    rows.append(("Dask LocalCluster", n, *timed(entries, dask_address=cluster.scheduler_address)))
    base = min(wall_s for engine, n, wall_s, *_ in rows if n == rows[0][1] and engine == rows[0][0])
    print(f"{args.missions} missions ({args.planner}) on {MISSION.name}; {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}")
    print()
    print("| engine | workers | missions | planned | wall s | CPU s | missions/s | vs best 1 process |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for engine, n, wall_s, cpu_s, ok in rows:
        print(f"| {engine} | {n} | {args.missions} | {ok} | {wall_s:.2f} | {cpu_s:.2f} | {args.missions / wall_s:.1f} | "
              f"{base / wall_s:.2f}x |")


if __name__ == "__main__":
    main()
