"""`bcaca-mav fly|upload|download|clear` end to end against the bundled simulator on loopback."""

import io
from dataclasses import replace
from pathlib import Path

import pytest

from bcaca_mav import cli
from bcaca_mav.cli import _bar, main
from bcaca_mav.config import load_mission
from bcaca_mav.errors import ConfigError
from bcaca_mav.link.bridge import UploadReport
from bcaca_mav.link.monitor import FlightReport
from bcaca_mav.workflow import FlightOptions, FlyReport, build_from_config, fly, track_problem
from sim import Simulator, SimulatorConfig

REPO = Path(__file__).resolve().parents[1]
MISSION = str(REPO / "missions" / "paper_concave.yaml")
HOME = (-35.363261 - 0.0009, 149.165230, 584.0)


def test_fly_without_connect_starts_the_simulator_and_reports(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fly", MISSION]) == 0  # at the default 20x
    out = capsys.readouterr().out
    assert "mission completed" in out
    assert "landed (EXTENDED_SYS_STATE), disarmed" in out
    assert "s airborne (vehicle clock)" in out
    assert "stayed out of every obstacle cell" in out
    assert "items match what the vehicle keeps" in out
    assert "vehicle: " in out  # the vehicle's STATUSTEXT, as it came


@pytest.fixture
def vehicle():
    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", home=HOME, speedup=20)) as sim:
        yield sim


def test_upload_download_clear_round_trip(vehicle: Simulator, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    url = vehicle.connect_url
    assert main(["upload", MISSION, "--connect", url, "--fence"]) == 0
    assert "items match what the vehicle keeps" in capsys.readouterr().out
    stored = vehicle.vehicle(1).mission()
    assert len(stored) > 3
    out_file = tmp_path / "back.plan"
    assert main(["download", "--connect", url, "-o", str(out_file)]) == 0
    assert out_file.exists()
    # The downloaded file uploads again unchanged.
    assert main(["upload", str(out_file), "--connect", url, "--fence"]) == 0
    assert [i.command for i in vehicle.vehicle(1).mission()] == [i.command for i in stored]
    assert main(["clear", "--connect", url]) == 0
    assert len(vehicle.vehicle(1).mission()) <= 1  # ArduPilot keeps home at seq 0


def test_no_heartbeat_is_exit_4_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["upload", MISSION, "--connect", "udpout:127.0.0.1:9", "--heartbeat-timeout-s", "0.5"])
    assert code == 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "heartbeat" in err.lower() and "Traceback" not in err


@pytest.mark.parametrize("argv,expected", [
    (["upload", MISSION], "--connect"),
    (["download", "--connect", "udpout:127.0.0.1:9", "-o", "x.json"], "must end in .plan or .waypoints"),
    (["upload", "nothing.txt", "--connect", "udpout:127.0.0.1:9"], "nothing.txt"),
    (["fly", MISSION, "--speedup", "0"], "--speedup"),
    (["fly", MISSION, "--speedup", "20000"], "0.01..10000"),
    (["fly", MISSION, "--speedup", "0.001"], "0.01..10000"),
    (["fly", MISSION, "--speedup", "nan"], "0.01..10000"),
    (["fly", MISSION, "--arm-timeout-s", "-1"], "--arm-timeout-s"),
    (["upload", MISSION, "--connect", "udpout:256.0.0.1:14550", "--heartbeat-timeout-s", "60"], "not an IPv4 address"),
    (["upload", MISSION, "--connect", "udpout:no-such-host.invalid:14550", "--heartbeat-timeout-s", "60"],
     "cannot resolve the host"),
    (["fly", MISSION, "--connect", "tcp:999.1.1.1:5760"], "not an IPv4 address"),
    (["upload", MISSION, "--connect", "udpout:127.0.0.1:9", "--signing-key", "/nonexistent/key"], "/nonexistent/key"),
])
def test_bad_link_arguments_are_one_line_exit_2(argv: list[str], expected: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bars_draw_on_a_terminal_and_stay_out_of_pipes() -> None:
    pipe, terminal = io.StringIO(), _Terminal()
    for stream in (pipe, terminal):
        bar = _bar("upload mission", 4, "item", stream=stream)
        for _ in range(4):
            bar.update(1)
        bar.close()
    assert pipe.getvalue() == ""
    assert "\r" in terminal.getvalue() and "4/4" in terminal.getvalue()


def test_the_simulators_own_range_errors_become_one_line() -> None:
    config = load_mission(MISSION)
    with pytest.raises(ConfigError, match="the bundled simulator: 0.01 <= speedup <= 10000"):
        fly(config, flight=FlightOptions(speedup=20000))


def test_help_is_written_for_users(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "No logic here" not in out and "calls workflow" not in out
    assert "ant colony" in out and "exit codes" in out and "bcaca-mav fly" in out
    with pytest.raises(SystemExit):
        main(["fly", "--help"])
    assert "--arm-timeout-s" in capsys.readouterr().out


def _canned_fly(flight: FlightReport, **changes):
    config = load_mission(MISSION)
    result, mission = build_from_config(config)

    def fake_fly(*args, **kwargs) -> FlyReport:
        report = FlyReport(result=result, mission=mission, upload=UploadReport(counts={}, verified=True, elapsed_s=0.1),
                           flight=flight, waypoints_total=8, obstacle_cells_entered=(), fence_breaches=(),
                           track_problem=track_problem(flight))
        return replace(report, **changes)

    return fake_fly


LANDED_NO_TRACK = FlightReport(waypoints_reached=tuple(range(1, 11)), flight_time_s=90.0, track=(), distance_m=0.0,
                               mission_completed=True, landed=True, disarmed=True, timed_out=False,
                               completed_by="MISSION_ITEM_REACHED of the last item", landed_by="EXTENDED_SYS_STATE",
                               takeoff_s=10.0, landing_s=100.0)


def test_a_flight_without_a_track_is_not_checked_and_fails(monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    """It used to say "the flown track stayed out of every obstacle cell" and exit 0."""
    monkeypatch.setattr(cli, "fly", _canned_fly(LANDED_NO_TRACK))
    assert main(["fly", MISSION]) == 4
    captured = capsys.readouterr()
    assert "stayed out" not in captured.out
    assert "NOT checked against the obstacle cells: the vehicle sent no position" in captured.out
    assert captured.err.count("\n") == 1 and "not checked" in captured.err


def test_a_track_with_a_gap_is_not_checked(monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    times = (10.0, 11.0, 12.0, 30.0, 31.0, 100.0)
    flight = replace(LANDED_NO_TRACK, track=((-35.3633, 149.1652, 10.0),) * len(times), track_times_s=times)
    monkeypatch.setattr(cli, "fly", _canned_fly(flight))
    assert main(["fly", MISSION]) == 4
    assert "the track has a 69.0 s gap in flight" in capsys.readouterr().out


def test_a_fence_breach_fails_the_flight(monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    times = tuple(10.0 + 0.5 * i for i in range(181))
    flight = replace(LANDED_NO_TRACK, track=((-35.363261, 149.165230, 10.0),) * len(times), track_times_s=times)
    monkeypatch.setattr(cli, "fly", _canned_fly(flight, fence_breaches=("Fence Breached",)))
    assert main(["fly", MISSION]) == 4
    out = capsys.readouterr().out
    assert "stayed out of every obstacle cell" in out and "fence breached 1 times; first: Fence Breached" in out


def test_fly_waits_for_a_vehicle_that_has_no_position_yet(capsys: pytest.CaptureFixture[str]) -> None:
    # No position (and no home) for the first 60 simulated seconds: 3 s of wall time at
    # 20x, more than planning and connecting take. Where the vehicle stands is checked
    # before the upload, so fly waits for it there, then flies the whole mission (about
    # 10 s in all: the flight's end is what says the wait did no harm). Telemetry as fly's own simulator
    # has it (bcaca-sim's default cap, 10 Hz of wall time, leaves gaps at 20x).
    home = build_from_config(load_mission(MISSION))[1].home  # the start cell, as fly's own simulator
    config = SimulatorConfig(listen="udpin:127.0.0.1:0", home=home, speedup=20, ready_after_s=60, telemetry_max_hz=80)
    with Simulator(config) as sim:
        assert main(["fly", MISSION, "--connect", sim.connect_url, "--arm-timeout-s", "60"]) == 0
    out = capsys.readouterr().out
    assert "on the start cell's centre" in out
    assert "mission completed" in out


def test_fly_refuses_a_vehicle_off_the_start_cell_before_anything_goes_up(capsys: pytest.CaptureFixture[str]) -> None:
    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", home=HOME, speedup=5, ready_after_s=3600)) as sim:
        assert main(["fly", MISSION, "--connect", sim.connect_url, "--arm-timeout-s", "1.5"]) == 4
        assert sim.vehicle(1).mission() == []  # nothing went up
    captured = capsys.readouterr()
    err = captured.err
    assert err.count("\n") == 1 and "the vehicle stands 95.3 m N of the start cell [19, 0]'s centre" in err
    assert "--from-vehicle" in err and "uploaded" not in captured.out

