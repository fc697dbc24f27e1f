"""Planners on the Moving AI grid benchmark: published optima, path checks, speed against C++ and Python A*.

    python bench/movingai.py [MAP_OR_FOLDER ...] [--buckets K] [--planners exact,bcaca,...] [--seeds N]
                             [--repeats N] [--pathfinding-every N] [--no-start-up]

MAP_OR_FOLDER: `.map` files (each beside its `.scen`) or folders of them
(default: ../shared/data/movingai). Per map, the first scenario of every
length bucket of its `.scen` file, or of K buckets spread over them, the
longest and the shortest included (--buckets K).

Every planner plans every chosen scenario with no turn limit (the benchmark's
rules: octile moves, no corner cutting); `exact` also with a 90-degree limit.
Each path is checked (it starts and ends where asked, every move is a free
Moore move that cuts no corner and keeps the turn limit: moves.path_violation),
and its length compared with the published optimum (rounded to 2 decimals in
the files, so compared within 0.01) where there is no turn limit.

Speed: warm, in one process (every planner has run once before on a small
map), the best of --repeats calls of `exact` and of pyastar2d (a C++ A*; no
turn limit, and it cuts corners, so its paths are shorter and not checked
against the optimum), and one call of python-pathfinding's A* (pure Python,
no corner cutting) on every --pathfinding-every-th scenario. Ratios are per
scenario, to pyastar2d's time on the same scenario. Peak MB: the largest
growth of the process's peak resident set during one call (the peak reset
before each call through /proc/self/clear_refs), and the process's peak at
the end. Start-up: fresh processes that time their first and second `exact`
plan of a bundled 20 x 20 mission, and the wall time of `bcaca-mav plan` of it.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from scale import _reset_peak, _status_mb  # noqa: E402

from bcaca_mav.config import default_params  # noqa: E402
from bcaca_mav.errors import NoPathError  # noqa: E402
from bcaca_mav.grid import GridMap, Scenario, load_movingai, load_movingai_scenarios  # noqa: E402
from bcaca_mav.planning import planners  # noqa: E402
from bcaca_mav.planning.moves import MoveRules, path_length, path_violation  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "movingai"
MISSION = REPO / "missions" / "classic_g20.yaml"
TOLERANCE_CELLS = 0.01
PLAIN = MoveRules(max_turn_deg=180)
TURN_90 = MoveRules(max_turn_deg=90)
#: Map name prefix -> the benchmark's map set.
SETS = (("AR", "bg512"), ("maze", "maze"), ("random", "random"), ("16room", "room"), ("32room", "room"),
        ("8room", "room"), ("64room", "room"))


def map_set(name: str) -> str:
    return next((s for prefix, s in SETS if name.startswith(prefix)), name)


def map_files(given: list[str]) -> list[Path]:
    out: list[Path] = []
    for item in given or [str(SHARED)]:
        p = Path(item)
        if p.is_dir():
            out.extend(sorted(p.glob("*.map")))
        elif p.suffix == ".map" and p.exists():
            out.append(p)
        else:
            raise SystemExit(f"bench/movingai.py: {p} is neither a .map file nor a folder of them")
    if not out:
        raise SystemExit(f"bench/movingai.py: no .map files in {', '.join(given or [str(SHARED)])}")
    return out


def chosen_scenarios(scen: tuple[Scenario, ...], buckets: int | None) -> list[Scenario]:
    """The first scenario of every bucket, or of ``buckets`` of them spread
    evenly (the longest and the shortest among them), longest first."""
    first: dict[int, Scenario] = {}
    for s in scen:
        first.setdefault(s.bucket, s)
    keys = sorted(first, reverse=True)
    if buckets is not None and buckets < len(keys):
        picks = np.unique(np.linspace(0, len(keys) - 1, buckets).round().astype(int))
        keys = [keys[i] for i in picks]
    return [first[k] for k in keys]


@dataclass
class Tally:
    """One planner under one rule set, over the scenarios."""

    runs: int = 0
    found: int = 0
    bad_paths: list[str] = field(default_factory=list)
    optimal: int = 0
    ratios: list[float] = field(default_factory=list)
    ants: int = 0
    lost: int = 0
    times: list[float] = field(default_factory=list)
    peak_mb: float = 0.0
    # Where the path has the exact path's length: runs with more turns than exact's.
    equal_length: int = 0
    more_turns: int = 0
    missed: list[str] = field(default_factory=list)
    lost_by_run: dict[tuple[str, int, int], int] = field(default_factory=dict)


def timed(call, repeats: int) -> tuple[object, float, float]:
    """(the last result, the best wall time of ``repeats`` calls, the largest peak RSS growth in MB)."""
    best, peak, out = math.inf, 0.0, None
    for _ in range(repeats):
        _reset_peak()
        before = _status_mb("VmRSS")
        t0 = time.perf_counter()
        out = call()
        best = min(best, time.perf_counter() - t0)
        peak = max(peak, _status_mb("VmHWM") - before)
    return out, best, peak


def pyastar2d_call(grid: GridMap, s: Scenario):
    import pyastar2d

    weights = np.where(grid.free, 1.0, np.inf).astype(np.float32)
    return lambda: pyastar2d.astar_path(weights, s.start, s.goal, allow_diagonal=True)


def pathfinding_call(grid: GridMap, s: Scenario):
    from pathfinding.core.diagonal_movement import DiagonalMovement
    from pathfinding.core.grid import Grid
    from pathfinding.finder.a_star import AStarFinder

    def call():
        pf = Grid(matrix=grid.free.astype(int).tolist())
        finder = AStarFinder(diagonal_movement=DiagonalMovement.only_when_no_obstacle)
        path, _ = finder.find_path(pf.node(s.start[1], s.start[0]), pf.node(s.goal[1], s.goal[0]), pf)
        return [(n.y, n.x) for n in path]

    return call


def check(grid: GridMap, s: Scenario, path, rules: MoveRules) -> str | None:
    """Why the path is not a path of the scenario under the rules, or None."""
    path = [tuple(int(v) for v in c) for c in path]
    if not path or path[0] != s.start or path[-1] != s.goal:
        return f"does not run from {s.start} to {s.goal}"
    return path_violation(grid, path, rules)


def run(files: list[Path], names: list[str], buckets: int | None, seeds: int, repeats: int,
        pathfinding_every: int) -> tuple[dict[tuple[str, str, str], Tally], dict[str, list[float]], int]:
    """Tallies per (map set, planner, rules), per-scenario time ratios to pyastar2d, scenario count."""
    tallies: dict[tuple[str, str, str], Tally] = {}
    ratios: dict[str, list[float]] = {"exact": [], "exact, turn 90": [], "pathfinding": []}
    registry = planners()
    tiny = GridMap(np.ones((4, 4), dtype=bool))
    for name in names:  # warm: numba's cache load is not in any timed call
        for rules in (PLAIN, TURN_90):
            registry[name](tiny, (0, 0), (3, 3), rules, default_params(name), np.random.default_rng(0))
    count = 0
    for f in files:
        grid = load_movingai(f)
        scen = chosen_scenarios(load_movingai_scenarios(f.with_name(f.name + ".scen")), buckets)
        group = map_set(grid.name)
        for i, s in enumerate(scen):
            count += 1
            label = f"{grid.name} bucket {s.bucket}"
            exact_path: dict[str, tuple[float, int]] = {}
            _, ref_s, peak = timed(pyastar2d_call(grid, s), repeats)
            t = tallies.setdefault((group, "pyastar2d", "none (cuts corners)"), Tally())
            t.runs += 1
            t.found += 1
            t.times.append(ref_s)
            t.peak_mb = max(t.peak_mb, peak)
            if i % pathfinding_every == 0:
                path, secs, peak = timed(pathfinding_call(grid, s), 1)
                t = tallies.setdefault((group, "pathfinding", "none"), Tally())
                record(t, grid, s, path, PLAIN, secs, peak, label)
                ratios["pathfinding"].append(secs / ref_s)
            for name in names:
                for rules, rules_name in ((PLAIN, "none"), (TURN_90, "turn 90")):
                    if rules is TURN_90 and name != "exact":
                        continue
                    key = (group, name, rules_name)
                    t = tallies.setdefault(key, Tally())
                    runs = range(1) if name == "exact" else range(seeds)
                    for seed in runs:
                        def call(name=name, rules=rules, seed=seed, grid=grid, s=s):
                            try:
                                return registry[name](grid, s.start, s.goal, rules, default_params(name),
                                                      np.random.default_rng(seed))
                            except NoPathError:
                                return None
                        result, secs, peak = timed(call, repeats if name == "exact" else 1)
                        path = result.path if result is not None and result.success else ()
                        record(t, grid, s, path, rules, secs, peak, label, compare=rules is PLAIN)
                        if result is not None:
                            t.ants += result.ants_total
                            t.lost += result.ants_lost
                            t.lost_by_run[(label, seed, 0)] = result.ants_lost
                        if name == "exact" and path:
                            exact_path[rules_name] = (result.length_cells, result.turns)
                            ratios["exact" if rules is PLAIN else "exact, turn 90"].append(secs / ref_s)
                        elif path and rules_name in exact_path:
                            best, turns = exact_path[rules_name]
                            if abs(result.length_cells - best) < 1e-6:
                                t.equal_length += 1
                                t.more_turns += result.turns > turns
            print(f"{label}: done", file=sys.stderr, flush=True)
    return tallies, ratios, count


def record(t: Tally, grid: GridMap, s: Scenario, path, rules: MoveRules, secs: float, peak: float, label: str,
           compare: bool = True) -> None:
    t.runs += 1
    t.times.append(secs)
    t.peak_mb = max(t.peak_mb, peak)
    if path is None or len(path) == 0:
        t.missed.append(label)
        return
    why = check(grid, s, path, rules)
    if why is not None:
        t.bad_paths.append(f"{label}: {why}")
        return
    t.found += 1
    if compare:
        length = path_length([tuple(c) for c in path])
        # Within the files' rounding a path is optimal: its ratio is 1, not the rounding's.
        optimal = abs(length - s.optimal_length_cells) <= TOLERANCE_CELLS + 1e-9
        t.ratios.append(1.0 if optimal or not s.optimal_length_cells else length / s.optimal_length_cells)
        t.optimal += optimal


def fmt_median(values: list[float], spec: str) -> str:
    return format(statistics.median(values), spec) if values else "-"


def results_table(tallies: dict[tuple[str, str, str], Tally]) -> list[str]:
    lines = [
        "| maps | planner | turn limit | found | paths that break a rule | = optimum | best / optimum: median, max "
        "| ants lost % | same length as exact, more turns | wall ms (median) | peak MB |",
        "|---|---|---|---:|---:|---:|---|---:|---:|---:|---:|",
    ]
    for (group, name, rules), t in sorted(tallies.items()):
        optimum = f"{t.optimal}/{t.runs}" if rules != "turn 90" and name != "pyastar2d" else "-"
        ratio = f"{fmt_median(t.ratios, '.4f')}, {max(t.ratios):.4f}" if t.ratios and name != "pyastar2d" else "-"
        lost = f"{100 * t.lost / t.ants:.2f}" if t.ants else "-"
        turns = f"{t.more_turns} of {t.equal_length}" if name not in ("exact", "pyastar2d", "pathfinding") else "-"
        lines.append(
            f"| {group} | {name} | {rules} | {t.found}/{t.runs} | {len(t.bad_paths)} | {optimum} | {ratio} | {lost} "
            f"| {turns} | {1000 * statistics.median(t.times):.1f} | {t.peak_mb:.0f} |"
        )
    return lines


def merged(tallies: dict[tuple[str, str, str], Tally], name: str, rules: str = "none") -> Tally:
    out = Tally()
    for (_, n, r), t in tallies.items():
        if n == name and r == rules:
            out.runs += t.runs
            out.found += t.found
            out.optimal += t.optimal
            out.bad_paths += t.bad_paths
            out.ratios += t.ratios
            out.ants += t.ants
            out.lost += t.lost
            out.equal_length += t.equal_length
            out.more_turns += t.more_turns
            out.missed += t.missed
            out.lost_by_run.update(t.lost_by_run)
    return out


def start_up() -> dict[str, float]:
    """Fresh processes: the first and second exact plan of the bundled 20 x 20
    mission in one, and the wall time of `bcaca-mav plan` of it."""
    code = (
        "import time; t0 = time.perf_counter()\n"
        "import numpy as np\n"
        "from bcaca_mav.config import load_mission\n"
        "from bcaca_mav.planning import planners\n"
        f"cfg = load_mission({str(MISSION)!r}); plan = planners()['exact']\n"
        "t1 = time.perf_counter(); plan(cfg.grid, cfg.start, cfg.goal, cfg.rules, None, None)\n"
        "t2 = time.perf_counter(); plan(cfg.grid, cfg.start, cfg.goal, cfg.rules, None, None)\n"
        "t3 = time.perf_counter(); print(t1 - t0, t2 - t1, t3 - t2)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    imports, first, second = (float(v) for v in out.stdout.split())
    cli = Path(sys.executable).with_name("bcaca-mav")
    command = [str(cli)] if cli.exists() else [sys.executable, "-m", "bcaca_mav"]
    walls = []
    for planner in ("exact", "bcaca"):
        t0 = time.perf_counter()
        subprocess.run(command + ["plan", str(MISSION), "--planner", planner], capture_output=True, env=env, check=True)
        walls.append(time.perf_counter() - t0)
    return {"imports_s": imports, "first_s": first, "second_s": second, "cli_exact_s": walls[0], "cli_bcaca_s": walls[1]}


def targets(tallies: dict[tuple[str, str, str], Tally], ratios: dict[str, list[float]],
            boot: dict[str, float] | None) -> list[str]:
    lines = ["| target | measured | met |", "|---|---|---|"]

    def add(what: str, measured: str, ok: bool) -> None:
        lines.append(f"| {what} | {measured} | {'yes' if ok else 'no'} |")

    ex = merged(tallies, "exact")
    add("exact equals the published optimum", f"{ex.optimal} of {ex.runs}", ex.optimal == ex.runs)
    col = merged(tallies, "bcaca")
    if col.runs:
        add("bcaca: every scenario found", f"{col.found} of {col.runs}" + (f" (missed: {', '.join(col.missed[:4])})"
            if col.missed else ""), col.found == col.runs)
        share = 100 * col.lost / col.ants if col.ants else math.nan
        add("bcaca: at most 2 % of the ants lost over all runs", f"{share:.2f} % ({col.lost} of {col.ants})", share <= 2)
        if col.ratios:
            med, worst = statistics.median(col.ratios), max(col.ratios)
            add("bcaca: median best / optimum <= 1.01", f"{med:.4f}", med <= 1.01)
            add("bcaca: max best / optimum <= 1.05", f"{worst:.4f}", worst <= 1.05)
        add("bcaca: no more turns than exact where the length is the same",
            f"more turns in {col.more_turns} of {col.equal_length}", col.more_turns == 0)
        aca = merged(tallies, "aca")
        if aca.runs:
            pairs = [(n, aca.lost_by_run[k]) for k, n in col.lost_by_run.items() if k in aca.lost_by_run]
            fewer = sum(n < theirs for n, theirs in pairs)
            both_none = sum(n == 0 == theirs for n, theirs in pairs)
            add("bcaca: fewer ants lost than aca in every run", f"fewer in {fewer} of {len(pairs)}, "
                f"none lost by either in {both_none}", fewer + both_none == len(pairs))
    for key, limit in (("exact", 1.0), ("exact, turn 90", 2.0)):
        if ratios[key]:
            med = statistics.median(ratios[key])
            add(f"{key}: time / pyastar2d's, median <= {limit:g}",
                f"{med:.2f} (max {max(ratios[key]):.2f})", med <= limit)
    if boot is not None:
        extra = boot["first_s"] - boot["second_s"]
        add("first exact plan in a fresh process <= 0.3 s above the next",
            f"{extra:.3f} s ({boot['first_s']:.3f} s, then {boot['second_s'] * 1000:.1f} ms; imports {boot['imports_s']:.2f} s)",
            extra <= 0.3)
        add("`bcaca-mav plan` of a 20 x 20 mission < 0.6 s wall",
            f"exact {boot['cli_exact_s']:.2f} s, bcaca {boot['cli_bcaca_s']:.2f} s",
            max(boot["cli_exact_s"], boot["cli_bcaca_s"]) < 0.6)
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("maps", nargs="*", help=f".map files or folders of them (default {SHARED})")
    ap.add_argument("--buckets", type=int, default=None, help="length buckets per map, spread evenly (default: all)")
    ap.add_argument("--planners", default="exact,bcaca,aca,bcaca-guided,bcaca-paper",
                    help="comma-separated planners (default: all)")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per scenario for the colonies (default 1)")
    ap.add_argument("--repeats", type=int, default=3, help="exact and pyastar2d: the best of this many calls (default 3)")
    ap.add_argument("--pathfinding-every", type=int, default=1,
                    help="python-pathfinding on every N-th scenario of a map (it is slow; default 1)")
    ap.add_argument("--no-start-up", action="store_true", help="skip the fresh-process start-up measurements")
    args = ap.parse_args(argv)
    names = args.planners.split(",")
    unknown = [n for n in names if n not in planners()]
    if unknown:
        raise SystemExit(f"--planners: unknown {', '.join(unknown)}; known: {', '.join(planners())}")
    files = map_files(args.maps)
    load = os.getloadavg()[0]
    tallies, ratios, count = run(files, names, args.buckets, args.seeds, args.repeats, max(1, args.pathfinding_every))
    boot = None if args.no_start_up else start_up()
    import resource

    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{len(files)} maps, {count} scenarios; load average {load:.1f} at the start; peak RSS of the process "
          f"{peak_mb:.0f} MB.\n")
    print("\n".join(results_table(tallies)))
    print()
    print("\n".join(targets(tallies, ratios, boot)))
    bad = [b for t in tallies.values() for b in t.bad_paths]
    if bad:
        print("\nPaths that break a rule:\n" + "\n".join(f"- {b}" for b in bad[:20]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
