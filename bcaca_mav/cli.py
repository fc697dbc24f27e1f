"""The `bcaca-mav` command: parses arguments, calls bcaca_mav.workflow, prints.

Only this module prints; what is printed for users (help, progress, the flight's
report) is worded here. Exit codes: 0 success, 2 bad input, 3 no path, 4 link or
vehicle error.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TextIO

from tqdm import tqdm

from bcaca_mav import __version__
from bcaca_mav.config import (
    PLANNER_NAMES,
    MissionConfig,
    VehicleConfig,
    check_cell,
    check_turn_limit,
    default_params,
    heading_index,
    load_fleet,
    load_mission,
    parse_cell_text,
)
from bcaca_mav.errors import BcacaMavError, ConfigError
from bcaca_mav.fleet import DEFAULT_FLEET_SPEEDUP
from bcaca_mav.grid import load_map_file
from bcaca_mav.link.bridge import FenceBreach, ItemReached, OnFailure, Position, StatusText, TransferProgress
from bcaca_mav.link.options import LinkOptions
from bcaca_mav.link.params import check_name
from bcaca_mav.link.plan_cache import default_directory
from bcaca_mav.link.plugins.param import parse_assignment
from bcaca_mav.mission.formats.plan import write_plan
from bcaca_mav.mission.formats.wpl import write_wpl
from bcaca_mav.mission.items import Firmware
from bcaca_mav.mission.summary import format_summary, read_mission_file, summarize
from bcaca_mav.planning.moves import MoveRules
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.workflow import (
    DEFAULT_ARM_TIMEOUT_S,
    DEFAULT_SIM_SPEEDUP,
    EXPORT_FORMATS,
    SIM_SPEEDUP_RANGE,
    FlightOptions,
    build_from_config,
    check_vehicle,
    connect,
    export_mission,
    fly,
    mission_for_vehicle,
    plan_mission,
    upload_source,
)

#: What the offline commands say of the vehicle they plan for.
OFFLINE_NOTE = ("offline: planned for the mission file's vehicle values and the firmware's defaults; "
                "fly, upload and check read the vehicle's own")

EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_PATH, EXIT_LINK = 0, 2, 3, 4
ON_FAILURE_CHOICES = tuple(o.value for o in OnFailure)

_DESCRIPTION = """\
Plan UAV routes over grid maps with the Bayesian cellular ant colony algorithm
(BCACA), turn them into waypoint missions within the vehicle's turn limit, export
them (.plan, .waypoints, GeoJSON, PNG), and upload and fly them over MAVLink on
ArduPilot or PX4 vehicles, or on the bundled simulator (bcaca-sim)."""

_EPILOG = """\
examples:
  bcaca-mav plan missions/classic_g20.yaml
  bcaca-mav export missions/classic_g20.yaml -o route.plan
  bcaca-mav fly missions/paper_concave.yaml               (the bundled simulator)
  bcaca-mav fly missions/paper_concave.yaml --connect tcp:127.0.0.1:5760
  bcaca-mav fly-batch missions/fleets/canberra.yaml           (a fleet, one vehicle per mission)
  bcaca-mav COMMAND --help                                 (the options of one command)

