"""A fleet flown on one link: every mission of a fleet file planned, uploaded to
its own vehicle (by system id), flown at the same time, and each one reported.

Planning runs on the batch engine (bcaca_mav.batch: processes, or a Dask
cluster). The vehicles share one connection (bcaca_mav.link.shared): without
``connect_url`` the bundled simulator is started with one vehicle per mission,
system ids 1, 2, ... in the fleet file's order, each at its mission's home;
with it, the missions go in the fleet file's order to the system ids given, or
else to the vehicles heard, lowest id first, and the counts must agree.

Every vehicle has a thread: its upload (read back), then its arming, mission
start and flight, followed to its landing; all at once. A vehicle takes off as
soon as its own upload has landed, not after the others': one that does not
answer holds nobody on the ground while its retries run out. A vehicle that
fails (its upload, arming, or its flight) does not stop the others; its outcome
says at which stage and why, and after a failed upload what the vehicle holds.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from functools import partial

from bcaca_mav.batch import map_entries
from bcaca_mav.config import FleetEntry
from bcaca_mav.errors import BcacaMavError, LinkError
from bcaca_mav.link.bridge import Bridge, UploadFailed, UploadReport
from bcaca_mav.link.options import LinkOptions
from bcaca_mav.link.shared import SharedLink
from bcaca_mav.mission.items import Mission
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.vehicle_check import fit_to_vehicle
from bcaca_mav.workflow import (
    DEFAULT_SIM_SPEEDUP,
    FlightOptions,
    FlyReport,
    build_from_config,
    flight_report,
    simulator_breaches,
    start_simulator,
)

log = logging.getLogger(__name__)

#: Speed-up of the bundled simulator for a fleet: half that of `fly`. The vehicles
#: share one simulator thread and one process with their bridges; six at 20x on a
#: busy 2-core machine (load 12) left 5.4 s of flight without a position, more than
#: MAX_TRACK_GAP_S checks, where 10x kept every track checked.
DEFAULT_FLEET_SPEEDUP = DEFAULT_SIM_SPEEDUP / 2


@dataclass(frozen=True)
class BuiltMission:
    """One entry planned and built in a worker: the path and the mission, or why not."""

    name: str
    result: PlanResult | None
    mission: Mission | None
    plan_time_s: float
    error: str = ""


def build_entry(entry: FleetEntry, fence: bool = False) -> BuiltMission:
    """Plan and build one mission (in a worker); a planning failure is an outcome."""
    started = time.perf_counter()
    try:
        result, mission = build_from_config(entry.config, fence=fence)
    except BcacaMavError as exc:  # no path, a turn it may not fly, no geo section
        return BuiltMission(entry.name, None, None, time.perf_counter() - started, str(exc))
    return BuiltMission(entry.name, result, mission, time.perf_counter() - started)


#: What a vehicle holds when its mission was refused before the upload began.
NOTHING_SENT = "nothing was uploaded: the vehicle holds what it held before"

#: Stages a vehicle goes through; an outcome names the last one it reached.
PLAN, LINK, UPLOAD, FLIGHT, DONE = "plan", "link", "upload", "flight", "done"


@dataclass(frozen=True)
class VehicleOutcome:
    """What became of one mission of the fleet. ``stage``: where it stopped (DONE
    when it flew to the end); ``error``: why it failed there; ``holding``: after a
    failed upload, what the vehicle holds (and what was done about it)."""

    name: str
    sysid: int | None
    stage: str
    plan_time_s: float = 0.0
    upload: UploadReport | None = None
    report: FlyReport | None = None
    error: str = ""
    holding: str = ""

    @property
    def ok(self) -> bool:
        return self.stage == DONE and self.report is not None and self.report.ok


@dataclass(frozen=True)
class FleetReport:
    """The whole fleet: one outcome per mission, in the fleet file's order."""

    outcomes: tuple[VehicleOutcome, ...]
    link: str
    elapsed_s: float
    simulated: bool  # the bundled simulator flew it

    @property
    def ok(self) -> bool:
        return all(o.ok for o in self.outcomes)

    @property
    def failed(self) -> tuple[VehicleOutcome, ...]:
        return tuple(o for o in self.outcomes if not o.ok)


#: What fly_fleet tells as it goes: (mission name, system id or None, what happened).
Progress = Callable[[str, "int | None", str], None]


