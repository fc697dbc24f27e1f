"""Mission file validation: every bad input names the file and the key path."""

from pathlib import Path

import pytest
import yaml

from bcaca_mav.config import load_mission
from bcaca_mav.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
GOOD = {
    "map": {"rows": ["....", ".##.", "....", "...."]},
    "start": [0, 0],
    "goal": [3, 3],
}


def write(tmp_path: Path, data: object, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return path


def with_(**changes: object) -> dict:
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in GOOD.items()}
    for dotted, value in changes.items():
        keys = dotted.split("__")
        node = data
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is ...:
            node.pop(keys[-1], None)
        else:
            node[keys[-1]] = value
    return data


@pytest.mark.parametrize("name", ["classic_g20", "turnpenalty_g20", "paper_concave", "paper_same_side"])
def test_bundled_missions_load(name: str) -> None:
    config = load_mission(REPO / "missions" / f"{name}.yaml")
    assert config.grid.shape == (20, 20)
    assert config.grid.free[config.start] and config.grid.free[config.goal]
    assert config.geo is not None and config.rules.max_turn_deg == 90 and not config.rules.corner_cutting


def test_good_minimal_file_gets_defaults(tmp_path: Path) -> None:
    config = load_mission(write(tmp_path, GOOD))
    assert config.rules.max_turn_deg == 90 and config.rules.corner_cutting is False
    assert config.planner == "bcaca" and config.params.ants == 30 and config.params.rounds == 10
    assert config.geo is None and config.vehicle.firmware == "ardupilot"


CASES = [
    ("unknown top key", with_(colour="red"), "colour is not a known key"),
    ("unknown nested key", with_(planner__antz=3), "planner.antz is not a known key"),
    ("missing start", with_(start=...), "start is missing"),
    ("missing map", with_(map=...), "map is missing"),
    ("wrong type start", with_(start="0,0"), "start must be [row, col]"),
    ("float cell", with_(goal=[3.5, 3]), "goal must be [row, col]"),
    ("start outside", with_(start=[4, 0]), "start [4, 0] is outside the map (rows 0..3, cols 0..3)"),
    ("goal on obstacle", with_(goal=[1, 1]), "goal [1, 1] is on an obstacle"),
    ("ants zero", with_(planner__ants=0), "planner.ants must be > 0, got 0"),
    ("ants negative", with_(planner__ants=-5), "planner.ants must be > 0, got -5"),
    ("ants not int", with_(planner__ants="many"), "planner.ants must be an integer"),
    ("rounds zero", with_(planner__rounds=0), "planner.rounds must be > 0"),
    ("r one", with_(planner__r=1.0), "planner.r must be in (0, 1), got 1.0"),
    ("r zero", with_(planner__r=0), "planner.r must be in (0, 1), got 0"),
    ("alphas sum", with_(planner__alphas=[0.5, 0.5, 0.5]), "planner.alphas must sum to 1"),
    ("alphas length", with_(planner__alphas=[0.5, 0.5]), "planner.alphas must be a list of three numbers"),
    ("alphas negative", with_(planner__alphas=[1.5, -0.5, 0]), "planner.alphas must all be >= 0"),
    ("turn not multiple", with_(moves__max_turn_deg=60), "moves.max_turn_deg must be a multiple of 45 in [45, 180], got 60"),
    ("turn too big", with_(moves__max_turn_deg=225), "moves.max_turn_deg must be a multiple of 45 in [45, 180]"),
    ("turn zero", with_(moves__max_turn_deg=0), "moves.max_turn_deg must be a multiple of 45 in [45, 180]"),
    ("corner not bool", with_(moves__corner_cutting="yes"), "moves.corner_cutting must be true or false"),
    ("planner name", with_(planner__name="dijkstra"), "planner.name must be one of bcaca, bcaca-guided, bcaca-paper, aca, exact"),
    ("heading", with_(start_heading="up"), "start_heading must be one of E NE N NW W SW S SE"),
    ("map both", with_(map__file="x.map"), "map needs exactly one of 'file'"),
    ("map file missing", {"map": {"file": "nope.map"}, "start": [0, 0], "goal": [1, 1]}, "nope.map: no such file"),
    ("ragged rows", with_(map={"rows": ["...", ".."]}), "rows must all have the same non-zero length"),
    ("geo lat", with_(geo={"origin": {"lat_deg": 95, "lon_deg": 0}}), "geo.origin.lat_deg must be in [-90, 90], got 95"),
    ("geo missing origin", with_(geo={"cell_size_m": 5}), "geo.origin is missing"),
    ("vehicle end action", with_(vehicle={"end_action": "CRASH"}), "vehicle.end_action must be one of RTL, LAND, LOITER"),
    ("vehicle nan alt", with_(vehicle={"cruise_alt_m": float("nan")}), "vehicle.cruise_alt_m must be a finite number"),
    ("top not mapping", "- a\n- b\n", "must be a mapping of keys, got a list"),
    ("empty", "", "empty file"),
    ("bad yaml", "map: [\n", "not valid YAML"),
]


@pytest.mark.parametrize("data,expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_names_file_and_key(tmp_path: Path, data: object, expected: str) -> None:
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    message = str(info.value)
    assert expected in message
    assert "\n" not in message
    if "no such file" not in expected:
        assert message.startswith(str(path))


def test_overrides_replace_planner_and_seed(tmp_path: Path) -> None:
    config = load_mission(write(tmp_path, with_(planner={"name": "aca", "seed": 4})), planner="exact", seed=9)
    assert config.planner == "exact" and config.seed == 9
