"""`bcaca-mav bench paper`: writes every promised file; the table agrees with the runs."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bcaca_mav import reproduce
from bcaca_mav.cli import main
from bcaca_mav.planning import plan

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def comparison() -> reproduce.Comparison:
    missions = reproduce.load_paper_missions(REPO / "missions")
    return reproduce.run_comparison(missions, 2, base_seed=7)


def test_cli_writes_every_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "paper"
    assert main(["bench", "paper", "--runs", "2", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    expected = {"table.md", "results.json"} | {
        f"{m}_{kind}.png" for m in reproduce.PAPER_MAPS for kind in ("paths", "trapped", "lost", "lost_per_round", "convergence")}
    assert expected <= names
    for name in expected - {"table.md", "results.json"}:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    captured = capsys.readouterr()
    for planner in ("bcaca", "bcaca-guided", "bcaca-paper", "aca", "exact"):
        assert f"| paper_concave | {planner} |" in captured.out


def test_runs_are_recorded_with_seeds_and_reproducible(comparison: reproduce.Comparison) -> None:
    for record in comparison.records:
        if record.planner == "exact":
            continue
        mission = comparison.missions[record.map_name]
        params = reproduce.PAPER_PLANNERS[record.planner]
        again = plan(record.planner, mission.grid, mission.start, mission.goal, mission.rules, params,
                     np.random.default_rng(record.seed))
        assert tuple(again.path) == record.path
        assert tuple(again.ants_lost_per_round) == record.ants_lost_per_round
    assert {r.seed for r in comparison.records if r.planner == "bcaca"} == {7, 8}


def test_table_numbers_agree_with_the_runs(comparison: reproduce.Comparison) -> None:
    for s in reproduce.summarise(comparison):
        runs = comparison.runs(s.map_name, s.planner)
        ok = [r for r in runs if r.success]
        assert s.runs == len(runs)
        assert s.success_rate == len(ok) / len(runs)
        assert s.ants_lost_mean == pytest.approx(sum(r.ants_lost for r in runs) / len(runs))
        if ok:
            assert s.best_length_min == min(r.length_cells for r in ok)
            assert s.ratio_to_optimum == pytest.approx(
                np.mean([r.length_cells for r in ok]) / comparison.optimum[s.map_name])
            assert s.ratio_to_optimum >= 1 - 1e-9
        else:
            assert math.isnan(s.best_length_mean)
        row = f"| {s.map_name} | {s.planner} | {s.runs} | {100 * s.success_rate:.0f}% |"
        assert row in reproduce.markdown_table([s])


def test_default_bcaca_loses_no_ants_in_the_last_round_where_the_paper_mode_loses_all(
        comparison: reproduce.Comparison) -> None:
    for map_name in reproduce.PAPER_MAPS:
        mine = comparison.runs(map_name, "bcaca")
        assert all(r.success and r.ants_lost_per_round[-1] == 0 for r in mine)
        # At most 2 % of the ants, against the baseline's and the paper's losses.
        assert sum(r.ants_lost for r in mine) <= 0.02 * sum(r.ants_total for r in mine)
        for aca in comparison.runs(map_name, "aca"):
            assert next(r for r in mine if r.seed == aca.seed).ants_lost < aca.ants_lost
        assert all(r.ants_lost == r.ants_total for r in comparison.runs(map_name, "bcaca-paper"))
        assert all(r.ants_lost == 0 for r in comparison.runs(map_name, "bcaca-guided"))


def test_results_json_round_trips(comparison: reproduce.Comparison, tmp_path: Path) -> None:
    reproduce.write_report(comparison, tmp_path, figures=False)
    data = json.loads((tmp_path / "results.json").read_text())
    assert len(data["runs"]) == len(comparison.records)
    first = data["runs"][0]
    assert {"map", "planner", "seed", "path", "ants_lost_per_round", "best_length_per_round"} <= set(first)


def test_bad_runs_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "paper", "--runs", "0"]) == 2
    err = capsys.readouterr().err
    assert "--runs" in err and err.count("\n") == 1
