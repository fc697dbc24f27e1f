"""Fault-injected soak of the whole upload path: random plans through a lossy relay.

    python bench/soak.py [--uploads 1000] [--seed 0] [--rates 0,5,10,20,30]
                         [--duplicate 5] [--reorder 5] [--delay-ms 1]
                         [--jobs 5] [--split 2] [--fast-recovery | --spec-timing] [--sitl]
    python bench/soak.py --tools [--per-tool 3] [--items 100] [--rates 20,5]

The bridge runs with its default settings (timing as the firmware tolerates, the
plan cache in memory) unless --fast-recovery (round-trip timing and send-ahead
forced) or --spec-timing (the spec's fixed timeouts, items only as asked for).
--tools compares, on the same relay and in the same run, bcaca-mav's defaults,
--fast-recovery and --spec-timing with MAVProxy (`wp load`) and MAVSDK
(MissionRaw.upload_mission): --per-tool uploads of an --items mission per tool and
drop rate, each into a fresh simulator, each classified by a download over a
clean link (verified: the tool said it landed and the vehicle holds it).

With --sitl the vehicle is ArduCopter SITL (../shared/ardupilot,
or $BCACA_ARDUPILOT_DIR; SPEEDUP 10): the relay stands in front of its SERIAL1
(``--serial1 udpclient:127.0.0.1:PORT``) and the clean link is SERIAL0.

The uploads are spread evenly over the drop rates; with --jobs the rates (cut
into --split parts each) run side by side in worker processes, each part with
its own simulator and relay and seed. For each rate a fresh
simulator (ArduPilot flavour, in its own process) and a fresh lossy relay
(tests/reliability/lossy_relay.py, the simulator's fault model on a UDP
forwarder) stand between the bridge and the vehicle; the relay drops,
duplicates, reorders and delays packets in both directions.
Each upload is a random plan: mission, fence or rally, 1 to 700 items (a fence
at most 70, rally points 46: what ArduPilot takes), random contents within range,
every field ArduCopter keeps in the form it keeps it (FirmwareProfile.sendable),
so that what the vehicle must hold is known exactly. ``Bridge.upload_items``
sends it through the relay with read-back, as a user's upload does (previous
plan read first, unless known by its opaque id; a failure that leaves a mix
restored);
then a second bridge, on a clean link straight to the vehicle with another
system id, downloads what the vehicle holds, and the upload is classified:

- verified: the vehicle holds the new items (and the bridge said so);
- failed-and-previous-intact: the bridge raised UploadFailed, saying the
  vehicle kept its previous plan, and it holds exactly that;
- failed-and-restored: the failure left a mix, the bridge restored the
  previous plan and said so, and the vehicle holds exactly that;
- failed-but-landed: the bridge raised, saying the vehicle holds the new
  plan, and it does (an ACK lost, nothing half-written);
- corrupt: a failure that left anything else (a mix left behind, or the
  bridge's account of it wrong);
- silent: the bridge said success and the vehicle holds something else.

Prints the machine and the parameters, then one Markdown table: per drop rate,
uploads, each class, median and 95th-percentile
upload time (the bridge's call, read-back included), and retries (mission
messages sent again by either side, read-back included; counted by the relay
before its own faults). Deterministic per seed in the plans and the relay's
fault draws; thread timing still varies between runs.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "reliability"))

from lossy_relay import Faults, LossyRelay  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from bcaca_mav.errors import MissionTransferError  # noqa: E402
from bcaca_mav.link.bridge import Bridge, UploadFailed  # noqa: E402
from bcaca_mav.link.firmware import ARDUCOPTER  # noqa: E402
from bcaca_mav.link.recovery import Holding  # noqa: E402
from bcaca_mav.link.results import MissionResult  # noqa: E402
from bcaca_mav.link.verify import compare  # noqa: E402
from bcaca_mav.mission.items import MissionItem, MissionType  # noqa: E402

M = mavlink
HOME = (-35.363262, 149.165237, 584.0)
MAX_ITEMS = 700
VEHICLE_CAPACITY = 2000  # above MAX_ITEMS: every plan fits, so a failure is the link's
# What ArduPilot takes of each type (SITL 4.8: "Only 70 items" for a fence, "Only 46" for
# rally points; the simulator's ArduPilot flavour follows): plans are cut to that, so that
# a NO_SPACE is never taken for a failure of the link.
CAPACITY = {MissionType.MISSION: MAX_ITEMS, MissionType.FENCE: 70, MissionType.RALLY: 46}
# An upload that has not returned after this long is a hang.
HANG_S = 600.0

VERIFIED, INTACT, RESTORED, LANDED = "verified", "failed-and-previous-intact", "failed-and-restored", "failed-but-landed"
CORRUPT, SILENT = "corrupt", "silent"
CLASSES = (VERIFIED, INTACT, RESTORED, LANDED, CORRUPT, SILENT)
#: What the vehicle keeps (the simulator's ArduPilot flavour and SITL are copters).
PROFILE = ARDUCOPTER


# -- random plans ------------------------------------------------------------------


def _f32(rng: np.random.Generator, low: float, high: float) -> float:
    """A float32-exact value, so the comparison below can be exact."""
    return float(np.float32(rng.uniform(low, high)))


def _position(rng: np.random.Generator) -> tuple[int, int, float]:
    return int(rng.integers(-900_000_000, 900_000_001)), int(rng.integers(-1_800_000_000, 1_800_000_001)), _f32(rng, -50, 3000)


_GLOBAL_FRAMES = (0, 3, 5, 6, 10, 11)
_NAV = (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_UNLIM, M.MAV_CMD_NAV_LOITER_TURNS, M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_SPLINE_WAYPOINT)
_DO = (M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_CMD_CONDITION_DELAY, M.MAV_CMD_DO_SET_SERVO, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
       M.MAV_CMD_DO_SET_ROI_NONE, M.MAV_CMD_CONDITION_YAW)


def _mission(rng: np.random.Generator, n: int) -> list[MissionItem]:
    items = [MissionItem(command=M.MAV_CMD_NAV_WAYPOINT, frame=0, x=round(HOME[0] * 1e7), y=round(HOME[1] * 1e7))]
    while len(items) < n:
        kind = rng.random()
        # ArduPilot refuses a negative hold time or a uint16 out of range: 0-250 fits every kept field.
        params = [_f32(rng, 0, 250) for _ in range(4)]
        if kind < 0.75:
            x, y, z = _position(rng)
            items.append(MissionItem(command=int(rng.choice(_NAV)), frame=int(rng.choice(_GLOBAL_FRAMES)),
                                     param1=params[0], param2=params[1], param3=params[2], param4=params[3],
                                     x=x, y=y, z=z, autocontinue=bool(rng.random() < 0.9)))
        elif kind < 0.95 or len(items) < 2:
            items.append(MissionItem(command=int(rng.choice(_DO)), frame=M.MAV_FRAME_MISSION,
                                     param1=params[0], param2=params[1], param3=params[2], param4=params[3]))
        else:  # DO_JUMP to an item of the mission (ArduPilot: 1 .. n-1), a few repeats
            target = float(rng.integers(1, n))
            items.append(MissionItem(command=M.MAV_CMD_DO_JUMP, frame=M.MAV_FRAME_MISSION, param1=target,
                                     param2=float(rng.integers(0, 5))))
    return items


def _fence(rng: np.random.Generator, n: int) -> list[MissionItem]:
    items: list[MissionItem] = []
    while len(items) < n:
        left = n - len(items)
        if left >= 3 and rng.random() < 0.7:
            size = int(rng.integers(3, min(left, 12) + 1))
            command = int(rng.choice([M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                      M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION]))
            frame = int(rng.choice([0, 5]))
            for _ in range(size):
                x, y, _ = _position(rng)
                items.append(MissionItem(command=command, frame=frame, param1=float(size), x=x, y=y))
        else:
            x, y, _ = _position(rng)
            command = int(rng.choice([M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION]))
            items.append(MissionItem(command=command, frame=int(rng.choice([0, 5])), param1=_f32(rng, 1, 5000),
                                     x=x, y=y))
    return items


def _rally(rng: np.random.Generator, n: int) -> list[MissionItem]:
    return [MissionItem(command=M.MAV_CMD_NAV_RALLY_POINT, frame=int(rng.choice([3, 6])),
                        x=(p := _position(rng))[0], y=p[1], z=p[2]) for _ in range(n)]


def random_plan(rng: np.random.Generator, max_items: int = MAX_ITEMS, min_items: int = 1,
                types: tuple[MissionType, ...] = tuple(MissionType)) -> tuple[MissionType, tuple[MissionItem, ...]]:
    """A plan the vehicle must accept: a random type, 1 to max_items items (fences and rally
    points at most what ArduPilot takes; ArduPilot: seq 0 is home),
    every kept field as the vehicle keeps it (dropped ones random)."""
    drawn = int(rng.integers(0, 3))
    mission_type = MissionType(drawn) if MissionType(drawn) in types else types[drawn % len(types)]
    n = min(int(rng.integers(min_items, max_items + 1)), CAPACITY[mission_type])
    make = {MissionType.MISSION: _mission, MissionType.FENCE: _fence, MissionType.RALLY: _rally}[mission_type]
    return mission_type, tuple(PROFILE.sendable(mission_type, item) for item in make(rng, n))


# -- classification ------------------------------------------------------------------


def _content(item: MissionItem) -> tuple:
    return (item.command, item.frame, item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
            bool(item.autocontinue))


def same_plan(mission_type: MissionType, a: tuple[MissionItem, ...], b: tuple[MissionItem, ...]) -> bool:
    """Two read-backs of the vehicle are equal, but for the mission's seq 0 (ArduPilot: home, the vehicle's own)."""
    if len(a) != len(b):
        return False
    skip = 1 if mission_type is MissionType.MISSION else 0
    return all(_content(x) == _content(y) for x, y in zip(a[skip:], b[skip:]))


def holds(mission_type: MissionType, sent, after) -> bool:
    """The vehicle holds the upload as its firmware keeps it."""
    return compare(sent, after, PROFILE, mission_type).matches


@dataclass(frozen=True)
class Outcome:
    drop: float
    mission_type: MissionType
    items: int
    verdict: str
    silent: bool
    elapsed_s: float
    retries: int
    detail: str = ""


def classify(mission_type: MissionType, sent, before, after, error: BaseException | None) -> tuple[str, bool, str]:
    """(class, silent, detail) of one upload from what the vehicle holds before and after it."""
    holds_new = holds(mission_type, sent, after)
    holds_old = same_plan(mission_type, before, after)
    if error is None:
        if holds_new:
            return VERIFIED, False, ""
        return SILENT, True, f"bridge said success; vehicle holds {len(after)} items{' (the old ones)' if holds_old else ''}"
    what = "the new items" if holds_new else "the old items" if holds_old else f"{len(after)} other items"
    if isinstance(error, UploadFailed):
        outcome = error.outcome
        if holds_old and outcome.previous_intact:
            return INTACT, False, f"{error.result.name}: {error}"
        if holds_old and outcome.recovered and outcome.action == "restored":
            return RESTORED, False, f"{error.result.name}: {error}"
        if holds_new and outcome.now.holding is Holding.NEW:
            return LANDED, False, f"{error.result.name}: {error}"
    return CORRUPT, False, f"{type(error).__name__}: {error}; vehicle holds {what}"


# -- one drop rate -------------------------------------------------------------------


@dataclass(frozen=True)
class SoakOptions:
    duplicate: float = 0.05
    reorder: float = 0.05
    delay_ms: float = 1.0
    reorder_hold_ms: tuple[float, float] = (5.0, 30.0)
    fast_recovery: bool | None = None  # None: the bridge's default; True: forced; False: the spec's
    max_items: int = MAX_ITEMS
    min_items: int = 1
    types: tuple[MissionType, ...] = tuple(MissionType)


@dataclass
class RateResult:
    drop: float
    outcomes: list[Outcome] = field(default_factory=list)

    def count(self, verdict: str) -> int:
        return sum(o.verdict == verdict for o in self.outcomes)


@dataclass(frozen=True)
class Endpoint:
    """Where a running vehicle is reached: ``relay_to`` the UDP address the relay forwards to
    (None: the vehicle sends first, to the relay's ``relay_port``); ``clean_url`` a second,
    fault-free link for the read-back that classifies."""

    clean_url: str
    relay_to: tuple[str, int] | None
    relay_port: int = 0


Vehicle = Callable[[], AbstractContextManager[Endpoint]]


def _address(url: str) -> tuple[str, int]:
    host, port = url.split(":")[1:3]
    return host, int(port)


def _udp_endpoint(url: str) -> Endpoint:
    address = _address(url)
    return Endpoint(f"udpout:{address[0]}:{address[1]}", address)


@contextmanager
def simulator_process() -> Iterator[Endpoint]:
    """The simulator in its own process, so that it does not share the bridge's interpreter lock."""
    # By path: with bench/ on sys.path, bench/sim.py would shadow the sim package.
    spec = importlib.util.spec_from_file_location("bench_upload", ROOT / "bench" / "upload.py")
    upload = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(upload)
    sim = upload.SimProcess()
    try:
        yield _udp_endpoint(sim.connect_url)
    finally:
        sim.stop()


@contextmanager
def simulator_thread() -> Iterator[Endpoint]:
    """The simulator on a thread of this process (quicker to start; for the test suite)."""
    from sim import Simulator, SimulatorConfig

    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="ardupilot", home=HOME,
                                   max_items=VEHICLE_CAPACITY)) as sim:
        yield _udp_endpoint(f"udpout:{sim.address[0]}:{sim.address[1]}")


