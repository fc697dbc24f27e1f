"""The composed jobs: config -> plan -> mission -> export / upload / fly.

What a library user calls, and what the CLI calls; nothing here prints.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.config import MissionConfig, load_mission
from bcaca_mav.errors import ConfigError, NoPathError, UnflyableError
from bcaca_mav.geo import cell2geodetic, geodetic2cell
from bcaca_mav.link.bridge import Bridge, FlightEvent, FlightReport, OnFailure, TransferProgress, UploadReport
from bcaca_mav.link.plan_cache import PlanCache
from bcaca_mav.mission.build import build_mission, flight_plan
from bcaca_mav.mission.formats.geojson import write_geojson
from bcaca_mav.mission.formats.plan import write_plan
from bcaca_mav.mission.formats.wpl import write_wpl
from bcaca_mav.mission.geometry import map_geometry
from bcaca_mav.mission.items import Firmware, Mission
from bcaca_mav.mission.obstacles import MapObstacles, cell_xy, xy_cell
from bcaca_mav.mission.picture import draw_plan
from bcaca_mav.mission.summary import read_mission_file
from bcaca_mav.mission.track import TrackComparison, compare_tracks
from bcaca_mav.planning import plan
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.preflight import Finding, check_mission
from bcaca_mav.vehicle_check import VehicleFit, fit_to_vehicle, vehicle_kind
from bcaca_mav.vehicle_params import names_to_read

log = logging.getLogger(__name__)


def plan_mission(config: MissionConfig) -> PlanResult:
    """Run the configured planner with the configured seed. A colony run that
    ends with no ant at the goal returns success=False (callers decide)."""
    rng = np.random.default_rng(config.seed)
    log.info("planning %s with %s (seed %s)", config.source, config.planner, config.seed)
    try:
        result = plan(config.planner, config.grid, config.start, config.goal, config.rules,
                      config.params, rng)
    except NoPathError as e:
        raise NoPathError(f"{config.source}: {e}") from None
    return replace(result, seed=config.seed)


def require_path(result: PlanResult, config: MissionConfig) -> PlanResult:
    if not result.success:
        raise NoPathError(f"{config.source}: planner {result.planner} found no path from "
                          f"{list(config.start)} to {list(config.goal)}{result.ants_lost_note}")
    return result


EXPORT_FORMATS = ("plan", "waypoints", "geojson", "png")


def export_mission(config: MissionConfig, fmt: str, out: str | Path, *, fence: bool = False,
                   result: PlanResult | None = None) -> list[Path]:
    """Plan (unless ``result`` is given), build the mission and write it as
    ``fmt``; the files written. ``fence`` adds the geofence (map boundary
    included, obstacles excluded). A picture needs no geo section; the other
    formats do (ConfigError), and all refuse a path that turns more sharply
    than the vehicle may (TurnLimitError)."""
    if fmt not in EXPORT_FORMATS:
        raise ConfigError(f"--format must be one of {', '.join(EXPORT_FORMATS)}, got {fmt!r}")
    if result is None:
        result = require_path(plan_mission(config), config)
    else:
        require_path(result, config)
    out = Path(out)
    if fmt == "png":
        if config.geo is None:
            return draw_plan(out, config.grid, result, None, start=config.start, goal=config.goal)
        mission = build_mission(config, result, fence=fence)
        legs = flight_plan(config, result)
        return draw_plan(out, config.grid, result, mission, start=config.start, goal=config.goal,
                         waypoints=legs.cells, track_cells=xy_cell(legs.track.points_xy, config.geo.cell_size_m))
    mission = build_mission(config, result, fence=fence)
    if fmt == "plan":
        return write_plan(mission, out, vehicle_type=config.vehicle.vehicle_type)
    if fmt == "waypoints":
        return write_wpl(mission, out)
    return write_geojson(mission, out, map_geometry(config, result))


# -- the vehicle side: upload, download, clear, fly ------------------------------------

#: Speed-up of the bundled simulator when `fly` starts it itself. Faster, a stall
#: of the machine of a tenth of a second would leave seconds of the flight without
#: a position, and the track unchecked (MAX_TRACK_GAP_S).
DEFAULT_SIM_SPEEDUP = 20.0


def build_from_config(config: MissionConfig, *, fence: bool = False) -> tuple[PlanResult, Mission]:
    """Plan and build: the path and the waypoint mission it becomes."""
    if config.geo is None:
        raise ConfigError(f"{config.source}: a mission for a vehicle needs a geo section "
                          "(origin lat_deg/lon_deg/alt_m and cell_size_m)")
    result = require_path(plan_mission(config), config)
    return result, build_mission(config, result, fence=fence)


def mission_from_file(path: str | Path, *, fence: bool = False, planner: str | None = None,
                      seed: int | None = None) -> Mission:
    """A mission to upload: planned from a mission file (.yaml), or read from a
    .plan or .waypoints file as it is (fence and rally included if the file has them,
    and kept only with ``fence``; rally points always go along)."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        return build_from_config(load_mission(path, planner=planner, seed=seed), fence=fence)[1]
    if path.suffix.lower() not in (".plan", ".waypoints", ".txt"):
        raise ConfigError(f"{path}: upload takes a mission file (.yaml), a .plan or a .waypoints file")
    mission = read_mission_file(path)
    return mission if fence else replace(mission, fence=())


