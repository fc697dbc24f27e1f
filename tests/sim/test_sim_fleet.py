"""A fleet on one link: every simulated vehicle at its own home, with its own system id."""

from __future__ import annotations

import re

import pytest

from sim import Simulator, SimulatorConfig
from sim.__main__ import main
from sim.server import SimulatorCore

HOMES = ((-35.3632, 149.1652, 584.0), (-35.3500, 149.1700, 590.0), (-35.3700, 149.1500, 575.0))


def test_each_vehicle_starts_at_its_own_home() -> None:
    core = SimulatorCore(SimulatorConfig(vehicles=3, sysid=4, homes=HOMES, home_headings_deg=(0.0, 90.0, 180.0)))
    assert sorted(core.autopilots) == [4, 5, 6]
    for (sysid, ap), home in zip(sorted(core.autopilots.items()), HOMES):
        p = ap.position()
        assert (p.lat_deg, p.lon_deg) == pytest.approx(home[:2], abs=1e-7), sysid
    assert [ap.config.home_heading_deg for _, ap in sorted(core.autopilots.items())] == [0.0, 90.0, 180.0]


def test_one_home_still_spaces_the_vehicles_eastward() -> None:
    config = SimulatorConfig(vehicles=2, home=HOMES[1])
    first, second = config.vehicle_homes().values()
    assert first == pytest.approx(HOMES[1]) and second[0] == pytest.approx(HOMES[1][0]) and second[1] > HOMES[1][1] + 1e-5


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"vehicles": 2, "homes": HOMES}, "3 homes for 2 vehicles"),
        ({"vehicles": 3, "homes": (HOMES[0], (91.0, 0.0, 0.0), HOMES[2])}, r"homes\[1\] \(sysid 2\) latitude"),
        ({"vehicles": 3, "homes": HOMES, "home": HOMES[1]}, "not both"),
        ({"vehicles": 3, "homes": HOMES, "home_headings_deg": (0.0,)}, "1 home_headings_deg for 3 homes"),
        ({"vehicles": 3, "homes": HOMES, "home_headings_deg": (0.0, 360.0, 0.0)}, "home_heading_deg < 360"),
        ({"vehicles": 2, "homes": (HOMES[0], (1.0, 2.0))}, r"homes\[1\] \(sysid 2\) is \(lat_deg"),
    ],
)
def test_bad_homes_are_refused_naming_the_vehicle(changes, message) -> None:
    with pytest.raises(ValueError, match=message):
        SimulatorConfig(**changes)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--vehicles", "3", "--home", "1,2", "--home", "3,4"], "--home given 2 times for 3 vehicles"),
        (["--vehicles", "2", "--homes-file", "HOMES"], "lists 3 homes for 2 vehicles"),
        (["--vehicles", "3", "--homes-file", "BAD"], "line 2: expected numbers"),
        (["--vehicles", "3", "--homes-file", "MISSING"], "cannot read it"),
        (["--vehicles", "2", "--home", "1,2", "--home", "95,4"], r"homes\[1\] \(sysid 2\) latitude"),
        (["--home", "1,2", "--homes-file", "HOMES"], "not allowed with argument"),
    ],
)
def test_bad_homes_on_the_command_line_are_one_line_exit_2(tmp_path, capsys, argv, message) -> None:
    (tmp_path / "homes.txt").write_text("# lat,lon,alt\n" + "\n".join(",".join(map(str, h)) for h in HOMES) + "\n")
    (tmp_path / "bad.txt").write_text("1,2\n1,north\n3,4\n")
    files = {"HOMES": tmp_path / "homes.txt", "BAD": tmp_path / "bad.txt", "MISSING": tmp_path / "none.txt"}
    argv = [str(files.get(a, a)) for a in argv]
    assert main(["--listen", "udpin:127.0.0.1:0", *argv]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "bcaca-sim: error:" in err
    assert re.search(message, err), err


def test_the_homes_file_places_each_vehicle(tmp_path) -> None:
    from sim.__main__ import build_parser, config_from_args

    path = tmp_path / "homes.txt"
    path.write_text("\n".join(",".join(map(str, h)) for h in HOMES))
    args = build_parser().parse_args(["--listen", "udpin:127.0.0.1:0", "--vehicles", "3", "--homes-file", str(path)])
    with Simulator(config_from_args(args)) as sim:
        assert "3 copters (ardupilot, sysids 1-3, each at its own home," in sim.describe()
        for vehicle, home in zip(sim.vehicles(), HOMES):
            p = vehicle.position
            assert (p.lat_deg, p.lon_deg) == pytest.approx(home[:2], abs=1e-7)
            assert vehicle.mission() == [] or len(vehicle.mission()) <= 1  # its own, empty store