@dataclass(frozen=True)
class FleetOptions:
    """How the fleet is flown: the one link (``link``; its target system and
    component aside, since ``sysids`` pick the vehicles), each vehicle's flight
    (``flight``, as for workflow.fly; its speedup is the bundled simulator's, which
    the vehicles share), and the fleet's own: where it is planned (``workers``,
    ``dask_address``) and the mission protocol's timeouts (None: its defaults)."""

    link: LinkOptions = LinkOptions()
    flight: FlightOptions = FlightOptions(speedup=DEFAULT_FLEET_SPEEDUP)
    sysids: tuple[int, ...] | None = None  # with link.connect_url: the vehicles, in the fleet's order
    workers: int | None = None
    dask_address: str | None = None
    transfer_timeout_s: float | None = None
    retries: int | None = None


def fly_fleet(
    entries: Sequence[FleetEntry],
    options: FleetOptions | None = None,
    *,
    on_progress: Progress | None = None,
    on_link: Callable[[SharedLink, object], None] | None = None,
) -> FleetReport:
    """Plan every entry, then upload and fly each on its own vehicle of one link.

    Raises LinkError before anything is uploaded when the vehicles heard do not
    match the fleet (which missions lack a vehicle, or which vehicles a mission);
    every other failure is one vehicle's outcome. ``on_link(link, sim)`` is
    called once the link is open (sim: the bundled simulator, or None), before
    the uploads: for tools and tests that act on the vehicles meanwhile."""
    options = options or FleetOptions()
    started = time.monotonic()
    tell = on_progress or (lambda name, sysid, text: None)
    built = map_entries(
        partial(build_entry, fence=options.flight.fence), entries, workers=options.workers, dask_address=options.dask_address
    )
    for b in built:
        tell(b.name, None, f"planned in {b.plan_time_s:.2f} s" if b.mission is not None else f"NOT planned: {b.error}")
    if all(b.mission is None for b in built):
        outcomes = tuple(VehicleOutcome(b.name, None, PLAN, b.plan_time_s, error=b.error) for b in built)
        return FleetReport(outcomes, options.link.connect_url or "", time.monotonic() - started, options.link.connect_url is None)
    sim = None
    if options.link.connect_url is None:
        sim = start_simulator([(e.config, b.mission) for e, b in zip(entries, built)], options.flight.speedup)
    try:
        url = options.link.connect_url or sim.connect_url
        opts = options.link
        with SharedLink.open(url, signing_key=opts.signing_key, baud=opts.baud, allow_remote=opts.allow_remote) as link:
            sysids = _vehicles_for(link, entries, options, tuple(sim.config.sysids) if sim is not None else None)
            if on_link is not None:
                on_link(link, sim)
            outcomes = _fly_all(link, sim, entries, built, sysids, options, tell)
    finally:
        if sim is not None:
            sim.stop()
    return FleetReport(tuple(outcomes), url, time.monotonic() - started, sim is not None)


def _vehicles_for(
    link: SharedLink, entries: Sequence[FleetEntry], options: FleetOptions, simulated: tuple[int, ...] | None
) -> tuple[int, ...]:
    """The system id that flies each entry; LinkError when the vehicles heard and the
    fleet do not agree."""
    wanted = simulated or options.sysids
    if wanted is not None and len(wanted) != len(entries):
        raise LinkError(f"{len(entries)} missions for {len(wanted)} system ids ({_ids(wanted)}): give one system id per mission")
    heard = link.discover(options.link.heartbeat_timeout_s, sysids=wanted, count=len(entries))
    if wanted is not None:
        missing = [(e.name, s) for e, s in zip(entries, wanted) if s not in heard]
        if missing:
            lacking = ", ".join(f"{name} (system {s})" for name, s in missing)
            raise LinkError(
                f"{link.url}: no HEARTBEAT within {options.link.heartbeat_timeout_s:g} s from the vehicles of {lacking}; "
                f"heard {_ids(sorted(heard)) or 'no vehicle'}"
            )
        return tuple(wanted)
    found = tuple(sorted(heard))
    if len(found) != len(entries):
        if len(found) < len(entries):
            lacking = ", ".join(e.name for e in entries[len(found) :])
            why = f"no vehicle for {lacking}"
        else:
            why = f"systems {_ids(found[len(entries) :])} would have no mission; pick the vehicles with --sysids"
        raise LinkError(
            f"{link.url}: the fleet has {len(entries)} missions and {len(found)} vehicles answered "
            f"(systems {_ids(found) or 'none'}) within {options.link.heartbeat_timeout_s:g} s: {why}"
        )
    return found


