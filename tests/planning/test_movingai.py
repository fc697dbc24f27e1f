"""The Moving AI benchmark's scenarios: the loaders read them as the benchmark
does, and `exact` finds the published optimal lengths (no turn limit, no
corner cutting). The maps live in ../shared/data/movingai (not in the
repository); the scenario checks skip, saying so, where it is absent."""

from __future__ import annotations

import pytest

from bcaca_mav.errors import ConfigError
from bcaca_mav.grid import Scenario, load_movingai, load_movingai_scenarios
from bcaca_mav.planning.exact import shortest_path
from bcaca_mav.planning.moves import MoveRules, path_violation

from .support import REPO

MOVINGAI = REPO.parent / "shared" / "data" / "movingai"
MAPS = sorted(p.stem for p in MOVINGAI.glob("*.map")) if MOVINGAI.is_dir() else ["(none)"]
#: The published lengths are rounded to 2 decimals.
TOLERANCE_CELLS = 0.01


def test_scenario_file_reads_rows_and_columns(tmp_path):
    path = tmp_path / "t.map.scen"
    path.write_text("version 1\n3\tmaps/x/t.map\t512\t512\t10\t20\t30\t40\t12.83\n")
    assert load_movingai_scenarios(path) == (Scenario(3, "t.map", (20, 10), (40, 30), 12.83),)


@pytest.mark.parametrize(("line", "needle"), [
    ("3 t.map 512 512 10 20 30 40", "expected 9 fields"),
    ("3 t.map 512 512 10 x 30 40 1.0", "whole numbers"),
])
def test_scenario_file_errors_name_the_line(tmp_path, line, needle):
    path = tmp_path / "t.map.scen"
    path.write_text(f"version 1\n{line}\n")
    with pytest.raises(ConfigError, match=f"t.map.scen:2: .*{needle}"):
        load_movingai_scenarios(path)


def picks(scenarios: tuple[Scenario, ...]) -> list[Scenario]:
    """The first scenario of the longest bucket, of the middle one and of the shortest."""
    first: dict[int, Scenario] = {}
    for s in scenarios:
        first.setdefault(s.bucket, s)
    buckets = sorted(first)
    return [first[buckets[-1]], first[buckets[len(buckets) // 2]], first[buckets[0]]]


@pytest.mark.parametrize("name", MAPS)
def test_exact_finds_the_published_optimum(name):
    if not MOVINGAI.is_dir():
        pytest.skip(f"{MOVINGAI} is absent: the Moving AI maps are shared data, not part of the repository")
    grid = load_movingai(MOVINGAI / f"{name}.map")
    rules = MoveRules(max_turn_deg=180)
    for s in picks(load_movingai_scenarios(MOVINGAI / f"{name}.map.scen")):
        assert s.map_name == f"{name}.map"
        path, length = shortest_path(grid, s.start, s.goal, rules)
        assert path[0] == s.start and path[-1] == s.goal
        assert path_violation(grid, path, rules) is None
        assert length == pytest.approx(s.optimal_length_cells, abs=TOLERANCE_CELLS), (name, s)
