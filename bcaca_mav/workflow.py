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
from bcaca_mav.errors import ConfigError, NoPathError
from bcaca_mav.geo import cell2geodetic, geodetic2cell
from bcaca_mav.link.bridge import Bridge, FlightEvent, FlightReport, OnFailure, TransferProgress, UploadReport
from bcaca_mav.mission.build import build_mission
from bcaca_mav.mission.formats.geojson import write_geojson
from bcaca_mav.mission.formats.plan import write_plan
from bcaca_mav.mission.formats.wpl import write_wpl
from bcaca_mav.mission.geometry import map_geometry
from bcaca_mav.mission.items import Firmware, Mission
from bcaca_mav.mission.picture import draw_plan
from bcaca_mav.mission.summary import read_mission_file
from bcaca_mav.planning import plan
from bcaca_mav.planning.result import PlanResult

log = logging.getLogger(__name__)


def plan_mission(config: MissionConfig) -> PlanResult:
    """Run the configured planner with the configured seed. A colony run that
    ends with no ant at the goal returns success=False (callers decide)."""
    rng = np.random.default_rng(config.seed)
    log.info("planning %s with %s (seed %s)", config.source, config.planner, config.seed)
    result = plan(config.planner, config.grid, config.start, config.goal, config.rules,
                  config.params, rng)
    return replace(result, seed=config.seed)


def require_path(result: PlanResult, config: MissionConfig) -> PlanResult:
    if not result.success:
        raise NoPathError(f"{config.source}: planner {result.planner} found no path from "
                          f"{list(config.start)} to {list(config.goal)} "
                          f"({result.ants_lost} of {result.ants_total} ants lost)")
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
        mission = build_mission(config, result, fence=fence) if config.geo is not None else None
        return draw_plan(out, config.grid, result, mission, start=config.start, goal=config.goal)
    mission = build_mission(config, result, fence=fence)
    if fmt == "plan":
        return write_plan(mission, out, vehicle_type=config.vehicle.vehicle_type)
    if fmt == "waypoints":
        return write_wpl(mission, out)
    return write_geojson(mission, out, map_geometry(config, result))


# -- the vehicle side: upload, download, clear, fly ------------------------------------

#: Speed-up of the bundled simulator when `fly` starts it itself.
DEFAULT_SIM_SPEEDUP = 50.0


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
            fast_recovery: bool = False, allow_remote: bool = False, target_system: int | None = None,
            target_component: int | None = None) -> Bridge:
    """``target_system`` / ``target_component`` pick one vehicle on a link that carries several."""
    return Bridge.connect(url, timeout_s=timeout_s, signing_key=signing_key, baud=baud,
                          fast_recovery=fast_recovery, allow_remote=allow_remote,
                          target_system=target_system, target_component=target_component)


@dataclass(frozen=True)
class FlyReport:
    """The whole job: the plan, the mission, the upload and the flight.

    obstacle_cells_entered: cells of the map, in the order first entered, that
    the flown track passed over and that are obstacles (or off the map); empty
    when the track stayed out of them. The track is checked between samples
    too, at a quarter of a cell.
    """

    result: PlanResult
    mission: Mission
    upload: UploadReport
    flight: FlightReport
    waypoints_total: int
    obstacle_cells_entered: tuple[tuple[int, int], ...]
    fence_breaches: int | None  # from the bundled simulator; None on another vehicle

    @property
    def stayed_clear(self) -> bool:
        return not self.obstacle_cells_entered


def fly(config: MissionConfig, *, connect_url: str | None = None, fence: bool = False,
        speedup: float = DEFAULT_SIM_SPEEDUP, signing_key: str | None = None, timeout_s: float = 600.0,
        fast_recovery: bool = False, heartbeat_timeout_s: float = 10.0, baud: int = 57600,
        allow_remote: bool = False, on_upload: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE, target_system: int | None = None,
        target_component: int | None = None,
        on_flight: Callable[[FlightEvent], None] | None = None,
        result: PlanResult | None = None, mission: Mission | None = None) -> FlyReport:
    """Plan -> build -> upload -> verify -> arm -> AUTO -> follow to the end.

    Without ``connect_url`` the bundled simulator is started on loopback at the
    mission's start cell (home), at ``speedup`` times real time, and stopped
    afterwards. ``result`` and ``mission`` skip planning and building when the
    caller has done them already. ``on_failure``: what a failed upload that left a
    mixed mission on the vehicle turns into (restore, clear, leave; see Bridge.upload)."""
    if result is None or mission is None:
        result, mission = build_from_config(config, fence=fence)
    assert config.geo is not None
    sim = None
    if connect_url is None:
        from sim import Simulator, SimulatorConfig

        home = mission.home or _start_home(config)
        sim = Simulator(SimulatorConfig(
            listen="udpin:127.0.0.1:0", firmware=config.vehicle.firmware,
            vehicle_type=config.vehicle.vehicle_type, home=home, speedup=speedup,
            # Telemetry keeps its simulated-time rate (GLOBAL_POSITION_INT at 4 Hz)
            # at any speed-up: the flown track is checked against the obstacles.
            telemetry_max_hz=min(1000.0, max(10.0, 4.0 * speedup)),
        )).start()
        connect_url = sim.connect_url
        log.info("started the bundled simulator on %s at %gx", connect_url, speedup)
    try:
        with connect(connect_url, timeout_s=heartbeat_timeout_s, signing_key=signing_key, baud=baud,
                     fast_recovery=fast_recovery, allow_remote=allow_remote, target_system=target_system,
                     target_component=target_component) as bridge:
            upload = bridge.upload(mission, on_progress=on_upload, on_failure=on_failure)
            bridge.arm()
            bridge.start_mission()
            flight = bridge.monitor(timeout_s=timeout_s, on_event=on_flight)
        breaches = len(sim.vehicle(sim.config.sysid).fence_breaches) if sim is not None else None
    finally:
        if sim is not None:
            sim.stop()
    entered = obstacle_cells_on_track(config, flight.track)
    waypoints = sum(1 for item in mission.items if item.command == mavlink.MAV_CMD_NAV_WAYPOINT)
    if mission.firmware is Firmware.ARDUPILOT and mission.items:
        waypoints -= int(mission.items[0].command == mavlink.MAV_CMD_NAV_WAYPOINT)  # home
    return FlyReport(result=result, mission=mission, upload=upload, flight=flight,
                     waypoints_total=waypoints, obstacle_cells_entered=entered, fence_breaches=breaches)


def _start_home(config: MissionConfig) -> tuple[float, float, float]:
    assert config.geo is not None
    lat, lon = cell2geodetic(config.start[0], config.start[1], config.geo, config.grid.shape)
    return float(lat), float(lon), config.geo.origin_alt_m


def obstacle_cells_on_track(config: MissionConfig,
                            track: Sequence[tuple[float, float, float]]) -> tuple[tuple[int, int], ...]:
    """Obstacle (or off-map) cells under the track, densified to a quarter cell."""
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