ARDUPILOT_DIR = Path(os.environ.get("BCACA_ARDUPILOT_DIR", ROOT.parent / "shared" / "ardupilot"))


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def sitl_process(instance: int | None = None, speedup: float = 10.0) -> Iterator[Endpoint]:
    """ArduCopter SITL with SERIAL1 sending UDP to the relay; SERIAL0 (TCP) is the clean link.
    Waits until the vehicle takes uploads (it answers NO_SPACE for its first seconds)."""
    if instance is None:
        instance = int(os.environ.get("BCACA_SITL_FIRST_INSTANCE", "20"))
    port = _free_udp_port()
    env = dict(os.environ, SPEEDUP=f"{speedup:g}")
    proc = subprocess.run(["bash", str(ARDUPILOT_DIR / "start.sh"), str(instance), "--serial1",
                           f"udpclient:127.0.0.1:{port}"], env=env, capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise RuntimeError(f"start.sh {instance} failed: {proc.stderr.strip()}")
    pid = int(proc.stdout.strip().splitlines()[-1])
    try:
        clean_url = f"tcp:127.0.0.1:{5760 + 10 * instance}"
        with Bridge.connect(clean_url, timeout_s=30.0, source_system=253) as probe:
            wait_until_uploads_accepted(probe)
        yield Endpoint(clean_url, None, port)
    finally:
        os.kill(pid, signal.SIGTERM)


def wait_until_uploads_accepted(bridge: Bridge, timeout_s: float = 60.0) -> None:
    """ArduPilot answers every MISSION_COUNT with NO_SPACE for about 2 s after boot: wait
    until it takes one (a mission of its home item alone)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            bridge.upload_items(MissionType.MISSION, (MissionItem(command=16, frame=0),), verify=False)
            return
        except MissionTransferError as err:
            if err.result is not MissionResult.NO_SPACE or time.monotonic() > deadline:
                raise
            time.sleep(0.2)  # the vehicle's boot, not a transfer: nothing to wait on but time


def _upload(bridge: Bridge, mission_type: MissionType, items) -> BaseException | None:
    """Upload on a worker thread, so that a hang is seen (and reported) instead of waited out."""
    box: list[BaseException | None] = [None]

    def run() -> None:
        try:
            bridge.upload_items(mission_type, items)
        except BaseException as exc:  # noqa: BLE001 - every outcome is classified below
            box[0] = exc

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(HANG_S)
    if worker.is_alive():
        raise RuntimeError(f"upload of {len(items)} {mission_type.name} items hung for {HANG_S:g} s")
    return box[0]


def soak_rate(drop: float, uploads: int, rng: np.random.Generator, options: SoakOptions, vehicle: Vehicle,
              seed: int, on_outcome: Callable[[Outcome], None] | None = None) -> RateResult:
    faults = Faults(drop=drop, duplicate=options.duplicate, reorder=options.reorder, delay_ms=options.delay_ms,
                    reorder_hold_ms=options.reorder_hold_ms)
    result = RateResult(drop)
    with vehicle() as end, LossyRelay(end.relay_to, up=faults, down=faults, seed=seed,
                                      vehicle_port=end.relay_port) as relay:
        with Bridge.connect(end.clean_url, timeout_s=10.0, source_system=254) as clean, \
                Bridge.connect(relay.url, timeout_s=10.0, fast_recovery=options.fast_recovery) as lossy:
            held = {mt: _download_when_free(clean, mt) for mt in MissionType}
            for _ in range(uploads):
                mission_type, items = random_plan(rng, options.max_items, options.min_items, options.types)
                relay.mark()
                t0 = time.perf_counter()
                error = _upload(lossy, mission_type, items)
                elapsed_s = time.perf_counter() - t0
                retries = relay.mark()
                relay.drain()
                after = _download_when_free(clean, mission_type)
                verdict, silent, detail = classify(mission_type, items, held[mission_type], after, error)
                outcome = Outcome(drop, mission_type, len(items), verdict, silent, elapsed_s, retries, detail)
                result.outcomes.append(outcome)
                if on_outcome is not None:
                    on_outcome(outcome)
                held[mission_type] = after
    return result


def _download_when_free(clean: Bridge, mission_type: MissionType, timeout_s: float = 30.0) -> tuple[MissionItem, ...]:
    """The clean link's read-back. ArduPilot DENIES it while it is receiving an upload: a
    duplicated MISSION_COUNT that reaches it after the bridge's upload starts another one
    (it lets the same ground station restart), which it cancels after its own timeout."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return clean.download_items(mission_type)
        except MissionTransferError as err:
            if err.result is not MissionResult.DENIED or time.monotonic() > deadline:
                raise
            time.sleep(0.2)  # the vehicle's own timer: nothing to wait on but time


def _shares(total: int, parts: int) -> list[int]:
    return [total // parts + (i < total % parts) for i in range(parts)]


def soak(uploads: int, rates: list[float], seed: int, options: SoakOptions = SoakOptions(),
         vehicle: Vehicle = simulator_process, on_outcome: Callable[[Outcome], None] | None = None,
         on_rate: Callable[[RateResult], None] | None = None) -> list[RateResult]:
    """``uploads`` spread over the drop rates (in [0, 1]), each rate with its own vehicle and relay."""
    seeds = np.random.SeedSequence(seed).spawn(len(rates))
    out = []
    for drop, n, s in zip(rates, _shares(uploads, len(rates)), seeds):
        rng = np.random.default_rng(s)
        out.append(soak_rate(drop, n, rng, options, vehicle, int(s.generate_state(1)[0]), on_outcome))
        if on_rate is not None:
            on_rate(out[-1])
    return out


@dataclass(frozen=True)
class _Part:
    """One process's share of a drop rate: its own simulator, relay and seed."""

    drop: float
    uploads: int
    seed: np.random.SeedSequence
    options: SoakOptions
    verbose: bool


def _run_part(part: _Part) -> RateResult:
    def show(o: Outcome) -> None:
        if part.verbose or o.verdict != VERIFIED:
            print(describe(o), flush=True)

    rng = np.random.default_rng(part.seed)
    return soak_rate(part.drop, part.uploads, rng, part.options, simulator_process,
                     int(part.seed.generate_state(1)[0]), show)


def soak_parallel(uploads: int, rates: list[float], seed: int, options: SoakOptions, jobs: int, split: int,
                  verbose: bool = False, on_rate: Callable[[RateResult], None] | None = None) -> list[RateResult]:
    """As soak(), each rate's uploads cut into ``split`` parts run by ``jobs`` worker processes
    (each part with its own simulator process and relay); results merged per rate."""
    parts = []
    for drop, n, s in zip(rates, _shares(uploads, len(rates)), np.random.SeedSequence(seed).spawn(len(rates))):
        for share, sub in zip(_shares(n, split), s.spawn(split)):
            parts.append(_Part(drop, share, sub, options, verbose))
    merged = {drop: RateResult(drop) for drop in rates}
    left = {drop: split for drop in rates}
    parts.sort(key=lambda part: -part.drop)  # the lossiest take longest: start them first
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_run_part, part): part for part in parts}
        for future in as_completed(futures):
            drop = futures[future].drop
            merged[drop].outcomes.extend(future.result().outcomes)
            left[drop] -= 1
            if left[drop] == 0 and on_rate is not None:
                on_rate(merged[drop])
    return [merged[drop] for drop in rates]


