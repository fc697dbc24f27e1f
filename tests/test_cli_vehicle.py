"""The vehicle on the link decides, against the bundled simulator: params, check,
--set-param, the plane's DO_LAND_START rule, a faster plane refused before upload."""

from __future__ import annotations

from pathlib import Path

import pytest

from bcaca_mav.cli import main
from bcaca_mav.config import load_mission
from bcaca_mav.workflow import build_from_config, runway_heading_deg
from sim import Simulator, SimulatorConfig

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
COPTER = str(MISSIONS / "paper_concave.yaml")
PLANE = str(MISSIONS / "plane_ridge.yaml")


def _sim(path: str, **kw) -> Simulator:
    config = load_mission(path)
    _, mission = build_from_config(config)
    return Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", home=mission.home, speedup=20, ready_after_s=0,
                                     vehicle_type=config.vehicle.vehicle_type,
                                     home_heading_deg=runway_heading_deg(mission), **kw))


def test_params_reads_names_and_refuses_an_unknown_one(capsys):
    with _sim(COPTER, params={"WP_SPD": 7.5}) as sim:
        assert main(["params", "--connect", sim.connect_url, "WP_SPD", "WP_RADIUS_M"]) == 0
        assert capsys.readouterr().out.split() == ["WP_SPD", "7.5", "WP_RADIUS_M", "2"]
        assert main(["params", "--connect", sim.connect_url, "WPNAV_SPEED"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "no parameter WPNAV_SPEED" in err
        assert main(["params", "--connect", sim.connect_url]) == 0
        assert any(line.startswith("WP_SPD ") for line in capsys.readouterr().out.splitlines())


def test_check_reports_the_vehicles_values_and_uploads_nothing(capsys):
    with _sim(COPTER, params={"WP_ACC": 3.0}) as sim:
        code = main(["check", COPTER, "--connect", sim.connect_url])
        assert sim.vehicle(1).mission() == []
    out = capsys.readouterr().out
    assert code == 0, out
    assert "WP_ACC 3 m/s^2 (the mission file's default was accel_m_s2 2.5)" in out
    assert "planned and checked with the vehicle's WP_ACC" in out
    assert "on the start cell's centre" in out and "ready: fly would upload this mission and arm" in out


def test_a_plane_as_it_comes_flies_without_do_land_start_and_with_it_once_set(capsys):
    with _sim(PLANE) as sim:
        assert main(["check", PLANE, "--connect", sim.connect_url]) == 0
        out = capsys.readouterr().out
        assert "RTL_AUTOLAND is 0" in out and "goes up without it" in out
        assert main(["check", PLANE, "--connect", sim.connect_url, "--set-param", "RTL_AUTOLAND=2"]) == 0
        out = capsys.readouterr().out
        assert "RTL_AUTOLAND set from 0 to 2 (read back)" in out and "goes up without it" not in out
        assert sim.vehicle(1).params["RTL_AUTOLAND"] == 2


def test_a_wider_corner_that_no_longer_fits_is_refused_naming_the_parameter(capsys):
    # paper_concave starts on the map's edge: a copter that cuts its corners 3 m wide
    # (WP_RADIUS_M) strays 4.5 m there, past the 5 m to the edge less the 2 m margin.
    with _sim(COPTER, params={"WP_RADIUS_M": 3.0}) as sim:
        assert main(["upload", COPTER, "--connect", sim.connect_url]) == 3
        assert sim.vehicle(1).mission() == []
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "this vehicle cannot fly it" in err and "with the vehicle's WP_RADIUS_M 3 m" in err


def test_a_faster_plane_with_a_gentler_bank_is_refused_before_upload(capsys):
    with _sim(PLANE, params={"AIRSPEED_CRUISE": 30, "ROLL_LIMIT_DEG": 25}) as sim:
        code = main(["fly", PLANE, "--connect", sim.connect_url])
        assert sim.vehicle(1).mission() == []
    captured = capsys.readouterr()
    assert code == 3, captured.out + captured.err
    assert captured.err.count("\n") == 1
    assert "AIRSPEED_CRUISE 30 m/s, ROLL_LIMIT_DEG 25 deg (turn radius 197 m" in captured.err


@pytest.mark.parametrize("text", ["RTL_AUTOLAND", "RTL_AUTOLAND=x", "=1"])
def test_a_bad_set_param_is_exit_2_before_any_link(text, capsys):
    assert main(["fly", COPTER, "--connect", "udpout:127.0.0.1:9", "--heartbeat-timeout-s", "0.2",
                 "--set-param", text]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err