def connect(url: str, *, timeout_s: float = 10.0, signing_key: str | None = None, baud: int = 57600,
            fast_recovery: bool | None = None, allow_remote: bool = False, target_system: int | None = None,
            target_component: int | None = None, plan_cache: PlanCache | None = None) -> Bridge:
    """``target_system`` / ``target_component`` pick one vehicle on a link that carries several.
    ``fast_recovery``: None times transfers as the firmware tolerates, False the spec's timing
    (Bridge.connect); ``plan_cache``: plans known on the vehicle (default: this session's)."""
    return Bridge.connect(url, timeout_s=timeout_s, signing_key=signing_key, baud=baud,
                          fast_recovery=fast_recovery, allow_remote=allow_remote,
                          target_system=target_system, target_component=target_component, plan_cache=plan_cache)


#: The bundled simulator's speed-up range (sim.SimulatorConfig checks the same).
SIM_SPEEDUP_RANGE = (0.01, 10000.0)
#: How long `fly` waits for the vehicle to become armable (ArduCopter SITL at
#: SPEEDUP=1 refuses with "PreArm: ..." for some 23 s after boot).
DEFAULT_ARM_TIMEOUT_S = 30.0
#: A flight with a longer stretch than this without a position (vehicle clock,
#: take-off to landing) was not checked against the obstacles. Between samples
#: the check follows the straight line, which is what the vehicle flies between
#: turns; 5 s at 10 m/s is one short leg. A simulator that caps its telemetry at a
#: wall rate (bcaca-sim: 10 Hz) sends a position every 2 s at 20x.
MAX_TRACK_GAP_S = 5.0


@dataclass(frozen=True)
class FlyReport:
    """The whole job: the plan, the mission, the upload and the flight.

    obstacle_cells_entered: cells of the map, in the order first entered, that
    the flown track passed over and that are obstacles (or off the map). The
    track is checked between samples too, at a quarter of a cell; it counts as
    checked only when it covers the flight (``track_problem`` says why not).
    fence_breaches: what the vehicle reported (STATUSTEXT, FENCE_STATUS), or the
    bundled simulator recorded.
    """

    result: PlanResult
    mission: Mission
    upload: UploadReport
    flight: FlightReport
    waypoints_total: int
    obstacle_cells_entered: tuple[tuple[int, int], ...]
    fence_breaches: tuple[str, ...]
    track_problem: str = ""
    comparison: TrackComparison | None = None  # the flown track against the predicted one
    fit: VehicleFit | None = None  # what the vehicle's parameters, position and rules made of the mission

    @property
    def track_checked(self) -> bool:
        return not self.track_problem

    @property
    def stayed_clear(self) -> bool:
        """The track covers the flight and stayed out of every obstacle cell."""
        return self.track_checked and not self.obstacle_cells_entered

    @property
    def ok(self) -> bool:
        """The flight ended as planned, and that was checked."""
        f = self.flight
        return f.mission_completed and f.landed and not f.timed_out and self.stayed_clear and not self.fence_breaches


def track_problem(flight: FlightReport, max_gap_s: float = MAX_TRACK_GAP_S) -> str:
    """Why the flown track cannot be checked against the map ("" when it can)."""
    gap_s = flight.largest_track_gap_s
    if gap_s is None:
        return "the vehicle sent no position"
    if len(flight.track) < 2:
        return "the vehicle sent a single position"
    if gap_s > max_gap_s:
        return f"the track has a {gap_s:.1f} s gap in flight (vehicle clock; at most {max_gap_s:g} s checks)"
    return ""