# -- the tools on the same relay ----------------------------------------------------------

TOOLS = ("defaults", "fast-recovery", "spec-timing", "MAVProxy", "MAVSDK")
TOOL_NAMES = {"defaults": "bcaca-mav upload (defaults)", "fast-recovery": "bcaca-mav upload --fast-recovery",
              "spec-timing": "bcaca-mav upload --spec-timing", "MAVProxy": "MAVProxy wp load",
              "MAVSDK": "MAVSDK MissionRaw upload"}
THIRD_PARTY_TIMEOUT_S = 20.0


def _bench_upload():
    spec = importlib.util.spec_from_file_location("bench_upload", ROOT / "bench" / "upload.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _roughly_holds(sent, after) -> bool:
    """MAVProxy sends float32 positions (PEERS: ~0.4 m at 47 deg): same items, positions within ~1 m."""
    if len(sent) != len(after):
        return False
    return all(a.command == b.command and abs(a.x - b.x) <= 100 and abs(a.y - b.y) <= 100 and abs(a.z - b.z) <= 0.05
               for a, b in zip(sent[1:], after[1:]))


def tool_upload(tool: str, url: str, items: tuple[MissionItem, ...]) -> tuple[bool, float, str]:
    """One upload of ``items`` (mission) by ``tool`` through ``url``: (it said it landed, seconds, detail)."""
    from bcaca_mav.mission.items import Firmware, Mission

    t0 = time.perf_counter()
    try:
        if tool in ("defaults", "fast-recovery", "spec-timing"):
            timing = {"defaults": None, "fast-recovery": True, "spec-timing": False}[tool]
            with Bridge.connect(url, timeout_s=10.0, fast_recovery=timing) as bridge:
                t0 = time.perf_counter()
                bridge.upload_items(MissionType.MISSION, items)
        else:
            upload = _bench_upload()
            mission = Mission(items=items, firmware=Firmware.ARDUPILOT)
            fn = upload.mavproxy_upload if tool == "MAVProxy" else upload.mavsdk_upload
            seconds = fn(url, [mission], timeout_s=THIRD_PARTY_TIMEOUT_S)[0]
            return True, seconds, ""
    except Exception as exc:  # noqa: BLE001 - a tool failing is a result
        return False, time.perf_counter() - t0, f"{type(exc).__name__}: {str(exc)[:160]}"
    return True, time.perf_counter() - t0, ""


def compare_tools(tools: list[str], rates: list[float], per_tool: int, n_items: int, seed: int,
                  options: SoakOptions, on_result: Callable[[str], None] | None = None) -> dict:
    """{(tool, drop): [(verified, seconds, detail)]}: every upload into a fresh simulator."""
    results: dict[tuple[str, float], list[tuple[bool, float, str]]] = {}
    rng = np.random.default_rng(seed)
    plans = [tuple(PROFILE.sendable(MissionType.MISSION, it) for it in _mission(rng, n_items)) for _ in range(per_tool)]
    for drop in rates:
        faults = Faults(drop=drop, duplicate=options.duplicate, reorder=options.reorder, delay_ms=options.delay_ms,
                        reorder_hold_ms=options.reorder_hold_ms)
        for tool in tools:
            for k, items in enumerate(plans):
                with simulator_process() as end, LossyRelay(end.relay_to, up=faults, down=faults,
                                                            seed=seed + k) as relay:
                    with Bridge.connect(end.clean_url, timeout_s=10.0, source_system=254) as clean:
                        wait_until_uploads_accepted(clean)  # the ArduPilot flavour's NO_SPACE at boot
                    said, seconds, detail = tool_upload(tool, relay.url, items)
                    relay.drain()
                    with Bridge.connect(end.clean_url, timeout_s=10.0, source_system=254) as clean:
                        after = _download_when_free(clean, MissionType.MISSION)
                    held = holds(MissionType.MISSION, items, after) if tool != "MAVProxy" else _roughly_holds(items, after)
                    verified = said and held
                    if said and not held:
                        detail = f"said it landed; the vehicle holds {len(after)} items"
                results.setdefault((tool, drop), []).append((verified, seconds, detail))
                if on_result is not None:
                    on_result(f"  {100 * drop:g} % {tool:14s} {'verified' if verified else 'failed':8s} "
                              f"{seconds:6.1f} s {detail}")
    return results


def tools_table(results: dict, tools: list[str], rates: list[float]) -> str:
    head = "| tool | " + " | ".join(f"{100 * r:g} % drop: verified | median s" for r in rates) + " |\n"
    head += "| --- |" + " ---: | ---: |" * len(rates) + "\n"
    rows = []
    for tool in tools:
        cells = []
        for drop in rates:
            runs = results.get((tool, drop), [])
            good = [t for ok, t, _ in runs if ok]
            cells.append(f"{len(good)}/{len(runs)} | {statistics.median(good):.1f}" if good else f"0/{len(runs)} | -")
        rows.append(f"| {TOOL_NAMES[tool]} | " + " | ".join(cells) + " |")
    return head + "\n".join(rows) + "\n"


def describe(o: Outcome) -> str:
    return (f"  {100 * o.drop:g} % {o.verdict:12s} {o.mission_type.name:7s} {o.items:4d} items {o.elapsed_s:7.2f} s "
            f"{o.retries:4d} retries {o.detail}")


# -- the table -------------------------------------------------------------------------


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def table(results: list[RateResult]) -> str:
    head = ("| drop | uploads | verified | failed, previous intact | failed, restored | failed, new landed | corrupt "
            "| silent | median s | p95 s | retries/upload |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    rows = []
    for r in results:
        times = [o.elapsed_s for o in r.outcomes]
        n = len(r.outcomes)
        verified = r.count(VERIFIED)
        rows.append(
            f"| {100 * r.drop:g} % | {n} | {verified} ({100 * verified / max(n, 1):.0f} %) | {r.count(INTACT)} "
            f"| {r.count(RESTORED)} | {r.count(LANDED)} | {r.count(CORRUPT)} | {r.count(SILENT)} "
            f"| {statistics.median(times) if times else float('nan'):.2f} | {_percentile(times, 95):.2f} "
            f"| {statistics.fmean(o.retries for o in r.outcomes) if n else float('nan'):.1f} |"
        )
    return head + "\n".join(rows) + "\n"


def machine() -> str:
    return (f"{platform.node() or 'host'}: {platform.machine()}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, {platform.system()} {platform.release()}")


def _rates(text: str) -> list[float]:
    try:
        rates = [float(t) / 100 for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"a comma-separated list of percentages, got {text!r}") from None
    if not rates or any(not 0 <= r < 1 for r in rates):
        raise argparse.ArgumentTypeError(f"percentages in [0, 100), got {text!r}")
    return rates


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--uploads", type=int, default=1000, help="uploads in all, spread over the rates (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rates", type=_rates, default=_rates("0,5,10,20,30"), help="drop rates in %% (default 0,5,10,20,30)")
    p.add_argument("--duplicate", type=float, default=5.0, help="duplicate rate in %% each way (default 5)")
    p.add_argument("--reorder", type=float, default=5.0, help="reorder rate in %% each way (default 5)")
    p.add_argument("--delay-ms", type=float, default=1.0, help="one-way delay (default 1)")
    p.add_argument("--max-items", type=int, default=MAX_ITEMS, help=f"largest plan (default {MAX_ITEMS})")
    p.add_argument("--min-items", type=int, default=1, help="smallest plan (default 1)")
    p.add_argument("--types", nargs="+", choices=[t.name.lower() for t in MissionType],
                   default=[t.name.lower() for t in MissionType], help="plan types drawn (default all three)")
    timing = p.add_mutually_exclusive_group()
    timing.add_argument("--fast-recovery", dest="timing", action="store_const", const=True, default=None,
                        help="round-trip timing and send-ahead forced on (default: as the firmware tolerates)")
    timing.add_argument("--spec-timing", dest="timing", action="store_const", const=False,
                        help="the spec's fixed timeouts, items only as asked for (the old default)")
    p.add_argument("--tools", nargs="*", choices=TOOLS, default=None,
                   help=f"compare tools on the same relay instead of soaking (none named: all of {', '.join(TOOLS)})")
    p.add_argument("--per-tool", type=int, default=3, help="with --tools: uploads per tool and drop rate (default 3)")
    p.add_argument("--items", type=int, default=100, help="with --tools: items per mission (default 100)")
    p.add_argument("--in-process", action="store_true", help="run the simulator on a thread of this process")
    p.add_argument("--sitl", action="store_true", help="ArduCopter SITL instead of the simulator (relay on its SERIAL1)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1: one rate after another)")
    p.add_argument("--split", type=int, default=1, help="with --jobs: cut each rate's uploads into this many parts")
    p.add_argument("-v", "--verbose", action="store_true", help="print every upload")
    args = p.parse_args(argv)
    options = SoakOptions(duplicate=args.duplicate / 100, reorder=args.reorder / 100, delay_ms=args.delay_ms,
                          fast_recovery=args.timing, max_items=args.max_items, min_items=args.min_items,
                          types=tuple(MissionType[t.upper()] for t in args.types))
    print(machine())
    if args.tools is not None:
        tools = list(args.tools) or list(TOOLS)
        print(f"tools on the same relay: {args.per_tool} uploads of {args.items} mission items per tool and rate, "
              f"a fresh simulator (ArduPilot flavour, own process) each; each way: duplicate {args.duplicate:g} %, "
              f"reorder {args.reorder:g} %, delay {args.delay_ms:g} ms; seed {args.seed}", flush=True)
        started = time.monotonic()
        results = compare_tools(tools, args.rates, args.per_tool, args.items, args.seed, options,
                                lambda line: print(line, flush=True))
        print(tools_table(results, tools, args.rates), end="")
        print(f"wall time {time.monotonic() - started:.0f} s")
        return 0
    where = "simulator " + ("in this process" if args.in_process else "in its own process")
    print(f"uploads {args.uploads}, seed {args.seed}, drop rates {', '.join(f'{100 * r:g} %' for r in args.rates)}; "
          f"each way: duplicate {args.duplicate:g} %, reorder {args.reorder:g} % "
          f"(held {'-'.join(f'{v:g}' for v in options.reorder_hold_ms)} ms), "
          f"delay {args.delay_ms:g} ms; plans ({', '.join(args.types)}) {args.min_items}-{args.max_items} items, "
          f"{ {None: 'default timing', True: 'fast recovery forced', False: 'the spec timing'}[args.timing]}; vehicle: "
          f"{'ArduCopter SITL' if args.sitl else where}", flush=True)
    started = time.monotonic()

    def show(o: Outcome) -> None:
        if args.verbose or o.verdict != VERIFIED:
            print(describe(o), flush=True)

    def done(r: RateResult) -> None:
        counts = ", ".join(f"{r.count(c)} {c}" for c in CLASSES)
        print(f"  drop {100 * r.drop:g} %: {len(r.outcomes)} uploads: {counts} "
              f"({time.monotonic() - started:.0f} s so far)", flush=True)

    if args.jobs > 1 or args.split > 1:
        if args.in_process or args.sitl:
            p.error("--in-process and --sitl run one rate after another; leave out --jobs and --split")
        results = soak_parallel(args.uploads, args.rates, args.seed, options, args.jobs, args.split, args.verbose, done)
    else:
        vehicle = sitl_process if args.sitl else simulator_thread if args.in_process else simulator_process
        results = soak(args.uploads, args.rates, args.seed, options, vehicle, show, done)
    print(table(results), end="")
    print(f"wall time {time.monotonic() - started:.0f} s")
    return 1 if any(r.count(CORRUPT) or r.count(SILENT) for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
