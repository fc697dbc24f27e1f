"""A fleet on one link: several vehicles' transfers, commands and flights at once, and `bcaca-mav fly-batch`."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest

from bcaca_mav.cli import fleet_vehicle_line as fly_batch_line
from bcaca_mav.cli import main
from bcaca_mav.config import load_fleet, load_mission
from bcaca_mav.errors import LinkError
from bcaca_mav.fleet import DONE, NOTHING_SENT, PLAN, UPLOAD, FleetOptions, fly_fleet
from bcaca_mav.link.options import LinkOptions
from bcaca_mav.link.shared import SharedLink
from bcaca_mav.workflow import FlightOptions, build_from_config
from sim import Simulator, SimulatorConfig

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
# Start/goal pairs on classic_g20 (20 x 20 cells of 10 m): each vehicle its own start, so its own home.
PAIRS = [((0, 0), (19, 19)), ((19, 0), (0, 19)), ((10, 0), (10, 19)), ((0, 10), (19, 10))]
# 5x: on a 2-core machine shared with other work (load 10), 10x once left a 7 s gap of vehicle
# time in a track (the process stalled 0.7 s), and a track with a gap is not checked.
# Simulated time at 20x: the flights take seconds, and the track still has no gap (start_simulator
# raises the telemetry rate with the speed-up).
FAST = {"flight": FlightOptions(speedup=20.0), "workers": 1, "link": LinkOptions(heartbeat_timeout_s=5.0)}


def _fleet(tmp_path: Path, n: int, extra: list[dict] = ()) -> Path:
    (tmp_path / "maps").mkdir(exist_ok=True)
    (tmp_path / "maps" / "classic_g20.map").write_text((MISSIONS / "maps" / "classic_g20.map").read_text())
    (tmp_path / "classic.yaml").write_text((MISSIONS / "classic_g20.yaml").read_text())
    grid = load_mission(MISSIONS / "classic_g20.yaml").grid
    pairs = [(s, g) for s, g in PAIRS if grid.free[s] and grid.free[g]][:n]
    assert len(pairs) == n
    entries = [
        {"name": f"v{i}", "start": list(s), "goal": list(g), "planner": {"name": "exact"}} for i, (s, g) in enumerate(pairs)
    ]
    path = tmp_path / "fleet.yaml"
    path.write_text(json.dumps({"base": "classic.yaml", "missions": entries + list(extra)}))
    return path


def _missions(path: Path):
    return [build_from_config(e.config)[1] for e in load_fleet(path)]


def _sim(missions, **changes) -> Simulator:
    config = {
        "listen": "udpin:127.0.0.1:0",
        "vehicles": len(missions),
        "homes": tuple(m.home for m in missions),
        "speedup": 20.0,
        "ready_after_s": 0.0,
        "telemetry_max_hz": 80.0,
    } | changes
    return Simulator(SimulatorConfig(**config))


def test_uploads_to_several_vehicles_run_at_once_on_one_link(tmp_path) -> None:
    """Each upload, read-back and download takes only its own vehicle's answers: two
    Bridges reading one socket each would take (and drop) the other's."""
    missions = _missions(_fleet(tmp_path, 3))
    with _sim(missions) as sim, SharedLink.open(sim.connect_url) as link:
        assert sorted(link.discover(5.0, sysids=[1, 2, 3])) == [1, 2, 3]
        bridges = [link.bridge(s) for s in (1, 2, 3)]
        reports, errors = {}, []

        def upload(bridge, mission) -> None:
            try:
                reports[bridge.target_system] = bridge.upload(mission)
            except Exception as exc:  # noqa: BLE001 - collected for the assertion
                errors.append(exc)

        threads = [threading.Thread(target=upload, args=(b, m)) for b, m in zip(bridges, missions)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert not errors and all(r.verified for r in reports.values())
        for bridge, mission, vehicle in zip(bridges, missions, sim.vehicles()):
            sent = [(i.command, i.x, i.y) for i in mission.items[1:]]
            assert [(i.command, i.x, i.y) for i in vehicle.mission()[1:]] == sent, vehicle.sysid
            assert [(i.command, i.x, i.y) for i in bridge.download().items[1:]] == sent, vehicle.sysid
        for bridge in bridges:
            bridge.close()


def test_a_second_session_for_one_vehicle_and_an_unheard_vehicle_are_refused(tmp_path) -> None:
    missions = _missions(_fleet(tmp_path, 2))
    with _sim(missions) as sim, SharedLink.open(sim.connect_url) as link:
        link.discover(5.0, sysids=[1, 2])
        with link.bridge(1):
            with pytest.raises(LinkError, match="already has a session"):
                link.bridge(1)
        with pytest.raises(LinkError, match="no HEARTBEAT heard from system 9"):
            link.bridge(9)
        link.bridge(1).close()  # closing the first session freed the vehicle


def test_the_fleet_flies_together_each_from_its_own_home_and_an_unflyable_mission_fails_alone(tmp_path) -> None:
    walled = {
        "name": "unflyable",
        "start": [0, 0],
        "goal": [19, 19],
        "planner": {"name": "exact"},
        "vehicle": {"max_turn_deg": 45},
        "start_heading": "W",
    }  # the path turns more sharply than that
    report = fly_fleet(load_fleet(_fleet(tmp_path, 3, [walled])), FleetOptions(**FAST))
    flown, unplanned = report.outcomes[:3], report.outcomes[3]
    assert all(o.ok for o in flown), [(o.name, o.stage, o.error, o.report and fly_batch_line(o)) for o in flown]
    assert [o.sysid for o in report.outcomes] == [1, 2, 3, 4]
    assert (
        unplanned.stage == PLAN
        and not unplanned.ok
        and "more than the vehicle's limit of 45" in unplanned.error
        and unplanned.upload is None
    )
    assert report.failed == (unplanned,)
    starts = {o.report.flight.track[0][:2] for o in flown}
    assert len(starts) == 3  # three homes, not one
    for o in flown:
        assert o.stage == DONE and o.upload.verified and o.report.flight.landed and o.report.stayed_clear
        home = o.report.mission.home
        assert o.report.flight.track[0][:2] == pytest.approx(home[:2], abs=2e-4)


def test_a_vehicle_whose_link_drops_fails_alone_and_says_what_it_holds(tmp_path) -> None:
    """Vehicle 2 goes deaf and silent just before the uploads; 1 and 3 fly on. Its
    parameters are read first, so it fails there, before anything goes up."""

    def drop_vehicle_2(link, sim) -> None:
        sim.reboot(downtime_s=300.0, sysid=2)

    options = FleetOptions(**FAST, transfer_timeout_s=0.3, retries=2)
    report = fly_fleet(load_fleet(_fleet(tmp_path, 3)), options, on_link=drop_vehicle_2)
    one, two, three = report.outcomes
    assert one.ok and three.ok, [(o.name, o.stage, o.error) for o in report.outcomes]
    assert not two.ok and two.stage == UPLOAD and two.report is None
    assert "went silent while its parameters were read" in two.error
    assert two.holding == NOTHING_SENT and two.holding not in two.error
    assert [o.name for o in report.failed] == ["v1"]


def test_fly_batch_prints_each_vehicle_and_a_table_and_fails_for_one_vehicle(tmp_path, capsys, monkeypatch) -> None:
    import bcaca_mav.fleet as fleet

    real = fleet.fly_fleet

    def with_drop(entries, options, **kw):
        return real(entries, options, on_link=lambda link, sim: sim.reboot(downtime_s=300.0, sysid=3), **kw)

    monkeypatch.setattr(fleet, "fly_fleet", with_drop)
    monkeypatch.setattr(fleet, "FleetOptions", lambda **kw: FleetOptions(**kw | {"transfer_timeout_s": 0.3, "retries": 2}))
    code = main(["fly-batch", str(_fleet(tmp_path, 3)), "--speedup", "20", "--workers", "1"])
    out, err = capsys.readouterr()
    assert code == 4
    lines = out.splitlines()
    assert any(line.startswith("v0 (system 1): ok: mission completed; landed") for line in lines), out
    assert any(line.startswith("v2 (system 3): upload FAILED:") and "it holds:" in line for line in lines), out
    assert any(line.split()[:3] == ["mission", "system", "stage"] for line in lines)
    assert "2 of 3 vehicles flew their mission to the end" in out
    assert err.strip() == "bcaca-mav: fly-batch: failed: v2 (upload)"


@pytest.mark.parametrize(
    ("vehicles", "missions", "sysids", "message"),
    [
        (2, 3, None, r"3 missions and 2 vehicles answered \(systems 1, 2\).*no vehicle for v2"),
        (3, 2, None, r"2 missions and 3 vehicles answered.*systems 3 would have no mission; pick the vehicles with --sysids"),
        (2, 2, (1, 7), r"from the vehicles of v1 \(system 7\); heard 1, 2"),
        (2, 2, (1,), "2 missions for 1 system ids"),
    ],
)
def test_a_fleet_that_does_not_match_the_vehicles_heard_is_refused_before_any_upload(
    tmp_path, vehicles, missions, sysids, message
) -> None:
    path = _fleet(tmp_path, missions)
    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", vehicles=vehicles, ready_after_s=0.0)) as sim:
        options = FleetOptions(link=LinkOptions(connect_url=sim.connect_url, heartbeat_timeout_s=3.0), sysids=sysids,
                               workers=1)
        with pytest.raises(LinkError, match=message):
            fly_fleet(load_fleet(path), options)
        assert all(len(v.mission()) <= 1 for v in sim.vehicles())  # nothing was uploaded


def test_fly_batch_on_a_link_with_too_few_vehicles_is_exit_4_one_line(tmp_path, capsys) -> None:
    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", vehicles=1, ready_after_s=0.0)) as sim:
        code = main(
            ["fly-batch", str(_fleet(tmp_path, 2)), "--connect", sim.connect_url, "--workers", "1", "--heartbeat-timeout-s", "3"]
        )
    out, err = capsys.readouterr()
    assert code == 4
    assert len(err.strip().splitlines()) == 1 and "2 missions and 1 vehicles answered (systems 1)" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--sysids", "1,2"], "--sysids picks vehicles on --connect"),
        (["--connect", "udpout:127.0.0.1:9", "--sysids", "1,1"], "each system id once"),
        (["--connect", "udpout:127.0.0.1:9", "--sysids", "0"], "1-255"),
        (["--target-system", "2"], "unrecognized arguments"),
    ],
)
def test_bad_fly_batch_arguments_are_one_line_exit_2(tmp_path, capsys, argv, message) -> None:
    assert main(["fly-batch", str(_fleet(tmp_path, 2)), *argv]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