def fly(config: MissionConfig, *, connect_url: str | None = None, fence: bool = False,
        speedup: float = DEFAULT_SIM_SPEEDUP, signing_key: str | None = None, timeout_s: float = 600.0,
        fast_recovery: bool | None = None, heartbeat_timeout_s: float = 10.0, baud: int = 57600,
        allow_remote: bool = False, arm_timeout_s: float = DEFAULT_ARM_TIMEOUT_S, verify: bool = True,
        on_upload: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE, target_system: int | None = None,
        target_component: int | None = None,
        on_flight: Callable[[FlightEvent], None] | None = None,
        result: PlanResult | None = None, mission: Mission | None = None,
        set_params: Sequence[tuple[str, float]] = (), from_vehicle: bool = False,
        on_fit: Callable[[VehicleFit], None] | None = None, sim_params: dict[str, float] | None = None,
        sim_home: tuple[float, float, float] | None = None) -> FlyReport:
    """Plan -> build -> upload -> verify -> arm -> AUTO -> follow to the end.

    Without ``connect_url`` the bundled simulator is started on loopback at the
    mission's start cell (home), at ``speedup`` times real time, and stopped
    afterwards. ``result`` and ``mission`` skip planning and building when the
    caller has done them already. Arming waits up to ``arm_timeout_s`` for a
    vehicle that is not ready yet. ``on_flight`` gets the vehicle's STATUSTEXT
    and the flight's events from the first arm attempt on. ``on_failure``: what a
    failed upload that left a mixed mission on the vehicle turns into (restore,
    clear, leave; see Bridge.upload).

    Before the upload the vehicle decides (bcaca_mav.vehicle_check): ``set_params``
    (NAME, value) are set and read back, the flight parameters are read and the
    mission checked (and re-planned where needed) with them, the mission's pre-arm
    rules applied, and the vehicle's position checked against the start cell, or
    planned from with ``from_vehicle``; ``on_fit`` hears what came of it.
    ``sim_params`` and ``sim_home``: the bundled simulator's parameters and home
    (tests of a vehicle that differs from the mission file)."""
    if result is None or mission is None:
        result, mission = build_from_config(config, fence=fence)
    assert config.geo is not None
    sim = None
    if connect_url is None:
        sim = _start_simulator(config, mission, speedup, params=sim_params, home=sim_home)
        connect_url = sim.connect_url
        log.info("started the bundled simulator on %s at %gx", connect_url, speedup)
    try:
        with connect(connect_url, timeout_s=heartbeat_timeout_s, signing_key=signing_key, baud=baud,
                     fast_recovery=fast_recovery, allow_remote=allow_remote, target_system=target_system,
                     target_component=target_component) as bridge:
            bridge.wait_until_booted()  # a vehicle just started takes no upload yet
            fit = fit_to_vehicle(bridge, config, result, mission, set_params=set_params, from_vehicle=from_vehicle,
                                 fence=fence, position_timeout_s=arm_timeout_s)
            if on_fit is not None:
                on_fit(fit)
            config, result, mission = fit.config, fit.result, fit.mission
            upload = bridge.upload(mission, verify=verify, on_progress=on_upload, on_failure=on_failure)
            bridge.arm(armable_timeout_s=arm_timeout_s, on_event=on_flight)
            bridge.start_mission()
            flight = bridge.monitor(timeout_s=timeout_s, on_event=on_flight, mission=mission)
        breaches = flight.fence_breaches
        if sim is not None and not breaches:
            breaches = simulator_breaches(sim, sim.config.sysid)
    finally:
        if sim is not None:
            sim.stop()
    return replace(flight_report(config, result, mission, upload, flight, breaches), fit=fit)


def flight_report(config: MissionConfig, result: PlanResult, mission: Mission, upload: UploadReport,
                  flight: FlightReport, breaches: tuple[str, ...]) -> FlyReport:
    """A flight followed to its end, checked against the map and the predicted track."""
    entered = obstacle_cells_on_track(config, flight.track)
    comparison = compare_with_prediction(config, result, flight.track)
    waypoints = sum(1 for item in mission.items if item.command == mavlink.MAV_CMD_NAV_WAYPOINT)
    if mission.firmware is Firmware.ARDUPILOT and mission.items:
        waypoints -= int(mission.items[0].command == mavlink.MAV_CMD_NAV_WAYPOINT)  # home
    return FlyReport(result=result, mission=mission, upload=upload, flight=flight,
                     waypoints_total=waypoints, obstacle_cells_entered=entered, fence_breaches=breaches,
                     track_problem=track_problem(flight), comparison=comparison)


def simulator_breaches(sim, sysid: int) -> tuple[str, ...]:
    """The fence breaches the bundled simulator recorded for one vehicle."""
    return tuple(b.description for b in sim.vehicle(sysid).fence_breaches)


