"""`bcaca-mav fly|upload|download|clear` end to end against the bundled simulator on loopback."""

from pathlib import Path

import pytest

from bcaca_mav.cli import ProgressBar, main
from sim import Simulator, SimulatorConfig

REPO = Path(__file__).resolve().parents[1]
MISSION = str(REPO / "missions" / "paper_concave.yaml")
HOME = (-35.363261 - 0.0009, 149.165230, 584.0)


def test_fly_without_connect_starts_the_simulator_and_reports(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fly", MISSION, "--speedup", "80"]) == 0
    out = capsys.readouterr().out
    assert "mission completed" in out
    assert "landed, disarmed" in out
    assert "stayed out of every obstacle cell" in out
    assert "items match what the vehicle keeps" in out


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
    (["upload", MISSION, "--connect", "udpout:127.0.0.1:9", "--signing-key", "/nonexistent/key"], "/nonexistent/key"),
])
def test_bad_link_arguments_are_one_line_exit_2(argv: list[str], expected: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1


def test_progress_bar_draws_in_place(tmp_path: Path) -> None:
    with open(tmp_path / "bar.txt", "w+", newline="") as stream:
        bar = ProgressBar("upload", width=10, stream=stream, enabled=True)
        for i in range(1, 5):
            bar(i, 4)
        stream.seek(0)
        text = stream.read()
    assert text.count("\r") == 4 and text.endswith("4/4 \n") and "[##########]" in text
