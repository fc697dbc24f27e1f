# ruff: noqa: E402
"""Flyability benchmark: plan, build and fly every bundled mission and generated
maps with concave obstacles, as a copter and as a plane, on the bundled
simulator's flight model; prints Markdown tables.

    python bench/flyability.py [--maps N] [--seed S] [--planner exact] [--exact256]

Each mission is planned under the vehicle's move rules (turn room, takeoff run,
final approach, clearance), built (any-angle legs, predicted track, checks) and
flown by ``sim.vehicle`` (the simulator's vehicle and mission runner, stepped
directly at 50 Hz of simulated time and sampled at 10 Hz, so that the track is
dense at any speed; `bcaca-mav fly` flies the same model over MAVLink).
Columns: missions flown and refused; obstacle or off-map cells the flown track
entered (target 0); the closest approach of a flown sample to an obstacle or
the map's edge against the clearance margin; the largest distance from a flown
sample to the predicted track (target under one cell); planned (grid path),
predicted and flown length; waypoints per mission now and as built before
(grid turn points of the path planned without the vehicle's rules); planning
time. Copters fly the maps on 10 m cells, planes on 50 m cells. Planning and
the predicted track keep the clearance margin plus the prediction's known
error (the vehicle's track_error_m: 1.5 waypoint radii near a copter's
corners, a tenth of a plane's turn radius anywhere), so that the flown track
keeps the margin itself; a plane that has no room for a straight final
approach lands by a loiter-down.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

# bench/sim.py would hide the simulator package of the same name.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from bcaca_mav.config import GeoConfig, MissionConfig, VehicleConfig, flight_rules, load_mission
from bcaca_mav.errors import NoPathError, TurnLimitError, UnflyableError
from bcaca_mav.geo import geodetic2cell
from bcaca_mav.grid import GridMap
from bcaca_mav.mission.build import build_mission, flight_plan, waypoints_from_path
from bcaca_mav.mission.obstacles import MapObstacles, cell_xy
from bcaca_mav.mission.track import compare_tracks
from bcaca_mav.planning import plan
from bcaca_mav.planning.exact import shortest_path
from bcaca_mav.planning.moves import MoveRules
from bcaca_mav.planning.params import ExactParams
from bcaca_mav.vehicle import CopterKinematics, PlaneKinematics
from bcaca_mav.workflow import obstacle_cells_on_track, runway_heading_deg
from sim.geo import LocalFrame
from sim.items import MissionItem as SimItem
from sim.items import VehicleType
from sim.vehicle import MissionRunner, Vehicle

REPO = Path(__file__).resolve().parents[1]
CANBERRA = dict(origin_lat_deg=-35.363261, origin_lon_deg=149.165230, origin_alt_m=584.0)


@dataclass
class Outcome:
    name: str
    vehicle: str
    refused: str = ""
    entered: int = 0
    closest_m: float = math.nan
    margin_m: float = 0.0
    deviation_m: float = math.nan
    cell_m: float = 10.0
    planned_m: float = math.nan
    predicted_m: float = math.nan
    flown_m: float = math.nan
    waypoints: int = 0
    waypoints_before: int = 0
    plan_s: float = 0.0
    loiter_down: bool = False


def as_vehicle(config: MissionConfig, vehicle_type: str, cell_m: float) -> MissionConfig:
    """The mission for a copter or a plane with that vehicle's defaults, on cells of ``cell_m``."""
    assert config.geo is not None
    geo = replace(config.geo, cell_size_m=cell_m)
    if vehicle_type == "plane":
        k = PlaneKinematics()
        vehicle = VehicleConfig(
            vehicle_type="plane",
            cruise_speed_m_s=k.cruise_speed_m_s,
            takeoff_alt_m=40.0,
            cruise_alt_m=40.0,
            clearance_margin_m=0.4 * cell_m,
            end_action="LAND",
            max_turn_deg=float(config.rules.max_turn_deg),
            kinematics=replace(k, takeoff_alt_m=40.0),
        )
    else:
        vehicle = VehicleConfig(
            vehicle_type="copter",
            end_action="LAND",
            max_turn_deg=float(config.rules.max_turn_deg),
            clearance_margin_m=2.0,
            kinematics=CopterKinematics(),
        )
    base = MoveRules(
        max_turn_deg=config.rules.max_turn_deg,
        corner_cutting=config.rules.corner_cutting,
        start_heading=config.rules.start_heading,
    )
    rules = flight_rules(base, vehicle, cell_m, config.grid, config.goal)
    return replace(config, geo=geo, vehicle=vehicle, rules=rules)


