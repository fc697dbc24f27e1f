"""Planners at scale: time and peak memory on large random maps, beside pyastar2d and python-pathfinding.

    python bench/scale.py [--sizes 256,1024,4096] [--runs exact-plain,exact-turn,...] [--timeout-s 300]
                          [--memory-gb 6]
    python bench/planners.py --scale ...   (the same table)

Each map is n x n with 20 % of the cells blocked at random (seeded; the corners
kept free), planned from the top-left corner to the bottom-right. Every run is
a fresh process, so that its peak memory is its own: the table gives the
planner call's wall and processor time (after the map is built, with the
compiled code already loaded by a call on a tiny map, whose time is the
"first call" column), and the growth of the process's peak resident set
during the call (the peak reset before the call through /proc/self/clear_refs,
VmHWM after it less VmRSS before). A run is
stopped past --timeout-s, or when it asks for more than --memory-gb of address
space, and reported as such. pyastar2d (C++ A*) and python-pathfinding
(pure-Python A*) have no turn limit, so they run on the same maps without one;
pyastar2d also cuts corners (its paths are shorter), python-pathfinding does
not. Ratios are to pyastar2d's wall time on the same map in the same table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

#: name -> (planner, move rules as MoveRules keyword arguments, what the rules are)
RUNS: dict[str, tuple[str, dict, str]] = {
    "exact-plain": ("exact", {"max_turn_deg": 180}, "none"),
    "exact-turn": ("exact", {"max_turn_deg": 90}, "turn 90"),
    "exact-plane": (
        "exact",
        {"max_turn_deg": 90, "turn_room_cells": (0.29, 0.70, 1.69, math.inf), "clearance_cells": 0.5},
        "turn 90, room of a plane on 50 m cells, clearance 0.5 cells",
    ),
    "exact-copter": (
        "exact",
        {"max_turn_deg": 90, "turn_room_cells": (0.6, 0.6, 0.6, 0.6)},
        "turn 90, room 0.6 cells a side of every turn",
    ),
    "bcaca": ("bcaca", {"max_turn_deg": 90}, "turn 90"),
    "bcaca-guided": ("bcaca-guided", {"max_turn_deg": 90}, "turn 90"),
    "pyastar2d": ("pyastar2d", {}, "none (cuts corners)"),
    "pathfinding": ("pathfinding", {}, "none"),
}


def random_map(n: int, seed: int = 0):
    import numpy as np

    rng = np.random.default_rng(seed)
    free = rng.random((n, n)) >= 0.2
    free[:2, :2] = free[-2:, -2:] = True
    return free


def _status_mb(field: str) -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    raise RuntimeError(f"no {field} in /proc/self/status")


def _reset_peak() -> None:
    # Linux: writing 5 to clear_refs resets the peak resident set (VmHWM) to
    # the current one, so that the peak after the call is the call's own.
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def _length(cells) -> float | None:
    import numpy as np

    if cells is None or len(cells) == 0:
        return None
    steps = np.diff(np.asarray(cells, dtype=float), axis=0)
    return float(np.hypot(steps[:, 0], steps[:, 1]).sum())


def run_one(name: str, n: int) -> dict:
    """In the child process: build the map, run the planner once, report."""
    import numpy as np

    planner, rules_kw, _ = RUNS[name]
    free = random_map(n)
    start, goal = (0, 0), (n - 1, n - 1)
    first_s = None
    if planner == "pyastar2d":
        import pyastar2d

        weights = np.where(free, 1.0, np.inf).astype(np.float32)
        call = lambda: _length(pyastar2d.astar_path(weights, start, goal, allow_diagonal=True))  # noqa: E731
    elif planner == "pathfinding":
        from pathfinding.core.diagonal_movement import DiagonalMovement
        from pathfinding.core.grid import Grid
        from pathfinding.finder.a_star import AStarFinder

        def call():
            grid = Grid(matrix=free.astype(int).tolist())
            finder = AStarFinder(diagonal_movement=DiagonalMovement.only_when_no_obstacle)
            path, _ = finder.find_path(grid.node(0, 0), grid.node(n - 1, n - 1), grid)
            return _length([(p.y, p.x) for p in path])
    else:
        from bcaca_mav.config import default_params
        from bcaca_mav.grid import GridMap
        from bcaca_mav.planning import planners
        from bcaca_mav.planning.moves import MoveRules

        grid = GridMap(free)
        rules = MoveRules(**rules_kw)
        params = default_params(planner)
        chosen = planners()[planner]  # imported before the clock: the first call is the compiled code's cache load
        t0 = time.perf_counter()
        chosen(GridMap(np.ones((4, 4), dtype=bool)), (0, 0), (3, 3), rules, params, np.random.default_rng(1))
        if planner == "exact":
            from bcaca_mav.planning.exact import load_compiled

            load_compiled(rules)  # the room bound's kernels too, which a tiny map does not reach
        first_s = time.perf_counter() - t0

        def call():
            result = chosen(grid, start, goal, rules, params, np.random.default_rng(1))
            return result.length_cells if result.success else None

    _reset_peak()
    before = _status_mb("VmRSS")
    t0, c0 = time.perf_counter(), time.process_time()
    length = call()
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = _status_mb("VmHWM")
    return {"time_s": elapsed, "cpu_s": cpu, "peak_mb": peak - before, "length": length, "first_s": first_s}


def measure(name: str, n: int, timeout_s: float, memory_gb: float) -> dict:
    cmd = [sys.executable, __file__, "--child", name, str(n), str(memory_gb)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"error": f"over {timeout_s:g} s"}
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        if "MemoryError" in last or "Unable to allocate" in last or "bad_alloc" in last or proc.returncode < 0:
            return {"error": f"over {memory_gb:g} GB"}
        return {"error": last[:80]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def machine() -> str:
    return (
        f"{platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; "
        f"load average {os.getloadavg()[0]:.1f} at the start"
    )


def table(sizes: list[int], names: list[str], timeout_s: float, memory_gb: float) -> list[str]:
    """The Markdown scale table, one row per (map, run), printed as it goes to stderr."""
    lines = [
        "| map | planner | rules | wall s | CPU s | x pyastar2d | peak MB | length (cells) | first call s |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for n in sizes:
        results = {name: measure(name, n, timeout_s, memory_gb) for name in names}
        ref = results.get("pyastar2d", {}).get("time_s")
        for name, r in results.items():
            planner, _, rules = RUNS[name]
            if "error" in r:
                line = f"| {n}x{n} | {planner} | {rules} | {r['error']} | | | | | |"
            else:
                ratio = f"{r['time_s'] / ref:.1f}" if ref else "-"
                length = "-" if r["length"] is None else f"{r['length']:.2f}"
                first = "-" if r["first_s"] is None else f"{r['first_s']:.2f}"
                line = (
                    f"| {n}x{n} | {planner} | {rules} | {r['time_s']:.3f} | {r['cpu_s']:.3f} | {ratio} "
                    f"| {r['peak_mb']:.0f} | {length} | {first} |"
                )
            lines.append(line)
            print(line, file=sys.stderr, flush=True)
    return lines


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--sizes", default="256,1024,4096", help="map sizes n (n x n), comma-separated")
    ap.add_argument("--runs", default=",".join(RUNS), help=f"comma-separated, of {', '.join(RUNS)}")
    ap.add_argument("--timeout-s", type=float, default=300.0, help="a run is stopped after this long")
    ap.add_argument("--memory-gb", type=float, default=6.0, help="a run may not ask for more address space")


def from_arguments(args: argparse.Namespace) -> list[str]:
    names = args.runs.split(",")
    unknown = [x for x in names if x not in RUNS]
    if unknown:
        raise SystemExit(f"--runs: unknown {', '.join(unknown)}; known: {', '.join(RUNS)}")
    sizes = [int(s) for s in args.sizes.split(",")]
    head = [
        f"Machine: {machine()}.",
        f"20 % random obstacles, corner to corner; one fresh process a run, stopped past {args.timeout_s:g} s "
        f"or {args.memory_gb:g} GB of address space.",
        "",
    ]
    return head + table(sizes, names, args.timeout_s, args.memory_gb)


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        name, n, memory_gb = sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
        limit = int(memory_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        print(json.dumps(run_one(name, n)))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(ap)
    print("\n".join(from_arguments(ap.parse_args())))


if __name__ == "__main__":
    main()