def _start_simulator(config: MissionConfig, mission: Mission, speedup: float, *,
                     params: dict[str, float] | None = None, home: tuple[float, float, float] | None = None):
    """The bundled simulator at the mission's home (or ``home``)."""
    if home is not None:
        mission = replace(mission, home=home)
    return start_simulator([(config, mission)], speedup, params=params)


def start_simulator(flights: Sequence[tuple[MissionConfig, Mission | None]], speedup: float, *,
                    params: dict[str, float] | None = None):
    """The bundled simulator with one vehicle per (config, mission), system ids 1, 2, ...
    in that order, each at its mission's home (its start cell when it has no mission).
    One simulator flies one vehicle type and firmware. Its settings are checked by
    the simulator (ValueError); here that becomes a ConfigError, one line."""
    from sim import Simulator, SimulatorConfig

    first = flights[0][0]
    kind = (first.vehicle.vehicle_type, first.vehicle.firmware)
    for config, _ in flights[1:]:
        if (config.vehicle.vehicle_type, config.vehicle.firmware) != kind:
            raise ConfigError(f"{config.source}: the bundled simulator flies one vehicle type and firmware at a time "
                              f"({kind[0]}, {kind[1]} for {first.source}); give --connect for a mixed fleet")
    homes = tuple(mission.home if mission is not None and mission.home else start_home(config) for config, mission in flights)
    try:
        return Simulator(SimulatorConfig(
            listen="udpin:127.0.0.1:0", firmware=first.vehicle.firmware,
            vehicle_type=first.vehicle.vehicle_type, speedup=speedup,
            vehicles=len(flights), homes=homes,
            home_headings_deg=tuple(0.0 if m is None else runway_heading_deg(m) for _, m in flights),
            # Telemetry keeps its simulated-time rate (GLOBAL_POSITION_INT at 4 Hz)
            # at any speed-up: the flown track is checked against the obstacles.
            telemetry_max_hz=min(1000.0, max(10.0, 4.0 * speedup)),
            **({"params": params} if params else {}),
        )).start()
    except ValueError as exc:
        raise ConfigError(f"{first.source}: the bundled simulator: {exc}") from None


def runway_heading_deg(mission: Mission) -> float:
    """Which way a plane must face at home: its NAV_TAKEOFF's param4 (the runway
    heading the builder writes), 0 for other missions."""
    for item in mission.items:
        if item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return float(item.param4) % 360.0
    return 0.0


def compare_with_prediction(config: MissionConfig, result: PlanResult,
                            track: Sequence[tuple[float, float, float]]) -> TrackComparison | None:
    """The flown track (lat, lon, alt samples) against the track predicted for the
    mission: how far it strayed and how close it came to obstacles."""
    if config.geo is None or len(track) == 0 or not result.path:
        return None
    lat = np.array([p[0] for p in track])
    lon = np.array([p[1] for p in track])
    rows, cols = geodetic2cell(lat, lon, config.geo, config.grid.shape, fractional=True)
    flown = cell_xy(np.column_stack([rows, cols]), config.geo.cell_size_m)
    predicted = flight_plan(config, result).track
    obstacles = MapObstacles.from_grid(config.grid, config.geo.cell_size_m, config.vehicle.clearance_margin_m)
    return compare_tracks(flown, predicted, obstacles)


def start_home(config: MissionConfig) -> tuple[float, float, float]:
    """Where the mission's start cell is on Earth (the vehicle's home)."""
    assert config.geo is not None
    lat, lon = cell2geodetic(config.start[0], config.start[1], config.geo, config.grid.shape)
    return float(lat), float(lon), config.geo.origin_alt_m


