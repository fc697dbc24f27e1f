"""``bcaca-sim`` / ``python -m sim``: run the simulated vehicle(s) until interrupted."""

from __future__ import annotations

import argparse
import errno
import logging
import signal
import sys
import threading
from collections.abc import Sequence
from typing import NoReturn

from .config import DEFAULT_HOME, SimulatorConfig
from .items import Firmware, VehicleType
from .server import Simulator
from .signing import SigningKeyError, load_key

PROG = "bcaca-sim"
# Exit codes, as bcaca-mav's: 0 stopped cleanly (Ctrl-C, SIGTERM), 2 bad option or value,
# 4 cannot listen (the port is taken, or not allowed) or the simulator stopped on an error.
EXIT_OK, EXIT_USAGE, EXIT_LINK = 0, 2, 4


class UsageError(Exception):
    pass


def _say_error(text: str) -> None:
    """One line on stderr: a newline or control character that came in with an
    argument is shown escaped, so the message cannot be split or forged."""
    shown = "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)
    print(f"{PROG}: error: {shown}", file=sys.stderr)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, no usage dump
        raise UsageError(message)


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"expected LAT,LON[,ALT], got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers LAT,LON[,ALT], got {text!r}") from None
    if len(values) == 2:
        values.append(0.0)
    return values[0], values[1], values[2]


def _homes_file(path: str) -> list[tuple[float, float, float]]:
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"--homes-file {path}: cannot read it ({exc})") from None
    homes = []
    for number, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        try:
            homes.append(_home(text))
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--homes-file {path}: line {number}: {exc}") from None
    if not homes:
        raise UsageError(f"--homes-file {path}: no home in it (a line LAT,LON[,ALT] per vehicle)")
    return homes


def _vehicle_homes(args: argparse.Namespace) -> dict:
    """The config's home or homes: one --home for every vehicle, or one per vehicle."""
    homes = _homes_file(args.homes_file) if args.homes_file else args.home or [DEFAULT_HOME]
    if len(homes) == 1 and not args.homes_file:
        return {"home": homes[0]}
    if len(homes) != args.vehicles:
        given = (
            f"--homes-file {args.homes_file} lists {len(homes)} homes" if args.homes_file else f"--home given {len(homes)} times"
        )
        raise UsageError(
            f"{given} for {args.vehicles} vehicles (--vehicles): give one home per vehicle"
            + ("" if args.homes_file else ", or one for all")
        )
    return {"homes": tuple(homes)}


def _probability(text: str) -> float:
    try:
        p = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability, got {text!r}") from None
    if not 0.0 <= p <= 1.0:
        raise argparse.ArgumentTypeError(f"0 <= probability <= 1, got {text}")
    return p


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number after {name.strip()}=, got {value!r}") from None


