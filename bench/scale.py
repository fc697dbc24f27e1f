"""Planners at scale: time and peak memory on large random maps, beside pyastar2d and python-pathfinding.

    python bench/scale.py [--sizes 256,1024,4096] [--planners exact,bcaca,bcaca-guided,pyastar2d,pathfinding]
                          [--turn 90] [--timeout-s 300]

Each map is n x n with 20 % of the cells blocked at random (seeded; the corners
kept free), planned from the top-left corner to the bottom-right. Every run is
a fresh process, so that its peak memory is its own: the table gives the run's
wall time (the planner call only, after the map is built) and the growth of
the process's peak resident set during the call (ru_maxrss after, less the
resident set before). pyastar2d (C++ A*) and python-pathfinding (pure-Python
A*) have no turn limit, so they run on the same maps without one, and exact
runs both ways for the ratio. A run past --timeout-s is reported as such.
Prints one Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def random_map(n: int, seed: int = 0):
    import numpy as np

    rng = np.random.default_rng(seed)
    free = rng.random((n, n)) >= 0.2
    free[:2, :2] = free[-2:, -2:] = True
    return free


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def run_one(planner: str, n: int, turn: int) -> dict:
    """In the child process: build the map, run the planner once, report."""
    import numpy as np

    free = random_map(n)
    start, goal = (0, 0), (n - 1, n - 1)
    if planner == "pyastar2d":
        import pyastar2d

        weights = np.where(free, 1.0, np.inf).astype(np.float32)
        before = _rss_mb()
        t0 = time.perf_counter()
        path = pyastar2d.astar_path(weights, start, goal, allow_diagonal=True)
        elapsed = time.perf_counter() - t0
        length = None if path is None else float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        # pyastar2d's diagonal moves may cut corners: reported, not compared as equal.
    elif planner == "pathfinding":
        from pathfinding.core.diagonal_movement import DiagonalMovement
        from pathfinding.core.grid import Grid
        from pathfinding.finder.a_star import AStarFinder

        before = _rss_mb()
        t0 = time.perf_counter()
        grid = Grid(matrix=free.astype(int).tolist())
        finder = AStarFinder(diagonal_movement=DiagonalMovement.only_when_no_obstacle)
        path, _ = finder.find_path(grid.node(0, 0), grid.node(n - 1, n - 1), grid)
        elapsed = time.perf_counter() - t0
        cells = [(p.y, p.x) for p in path]
        length = float(sum(np.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(cells, cells[1:]))) if cells else None
    else:
        from bcaca_mav.config import default_params
        from bcaca_mav.grid import GridMap
        from bcaca_mav.planning import plan
        from bcaca_mav.planning.moves import MoveRules

        grid = GridMap(free)
        rules = MoveRules(max_turn_deg=turn)
        params = default_params(planner)
        before = _rss_mb()
        t0 = time.perf_counter()
        result = plan(planner, grid, start, goal, rules, params, np.random.default_rng(1))
        elapsed = time.perf_counter() - t0
        length = result.length_cells if result.success else None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"time_s": elapsed, "peak_mb": max(0.0, peak - before), "length": length}


def measure(planner: str, n: int, turn: int, timeout_s: float) -> dict:
    cmd = [sys.executable, __file__, "--child", planner, str(n), str(turn)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"error": f"over {timeout_s:g} s"}
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        return {"error": last[:80]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        planner, n, turn = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
        print(json.dumps(run_one(planner, n, turn)))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="256,1024,4096")
    ap.add_argument("--planners", default="exact,bcaca,bcaca-guided,pyastar2d,pathfinding")
    ap.add_argument("--turn", type=int, default=90, help="turn limit for our planners (180: none)")
    ap.add_argument("--timeout-s", type=float, default=300.0)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    planners = args.planners.split(",")
    print(f"20 % random obstacles, corner to corner; {os.cpu_count()} CPUs, Python {platform.python_version()}; "
          f"turn limit {args.turn} deg for bcaca-mav's planners (none for the others, and for 'exact, no limit')")
    print()
    print("| map | planner | turn limit | time s | peak memory MB | length (cells) | vs exact, no limit |")
    print("|---|---|---|---:|---:|---:|---:|")
    for n in sizes:
        runs = []
        for planner in planners:
            turns = [args.turn, 180] if planner == "exact" and args.turn != 180 else [args.turn]
            for turn in turns:
                external = planner in ("pyastar2d", "pathfinding")
                runs.append((planner, "none" if external or turn == 180 else f"{turn} deg",
                             measure(planner, n, 180 if external else turn, args.timeout_s)))
        free_exact = next((r for p, t, r in runs if p == "exact" and t == "none" and "time_s" in r), None)
        for planner, turn_text, r in runs:
            if "error" in r:
                print(f"| {n}x{n} | {planner} | {turn_text} | {r['error']} | | | |")
                continue
            ratio = f"{r['time_s'] / free_exact['time_s']:.2f}x" if free_exact else "-"
            length = "-" if r["length"] is None else f"{r['length']:.1f}"
            print(f"| {n}x{n} | {planner} | {turn_text} | {r['time_s']:.3f} | {r['peak_mb']:.0f} | {length} | {ratio} |")


if __name__ == "__main__":
    main()
