"""ArduPilot SITL for the ``sitl``-marked tests.

The tests reach the real autopilot by path (``../shared/ardupilot`` beside the
checkout, or ``$BCACA_ARDUPILOT_DIR``); nothing of it is copied here. Where it
is absent every test in this folder is skipped with that reason.

``sitl_factory(speedup=10, extra_args=())`` starts an instance with its own
INSTANCE number (so its ports and eeprom never clash with another test's or a
user's SITL on instance 0) and stops it when the test ends. ``sitl`` is one
instance shared by the whole session, for tests that leave it as they found it.
"""

from __future__ import annotations

import itertools
import os
import signal
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ARDUPILOT_DIR = Path(os.environ.get("BCACA_ARDUPILOT_DIR", REPO.parent / "shared" / "ardupilot"))
ARDUCOPTER = ARDUPILOT_DIR / "arducopter"
START_SH = ARDUPILOT_DIR / "start.sh"

# Instances 0-9 are left to people running SITL by hand; each test process takes
# its instances from a range of its own (pytest-xdist workers too), or from
# $BCACA_SITL_FIRST_INSTANCE when several suites run on one machine.
_worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0").lstrip("gw") or "0"
_FIRST_INSTANCE = int(os.environ.get("BCACA_SITL_FIRST_INSTANCE", 10)) + 20 * int(_worker)


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.sitl)
            if not ARDUCOPTER.exists():
                item.add_marker(pytest.mark.skip(reason=f"ArduPilot SITL not found: {ARDUCOPTER} does not exist"))


@dataclass(frozen=True)
class SitlInstance:
    """A running ArduCopter SITL. ``url`` is SERIAL0 (MAVLink 2 over TCP)."""

    pid: int
    instance: int
    speedup: float
    rundir: Path

    @property
    def port(self) -> int:
        return 5760 + 10 * self.instance

    @property
    def url(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"

    @property
    def serial1_url(self) -> str:
        return f"tcp:127.0.0.1:{self.port + 2}"

    @property
    def serial2_url(self) -> str:
        return f"tcp:127.0.0.1:{self.port + 3}"

    def alive(self) -> bool:
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        return True

    def stop(self) -> None:
        try:
            os.kill(self.pid, signal.SIGTERM)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + 5.0
        while self.alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        if self.alive():
            os.kill(self.pid, signal.SIGKILL)


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def start_sitl(tmp_path: Path, *, speedup: float = 10, extra_args: tuple[str, ...] = (), vehicle: str | None = None,
               params: dict[str, float] | None = None, home: str | None = None) -> SitlInstance:
    """Start one SITL on the lowest free instance number from the first one and return once
    SERIAL0 listens (numbers of stopped instances are used again, so that a session's dozen
    SITLs stay within a few numbers of its range)."""
    for instance in itertools.count(_FIRST_INSTANCE):
        base = 5760 + 10 * instance
        if all(_port_free(p) for p in (base, base + 2, base + 3)):
            break
    rundir = tmp_path / f"sitl{instance}"
    rundir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, SPEEDUP=str(speedup), RUNDIR=str(rundir))
    if vehicle is not None:  # else start.sh's choice (VEHICLE in the environment, or the copter)
        env["VEHICLE"] = vehicle
    if params:
        # Parameters a vehicle boots with beside its defaults (start.sh's EXTRA_DEFAULTS).
        extra = rundir / "extra.parm"
        extra.write_text("".join(f"{name} {value:g}\n" for name, value in params.items()))
        env["EXTRA_DEFAULTS"] = str(extra)
    if home is not None:
        env["SITL_HOME"] = home
    proc = subprocess.run(["bash", str(START_SH), str(instance), *extra_args], env=env,
                          capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise RuntimeError(f"start.sh {instance} failed: {proc.stderr.strip()}")
    return SitlInstance(pid=int(proc.stdout.strip().splitlines()[-1]), instance=instance, speedup=speedup, rundir=rundir)


@pytest.fixture
def sitl_factory(tmp_path):
    started: list[SitlInstance] = []

    def factory(*, speedup: float = 10, extra_args: tuple[str, ...] = (), vehicle: str | None = None,
                params: dict[str, float] | None = None, home: str | None = None) -> SitlInstance:
        instance = start_sitl(tmp_path, speedup=speedup, extra_args=extra_args, vehicle=vehicle, params=params,
                              home=home)
        started.append(instance)
        return instance

    yield factory
    for instance in started:
        instance.stop()


@pytest.fixture(scope="session")
def sitl(tmp_path_factory):
    instance = start_sitl(tmp_path_factory.mktemp("sitl"), speedup=10)
    yield instance
    instance.stop()