def obstacle_cells_on_track(config: MissionConfig,
                            track: Sequence[tuple[float, float, float]]) -> tuple[tuple[int, int], ...]:
    """Obstacle (or off-map) cells under the track, densified to a quarter cell. An
    empty track enters none, and proves nothing: see track_problem()."""
    if config.geo is None or len(track) == 0:
        return ()
    lat = np.array([p[0] for p in track])
    lon = np.array([p[1] for p in track])
    rows, cols = geodetic2cell(lat, lon, config.geo, config.grid.shape, fractional=True)
    rows, cols = np.asarray(rows, dtype=float), np.asarray(cols, dtype=float)
    dense_r, dense_c = [rows[:1]], [cols[:1]]
    for i in range(1, len(rows)):
        span = max(abs(rows[i] - rows[i - 1]), abs(cols[i] - cols[i - 1]))
        n = max(1, int(np.ceil(span * 4)))
        t = np.arange(1, n + 1) / n
        dense_r.append(rows[i - 1] + t * (rows[i] - rows[i - 1]))
        dense_c.append(cols[i - 1] + t * (cols[i] - cols[i - 1]))
    r = np.floor(np.concatenate(dense_r) + 0.5).astype(int)
    c = np.floor(np.concatenate(dense_c) + 0.5).astype(int)
    inside = (r >= 0) & (r < config.grid.rows) & (c >= 0) & (c < config.grid.cols)
    bad = ~inside
    bad[inside] = ~config.grid.free[r[inside], c[inside]]
    seen: dict[tuple[int, int], None] = {}
    for rr, cc in zip(r[bad].tolist(), c[bad].tolist()):
        seen.setdefault((rr, cc), None)
    return tuple(seen)


@dataclass(frozen=True)
class UploadSource:
    """What `upload` sends, read before any link is opened: a mission file planned
    and built (config and result kept, to fit it to the vehicle), or a .plan /
    .waypoints file's mission as it is."""

    path: Path
    mission: Mission
    config: MissionConfig | None = None
    result: PlanResult | None = None
    fence: bool = False


def upload_source(path: str | Path, *, fence: bool = False, planner: str | None = None,
                  seed: int | None = None) -> UploadSource:
    """Read (and for a mission file, plan and build) what an upload sends; bad input
    fails here, before a link is opened."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        config = load_mission(path, planner=planner, seed=seed)
        result, mission = build_from_config(config, fence=fence)
        return UploadSource(path, mission, config, result, fence)
    return UploadSource(path, mission_from_file(path, fence=fence), fence=fence)


def mission_for_vehicle(bridge: Bridge, source: UploadSource, *, set_params: Sequence[tuple[str, float]] = (),
                        ) -> tuple[Mission, VehicleFit | None, tuple[Finding, ...]]:
    """The mission to upload to the vehicle on ``bridge``: a mission file's is fitted to
    the vehicle (bcaca_mav.vehicle_check; where it stands is left to fly, which arms);
    a .plan or .waypoints file's goes as it is, through the mission's pre-arm rules
    with the vehicle's parameters."""
    if source.config is not None and source.result is not None:
        fit = fit_to_vehicle(bridge, source.config, source.result, source.mission, set_params=set_params,
                             fence=source.fence, check_position=False, from_ground=False)
        return fit.mission, fit, fit.findings
    for name, value in set_params:
        bridge.param.set(name, value)
    kind = vehicle_kind(bridge)
    read = bridge.param.get(names_to_read(bridge.firmware.value, kind))
    mission = source.mission
    preflight = check_mission(mission.items, {n: v.value for n, v in read.values.items()},
                              firmware=bridge.firmware.value, vehicle_type=kind,
                              home_at_seq0=mission.firmware is Firmware.ARDUPILOT, from_ground=False)
    for refusal in preflight.refusals:
        raise UnflyableError(f"{source.path}: this vehicle would refuse the mission: {refusal.message}")
    return replace(mission, items=preflight.items), None, preflight.findings


@dataclass(frozen=True)
class CheckReport:
    """A read-only pre-flight check: what fly would do up to arming, and the vehicle's own word."""

    fit: VehicleFit
    prearm_passing: bool | None
    prearm_reasons: tuple[str, ...]
    armed: bool
    mode: str

    @property
    def ready(self) -> bool:
        return self.prearm_passing is not False and not self.prearm_reasons and not self.armed


def check_vehicle(bridge: Bridge, config: MissionConfig, *, fence: bool = False,
                  set_params: Sequence[tuple[str, float]] = (), from_vehicle: bool = False,
                  position_timeout_s: float = DEFAULT_ARM_TIMEOUT_S) -> CheckReport:
    """Everything fly does up to arming, uploading nothing: the parameters, the position,
    the flyability for this vehicle, the mission's pre-arm rules, then the vehicle's own
    pre-arm checks. Raises as fly would (UnflyableError, VehiclePositionError)."""
    result, mission = build_from_config(config, fence=fence)
    bridge.wait_until_booted()
    fit = fit_to_vehicle(bridge, config, result, mission, set_params=set_params, from_vehicle=from_vehicle,
                         fence=fence, position_timeout_s=position_timeout_s)
    passing, reasons = bridge.prearm_reasons()
    return CheckReport(fit=fit, prearm_passing=passing, prearm_reasons=reasons, armed=bridge.armed, mode=bridge.mode)