def fly_direct(config: MissionConfig, mission) -> list[tuple[float, float, float]]:
    """Fly the mission with the simulator's vehicle model; (lat, lon, alt) at 10 Hz."""
    home = mission.home
    vtype = VehicleType.PLANE if config.vehicle.vehicle_type == "plane" else VehicleType.COPTER
    v = Vehicle(vtype, LocalFrame(*home))
    v.heading_rad = math.radians(runway_heading_deg(mission))
    items = [
        SimItem(
            seq=i,
            frame=it.frame,
            command=it.command,
            current=0,
            autocontinue=1,
            param1=it.param1,
            param2=it.param2,
            param3=it.param3,
            param4=it.param4,
            x=it.x,
            y=it.y,
            z=it.z,
            mission_type=0,
        )
        for i, it in enumerate(mission.items)
    ]
    runner = MissionRunner(v, items, 1, 1)
    track = []
    dt, t = 0.02, 0.0
    while t < 3600.0:
        runner.step(dt)
        t += dt
        if int(round(t / dt)) % 5 == 0:
            lat, lon = v.position_deg
            track.append((lat, lon, v.up_m))
        if runner.complete and runner.task is None:
            break
    return track


def why_no_path(config: MissionConfig) -> str:
    """Which of the vehicle's rules leaves no path: the first whose removal finds one."""
    r = config.rules
    k = config.vehicle.kinematics
    cell = config.geo.cell_size_m
    tries = [
        (
            replace(r, goal_room_cells=0.0, goal_headings=None),
            f"no straight final leg of {r.goal_room_cells * cell:.0f} m into the goal with room to roll out",
        ),
        (replace(r, start_room_cells=0.0), f"no straight takeoff run of {r.start_room_cells * cell:.0f} m"),
        (
            replace(r, start_room_cells=0.0, goal_room_cells=0.0, goal_headings=None),
            "no room for both the takeoff run and the final approach",
        ),
        (replace(r, clearance_cells=0.0), f"no way {config.vehicle.clearance_margin_m:g} m clear of obstacles"),
        (
            replace(r, turn_room_cells=None, start_room_cells=0.0, goal_room_cells=0.0, goal_headings=None),
            f"legs too short for turns of radius {getattr(k, 'turn_radius_m', 0.0):.0f} m",
        ),
    ]
    for rules, why in tries:
        try:
            shortest_path(config.grid, config.start, config.goal, rules)
            return f"no path: {why}"
        except NoPathError:
            continue
    return "no path under the turn limit"


def evaluate(name: str, config: MissionConfig, planner: str) -> Outcome:
    out = Outcome(name, config.vehicle.vehicle_type, margin_m=config.vehicle.clearance_margin_m, cell_m=config.geo.cell_size_m)
    base = MoveRules(
        max_turn_deg=config.rules.max_turn_deg,
        corner_cutting=config.rules.corner_cutting,
        start_heading=config.rules.start_heading,
    )
    try:
        before, _ = shortest_path(config.grid, config.start, config.goal, base)
        out.waypoints_before = len(waypoints_from_path(before)) - 1
    except NoPathError:
        pass
    t0 = time.perf_counter()
    try:
        result = plan(
            planner,
            config.grid,
            config.start,
            config.goal,
            config.rules,
            ExactParams() if planner == "exact" else config.params,
            np.random.default_rng(1),
        )
    except NoPathError:
        out.plan_s = time.perf_counter() - t0
        out.refused = why_no_path(config)
        return out
    out.plan_s = time.perf_counter() - t0
    if not result.success:
        out.refused = "no path found"
        return out
    out.planned_m = result.length_cells * config.geo.cell_size_m
    try:
        mission = build_mission(config, result)
    except (UnflyableError, TurnLimitError) as e:
        out.refused = str(e).split(": ", 1)[-1][:110]
        return out
    fp = flight_plan(config, result)
    out.waypoints = len(fp.cells) - 1
    out.loiter_down = fp.track.loiter is not None
    track = fly_direct(config, mission)
    out.entered = len(obstacle_cells_on_track(config, track))
    lat = np.array([p[0] for p in track])
    lon = np.array([p[1] for p in track])
    rows, cols = geodetic2cell(lat, lon, config.geo, config.grid.shape, fractional=True)
    flown = cell_xy(np.column_stack([rows, cols]), config.geo.cell_size_m)
    obstacles = MapObstacles.from_grid(config.grid, config.geo.cell_size_m, config.vehicle.clearance_margin_m)
    cmp = compare_tracks(flown, fp.track, obstacles)
    out.closest_m, out.deviation_m = cmp.closest_approach_m, cmp.max_deviation_m
    out.predicted_m, out.flown_m = cmp.predicted_length_m, cmp.flown_length_m
    return out