exit codes: 0 success, 2 bad input, 3 no path (or an unflyable one), 4 link or vehicle error"""


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad arguments as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        where = self.prog.removeprefix("bcaca-mav").strip()
        raise ConfigError(f"{where}: {message}" if where else message)


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bcaca-mav", description=_DESCRIPTION, epilog=_EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"bcaca-mav {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("plan", help="plan a path on a grid map and print it",
                       description="Plan a path from start to goal on a grid map, under the move rules (turn limit, "
                                   "corner cutting), and print the map with the path, its length, turns and the "
                                   "ants lost. Takes a mission file, or a map file with --start and --goal.")
    p.add_argument("mission", nargs="?", help="mission file (YAML)")
    p.add_argument("--map", dest="map_file", help="a map file instead of a mission (.map, .pgm, .png, 0/1 matrix)")
    p.add_argument("--start", help="start cell ROW,COL (with --map)")
    p.add_argument("--goal", help="goal cell ROW,COL (with --map)")
    p.add_argument("--max-turn-deg", type=float, help="turn limit, a multiple of 45 in [45, 180]")
    p.add_argument("--corner-cutting", action="store_true", default=None,
                   help="allow diagonal moves past a blocked corner")
    p.add_argument("--start-heading", help="E NE N NW W SW S SE, or compass degrees")
    p.add_argument("--one-is-obstacle", action="store_true",
                   help="0/1 matrix maps: 1 marks an obstacle (the classic ACO code's convention)")
    add_planner_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_plan)

    b = sub.add_parser("bench", help="reproduce the paper's comparisons",
                       description="Reproduce the comparisons of the BCACA paper.")
    bench_sub = b.add_subparsers(dest="bench", metavar="BENCH", parser_class=_Parser, required=True)
    bp = bench_sub.add_parser("paper", help="traditional ACA vs BCACA on the paper's maps: table and figures",
                              description="Run the traditional ACA and BCACA on the paper's two maps, many seeds "
                                          "each, and write the comparison table, results.json and figures.")
    bp.add_argument("--runs", type=_positive_int, default=50, help="runs per planner and map (default 50)")
    bp.add_argument("--seed", type=_seed, default=0, help="seed of run 0; run i uses seed + i (default 0)")
    bp.add_argument("--out", default="paper-results", help="output folder (default paper-results)")
    bp.add_argument("--missions", help="folder with paper_concave.yaml and paper_same_side.yaml "
                                       "(default: the bundled missions)")
    bp.add_argument("--no-figures", action="store_true", help="only the table and results.json")
    bp.set_defaults(handler=cmd_bench_paper)

    e = sub.add_parser("export", help="plan, build the waypoint mission and write it to a file",
                       description="Plan, build the waypoint mission and write it as a QGroundControl .plan, "
                                   "a QGC WPL 110 .waypoints, GeoJSON or a PNG picture. Nothing is sent to a vehicle.")
    e.add_argument("mission", help="mission file (YAML) with geo and vehicle sections")
    e.add_argument("--format", choices=EXPORT_FORMATS,
                   help="file format (default: from the output's suffix)")
    e.add_argument("-o", "--output", required=True, help="output file")
    e.add_argument("--fence", action="store_true",
                   help="include the geofence: map boundary included, obstacles excluded")
    add_planner_options(e)
    e.set_defaults(handler=cmd_export)

    pb = sub.add_parser("plan-batch", help="plan a fleet's missions in parallel: one mission file each and a summary")
    pb.add_argument("fleet", help="fleet file (YAML): a missions: list, each entry a mission or changes to a base")
    pb.add_argument("-o", "--output", required=True, help="output folder: NAME.plan (or --format) per mission, summary.csv")
    pb.add_argument("--format", choices=EXPORT_FORMATS, default="plan", help="mission file format (default plan)")
    pb.add_argument("--workers", type=_positive_int, help="worker processes on this machine (default: one per core)")
    pb.add_argument("--dask", metavar="ADDRESS",
                    help="plan on a Dask distributed cluster instead, e.g. tcp://127.0.0.1:8786 (needs bcaca-mav[dask])")
    add_planner_options(pb)
    pb.set_defaults(handler=cmd_plan_batch)

    s = sub.add_parser("show", help="print a readable summary of a .plan or .waypoints file",
                       description="Print a mission file's items, legs, length and estimated flight time.")
    s.add_argument("file", help="a .plan, .waypoints or .geojson mission file")
    s.add_argument("--firmware", choices=("ardupilot", "px4"), default="ardupilot",
                   help=".waypoints only: px4 takes line 0 as home, not an item (default ardupilot)")
    s.set_defaults(handler=cmd_show)

    u = sub.add_parser("upload", help="upload a mission to a vehicle and verify it by reading it back",
                       description="Upload a mission (planned now from a mission file, or a .plan / .waypoints "
                                   "file as it is) to a vehicle over MAVLink, then read it back and compare.")
    u.add_argument("file", help="mission file (YAML, planned now), or a .plan or .waypoints file")
    add_link_options(u, required=True)
    u.add_argument("--fence", action="store_true", help="upload the geofence too")
    u.add_argument("--no-verify", action="store_true", help="skip the read-back comparison")
    add_on_failure_option(u)
    add_vehicle_options(u, from_vehicle=False)
    add_planner_options(u)
    u.set_defaults(handler=cmd_upload)

    pa = sub.add_parser("params", help="read the vehicle's parameters",
                        description="Read parameters from the vehicle over MAVLink (PARAM_REQUEST_READ, or "
                                    "PARAM_REQUEST_LIST for all of them) and print NAME VALUE, one a line. "
                                    "Exits 2 when the vehicle has no parameter of a name given.")
    pa.add_argument("names", nargs="*", metavar="NAME", help="parameter names (default: every parameter)")
    add_link_options(pa, required=True)
    pa.set_defaults(handler=cmd_params)

    ck = sub.add_parser("check", help="a read-only pre-flight check of a mission against the vehicle on the link",
                        description="Do everything fly does up to arming, uploading nothing: read the vehicle's "
                                    "parameters, check the mission's flyability with them (re-planning where the "
                                    "path no longer fits), its pre-arm rules, where the vehicle stands, and the "
                                    "vehicle's own pre-arm checks; print a short report. Exits 3 for a mission "
                                    "this vehicle cannot fly, 4 for a vehicle off the start cell or not ready.")
    ck.add_argument("mission", help="mission file (YAML) with geo and vehicle sections")
    add_link_options(ck, required=True)
    ck.add_argument("--fence", action="store_true", help="check with the geofence as fly --fence uploads it")
    ck.add_argument("--position-timeout-s", type=_positive_float, default=DEFAULT_ARM_TIMEOUT_S,
                    help=f"how long to wait for the vehicle's position and home (default {DEFAULT_ARM_TIMEOUT_S:g})")
    add_vehicle_options(ck, from_vehicle=True)
    add_planner_options(ck)
    ck.set_defaults(handler=cmd_check)

    d = sub.add_parser("download", help="download the vehicle's mission, fence and rally points",
                       description="Download the vehicle's mission, fence and rally points into a .plan or "
                                   ".waypoints file.")
    add_link_options(d, required=True)
    d.add_argument("-o", "--output", required=True, help="output file: .plan or .waypoints")
    d.set_defaults(handler=cmd_download)

    c = sub.add_parser("clear", help="clear the vehicle's mission, fence and rally points",
                       description="Clear the vehicle's mission, fence and rally points.")
    add_link_options(c, required=True)
    c.set_defaults(handler=cmd_clear)

    f = sub.add_parser("fly", help="plan, upload, verify, arm, fly the mission and report (the bundled "
                                   "simulator unless --connect)",
                       description="Plan the mission, upload and verify it, wait until the vehicle can arm, arm, "
                                   "start the mission and follow it to the landing, printing the vehicle's messages. "
                                   "Reports waypoints reached, airborne time on the vehicle's clock, the track "
                                   "length, and whether the flown track stayed out of every obstacle cell. Exits 4 "
                                   "when the flight did not end as planned or could not be checked (no track, or "
                                   "gaps in it), or the vehicle reported a fence breach. Without --connect the "
                                   "bundled simulator is started at the mission's start cell and stopped afterwards.")
    f.add_argument("mission", help="mission file (YAML) with geo and vehicle sections")
    add_link_options(f, required=False)
    f.add_argument("--fence", action="store_true", help="upload the geofence too")
    add_on_failure_option(f)
    f.add_argument("--speedup", type=_speedup, default=DEFAULT_SIM_SPEEDUP,
                   help=f"the bundled simulator's speed-up, {SIM_SPEEDUP_RANGE[0]:g}..{SIM_SPEEDUP_RANGE[1]:g} "
                        f"(default {DEFAULT_SIM_SPEEDUP:g})")
    f.add_argument("--arm-timeout-s", type=_positive_float, default=DEFAULT_ARM_TIMEOUT_S,
                   help="how long to wait for a vehicle that is not ready yet: for its position and home before "
                        "the upload, then to arm (e.g. ArduPilot's PreArm checks while it boots), asking again "
                        f"every second (default {DEFAULT_ARM_TIMEOUT_S:g})")
    f.add_argument("--no-verify", action="store_true", help="skip the read-back comparison after the upload")
    f.add_argument("--flight-timeout-s", type=_positive_float, default=600.0,
                   help="give up following the flight after this many seconds (default 600)")
    add_vehicle_options(f, from_vehicle=True)
    add_planner_options(f)
    f.set_defaults(handler=cmd_fly)

    fb = sub.add_parser("fly-batch", help="plan a fleet's missions and fly them together, one vehicle each, on one link "
                                          "(the bundled simulator unless --connect)",
                        description="Plan every mission of a fleet file (as plan-batch), upload each to its own vehicle "
                                    "by system id over one link and read it back, then arm, start and follow them all "
                                    "at once, and report each. Without --connect the bundled simulator is started with "
                                    "one vehicle per mission (system ids 1, 2, ... in the file's order), each at its "
                                    "mission's start cell. With --connect the missions go, in the file's order, to "
                                    "--sysids, or else to the vehicles heard, lowest id first; their number must match. "
                                    "Exits 4 when any vehicle failed (3 when the only failures are missions without a path).")
    fb.add_argument("fleet", help="fleet file (YAML), as plan-batch reads")
    add_link_options(fb, required=False, targets=False)
    fb.add_argument("--sysids", type=_system_ids, metavar="N,N,...",
                    help="with --connect: the vehicles' system ids, one per mission in the fleet file's order")
    fb.add_argument("--fence", action="store_true", help="upload each mission's geofence too")
    add_on_failure_option(fb)
    fb.add_argument("--speedup", type=_speedup, default=DEFAULT_FLEET_SPEEDUP,
                    help=f"the bundled simulator's speed-up (default {DEFAULT_FLEET_SPEEDUP:g}: the vehicles share it)")
    fb.add_argument("--arm-timeout-s", type=_positive_float, default=DEFAULT_ARM_TIMEOUT_S,
                    help=f"how long to wait for each vehicle to be ready to arm (default {DEFAULT_ARM_TIMEOUT_S:g})")
    fb.add_argument("--no-verify", action="store_true", help="skip the read-back comparison after each upload")
    fb.add_argument("--flight-timeout-s", type=_positive_float, default=600.0,
                    help="give up following a flight after this many seconds (default 600)")
    fb.add_argument("--workers", type=_positive_int, help="planning processes on this machine (default: one per core)")
    fb.add_argument("--dask", metavar="ADDRESS", help="plan on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786")
    add_planner_options(fb)
    fb.set_defaults(handler=cmd_fly_batch)
    return parser


def add_vehicle_options(p: argparse.ArgumentParser, *, from_vehicle: bool) -> None:
    p.add_argument("--set-param", action="append", default=[], metavar="NAME=VALUE",
                   help="set a vehicle parameter before anything else, and read it back (repeatable), "
                        "e.g. RTL_AUTOLAND=2")
    if from_vehicle:
        p.add_argument("--from-vehicle", action="store_true",
                       help="plan from the cell the vehicle stands in (a plane: facing its heading) instead of "
                            "the mission file's start")


def _set_params(args: argparse.Namespace) -> list[tuple[str, float]]:
    return [parse_assignment(text) for text in args.set_param]


def print_fit(fit) -> None:
    """What the vehicle on the link made of the mission, before anything is uploaded."""
    for line in fit.lines():
        print(one_line(line), flush=True)


def add_on_failure_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--on-failure", choices=ON_FAILURE_CHOICES, default="restore",
                   help="when a failed upload leaves the vehicle with a mix of the old and the new mission (ArduPilot "
                        "writes items as they arrive): restore the previous one (default), clear it, or leave it")


def _system_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number 1-255, got {text!r}") from None
    if not 1 <= value <= 255:
        raise argparse.ArgumentTypeError(f"must be a whole number 1-255, got {text!r}")
    return value


def _system_ids(text: str) -> tuple[int, ...]:
    ids = tuple(_system_id(part.strip()) for part in text.split(","))
    if len(set(ids)) != len(ids):
        raise argparse.ArgumentTypeError(f"each system id once, got {text!r}")
    return ids


def add_link_options(p: argparse.ArgumentParser, *, required: bool, targets: bool = True) -> None:
    p.add_argument("--connect", required=required, metavar="URL",
                   help="udpin:127.0.0.1:14550, udpout:HOST:PORT, tcp:HOST:PORT, or a serial device"
                   + ("" if required else " (default: start the bundled simulator)"))
    p.add_argument("--baud", type=_positive_int, default=57600, help="serial baud rate (default 57600)")
    p.add_argument("--heartbeat-timeout-s", type=_positive_float, default=10.0,
                   help="how long to wait for the vehicle's heartbeat (default 10)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file (64 hex characters)")
    if targets:
        p.add_argument("--target-system", type=_system_id, metavar="N",
                       help="the vehicle's system id, when the link carries several (default: the first heard)")
        p.add_argument("--target-component", type=_system_id, metavar="N",
                       help="the autopilot's component id (default: that of the first heartbeat)")
    timing = p.add_mutually_exclusive_group()
    timing.add_argument("--fast-recovery", dest="fast_recovery", action="store_const", const=True, default=None,
                        help="round-trip timeouts and items sent ahead of the vehicle's requests on any firmware "
                             "(default: on where the firmware takes them, ArduPilot and PX4, with a fall-back "
                             "to the spec's timing if the vehicle rejects them)")
    timing.add_argument("--spec-timing", dest="fast_recovery", action="store_const", const=False,
                        help="the mission protocol spec's fixed timeouts (1.5 s, 250 ms per item), items only "
                             "as the vehicle asks for them")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow --connect to listen on an address other than loopback (udpin:0.0.0.0:PORT), "
                        "where other machines can reach it")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def _speedup(text: str) -> float:
    low, high = SIM_SPEEDUP_RANGE
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in {low:g}..{high:g}, got {text!r}") from None
    if not (math.isfinite(value) and low <= value <= high):
        raise argparse.ArgumentTypeError(f"must be a number in {low:g}..{high:g}, got {text!r}")
    return value


def _types_text(counts: dict) -> str:
    return ", ".join(f"{n} {mt.name.lower()}" for mt, n in counts.items())


def _bar(desc: str, total: int, unit: str, stream: TextIO | None = None) -> tqdm:
    """A progress bar on stderr, redrawn in place on a terminal and not drawn at all
    elsewhere (tqdm's disable=None): a pipe or a CI log gets no redraws."""
    return tqdm(total=total, desc=desc, unit=unit, file=stream if stream is not None else sys.stderr,
                disable=None, leave=True, dynamic_ncols=True)


class _UploadBars:
    """One bar per mission type being transferred."""

    def __init__(self) -> None:
        self.bars: dict[object, tqdm] = {}

    def __call__(self, p: TransferProgress) -> None:
        bar = self.bars.get(p.mission_type)
        if bar is None or getattr(bar, "_closed", False):
            bar = self.bars[p.mission_type] = _bar(f"upload {p.mission_type.name.lower()}", p.total, "item")
        bar.total = p.total
        bar.update(max(0, min(p.done, p.total) - bar.n))
        if p.done >= p.total:
            bar.close()
            bar._closed = True  # type: ignore[attr-defined]


def _upload_bar() -> Callable[[TransferProgress], None]:
    return _UploadBars()


def link_options(args: argparse.Namespace) -> LinkOptions:
    """The link options as the flags give them, built once for the job."""
    return LinkOptions(connect_url=args.connect, baud=args.baud, heartbeat_timeout_s=args.heartbeat_timeout_s,
                       signing_key=args.signing_key, fast_recovery=args.fast_recovery,
                       allow_remote=args.allow_remote, target_system=getattr(args, "target_system", None),
                       target_component=getattr(args, "target_component", None),
                       # Plans known on the vehicle by opaque id outlive the command.
                       plan_cache_dir=default_directory())


def flight_options(args: argparse.Namespace) -> FlightOptions:
    """fly's and fly-batch's flight options as the flags give them."""
    return FlightOptions(fence=args.fence, speedup=args.speedup, timeout_s=args.flight_timeout_s,
                         arm_timeout_s=args.arm_timeout_s, verify=not args.no_verify, on_failure=args.on_failure,
                         set_params=tuple(_set_params(args)) if hasattr(args, "set_param") else (),
                         from_vehicle=getattr(args, "from_vehicle", False))


def _connect(args: argparse.Namespace):
    return connect(link_options(args))


def _readback_text(report) -> str:
    if not report.verified:
        return "; not verified (--no-verify)"
    compared = sum(sum(per_cmd.values()) for per_cmd in report.compared.values())
    return f"; read back: {compared} items match what the vehicle keeps"


def print_upload_notes(report) -> None:
    """What the firmware drops or packs, once each (not errors)."""
    for note in report.notes:
        print(f"note: {note.text}")


def cmd_upload(args: argparse.Namespace) -> int:
    set_params = _set_params(args)
    source = upload_source(args.file, fence=args.fence, planner=args.planner, seed=args.seed)
    with _connect(args) as bridge:
        bridge.wait_until_booted()
        mission, fit, findings = mission_for_vehicle(bridge, source, set_params=set_params)
        if fit is not None:
            print_fit(fit)
        else:
            for finding in findings:
                print(one_line(f"pre-arm rule: {finding.message}"))
        report = bridge.upload(mission, verify=not args.no_verify, on_progress=_upload_bar(),
                               on_failure=args.on_failure)
        print(f"uploaded {_types_text(report.counts)} items to system {bridge.target_system} "
              f"({bridge.profile.name}) in {report.elapsed_s:.2f} s" + _readback_text(report))
        print_upload_notes(report)
    return EXIT_OK


def cmd_params(args: argparse.Namespace) -> int:
    names = [n for n in args.names]
    for name in names:
        try:
            check_name(name)
        except ValueError as e:
            raise ConfigError(f"params: {e}") from None
    with _connect(args) as bridge:
        if names:
            read = bridge.param.get(names)
            values = [read.values[n] for n in names if n in read.values]
            missing = read.missing
        else:
            values, missing = list(bridge.param.get_all().values()), ()
    width = max((len(v.name) for v in values), default=0)
    for value in values:
        print(f"{value.name:<{width}}  {value.shown()}")
    if missing:
        raise ConfigError(f"params: the vehicle has no parameter {', '.join(missing)} (it did not answer "
                          "repeated PARAM_REQUEST_READs for it)")
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    config = load_mission(args.mission, planner=args.planner, seed=args.seed)
    set_params = _set_params(args)
    with _connect(args) as bridge:
        report = check_vehicle(bridge, config, fence=args.fence, set_params=set_params,
                               from_vehicle=args.from_vehicle, position_timeout_s=args.position_timeout_s)
        name = bridge.profile.name
    fit = report.fit
    print(f"check: {config.source} on system {bridge.target_system} ({name}), {report.mode}, "
          f"{'ARMED' if report.armed else 'disarmed'}")
    print(f"plan: {fit.result.length_cells:.2f} cells with {fit.result.planner}; {len(fit.mission.items)} mission items")
    print_fit(fit)
    if report.prearm_passing is None and not report.prearm_reasons:
        print("vehicle pre-arm checks: it does not report them")
    elif report.prearm_reasons:
        print(one_line("vehicle pre-arm checks: failing: " + "; ".join(report.prearm_reasons)))
    else:
        print("vehicle pre-arm checks: " + ("passing" if report.prearm_passing else "failing (no reason given)"))
    if report.armed:
        print("bcaca-mav: check: the vehicle is armed; fly uploads only to a vehicle on the ground", file=sys.stderr)
        return EXIT_LINK
    if not report.ready:
        print("bcaca-mav: check: the vehicle is not ready to arm (see above)", file=sys.stderr)
        return EXIT_LINK
    print("ready: fly would upload this mission and arm")
    return EXIT_OK


def cmd_download(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.suffix.lower() not in (".plan", ".waypoints"):
        raise ConfigError(f"download: -o must end in .plan or .waypoints, got {args.output!r}")
    with _connect(args) as bridge:
        mission = bridge.download()
    written = write_plan(mission, out) if out.suffix.lower() == ".plan" else write_wpl(mission, out)
    print(f"downloaded {len(mission.items)} mission, {len(mission.fence)} fence and {len(mission.rally)} "
          f"rally items; wrote {', '.join(map(str, written))}")
    return EXIT_OK


def cmd_clear(args: argparse.Namespace) -> int:
    with _connect(args) as bridge:
        bridge.clear()
        print(f"cleared mission, fence and rally points on system {bridge.target_system} (read back: none left)")
    return EXIT_OK


class _FlightView:
    """The flight as it goes: the vehicle's messages as lines on stdout, waypoints
    reached and distance flown on a bar (stderr, terminals only)."""

    #: A message the vehicle repeats (PreArm reasons, once per arm attempt) is shown
    #: again only after this long.
    REPEAT_AFTER_S = 10.0

    def __init__(self, items: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.bar: tqdm | None = None
        self.total = items
        self.reached: set[int] = set()
        self.distance_m = 0.0
        self._clock = clock
        self._shown: dict[str, float] = {}

    def __call__(self, event: object) -> None:
        if isinstance(event, StatusText):
            self._say(f"vehicle: {event.text}")
        elif isinstance(event, FenceBreach):
            if f"vehicle: {event.description}" not in self._shown:
                self._say(f"vehicle: {event.description}")
        elif isinstance(event, ItemReached):
            self.reached.add(event.seq)
            self._draw()
        elif isinstance(event, Position):
            self.distance_m = event.distance_m
            self._draw()

    def _say(self, line: str) -> None:
        now = self._clock()
        if now - self._shown.get(line, -math.inf) < self.REPEAT_AFTER_S:
            return
        self._shown[line] = now
        tqdm.write(one_line(line), file=sys.stdout)

    def _draw(self) -> None:
        if self.bar is None:
            self.bar = _bar("flight", self.total, "item")
        self.bar.update(min(len(self.reached), self.total) - self.bar.n)
        self.bar.set_postfix_str(f"{self.distance_m:.0f} m flown", refresh=False)

    def finish(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cmd_fly(args: argparse.Namespace) -> int:
    config = load_mission(args.mission, planner=args.planner, seed=args.seed)
    result, mission = build_from_config(config, fence=args.fence)
    view = _FlightView(len(mission.items))
    where = args.connect or f"the bundled simulator at {args.speedup:g}x"
    print(f"planned {result.length_cells:.2f} cells with {result.planner}{result.ants_lost_note}; "
          f"{len(mission.items)} mission items; "
          f"flying on {where}", flush=True)
    try:
        report = fly(config, link_options(args), flight_options(args), on_upload=_upload_bar(), on_flight=view,
                     result=result, mission=mission, on_fit=print_fit)
    finally:
        view.finish()
    if report.fit is not None and report.fit.mission is not mission:
        mission = report.fit.mission
    flight = report.flight
    print(f"uploaded {_types_text(report.upload.counts)} items" + _readback_text(report.upload))
    print_upload_notes(report.upload)
    completed = f"completed ({flight.completed_by})" if flight.mission_completed else "NOT completed"
    print(f"waypoints reached: {len(set(flight.waypoints_reached))} of {len(mission.items)} items "
          f"({report.waypoints_total} waypoints); mission {completed}")
    airborne = "unknown (the vehicle sent no clock)" if flight.flight_time_s is None \
        else f"{flight.flight_time_s:.1f} s airborne (vehicle clock)"
    landed = f"landed ({flight.landed_by})" if flight.landed else "NOT seen to land"
    print(f"flight time: {airborne}; track: {flight.distance_m:.0f} m, {len(flight.track)} positions; "
          f"{landed}, {'disarmed' if flight.disarmed else 'armed'}"
          + ("; gave up following it (--flight-timeout-s)" if flight.timed_out else ""))
    if not report.track_checked:
        print(f"the flown track was NOT checked against the obstacle cells: {report.track_problem}")
    elif report.stayed_clear:
        print("the flown track stayed out of every obstacle cell")
    else:
        cells = " ".join(f"{r},{c}" for r, c in report.obstacle_cells_entered[:10])
        print(f"the flown track entered {len(report.obstacle_cells_entered)} obstacle or off-map cells: {cells}")
    if report.comparison is not None:
        cmp = report.comparison
        print(f"flown against predicted: at most {cmp.max_deviation_m:.1f} m off the predicted track; "
              f"closest approach to an obstacle or the map's edge {cmp.closest_approach_m:.1f} m "
              f"(margin {config.vehicle.clearance_margin_m:g} m); flown {cmp.flown_length_m:.0f} m, "
              f"predicted {cmp.predicted_length_m:.0f} m")
    if report.fence_breaches:
        print(f"fence breached {len(report.fence_breaches)} times; first: {report.fence_breaches[0]}")
    if report.ok:
        return EXIT_OK
    why = "the flown track was not checked" if not report.track_checked else "the flight did not end as planned"
    print(f"bcaca-mav: fly: {why} (see above)", file=sys.stderr)
    return EXIT_LINK


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number > 0, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a whole number > 0, got {text!r}")
    return value


def bundled_missions_dir() -> Path:
    """missions/ of the checkout this package runs from, else ./missions."""
    here = Path(__file__).resolve().parents[1] / "missions"
    return here if here.is_dir() else Path("missions")


def _counter_bar(desc: str, unit: str) -> Callable[[int, int], None]:
    """progress(done, total) drawn as a bar (see _bar)."""
    bars: list[tqdm] = []

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(_bar(desc, total, unit))
        bar = bars[0]
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return progress


def cmd_bench_paper(args: argparse.Namespace) -> int:
    from bcaca_mav import reproduce

    missions_dir = Path(args.missions) if args.missions else bundled_missions_dir()
    missions = reproduce.load_paper_missions(missions_dir)
    comparison = reproduce.run_comparison(missions, args.runs, base_seed=args.seed,
                                          progress=_counter_bar("runs", "run"))
    out = Path(args.out)
    written = reproduce.write_report(comparison, out, figures=not args.no_figures)
    print(reproduce.markdown_table(reproduce.summarise(comparison)), end="")
    print(f"wrote {len(written)} files to {out}/ (seeds {args.seed}..{args.seed + args.runs - 1})")
    return EXIT_OK


_SUFFIX_FORMATS = {".plan": "plan", ".waypoints": "waypoints", ".geojson": "geojson", ".json": "geojson",
                   ".png": "png"}


def cmd_export(args: argparse.Namespace) -> int:
    fmt = args.format or _SUFFIX_FORMATS.get(Path(args.output).suffix.lower())
    if fmt is None:
        raise ConfigError(f"export: cannot tell the format from {args.output!r}; give --format "
                          f"{'|'.join(EXPORT_FORMATS)} or an output ending in "
                          f"{', '.join(_SUFFIX_FORMATS)}")
    config = load_mission(args.mission, planner=args.planner, seed=args.seed)
    for path in export_mission(config, fmt, args.output, fence=args.fence):
        print(f"wrote {path}")
    if config.geo is not None:
        print(OFFLINE_NOTE)
    return EXIT_OK


def cmd_plan_batch(args: argparse.Namespace) -> int:
    from bcaca_mav.batch import run_batch, write_outcomes

    entries = load_fleet(args.fleet, planner=args.planner, seed=args.seed)
    where = f"the Dask cluster at {args.dask}" if args.dask else f"{args.workers or os.cpu_count() or 1} processes"
    print(f"planning {len(entries)} missions on {where}", flush=True)
    started = time.perf_counter()
    done = [0]

    def progress(outcome) -> None:
        done[0] += 1
        if sys.stdout.isatty():
            print(f"\r{done[0]}/{len(entries)} planned", end="", flush=True)

    outcomes = run_batch(entries, args.format, workers=args.workers, dask_address=args.dask, on_done=progress)
    elapsed_s = time.perf_counter() - started
    if sys.stdout.isatty():
        print()
    written = write_outcomes(outcomes, Path(args.output))
    print(format_batch_table(outcomes))
    failed = [o for o in outcomes if not o.success]
    print(f"{len(outcomes) - len(failed)} of {len(outcomes)} planned in {elapsed_s:.2f} s "
          f"({len(outcomes) / elapsed_s:.1f} missions/s); wrote {len(written)} files to {args.output} "
          f"(summary: {written[-1]})")
    for o in failed:
        print(f"bcaca-mav: {o.name}: {one_line(o.error)}", file=sys.stderr)
    return EXIT_NO_PATH if failed else EXIT_OK


def cmd_fly_batch(args: argparse.Namespace) -> int:
    import threading

    from bcaca_mav.fleet import FleetOptions, fly_fleet

    if args.sysids is not None and args.connect is None:
        raise ConfigError("fly-batch: --sysids picks vehicles on --connect; the bundled simulator numbers them 1, 2, ...")
    entries = load_fleet(args.fleet, planner=args.planner, seed=args.seed)
    where = args.connect or f"the bundled simulator at {args.speedup:g}x, one vehicle per mission"
    print(f"flying {len(entries)} missions on {where}", flush=True)
    printing = threading.Lock()

    def progress(name: str, sysid: int | None, text: str) -> None:
        with printing:
            print(one_line(f"{name}{'' if sysid is None else f' (system {sysid})'}: {text}"), flush=True)

    options = FleetOptions(link=link_options(args), flight=flight_options(args), sysids=args.sysids,
                           workers=args.workers, dask_address=args.dask)
    report = fly_fleet(entries, options, on_progress=progress)
    print()
    for o in report.outcomes:
        print(one_line(fleet_vehicle_line(o)))
    print()
    print(format_fleet_table(report.outcomes))
    failed = report.failed
    print(f"{len(report.outcomes) - len(failed)} of {len(report.outcomes)} vehicles flew their mission to the end "
          f"in {report.elapsed_s:.1f} s")
    if not failed:
        return EXIT_OK
    print(f"bcaca-mav: fly-batch: failed: {', '.join(f'{o.name} ({o.stage})' for o in failed)}", file=sys.stderr)
    return EXIT_NO_PATH if all(o.stage == "plan" for o in failed) else EXIT_LINK


def fleet_vehicle_line(o) -> str:
    """One vehicle of a fleet flight, in a line."""
    who = f"{o.name} (system {o.sysid})" if o.sysid is not None else o.name
    if o.stage == "plan":
        return f"{who}: NOT planned: {o.error}"
    if o.stage in ("link", "upload"):
        holds = f"; it holds: {o.holding}" if o.holding else ""
        return f"{who}: upload FAILED: {o.error}{holds}"
    if o.report is None:
        return f"{who}: uploaded, then FAILED in flight: {o.error}"
    r, f = o.report, o.report.flight
    parts = [f"mission {'completed' if f.mission_completed else 'NOT completed'}",
             "landed" if f.landed else "NOT seen to land",
             f"{len(set(f.waypoints_reached))} of {len(r.mission.items)} items reached",
             f"{f.distance_m:.0f} m flown" + ("" if f.flight_time_s is None else f" in {f.flight_time_s:.0f} s"),
             "track clear of obstacles" if r.stayed_clear else
             (f"track NOT checked: {r.track_problem}" if not r.track_checked
              else f"track entered {len(r.obstacle_cells_entered)} obstacle cells")]
    if r.fence_breaches:
        parts.append(f"fence breached ({r.fence_breaches[0]})")
    return f"{who}: {'ok' if o.ok else 'FAILED'}: " + "; ".join(parts)


def format_fleet_table(outcomes) -> str:
    rows = [("mission", "system", "stage", "items", "read back", "completed", "landed", "flight s", "track m", "ok")]
    for o in outcomes:
        up, r = o.upload, o.report
        rows.append((o.name, "-" if o.sysid is None else str(o.sysid), o.stage,
                     "-" if up is None else str(sum(up.counts.values())),
                     "-" if up is None else ("yes" if up.verified else "no"),
                     "-" if r is None else ("yes" if r.flight.mission_completed else "NO"),
                     "-" if r is None else ("yes" if r.flight.landed else "NO"),
                     "-" if r is None or r.flight.flight_time_s is None else f"{r.flight.flight_time_s:.0f}",
                     "-" if r is None else f"{r.flight.distance_m:.0f}",
                     "yes" if o.ok else "NO"))
    return _table(rows, left=3)


def format_batch_table(outcomes) -> str:
    rows = [("mission", "planner", "ok", "length m", "turns", "items", "plan ms")]
    for o in outcomes:
        rows.append((o.name, o.planner, "yes" if o.success else "NO", "-" if o.length_m is None else f"{o.length_m:.0f}",
                     "-" if o.turns is None else str(o.turns), "-" if o.mission_items is None else str(o.mission_items),
                     f"{o.plan_time_s * 1000:.1f}"))
    return _table(rows, left=2)


def _table(rows, left: int) -> str:
    """Columns padded to their widest cell: the first ``left`` flush left, the rest right."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) if i < left else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
                     for r in rows)


def cmd_show(args: argparse.Namespace) -> int:
    mission = read_mission_file(args.file, firmware=Firmware(args.firmware))
    print(format_summary(summarize(mission), args.file))
    return EXIT_OK


def add_planner_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--planner", choices=PLANNER_NAMES, help="override the mission's planner")
    p.add_argument("--seed", type=_seed, help="random seed (default: the mission's, else random)")


def _config_from_args(args: argparse.Namespace) -> MissionConfig:
    if args.mission and args.map_file:
        raise ConfigError("plan: give a mission file or --map, not both")
    if args.mission:
        config = load_mission(args.mission, planner=args.planner, seed=args.seed)
        return _replace_rules(config, config.rules, args)
    if not args.map_file:
        raise ConfigError("plan: give a mission file (e.g. missions/classic_g20.yaml) or --map FILE --start R,C --goal R,C")
    if args.start is None or args.goal is None:
        raise ConfigError("plan: --map needs --start ROW,COL and --goal ROW,COL")
    grid = load_map_file(args.map_file, one_is_free=not args.one_is_obstacle)
    start = check_cell(grid, parse_cell_text(args.start, "--start"), "--start")
    goal = check_cell(grid, parse_cell_text(args.goal, "--goal"), "--goal")
    planner = args.planner or "bcaca"
    config = MissionConfig(source=args.map_file, grid=grid, start=start, goal=goal,
                           rules=MoveRules(), planner=planner, params=default_params(planner),
                           seed=args.seed, geo=None, vehicle=VehicleConfig())
    return _replace_rules(config, config.rules, args)


def _replace_rules(config: MissionConfig, rules: MoveRules, args: argparse.Namespace) -> MissionConfig:
    """The command line's move rules over the mission's."""
    max_turn = rules.max_turn_deg if args.max_turn_deg is None \
        else check_turn_limit(args.max_turn_deg, "--max-turn-deg")
    heading = rules.start_heading if args.start_heading is None else heading_index(
        _number_or_text(args.start_heading), "--start-heading")
    corner = rules.corner_cutting or bool(args.corner_cutting)
    # replace(), not a new MoveRules: the vehicle's flyability rules stay.
    return replace(config, rules=replace(rules, max_turn_deg=max_turn, corner_cutting=corner, start_heading=heading))


def _number_or_text(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def plan_json(result: PlanResult) -> dict[str, object]:
    def num(x: float) -> float | None:
        return x if math.isfinite(x) else None

    return {
        "planner": result.planner,
        "success": result.success,
        "path": [list(c) for c in result.path],
        "length_cells": num(result.length_cells),
        "colony_best_length_cells": num(result.colony_best_length_cells),
        "turns": result.turns,
        "max_turn_deg": result.max_turn_deg,
        "ants_per_round": result.ants_per_round,
        "ants_lost_per_round": list(result.ants_lost_per_round),
        "best_length_per_round": [num(x) for x in result.best_length_per_round],
        "time_s": result.time_s,
        "seed": result.seed,
    }


def cmd_plan(args: argparse.Namespace) -> int:
    config = _config_from_args(args)
    result = plan_mission(config)
    if args.json:
        print(json.dumps(plan_json(result)))
    else:
        print(config.grid.to_ascii(result.path, config.start, config.goal))
        print(f"planner: {result.planner}  seed: {result.seed}")
        if config.geo is not None:
            print(OFFLINE_NOTE)
        if result.success:
            print(f"length: {result.length_cells:.4f} cells  turns: {result.turns}  "
                  f"sharpest turn: {result.max_turn_deg} deg  time: {1000 * result.time_s:.1f} ms")
        else:
            print("no path found")
        if result.ants_lost_per_round:
            print(f"ants lost: {result.ants_lost} of {result.ants_total}  "
                  f"(per round: {' '.join(map(str, result.ants_lost_per_round))})")
            if result.success and result.colony_best_length_cells != result.length_cells:
                print(f"ants' own best: {result.colony_best_length_cells:.4f} cells "
                      f"(before {'the corridor search' if result.planner == 'bcaca-guided' else 'the shortcuts'})")
    if not result.success:
        print(f"bcaca-mav: {config.source}: {result.planner} found no path", file=sys.stderr)
        return EXIT_NO_PATH
    return EXIT_OK


def one_line(text: str) -> str:
    """An error as one line: a newline or other control character that came in with a
    file name or an argument is shown escaped, not obeyed."""
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                            format="%(levelname)s %(name)s: %(message)s")
        if not getattr(args, "handler", None):
            parser.print_help()
            return EXIT_BAD_INPUT
        return args.handler(args)
    except BcacaMavError as e:
        clear_line = "\r\x1b[K" if sys.stderr.isatty() else ""
        print(f"{clear_line}bcaca-mav: {one_line(str(e))}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("bcaca-mav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
