"""`bcaca-mav`: parses arguments, calls workflow, prints. No logic here.

Exit codes: 0 success, 2 bad input, 3 no path, 4 link or vehicle error.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TextIO

from bcaca_mav import __version__
from bcaca_mav.config import (
    PLANNER_NAMES,
    MissionConfig,
    VehicleConfig,
    check_cell,
    check_turn_limit,
    default_params,
    heading_index,
    load_mission,
    parse_cell_text,
)
from bcaca_mav.errors import BcacaMavError, ConfigError
from bcaca_mav.grid import load_map_file
from bcaca_mav.link.bridge import ItemReached, OnFailure, Position, TransferProgress
from bcaca_mav.mission.formats.plan import write_plan
from bcaca_mav.mission.formats.wpl import write_wpl
from bcaca_mav.mission.items import Firmware
from bcaca_mav.mission.summary import format_summary, read_mission_file, summarize
from bcaca_mav.planning.moves import MoveRules
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.workflow import (
    DEFAULT_SIM_SPEEDUP,
    EXPORT_FORMATS,
    build_from_config,
    connect,
    export_mission,
    fly,
    mission_from_file,
    plan_mission,
)

EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_PATH, EXIT_LINK = 0, 2, 3, 4
ON_FAILURE_CHOICES = tuple(o.value for o in OnFailure)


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
    parser = _Parser(prog="bcaca-mav", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"bcaca-mav {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("plan", help="plan a path on a grid map and print it")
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

    b = sub.add_parser("bench", help="reproduce the paper's comparisons")
    bench_sub = b.add_subparsers(dest="bench", metavar="BENCH", parser_class=_Parser, required=True)
    bp = bench_sub.add_parser("paper", help="traditional ACA vs BCACA on the paper's maps: table and figures")
    bp.add_argument("--runs", type=_positive_int, default=50, help="runs per planner and map (default 50)")
    bp.add_argument("--seed", type=_seed, default=0, help="seed of run 0; run i uses seed + i (default 0)")
    bp.add_argument("--out", default="paper-results", help="output folder (default paper-results)")
    bp.add_argument("--missions", help="folder with paper_concave.yaml and paper_same_side.yaml "
                                       "(default: the bundled missions)")
    bp.add_argument("--no-figures", action="store_true", help="only the table and results.json")
    bp.set_defaults(handler=cmd_bench_paper)

    e = sub.add_parser("export", help="plan, build the waypoint mission and write it to a file")
    e.add_argument("mission", help="mission file (YAML) with geo and vehicle sections")
    e.add_argument("--format", choices=EXPORT_FORMATS,
                   help="file format (default: from the output's suffix)")
    e.add_argument("-o", "--output", required=True, help="output file")
    e.add_argument("--fence", action="store_true",
                   help="include the geofence: map boundary included, obstacles excluded")
    add_planner_options(e)
    e.set_defaults(handler=cmd_export)

    s = sub.add_parser("show", help="print a readable summary of a .plan or .waypoints file")
    s.add_argument("file", help="a .plan, .waypoints or .geojson mission file")
    s.add_argument("--firmware", choices=("ardupilot", "px4"), default="ardupilot",
                   help=".waypoints only: px4 takes line 0 as home, not an item (default ardupilot)")
    s.set_defaults(handler=cmd_show)

    u = sub.add_parser("upload", help="upload a mission to a vehicle and verify it by reading it back")
    u.add_argument("file", help="mission file (YAML, planned now), or a .plan or .waypoints file")
    add_link_options(u, required=True)
    u.add_argument("--fence", action="store_true", help="upload the geofence too")
    u.add_argument("--no-verify", action="store_true", help="skip the read-back comparison")
    add_on_failure_option(u)
    add_planner_options(u)
    u.set_defaults(handler=cmd_upload)

    d = sub.add_parser("download", help="download the vehicle's mission, fence and rally points")
    add_link_options(d, required=True)
    d.add_argument("-o", "--output", required=True, help="output file: .plan or .waypoints")
    d.set_defaults(handler=cmd_download)

    c = sub.add_parser("clear", help="clear the vehicle's mission, fence and rally points")
    add_link_options(c, required=True)
    c.set_defaults(handler=cmd_clear)

    f = sub.add_parser("fly", help="plan, upload, verify, arm, fly the mission and report (the bundled "
                                   "simulator unless --connect)")
    f.add_argument("mission", help="mission file (YAML) with geo and vehicle sections")
    add_link_options(f, required=False)
    f.add_argument("--fence", action="store_true", help="upload the geofence too")
    add_on_failure_option(f)
    f.add_argument("--speedup", type=_positive_float, default=DEFAULT_SIM_SPEEDUP,
                   help=f"the bundled simulator's speed-up (default {DEFAULT_SIM_SPEEDUP:g})")
    f.add_argument("--flight-timeout-s", type=_positive_float, default=600.0,
                   help="give up following the flight after this many seconds (default 600)")
    add_planner_options(f)
    f.set_defaults(handler=cmd_fly)
    return parser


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


def add_link_options(p: argparse.ArgumentParser, *, required: bool) -> None:
    p.add_argument("--connect", required=required, metavar="URL",
                   help="udpin:127.0.0.1:14550, udpout:HOST:PORT, tcp:HOST:PORT, or a serial device"
                   + ("" if required else " (default: start the bundled simulator)"))
    p.add_argument("--baud", type=_positive_int, default=57600, help="serial baud rate (default 57600)")
    p.add_argument("--heartbeat-timeout-s", type=_positive_float, default=10.0,
                   help="how long to wait for the vehicle's heartbeat (default 10)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file (64 hex characters)")
    p.add_argument("--target-system", type=_system_id, metavar="N",
                   help="the vehicle's system id, when the link carries several (default: the first heard)")
    p.add_argument("--target-component", type=_system_id, metavar="N",
                   help="the autopilot's component id (default: that of the first heartbeat)")
    p.add_argument("--fast-recovery", action="store_true",
                   help="lossy radios: adapt transfer timeouts to the measured round trip and resend ahead "
                        "(sends items before the vehicle asks; off by default)")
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


def _types_text(counts: dict) -> str:
    return ", ".join(f"{n} {mt.name.lower()}" for mt, n in counts.items())


def _upload_bar() -> Callable[[TransferProgress], None]:
    bars: dict[object, ProgressBar] = {}

    def on_progress(p: TransferProgress) -> None:
        bar = bars.setdefault(p.mission_type, ProgressBar(f"upload {p.mission_type.name.lower():7s}"))
        bar(p.done, p.total)

    return on_progress


def _connect(args: argparse.Namespace):
    return connect(args.connect, timeout_s=args.heartbeat_timeout_s, signing_key=args.signing_key,
                   baud=args.baud, fast_recovery=args.fast_recovery, allow_remote=args.allow_remote,
                   target_system=args.target_system, target_component=args.target_component)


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
    mission = mission_from_file(args.file, fence=args.fence, planner=args.planner, seed=args.seed)
    with _connect(args) as bridge:
        report = bridge.upload(mission, verify=not args.no_verify, on_progress=_upload_bar(),
                               on_failure=args.on_failure)
        print(f"uploaded {_types_text(report.counts)} items to system {bridge.target_system} "
              f"({bridge.profile.name}) in {report.elapsed_s:.2f} s" + _readback_text(report))
        print_upload_notes(report)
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


class _FlightProgress:
    """Waypoints reached and distance flown, on one line."""

    def __init__(self, waypoints: int):
        self.bar = ProgressBar("flight        ")
        self.reached: set[int] = set()
        self.total = waypoints
        self.distance_m = 0.0

    def __call__(self, event: object) -> None:
        if isinstance(event, ItemReached):
            self.reached.add(event.seq)
        elif isinstance(event, Position):
            self.distance_m = event.distance_m
        else:
            return
        self.bar(min(len(self.reached), self.total), self.total, f"items reached, {self.distance_m:.0f} m flown",
                 final=False)


def cmd_fly(args: argparse.Namespace) -> int:
    config = load_mission(args.mission, planner=args.planner, seed=args.seed)
    result, mission = build_from_config(config, fence=args.fence)
    progress = _FlightProgress(len(mission.items))
    where = args.connect or f"the bundled simulator at {args.speedup:g}x"
    print(f"planned {result.length_cells:.2f} cells with {result.planner} "
          f"({result.ants_lost} of {result.ants_total} ants lost); {len(mission.items)} mission items; "
          f"flying on {where}")
    report = fly(config, connect_url=args.connect, fence=args.fence, speedup=args.speedup,
                 signing_key=args.signing_key, timeout_s=args.flight_timeout_s, fast_recovery=args.fast_recovery,
                 heartbeat_timeout_s=args.heartbeat_timeout_s, baud=args.baud, allow_remote=args.allow_remote,
                 on_upload=_upload_bar(), on_flight=progress, result=result, mission=mission,
                 on_failure=args.on_failure, target_system=args.target_system,
                 target_component=args.target_component)
    progress.bar.finish()
    flight = report.flight
    print(f"uploaded {_types_text(report.upload.counts)} items" + _readback_text(report.upload))
    print_upload_notes(report.upload)
    print(f"waypoints reached: {len(set(flight.waypoints_reached))} of {len(mission.items)} items "
          f"({report.waypoints_total} waypoints); mission {'completed' if flight.mission_completed else 'NOT completed'}")
    print(f"flight time: {flight.flight_time_s:.1f} s; track length: {flight.distance_m:.0f} m; "
          f"{'landed' if flight.landed else 'still airborne'}, {'disarmed' if flight.disarmed else 'armed'}")
    if report.stayed_clear:
        print("the flown track stayed out of every obstacle cell")
    else:
        cells = " ".join(f"{r},{c}" for r, c in report.obstacle_cells_entered[:10])
        print(f"the flown track entered {len(report.obstacle_cells_entered)} obstacle or off-map cells: {cells}")
    if report.fence_breaches:
        print(f"the simulator reported {report.fence_breaches} fence breaches")
    ok = flight.mission_completed and flight.landed and report.stayed_clear and not flight.timed_out
    if not ok:
        print("bcaca-mav: fly: the flight did not end as planned (see above)", file=sys.stderr)
    return EXIT_OK if ok else EXIT_LINK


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


class ProgressBar:
    """A one-line progress bar, redrawn in place; drawn only on a terminal,
    so that piped output and logs stay clean."""

    def __init__(self, label: str, width: int = 30, stream: TextIO | None = None,
                 enabled: bool | None = None):
        self.label, self.width = label, width
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._open = False

    def __call__(self, done: int, total: int, extra: str = "", final: bool = True) -> None:
        if not self.enabled:
            return
        filled = int(self.width * min(done, total) / max(total, 1))
        print(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} {extra}",
              end="", file=self.stream, flush=True)
        self._open = True
        if final and done >= total:
            self.finish()

    def finish(self) -> None:
        if self._open:
            print(file=self.stream, flush=True)
            self._open = False


def cmd_bench_paper(args: argparse.Namespace) -> int:
    from bcaca_mav import reproduce

    missions_dir = Path(args.missions) if args.missions else bundled_missions_dir()
    missions = reproduce.load_paper_missions(missions_dir)
    comparison = reproduce.run_comparison(missions, args.runs, base_seed=args.seed,
                                          progress=ProgressBar("runs"))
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
    return EXIT_OK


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
    return replace(config, rules=MoveRules(max_turn_deg=max_turn, corner_cutting=corner, start_heading=heading))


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
                      f"(before the corridor search)")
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