def concave_map(rng: np.random.Generator, size: int = 32) -> tuple[GridMap, tuple[int, int], tuple[int, int]]:
    """2 to 4 U-shaped obstacles (open on a random side) and a few blocks; start
    near the bottom-left corner, goal near the top-right."""
    free = np.ones((size, size), dtype=bool)
    for _ in range(int(rng.integers(2, 5))):
        h, w = int(rng.integers(6, 12)), int(rng.integers(6, 12))
        r, c = int(rng.integers(3, size - h - 3)), int(rng.integers(3, size - w - 3))
        t = 1
        free[r : r + h, c : c + t] = False
        free[r : r + h, c + w - t : c + w] = False
        side = int(rng.integers(0, 2))
        free[(r if side else r + h - t) : (r + t if side else r + h), c : c + w] = False
        if rng.random() < 0.5:
            free[r : r + h, c : c + w] = free[r : r + h, c : c + w].T[:h, :w] if h == w else free[r : r + h, c : c + w]
    for _ in range(int(rng.integers(0, 4))):
        r, c = int(rng.integers(0, size - 2)), int(rng.integers(0, size - 2))
        free[r : r + 2, c : c + 2] = False
    start, goal = (size - 3, 2), (2, size - 3)
    free[size - 6 :, :8] = True  # an open field at the start and at the goal
    free[:6, size - 8 :] = True
    return GridMap(free, name="concave"), start, goal


def generated(n: int, seed: int) -> list[tuple[str, MissionConfig]]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        grid, start, goal = concave_map(rng)
        try:
            shortest_path(grid, start, goal, MoveRules(max_turn_deg=90))
        except NoPathError:
            continue
        config = MissionConfig(
            source=f"concave{len(out)}",
            grid=grid,
            start=start,
            goal=goal,
            rules=MoveRules(max_turn_deg=90),
            planner="exact",
            params=ExactParams(),
            seed=None,
            geo=GeoConfig(**CANBERRA, cell_size_m=10.0),
            vehicle=VehicleConfig(),
        )
        out.append((f"concave{len(out)}", config))
    return out


def fmt(x: float, digits: int = 1) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def summary_row(label: str, outs: list[Outcome]) -> str:
    flown = [o for o in outs if not o.refused]
    if not flown:
        return f"| {label} | 0 | {len(outs)} | - | - | - | - | - | - | - |"
    worst_clear = min(flown, key=lambda o: o.closest_m - o.margin_m)
    worst_dev = max(flown, key=lambda o: o.deviation_m / o.cell_m)
    ratio = statistics.median(o.flown_m / o.planned_m for o in flown)
    pred = statistics.median(o.predicted_m / o.planned_m for o in flown)
    wps = statistics.median(o.waypoints for o in flown)
    before = statistics.median(o.waypoints_before for o in flown)
    times = [o.plan_s for o in outs if o.plan_s > 0]
    return (
        f"| {label} | {len(flown)} | {len(outs) - len(flown)} | {sum(o.entered for o in flown)} | "
        f"{fmt(worst_clear.closest_m)} (margin {worst_clear.margin_m:g}) | "
        f"{fmt(worst_dev.deviation_m)} ({worst_dev.deviation_m / worst_dev.cell_m:.2f} cell) | "
        f"{pred:.3f} / {ratio:.3f} | {wps:g} / {before:g} | "
        f"{1000 * statistics.median(times):.0f} / {1000 * max(times):.0f} |"
    )