def _ids(sysids: Sequence[int]) -> str:
    return ", ".join(map(str, sysids))


def _fly_all(link, sim, entries, built, sysids, options: FleetOptions, tell) -> list[VehicleOutcome]:
    transfer = {}
    if options.transfer_timeout_s is not None:
        transfer["transfer_timeout_s"] = options.transfer_timeout_s
    if options.retries is not None:
        transfer["retries"] = options.retries
    outcomes: list[VehicleOutcome] = [
        VehicleOutcome(b.name, s, PLAN if b.mission is None else LINK, b.plan_time_s, error=b.error)
        for b, s in zip(built, sysids)
    ]
    flying = [i for i, o in enumerate(outcomes) if o.stage == LINK]
    bridges: dict[int, Bridge] = {
        i: link.bridge(sysids[i], fast_recovery=options.link.fast_recovery, plan_cache=options.link.plan_cache(), **transfer)
        for i in flying
    }
    lock = threading.Lock()

    def update(i: int, **changes) -> None:
        with lock:
            outcomes[i] = replace(outcomes[i], **changes)

    fitted: dict[int, tuple] = {}  # i -> (config, result, mission) as fitted to its vehicle

    def upload(i: int) -> None:
        bridge, b, name = bridges[i], built[i], built[i].name
        update(i, stage=UPLOAD)
        try:
            bridge.wait_until_booted()  # a vehicle just started takes no upload yet
            # Each vehicle decides as for fly: its parameters, where it stands, its pre-arm rules.
            try:
                fit = fit_to_vehicle(bridge, entries[i].config, b.result, b.mission, fence=options.flight.fence,
                                     position_timeout_s=options.flight.arm_timeout_s)
            except BcacaMavError as exc:
                update(i, error=str(exc), holding=NOTHING_SENT)
                tell(name, sysids[i], f"NOT uploaded: {exc}")
                return
            fitted[i] = (fit.config, fit.result, fit.mission)
            for line in fit.lines():
                tell(name, sysids[i], line)
            report = bridge.upload(fit.mission, verify=options.flight.verify, on_failure=options.flight.on_failure)
        except UploadFailed as exc:
            holding = exc.outcome.line()
            update(i, error=str(exc).removesuffix(f"; {holding}"), holding=holding)
            tell(name, sysids[i], f"upload FAILED: {exc}")
            return
        except BcacaMavError as exc:
            update(i, error=str(exc))
            tell(name, sysids[i], f"upload FAILED: {exc}")
            return
        update(i, stage=FLIGHT, upload=report)
        checked = "read back and matched" if report.verified else "not read back"
        tell(name, sysids[i], f"uploaded {sum(report.counts.values())} items in {report.elapsed_s:.2f} s, {checked}")

    def fly(i: int) -> None:
        bridge, b = bridges[i], built[i]
        config, result, mission = fitted[i]
        try:
            bridge.arm(armable_timeout_s=options.flight.arm_timeout_s)
            bridge.start_mission()
            tell(b.name, sysids[i], "armed; mission started")
            flight = bridge.monitor(timeout_s=options.flight.timeout_s, mission=mission)
        except BcacaMavError as exc:
            update(i, error=str(exc))
            tell(b.name, sysids[i], f"flight FAILED: {exc}")
            return
        breaches = flight.fence_breaches
        if sim is not None and not breaches:
            breaches = simulator_breaches(sim, sysids[i])
        report = flight_report(config, result, mission, outcomes[i].upload, flight, breaches)
        update(i, stage=DONE, report=report)
        tell(b.name, sysids[i], "flown to the end" if report.ok else "flight did NOT end as planned")

    def upload_and_fly(i: int) -> None:
        upload(i)
        if outcomes[i].stage == FLIGHT:
            fly(i)

    try:
        with ThreadPoolExecutor(max_workers=max(1, len(flying)), thread_name_prefix="fleet-vehicle") as pool:
            list(pool.map(upload_and_fly, flying))
    finally:
        for bridge in bridges.values():
            bridge.close()
    return outcomes