def _params(pairs: list[tuple[str, float]] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, value in pairs or ():
        if name in out:
            raise UsageError(f"--param {name} given twice")
        out[name] = value
    return out


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="A simulated MAVLink vehicle (ArduPilot or PX4 flavour) "
        "for ground-station tests: missions, commands, flight faster than real time.",
        epilog="Exit codes: 0 stopped cleanly, 2 bad option or value, 4 cannot listen (e.g. the port is taken) "
        "or the simulator stopped on an error.",
    )
    p.add_argument(
        "--listen",
        default="udpin:127.0.0.1:14550",
        help="udpin:HOST:PORT, tcpin:HOST:PORT or udpout:HOST:PORT (default %(default)s; port 0 picks a free one)",
    )
    p.add_argument("--allow-remote", action="store_true", help="allow listening on an address other than loopback")
    p.add_argument("--sysid", type=int, default=1, help="system id of the first vehicle")
    p.add_argument("--vehicles", type=int, default=1, help="number of vehicles, with consecutive system ids, on the one link")
    p.add_argument("--type", dest="vehicle_type", default=VehicleType.COPTER.value, choices=[t.value for t in VehicleType])
    p.add_argument(
        "--firmware",
        default=Firmware.ARDUPILOT.value,
        choices=[f.value for f in Firmware],
        help="ArduPilot: seq 0 is home, ArduCopter/ArduPlane modes; PX4: no home item, PX4 modes",
    )
    homes = p.add_mutually_exclusive_group()
    homes.add_argument(
        "--home",
        type=_home,
        action="append",
        metavar="LAT,LON[,ALT]",
        help="home position, degrees and metres above sea level; once for all the vehicles (each further one "
        "5 m east of the last), or once per vehicle in sysid order",
    )
    homes.add_argument(
        "--homes-file",
        metavar="FILE",
        help="one home per vehicle, in sysid order: a line LAT,LON[,ALT] each ('#' starts a comment)",
    )
    p.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second")
    p.add_argument("--max-items", type=int, default=650, help="capacity of each plan (mission, fence, rally)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key: a file of 64 hex characters")
    p.add_argument(
        "--ready-after",
        "--gps-delay",
        dest="ready_after",
        type=float,
        default=SimulatorConfig.ready_after_s,
        metavar="S",
        help="simulated seconds after start before the EKF and GPS are ready; arming is refused "
        "until then, as on a booting autopilot (default %(default)s; 0: ready at once)",
    )
    p.add_argument(
        "--telemetry-max-hz",
        type=float,
        default=10.0,
        metavar="HZ",
        help="wall-clock cap on each telemetry stream (default %(default)s)",
    )
    p.add_argument(
        "--param",
        type=_param,
        action="append",
        metavar="NAME=VALUE",
        help="a parameter value over the firmware's default, e.g. WP_SPD=5 (ArduCopter) or "
        "AIRSPEED_CRUISE=30 (ArduPlane); repeatable; PARAM_SET can change it at run time",
    )
    faults = p.add_argument_group("link faults")
    faults.add_argument("--drop", type=_probability, default=0.0, metavar="P")
    faults.add_argument("--duplicate", type=_probability, default=0.0, metavar="P")
    faults.add_argument("--reorder", type=_probability, default=0.0, metavar="P")
    faults.add_argument("--delay-ms", type=float, default=0.0, metavar="D")
    faults.add_argument("--baud", type=int, default=None, metavar="B", help="bandwidth of an emulated telemetry radio")
    faults.add_argument("--seed", type=int, default=None, help="seed for the fault model")
    p.add_argument("--log-level", default="WARNING", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    return p


def config_from_args(args: argparse.Namespace) -> SimulatorConfig:
    key = load_key(args.signing_key) if args.signing_key else None
    return SimulatorConfig(
        listen=args.listen,
        sysid=args.sysid,
        vehicles=args.vehicles,
        vehicle_type=args.vehicle_type,
        firmware=args.firmware,
        **_vehicle_homes(args),
        speedup=args.speedup,
        max_items=args.max_items,
        signing_key=key,
        drop=args.drop,
        duplicate=args.duplicate,
        reorder=args.reorder,
        delay_ms=args.delay_ms,
        baud=args.baud,
        seed=args.seed,
        allow_remote=args.allow_remote,
        ready_after_s=args.ready_after,
        telemetry_max_hz=args.telemetry_max_hz,
        params=_params(args.param),
    )


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        config = config_from_args(args)
    except (UsageError, ValueError, SigningKeyError) as exc:
        _say_error(str(exc))
        return EXIT_USAGE
    logging.basicConfig(level=args.log_level, format="%(levelname)s %(name)s: %(message)s")
    if not config.endpoint.loopback:
        print(f"{PROG}: warning: listening on {config.endpoint}, reachable from other machines", file=sys.stderr)
    sim = Simulator(config)
    try:
        sim.start()
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            why = "the port is taken (another simulator or a SITL?); choose another port, or 0 for a free one"
        else:
            why = exc.strerror or str(exc)
        _say_error(f"cannot listen on {config.listen}: {why}")
        return EXIT_LINK
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    # the handlers go in before the address is printed: whoever reads it may stop us at once
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f"{PROG}: {sim.describe()}", flush=True)
    try:
        while not stop.is_set() and sim.running:
            stop.wait(0.5)
    finally:
        sim.stop()  # before the handlers go back, so a second Ctrl-C cannot cut it short
        for s, handler in previous.items():
            signal.signal(s, handler)
    if sim.error is not None:
        _say_error(f"simulator stopped: {sim.error}")
        return EXIT_LINK
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
