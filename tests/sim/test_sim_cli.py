"""``bcaca-sim`` / ``python -m sim``: arguments, errors, one line on start, clean stop."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import Station

from sim import SimulatorConfig
from sim.__main__ import build_parser, config_from_args, main

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--listen", "udpin:0.0.0.0:14550"], "--allow-remote"),
        (["--listen", "serial:/dev/ttyS0"], "udpin:HOST:PORT"),
        (["--listen", "udpin:example.com:14550"], "names are not looked up"),
        (["--listen", "tcpin:127.0.0.1:99999"], "0 <= port <= 65535"),
        (["--drop", "1.5"], "0 <= probability <= 1"),
        (["--type", "boat"], "invalid choice"),
        (["--sysid", "0"], "1 <= sysid <= 255"),
        (["--sysid", "250", "--vehicles", "9"], "vehicles <= 6"),
        (["--home", "91,0,0"], "-90 <= home latitude <= 90"),
        (["--home", "north"], "LAT,LON"),
        (["--speedup", "0"], "speedup"),
        (["--bogus"], "unrecognized arguments"),
        (["--x\nbcaca-sim: forged"], "--x\\nbcaca-sim"),  # a control character is shown escaped, not obeyed
        (["--home", "1\x1b[2J,2"], "LAT,LON"),
    ],
)
def test_errors_are_one_line_and_exit_2(argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bcaca-sim: error: ")
    assert says in err


@pytest.mark.parametrize("content", [None, "", "00" * 31, "xy" * 32])
def test_bad_signing_key_file_names_the_file(tmp_path: Path, content: str | None, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "key.hex"
    if content is not None:
        path.write_text(content)
    assert main(["--signing-key", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "64 hex characters" in err


def test_options_become_the_config(tmp_path: Path) -> None:
    key = tmp_path / "key"
    key.write_text("ab" * 32 + "\n")
    args = build_parser().parse_args(
        [
            "--listen",
            "tcpin:127.0.0.1:5760",
            "--sysid",
            "3",
            "--vehicles",
            "2",
            "--type",
            "plane",
            "--firmware",
            "px4",
            "--home",
            "47.1,8.5,400",
            "--speedup",
            "25",
            "--max-items",
            "100",
            "--signing-key",
            str(key),
            "--drop",
            "0.1",
            "--duplicate",
            "0.2",
            "--reorder",
            "0.3",
            "--delay-ms",
            "40",
            "--baud",
            "57600",
            "--seed",
            "9",
            "--ready-after",
            "3",
            "--telemetry-max-hz",
            "25",
        ]
    )
    cfg = config_from_args(args)
    assert cfg == SimulatorConfig(
        listen="tcpin:127.0.0.1:5760",
        sysid=3,
        vehicles=2,
        vehicle_type="plane",
        firmware="px4",
        home=(47.1, 8.5, 400.0),
        speedup=25.0,
        max_items=100,
        signing_key=bytes.fromhex("ab" * 32),
        drop=0.1,
        duplicate=0.2,
        reorder=0.3,
        delay_ms=40.0,
        baud=57600,
        seed=9,
        ready_after_s=3.0,
        telemetry_max_hz=25.0,
    )


def test_remote_listening_needs_the_flag() -> None:
    cfg = SimulatorConfig(listen="udpin:0.0.0.0:14550", allow_remote=True)  # not bound here
    assert not cfg.endpoint.loopback


@pytest.mark.parametrize("listen, scheme", [("udpin:127.0.0.1:0", "udpout"), ("tcpin:127.0.0.1:0", "tcp")])
def test_python_m_sim_prints_where_it_listens_and_stops_cleanly(listen: str, scheme: str) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim", "--listen", listen, "--speedup", "5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        found = re.search(rf"connect with ({scheme}:127\.0\.0\.1:\d+)", line)
        assert found, line
        with Station(found.group(1)) as gcs:
            gcs.hello()
            assert gcs.recv("HEARTBEAT").type == mavlink.MAV_TYPE_QUADROTOR
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
        assert proc.stdout.read() == ""
        assert proc.stderr is not None and "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("scheme", ["tcpin", "udpin"])
def test_a_taken_port_exits_4_with_one_line(scheme: str, capsys: pytest.CaptureFixture[str]) -> None:
    kind = socket.SOCK_STREAM if scheme == "tcpin" else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as taken:
        taken.bind(("127.0.0.1", 0))
        if kind == socket.SOCK_STREAM:
            taken.listen(1)
        port = taken.getsockname()[1]
        assert main(["--listen", f"{scheme}:127.0.0.1:{port}"]) == 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "port is taken" in err and str(port) in err and "Traceback" not in err