def exact256() -> None:
    """Exact on 256 x 256 with the turn-room state: a copter whose 6 m waypoint radius
    on 10 m cells asks 0.6 cells each side of a turn, and a plane on 50 m cells."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_planners", REPO / "bench" / "planners.py")
    planners_bench = importlib.util.module_from_spec(spec)
    sys.modules["bench_planners"] = planners_bench
    spec.loader.exec_module(planners_bench)
    random_case = planners_bench.random_case

    case = random_case(256)
    problem = case.problems[0]
    start, goal = problem.start, problem.goal
    print("| map | rules | length (cells) | time (s) |")
    print("|---|---|---|---|")
    for label, rules in (
        ("turn 90", MoveRules(max_turn_deg=90)),
        ("turn 90 + room 0.6 cells a side", MoveRules(max_turn_deg=90, turn_room_cells=(0.6,) * 4)),
    ):
        shortest_path(problem.grid, start, goal, rules)  # warm the per-map move lists
        t0 = time.perf_counter()
        _, length = shortest_path(problem.grid, start, goal, rules)
        print(f"| {case.name} | {label} | {length:.2f} | {time.perf_counter() - t0:.3f} |")
    grid, s, g = concave_map(np.random.default_rng(5), 256)
    vehicle = VehicleConfig(
        vehicle_type="plane", kinematics=PlaneKinematics(), end_action="LAND", clearance_margin_m=20.0, cruise_alt_m=40.0
    )
    rules = flight_rules(MoveRules(max_turn_deg=90), vehicle, 50.0, grid, g)
    for label, r in (("turn 90", MoveRules(max_turn_deg=90)), ("plane on 50 m cells", rules)):
        try:
            shortest_path(grid, s, g, r)
            t0 = time.perf_counter()
            _, length = shortest_path(grid, s, g, r)
            print(f"| concave256 | {label} | {length:.2f} | {time.perf_counter() - t0:.3f} |")
        except NoPathError:
            print(f"| concave256 | {label} | no path | - |")


def picture(mission_file: Path, out: Path, planner: str) -> None:
    from bcaca_mav.mission.obstacles import xy_cell
    from bcaca_mav.mission.picture import draw_plan

    config = load_mission(mission_file)
    result = plan(
        planner,
        config.grid,
        config.start,
        config.goal,
        config.rules,
        ExactParams() if planner == "exact" else config.params,
        np.random.default_rng(1),
    )
    mission = build_mission(config, result)
    fp = flight_plan(config, result)
    track = fly_direct(config, mission)
    rows, cols = geodetic2cell(
        np.array([p[0] for p in track]), np.array([p[1] for p in track]), config.geo, config.grid.shape, fractional=True
    )
    written = draw_plan(
        out,
        config.grid,
        result,
        mission,
        start=config.start,
        goal=config.goal,
        waypoints=fp.cells,
        track_cells=xy_cell(fp.track.points_xy, config.geo.cell_size_m),
        flown_cells=np.column_stack([rows, cols]),
    )
    print("wrote", " ".join(map(str, written)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=int, default=40, help="generated concave maps (default 40)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planner", default="exact", help="planner for every mission (default exact)")
    ap.add_argument("--exact256", action="store_true", help="only time exact on 256 x 256 maps")
    ap.add_argument(
        "--picture", nargs=2, metavar=("MISSION", "PNG"), help="only draw one mission's predicted track against the flown one"
    )
    args = ap.parse_args(argv)
    if args.exact256:
        exact256()
        return 0
    if args.picture:
        picture(Path(args.picture[0]), Path(args.picture[1]), args.planner)
        return 0
    bundled: list[Outcome] = []
    for path in sorted((REPO / "missions").glob("*.yaml")):
        config = load_mission(path)
        is_plane = config.vehicle.vehicle_type == "plane"
        # As written, and as the other vehicle (a plane on 50 m cells, a copter on 10 m).
        bundled.append(evaluate(path.stem, config, args.planner))
        other = as_vehicle(config, "copter" if is_plane else "plane", 10.0 if is_plane else 50.0)
        bundled.append(evaluate(path.stem + (" as copter" if is_plane else " as plane, 50 m"), other, args.planner))
        if not is_plane:
            same_cells = as_vehicle(config, "plane", config.geo.cell_size_m)
            bundled.append(evaluate(path.stem + f" as plane, {config.geo.cell_size_m:g} m", same_cells, args.planner))
    maps = generated(args.maps, args.seed)
    copters = [evaluate(n, as_vehicle(c, "copter", 10.0), args.planner) for n, c in maps]
    planes = [evaluate(n, as_vehicle(c, "plane", 50.0), args.planner) for n, c in maps]

    print(
        "| missions | flown | refused | cells entered | closest approach m | largest predicted-flown m | "
        "predicted / flown length (x planned) | waypoints now / before | planning ms median / max |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print(summary_row("bundled, as written and as the other vehicle", bundled))
    print(summary_row(f"{args.maps} concave maps, copter, 10 m cells", copters))
    print(summary_row(f"{args.maps} concave maps, plane, 50 m cells", planes))
    print()
    print(
        "| mission | vehicle | result | cells entered | closest m (margin) | predicted-flown m | "
        "planned / predicted / flown m | waypoints now / before | planning ms |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for o in bundled:
        if o.refused:
            print(f"| {o.name} | {o.vehicle} | refused: {o.refused} | | | | | | {1000 * o.plan_s:.0f} |")
        else:
            result = "flown, loiter-down landing" if o.loiter_down else "flown"
            print(
                f"| {o.name} | {o.vehicle} | {result} | {o.entered} | {fmt(o.closest_m)} ({o.margin_m:g}) | "
                f"{fmt(o.deviation_m)} | {o.planned_m:.0f} / {o.predicted_m:.0f} / {o.flown_m:.0f} | "
                f"{o.waypoints} / {o.waypoints_before} | {1000 * o.plan_s:.0f} |"
            )
    refused = [o for o in copters + planes if o.refused]
    if refused:
        print()
        print("Generated maps refused:")
        for o in refused:
            print(f"- {o.name} ({o.vehicle}): {o.refused}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
