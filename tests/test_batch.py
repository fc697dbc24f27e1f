"""Fleets: many missions in one file, planned in parallel on processes or on a Dask cluster."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from bcaca_mav import batch
from bcaca_mav.batch import run_batch, summary_csv, write_outcomes
from bcaca_mav.cli import EXIT_BAD_INPUT, EXIT_LINK, EXIT_NO_PATH, EXIT_OK, main
from bcaca_mav.config import load_fleet, load_mission
from bcaca_mav.errors import ConfigError
from bcaca_mav.mission.formats.plan import read_plan

MISSIONS = Path(__file__).resolve().parents[1] / "missions"

# Small maps, the exact planner: the point is the fleet, not the planner.
PAIRS = [((0, 0), (19, 19)), ((19, 0), (0, 19)), ((0, 19), (19, 0)), ((10, 0), (10, 19)), ((0, 10), (19, 10)), ((5, 5), (15, 15))]


def _fleet(tmp_path: Path, entries: list[dict], base: str | None = "classic") -> Path:
    mission = (MISSIONS / "classic_g20.yaml").read_text()
    (tmp_path / "maps").mkdir(exist_ok=True)
    (tmp_path / "maps" / "classic_g20.map").write_text((MISSIONS / "maps" / "classic_g20.map").read_text())
    (tmp_path / "classic.yaml").write_text(mission)
    doc = {"missions": entries} | ({"base": f"{base}.yaml"} if base else {})
    path = tmp_path / "fleet.yaml"
    path.write_text(json.dumps(doc))
    return path


def _free_pairs(tmp_path: Path) -> list[dict]:
    grid = load_mission(MISSIONS / "classic_g20.yaml").grid
    entries = []
    for i, (s, g) in enumerate(PAIRS):
        if grid.free[s] and grid.free[g]:
            entries.append({"name": f"v{i}", "start": list(s), "goal": list(g), "planner": {"name": "exact"}})
    assert len(entries) >= 3
    return entries


def test_entries_start_from_the_base_and_replace_what_they_give(tmp_path) -> None:
    path = _fleet(
        tmp_path, [{"name": "a"}, {"name": "b", "goal": [0, 19]}, {"name": "c", "mission": str(MISSIONS / "paper_concave.yaml")}]
    )
    a, b, c = load_fleet(path)
    base = load_mission(tmp_path / "classic.yaml")
    assert (a.name, a.config.start, a.config.goal) == ("a", base.start, base.goal)
    assert b.config.goal == (0, 19) and b.config.start == base.start and b.config.grid == base.grid
    # Its own mission file, with its map found beside that file, not beside the fleet file.
    assert c.config.grid == load_mission(MISSIONS / "paper_concave.yaml").grid


@pytest.mark.parametrize(
    ("entries", "message"),
    [
        ([], "missions must be a non-empty list"),
        ([{"start": [0, 0]}], r"missions\[0\].name is missing"),
        ([{"name": "../x"}], "file-name-safe name"),
        ([{"name": "a"}, {"name": "a"}], "names must be unique"),
        ([{"name": "a", "goal": [0, 99]}], r"missions\[0\] \(a\): goal \[0, 99\] is outside the map"),
        ([{"name": "a", "mission": "nowhere.yaml"}], "nowhere.yaml"),
        ([{"name": "a", "planner": {"ants": 0}}], r"missions\[0\] \(a\): planner.ants must be > 0"),
    ],
)
def test_a_bad_fleet_is_refused_before_anything_is_planned(tmp_path, entries, message) -> None:
    with pytest.raises(ConfigError, match=message):
        load_fleet(_fleet(tmp_path, entries))


def test_the_process_pool_plans_every_mission_in_order(tmp_path) -> None:
    entries = load_fleet(_fleet(tmp_path, _free_pairs(tmp_path)))
    seen = []
    outcomes = run_batch(entries, "plan", workers=2, on_done=lambda o: seen.append(o.name))
    assert [o.name for o in outcomes] == [e.name for e in entries]
    assert sorted(seen) == sorted(e.name for e in entries)
    assert all(o.success and o.files == {f"{o.name}.plan": o.files[f"{o.name}.plan"]} for o in outcomes)
    assert len({o.worker for o in outcomes}) >= 1
    written = write_outcomes(outcomes, tmp_path / "out")
    for entry, outcome in zip(entries, outcomes):
        mission = read_plan(tmp_path / "out" / f"{entry.name}.plan")
        assert len(mission.items) == outcome.mission_items
    rows = list(csv.DictReader(io.StringIO((tmp_path / "out" / "summary.csv").read_text())))
    assert [r["name"] for r in rows] == [e.name for e in entries] and written[-1].name == "summary.csv"
    assert all(r["success"] == "True" and float(r["length_cells"]) >= 19 for r in rows)


def test_a_mission_without_a_path_fails_alone(tmp_path, capsys) -> None:
    rows = ["....#....", "....#....", "....#...."]
    entries = [
        {
            "name": "walled",
            "map": {"rows": rows},
            "start": [0, 0],
            "goal": [0, 8],
            "geo": {"origin": {"lat_deg": -35.36, "lon_deg": 149.16}},
            "planner": {"name": "exact"},
        },
        {
            "name": "fine",
            "map": {"rows": rows},
            "start": [0, 0],
            "goal": [2, 3],
            "geo": {"origin": {"lat_deg": -35.36, "lon_deg": 149.16}},
            "planner": {"name": "exact"},
        },
    ]
    out = tmp_path / "out"
    code = main(["plan-batch", str(_fleet(tmp_path, entries, base=None)), "-o", str(out), "--workers", "1"])
    captured = capsys.readouterr()
    assert code == EXIT_NO_PATH
    assert (out / "fine.plan").exists() and not (out / "walled.plan").exists()
    assert captured.err.startswith("bcaca-mav: walled: ") and "no path" in captured.err
    assert "1 of 2 planned" in captured.out


def test_the_dask_path_on_a_local_cluster_gives_the_pools_results(tmp_path) -> None:
    distributed = pytest.importorskip("distributed", reason="the dask extra is not installed")
    entries = load_fleet(_fleet(tmp_path, _free_pairs(tmp_path)))
    local = run_batch(entries, "plan", workers=1)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None, protocol="tcp"
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        remote = run_batch(entries, "plan", dask_address=cluster.scheduler_address)
    assert [o.files for o in remote] == [o.files for o in local]
    assert all(o.worker.startswith("tcp://127.0.0.1:") for o in remote)
    assert summary_csv(remote).splitlines()[0] == summary_csv(local).splitlines()[0]


@pytest.mark.parametrize(
    ("address", "code"), [("8786", EXIT_BAD_INPUT), ("http://127.0.0.1:8786", EXIT_BAD_INPUT), ("tcp://127.0.0.1:9", EXIT_LINK)]
)
def test_a_bad_or_unreachable_scheduler_is_one_line(tmp_path, monkeypatch, capsys, address, code) -> None:
    pytest.importorskip("distributed", reason="the dask extra is not installed")
    monkeypatch.setattr(batch, "DASK_CONNECT_TIMEOUT_S", 1.0)
    fleet = _fleet(tmp_path, _free_pairs(tmp_path)[:1])
    assert main(["plan-batch", str(fleet), "-o", str(tmp_path / "out"), "--dask", address]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bcaca-mav: --dask")


def test_the_bundled_fleet_plans(tmp_path, capsys) -> None:
    assert (
        main(
            [
                "plan-batch",
                str(MISSIONS / "fleets" / "canberra.yaml"),
                "-o",
                str(tmp_path),
                "--planner",
                "exact",
                "--workers",
                "2",
            ]
        )
        == EXIT_OK
    )
    names = [e.name for e in load_fleet(MISSIONS / "fleets" / "canberra.yaml")]
    assert sorted(p.stem for p in tmp_path.glob("*.plan")) == sorted(names)
